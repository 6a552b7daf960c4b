"""Claiming, running and finishing analysis jobs, exactly once in effect.

An analysis row is claimable when ``queued``, or ``running`` with an expired lease (its worker
died).  Claiming is one atomic UPDATE (``FOR UPDATE SKIP LOCKED`` on PostgreSQL; SQLite
serialises writers).  A worker extends its lease while it computes; it finishes with an UPDATE
fenced on ``claimed_by`` and ``status = 'running'`` that writes the summary and inserts the
timeline row in the same transaction, so a worker that lost its lease (and was replaced) writes
nothing, and no analysis gets two results.
"""

from __future__ import annotations

import logging
import threading
import time
import traceback
from collections.abc import Callable
from datetime import timedelta
from typing import Any

from sqlalchemy import or_, select, update

from tipover.app import blobs
from tipover.app.config import Settings
from tipover.app.db import Database
from tipover.app.errors import StorageError
from tipover.app.models import (
    Analysis,
    AnalysisResult,
    ParameterSetRevision,
    SystemRevision,
    Trajectory,
    utcnow,
)

log = logging.getLogger("tipover.worker")


def _claimable(now):  # type: ignore[no-untyped-def]
    return or_(Analysis.status == "queued", (Analysis.status == "running") & (Analysis.lease_until < now))


def claim_next(db: Database, worker_id: str, lease_s: float) -> int | None:
    """Claim the oldest claimable analysis; its id, or None when there is nothing to do."""
    now = utcnow()
    pick = (
        select(Analysis.id)
        .where(_claimable(now))
        .order_by(Analysis.id)
        .limit(1)
        .with_for_update(skip_locked=True)
        .scalar_subquery()
    )
    return _claim(db, Analysis.id == pick, now, worker_id, lease_s)


def claim(db: Database, analysis_id: int, worker_id: str, lease_s: float) -> bool:
    """Claim one given analysis (Celery delivers ids); False if done or held by a live worker."""
    return _claim(db, Analysis.id == analysis_id, utcnow(), worker_id, lease_s) is not None


def _claim(db: Database, which, now, worker_id: str, lease_s: float) -> int | None:  # type: ignore[no-untyped-def]
    stmt = (
        update(Analysis)
        .where(which, _claimable(now))
        .values(
            status="running",
            claimed_by=worker_id,
            lease_until=now + timedelta(seconds=lease_s),
            attempts=Analysis.attempts + 1,
            started_at=now,
            progress=0.1,  # claimed and loading: one write per job fewer than a first heartbeat
        )
        .returning(Analysis.id)
        .execution_options(synchronize_session=False)
    )
    with db.session() as s:
        return s.execute(stmt).scalar_one_or_none()


def heartbeat(
    db: Database, analysis_id: int, worker_id: str, lease_s: float, progress: float | None = None
) -> bool:
    values: dict[str, Any] = {"lease_until": utcnow() + timedelta(seconds=lease_s)}
    if progress is not None:
        values["progress"] = progress
    with db.session() as s:
        res = s.execute(
            update(Analysis)
            .where(Analysis.id == analysis_id, Analysis.claimed_by == worker_id, Analysis.status == "running")
            .values(**values)
        )
        return res.rowcount == 1


def _finish(
    db: Database,
    analysis_id: int,
    worker_id: str,
    values: dict[str, Any],
    result: tuple[bytes, list[str]] | None,
) -> bool:
    """Record the end of a job if this worker still holds it (the fence); ``result``: the
    timeline's Parquet bytes and column names of a done analysis, stored in the same
    transaction."""
    staged = None if result is None else blobs.stage(db.engine, result[0])  # outside the write lock
    with db.session() as s:
        res = s.execute(
            update(Analysis)
            .where(Analysis.id == analysis_id, Analysis.claimed_by == worker_id, Analysis.status == "running")
            .values(finished_at=utcnow(), lease_until=None, **values)
        )
        if res.rowcount != 1:
            s.rollback()
            log.warning("analysis %s: lease lost by %s, result dropped", analysis_id, worker_id)
            return False
        if result is not None and staged is not None:
            s.add(
                AnalysisResult(analysis_id=analysis_id, timeline_key=blobs.put(s, staged), columns=result[1])
            )
        return True


class _Lease:
    """Keeps a job's lease alive from a thread while the engine computes, for at most
    ``timeout_s``: then it records the analysis as failed (fenced like any finish), stops
    renewing and calls ``on_timeout`` (an embedded worker exits there, so a hung computation
    cannot hold a core forever; the pool starts a fresh worker).  The computation's own late
    result is then dropped by the fence."""

    def __init__(
        self,
        db: Database,
        analysis_id: int,
        worker_id: str,
        lease_s: float,
        timeout_s: float,
        on_timeout: Callable[[], None] | None,
    ) -> None:
        self.args = (db, analysis_id, worker_id, lease_s)
        self.timeout_s, self.on_timeout = timeout_s, on_timeout
        self.stop = threading.Event()
        self.progress: float | None = None
        self.timed_out = False
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        deadline = time.monotonic() + self.timeout_s
        interval = self.args[3] / 3
        while not self.stop.wait(max(min(interval, deadline - time.monotonic()), 0.0)):
            if time.monotonic() >= deadline:
                self._expire()
                return
            heartbeat(*self.args, progress=self.progress)

    def _expire(self) -> None:
        db, analysis_id, worker_id, _ = self.args
        err = {
            "message": f"analysis took longer than the {self.timeout_s:g} s limit",
            "hint": "split the trajectory or raise TIPOVER_ANALYSIS_TIMEOUT_S",
        }
        self.timed_out = _finish(db, analysis_id, worker_id, {"status": "failed", "error": err}, None)
        log.error("analysis %s: timed out after %g s", analysis_id, self.timeout_s)
        if self.on_timeout is not None:
            self.on_timeout()

    def __enter__(self) -> _Lease:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        self.thread.join()


def run_analysis(
    db: Database,
    analysis_id: int,
    worker_id: str,
    *,
    lease_s: float,
    max_attempts: int,
    timeout_s: float,
    on_timeout: Callable[[], None] | None = None,
    stream_budget: int = 1 << 30,
) -> str:
    """Compute a claimed analysis and store the outcome; returns the final status (``lost``
    when the job is no longer ours: its lease went to another worker, or it timed out).
    A CSV or Parquet trajectory estimated above ``stream_budget`` bytes in memory is analysed
    in chunks from its stored upload (:mod:`app.worker.streamed`)."""
    from tipover.app.analyses.compute import compute
    from tipover.app.worker.streamed import compute_streamed, stream_source

    with db.session() as s:
        a = s.get(Analysis, analysis_id)
        assert a is not None
        if a.attempts > max_attempts:
            err = {"message": f"gave up after {a.attempts - 1} attempts whose workers stopped mid-job"}
            return (
                "failed"
                if _finish(db, analysis_id, worker_id, {"status": "failed", "error": err}, None)
                else "lost"
            )
        traj = s.get(Trajectory, a.trajectory_id)
        assert traj is not None
        sysrev = s.get(SystemRevision, a.system_revision_id)
        prev = s.get(ParameterSetRevision, a.parameter_set_revision_id)
        options = dict(a.options or {})
        try:  # a log too large for memory: analysed in chunks from the stored upload
            source = stream_source(s, traj, sysrev, prev, options, stream_budget)
        except Exception as exc:  # the engine refused the file's header: the in-memory path says it
            log.info("analysis %s: not streamed (%s)", analysis_id, exc)
            source = None
        arrays = b""
        try:  # the parsed arrays, not the uploaded file (as large again, and never needed here)
            if source is None:
                arrays = blobs.get(s, traj.arrays_key)
        except StorageError as exc:  # the data directory lost a file: say so, do not retry
            log.error("analysis %s: %s", analysis_id, exc)
            err = {"message": f"the trajectory's stored arrays cannot be read: {exc}"}
            ok = _finish(db, analysis_id, worker_id, {"status": "failed", "error": err}, None)
            return "failed" if ok else "lost"
    t0 = time.perf_counter()
    with _Lease(db, analysis_id, worker_id, lease_s, timeout_s, on_timeout) as lease:
        try:

            def progress(p: float) -> None:
                lease.progress = p

            if source is not None:
                outcome = compute_streamed(
                    source, traj, sysrev, prev, options, timeout_s=timeout_s, progress=progress
                )
            else:
                outcome = compute(traj, arrays, sysrev, prev, options, timeout_s=timeout_s, progress=progress)
        except Exception as exc:  # the engine refused the input or failed: record it, never crash
            err = getattr(exc, "to_dict", None)
            error = err() if callable(err) else {"message": f"{type(exc).__name__}: {exc}"}
            if not callable(err):
                log.error("analysis %s failed:\n%s", analysis_id, traceback.format_exc())
            ok = _finish(db, analysis_id, worker_id, {"status": "failed", "error": error}, None)
            return "failed" if ok else "lost"
    values = outcome.row_values | {"status": "done", "progress": 1.0, "compute_s": time.perf_counter() - t0}
    result = (outcome.timeline, outcome.columns)
    return "done" if _finish(db, analysis_id, worker_id, values, result) else "lost"


def run_job(
    db: Database,
    analysis_id: int,
    worker_id: str,
    settings: Settings,
    on_timeout: Callable[[], None] | None = None,
) -> str:
    """:func:`run_analysis` with the lease, attempts and timeout of ``settings`` (what every
    worker, embedded or Celery, runs for a claimed id)."""
    return run_analysis(
        db,
        analysis_id,
        worker_id,
        lease_s=settings.lease_s,
        max_attempts=settings.max_attempts,
        timeout_s=settings.analysis_timeout_s,
        on_timeout=on_timeout,
        stream_budget=settings.stream_memory_budget,
    )


def expired(db: Database) -> list[int]:
    """Ids whose worker stopped mid-job: ``running`` with an expired lease."""
    with db.session() as s:
        return list(
            s.scalars(
                select(Analysis.id)
                .where(Analysis.status == "running", Analysis.lease_until < utcnow())
                .order_by(Analysis.id)
            )
        )


def stuck(db: Database, older_than_s: float) -> list[int]:
    """Ids ``queued`` longer than ``older_than_s`` (their message may be lost, or just waiting)."""
    with db.session() as s:
        return list(
            s.scalars(
                select(Analysis.id)
                .where(
                    Analysis.status == "queued",
                    Analysis.created_at < utcnow() - timedelta(seconds=older_than_s),
                )
                .order_by(Analysis.id)
            )
        )
