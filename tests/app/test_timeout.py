"""A hung analysis: after TIPOVER_ANALYSIS_TIMEOUT_S its lease thread records it as failed
with the limit in the message, stops renewing, and calls the worker's exit; the computation's
late result is dropped by the fence."""

from __future__ import annotations

import threading
import time

from sqlalchemy import select

from tipover.app.models import Analysis, AnalysisResult
from tipover.app.worker.jobs import claim_next, run_analysis


def test_a_hung_analysis_fails_at_the_time_limit_and_its_late_result_is_dropped(demo, monkeypatch):
    import tipover.app.analyses.compute as compute_module

    real = compute_module.compute
    release = threading.Event()

    def hung(*args, **kwargs):  # type: ignore[no-untyped-def]
        release.wait(10)  # a computation that does not return in time
        return real(*args, **kwargs)

    monkeypatch.setattr(compute_module, "compute", hung)
    aid = claim_next(demo.db, "w-test", lease_s=30)
    assert aid is not None
    timed_out = threading.Event()
    out: list[str] = []
    t = threading.Thread(
        target=lambda: out.append(
            run_analysis(
                demo.db, aid, "w-test", lease_s=30, max_attempts=3, timeout_s=0.3, on_timeout=timed_out.set
            )
        )
    )
    t0 = time.monotonic()
    t.start()
    assert timed_out.wait(5), "the time limit did not fire"
    assert time.monotonic() - t0 < 3  # at the limit, not at the next lease renewal (10 s)
    with demo.db.session() as s:
        row = s.get(Analysis, aid)
        assert row.status == "failed" and "0.3 s limit" in row.error["message"]
    release.set()  # the computation finishes late ...
    t.join(10)
    assert out == ["lost"]
    with demo.db.session() as s:  # ... and its result is not stored
        assert s.get(Analysis, aid).status == "failed"
        assert s.scalar(select(AnalysisResult).where(AnalysisResult.analysis_id == aid)) is None
