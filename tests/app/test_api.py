"""The REST API end to end on SQLite and PostgreSQL: upload, analyse, read, review."""

from __future__ import annotations

import io
import json
import threading

import numpy as np
import pyarrow.csv as pc

from tipover.core.presets.make_examples import quintic

from .conftest import run_worker

API = "/api/v1"


def csv_bytes(T: float = 0.2, rate: float = 500.0) -> bytes:
    t, q, qd, qdd = quintic(T, rate)
    header = ["t"] + [f"{p}{j + 1}" for p in ("q", "qd", "qdd") for j in range(6)]
    rows = [",".join(map(repr, map(float, r))) for r in np.column_stack([t, q, qd, qdd])]
    return ("\n".join([",".join(header), *rows]) + "\n").encode()


def test_health_needs_no_login(service):
    r = service.client.get(f"{API}/health")
    assert r.status_code == 200 and r.json()["status"] == "ok"


def test_upload_analyse_timeline_review(demo):
    c, ed, op = demo.client, demo.as_("editor"), demo.as_("operator")
    data = csv_bytes()
    r = c.post(f"{API}/trajectories", files={"file": ("fast.csv", data, "text/csv")}, headers=ed)
    assert r.status_code == 201, r.text
    traj = r.json()
    assert traj["n_samples"] == 101 and traj["n_joints"] == 6
    import hashlib

    assert traj["sha256"] == hashlib.sha256(data).hexdigest()
    assert c.get(f"{API}/trajectories/{traj['id']}/original", headers=ed).content == data

    r = c.post(f"{API}/analyses", json={"trajectory_id": traj["id"]}, headers=ed)
    assert r.status_code == 202 and r.json()["status"] == "queued"
    aid = r.json()["id"]
    assert run_worker(demo, jobs=5) == 5  # 4 demo analyses + ours
    a = c.get(f"{API}/analyses/{aid}", headers=ed).json()
    assert a["status"] == "done" and a["verdict"] == "unstable" and a["flagged"]
    assert a["review_state"] == "pending"
    assert a["summary"]["samples"] == 101 and a["summary"]["unstable_intervals"]

    tl = c.get(f"{API}/analyses/{aid}/timeline?format=csv", headers=ed)
    assert tl.status_code == 200
    table = pc.read_csv(io.BytesIO(tl.content))
    assert table.num_rows == 101 and "alpha_hat" in table.column_names
    assert min(table["alpha_hat"].to_pylist()) == a["min_alpha_hat"]
    js = c.get(f"{API}/analyses/{aid}/timeline?format=json", headers=ed).json()
    assert js["alpha_hat"] == table["alpha_hat"].to_pylist()

    queue = c.get(f"{API}/analyses?flagged=true&review_state=pending", headers=op).json()
    assert aid in [x["id"] for x in queue["items"]]
    r = c.post(
        f"{API}/analyses/{aid}/reviews", json={"decision": "rejected", "comment": "too fast"}, headers=op
    )
    assert r.status_code == 201
    assert c.get(f"{API}/analyses/{aid}", headers=op).json()["review_state"] == "rejected"
    assert [x["decision"] for x in c.get(f"{API}/analyses/{aid}/reviews", headers=op).json()] == ["rejected"]


def test_wait_returns_the_finished_result(demo):
    c, ed = demo.client, demo.as_("editor")
    tid = c.post(
        f"{API}/trajectories", content=csv_bytes(1.0), headers=ed | {"content-type": "text/csv"}
    ).json()["id"]
    worker = threading.Thread(target=run_worker, args=(demo, 5))
    worker.start()
    r = c.post(f"{API}/analyses?wait=30", json={"trajectory_id": tid}, headers=ed)
    worker.join()
    assert r.status_code == 200 and r.json()["status"] == "done"


def test_idempotent_upload(demo):
    c, ed = demo.client, demo.as_("editor")
    key = {"Idempotency-Key": "abc-123"}
    first = c.post(
        f"{API}/trajectories", files={"file": ("a.csv", csv_bytes(), "text/csv")}, headers=ed | key
    )
    again = c.post(
        f"{API}/trajectories", files={"file": ("a.csv", csv_bytes(), "text/csv")}, headers=ed | key
    )
    assert first.status_code == 201 and again.status_code == 200
    assert first.json()["id"] == again.json()["id"]
    assert c.get(f"{API}/trajectories?limit=100", headers=ed).json()["total"] == 5  # 4 demo + 1
    other = c.post(
        f"{API}/trajectories", files={"file": ("b.csv", csv_bytes(0.3), "text/csv")}, headers=ed | key
    )
    assert other.status_code == 409


def test_json_body_upload_and_engine_errors_name_the_row(demo):
    c, ed = demo.client, demo.as_("editor")
    doc = {
        "joint_names": [f"joint{i}" for i in range(1, 7)],
        "points": [
            {"positions": [0.0] * 6, "time_from_start": {"sec": 0, "nanosec": k * 10_000_000}}
            for k in range(10)
        ],
    }
    r = c.post(f"{API}/trajectories", json=doc, headers=ed)
    assert r.status_code == 201 and r.json()["derived"] == ["qd", "qdd"]
    bad = b"t,q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0,0\n0.01,0,zz,0,0,0,0\n"
    r = c.post(f"{API}/trajectories", files={"file": ("bad.csv", bad, "text/csv")}, headers=ed)
    assert r.status_code == 422
    p = r.json()
    assert r.headers["content-type"].startswith("application/problem+json")
    assert p["errors"][0]["row"] == 3 and p["errors"][0]["column"] == "q2"
    assert c.get(f"{API}/trajectories?limit=100", headers=ed).json()["total"] == 5  # nothing half-written


def test_system_and_parameter_revisions_and_reanalysis(demo):
    c, admin, ed = demo.client, demo.as_("admin"), demo.as_("editor")
    system = c.get(f"{API}/systems/1", headers=ed).json()
    doc = system["latest"]["document"]
    doc["platform"]["bodies"][0]["mass"] = 90.0
    r = c.post(
        f"{API}/systems/1/revisions", json={"document": doc, "comment": "heavier battery"}, headers=admin
    )
    assert r.status_code == 201 and r.json()["latest"]["revision"] == 2
    assert (
        c.get(f"{API}/systems/1/revisions/1", headers=ed).json()["document"]["platform"]["bodies"][0]["mass"]
        == 60.0
    )

    ps = c.get(f"{API}/parameter-sets/1", headers=ed).json()
    params = ps["latest"]["document"]
    params["links"][5][9] += 1.0
    r = c.post(
        f"{API}/parameter-sets/1/revisions",
        json={"document": params, "reanalyze_trajectory_ids": [1, 2]},
        headers=admin,
    )
    assert r.status_code == 201, r.text
    body = r.json()
    assert body["latest"]["revision"] == 2 and len(body["reanalysis_ids"]) == 2
    run_worker(demo, jobs=6)
    for aid in body["reanalysis_ids"]:
        a = c.get(f"{API}/analyses/{aid}", headers=ed).json()
        assert a["status"] == "done"
        assert a["parameter_set_revision_id"] == body["latest"]["id"]
    r = c.post(f"{API}/systems", json={"document": {"name": "x"}}, headers=admin)
    assert r.status_code == 422 and r.json()["errors"][0]["field"]


def test_bad_requests_are_4xx_problem_json(demo):
    c, ed = demo.client, demo.as_("editor")
    for method, url, kw, code in [
        ("get", f"{API}/analyses/999999", {}, 404),
        ("post", f"{API}/analyses", {"json": {"trajectory_id": 999}}, 404),
        ("post", f"{API}/analyses", {"json": {"trajectory_id": "x"}}, 422),
        ("post", f"{API}/analyses", {"json": {"trajectory_id": 1, "options": {"nominal": -1}}}, 422),
        ("get", f"{API}/analyses?limit=0", {}, 422),
        ("get", f"{API}/analyses/1/timeline", {}, 409),
        (
            "post",
            f"{API}/trajectories",
            {"content": b"\x00\x01", "headers": {"content-type": "image/png"}},
            422,
        ),
        (
            "post",
            f"{API}/analyses/1/reviews",
            {"json": {"decision": "maybe"}, "headers": demo.as_("operator")},
            422,
        ),
    ]:
        r = getattr(c, method)(url, headers=ed | kw.pop("headers", {}), **kw)
        assert r.status_code == code, (url, r.status_code, r.text)
        assert r.headers["content-type"].startswith("application/problem+json")
        assert json.loads(r.text)["status"] == code


def test_body_limit(tmp_path, request):
    from fastapi.testclient import TestClient

    from tipover.app.db import upgrade
    from tipover.app.main import create_app

    from .conftest import make_settings

    s = make_settings("sqlite", tmp_path, request, max_upload_bytes=1000)
    upgrade(s)
    with TestClient(create_app(s)) as c:
        r = c.post(f"{API}/trajectories", content=b"x" * 5000, headers={"content-type": "text/csv"})
        assert r.status_code == 413


def test_unmigrated_database_is_refused_with_the_fix(tmp_path):
    import pytest

    from tipover.app.config import Settings
    from tipover.app.errors import NotMigratedError
    from tipover.app.main import create_app

    with pytest.raises(NotMigratedError, match="tipover db upgrade"):
        create_app(Settings(data_dir=tmp_path))


def test_migrations_down_and_up(settings):
    from sqlalchemy import inspect

    from tipover.app.db import Database, downgrade, upgrade

    downgrade(settings, "base")
    db = Database(settings)
    assert set(inspect(db.engine).get_table_names()) <= {"alembic_version"}
    upgrade(settings, "0001")
    assert _blob_storage(db) in ({"x"}, set())  # TOAST's compressed default (none on SQLite)
    upgrade(settings, "0004")
    if db.engine.dialect.name == "postgresql":
        assert _blob_storage(db) == {"e"}  # uncompressed, out of line (migration 0002)
    upgrade(settings)
    assert {"analyses", "trajectories", "reviews", "audit_log", "blobs"} <= set(
        inspect(db.engine).get_table_names()
    )
    if db.engine.dialect.name == "postgresql":
        assert _blob_storage(db, (("blobs", "data"),)) == {"e"}  # and the blobs' table (0005)
    db.engine.dispose()


def test_migration_0005_moves_blobs_out_and_back_without_losing_a_byte(demo):
    """Uploads, arrays and timelines stored before migration 0005 come through the upgrade
    (files beside SQLite, the blobs table in PostgreSQL) and back through its downgrade."""
    from sqlalchemy import inspect, text

    from tipover.app.db import downgrade, upgrade

    ed = demo.as_("editor")
    data = csv_bytes()
    tid = demo.client.post(
        f"{API}/trajectories", files={"file": ("m.csv", data, "text/csv")}, headers=ed
    ).json()
    aid = demo.client.post(f"{API}/analyses", json={"trajectory_id": tid["id"]}, headers=ed).json()["id"]
    assert run_worker(demo, 5) == 5  # 4 demo analyses + ours
    timeline = demo.client.get(f"{API}/analyses/{aid}/timeline", headers=ed).content
    demo.db.engine.dispose()

    downgrade(demo.settings, "0004")
    with demo.db.engine.connect() as c:
        original, arrays = c.execute(
            text("SELECT original, arrays FROM trajectories WHERE id = :i"), {"i": tid["id"]}
        ).one()
        assert bytes(original) == data and len(arrays) > 0
        assert "blobs" not in inspect(c).get_table_names()
    demo.db.engine.dispose()
    upgrade(demo.settings)
    assert demo.client.get(f"{API}/trajectories/{tid['id']}/original", headers=ed).content == data
    assert demo.client.get(f"{API}/analyses/{aid}/timeline", headers=ed).content == timeline
    if demo.settings.is_sqlite:  # the bytes are files beside the database, named by content
        assert (demo.settings.data_dir / "blobs" / tid["sha256"][:2] / tid["sha256"]).read_bytes() == data


def _blob_storage(db, columns=None) -> set[str]:  # type: ignore[no-untyped-def]
    """pg_attribute.attstorage of the blob columns (default: those before migration 0005)."""
    if db.engine.dialect.name != "postgresql":
        return set()
    from sqlalchemy import text

    columns = columns or (
        ("trajectories", "original"),
        ("trajectories", "arrays"),
        ("analysis_results", "timeline"),
    )
    pairs = ", ".join(f"('{t}', '{c}')" for t, c in columns)
    with db.engine.connect() as conn:
        return set(
            conn.execute(
                text(
                    "SELECT attstorage FROM pg_attribute "
                    f"WHERE (attrelid::regclass::text, attname) IN ({pairs})"
                )
            ).scalars()
        )


def test_front_door_is_the_dashboard_and_its_libraries_are_served(service):
    r = service.client.get("/", follow_redirects=False)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    assert '<script type="module" src="/static/js/app.js">' in r.text
    for asset in ("/static/js/app.js", "/static/css/app.css", "/static/vendor/uplot/uPlot.iife.min.js"):
        assert service.client.get(asset).status_code == 200, asset
    assert service.client.get("/analyses/12345").status_code == 200  # a deep link reloads the shell
    assert service.client.get(f"{API}/docs").status_code == 200
    assert service.client.get("/viser/").status_code == 401  # viser's client: behind the login


def test_the_dashboard_files_may_live_elsewhere(tmp_path, request):
    """TIPOVER_STATIC_DIR (an installed package has no checkout next to it: the Dockerfile
    copies static/ with its node_modules and points this setting at it)."""
    from fastapi.testclient import TestClient

    from tipover.app.db import upgrade
    from tipover.app.main import create_app
    from tipover.app.web.routes import missing_assets

    from .conftest import make_settings

    static = tmp_path / "static"
    (static / "node_modules/uplot/dist").mkdir(parents=True)
    (static / "node_modules/swagger-ui-dist").mkdir(parents=True)
    (static / "index.html").write_text("<!doctype html><title>elsewhere</title>")
    assert missing_assets(static) == [
        str(static / "node_modules/uplot/dist/uPlot.iife.min.js"),
        str(static / "node_modules/swagger-ui-dist/swagger-ui-bundle.js"),
    ]
    (static / "node_modules/uplot/dist/uPlot.iife.min.js").write_text("/* uplot */")
    (static / "node_modules/swagger-ui-dist/swagger-ui-bundle.js").write_text("/* swagger */")
    assert missing_assets(static) == []
    s = make_settings("sqlite", tmp_path / "db", request, static_dir=static)
    upgrade(s)
    with TestClient(create_app(s)) as c:
        assert "elsewhere" in c.get("/analyses/7").text
        assert c.get("/static/vendor/uplot/uPlot.iife.min.js").text == "/* uplot */"
