"""Payloads: lever-rule statics, grasp/release samples, moving-base Pinocchio check, inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tipover.core.analysis import AnalysisOptions, analyze
from tipover.core.errors import InputError
from tipover.core.mechanics.dynamics import base_wrench
from tipover.core.mechanics.payload_wrench import payload_wrench
from tipover.core.mechanics.platform_motion import base_motion
from tipover.core.model.payload import make_payload, parse_payload_option
from tipover.core.motion.readers import from_arrays, read_trajectory
from tipover.core.parameters.parameter_set import with_payload

from .conftest import pinocchio_twin, random_arm, random_std_params
from .test_moving_base import motion_from_states, random_platform_states, system_com_b

pin = pytest.importorskip("pinocchio")

STRETCHED = np.array([0.0, np.pi / 2, np.pi / 2, 0.0, 0.0, 0.0])


def flange_b(system, p_std, q):
    """Flange origin in S_b, by Pinocchio placements and the flange's MDH row."""
    model, data = pinocchio_twin(system, p_std)
    pin.forwardKinematics(model, data, np.r_[np.zeros(6), 1.0, q])
    alpha, d, _, r = system.flange
    p_0 = data.oMi[model.njoints - 1].act(np.array([d, -np.sin(alpha) * r, np.cos(alpha) * r]))
    return system.R_b_0 @ p_0 + system.p_b_0


def static(q, N=5):
    return from_arrays(np.linspace(0, 1, N), np.tile(q, (N, 1)))


def test_alpha_is_zero_at_the_lever_rule_payload(roberta, reference):
    com, m_sys = system_com_b(roberta, reference.p_std, STRETCHED)
    x_fl = flange_b(roberta, reference.p_std, STRETCHED)[0]
    x_edge = roberta.polygon_b[3, 0]  # front edge e4
    m_star = m_sys * (x_edge - com[0]) / (x_fl - x_edge)  # system COM on the edge
    assert 5 < m_star < 30

    def front_moment(mass):
        opts = AnalysisOptions(nominal=1.0, payloads=(make_payload(mass, [0, 0, 0], t_grasp=0.0),))
        r = analyze(roberta, reference, static(STRETCHED), opts)
        return r.M[:, 3], r.alpha

    M, alpha = front_moment(m_star)
    assert np.abs(M).max() < 1e-9 * m_sys * roberta.gravity
    assert np.abs(alpha).max() < 1e-6
    assert (front_moment(0.99 * m_star)[1] > 0).all()
    assert (front_moment(1.01 * m_star)[1] < 0).all()


def test_grasp_and_release_step_at_the_right_samples(roberta, reference):
    N = 101
    t = np.arange(N) * 0.01
    traj = from_arrays(t, np.tile(STRETCHED, (N, 1)))
    m = 3.0
    opts = AnalysisOptions(payloads=(make_payload(m, [0, 0, 0.05], t_grasp=0.305, t_release=0.705),))
    held = analyze(roberta, reference, traj, opts)
    plain = analyze(roberta, reference, traj)
    idx = np.flatnonzero(held.columns()["payload_kg"])
    np.testing.assert_array_equal(idx, np.arange(31, 71))  # 0.31 s .. 0.70 s
    df = held.f_base_0 - plain.f_base_0
    assert not df[:31].any() and not df[71:].any()
    # held and still: the payload adds its weight, -m g_0 in S_0
    np.testing.assert_allclose(df[idx, :3], np.tile(-m * roberta.g_0, (len(idx), 1)), atol=1e-9)
    assert np.all(np.diff(held.alpha[30:32]) < 0) and np.all(np.diff(held.alpha[70:72]) > 0)
    assert held.summary["payloads"][0]["samples_held"] == 40
    assert "payload_kg" not in plain.columns()


def test_payload_over_the_whole_trajectory_equals_with_payload(roberta, reference):
    rng = np.random.default_rng(4)
    N = 120
    t = np.linspace(0, 1.2, N)
    q = 0.5 * np.sin(np.outer(t, rng.uniform(1, 4, 6)))
    inertia = np.array([[0.02, 0.001, 0.0], [0.001, 0.03, 0.002], [0.0, 0.002, 0.025]])
    payload = make_payload(2.5, [0.01, -0.02, 0.06], inertia, t_grasp=-1.0)
    a = analyze(roberta, reference, from_arrays(t, q), AnalysisOptions(payloads=(payload,)))
    P = with_payload(reference, roberta, 2.5, np.array([0.01, -0.02, 0.06]), inertia)
    b = analyze(roberta, P, from_arrays(t, q))
    np.testing.assert_allclose(a.f_base_0, b.f_base_0, rtol=0, atol=1e-10 * np.abs(b.f_base_0).max())


@pytest.mark.parametrize("seed", [0, 1])
def test_payload_on_a_moving_base_equals_pinocchio(seed):
    rng = np.random.default_rng(70 + seed)
    system = random_arm(rng, 6)
    P = random_std_params(rng, 6)
    N = 60
    q = rng.uniform(-np.pi, np.pi, (N, 6))
    qd, qdd = rng.normal(0, 2.0, (2, N, 6))
    pose, vel, acc = random_platform_states(rng, N)
    base = base_motion(system, motion_from_states(pose, vel, acc))
    a, b, c = rng.uniform(0.05, 0.3, 3)  # a 4 kg box, randomly turned
    R, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    I_G = R @ np.diag([b * b + c * c, a * a + c * c, a * a + b * b]) * 4.0 / 12 @ R.T
    com_e = rng.uniform(-0.1, 0.1, 3)
    t = np.linspace(0, 1, N)
    payload = make_payload(4.0, com_e, I_G, t_grasp=0.0)
    ours = base_wrench(system, P, q, qd, qdd, base) + payload_wrench(system, [payload], t, q, qd, qdd, base)
    # Pinocchio: the payload as a second body on the last joint, placed by the flange row
    model, data = pinocchio_twin(system, P)
    alpha, d, th0, r = system.flange
    R_n_e = pin.utils.rotate("x", alpha) @ pin.utils.rotate("z", th0)
    T_n_e = pin.SE3(R_n_e, np.array([d, -np.sin(alpha) * r, np.cos(alpha) * r]))
    model.appendBodyToJoint(model.njoints - 1, pin.Inertia(4.0, com_e, I_G), T_n_e)
    data = model.createData()
    ref = np.empty((N, 6))
    for k in range(N):
        w0, dw0, a0 = base.omega_0[k], base.domega_0[k], base.a_0[k]
        qp = np.r_[0, 0, 0, 0, 0, 0, 1.0, q[k]]
        ref[k] = pin.rnea(model, data, qp, np.r_[0, 0, 0, w0, qd[k]], np.r_[a0, dw0, qdd[k]])[:6]
    assert np.abs(ours - ref).max() <= 1e-9 * np.abs(ref).max()


def test_csv_payload_columns_make_one_payload_per_run(roberta):
    lines = ["t,q1,q2,q3,q4,q5,q6,payload_mass,payload_x,payload_y,payload_z"]
    masses = [0, 0, 2, 2, 2, 0, 0, 5, 5, 5]
    for i, m in enumerate(masses):
        lines.append(f"{i * 0.1:.1f},0,1.5,1.5,0,0,0,{m},0,0,{0.1 if m else 0}")
    traj = read_trajectory(("\n".join(lines) + "\n").encode(), n_joints=6)
    assert [(p.mass, p.t_grasp, p.t_release) for p in traj.payloads] == [
        (2.0, 0.2, 0.5),
        (5.0, 0.7, math.inf),
    ]
    t = traj.t
    held = sum(p.mass * p.held(t) for p in traj.payloads)
    np.testing.assert_array_equal(held, masses)


def test_json_payloads_and_cli_option():
    doc = {
        "joint_names": [f"j{i}" for i in range(1, 7)],
        "points": [
            {"positions": [0.0] * 6, "time_from_start": {"sec": 0, "nanosec": k * 10**8}} for k in range(5)
        ],
        "payloads": [{"mass": 1.5, "com": [0, 0, 0.1], "t_grasp": 0.1, "t_release": 0.3}],
    }
    import json

    traj = read_trajectory(json.dumps(doc).encode(), n_joints=6)
    (p,) = traj.payloads
    assert (p.mass, p.com_e, p.t_grasp, p.t_release) == (1.5, (0.0, 0.0, 0.1), 0.1, 0.3)
    assert parse_payload_option("1.5,0,0,0.1,0.1,0.3") == p
    assert parse_payload_option("2,0,0,0,1").t_release == math.inf


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"mass": -1.0, "com_e": [0, 0, 0]}, "must be positive"),
        ({"mass": 1.0, "com_e": [0, 0, 0], "t_grasp": 2.0, "t_release": 1.0}, "not after its grasp"),
        ({"mass": 1.0, "com_e": [0, 0, 0], "inertia_e": np.diag([1.0, 0.1, 0.1])}, "not physical"),
        ({"mass": 1.0, "com_e": [0, 0]}, "3 finite numbers"),
    ],
)
def test_bad_payloads_are_rejected(kwargs, needle):
    with pytest.raises(InputError) as err:
        make_payload(**kwargs, field="payloads[0]")
    assert needle in err.value.message and err.value.field == "payloads[0]"
