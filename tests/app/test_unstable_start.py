"""Issue 13.3 through the API: a motion that tips from its first sample is analysed (done,
unstable; alpha_hat normalised by a documented fallback), and failed analyses come first in
the operators' order with their reason; on SQLite and on PostgreSQL."""

from __future__ import annotations

import numpy as np
from sqlalchemy import update

from tests.app.conftest import run_worker
from tipover.app.models import Trajectory

API = "/api/v1"
STRETCHED = (0.0, np.pi / 2, np.pi / 2, 0.0, 0.0, 0.0)  # SPEC §1: arm horizontal, forward


def _upload_still(demo, name: str) -> int:  # type: ignore[no-untyped-def]
    rows = [",".join(map(repr, (k * 0.01, *STRETCHED))) for k in range(101)]
    data = ("t,q1,q2,q3,q4,q5,q6\n" + "\n".join(rows) + "\n").encode()
    r = demo.client.post(
        f"{API}/trajectories", files={"file": (name, data, "text/csv")}, headers=demo.as_("editor")
    )
    assert r.status_code == 201, r.text
    return r.json()["id"]


def test_a_motion_that_tips_from_the_start_is_unstable_not_failed(demo):
    """30 kg at the flange of the stretched arm: 1.118 m − 0.203 m beyond the front edge
    (tests/core/test_normalisation.py derives that it tips); the default nominal "first"."""
    c, ed = demo.client, demo.as_("editor")
    tid = _upload_still(demo, "stretched_30kg.csv")
    body = {"trajectory_id": tid, "options": {"payloads": [{"mass": 30.0, "com": [0, 0, 0], "t_grasp": 0.0}]}}
    aid = c.post(f"{API}/analyses", json=body, headers=ed).json()["id"]
    assert run_worker(demo, jobs=5) == 5
    a = c.get(f"{API}/analyses/{aid}", headers=ed).json()
    assert a["status"] == "done", a["error"]
    s = a["summary"]
    assert a["verdict"] == "unstable" and a["flagged"] and a["review_state"] == "pending"
    assert s["unstable_intervals"][0]["t_start"] == 0.0
    assert s["nominal"] == "first" and s["nominal_used"] == "max_abs" and s["nominal_note"]
    assert s["alpha_nom"] > 0 and abs(a["min_alpha_hat"] + 1) < 1e-12  # the worst sample is -1
    tl = c.get(f"{API}/analyses/{aid}/timeline?format=json", headers=ed).json()
    alpha = np.array(tl["alpha"])
    assert (alpha < 0).all()
    np.testing.assert_allclose(tl["alpha_hat"], alpha / np.abs(alpha).max(), rtol=1e-12)


def test_failed_analyses_sort_first_with_their_reason(demo):
    c, ed = demo.client, demo.as_("editor")
    tid = _upload_still(demo, "lost_arrays.csv")
    with demo.db.session() as s:  # its stored arrays damaged (the CSV's bytes): the analysis fails
        s.execute(update(Trajectory).where(Trajectory.id == tid).values(arrays_key=Trajectory.original_key))
        s.commit()
    aid = c.post(f"{API}/analyses", json={"trajectory_id": tid}, headers=ed).json()["id"]
    assert run_worker(demo, jobs=5) == 5
    page = c.get(f"{API}/analyses?order=flagged_first", headers=demo.as_("viewer")).json()
    first = page["items"][0]
    assert first["id"] == aid and first["status"] == "failed", [(x["id"], x["status"]) for x in page["items"]]
    assert first["error"]["message"], first  # the reason, for the list to show
    rest = page["items"][1:]
    assert rest and all(x["status"] == "done" for x in rest)
    assert [x["review_state"] for x in rest][:4] == ["pending"] * 4  # then the operators' queue
    newest = c.get(f"{API}/analyses", headers=demo.as_("viewer")).json()["items"]
    assert [x["id"] for x in newest] == sorted((x["id"] for x in newest), reverse=True)
