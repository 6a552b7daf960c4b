"""The operator's summary fields (issue 13, defect 11) against closed-form statics.

For a motion held still, every edge moment is the system weight times the signed distance of
the whole-system COM to that edge (SPEC §4); here the COM is put together by hand from the
masses and a forward-kinematics product written from the README's MDH convention, and the
distances come from plane geometry, so nothing of the engine's own geometry is reused.
"""

from __future__ import annotations

import numpy as np
import pytest

from tipover.core.analysis import AnalysisOptions, analyze
from tipover.core.model.payload import make_payload
from tipover.core.model.system import load_system
from tipover.core.motion.readers import from_arrays
from tipover.core.parameters.parameter_set import parameters_from_dict

M1, COM1 = 10.0, (0.3, 0.0, 0.0)  # kg; m in link frame 1: the only massive link
PAYLOAD = 5.0  # kg, a point mass at the flange origin, held from T_GRASP on
T_GRASP = 0.5  # s
Q = np.array([-0.24, 1.13, 2.18, -0.66, 1.27, 0.0])  # rad, held still
# (a pose where, with the payload, the nearest edge e4 is not the alpha-critical e3)


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def trans(x: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[0, 3], T[2, 3] = x, z
    return T


def mdh_frames(doc: dict, q: np.ndarray) -> list[np.ndarray]:
    """Frames 1..n and the flange in S_0: T_{i-1,i} = RotX(a) TransX(d) RotZ(q + th) TransZ(r)."""
    T, out = np.eye(4), []
    for (alpha, d, th, r), qi in zip([*doc["arm"]["dh"], doc["arm"]["flange"]], [*q, 0.0], strict=True):
        T = T @ rot_x(alpha) @ trans(d, 0.0) @ rot_z(qi + th) @ trans(0.0, r)
        out.append(T)
    return out


def signed_distances_mm(polygon: np.ndarray, com_xy: np.ndarray) -> np.ndarray:
    """Distance (mm) of a point to each edge line p_i -> p_{i+1}, > 0 on the polygon's side."""
    inside = polygon.mean(axis=0)
    out = []
    for a, b in zip(polygon, np.roll(polygon, -1, axis=0), strict=True):
        n = np.array([-(b - a)[1], (b - a)[0]]) / np.linalg.norm(b - a)
        side = np.sign(n @ (inside - a))
        out.append(side * (n @ (com_xy - a)) * 1e3)
    return np.array(out)


@pytest.fixture(scope="module")
def case():  # type: ignore[no-untyped-def]
    import json
    from pathlib import Path

    doc = json.loads((Path(__file__).parents[2] / "core/presets/roberta_p80_on_lynx.json").read_text())
    system = load_system(doc)
    links = [[0.0] * 10 for _ in range(6)]
    links[0] = [0, 0, 0, 0, 0, 0, *(M1 * np.array(COM1)), M1]
    params = parameters_from_dict({"format": "standard", "links": links}, system)
    t = np.linspace(0.0, 1.0, 11)
    q = np.tile(Q, (len(t), 1))
    traj = from_arrays(t, q, np.zeros_like(q), np.zeros_like(q))
    payload = make_payload(PAYLOAD, (0.0, 0.0, 0.0), None, T_GRASP)
    res = analyze(system, params, traj, AnalysisOptions(payloads=(payload,)))

    R_b_0, p_b_0 = np.array(doc["mount"]["R_b_0"], float), np.array(doc["mount"]["p_b_0"], float)
    frames = mdh_frames(doc, Q)
    to_b = lambda p0: R_b_0 @ p0 + p_b_0  # noqa: E731
    link1_com = to_b((frames[0] @ np.r_[COM1, 1.0])[:3])
    flange = to_b(frames[-1][:3, 3])
    bodies = doc["platform"]["bodies"]
    m_low = sum(b["mass"] for b in bodies)
    first = sum(b["mass"] * np.array(b["com"]) for b in bodies) + M1 * link1_com
    com_empty = first / (m_low + M1)
    com_held = (first + PAYLOAD * flange) / (m_low + M1 + PAYLOAD)
    polygon = np.array(doc["platform"]["support_polygon"], float)[:, :2]
    return (
        res,
        t,
        m_low + M1,
        signed_distances_mm(polygon, com_empty[:2]),
        signed_distances_mm(polygon, com_held[:2]),
    )


def test_nearest_edge_margin_is_the_com_distance_to_the_nearest_edge(case):  # type: ignore[no-untyped-def]
    res, t, _, empty, held = case
    s = res.summary
    want = min(empty.min(), held.min())
    phase = t < T_GRASP if empty.min() < held.min() else t >= T_GRASP
    edge = int(np.argmin(empty if empty.min() < held.min() else held)) + 1
    assert s["min_nearest_edge_margin_mm"] == pytest.approx(want, abs=1e-6)
    assert s["nearest_edge_at_min_margin"] == edge
    assert s["t_min_nearest_edge_margin_mm"] in t[phase]
    # the old field is the alpha-critical edge's (inertia-weighted choice): never nearer
    assert s["min_margin_mm"] >= s["min_nearest_edge_margin_mm"] - 1e-9
    assert s["min_margin_mm"] > s["min_nearest_edge_margin_mm"] + 5.0  # this pose: they differ
    crit = res.critical_edge - 1
    dist = np.where((t < T_GRASP)[:, None], empty[None, :], held[None, :])
    assert res.margin_mm == pytest.approx(dist[np.arange(len(t)), crit], abs=1e-6)


def test_carried_mass_counts_the_held_payload(case):  # type: ignore[no-untyped-def]
    res, _, system_mass, _, _ = case
    s = res.summary
    assert s["total_mass_kg"] == pytest.approx(system_mass, rel=1e-12)  # without payload
    assert s["carried_mass_kg"] == pytest.approx(system_mass + PAYLOAD, rel=1e-12)
    assert s["max_payload_held_kg"] == pytest.approx(PAYLOAD)


def test_without_payload_carried_mass_is_the_system_mass(case):  # type: ignore[no-untyped-def]
    from tipover.core.parameters.parameter_set import parameters_from_dict as params_of

    system = load_system()
    links = [[0.0] * 10 for _ in range(6)]
    links[0] = [0, 0, 0, 0, 0, 0, *(M1 * np.array(COM1)), M1]
    params = params_of({"format": "standard", "links": links}, system)
    t = np.linspace(0.0, 1.0, 5)
    q = np.tile(Q, (len(t), 1))
    s = analyze(system, params, from_arrays(t, q, np.zeros_like(q), np.zeros_like(q))).summary
    _, _, system_mass, empty, _ = case
    assert s["carried_mass_kg"] == pytest.approx(system_mass) and s["max_payload_held_kg"] == 0.0
    assert s["min_nearest_edge_margin_mm"] == pytest.approx(empty.min(), abs=1e-6)
    assert s["nearest_edge_at_min_margin"] == int(np.argmin(empty)) + 1
