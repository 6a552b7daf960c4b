"""Review rules (issue 13.4): a flagged motion (it tips, or comes below the warning threshold)
is approved only with a comment saying why; on SQLite and on PostgreSQL."""

from __future__ import annotations

import numpy as np

from tests.app.conftest import run_worker
from tipover.core.presets.make_examples import quintic

API = "/api/v1"


def _finished_demo(demo):  # type: ignore[no-untyped-def]
    assert run_worker(demo, jobs=4) == 4
    items = demo.client.get(f"{API}/analyses?limit=10", headers=demo.as_("operator")).json()["items"]
    flagged = [a for a in items if a["flagged"] and a["status"] == "done"]
    assert flagged, items  # the §5.4 demo motions tip
    return flagged[0]


def _reviews(demo, aid: int) -> list[dict]:  # type: ignore[type-arg]
    return demo.client.get(f"{API}/analyses/{aid}/reviews", headers=demo.as_("operator")).json()


def test_approving_a_flagged_analysis_needs_a_comment(demo):
    c, op = demo.client, demo.as_("operator")
    a = _finished_demo(demo)
    for body in (
        {"decision": "approved"},
        {"decision": "approved", "comment": ""},
        {"decision": "approved", "comment": " \n\t "},
    ):
        r = c.post(f"{API}/analyses/{a['id']}/reviews", json=body, headers=op)
        assert r.status_code == 422, (body, r.text)
        p = r.json()
        assert r.headers["content-type"].startswith("application/problem+json")
        assert [e["field"].split(".")[-1] for e in p["errors"]] == ["comment"], p
        assert "comment" in p["detail"] and "flagged" in p["detail"], p
    after = c.get(f"{API}/analyses/{a['id']}", headers=op).json()
    assert after["review_state"] == "pending" and _reviews(demo, a["id"]) == []  # nothing stored

    r = c.post(
        f"{API}/analyses/{a['id']}/reviews",
        json={"decision": "approved", "comment": "runs on the test bench only, at 10 % speed"},
        headers=op,
    )
    assert r.status_code == 201, r.text
    assert c.get(f"{API}/analyses/{a['id']}", headers=op).json()["review_state"] == "approved"
    assert [x["decision"] for x in _reviews(demo, a["id"])] == ["approved"]


def test_rejecting_needs_no_comment(demo):
    c, op = demo.client, demo.as_("operator")
    a = _finished_demo(demo)
    for decision in ("rejected", "changes_requested"):
        r = c.post(f"{API}/analyses/{a['id']}/reviews", json={"decision": decision}, headers=op)
        assert r.status_code == 201, r.text


def test_approving_an_unflagged_analysis_needs_no_comment(demo):
    """A slow §5.4 motion (T = 3 s, SPEC §2: about 1 s is safe) is not flagged."""
    c, ed, op = demo.client, demo.as_("editor"), demo.as_("operator")
    t, q, qd, qdd = quintic(3.0, 100.0)
    header = ["t"] + [f"{p}{j + 1}" for p in ("q", "qd", "qdd") for j in range(6)]
    rows = [",".join(map(repr, map(float, r))) for r in np.column_stack([t, q, qd, qdd])]
    data = ("\n".join([",".join(header), *rows]) + "\n").encode()
    traj = c.post(f"{API}/trajectories", files={"file": ("slow.csv", data, "text/csv")}, headers=ed).json()
    aid = c.post(f"{API}/analyses", json={"trajectory_id": traj["id"]}, headers=ed).json()["id"]
    assert run_worker(demo, jobs=5) == 5
    a = c.get(f"{API}/analyses/{aid}", headers=op).json()
    assert a["status"] == "done" and a["verdict"] == "stable" and not a["flagged"], a
    r = c.post(f"{API}/analyses/{aid}/reviews", json={"decision": "approved"}, headers=op)
    assert r.status_code == 201, r.text
