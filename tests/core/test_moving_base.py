"""Moving platform: base wrench against Pinocchio, standstill identity, braking statics."""

from __future__ import annotations

import numpy as np
import pytest

from tipover.core.analysis import AnalysisOptions, analyze
from tipover.core.mechanics.dynamics import base_wrench
from tipover.core.mechanics.platform_motion import PlatformMotion, base_motion
from tipover.core.motion.platform_path import PlatformPath
from tipover.core.motion.readers import from_arrays

from .conftest import pinocchio_twin, random_arm, random_std_params

pin = pytest.importorskip("pinocchio")


def pinocchio_planar(system, p_std, lower: bool = False):
    """World (z up) -> prismatic x -> prismatic y -> revolute z (pose of S_b) -> mount -> arm.

    With ``lower`` the lower subsystem rides on the yaw joint as one body: mass m_L at the
    mass-weighted COM of the bodies, yaw inertia ``drive.yaw_inertia`` about it.
    Returns model, data, the arm's first joint id and the yaw joint id.
    """
    model = pin.Model()
    model.gravity = pin.Motion(np.r_[0.0, 0.0, -system.gravity, 0.0, 0.0, 0.0])
    jx = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "x")
    jy = model.addJoint(jx, pin.JointModelPY(), pin.SE3.Identity(), "y")
    yaw = model.addJoint(jy, pin.JointModelRZ(), pin.SE3.Identity(), "phi")
    if lower:
        m_L = system.body_mass.sum()
        r_G = system.body_mass @ system.body_com_b / m_L
        model.appendBodyToJoint(
            yaw, pin.Inertia(m_L, r_G, np.diag([0.0, 0.0, system.drive.yaw_inertia])), pin.SE3.Identity()
        )
    T_b_0 = pin.SE3(system.R_b_0, system.p_b_0)
    parent, first = yaw, None
    for i, (alpha, d, th0, r) in enumerate(system.dh):
        R = pin.utils.rotate("x", alpha) @ pin.utils.rotate("z", th0)
        placement = pin.SE3(R, np.array([d, -np.sin(alpha) * r, np.cos(alpha) * r]))
        if i == 0:
            placement = T_b_0 * placement
        parent = model.addJoint(parent, pin.JointModelRZ(), placement, f"j{i + 1}")
        first = parent if first is None else first
        Jxx, Jxy, Jxz, Jyy, Jyz, Jzz, sx, sy, sz, m = p_std[i]
        c = np.array([sx, sy, sz]) / m
        J_O = np.array([[Jxx, Jxy, Jxz], [Jxy, Jyy, Jyz], [Jxz, Jyz, Jzz]])
        model.appendBodyToJoint(
            parent, pin.Inertia(m, c, J_O - m * (c @ c * np.eye(3) - np.outer(c, c))), pin.SE3.Identity()
        )
    return model, model.createData(), first, yaw


def pinocchio_planar_wrench(system, model, data, first, pose, vel, acc, q, qd, qdd):
    """Base wrench in S_0 (force the platform exerts on link 1) by RNEA, sample by sample."""
    T_b_0 = pin.SE3(system.R_b_0, system.p_b_0)
    out = np.empty((len(q), 6))
    for k in range(len(q)):
        pin.rnea(model, data, np.r_[pose[k], q[k]], np.r_[vel[k], qd[k]], np.r_[acc[k], qdd[k]])
        f_0 = (T_b_0.inverse() * data.liMi[first]).act(data.f[first])  # S_1 -> S_0
        out[k] = np.r_[f_0.linear, f_0.angular]
    return out


def random_platform_states(rng, N):
    pose = np.column_stack([rng.uniform(-3, 3, (N, 2)), rng.uniform(-np.pi, np.pi, N)])
    vel, acc = rng.normal(0, 1.5, (2, N, 3))
    return pose, vel, acc


def motion_from_states(pose, vel, acc) -> PlatformMotion:
    """PlatformMotion of per-sample world states (x, y, phi and their rates)."""
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])

    def to_b(w):
        return np.column_stack([c * w[:, 0] + s * w[:, 1], -s * w[:, 0] + c * w[:, 1], np.zeros(len(w))])

    v_b = to_b(vel)
    return PlatformMotion(*pose.T, v_b, to_b(acc), vel[:, 2], acc[:, 2], v_b[:, 1], "test states")


@pytest.mark.parametrize("n", [2, 6, 7])
@pytest.mark.parametrize("seed", [0, 1])
def test_moving_base_wrench_equals_pinocchio_planar_rnea(n, seed):
    rng = np.random.default_rng(500 + 10 * n + seed)
    system = random_arm(rng, n)  # random mount rotation and offset p_b_0
    P = random_std_params(rng, n)
    N = 150
    q = rng.uniform(-np.pi, np.pi, (N, n))
    qd, qdd = rng.normal(0, 2.5, (2, N, n))
    pose, vel, acc = random_platform_states(rng, N)
    ours = base_wrench(system, P, q, qd, qdd, base_motion(system, motion_from_states(pose, vel, acc)))
    model, data, first, _ = pinocchio_planar(system, P)
    ref = pinocchio_planar_wrench(system, model, data, first, pose, vel, acc, q, qd, qdd)
    assert np.abs(ours - ref).max() <= 1e-9 * np.abs(ref).max()
    moving = np.abs(ref - base_wrench(system, P, q, qd, qdd)).max()
    assert moving > 1e-2 * np.abs(ref).max()  # the platform motion matters in this test


def circle_path(t, radius, phi_of_t):
    """Drivable arc: heading phi(t), F on a circle of the given radius (l_F = 0)."""
    phi = phi_of_t(t)
    return np.column_stack([radius * np.sin(phi), radius * (1 - np.cos(phi)), phi])


def test_analysis_of_a_driven_arc_matches_pinocchio(roberta, reference):
    """End to end: pose columns -> derivatives -> base wrench; Pinocchio gets exact rates."""
    N, T, R = 801, 2.0, 1.5
    t = np.linspace(0.0, T, N)
    s, ds, dds = t / T, 1 / T, 0.0
    phi = 0.8 * (10 * s**3 - 15 * s**4 + 6 * s**5)
    dphi = 0.8 * (30 * s**2 - 60 * s**3 + 30 * s**4) * ds
    ddphi = 0.8 * (60 * s - 180 * s**2 + 120 * s**3) * ds**2 + dds
    pose = np.column_stack([R * np.sin(phi), R * (1 - np.cos(phi)), phi])
    vel = np.column_stack([R * np.cos(phi) * dphi, R * np.sin(phi) * dphi, dphi])
    acc = np.column_stack(
        [
            R * (np.cos(phi) * ddphi - np.sin(phi) * dphi**2),
            R * (np.sin(phi) * ddphi + np.cos(phi) * dphi**2),
            ddphi,
        ]
    )
    rng = np.random.default_rng(9)
    q = np.tile([0.3, 1.2, 0.9, 0.0, 0.5, 0.0], (N, 1)) + 0.2 * np.sin(np.outer(t, rng.uniform(1, 3, 6)))
    traj = from_arrays(t, q, platform=PlatformPath("pose", pose, "arc"))
    result = analyze(roberta, reference, traj)
    model, data, first, _ = pinocchio_planar(roberta, reference.p_std)
    inner = slice(2, N - 2)  # the 5-point stencils are centred here
    ref = pinocchio_planar_wrench(
        roberta,
        model,
        data,
        first,
        pose[inner],
        vel[inner],
        acc[inner],
        q[inner],
        traj.qd[inner],
        traj.qdd[inner],
    )
    assert np.abs(result.f_base_0[inner] - ref).max() <= 1e-6 * np.abs(ref).max()
    cols = result.columns()
    np.testing.assert_allclose(cols["v"][inner], R * dphi[inner], atol=1e-6)
    np.testing.assert_allclose(cols["omega"][inner], dphi[inner], atol=1e-6)


def test_platform_standing_still_is_the_standing_engine(roberta, reference):
    rng = np.random.default_rng(3)
    N = 200
    t = np.linspace(0, 1, N)
    q = 0.4 * np.sin(np.outer(t, rng.uniform(1, 4, 6)) + rng.uniform(0, 6, 6))
    plain = analyze(roberta, reference, from_arrays(t, q))
    pose = np.tile([1.7, -0.4, 2.5], (N, 1))
    still = analyze(roberta, reference, from_arrays(t, q, platform=PlatformPath("pose", pose, "still")))
    for name in ("f_base_0", "M", "alpha_i", "alpha", "alpha_hat", "critical_edge", "margin_mm"):
        np.testing.assert_array_equal(getattr(still, name), getattr(plain, name), err_msg=name)
    base_cols = plain.columns()
    cols = still.columns()
    assert list(cols)[: len(base_cols)] == list(base_cols)
    assert {"x", "y", "phi", "v", "omega", "tau_l", "tau_r"} <= cols.keys()
    assert not np.any(cols["v"]) and not np.any(cols["a_x"])
    # the wheels hold the platform against the arm's horizontal push: (tau_l + tau_r)/r = f_x
    push_x_b = (plain.f_base_0[:, :3] @ roberta.R_b_0.T)[:, 0]
    r = roberta.drive.wheel_radius
    np.testing.assert_allclose((cols["tau_l"] + cols["tau_r"]) / r, push_x_b, atol=1e-9)
    assert still.summary["msz1"]["min_alpha_hat_minus"] == pytest.approx(
        plain.summary["min_alpha_hat"], rel=1e-12
    )
    assert {k: v for k, v in still.summary.items() if k not in ("platform", "msz1", "assumptions")} == {
        k: v for k, v in plain.summary.items() if k != "assumptions"
    }


def test_yaw_and_shift_of_the_whole_path_change_nothing(roberta, reference):
    N = 301
    t = np.linspace(0, 3, N)
    pose = circle_path(t, 2.0, lambda t: 0.3 * t**2)
    q = np.tile([0.0, 1.0, 1.0, 0.0, 0.0, 0.0], (N, 1))
    a = analyze(roberta, reference, from_arrays(t, q, platform=PlatformPath("pose", pose, "a")))
    c, s = np.cos(1.1), np.sin(1.1)
    moved = np.column_stack(
        [c * pose[:, 0] - s * pose[:, 1] + 4, s * pose[:, 0] + c * pose[:, 1] - 2, pose[:, 2] + 1.1]
    )
    b = analyze(roberta, reference, from_arrays(t, q, platform=PlatformPath("pose", moved, "b")))
    np.testing.assert_allclose(b.M, a.M, rtol=0, atol=1e-9 * np.abs(a.M).max())


def system_com_b(system, p_std, q):
    """Whole-system COM in S_b and total mass, by Pinocchio for the arm and the bodies' COMs."""
    model, data = pinocchio_twin(system, p_std)
    c_0 = pin.centerOfMass(model, data, np.r_[np.zeros(6), 1.0, q])
    m_arm = p_std[:, 9].sum()
    c_arm_b = system.R_b_0 @ c_0 + system.p_b_0
    m = m_arm + system.body_mass.sum()
    return (m_arm * c_arm_b + system.body_mass @ system.body_com_b) / m, m


def braking(decel: float, N: int = 41):
    """From 1 m/s, straight ahead, constant deceleration, stopping after 1/decel s (half shown)."""
    t = np.linspace(0.0, 0.5 / decel, N)
    pose = np.column_stack([t - decel * t**2 / 2, np.zeros(N), np.zeros(N)])
    return t, PlatformPath("pose", pose, f"braking {decel:g}")


def test_braking_tips_forward_at_the_statics_deceleration(roberta, reference):
    q_folded = np.zeros(6)
    com, _ = system_com_b(roberta, reference.p_std, q_folded)
    front = roberta.polygon_b[3:5]  # edge e4, p4 -> p5, the front edge
    assert np.allclose(front[:, 0], front[0, 0])
    height = com[2] - front[0, 2]
    # d'Alembert force M d at the COM against the weight M g about the front edge
    d_star = roberta.gravity * (front[0, 0] - com[0]) / height

    def front_tips(decel: float) -> bool:
        t, path = braking(decel)
        traj = from_arrays(t, np.tile(q_folded, (len(t), 1)), platform=path)
        r = analyze(roberta, reference, traj, AnalysisOptions(nominal=1.0))
        mid = len(t) // 2
        if r.alpha[mid] < 0:
            assert r.critical_edge[mid] == 4
        return bool(r.alpha[mid] < 0)

    decels = d_star * np.arange(0.95, 1.05, 0.001)
    tipping = [d for d in decels if front_tips(d)]
    assert tipping and not front_tips(decels[0])
    assert tipping[0] / d_star == pytest.approx(1.0, abs=0.005)
    assert all(front_tips(d) for d in decels[decels > tipping[0]][::10])
