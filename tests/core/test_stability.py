"""MHS from first principles: statics, payload on an edge, the thesis's §5.4 experiment,
time scaling, invariants."""

from __future__ import annotations

import numpy as np
import pytest

from tipover.core.analysis import AnalysisOptions, analyze
from tipover.core.errors import InputError
from tipover.core.mechanics.dynamics import base_wrench
from tipover.core.mechanics.kinematics import forward_kinematics
from tipover.core.motion.readers import from_arrays
from tipover.core.parameters.parameter_set import with_payload
from tipover.core.stability.mhs import edge_map, edge_moments, mhs

STRETCHED = np.array([0.0, np.pi / 2, np.pi / 2, 0.0, 0.0, 0.0])


def system_com_b(system, p_std, q):
    """Whole-system COM in S_b (N, 3) from the link COMs and the lower bodies: statics only."""
    R, p = forward_kinematics(system, q)
    n = system.n_joints
    ms, m = p_std[:, 6:9], p_std[:, 9]
    first = np.einsum("nkij,kj->ni", R[:, :n], ms) + np.einsum("nki,k->ni", p[:, :n], m)
    arm_com_b = (first / m.sum()) @ system.R_b_0.T + system.p_b_0
    lower = (system.body_com_b * system.body_mass[:, None]).sum(axis=0)
    total = m.sum() + system.lower_mass
    return (arm_com_b * m.sum() + lower) / total, total


def signed_distance_to_edges(system, point_b):
    """Horizontal distance (N, m) of points to each edge line, > 0 inside (clockwise polygon)."""
    a, p = system.edge_unit_b, system.polygon_b
    r = point_b[:, None, :2] - p[None, :, :2]
    return a[None, :, 1] * r[..., 0] - a[None, :, 0] * r[..., 1]


def quintic(T, n=6, samples=2001, joint=0, stroke=np.pi, q0=None):
    t = np.linspace(0.0, T, samples)
    x = t / T
    q = np.zeros((samples, n)) + (0 if q0 is None else q0)
    qd = np.zeros((samples, n))
    qdd = np.zeros((samples, n))
    q[:, joint] += stroke * (10 * x**3 - 15 * x**4 + 6 * x**5)
    qd[:, joint] = stroke * (30 * x**2 - 60 * x**3 + 30 * x**4) / T
    qdd[:, joint] = stroke * (60 * x - 180 * x**2 + 120 * x**3) / T**2
    return t, q, qd, qdd


def test_static_edge_moments_are_weight_times_com_distance(roberta, reference):
    rng = np.random.default_rng(1)
    q = rng.uniform(-np.pi, np.pi, (500, 6))
    z = np.zeros_like(q)
    em = edge_map(roberta, reference.arm_mass)
    M = edge_moments(em, base_wrench(roberta, reference.p_std, q, z, z))
    com, total = system_com_b(roberta, reference.p_std, q)
    expected = total * roberta.gravity * signed_distance_to_edges(roberta, com)
    assert np.abs(M - expected).max() < 1e-10 * np.abs(expected).max()


def test_static_moments_on_random_arm_and_mount():
    from .conftest import random_arm, random_std_params

    rng = np.random.default_rng(2)
    system = random_arm(rng, 5)
    P = random_std_params(rng, 5)
    q = rng.uniform(-np.pi, np.pi, (200, 5))
    z = np.zeros_like(q)
    M = edge_moments(edge_map(system, P[:, 9].sum()), base_wrench(system, P, q, z, z))
    com, total = system_com_b(system, P, q)
    expected = total * system.gravity * signed_distance_to_edges(system, com)
    assert np.abs(M - expected).max() < 1e-10 * np.abs(expected).max()


def test_alpha_changes_sign_where_flange_payload_puts_com_on_front_edge(roberta, reference):
    """Stretched arm pointing forward: the payload mass that brings the system COM to the
    front edge (x_b = 0.20317 m, e4) from the lever rule, then alpha just below/above it."""
    q = STRETCHED[None]
    com, total = system_com_b(roberta, reference.p_std, q)
    _, p = forward_kinematics(roberta, q)
    x_flange = (p[0, -1] @ roberta.R_b_0.T + roberta.p_b_0)[0]
    x_edge = roberta.polygon_b[3, 0]
    m_star = total * (x_edge - com[0, 0]) / (x_flange - x_edge)
    assert 5 < m_star < 30  # a plausible figure, not a copied one
    z = np.zeros((1, 6))

    def alpha_and_edge(mass):
        P = with_payload(reference, roberta, mass, np.zeros(3))
        em = edge_map(roberta, P.arm_mass)
        M = edge_moments(em, base_wrench(roberta, P.p_std, q, z, z))
        _, alpha, crit = mhs(M, em.inertia)
        return alpha[0], crit[0] + 1, M[0]

    a_lo, e_lo, _ = alpha_and_edge(m_star * (1 - 1e-6))
    a_hi, e_hi, _ = alpha_and_edge(m_star * (1 + 1e-6))
    _, _, M_star = alpha_and_edge(m_star)
    assert a_lo > 0 > a_hi
    assert e_lo == e_hi == 4
    assert abs(M_star[3]) < 1e-9 * np.abs(M_star).max()


def test_payload_is_exact_in_grouped_form(roberta, reference):
    rng = np.random.default_rng(3)
    P = with_payload(reference, roberta, 4.2, np.array([0.01, -0.02, 0.05]), np.diag([0.01, 0.02, 0.015]))
    q, qd, qdd = rng.normal(size=(3, 30, 6))
    from tipover.core.mechanics.dynamics import regressor_std

    Yg = P.grouping.regressor(regressor_std(roberta, q, qd, qdd))
    f = base_wrench(roberta, P.p_std, q, qd, qdd)
    assert np.abs(Yg @ P.p_grouped - f).max() < 1e-11 * np.abs(f).max()
    assert P.arm_mass == pytest.approx(reference.arm_mass + 4.2)


@pytest.fixture(scope="module")
def section6(roberta, reference):
    out = {}
    for T in (0.1, 0.2, 0.5, 1.0):
        t, q, qd, qdd = quintic(T)
        out[T] = analyze(roberta, reference, from_arrays(t, q, qd, qdd), AnalysisOptions("first"))
    return out


def test_section_6_pattern_unstable_and_less_so_as_T_grows(section6):
    mins = [section6[T].summary["min_alpha_hat"] for T in (0.1, 0.2, 0.5, 1.0)]
    assert all(m < 0 for m in mins[:3]), mins
    assert mins[0] < mins[1] < mins[2] < mins[3], mins
    assert mins[3] > -0.05  # at T = 1 s the motion is at the border (thesis Fig. 5.5)
    for T in (0.1, 0.2, 0.5, 1.0):
        assert section6[T].summary["verdict"] == ("unstable" if section6[T].alpha.min() < 0 else "stable")


def test_section_6_critical_edges_go_round_clockwise(section6, roberta):
    """As q1 turns 0 -> pi the tipping edge runs e6, e1, e2, ... e5 (clockwise numbering)."""
    r = section6[0.1]
    bad = r.alpha < 0
    seq = r.critical_edge[bad]
    runs = seq[np.concatenate(([True], seq[1:] != seq[:-1]))].tolist()
    start = runs.index(6)
    assert runs[start : start + 6] == [6, 1, 2, 3, 4, 5]
    m = roberta.n_edges
    steps = [(b - a) % m for a, b in zip(runs[start : start + 6], runs[start + 1 : start + 6], strict=False)]
    assert all(s == 1 for s in steps)


def test_section_6_slow_motion_tips_mid_motion_where_speed_peaks(section6):
    r = section6[1.0]
    if r.alpha.min() < 0:
        t_bad = r.t[r.alpha < 0]
        assert 0.3 < t_bad.min() and t_bad.max() < 0.7
    k = int(np.argmin(r.alpha_hat))
    assert 0.3 < r.t[k] < 0.7  # velocity (centripetal load) peaks at T/2, acceleration does not


@pytest.mark.parametrize("s", [0.37, 1.0, 1.7, 4.0])
def test_time_scaling_identity(roberta, reference, s):
    """M_i(s) = S_i + D_i / s^2 for the same path played s times slower (SPEC §2): the split
    of the original motion against the full engine run on the retimed one."""
    from tipover.core.stability.edge_terms import edge_moments_split

    S, D = edge_moments_split(roberta, reference, from_arrays(*quintic(0.3, samples=301)))
    slow = analyze(roberta, reference, from_arrays(*quintic(0.3 * s, samples=301)))
    assert np.abs(slow.M - (S + D / s**2)).max() < 1e-9 * np.abs(slow.M).max()
    assert np.abs(D).max() > 0.1 * np.abs(S).max()  # the dynamic part matters at T = 0.3 s


def test_yaw_of_the_whole_system_changes_no_margin(roberta, reference):
    """Turning arm mount, polygon and bodies together about z_b leaves every M_i unchanged."""
    from tipover.core.frames import rot_z
    from tipover.core.model.system import SystemSpec, system_from_spec

    spec = roberta.spec.model_dump()
    Rz = rot_z(0.7)
    spec["mount"]["R_b_0"] = (Rz @ roberta.R_b_0).tolist()
    spec["platform"]["support_polygon"] = (roberta.polygon_b @ Rz.T).tolist()
    spec["platform"]["bodies"] = [
        dict(b, com=(Rz @ np.array(b["com"])).tolist()) for b in spec["platform"]["bodies"]
    ]
    turned = system_from_spec(SystemSpec.model_validate(spec))
    rng = np.random.default_rng(4)
    q, qd, qdd = rng.normal(size=(3, 100, 6))
    a = edge_moments(edge_map(roberta, reference.arm_mass), base_wrench(roberta, reference.p_std, q, qd, qdd))
    b = edge_moments(edge_map(turned, reference.arm_mass), base_wrench(turned, reference.p_std, q, qd, qdd))
    np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-10)


def test_mhs_definition_on_hand_values():
    M = np.array([[2.0, -3.0, 5.0], [1.0, 2.0, 3.0]])
    inertia = np.array([10.0, 20.0, 30.0])
    alpha_i, alpha, crit = mhs(M, inertia)
    np.testing.assert_allclose(alpha_i, [[20.0, -0.15, 150.0], [10.0, 40.0, 90.0]])
    np.testing.assert_allclose(alpha, [-0.15, 10.0])
    assert crit.tolist() == [1, 0]


def test_nominal_choices_and_bad_nominal(roberta, reference):
    t, q, qd, qdd = quintic(0.5, samples=501)
    traj = from_arrays(t, q, qd, qdd)
    first = analyze(roberta, reference, traj, AnalysisOptions("first"))
    best = analyze(roberta, reference, traj, AnalysisOptions("max"))
    given = analyze(roberta, reference, traj, AnalysisOptions(2.0 * first.alpha[0]))
    assert first.alpha_hat[0] == pytest.approx(1.0)
    assert best.alpha_hat.max() == pytest.approx(1.0)
    np.testing.assert_allclose(given.alpha_hat, first.alpha_hat / 2)
    with pytest.raises(InputError, match="must be > 0"):
        analyze(roberta, reference, traj, AnalysisOptions(-1.0))


def test_summary_intervals_and_margin(section6, roberta, reference):
    r = section6[0.2]
    s = r.summary
    assert s["samples"] == len(r.t) and s["duration_s"] == pytest.approx(0.2)
    assert s["unstable_intervals"], "T = 0.2 s tips"
    for iv in s["unstable_intervals"]:
        inside = (r.t >= iv["t_start"]) & (r.t <= iv["t_end"])
        assert (r.alpha[inside] < 0).all()
        assert set(r.critical_edge[inside].tolist()) == set(iv["edges"])
    assert s["t_min_alpha_hat"] == r.t[np.argmin(r.alpha_hat)]
    weight = (reference.arm_mass + roberta.lower_mass) * roberta.gravity
    k = 123
    assert r.margin_mm[k] == pytest.approx(1000 * r.M[k, r.critical_edge[k] - 1] / weight)


def test_compiled_mhs_equals_numpy_definition(roberta, reference):
    from tipover.core.stability.mhs import mhs_timeline

    rng = np.random.default_rng(11)
    q, qd, qdd = rng.normal(0, 2, (3, 2000, 6))
    f = base_wrench(roberta, reference.p_std, q, qd, qdd)
    em = edge_map(roberta, reference.arm_mass)
    M = edge_moments(em, f)
    alpha_i, alpha, crit = mhs(M, em.inertia)
    tl = mhs_timeline(em, f)
    np.testing.assert_allclose(tl.M, M, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(tl.alpha_i, alpha_i, rtol=1e-13, atol=1e-12)
    np.testing.assert_array_equal(tl.critical, crit)
    assert (alpha < 0).any() and (alpha > 0).any()  # both branches of beta_i exercised
