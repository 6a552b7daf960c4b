"""Motion programs: PTP limits and synchronisation, LIN straightness and IK, waypoints,
errors that name the move, Fourier trajectories, and a tipping program made safe."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

from tipover.core.advisor.speed import advise_speed, retime
from tipover.core.analysis import analyze
from tipover.core.errors import InputError
from tipover.core.mechanics.ik import flange_pose_0, jacobian_0, solve_ik
from tipover.core.mechanics.programs import (
    profile,
    program_schema,
    quintic_time,
    sample_program,
    trapezoid_time,
)
from tipover.core.motion.differentiation import differentiate
from tipover.core.motion.readers import from_arrays
from tipover.core.parameters.parameter_set import with_payload

Q0 = [0.1, 0.5, 1.0, 0.2, 0.7, 0.1]
VMAX = np.array([2.0, 2.0, 2.0, 3.0, 3.0, 3.0])
AMAX = np.array([5.0, 5.0, 5.0, 8.0, 8.0, 8.0])
CART = {
    "linear_velocity": 0.4,
    "linear_acceleration": 1.5,
    "angular_velocity": 1.0,
    "angular_acceleration": 3.0,
}


def program(moves, start=Q0, **extra):
    doc = {
        "format": "program",
        "rate_hz": 500.0,
        "start": list(start),
        "limits": {"velocity": VMAX.tolist(), "acceleration": AMAX.tolist()},
        "cartesian_limits": CART,
        "moves": moves,
    }
    return doc | extra


def flange_b(system, q):
    R, p = flange_pose_0(system, np.atleast_2d(q))
    return np.einsum("ij,nj->ni", system.R_b_0, p) + system.p_b_0, np.einsum("ij,njk->nik", system.R_b_0, R)


@pytest.mark.parametrize("kind", ["quintic", "trapezoid"])
def test_ptp_respects_the_limits_and_reaches_one_of_them(roberta, kind):
    target = [1.2, -0.3, 1.4, 1.0, -0.4, 0.8]
    sp = sample_program(roberta, program([{"type": "ptp", "target": target, "profile": kind}]))
    tr = sp.trajectory
    vel, acc = np.abs(tr.qd).max(axis=0) / VMAX, np.abs(tr.qdd).max(axis=0) / AMAX
    assert vel.max() <= 1 + 1e-9 and acc.max() <= 1 + 1e-9
    # the fastest profile within the limits: some limit is reached (sampling: within 1e-4)
    assert max(vel.max(), acc.max()) > 1 - 1e-4
    np.testing.assert_allclose(tr.q[0], Q0, atol=0)
    np.testing.assert_allclose(tr.q[-1], target, atol=1e-12)
    # synchronised: every joint's progress is the same fraction at every sample
    frac = (tr.q - tr.q[0]) / (np.array(target) - np.array(Q0))
    np.testing.assert_allclose(frac, np.repeat(frac[:, :1], 6, axis=1), atol=1e-12)


def test_profiles_are_consistent_with_their_derivatives():
    for kind, T_min in (("quintic", quintic_time(0.8, 2.0)), ("trapezoid", trapezoid_time(0.8, 2.0))):
        T = 1.3 * T_min
        tau = np.linspace(0.0, T, 20001)
        s, ds, dds = profile(kind, T, 0.8, 2.0, tau)
        assert s[0] == 0 and s[-1] == pytest.approx(1.0, abs=1e-12)
        assert np.abs(ds).max() <= 0.8 + 1e-12 and np.abs(dds).max() <= 2.0 + 1e-12
        np.testing.assert_allclose(cumulative_trapezoid(ds, tau, initial=0.0), s, atol=1e-8)
        np.testing.assert_allclose(cumulative_trapezoid(dds, tau, initial=0.0), ds, atol=1e-4)
    assert trapezoid_time(0.8, 2.0) == pytest.approx(1 / 0.8 + 0.8 / 2.0)  # cruise phase exists
    assert trapezoid_time(2.0, 2.0) == pytest.approx(2 / np.sqrt(2.0))  # triangle


def test_waypoints_are_samples_and_are_reproduced(roberta):
    pb, Rb = flange_b(roberta, Q0)
    lin_target = pb[0] + [-0.06, 0.05, 0.04]
    moves = [
        {"type": "ptp", "target": [0.4, 0.6, 0.9, 0.1, 0.8, 0.0]},
        {"type": "wait", "duration": 0.2},
        {"type": "ptp", "target": Q0, "profile": "trapezoid"},
        {"type": "lin", "position": lin_target.tolist()},
    ]
    sp = sample_program(roberta, program(moves))
    tr = sp.trajectory
    ends = [np.searchsorted(tr.t, s["t_end"]) for s in sp.segments]
    np.testing.assert_allclose(tr.q[ends[0]], moves[0]["target"], atol=1e-6)
    np.testing.assert_allclose(tr.q[ends[1]], moves[0]["target"], atol=1e-6)
    np.testing.assert_allclose(tr.q[ends[2]], Q0, atol=1e-6)
    p_end, R_end = flange_b(roberta, tr.q[ends[3]])
    np.testing.assert_allclose(p_end[0], lin_target, atol=1e-6)
    np.testing.assert_allclose(R_end[0], Rb[0], atol=1e-9)  # orientation kept
    assert np.all(np.diff(tr.t) <= 1 / 500 + 1e-12) and np.all(np.diff(tr.t) > 0)


def test_lin_is_straight_and_its_derivatives_are_exact(roberta):
    pb, _ = flange_b(roberta, Q0)
    target = pb[0] + [0.1, 0.05, -0.06]
    sp = sample_program(roberta, program([{"type": "lin", "position": target.tolist()}]))
    tr = sp.trajectory
    p, _ = flange_b(roberta, tr.q)
    u = (target - pb[0]) / np.linalg.norm(target - pb[0])
    off_line = (p - pb[0]) - np.outer((p - pb[0]) @ u, u)
    assert np.abs(off_line).max() < 1e-9
    # flange speed along the line from J qd, against the sampled positions
    v0 = np.einsum("nij,nj->ni", jacobian_0(roberta, tr.q), tr.qd)[:, :3] @ roberta.R_b_0.T
    np.testing.assert_allclose(v0, differentiate(tr.t, p), atol=1e-6)
    assert np.linalg.norm(v0, axis=1).max() <= CART["linear_velocity"] + 1e-9
    np.testing.assert_allclose(tr.qdd, differentiate(tr.t, tr.qd), atol=1e-4 * np.abs(tr.qdd).max())


def test_ik_round_trips_forward_kinematics(roberta):
    rng = np.random.default_rng(2)
    for _ in range(20):
        q = rng.uniform(-2.0, 2.0, 6)
        R, p = flange_pose_0(roberta, q[None])
        res = solve_ik(roberta, R[0], p[0], q + rng.normal(0.0, 0.05, 6))
        assert res.converged
        R1, p1 = flange_pose_0(roberta, res.q[None])
        np.testing.assert_allclose(p1[0], p[0], atol=1e-10)
        np.testing.assert_allclose(R1[0], R[0], atol=1e-10)


def test_unreachable_lin_target_names_the_move(roberta):
    doc = program([{"type": "wait", "duration": 0.1}, {"type": "lin", "position": [1.6, 0.0, 0.0]}])
    with pytest.raises(InputError, match="not reachable at t = ") as e:
        sample_program(roberta, doc, source="prog.json")
    assert e.value.field == "moves[1]" and e.value.source == "prog.json"
    assert "t = " in e.value.message


def test_lin_from_a_singular_pose_says_so(roberta):
    """q = 0 is a wrist singularity of the Roberta (joints 4 and 6 aligned)."""
    pb, _ = flange_b(roberta, np.zeros(6))
    doc = program([{"type": "lin", "position": (pb[0] + [0.0, 0.0, 0.05]).tolist()}], start=np.zeros(6))
    with pytest.raises(InputError, match="singular") as e:
        sample_program(roberta, doc)
    assert e.value.field == "moves[0]"


@pytest.mark.parametrize(
    ("moves", "extra", "field", "text"),
    [
        ([{"type": "ptp", "target": [0.0] * 5}], {}, "moves[0].target", "5 joints"),
        ([{"type": "ptp", "target": [0.0] * 6, "duration": 0.01}], {}, "moves[0].duration", "shorter"),
        ([{"type": "ptp", "target": [0.0] * 6}], {"limits": {}}, "moves[0].limits", "limits"),
        ([{"type": "jump", "target": [0.0] * 6}], {}, "moves[0]", "tag"),
        ([{"type": "wait", "duration": -1.0}], {}, "moves[0].wait.duration", "greater than 0"),
    ],
)
def test_bad_programs_say_what_and_where(roberta, moves, extra, field, text):
    with pytest.raises(InputError, match=text) as e:
        sample_program(roberta, program(moves, **extra))
    assert e.value.field == field


def test_grasp_and_release_become_the_payload_schedule(roberta, reference):
    moves = [
        {"type": "ptp", "target": [0.3, 0.5, 1.0, 0.2, 0.7, 0.1]},
        {"type": "grasp", "mass": 2.5, "com": [0.0, 0.0, 0.05]},
        {"type": "ptp", "target": [0.9, 0.6, 0.8, 0.2, 0.7, 0.1]},
        {"type": "release"},
        {"type": "wait", "duration": 0.2},
    ]
    sp = sample_program(roberta, program(moves))
    tr = sp.trajectory
    assert [(e["type"], e["move"]) for e in sp.events] == [("grasp", 1), ("release", 3)]
    (p,) = tr.payloads
    assert (p.mass, p.com_e) == (2.5, (0.0, 0.0, 0.05))
    assert (p.t_grasp, p.t_release) == (sp.segments[0]["t_end"], sp.segments[1]["t_end"])
    # while held, the moments are those of the arm with the payload as part of link 6
    res = analyze(roberta, reference, tr)
    bare_traj = from_arrays(tr.t, tr.q, tr.qd, tr.qdd)
    loaded = analyze(roberta, with_payload(reference, roberta, 2.5, np.array([0.0, 0.0, 0.05])), bare_traj)
    bare = analyze(roberta, reference, bare_traj)
    held = p.held(tr.t)
    assert 0 < held.sum() < len(held)
    np.testing.assert_allclose(res.M[held], loaded.M[held], rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.M[~held], bare.M[~held], rtol=0, atol=1e-9)
    assert res.summary["payloads"][0]["mass_kg"] == 2.5


@pytest.mark.parametrize(
    ("moves", "field"),
    [
        ([{"type": "release"}, {"type": "wait", "duration": 0.1}], "moves[0]"),
        (
            [
                {"type": "grasp", "mass": 1.0},
                {"type": "grasp", "mass": 1.0},
                {"type": "wait", "duration": 0.1},
            ],
            "moves[1]",
        ),
    ],
)
def test_unpaired_markers_name_the_move(roberta, moves, field):
    with pytest.raises(InputError) as e:
        sample_program(roberta, program(moves))
    assert e.value.field == field


@pytest.mark.parametrize(("distance", "rotation"), [(1.0, 0.0), (0.8, 0.6), (0.0, -1.2)])
def test_platform_move_is_a_drivable_arc(roberta, reference, distance, rotation):
    moves = [
        {"type": "ptp", "target": [0.3, 0.5, 1.0, 0.2, 0.7, 0.1]},
        {"type": "platform", "duration": 2.0, "distance": distance, "rotation": rotation},
        {"type": "wait", "duration": 0.2},
    ]
    sp = sample_program(roberta, program(moves))
    tr = sp.trajectory
    assert tr.platform is not None and tr.platform.kind == "pose"
    x, y, phi = tr.platform.values.T
    # end pose of a circular arc of length d turning by theta, from (0, 0, 0)
    if rotation == 0.0:
        end = (distance, 0.0)
    else:
        end = (distance / rotation * np.sin(rotation), distance / rotation * (1 - np.cos(rotation)))
    np.testing.assert_allclose([x[-1], y[-1], phi[-1]], [*end, rotation], atol=1e-12)
    moving = (tr.t > sp.segments[1]["t_start"]) & (tr.t < sp.segments[1]["t_end"])
    assert not np.any(np.diff(x[~moving & (tr.t < sp.segments[1]["t_start"])]))  # still before
    res = analyze(roberta, reference, tr)  # the slip check of eq. 2.46 passes
    assert res.summary["platform"]["max_lateral_slip_mps"] < 1e-3
    assert res.summary["platform"]["distance_m"] == pytest.approx(abs(distance), rel=1e-3)
    assert sp.events[0]["type"] == "platform" and sp.events[0]["distance"] == distance
    assert "moves" in program_schema()["properties"]


def test_fourier_trajectory_is_periodic_and_its_derivatives_are_exact(roberta):
    rng = np.random.default_rng(4)
    doc = {
        "format": "fourier",
        "rate_hz": 1000.0,
        "base_frequency_hz": 0.1,
        "periods": 1,
        "q0": rng.uniform(-0.5, 0.5, 6).tolist(),
        "a": rng.normal(0, 0.1, (6, 5)).tolist(),
        "b": rng.normal(0, 0.1, (6, 5)).tolist(),
    }
    tr = sample_program(roberta, doc).trajectory
    assert tr.duration_s == pytest.approx(10.0)
    np.testing.assert_allclose(tr.q[-1], tr.q[0], atol=1e-12)
    np.testing.assert_allclose(tr.qd[-1], tr.qd[0], atol=1e-12)
    np.testing.assert_allclose(differentiate(tr.t, tr.q), tr.qd, atol=1e-9)
    np.testing.assert_allclose(differentiate(tr.t, tr.qd), tr.qdd, atol=1e-8)
    np.testing.assert_allclose(tr.qd[0], np.sum(doc["a"], axis=1), atol=1e-12)  # qd(0) = sum_l a_jl


def test_a_program_that_tips_gets_a_safe_retimed_version(roberta, reference):
    fast = {"velocity": 12.0, "acceleration": 60.0}
    doc = program(
        [{"type": "ptp", "target": [np.pi, 0.0, 0.0, 0.0, 0.0, 0.0]}], start=np.zeros(6), limits=fast
    )
    tr = sample_program(roberta, doc).trajectory
    assert analyze(roberta, reference, tr).summary["verdict"] == "unstable"
    adv = advise_speed(roberta, reference, tr)
    assert adv.min_time_scale > 1
    safe = analyze(roberta, reference, retime(tr, adv.min_time_scale))
    assert safe.alpha.min() > -1e-9 and safe.alpha.min() < 1e-6 * safe.alpha.max()
