"""Uploads parsed in processes of their own (app/trajectories/prepare.py), as ``tipover serve``
runs them, on SQLite and PostgreSQL: the same answers as inline, the engine's row and column
carried across the process boundary, the sample limit, nothing stored for a refused file, a
killed process replaced, the processes niced."""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from tipover.app.main import create_app
from tipover.app.models import User
from tipover.app.security import create_token
from tipover.app.seed import seed_demo
from tipover.app.worker.embedded import worker_loop

from .test_api import API, csv_bytes

MAX_SAMPLES = 300


@pytest.fixture
def pooled(settings) -> Iterator[tuple[TestClient, dict[str, str]]]:  # type: ignore[no-untyped-def]
    app = create_app(settings.model_copy(update={"max_samples": MAX_SAMPLES}), upload_processes=1)
    with app.state.db.session() as s:
        seed_demo(s, 10_000)  # its trajectories (up to 1001 samples) are under no limit
        user = User(username="editor", role="editor")
        s.add(user)
        s.flush()
        _, plain = create_token(s, user, "test")
    try:
        with TestClient(app) as client:
            yield client, {"Authorization": f"Bearer {plain}"}
    finally:
        app.state.uploads.shutdown()
        app.state.db.engine.dispose()


def _blob_files(settings) -> set[Path]:  # type: ignore[no-untyped-def]
    root = settings.data_dir / "blobs"
    return {p for p in root.rglob("*") if p.is_file()} if root.exists() else set()


def _stat(pid: int) -> list[str] | None:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except FileNotFoundError:
        return None


def test_an_upload_parsed_in_a_process_is_stored_and_analysed(pooled, settings):
    c, ed = pooled
    data = csv_bytes()
    r = c.post(f"{API}/trajectories", files={"file": ("fast.csv", data, "text/csv")}, headers=ed)
    assert r.status_code == 201, r.text
    traj = r.json()
    assert (traj["n_samples"], traj["n_joints"], traj["derived"]) == (101, 6, [])
    assert c.get(f"{API}/trajectories/{traj['id']}/original", headers=ed).content == data
    aid = c.post(f"{API}/analyses", json={"trajectory_id": traj["id"]}, headers=ed).json()["id"]
    assert worker_loop(settings, "pytest", max_jobs=5) == 5  # the demo's four and ours
    a = c.get(f"{API}/analyses/{aid}", headers=ed).json()
    assert a["status"] == "done" and a["summary"]["samples"] == 101


def test_refused_files_name_row_column_or_limit_and_store_nothing(pooled, settings):
    c, ed = pooled
    before = c.get(f"{API}/trajectories", headers=ed).json()["total"]
    files_before = _blob_files(settings)
    bad = b"t,q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0,0\n0.01,0,zz,0,0,0,0\n"
    r = c.post(f"{API}/trajectories", files={"file": ("bad.csv", bad, "text/csv")}, headers=ed)
    assert r.status_code == 422 and r.headers["content-type"].startswith("application/problem+json")
    err = r.json()["errors"][0]
    assert (err["source"], err["row"], err["column"]) == ("bad.csv", 3, "q2"), err
    long = csv_bytes(T=1.0)  # 501 samples
    r = c.post(f"{API}/trajectories", files={"file": ("long.csv", long, "text/csv")}, headers=ed)
    assert r.status_code == 422, r.text
    err = r.json()["errors"][0]
    assert err["field"] == "file" and "501 samples, the limit is 300" in err["message"], err
    assert "TIPOVER_MAX_SAMPLES" in err["hint"]
    assert c.get(f"{API}/trajectories", headers=ed).json()["total"] == before
    assert _blob_files(settings) == files_before  # refused before anything was written


def test_a_killed_upload_process_is_replaced_and_the_processes_are_niced(pooled):
    c, ed = pooled
    (pid,) = c.app.state.uploads.start()
    stat = _stat(pid)
    assert stat is not None and int(stat[16]) == 10, stat  # field 19 of /proc/<pid>/stat: nice
    os.kill(pid, signal.SIGKILL)
    t0 = time.monotonic()
    while (st := _stat(pid)) is not None and st[0] not in "ZX":
        assert time.monotonic() - t0 < 10, "the upload process did not die"
        time.sleep(0.05)
    r = c.post(f"{API}/trajectories", files={"file": ("again.csv", csv_bytes(), "text/csv")}, headers=ed)
    assert r.status_code == 201, r.text
    (new_pid,) = c.app.state.uploads.start()
    assert new_pid != pid
