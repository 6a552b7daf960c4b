"""The compiled engine (core/native/, core/engine.py): its SIMD lanes, its threads, its sincos, and
its fused MHS and centre of mass against numpy written independently of it (the base wrench
itself is checked against Pinocchio in test_tree_dynamics.py and test_urdf_dynamics.py)."""

from __future__ import annotations

import numpy as np
import pytest

from tipover.core import engine
from tipover.core.mechanics.dynamics import base_wrench, compiled_com_b, regressor_std
from tipover.core.stability.criteria import system_com_b
from tipover.core.stability.mhs import arm_timeline, edge_map, edge_moments, mhs, mhs_timeline


def _motion(n: int, N: int, seed: int = 0, scale: float = np.pi):
    rng = np.random.default_rng(seed)
    return rng.uniform(-scale, scale, (N, n)), rng.normal(0, 2.0, (N, n)), rng.normal(0, 5.0, (N, n))


@pytest.fixture
def threads_restored():
    yield
    engine._threads = None


@pytest.mark.parametrize("scale", [1e-9, 1.0, 30.0, 1e4, 2e5])
def test_sincos_within_one_ulp_of_libm(scale):
    rng = np.random.default_rng(int(scale) + 1)
    x = np.r_[rng.uniform(-scale, scale, 4001), 0.0, -0.0, np.pi / 4, -np.pi / 2, 3 * np.pi / 4]
    s, c = engine.sincos(x)
    assert np.abs(s - np.sin(x)).max() <= 2.3e-16
    assert np.abs(c - np.cos(x)).max() <= 2.3e-16


@pytest.mark.parametrize("N", [1, 3, 4, 5, 40_003])
def test_thread_counts_and_ranges_give_the_same_bits(roberta, reference, threads_restored, N):
    q, qd, qdd = _motion(6, N, seed=N)
    em = edge_map(roberta, reference.arm_mass)
    runs = []
    for t in (1, 2, 3, 8):
        engine.set_threads(t)
        runs.append(arm_timeline(roberta, reference.p_std, em, q, qd, qdd))
    f0, tl0 = runs[0]
    for f, tl in runs[1:]:
        assert np.array_equal(f, f0)
        for name in ("M", "alpha_i", "alpha", "critical", "margin_mm"):
            assert np.array_equal(getattr(tl, name), getattr(tl0, name)), name


def test_ranges_cover_the_samples_once_in_blocks_of_four():
    for N in (0, 1, 7, 16384, 50_001, 1_000_003):
        for t in (1, 2, 3, 7):
            parts = engine.ranges(N, t)
            covered = [k for a, b in parts for k in range(a, b)] if N < 60_000 else None
            if covered is not None:
                assert covered == list(range(N))
            assert all(a % 4 == 0 for a, _ in parts)
            assert len(parts) <= max(1, N // engine.MIN_PER_THREAD)


def test_no_samples_no_work(roberta, reference):
    f = base_wrench(roberta, reference.p_std, np.zeros((0, 6)), np.zeros((0, 6)), np.zeros((0, 6)))
    assert f.shape == (0, 6)


def test_a_sample_gives_the_same_bits_in_any_lane(roberta, reference):
    """Shifting the samples by one moves each into another SIMD lane and block."""
    q, qd, qdd = _motion(6, 1001, seed=3)
    f = base_wrench(roberta, reference.p_std, q, qd, qdd)
    for shift in (1, 2, 3):
        g = base_wrench(roberta, reference.p_std, q[shift:], qd[shift:], qdd[shift:])
        assert np.array_equal(g, f[shift:])
    one = np.array(
        [
            base_wrench(roberta, reference.p_std, q[k : k + 1], qd[k : k + 1], qdd[k : k + 1])[0]
            for k in range(9)
        ]
    )
    assert np.array_equal(one, f[:9])


def test_fused_mhs_equals_numpy_edge_moments_and_mhs(roberta, reference):
    q, qd, qdd = _motion(6, 5003, seed=4)
    em = edge_map(roberta, reference.arm_mass)
    f, tl = arm_timeline(roberta, reference.p_std, em, q, qd, qdd)
    M = edge_moments(em, f)
    alpha_i, alpha, crit = mhs(M, em.inertia)
    assert np.allclose(tl.M, M, rtol=1e-14, atol=1e-12)
    assert np.allclose(tl.alpha_i, alpha_i, rtol=1e-14, atol=1e-12)
    assert np.array_equal(tl.critical, crit)
    assert np.allclose(tl.alpha, alpha, rtol=1e-14, atol=1e-12)
    assert np.allclose(tl.margin_mm, np.take_along_axis(M, crit[:, None], 1)[:, 0] * 1000 / em.total_weight)
    # and the MHS of a given wrench (the payload path) is the fused one bit for bit
    tl2 = mhs_timeline(em, f)
    for name in ("M", "alpha_i", "alpha", "critical", "margin_mm"):
        assert np.array_equal(getattr(tl2, name), getattr(tl, name)), name


def test_wrench_equals_the_numpy_regressor_beyond_the_fast_sincos_range(roberta, reference):
    """|q| >= 1e5 rad and a NaN go to libm's sin/cos: the wrench still equals the regressor's."""
    q, qd, qdd = _motion(6, 23, seed=5)
    q[3, 2], q[8, 0], q[9, 5] = 3.0e5, -1.0e6, 2.0e5 + 0.25
    f = base_wrench(roberta, reference.p_std, q, qd, qdd)
    Y = regressor_std(roberta, q, qd, qdd)
    ref = Y @ reference.p_std.ravel()
    assert np.allclose(f, ref, rtol=1e-11, atol=1e-9 * np.abs(ref).max())
    q[4, 1] = np.nan
    f = base_wrench(roberta, reference.p_std, q, qd, qdd)
    assert np.isnan(f[4]).all() and np.isfinite(np.delete(f, 4, axis=0)).all()


def test_compiled_com_equals_numpy_forward_kinematics(roberta, reference):
    q, _, _ = _motion(6, 1003, seed=6)
    com = compiled_com_b(roberta, reference.p_std, q, np.zeros((1, 3)), np.zeros(1))
    assert np.allclose(com, system_com_b(roberta, reference.p_std, q), rtol=0, atol=1e-14)


def test_shapes_are_checked(roberta, reference):
    q, qd, qdd = _motion(6, 8)
    with pytest.raises(ValueError, match=r"expected `p_std` of shape \(6, 10\)"):
        base_wrench(roberta, reference.p_std[:5], q, qd, qdd)
    em = edge_map(roberta, reference.arm_mass)
    with pytest.raises(ValueError, match="expected `lower` of shape"):
        arm_timeline(roberta, reference.p_std, em, q, qd, qdd, lower=np.zeros((3, em.H.shape[0])))
    with pytest.raises(ValueError, match="C-contiguous"):
        engine.ptr(np.zeros((4, 4))[:, ::2])
    with pytest.raises(ValueError, match="threads must be >= 1"):
        engine.set_threads(0)


def test_column_extremes_equal_numpy():
    x = np.random.default_rng(7).normal(size=(1001, 7))
    x[5, 2], x[9, 4] = -1e300, np.inf
    lo, hi = engine.column_extremes(x)
    assert np.array_equal(lo, x.min(axis=0)) and np.array_equal(hi, x.max(axis=0))
    lo, hi = engine.column_extremes(x[:1])
    assert np.array_equal(lo, x[0]) and np.array_equal(hi, x[0])
    with pytest.raises(ValueError, match="expected x of shape"):
        engine.column_extremes(np.zeros((0, 3)))
