"""Base wrench against Pinocchio, the regressor against the kernel, the groupings' exactness."""

from __future__ import annotations

import numpy as np
import pytest

from tipover.core.mechanics.dynamics import base_wrench, regressor_std
from tipover.core.mechanics.kinematics import BaseMotion
from tipover.core.parameters.grouping import exactness_residual, numeric_grouping, table_3_4

from .conftest import pinocchio_twin, random_arm, random_std_params

pin = pytest.importorskip("pinocchio")


def pinocchio_base_wrench(model, data, q, qd, qdd, w0=None, dw0=None, a0=None):
    """First six entries of free-flyer RNEA, sample by sample (base linear velocity zero)."""
    N = len(q)
    out = np.empty((N, 6))
    for k in range(N):
        base_v = np.r_[0.0, 0.0, 0.0, w0[k] if w0 is not None else np.zeros(3)]
        base_a = np.r_[a0[k] if a0 is not None else np.zeros(3), dw0[k] if dw0 is not None else np.zeros(3)]
        qp = np.r_[0, 0, 0, 0, 0, 0, 1.0, q[k]]
        out[k] = pin.rnea(model, data, qp, np.r_[base_v, qd[k]], np.r_[base_a, qdd[k]])[:6]
    return out


@pytest.mark.parametrize("n", [1, 3, 6, 7])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fixed_base_wrench_equals_pinocchio(n, seed):
    rng = np.random.default_rng(100 * n + seed)
    system = random_arm(rng, n)
    P = random_std_params(rng, n)
    q = rng.uniform(-np.pi, np.pi, (200, n))
    qd, qdd = rng.normal(0, 3, (2, 200, n))
    ours = base_wrench(system, P, q, qd, qdd)
    model, data = pinocchio_twin(system, P)
    ref = pinocchio_base_wrench(model, data, q, qd, qdd)
    assert np.abs(ours - ref).max() <= 1e-9 * np.abs(ref).max()


@pytest.mark.parametrize("seed", [3, 4])
def test_moving_base_wrench_equals_pinocchio(seed):
    rng = np.random.default_rng(seed)
    system = random_arm(rng, 6)
    P = random_std_params(rng, 6)
    N = 100
    q = rng.uniform(-np.pi, np.pi, (N, 6))
    qd, qdd = rng.normal(0, 3, (2, N, 6))
    w0, dw0, a0 = rng.normal(0, 1.5, (3, N, 3))
    ours = base_wrench(system, P, q, qd, qdd, BaseMotion(w0, dw0, a0))
    model, data = pinocchio_twin(system, P)
    ref = pinocchio_base_wrench(model, data, q, qd, qdd, w0, dw0, a0)
    assert np.abs(ours - ref).max() <= 1e-9 * np.abs(ref).max()


def test_roberta_reference_against_pinocchio(roberta, reference):
    rng = np.random.default_rng(5)
    q = rng.uniform(-np.pi, np.pi, (300, 6))
    qd, qdd = rng.normal(0, 2, (2, 300, 6))
    model, data = pinocchio_twin(roberta, reference.p_std)
    ref = pinocchio_base_wrench(model, data, q, qd, qdd)
    ours = base_wrench(roberta, reference.p_std, q, qd, qdd)
    assert np.abs(ours - ref).max() <= 1e-9 * np.abs(ref).max()
    # the static sum of the arm's weight (SPEC §2): f_z = -m_arm g in S_0 at rest
    rest = base_wrench(roberta, reference.p_std, q[:5], 0 * q[:5], 0 * q[:5])
    np.testing.assert_allclose(rest[:, 2], -reference.arm_mass * 9.81, rtol=1e-12)


def test_batched_equals_single_samples(roberta, reference):
    rng = np.random.default_rng(6)
    q, qd, qdd = rng.normal(size=(3, 50, 6))
    batch = base_wrench(roberta, reference.p_std, q, qd, qdd)
    single = np.vstack([base_wrench(roberta, reference.p_std, q[k], qd[k], qdd[k]) for k in range(50)])
    np.testing.assert_array_equal(batch, single)


def test_kernel_equals_numpy_regressor_on_random_arms():
    rng = np.random.default_rng(7)
    for n in (2, 5, 6):
        system = random_arm(rng, n)
        P = random_std_params(rng, n)
        q, qd, qdd = rng.normal(size=(3, 40, n))
        w0, dw0, a0 = rng.normal(size=(3, 40, 3))
        base = BaseMotion(w0, dw0, a0)
        Y = regressor_std(system, q, qd, qdd, base)
        f = base_wrench(system, P, q, qd, qdd, base)
        assert np.abs(Y @ P.ravel() - f).max() <= 1e-12 * np.abs(f).max()


def test_table_3_4_is_exact_and_a_wrong_coefficient_is_caught(roberta):
    g = table_3_4(roberta)
    assert g.G.shape == (41, 60)
    assert np.linalg.matrix_rank(g.G) == 41
    assert exactness_residual(roberta, g) < 1e-12
    broken = type(g)(g.names, g.G.copy(), g.kind)
    broken.G[g.names.index("msyR3"), 10 * 3 + 8] = -0.9  # msz4 coefficient -1 -> -0.9
    assert exactness_residual(roberta, broken) > 1e-3


def test_wrench_regressor_rank_is_41_and_unseen_parameters(roberta):
    rng = np.random.default_rng(8)
    q = rng.uniform(-np.pi, np.pi, (150, 6))
    qd, qdd = rng.normal(0, 2, (2, 150, 6))
    Y = regressor_std(roberta, q, qd, qdd).reshape(-1, 60)
    assert np.linalg.matrix_rank(Y, tol=1e-9 * np.abs(Y).max()) == 41
    # Jxx1, Jxy1, Jyy1, msz1 have no effect on a fixed-base wrench (SPEC §3)
    unseen = [0, 1, 3, 8]
    assert np.abs(Y[:, unseen]).max() < 1e-12


def test_grouped_regressor_columns_3_and_11(roberta):
    """SPEC §3: column 3 = [0,0,0,0,0,q1dd]; column 11 = [0,0,0, q2dd s1 + q1d q2d c1,
    q1d q2d s1 - q2dd c1, 0]."""
    rng = np.random.default_rng(9)
    q, qd, qdd = rng.normal(size=(3, 30, 6))
    Wf = table_3_4(roberta).regressor(regressor_std(roberta, q, qd, qdd))
    s1, c1 = np.sin(q[:, 0]), np.cos(q[:, 0])
    col3 = np.zeros((30, 6))
    col3[:, 5] = qdd[:, 0]
    col11 = np.zeros((30, 6))
    col11[:, 3] = qdd[:, 1] * s1 + qd[:, 0] * qd[:, 1] * c1
    col11[:, 4] = qd[:, 0] * qd[:, 1] * s1 - qdd[:, 1] * c1
    np.testing.assert_allclose(Wf[:, :, 2], col3, atol=1e-12)
    np.testing.assert_allclose(Wf[:, :, 10], col11, atol=1e-12)


@pytest.mark.parametrize("n", [3, 6])
def test_numeric_grouping_of_random_arm_is_exact(n):
    rng = np.random.default_rng(20 + n)
    system = random_arm(rng, n)
    g = numeric_grouping(system)
    assert exactness_residual(system, g, seed=99) < 1e-9
    P = random_std_params(rng, n)
    q, qd, qdd = rng.normal(size=(3, 20, n))
    Yg = g.regressor(regressor_std(system, q, qd, qdd))
    f = base_wrench(system, P, q, qd, qdd)
    assert np.abs(Yg @ g.group(P) - f).max() <= 1e-9 * np.abs(f).max()


def test_shape_errors_say_what_was_expected(roberta, reference):
    with pytest.raises(ValueError, match=r"expected `q` of shape \(N, 6\), got \(4, 5\)"):
        base_wrench(roberta, reference.p_std, np.zeros((4, 5)), np.zeros((4, 5)), np.zeros((4, 5)))
