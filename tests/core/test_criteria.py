"""Force-Angle and ZMP against statics (Pinocchio's COM), against the MHS edge moments, and
the comparison table."""

from __future__ import annotations

import numpy as np
import pytest

from tests.core.conftest import pinocchio_twin
from tests.core.test_advisor import EXAMPLES, STRETCHED, quintic_q1
from tipover.core.advisor.comparison import compare_criteria
from tipover.core.advisor.payload import advise_payload
from tipover.core.analysis import analyze
from tipover.core.motion.readers import from_arrays, read_trajectory
from tipover.core.parameters.parameter_set import with_payload
from tipover.core.stability.criteria import criteria_timeline, edge_distances_b


def still(q):
    """Static samples: one pose per sample, at rest."""
    q = np.atleast_2d(q)
    N = len(q)
    return from_arrays(np.arange(N) * 0.01, q, np.zeros_like(q), np.zeros_like(q))


def pinocchio_com_b(system, params, q):
    """Whole-system COM in S_b from Pinocchio's centre of mass of the arm (S_0) and the bodies."""
    import pinocchio as pin

    model, data = pinocchio_twin(system, params.p_std)
    out = []
    for qk in q:
        c0 = pin.centerOfMass(model, data, np.r_[0, 0, 0, 0, 0, 0, 1.0, qk])
        first = params.arm_mass * (system.R_b_0 @ c0 + system.p_b_0) + system.body_mass @ system.body_com_b
        out.append(first / (params.arm_mass + system.lower_mass))
    return np.array(out)


@pytest.fixture(scope="module")
def static_poses():
    return np.random.default_rng(5).uniform(-np.pi, np.pi, (40, 6))


def test_static_zmp_is_the_com_projection(roberta, reference, static_poses):
    crit = criteria_timeline(roberta, reference, still(static_poses))
    com = pinocchio_com_b(roberta, reference, static_poses)
    np.testing.assert_allclose(crit.zmp_b, com[:, :2], atol=1e-12)
    np.testing.assert_allclose(crit.com_b, com, atol=1e-12)


def test_static_force_angle_is_the_tilt_angle_times_distance_times_weight(roberta, reference, static_poses):
    """Still system: theta_i = atan(d_i / h) (h the COM height over the ground, d_i its
    horizontal distance to edge i) and beta_i = theta_i d_i W."""
    crit = criteria_timeline(roberta, reference, still(static_poses))
    com = pinocchio_com_b(roberta, reference, static_poses)
    d = edge_distances_b(roberta, com)
    h = com[:, 2:] - roberta.polygon_b[0, 2]
    weight = (reference.arm_mass + roberta.lower_mass) * roberta.gravity
    np.testing.assert_allclose(crit.fa_theta, np.arctan2(d, h), atol=1e-12)
    np.testing.assert_allclose(crit.fa_beta_i, np.arctan2(d, h) * d * weight, atol=1e-9)


def test_force_angle_and_zmp_are_zero_when_the_com_is_over_an_edge(roberta, reference):
    traj = still(np.tile(STRETCHED, (3, 1)))
    m = advise_payload(roberta, reference, traj, (0.0, 0.0, 0.0)).max_payload_kg
    heavy = with_payload(reference, roberta, m, np.zeros(3))
    crit = criteria_timeline(roberta, heavy, traj)
    assert np.all(crit.fa_edge == 4) and np.all(crit.zmp_edge == 4)
    assert np.abs(crit.fa_beta).max() < 1e-9 and np.abs(crit.fa_theta[:, 3]).max() < 1e-12
    assert np.abs(crit.zmp_margin).max() < 1e-12
    assert np.all(np.delete(crit.fa_beta_i, 3, axis=1) > 1.0)
    lighter = criteria_timeline(roberta, with_payload(reference, roberta, m - 0.1, np.zeros(3)), traj)
    heavier = criteria_timeline(roberta, with_payload(reference, roberta, m + 0.1, np.zeros(3)), traj)
    assert np.all(lighter.fa_beta > 0) and np.all(heavier.fa_beta < 0)
    assert np.all(lighter.zmp_margin > 0) and np.all(heavier.zmp_margin < 0)


def test_in_static_cases_all_three_criteria_name_the_same_edge(roberta, reference):
    """Static, the stretched arm pointing in 16 directions with 95 % of its heaviest payload
    (COM near the polygon's boundary): Force-Angle and ZMP always pick the edge nearest the
    COM; MHS weighs the edges by the lower subsystem's inertia, so it must agree wherever the
    nearest edge is nearer than the next by more than the inertia ratio."""
    ratio = roberta.edge_inertia.max() / roberta.edge_inertia.min()
    clear = 0
    for yaw in np.linspace(-np.pi, np.pi, 16, endpoint=False):
        traj = still(np.tile(STRETCHED + np.array([yaw, 0, 0, 0, 0, 0]), (2, 1)))
        m = advise_payload(roberta, reference, traj, (0.0, 0.0, 0.0)).max_payload_kg
        loaded = with_payload(reference, roberta, 0.95 * m, np.zeros(3))
        crit = criteria_timeline(roberta, loaded, traj)
        res = analyze(roberta, loaded, traj)
        d = edge_distances_b(roberta, crit.com_b)[0]
        nearest = int(np.argmin(d)) + 1
        assert crit.fa_edge[0] == crit.zmp_edge[0] == nearest
        first, second = np.sort(d)[:2]
        if second > ratio * first:
            clear += 1
            assert res.critical_edge[0] == nearest
    assert clear >= 8


def test_moving_zmp_distance_equals_edge_moment_over_vertical_force(roberta, reference):
    """Dynamic samples: the geometric ZMP's distance to edge i is M_i / (-F_z), with M_i from
    the MHS engine; and sign(theta_i) = sign(M_i)."""
    rng = np.random.default_rng(8)
    q, qd, qdd = rng.uniform(-np.pi, np.pi, (50, 6)), rng.normal(0, 1.5, (50, 6)), rng.normal(0, 4, (50, 6))
    traj = from_arrays(np.arange(50) * 0.01, q, qd, qdd)
    res = analyze(roberta, reference, traj, None)
    crit = criteria_timeline(roberta, reference, traj, res.f_base_0)
    f_b_z = -(res.f_base_0[:, :3] @ roberta.R_b_0.T)[:, 2]
    Fz = f_b_z - roberta.lower_mass * roberta.gravity
    np.testing.assert_allclose(crit.zmp_distance, res.M / -Fz[:, None], atol=1e-12)
    clear = np.abs(res.M) > 1e-6
    np.testing.assert_array_equal(np.sign(crit.fa_theta[clear]), np.sign(res.M[clear]))


def test_comparison_table_on_the_section_6_experiment(roberta, reference):
    traj = read_trajectory(EXAMPLES / "q1_quintic_T0.5.csv", n_joints=6, joint_names=roberta.joint_names)
    res = analyze(roberta, reference, traj)
    crit = criteria_timeline(roberta, reference, traj, res.f_base_0)
    table = compare_criteria(res, crit)["criteria"]
    t_first = res.summary["unstable_intervals"][0]["t_start"]
    # the three change sign with the edge moments, so they first warn at the same sample
    assert {row["first_warning_t"] for row in table.values()} == {t_first}
    assert table["zmp"]["edge_at_first_warning"] == int(np.argmin(res.M[np.searchsorted(res.t, t_first)])) + 1
    early = compare_criteria(res, crit, warn_fraction=0.5)["criteria"]
    for name in table:
        assert early[name]["first_warning_t"] < t_first
    assert 0.0 <= table["force_angle"]["same_edge_as_mhs_fraction"] <= 1.0


def test_a_slow_motion_never_warns(roberta, reference):
    traj = quintic_q1(3.0)
    res = analyze(roberta, reference, traj)
    table = compare_criteria(res, criteria_timeline(roberta, reference, traj))["criteria"]
    assert all(row["first_warning_t"] is None for row in table.values())


@pytest.mark.parametrize("moving", [False, True])
def test_compiled_criteria_equal_the_numpy_reference(roberta, reference, moving):
    """Random poses and motions, a payload held part of the time, standing or moving platform:
    the compiled pass equals the readable numpy functions of core.stability.criteria."""
    from tipover.core.analysis import AnalysisOptions
    from tipover.core.mechanics.platform_motion import lower_body_accelerations
    from tipover.core.model.payload import make_payload
    from tipover.core.motion.platform_path import PlatformPath
    from tipover.core.stability.criteria import force_angle, net_wrench_b, system_com_b, zmp_b
    from tipover.core.stability.edge_terms import platform_terms

    rng = np.random.default_rng(8)
    N = 400
    t = np.arange(N) * 1e-2
    q = rng.uniform(-np.pi, np.pi, (N, 6))
    qd, qdd = rng.normal(0, 1.0, (2, N, 6))
    path = None
    if moving:
        x = 0.3 * np.sin(t)
        path = PlatformPath("pose", np.column_stack([x, np.zeros(N), np.zeros(N)]), "test")
    pay = make_payload(3.0, [0.01, 0.02, 0.06], None, 1.0, 3.0)
    traj = from_arrays(t, q, qd, qdd, platform=path, payloads=[pay])
    res = analyze(roberta, reference, traj, AnalysisOptions(nominal=1.0))
    crit = criteria_timeline(roberta, reference, traj, res.f_base_0)
    pm, _, _ = platform_terms(roberta, traj)
    F, N_O = net_wrench_b(
        roberta, res.f_base_0, None if pm is None else lower_body_accelerations(roberta, pm)
    )
    com = system_com_b(roberta, reference.p_std, q, [pay], t)
    theta, beta = force_angle(roberta, F, N_O, com)
    zmp = zmp_b(roberta, F, N_O)
    np.testing.assert_allclose(crit.com_b, com, rtol=0, atol=1e-12)
    np.testing.assert_allclose(crit.zmp_b, zmp, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(crit.zmp_distance, edge_distances_b(roberta, zmp), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(crit.fa_theta, theta, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(crit.fa_beta_i, beta, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(crit.fa_edge, np.argmin(beta, axis=1) + 1)
    assert np.isnan(zmp).any() == np.isnan(crit.zmp_b).any()
    # the payload moves the COM while held, and only then
    bare = system_com_b(roberta, reference.p_std, q)
    held = pay.held(t)
    assert np.abs(com[held] - bare[held]).min() > 0 and np.array_equal(com[~held], bare[~held])
