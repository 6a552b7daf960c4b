"""Large uploads analysed in chunks by the worker (issue 17): above TIPOVER_STREAM_MEMORY_BUDGET
a CSV or Parquet trajectory is streamed from its stored upload (SQLite's blob files), with the
summary and timeline of the in-memory analysis; below it, or on PostgreSQL (the bytes are in
the database), the in-memory path runs as before."""

from __future__ import annotations

import io

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from tipover.app import blobs
from tipover.app.models import Trajectory
from tipover.app.worker.streamed import STREAMED_ADVICE

from .conftest import run_worker

API = "/api/v1"


def columns(n: int, burst: bool) -> dict[str, np.ndarray]:
    """t and six positions at ~1 kHz (jittered); a 2.5 Hz burst on joints 1, 2 tips the platform."""
    t = np.cumsum(np.random.default_rng(5).uniform(0.0008, 0.0012, n))
    w = 2 * np.pi * np.array([0.3, 0.2, 0.25, 0.1, 0.15, 0.4])
    q = np.sin(np.outer(t, w)) * np.array([1.0, 0.6, 0.8, 1.0, 1.0, 1.0])
    if burst:
        kick = ((t > 0.4) & (t < 1.0)) * 0.25 * np.sin(2 * np.pi * 2.5 * (t - 0.4))
        q[:, 0] += kick
        q[:, 1] += kick
    return {"t": t} | {f"q{j + 1}": q[:, j] for j in range(6)}


def as_csv(cols: dict[str, np.ndarray]) -> bytes:
    rows = np.column_stack(list(cols.values()))
    return (",".join(cols) + "\n" + "".join(",".join(map(repr, map(float, r))) + "\n" for r in rows)).encode()


def as_parquet(cols: dict[str, np.ndarray]) -> bytes:
    sink = io.BytesIO()
    pq.write_table(pa.table(cols), sink)
    return sink.getvalue()


def analysed(service, trajectory_id: int) -> tuple[dict, bytes]:
    r = service.client.post(
        f"{API}/analyses", json={"trajectory_id": trajectory_id}, headers=service.as_("editor")
    )
    assert r.status_code in (200, 201, 202), r.text
    run_worker(service, 1)
    aid = r.json()["id"]
    a = service.client.get(f"{API}/analyses/{aid}", headers=service.as_("editor")).json()
    assert a["status"] == "done", a
    tl = service.client.get(f"{API}/analyses/{aid}/timeline", headers=service.as_("editor"))
    return a["summary"], tl.content


@pytest.mark.parametrize(("kind", "burst"), [("csv", True), ("parquet", True), ("csv", False)])
def test_large_uploads_stream_with_the_in_memory_results(demo, kind, burst):
    run_worker(demo, 4)  # the demo's own analyses
    data = (as_csv if kind == "csv" else as_parquet)(columns(1500, burst))
    ctype = "text/csv" if kind == "csv" else "application/vnd.apache.parquet"
    r = demo.client.post(
        f"{API}/trajectories", content=data, headers=demo.as_("editor") | {"content-type": ctype}
    )
    assert r.status_code == 201, r.text
    tid = r.json()["id"]
    memory, memory_tl = analysed(demo, tid)
    demo.settings.stream_memory_budget = 1000  # bytes: every trajectory is "large"
    sqlite = demo.settings.is_sqlite
    if sqlite:  # the streamed path reads the upload, not the parsed arrays: remove them
        with demo.db.session() as s:
            key = s.get(Trajectory, tid).arrays_key
            root = blobs.blob_dir(s)
        assert root is not None
        (root / key[:2] / key).unlink()
    streamed, streamed_tl = analysed(demo, tid)
    assert streamed_tl == memory_tl
    if burst:
        assert memory["verdict"] == "unstable" and "speed" in memory["advice"]
        assert (streamed["advice"].get("error") == STREAMED_ADVICE) == sqlite
    if sqlite:
        memory.pop("advice", None), streamed.pop("advice", None)
    assert streamed == memory
