"""The compiled edge-moment variance (core/native/variance.c ``tipover_variance``, through
core.stability.edge_variance): its threads and SIMD lanes, and its values against numpy written
independently of it, ``Var M_e = a_e^T C_std a_e`` with ``a_e = (H Y_std)_e`` from the numpy
regressor, on the Roberta, random trees and TIAGo (tests/core/test_uncertainty.py and
test_tree_dynamics.py check it against the per-direction base-wrench passes too)."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from tipover.core import engine
from tipover.core.mechanics.dynamics import regressor_std
from tipover.core.mechanics.kinematics import BaseMotion
from tipover.core.model.system import RobotSystem, load_system
from tipover.core.parameters.grouping import grouping_for
from tipover.core.stability.edge_variance import covariance_factor, edge_moment_variance
from tipover.core.stability.mhs import edge_map

from .tree_twins import random_tree_system


def _motion(n: int, N: int, seed: int = 0) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, (N, n)), rng.normal(0, 2.0, (N, n)), rng.normal(0, 5.0, (N, n))


def _dense_covariance(n_bodies: int, seed: int, rank: int | None = None) -> np.ndarray:
    """A random covariance (10 nb x 10 nb, standard parameters, SI units squared), full rank or
    of the given rank."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(10 * n_bodies, rank or 10 * n_bodies))
    return A @ A.T * 1e-4


def _numpy_variance(system, H, C_std, q, qd, qdd, base=None):  # type: ignore[no-untyped-def]
    """Var M_e = a_e^T C_std a_e, a_e = (H Y_std)_e: numpy, no factor, no grouping."""
    a = np.einsum("mj,njc->nmc", H, regressor_std(system, q, qd, qdd, base))
    return np.einsum("nmc,cd,nmd->nm", a, C_std, a)


@cache
def _tiago() -> RobotSystem:
    from tipover.core.model.urdf import system_from_urdf

    from .urdf_cases import SHARE, TIAGO_CONTACTS, TIAGO_NO_HAND

    return load_system(system_from_urdf(TIAGO_NO_HAND, contacts=TIAGO_CONTACTS, package_dirs=[SHARE]))


@pytest.fixture
def threads_restored():
    yield
    engine._threads = None


def _roberta_case(roberta, reference, fixed: bool = True):  # type: ignore[no-untyped-def]
    H = edge_map(roberta, reference.arm_mass).H
    C = _dense_covariance(roberta.n_bodies, seed=1)
    return H, C, covariance_factor(reference.grouping, C, fixed_base=fixed)


@pytest.mark.parametrize("N", [1, 5, 40_003, 70_001])
def test_thread_counts_give_the_same_bits(roberta, reference, threads_restored, N):
    H, _, factor = _roberta_case(roberta, reference)
    q, qd, qdd = _motion(6, N, seed=N)
    runs = []
    for t in (1, 2, 3, 8):
        engine.set_threads(t)
        runs.append(edge_moment_variance(roberta, H, factor, q, qd, qdd))
    for other in runs[1:]:
        assert np.array_equal(other, runs[0])


@pytest.mark.parametrize("fixed", [True, False])
def test_a_sample_gives_the_same_bits_in_any_lane(roberta, reference, fixed):
    """Shifting the samples by one moves each into another SIMD lane and block."""
    H, _, factor = _roberta_case(roberta, reference, fixed)
    q, qd, qdd = _motion(6, 1001, seed=3)
    base = None if fixed else BaseMotion(*np.random.default_rng(4).normal(size=(3, 1001, 3)))
    var = edge_moment_variance(roberta, H, factor, q, qd, qdd, base)
    for shift in (1, 2, 3):
        moved = (
            None
            if base is None
            else BaseMotion(*(x[shift:] for x in (base.omega_0, base.domega_0, base.a_0)))
        )
        got = edge_moment_variance(roberta, H, factor, q[shift:], qd[shift:], qdd[shift:], moved)
        assert np.array_equal(got, var[shift:])
    for k in range(5):
        one = (
            None
            if base is None
            else BaseMotion(*(x[k : k + 1] for x in (base.omega_0, base.domega_0, base.a_0)))
        )
        got = edge_moment_variance(roberta, H, factor, q[k : k + 1], qd[k : k + 1], qdd[k : k + 1], one)
        assert np.array_equal(got[0], var[k])


@pytest.mark.parametrize("fixed", [True, False])
def test_roberta_equals_numpy_for_a_dense_covariance(roberta, reference, fixed):
    """Grouped coordinates (41, fixed base) and standard ones (60, moving base)."""
    H, C, factor = _roberta_case(roberta, reference, fixed)
    assert factor.K.shape == ((41, 41) if fixed else (60, 60))
    q, qd, qdd = _motion(6, 2003, seed=5)
    base = None if fixed else BaseMotion(*np.random.default_rng(6).normal(size=(3, 2003, 3)))
    got = edge_moment_variance(roberta, H, factor, q, qd, qdd, base)
    want = _numpy_variance(roberta, H, C, q, qd, qdd, base)
    np.testing.assert_allclose(got, want, rtol=1e-11, atol=1e-13 * want.max())


def test_a_low_rank_covariance_and_edges_spanning_the_whole_row_space(roberta, reference):
    """Rank 7 (pivoted Cholesky stops at 7 columns of K); six edge rows of rank 6 (no
    smaller basis: the kernel projects the edges' own rows) and of rank 2."""
    C = _dense_covariance(roberta.n_bodies, seed=8, rank=7)
    factor = covariance_factor(reference.grouping, C, fixed_base=False)
    assert factor.K.shape[1] == 7
    q, qd, qdd = _motion(6, 503, seed=9)
    rng = np.random.default_rng(10)
    for H in (rng.normal(size=(6, 6)), rng.normal(size=(5, 2)) @ rng.normal(size=(2, 6))):
        got = edge_moment_variance(roberta, H, factor, q, qd, qdd)
        want = _numpy_variance(roberta, H, C, q, qd, qdd)
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12 * want.max())
        assert (got >= 0).all()


@pytest.mark.parametrize("seed", range(4))
def test_random_trees_equal_numpy(seed):
    """Branches, prismatic joints, unaligned axes (the bodies' frames map), a mimic joint;
    a fixed base in grouped coordinates and a moving one in standard coordinates."""
    rng = np.random.default_rng(seed)
    system = random_tree_system(rng, int(rng.integers(3, 9)))
    assert system.tree.aligned.any()
    H = edge_map(system, 0.0).H
    C = _dense_covariance(system.n_bodies, seed=seed + 20)
    grouping = grouping_for(system)
    N = 301
    q, qd, qdd = _motion(system.n_joints, N, seed=seed + 30)
    for fixed in (True, False):
        base = None if fixed else BaseMotion(*rng.normal(size=(3, N, 3)))
        factor = covariance_factor(grouping, C, fixed_base=fixed)
        got = edge_moment_variance(system, H, factor, q, qd, qdd, base)
        want = _numpy_variance(system, H, C, q, qd, qdd, base)
        assert want.max() > 1e-6
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-11 * want.max())


def test_tiago_equals_numpy():
    """TIAGo from its URDF (a branched tree: torso, arm, head; held wheels)."""
    system = _tiago()
    H = edge_map(system, 0.0).H
    C = _dense_covariance(system.n_bodies, seed=40)
    factor = covariance_factor(grouping_for(system), C, fixed_base=False)
    q, qd, qdd = _motion(system.n_joints, 203, seed=41)
    got = edge_moment_variance(system, H, factor, q, qd, qdd)
    want = _numpy_variance(system, H, C, q, qd, qdd)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-11 * want.max())


def test_no_coordinate_gives_zero_and_shapes_are_checked(roberta, reference):
    H = edge_map(roberta, reference.arm_mass).H
    q, qd, qdd = _motion(6, 9)
    none = covariance_factor(reference.grouping, np.zeros((60, 60)), fixed_base=True)
    assert np.array_equal(edge_moment_variance(roberta, H, none, q, qd, qdd), np.zeros((9, H.shape[0])))
    _, _, factor = _roberta_case(roberta, reference)
    with pytest.raises(ValueError, match=r"expected H of shape \(m, 6\)"):
        edge_moment_variance(roberta, H[:, :5], factor, q, qd, qdd)
    with pytest.raises(ValueError, match="expected `q` of shape"):
        edge_moment_variance(roberta, H, factor, q[:, :5], qd, qdd)
