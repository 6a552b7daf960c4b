"""The blob store (app/blobs.py) on a real SQLite file and the real PostgreSQL: where the bytes
go, that equal bytes are stored once, that bytes staged by a transaction that then failed are
no row (and are reused), and that a lost or damaged file is reported, not served."""

from __future__ import annotations

import hashlib

import pytest
from sqlalchemy import func, select

from tipover.app import blobs
from tipover.app.errors import StorageError
from tipover.app.models import Blob

from .conftest import run_worker
from .test_api import API, csv_bytes


def test_bytes_are_stored_once_by_content_where_the_database_keeps_them(service):
    data = b"t,q1\n0,0\n" * 1000
    key = hashlib.sha256(data).hexdigest()
    with service.db.session() as s:
        assert blobs.put(s, data) == key
        assert blobs.put(s, blobs.stage(s, data)) == key  # again: nothing new
    with service.db.session() as s:
        assert s.scalar(select(func.count()).select_from(Blob).where(Blob.key == key)) == 1
        row = s.get(Blob, key)
        assert row is not None and row.size == len(data)
        assert blobs.get(s, key) == data
        in_row = s.scalar(select(Blob.data).where(Blob.key == key))
    path = service.settings.data_dir / "blobs" / key[:2] / key
    if service.settings.is_sqlite:  # a file beside the database, the row without the bytes
        assert path.read_bytes() == data and in_row is None
    else:  # PostgreSQL: in the row, no file
        assert bytes(in_row) == data and not path.exists()


def test_staged_bytes_of_a_failed_transaction_are_no_row_and_are_reused(service):
    data = bytes(range(256)) * 4096
    key = hashlib.sha256(data).hexdigest()
    with pytest.raises(RuntimeError), service.db.session() as s:
        blobs.put(s, blobs.stage(s, data))
        raise RuntimeError("the upload failed after its blob was named")
    with service.db.session() as s:
        assert s.get(Blob, key) is None
        assert blobs.put(s, data) == key
    with service.db.session() as s:
        assert blobs.get(s, key) == data


@pytest.mark.parametrize("db_kind", ["sqlite"])  # PostgreSQL keeps the bytes in the row
def test_a_lost_or_damaged_blob_file_is_an_error_not_wrong_bytes(service):
    ed = service.as_("admin")
    from tipover.app.seed import seed_demo

    with service.db.session() as s:
        seed_demo(s, service.settings.max_samples)
    data = csv_bytes()
    traj = service.client.post(
        f"{API}/trajectories", files={"file": ("m.csv", data, "text/csv")}, headers=ed
    ).json()
    path = service.settings.data_dir / "blobs" / traj["sha256"][:2] / traj["sha256"]
    path.write_bytes(data[:-10])  # damaged: shorter than stored
    with service.db.session() as s, pytest.raises(StorageError, match="damaged"):
        blobs.get(s, traj["sha256"])
    path.unlink()  # lost
    with service.db.session() as s, pytest.raises(StorageError, match="missing"):
        blobs.get(s, traj["sha256"])
    from fastapi.testclient import TestClient

    served = TestClient(service.client.app, raise_server_exceptions=False)
    r = served.get(f"{API}/trajectories/{traj['id']}/original", headers=ed)
    assert r.status_code == 500 and r.json()["title"] == "Internal error"  # logged, no internals
    with service.db.session() as s:  # its arrays lost too: an analysis fails and says why
        from tipover.app.models import Trajectory

        arrays_key = s.get(Trajectory, traj["id"]).arrays_key
    (service.settings.data_dir / "blobs" / arrays_key[:2] / arrays_key).unlink()
    aid = service.client.post(f"{API}/analyses", json={"trajectory_id": traj["id"]}, headers=ed).json()["id"]
    assert run_worker(service, 5) == 5  # the demo's four and this one
    a = service.client.get(f"{API}/analyses/{aid}", headers=ed).json()
    assert a["status"] == "failed" and "stored arrays cannot be read" in a["error"]["message"], a
    assert str(service.settings.data_dir.resolve()) not in str(a["error"]), a  # no server paths
    assert "<data dir>/blobs/" in a["error"]["message"], a
