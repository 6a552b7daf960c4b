"""Moving platform and payloads through the service (issue 5) on SQLite and PostgreSQL.

Every result is checked against the engine run directly on the same file, system and
parameters (``core.analysis.analyze``), never against numbers copied from a run.
"""

from __future__ import annotations

import io
import json
from importlib import resources
from typing import Any

import numpy as np
import pytest

from tipover.app import blobs
from tipover.app.models import Trajectory as TrajectoryRow
from tipover.app.storage import trajectory_from_npz, trajectory_to_npz
from tipover.core.analysis import PLATFORM_COLUMNS, AnalysisOptions, AnalysisResult, analyze
from tipover.core.model.payload import make_payload
from tipover.core.model.system import RobotSystem, load_system
from tipover.core.motion.readers import read_trajectory
from tipover.core.motion.trajectory import Trajectory
from tipover.core.parameters.parameter_set import load_parameters, parameters_from_dict
from tipover.core.presets.make_examples import quintic

from .conftest import Service, run_worker

API = "/api/v1"
PRESETS = resources.files("tipover.core.presets")
SYSTEM_DOC: dict[str, Any] = json.loads(PRESETS.joinpath("roberta_p80_on_lynx.json").read_text())
PARAMS_DOC: dict[str, Any] = json.loads(PRESETS.joinpath("roberta_reference_params.json").read_text())
ARM_STILL = (0.0, 1.0, 1.0, 0.0, 0.0, 0.0)  # rad, a folded pose
PAYLOAD = {"mass": 2.0, "com": (0.0, 0.0, 0.05), "t_grasp": 0.5, "t_release": 1.5}  # kg, m in S_e, s


# ---------------------------------------------------------------- files and engine twins


def csv_file(t: np.ndarray, q: np.ndarray, extra: dict[str, np.ndarray] | None = None) -> bytes:
    """CSV t, q1..q6 and extra columns (platform, payload), shortest round-trip numbers."""
    extra = extra or {}
    header = ["t", *(f"q{j + 1}" for j in range(q.shape[1])), *extra]
    table = np.column_stack([t, q, *extra.values()])
    rows = [",".join(map(repr, map(float, r))) for r in table]
    return ("\n".join([",".join(header), *rows]) + "\n").encode()


def braking_with_payload() -> tuple[np.ndarray, bytes]:
    """Sample times (s) and a CSV: the platform brakes from 1 m/s at 1.5 m/s^2 along the
    heading phi = 0.3 rad while the arm moves slowly and holds ``PAYLOAD`` for 0.5 <= t < 1.5."""
    t = np.linspace(0.0, 2.0, 201)
    v0, decel, phi = 1.0, 1.5, 0.3
    t_stop = v0 / decel
    s = np.where(t < t_stop, v0 * t - decel * t**2 / 2, v0 * t_stop / 2)  # path length of F, m
    q = np.tile(ARM_STILL, (len(t), 1))
    q[:, 1] += 0.2 * np.sin(t)
    held = (t >= PAYLOAD["t_grasp"]) & (t < PAYLOAD["t_release"])
    extra = {
        "x": s * np.cos(phi),
        "y": s * np.sin(phi),
        "phi": np.full_like(t, phi),
        "payload_mass": np.where(held, PAYLOAD["mass"], 0.0),
        **{f"payload_{a}": np.full_like(t, c) for a, c in zip("xyz", PAYLOAD["com"], strict=True)},
    }
    return t, csv_file(t, q, extra)


def engine_trajectory(system: RobotSystem, data: bytes, name: str) -> Trajectory:
    return read_trajectory(
        data,
        n_joints=system.n_joints,
        joint_names=system.joint_names,
        fmt="csv",
        source=name,
        platform_joint=system.drive.joint_name,
    )


def engine_result(
    analysis: dict[str, Any],
    system_doc: dict[str, Any],
    params_doc: dict[str, Any],
    data: bytes,
    name: str,
    options: AnalysisOptions | None = None,
) -> AnalysisResult:
    """The engine on the same file, system and parameters as the service's ``analysis``."""
    system = load_system(system_doc)
    label = f"parameter set revision {analysis['parameter_set_revision_id']}"
    params = parameters_from_dict(params_doc, system, source=label)
    return analyze(system, params, engine_trajectory(system, data, name), options)


def grouped_parameters_doc(system: RobotSystem) -> dict[str, Any]:
    """The reference set in the grouped (Table 3.4 "wrench") form: msz1 is then assumed."""
    return {"format": "wrench", "values": load_parameters(None, system).grouped_dict()}


# ---------------------------------------------------------------- service helpers


@pytest.fixture
def lynx(service: Service) -> dict[str, int]:
    """The demo system (no warning thresholds) and the standard reference parameters."""
    c, admin = service.client, service.as_("admin")
    r = c.post(f"{API}/systems", json={"document": SYSTEM_DOC}, headers=admin)
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    r = c.post(f"{API}/parameter-sets", json={"system_id": sid, "document": PARAMS_DOC}, headers=admin)
    assert r.status_code == 201, r.text
    return {"system_id": sid, "parameter_set_id": r.json()["id"]}


def upload(service: Service, data: bytes, name: str, **query: Any) -> Any:
    return service.client.post(
        f"{API}/trajectories",
        params=query,
        files={"file": (name, data, "text/csv")},
        headers=service.as_("editor"),
    )


def analyse(service: Service, body: dict[str, Any]) -> dict[str, Any]:
    """Submit, run it in this process, return the finished analysis."""
    c, ed = service.client, service.as_("editor")
    r = c.post(f"{API}/analyses", json=body, headers=ed)
    assert r.status_code == 202, r.text
    assert run_worker(service, jobs=1) == 1
    a = c.get(f"{API}/analyses/{r.json()['id']}", headers=ed).json()
    assert a["status"] == "done", a["error"]
    return a


def timeline(service: Service, analysis_id: int) -> dict[str, list[Any]]:
    r = service.client.get(
        f"{API}/analyses/{analysis_id}/timeline?format=json", headers=service.as_("editor")
    )
    assert r.status_code == 200, r.text
    return r.json()


def assert_same_as_engine(
    service_tl: dict[str, list[Any]],
    summary: dict[str, Any],
    res: AnalysisResult,
    unknown: tuple[str, ...] = (),
) -> None:
    """Timeline columns (names, order, values) and summary equal the engine's exactly, but
    for the summary keys in ``unknown``."""
    cols = res.columns()
    assert list(service_tl) == list(cols)
    for name, values in cols.items():
        np.testing.assert_array_equal(np.array(service_tl[name], dtype=float), values, err_msg=name)
    engine_summary = {k: v for k, v in json.loads(json.dumps(res.summary)).items() if k not in unknown}
    assert {k: summary[k] for k in engine_summary} == engine_summary


def trajectory_count(service: Service) -> int:
    return service.client.get(f"{API}/trajectories", headers=service.as_("editor")).json()["total"]


# ---------------------------------------------------------------- tests


def test_braking_platform_with_payload_columns_equals_the_engine(service, lynx):
    """Platform and payload columns in one CSV; grouped parameters, so msz1 is assumed."""
    c, admin = service.client, service.as_("admin")
    grouped = grouped_parameters_doc(load_system(SYSTEM_DOC))
    r = c.post(
        f"{API}/parameter-sets", json={"system_id": lynx["system_id"], "document": grouped}, headers=admin
    )
    assert r.status_code == 201, r.text
    grouped_id = r.json()["id"]
    t, data = braking_with_payload()
    up = upload(service, data, "braking.csv")
    assert up.status_code == 201, up.text
    a = analyse(service, {"trajectory_id": up.json()["id"], "parameter_set_id": grouped_id})

    tl = timeline(service, a["id"])
    assert_same_as_engine(tl, a["summary"], engine_result(a, SYSTEM_DOC, grouped, data, "braking.csv"))
    assert set(PLATFORM_COLUMNS) | {"payload_kg"} <= set(tl)
    held = (t >= PAYLOAD["t_grasp"]) & (t < PAYLOAD["t_release"])
    np.testing.assert_array_equal(tl["payload_kg"], np.where(held, PAYLOAD["mass"], 0.0))
    braking = (t > 0.1) & (t < 0.55)  # inside the braking phase, away from the stencils' kinks
    np.testing.assert_allclose(np.array(tl["a_x"])[braking], -1.5, rtol=1e-9)  # along the heading
    s = a["summary"]
    assert s["platform"]["form"] == "pose" and s["msz1"]["assumed"] is True
    assert any(note.startswith("msz1 = ") for note in s["assumptions"])  # the "assumed" note is kept
    assert [p["mass_kg"] for p in s["payloads"]] == [PAYLOAD["mass"]]
    assert s["trajectory_sha256"] == up.json()["sha256"]


def test_sideways_slipping_path_is_rejected_at_upload(service, lynx):
    t = np.linspace(0.0, 1.0, 101)
    y = 0.3 * t**2  # sideways at heading 0: lateral speed y' = 0.6 t m/s, 0.6 m/s at t = 1 s
    zero = np.zeros_like(t)
    data = csv_file(t, np.tile(ARM_STILL, (len(t), 1)), {"x": zero, "y": y, "phi": zero})
    before = trajectory_count(service)
    r = upload(service, data, "sideways.csv")
    assert r.status_code == 422, r.text
    detail = r.json()["detail"]
    tolerance = load_system(SYSTEM_DOC).drive.slip_tolerance
    assert "not drivable" in detail and "lateral slip of 0.6 m/s at t = 1 s" in detail
    assert f"{tolerance:g} m/s tolerance" in detail
    assert r.json()["errors"][0]["source"] == "sideways.csv"
    assert trajectory_count(service) == before  # nothing stored


def test_payload_options_change_the_result_exactly_as_the_engine(service, lynx):
    t, q, _, _ = quintic(0.2, 500.0)
    data = csv_file(t, q)
    tid = upload(service, data, "fast.csv").json()["id"]
    six = [0.004, 0.005, 0.006, 0.0, 0.0, 0.001]  # ixx, iyy, izz, ixy, ixz, iyz, kg m^2
    option = {"mass": 3.0, "com": [0.0, 0.02, 0.1], "inertia": six, "t_grasp": 0.05, "t_release": 0.15}
    plain = analyse(service, {"trajectory_id": tid})
    loaded = analyse(service, {"trajectory_id": tid, "options": {"payloads": [option]}})

    ixx, iyy, izz, ixy, ixz, iyz = six
    matrix = [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]
    assert loaded["options"]["payloads"][0]["inertia"] == matrix  # stored in one form
    payload = make_payload(3.0, (0.0, 0.02, 0.1), matrix, 0.05, 0.15)
    res = engine_result(
        loaded, SYSTEM_DOC, PARAMS_DOC, data, "fast.csv", AnalysisOptions(payloads=(payload,))
    )
    tl = timeline(service, loaded["id"])
    assert_same_as_engine(tl, loaded["summary"], res)
    tl_plain = timeline(service, plain["id"])
    assert "payload_kg" not in tl_plain
    held = payload.held(t)
    alpha, alpha_plain = np.array(tl["alpha"]), np.array(tl_plain["alpha"])
    np.testing.assert_array_equal(alpha[~held], alpha_plain[~held])  # alpha_nom: t = 0, not held
    assert (alpha[held] != alpha_plain[held]).all()


@pytest.mark.parametrize(
    ("payload", "field"),
    [
        ({"mass": -1.0, "com": [0, 0, 0], "t_grasp": 0}, "options.payloads.0.mass"),
        ({"mass": 1.0, "com": [0, 0], "t_grasp": 0}, "options.payloads.0.com"),
        ({"mass": 1.0, "com": [0, 0, 0]}, "options.payloads.0.t_grasp"),
        ({"mass": 1.0, "com": [0, 0, 0], "t_grasp": 1.0, "t_release": 0.5}, "options.payloads.0.t_release"),
        (
            {"mass": 1.0, "com": [0, 0, 0], "t_grasp": 0, "inertia": [1, 1, 5, 0, 0, 0]},
            "options.payloads.0.inertia",
        ),
        ({"mass": 1.0, "com": [0, 0, 0], "t_grasp": 0, "inertia": [1, 2, 3]}, "options.payloads.0.inertia"),
        ({"mass": 1.0, "com": [0, 0, 0], "t_grasp": 0, "t_relase": 2}, "options.payloads.0.t_relase"),
    ],
)
def test_bad_payload_option_is_422_naming_the_field(service, lynx, payload, field):
    data = csv_file(*quintic(0.2, 500.0)[:2])
    tid = upload(service, data, "fast.csv").json()["id"]
    r = service.client.post(
        f"{API}/analyses",
        json={"trajectory_id": tid, "options": {"payloads": [payload]}},
        headers=service.as_("editor"),
    )
    assert r.status_code == 422, r.text
    assert [e["field"] for e in r.json()["errors"]] == [f"body.{field}"]


def test_wheel_torque_over_the_drive_limit_flags_the_analysis(service, lynx):
    t = np.linspace(0.0, 2.0, 201)
    x = 0.25 * t**2  # 0.5 m/s^2 straight ahead, arm still: a gentle, stable motion
    zero = np.zeros_like(t)
    data = csv_file(t, np.tile(ARM_STILL, (len(t), 1)), {"x": x, "y": zero, "phi": zero})
    tid = upload(service, data, "accelerate.csv").json()["id"]
    unlimited = analyse(service, {"trajectory_id": tid})
    assert unlimited["verdict"] == "stable" and not unlimited["flagged"]
    assert unlimited["summary"]["platform"]["wheel_torque_over_limit"] is None

    limit = unlimited["summary"]["platform"]["max_wheel_torque_nm"] / 2  # half of what it needs
    doc = json.loads(json.dumps(SYSTEM_DOC))
    doc["platform"]["drive"] = {"wheel_torque_limit": limit}
    r = service.client.post(
        f"{API}/systems/{lynx['system_id']}/revisions", json={"document": doc}, headers=service.as_("admin")
    )
    assert r.status_code == 201, r.text
    limited = analyse(service, {"trajectory_id": tid})
    assert limited["verdict"] == "stable" and limited["flagged"] and limited["review_state"] == "pending"
    assert limited["summary"]["platform"]["wheel_torque_over_limit"]
    tl = timeline(service, limited["id"])
    res = engine_result(limited, doc, PARAMS_DOC, data, "accelerate.csv")
    assert_same_as_engine(tl, limited["summary"], res)
    tau = np.abs(np.column_stack([tl["tau_l"], tl["tau_r"]])).max(axis=1)
    np.testing.assert_array_equal(np.array(tl["wheel_torque_over"], dtype=bool), tau > limit)


def test_platform_joint_of_the_system_picks_the_multi_dof_joint(service, lynx):
    """A MoveIt RobotTrajectory with two multi-DOF joints: the system's drive.joint_name decides."""
    system = load_system(SYSTEM_DOC)
    t = np.linspace(0.0, 1.0, 51)
    stamps = [{"sec": int(ti), "nanosec": round((ti - int(ti)) * 1e9)} for ti in t]

    def transform(x: float) -> dict[str, Any]:
        return {"translation": {"x": x, "y": 0.0, "z": 0.0}, "rotation": {"x": 0, "y": 0, "z": 0, "w": 1}}

    doc = {
        "joint_trajectory": {
            "joint_names": list(system.joint_names),
            "points": [{"positions": list(ARM_STILL), "time_from_start": s} for s in stamps],
        },
        "multi_dof_joint_trajectory": {
            "joint_names": ["camera", "base"],
            "points": [
                {"transforms": [transform(0.0), transform(0.2 * ti**2)], "time_from_start": s}
                for ti, s in zip(t, stamps, strict=True)
            ],
        },
    }
    c, ed = service.client, service.as_("editor")
    r = c.post(f"{API}/trajectories", json=doc, headers=ed)
    assert r.status_code == 422 and "cannot tell which one is the platform" in r.json()["detail"]
    named = json.loads(json.dumps(SYSTEM_DOC))
    named["platform"]["drive"] = {"joint_name": "base"}
    r = c.post(
        f"{API}/systems/{lynx['system_id']}/revisions", json={"document": named}, headers=service.as_("admin")
    )
    assert r.status_code == 201, r.text
    r = c.post(f"{API}/trajectories", json=doc, headers=ed)
    assert r.status_code == 201, r.text
    a = analyse(service, {"trajectory_id": r.json()["id"]})
    np.testing.assert_allclose(timeline(service, a["id"])["x"], 0.2 * t**2, rtol=0, atol=1e-12)


def test_stored_arrays_rebuild_the_parsed_trajectory():
    """Platform path and payload schedule survive the npz blob; old blobs load as before."""
    system = load_system(SYSTEM_DOC)
    _, data = braking_with_payload()
    parsed = engine_trajectory(system, data, "braking.csv")
    rebuilt = trajectory_from_npz(trajectory_to_npz(parsed), system.joint_names, "braking.csv")
    for name in ("t", "q", "qd", "qdd"):
        np.testing.assert_array_equal(getattr(rebuilt, name), getattr(parsed, name))
    assert parsed.platform is not None and rebuilt.platform is not None
    assert rebuilt.platform.kind == parsed.platform.kind and rebuilt.platform.source == "braking.csv"
    np.testing.assert_array_equal(rebuilt.platform.values, parsed.platform.values)
    assert rebuilt.payloads == parsed.payloads and len(parsed.payloads) == 1
    with np.load(io.BytesIO(trajectory_to_npz(parsed)), allow_pickle=False) as z:
        assert all(z[k].dtype != object for k in z.files)


def test_old_format_blob_without_platform_keys_still_analyses(service, lynx):
    t, q, _, _ = quintic(0.2, 500.0)
    data = csv_file(t, q)
    tid = upload(service, data, "fast.csv").json()["id"]
    system = load_system(SYSTEM_DOC)
    parsed = engine_trajectory(system, data, "fast.csv")
    old = io.BytesIO()
    np.savez(old, t=parsed.t, q=parsed.q, qd=parsed.qd, qdd=parsed.qdd)  # the format before issue 5
    with service.db.session() as s:  # the row as an upload before issue 5 left it
        s.get(TrajectoryRow, tid).arrays_key = blobs.put(s, old.getvalue())
    loaded = trajectory_from_npz(old.getvalue(), system.joint_names, "fast.csv")
    assert loaded.platform is None and loaded.payloads == ()
    a = analyse(service, {"trajectory_id": tid})
    res = engine_result(a, SYSTEM_DOC, PARAMS_DOC, data, "fast.csv")
    old_blob_lost = ("derived", "derivative_method")  # not in the old format
    assert_same_as_engine(timeline(service, a["id"]), a["summary"], res, unknown=old_blob_lost)
    assert a["summary"]["derived"] == [] and "platform" not in a["summary"]
