"""Motion advisor: closed-form safe time scale and payload against bisection on the full
engine (``analyze`` on the retimed trajectory / with ``with_payload``), and against statics."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tipover.core.advisor.margins import Margin
from tipover.core.advisor.payload import advise_payload
from tipover.core.advisor.speed import advise_speed, retime
from tipover.core.analysis import AnalysisOptions, analyze
from tipover.core.mechanics.kinematics import forward_kinematics
from tipover.core.model.payload import make_payload
from tipover.core.motion.platform_path import PlatformPath
from tipover.core.motion.readers import from_arrays, read_trajectory
from tipover.core.motion.writers import write_trajectory
from tipover.core.parameters.parameter_set import with_payload

EXAMPLES = Path(__file__).resolve().parents[2] / "core" / "presets" / "examples"
STRETCHED = np.array([0.0, np.pi / 2, np.pi / 2, 0.0, 0.0, 0.0])


def quintic_q1(T, samples=801, q0=None, stroke=np.pi):
    """q1 follows a quintic 0 -> stroke over T from pose q0 (analytic qd, qdd)."""
    t = np.linspace(0.0, T, samples)
    x = t / T
    base = np.zeros(6) if q0 is None else q0
    q, qd, qdd = np.tile(base, (samples, 1)), np.zeros((samples, 6)), np.zeros((samples, 6))
    q[:, 0] += stroke * (10 * x**3 - 15 * x**4 + 6 * x**5)
    qd[:, 0] = stroke * (30 * x**2 - 60 * x**3 + 30 * x**4) / T
    qdd[:, 0] = stroke * (60 * x - 180 * x**2 + 120 * x**3) / T**2
    return from_arrays(t, q, qd, qdd)


def engine_margin(system, params, traj, margin, alpha_nom):
    """The smallest margin of a trajectory, from the full engine, in the margin's unit
    (alpha_nom = 0: any normalisation, only the sign of alpha_hat is used)."""
    res = analyze(system, params, traj, AnalysisOptions(nominal=alpha_nom if alpha_nom > 0 else 1.0))
    if margin.kind == "alpha_hat":
        return float(res.alpha_hat.min())
    weight = res.summary["total_mass_kg"] * system.gravity
    M = res.M.min()
    return float(M if margin.kind == "moment" else M / weight * 1e3)


def bisect(safe, lo, hi, tol=1e-12):
    """Boundary of a monotone predicate: safe(hi) true, safe(lo) false."""
    assert not safe(lo) and safe(hi)
    while hi - lo > tol * max(1.0, hi):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if safe(mid) else (mid, hi)
    return hi


@pytest.mark.parametrize(
    "margin", [Margin("alpha_hat", 0.0), Margin("alpha_hat", 0.1), Margin("mm", 10.0), Margin("moment", 5.0)]
)
def test_safe_time_scale_matches_bisection_on_the_full_engine(roberta, reference, margin):
    traj = quintic_q1(0.3)
    adv = advise_speed(roberta, reference, traj, margin)
    a_nom = adv.alpha_nom if margin.needs_nominal else 0.0
    s_bis = bisect(
        lambda s: engine_margin(roberta, reference, retime(traj, s), margin, a_nom) >= margin.value, 1.0, 20.0
    )
    assert adv.min_time_scale == pytest.approx(s_bis, rel=1e-6, abs=1e-6)
    touched = engine_margin(roberta, reference, retime(traj, adv.min_time_scale), margin, a_nom)
    assert touched == pytest.approx(margin.value, abs=1e-9)
    assert adv.safe_duration_s == pytest.approx(adv.min_time_scale * 0.3, rel=1e-12)


def test_binding_sample_and_edge_are_where_the_retimed_motion_touches(roberta, reference):
    traj = quintic_q1(0.3)
    adv = advise_speed(roberta, reference, traj)
    res = analyze(roberta, reference, retime(traj, adv.min_time_scale))
    k = int(np.argmin(res.M.min(axis=1)))
    assert adv.binding["t"] == pytest.approx(traj.t[k], abs=1e-12)
    assert adv.binding["edge"] == int(np.argmin(res.M[k])) + 1


def test_section_6_example_needs_about_one_second(roberta, reference):
    """SPEC §2/§6: the q1 quintic 0 -> pi from q = 0 is safe from about T = 1 s."""
    for name in ("q1_quintic_T0.5.csv", "q1_quintic_T1.0_positions.json"):
        traj = read_trajectory(EXAMPLES / name, n_joints=6, joint_names=roberta.joint_names)
        adv = advise_speed(roberta, reference, traj)
        assert adv.static_violation is None and not adv.already_safe
        assert 0.95 < adv.safe_duration_s < 1.1
        assert adv.min_time_scale == pytest.approx(adv.safe_duration_s / traj.duration_s)


def test_a_slow_motion_is_already_safe(roberta, reference):
    adv = advise_speed(roberta, reference, quintic_q1(3.0))
    assert adv.already_safe and adv.min_time_scale < 1.0
    assert analyze(roberta, reference, quintic_q1(3.0)).summary["verdict"] == "stable"


def test_static_tipping_means_no_speed_is_safe(roberta, reference):
    """A 20 kg payload at the flange of the stretched arm tips it even at rest (the statics
    test below puts the limit near 13 kg)."""
    heavy = with_payload(reference, roberta, 20.0, np.zeros(3))
    traj = quintic_q1(1.0, q0=STRETCHED, stroke=0.2)
    adv = advise_speed(roberta, heavy, traj)
    assert adv.min_time_scale is None and adv.safe_duration_s is None
    assert adv.static_violation is not None
    assert adv.to_dict()["min_time_scale"] is None
    res = analyze(roberta, heavy, retime(traj, 1e3), AnalysisOptions(nominal=1.0))
    assert res.alpha.min() < 0  # a thousand times slower still tips: the closed form is right


def test_retime_scales_derivatives_and_round_trips_through_the_writer(tmp_path, roberta):
    traj = quintic_q1(0.4, samples=101)
    slow = retime(traj, 2.5)
    assert slow.duration_s == pytest.approx(1.0)
    np.testing.assert_allclose(slow.qd, traj.qd / 2.5, rtol=0, atol=0)
    np.testing.assert_allclose(slow.qdd, traj.qdd / 6.25, rtol=0, atol=0)
    path = tmp_path / "retimed.csv"
    write_trajectory(path, slow)
    back = read_trajectory(path, n_joints=6)
    for x, y in ((back.t, slow.t), (back.q, slow.q), (back.qd, slow.qd), (back.qdd, slow.qdd)):
        np.testing.assert_array_equal(x, y)
    assert back.derived == ()


def system_com_x_b(system, p_std, q):
    """x of the whole-system COM in S_b for one pose, from link COMs (statics only), and the
    total mass."""
    R, p = forward_kinematics(system, q[None])
    n = system.n_joints
    first_0 = np.einsum("kij,kj->i", R[0, :n], p_std[:, 6:9]) + p[0, :n].T @ p_std[:, 9]
    m_arm = p_std[:, 9].sum()
    first_b = system.R_b_0 @ first_0 + m_arm * system.p_b_0
    lower = system.body_com_b[:, 0] @ system.body_mass
    return first_b[0] + lower, m_arm + system.lower_mass


def test_payload_on_the_still_stretched_arm_matches_the_com_statics(roberta, reference):
    """Still arm: the heaviest payload puts the whole-system COM on edge e4 (x_b = 0.20317 m)."""
    t = np.linspace(0.0, 1.0, 11)
    traj = from_arrays(t, np.tile(STRETCHED, (11, 1)), np.zeros((11, 6)), np.zeros((11, 6)))
    adv = advise_payload(roberta, reference, traj, (0.0, 0.0, 0.0))
    first_x, mass = system_com_x_b(roberta, reference.p_std, STRETCHED)
    _, p = forward_kinematics(roberta, STRETCHED[None])
    flange_x_b = (roberta.R_b_0 @ p[0, -1] + roberta.p_b_0)[0]
    x_edge = roberta.polygon_b[3, 0]
    m_statics = (mass * x_edge - first_x) / (flange_x_b - x_edge)
    assert adv.max_payload_kg == pytest.approx(m_statics, abs=1e-9)
    heavy = with_payload(reference, roberta, adv.max_payload_kg, np.zeros(3))
    com_x, total = system_com_x_b(roberta, heavy.p_std, STRETCHED)
    assert com_x / total == pytest.approx(x_edge, abs=1e-12)
    assert adv.binding["edge"] == 4


@pytest.mark.parametrize("margin", [Margin("alpha_hat", 0.0), Margin("mm", 20.0), Margin("alpha_hat", 0.2)])
def test_payload_matches_bisection_on_the_full_engine(roberta, reference, margin):
    traj = quintic_q1(1.5, q0=np.array([0.3, 1.2, 1.0, 0.2, 0.5, 0.0]), stroke=1.5)
    com = np.array([0.02, -0.01, 0.08])
    adv = advise_payload(roberta, reference, traj, com, margin)
    a_nom = adv.alpha_nom if margin.needs_nominal else 0.0
    m_bis = bisect(
        lambda m: (
            engine_margin(roberta, with_payload(reference, roberta, m, com), traj, margin, a_nom)
            < margin.value
        ),
        0.0,
        200.0,
    )
    assert adv.max_payload_kg == pytest.approx(m_bis, abs=1e-6)
    heavy = with_payload(reference, roberta, adv.max_payload_kg, com)
    assert engine_margin(roberta, heavy, traj, margin, a_nom) == pytest.approx(margin.value, abs=1e-9)


def test_payload_on_a_motion_that_already_tips_is_null_and_says_why(roberta, reference):
    adv = advise_payload(roberta, reference, quintic_q1(0.3), (0.0, 0.0, 0.1))
    assert adv.max_payload_kg is None and adv.violation is not None
    doc = adv.to_dict()
    assert doc["max_payload_kg"] is None and doc["reason"] == adv.reason
    v = adv.violation
    assert adv.reason.startswith("no payload is safe: without any payload the motion already tips")
    assert f"at t = {v['t']:.4g} s on edge e{v['edge']}" in adv.reason
    margin = advise_payload(roberta, reference, quintic_q1(0.3), (0.0, 0.0, 0.1), Margin("mm", 5.0))
    assert "breaks the margin (every edge moment >= 5 mm x total weight) at t = " in margin.reason


def test_payload_reason_is_null_with_a_maximum_and_says_when_any_mass_is_safe(roberta, reference):
    t = np.linspace(0.0, 1.0, 11)
    q = np.zeros(6)
    traj = from_arrays(t, np.tile(q, (11, 1)), np.zeros((11, 6)), np.zeros((11, 6)))
    adv = advise_payload(roberta, reference, traj, (0.0, 0.0, 0.0))
    assert adv.max_payload_kg > 0 and adv.reason is None and adv.to_dict()["reason"] is None
    # a payload whose COM hangs over the middle of the support polygon: it only steadies
    R, p = forward_kinematics(roberta, q[None])
    R_be, p_be = roberta.R_b_0 @ R[0, -1], roberta.R_b_0 @ p[0, -1] + roberta.p_b_0
    centre = np.append(roberta.polygon_b[:, :2].mean(axis=0), p_be[2])
    adv = advise_payload(roberta, reference, traj, tuple(R_be.T @ (centre - p_be)))
    assert adv.max_payload_kg == np.inf and adv.to_dict()["unbounded"]
    assert adv.to_dict()["max_payload_kg"] is None and adv.reason.endswith("any mass is safe")


def run_advise(*args):
    """``tipover advise`` as a user runs it: a real process."""
    cmd = [sys.executable, "-m", "tipover.core.cli", "advise", *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def test_cli_advise_prints_the_contract_and_writes_a_safe_retimed_file(tmp_path, roberta, reference):
    src = EXAMPLES / "q1_quintic_T0.5.csv"
    out = tmp_path / "safe.csv"
    r = run_advise(src, "--margin-mm", "5", "--payload-com", "0,0,0.05", "--out-retimed", out)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    traj = read_trajectory(src, n_joints=6, joint_names=roberta.joint_names)
    adv = advise_speed(roberta, reference, traj, Margin("mm", 5.0))
    assert doc["min_time_scale"] == pytest.approx(adv.min_time_scale, rel=1e-12)
    assert doc["safe_duration_s"] == pytest.approx(adv.safe_duration_s, rel=1e-12)
    assert doc["time_scale_binding"] == adv.binding
    assert doc["max_payload_kg"] is None and doc["payload"]["violation"] is not None  # tips as given
    assert doc["payload_reason"] == doc["payload"]["reason"] and "no payload is safe" in doc["payload_reason"]
    assert f"max_payload_kg is null: {doc['payload_reason']}" in r.stderr.splitlines()
    assert set(doc["criteria"]["criteria"]) == {"mhs", "force_angle", "zmp"}
    res = analyze(roberta, reference, read_trajectory(out, n_joints=6))
    assert res.M.min() / (res.summary["total_mass_kg"] * roberta.gravity) * 1e3 >= 5.0
    assert res.summary["duration_s"] == pytest.approx(adv.safe_duration_s, rel=1e-8)


def test_cli_advise_takes_a_program_and_uncertain_parameters(tmp_path, reference):
    prog = {
        "format": "program",
        "rate_hz": 200.0,
        "start": [0.0, 1.2, 1.0, 0.0, 0.5, 0.0],
        "limits": {"velocity": 1.0, "acceleration": 2.0},
        "moves": [
            {"type": "ptp", "target": [1.0, 1.2, 1.0, 0.0, 0.5, 0.0]},
            {"type": "wait", "duration": 0.5},
        ],
    }
    params = {"format": "wrench", "values": reference.grouped_dict(), "std": {"mR": 0.2}}
    (tmp_path / "p.json").write_text(json.dumps(prog))
    (tmp_path / "k.json").write_text(json.dumps(params))
    r = run_advise(tmp_path / "p.json", "--params", tmp_path / "k.json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["max_payload_kg"] > 0 and doc["payload_binding"]["edge"] in range(1, 7)
    assert doc["payload_reason"] is None and "max_payload_kg" not in r.stderr
    assert doc["min_time_scale"] < 1 and doc["analysis"]["verdict"] == "stable"
    assert [s["type"] for s in doc["program"]["segments"]] == ["ptp", "wait"]
    assert doc["uncertainty"]["parameters"] == ["mR", "msz1"]


def test_cli_advise_bad_input_is_one_line_and_exit_2(tmp_path):
    (tmp_path / "p.json").write_text(
        json.dumps(
            {
                "format": "program",
                "rate_hz": 100,
                "start": [0] * 6,
                "moves": [{"type": "ptp", "target": [1.0] * 6}],
            }
        )
    )
    r = run_advise(tmp_path / "p.json")
    assert r.returncode == 2 and r.stdout == ""
    assert "moves[0].limits" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    r = run_advise(EXAMPLES / "q1_quintic_T0.5.csv", "--margin-mm", "1", "--margin-alpha-hat", "0.1")
    assert r.returncode == 2 and "not allowed with" in r.stderr


def moving_with_payload(T, samples=301):
    """The q1 quintic while the platform drives 0.4 m forward (quintic, drivable) and a 1.5 kg
    payload is held from 0.2 T to 0.7 T."""
    base = quintic_q1(T, samples=samples)
    x = 0.4 * base.q[:, 0] / np.pi
    path = PlatformPath("pose", np.column_stack([x, np.zeros_like(x), np.zeros_like(x)]), "test")
    held = make_payload(1.5, [0.0, 0.0, 0.05], None, 0.2 * T, 0.7 * T)
    return from_arrays(base.t, base.q, base.qd, base.qdd, platform=path, payloads=[held])


def held_margin(system, params, traj, margin, alpha_nom, extra=()):
    """engine_margin with the payloads held at each sample in the total weight (mm margin)."""
    opts = AnalysisOptions(nominal=alpha_nom if alpha_nom > 0 else 1.0, payloads=tuple(extra))
    res = analyze(system, params, traj, opts)
    if margin.kind == "alpha_hat":
        return float(res.alpha_hat.min())
    if margin.kind == "moment":
        return float(res.M.min())
    weight = (res.summary["total_mass_kg"] + res.extra.get("payload_kg", 0.0)) * system.gravity
    return float((res.M / np.atleast_1d(weight)[:, None]).min() * 1e3)


@pytest.mark.parametrize("margin", [Margin("alpha_hat", 0.0), Margin("mm", 10.0), Margin("alpha_hat", 0.1)])
def test_safe_time_scale_with_a_moving_platform_and_payloads_matches_bisection(roberta, reference, margin):
    traj = moving_with_payload(0.3)
    adv = advise_speed(roberta, reference, traj, margin)
    a_nom = adv.alpha_nom if margin.needs_nominal else 0.0
    assert held_margin(roberta, reference, traj, margin, a_nom) < margin.value  # unsafe as given

    def safe(s):
        return held_margin(roberta, reference, retime(traj, s), margin, a_nom) >= margin.value

    s_bis = bisect(safe, 1.0, 20.0)
    assert adv.min_time_scale == pytest.approx(s_bis, rel=1e-6, abs=1e-6)
    touched = held_margin(roberta, reference, retime(traj, adv.min_time_scale), margin, a_nom)
    assert touched == pytest.approx(margin.value, abs=1e-9)
    # the platform and the payload matter: without them the answer differs
    plain = advise_speed(roberta, reference, quintic_q1(0.3, samples=301), margin)
    assert abs(plain.min_time_scale - adv.min_time_scale) > 1e-3


def test_retime_scales_the_platform_path_and_the_payload_times(tmp_path, roberta, reference):
    traj = moving_with_payload(0.4, samples=101)
    slow = retime(traj, 2.0)
    np.testing.assert_array_equal(slow.platform.values, traj.platform.values)
    (p,) = slow.payloads
    assert (p.t_grasp, p.t_release) == pytest.approx((0.16, 0.56))
    path = tmp_path / "slow.csv"
    write_trajectory(path, slow)
    back = read_trajectory(path, n_joints=6)
    np.testing.assert_array_equal(back.platform.values, slow.platform.values)
    a, b = analyze(roberta, reference, back), analyze(roberta, reference, slow)
    np.testing.assert_allclose(a.M, b.M, rtol=0, atol=1e-9)


@pytest.mark.parametrize("margin", [Margin("alpha_hat", 0.0), Margin("mm", 15.0)])
def test_payload_with_a_moving_platform_matches_bisection(roberta, reference, margin):
    traj = moving_with_payload(2.0)
    com = np.array([0.02, -0.01, 0.08])
    adv = advise_payload(roberta, reference, traj, com, margin)
    assert adv.max_payload_kg is not None

    def unsafe(m):
        extra = (make_payload(m, com.tolist(), None),) if m > 0 else ()
        return held_margin(roberta, reference, traj, margin, 0.0, extra) < margin.value

    m_bis = bisect(unsafe, 0.0, 200.0)
    assert adv.max_payload_kg == pytest.approx(m_bis, abs=1e-6)


def test_cli_advise_retimes_a_program_with_a_payload_and_a_platform_move(tmp_path, roberta, reference):
    prog = {
        "format": "program",
        "rate_hz": 200.0,
        "start": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        "limits": {"velocity": 20.0, "acceleration": 60.0},
        "moves": [
            {"type": "grasp", "mass": 2.0, "com": [0.0, 0.0, 0.05]},
            {"type": "ptp", "target": [3.0, 0.0, 0.0, 0.0, 0.0, 0.0]},
            {"type": "release"},
            {"type": "platform", "duration": 0.6, "distance": 0.5, "rotation": 0.4},
        ],
    }
    (tmp_path / "p.json").write_text(json.dumps(prog))
    out = tmp_path / "safe.csv"
    r = run_advise(tmp_path / "p.json", "--out-retimed", out)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["analysis"]["verdict"] == "unstable" and doc["min_time_scale"] > 1.0
    assert not any("not applied" in w for w in doc["warnings"])
    back = read_trajectory(out, n_joints=6)
    assert back.platform is not None and len(back.payloads) == 1
    res = analyze(roberta, reference, back)
    assert res.summary["verdict"] == "stable" and res.M.min() >= 0.0
    assert res.summary["payloads"][0]["mass_kg"] == 2.0
