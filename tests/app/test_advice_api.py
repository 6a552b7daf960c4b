"""``POST /api/v1/advice`` on SQLite and PostgreSQL: the same JSON as the engine's advice on
the same stored records, 422 naming the field of a bad margin, 404 for an unknown trajectory."""

from __future__ import annotations

import json

import pytest

from tipover.app.advice.router import router
from tipover.app.models import ParameterSetRevision, SystemRevision
from tipover.core.advisor.advice import advise
from tipover.core.advisor.margins import Margin
from tipover.core.model.system import load_system
from tipover.core.motion.readers import read_trajectory
from tipover.core.parameters.parameter_set import load_parameters, parameters_from_dict

from .test_api import csv_bytes

API = "/api/v1"


@pytest.fixture
def advice(demo):  # type: ignore[no-untyped-def]
    """The demo service with the advice router (registered here until app.main does it)."""
    app = demo.client.app
    if not any(getattr(r, "path", None) == f"{API}/advice" for r in app.routes):
        app.include_router(router, prefix=API)
    return demo


def upload(svc) -> int:  # type: ignore[no-untyped-def]
    r = svc.client.post(
        f"{API}/trajectories",
        files={"file": ("fast.csv", csv_bytes(), "text/csv")},
        headers=svc.as_("editor"),
    )
    assert r.status_code == 201, r.text
    return int(r.json()["id"])


def engine_advice(svc, ps_revision_id: int, margin: Margin, com) -> dict:  # type: ignore[no-untyped-def]
    """core's advice on the stored system and parameter documents and the uploaded file."""
    with svc.db.session() as s:
        sys_doc = s.query(SystemRevision).order_by(SystemRevision.id.desc()).first().document
        ps_doc = s.get(ParameterSetRevision, ps_revision_id).document
    system = load_system(sys_doc)
    params = parameters_from_dict(ps_doc, system, source=f"parameter set revision {ps_revision_id}")
    traj = read_trajectory(
        csv_bytes(), n_joints=6, joint_names=system.joint_names, fmt="csv", source="fast.csv"
    )
    out, _ = advise(system, params, traj, margin, "first", com)
    return json.loads(json.dumps(out))


@pytest.mark.parametrize("spreads", [False, True])
def test_advice_equals_the_engine_on_the_same_inputs(advice, spreads):
    from tipover.app.parameter_sets import service as parameter_sets
    from tipover.app.systems import service as systems

    body = {
        "trajectory_id": upload(advice),
        "margin": {"kind": "mm", "value": 5.0},
        "payload_com": [0, 0, 0.05],
    }
    if spreads:
        system = load_system()
        doc = {"format": "wrench", "values": load_parameters(None, system).grouped_dict(), "std": {"mR": 0.3}}
        with advice.db.session() as s:
            ps = parameter_sets.create(s, systems.default_system_id(s), "with spreads", doc, "test", None)
            body["parameter_set_id"] = ps.id
    r = advice.client.post(f"{API}/advice", json=body, headers=advice.as_("editor"))
    assert r.status_code == 200, r.text
    got = r.json()
    want = engine_advice(advice, got["parameter_set_revision_id"], Margin("mm", 5.0), (0.0, 0.0, 0.05))
    assert {k: got[k] for k in want} == want
    assert got["trajectory_id"] == body["trajectory_id"]
    assert got["min_time_scale"] > 1.0 and got["time_scale_binding"]["edge"] in range(1, 7)
    assert ("uncertainty" in got) == spreads


@pytest.mark.parametrize(
    ("margin", "field"),
    [({"kind": "percent", "value": 1.0}, "margin.kind"), ({"kind": "mm", "value": "far"}, "margin.value")],
)
def test_bad_margin_is_422_naming_the_field(advice, margin, field):
    body = {"trajectory_id": upload(advice), "margin": margin}
    r = advice.client.post(f"{API}/advice", json=body, headers=advice.as_("editor"))
    assert r.status_code == 422
    assert any(e["field"].endswith(field) for e in r.json()["errors"]), r.json()


def test_unknown_trajectory_is_404_a_viewer_may_not_ask_an_operator_may(advice):
    r = advice.client.post(f"{API}/advice", json={"trajectory_id": 987654}, headers=advice.as_("editor"))
    assert r.status_code == 404
    tid = upload(advice)
    r = advice.client.post(f"{API}/advice", json={"trajectory_id": tid}, headers=advice.as_("viewer"))
    assert r.status_code == 403
    # the reviewer's next question is "what would be safe?": operators may ask it
    r = advice.client.post(f"{API}/advice", json={"trajectory_id": tid}, headers=advice.as_("operator"))
    assert r.status_code == 200 and r.json()["min_time_scale"] is not None
