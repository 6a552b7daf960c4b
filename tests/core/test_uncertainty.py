"""Uncertainty: exact propagation against finite differences of the full engine, a Monte Carlo
of 2^14 (> 10^4) parameter draws (independent path: numpy regressor in grouped form), and the
per-direction base-wrench passes (the former implementation, kept here as a reference)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.core.test_advisor import quintic_q1
from tipover.core.analysis import AnalysisOptions, analyze
from tipover.core.errors import InputError
from tipover.core.mechanics.dynamics import base_wrench, regressor_std
from tipover.core.mechanics.kinematics import BaseMotion
from tipover.core.parameters.covariance import MSZ1_DEFAULT_REL, ParameterCovariance
from tipover.core.parameters.grouping import std_names
from tipover.core.parameters.parameter_set import parameters_from_dict
from tipover.core.stability.mhs import edge_map
from tipover.core.stability.uncertainty import UNCERTAINTY_COLUMNS, edge_moment_std

COV = {
    "names": ["msxR3", "msyR3", "msR"],
    "matrix": [[4e-4, 1e-4, 0.0], [1e-4, 9e-4, -2e-4], [0.0, -2e-4, 1e-3]],
}
STD = {"mR": 0.3, "msxR2": 0.02, "JzzR1": 0.05, "m6": 0.2}


@pytest.fixture(scope="module")
def uncertain(roberta, reference):
    doc = {"format": "wrench", "values": reference.grouped_dict(), "std": STD, "covariance": COV}
    params = parameters_from_dict(doc, roberta)
    return params, params.uncertainty


def per_direction_std(system, params, traj, cov, base=None):
    """sigma of every edge moment from one base-wrench pass per principal direction of the
    covariance (the former implementation: independent of core.stability.edge_variance)."""
    lam, V = np.linalg.eigh(cov.matrix)
    keep = lam > 1e-9 * lam.max()
    directions = np.einsum("kr,kij->rij", V[:, keep] * np.sqrt(lam[keep]), cov.directions)
    H = edge_map(system, params.arm_mass).H
    var = np.zeros((traj.n_samples, H.shape[0]))
    for B in directions:
        dM = base_wrench(system, B, traj.q, traj.qd, traj.qdd, base) @ H.T
        var += dM * dM
    return np.sqrt(var)


def full_covariance(params, seed=3):
    """A random dense covariance over all grouped names (SI units squared)."""
    A = np.random.default_rng(seed).normal(size=(len(params.grouping.names),) * 2)
    return {"names": list(params.grouping.names), "matrix": (A @ A.T * 1e-4).tolist()}


def monte_carlo_M(system, params, cov_doc, std_doc, traj, draws=16_384, seed=1):
    """Edge moments (draws, N, m) for parameters drawn in grouped space, by the numpy regressor.

    Quasi-random (scrambled Sobol) normal draws: the same estimator as plain Monte Carlo with a
    smaller sampling error, so that a 2 % tolerance tests the propagation, not the seed."""
    from scipy.stats import qmc

    g = params.grouping
    names = list(cov_doc["names"]) + list(std_doc)
    C = np.zeros((len(names), len(names)))
    k = len(cov_doc["names"])
    C[:k, :k] = cov_doc["matrix"]
    C[k:, k:] = np.diag(np.square(list(std_doc.values())))
    x = qmc.MultivariateNormalQMC(np.zeros(len(names)), C, seed=seed).random(draws)
    to_grouped = np.zeros((g.G.shape[0], len(names)))  # grouped change per unit of each name
    std_cols = std_names(system.n_joints)
    for j, name in enumerate(names):
        if name in g.names:
            to_grouped[g.names.index(name), j] = 1.0
        else:
            to_grouped[:, j] = g.G[:, std_cols.index(name)]
    p = params.p_grouped[None] + x @ to_grouped.T  # (draws, r)
    em = edge_map(system, params.arm_mass)
    HY = np.einsum("mj,njr->nmr", em.H, g.regressor(regressor_std(system, traj.q, traj.qd, traj.qdd)))
    return np.einsum("nmr,dr->dnm", HY, p) + em.c


def test_loader_reads_std_and_covariance_and_assumes_msz1(uncertain, reference):
    params, cov = uncertain
    assert cov.names == (*COV["names"], *STD, "msz1")
    assert cov.assumed == ("msz1",)
    assert cov.matrix[-1, -1] == pytest.approx((MSZ1_DEFAULT_REL * params.p_std[0, 8]) ** 2)
    np.testing.assert_array_equal(cov.matrix[:3, :3], COV["matrix"])
    assert cov.matrix[3, 3] == STD["mR"] ** 2 and cov.matrix[0, 3] == 0.0
    np.testing.assert_allclose(params.p_grouped, reference.p_grouped, rtol=0, atol=0)


def test_bands_match_a_monte_carlo_of_ten_thousand_draws(roberta, uncertain):
    params, cov = uncertain
    traj = quintic_q1(1.03, samples=121)
    sigma = edge_moment_std(roberta, params, traj, cov)
    M = monte_carlo_M(roberta, params, COV, STD, traj)
    np.testing.assert_allclose(sigma, M.std(axis=0), rtol=0.02)
    res = analyze(roberta, params, traj)
    np.testing.assert_allclose(M.mean(axis=0), res.M, atol=0.02 * sigma.max())


def test_probability_of_tipping_matches_monte_carlo(roberta, uncertain):
    params, _ = uncertain
    traj = quintic_q1(1.03, samples=121)
    res = analyze(roberta, params, traj)
    unc = res.summary["uncertainty"]
    assert res.summary["verdict"] == "stable" and len(unc["intervals"]) == 1  # at risk, not unstable
    iv = unc["intervals"][0]
    assert not iv["nominally_unstable"] and 0.05 < iv["p_tip"] < 0.5
    M = monte_carlo_M(roberta, params, COV, STD, traj)
    k = int(np.searchsorted(traj.t, iv["t_worst"]))
    assert np.mean(M[:, k, iv["edge_worst"] - 1] < 0) == pytest.approx(iv["p_tip"], abs=0.01)
    inside = (traj.t >= iv["t_start"]) & (traj.t <= iv["t_end"])
    p_any = np.mean((M[:, inside] < 0).any(axis=(1, 2)))
    assert iv["p_tip"] - 0.01 <= p_any <= iv["p_tip"] + 0.05  # lower bound, and close
    alpha_hat_mc = (
        np.quantile(
            np.where(M > 0, M * roberta.edge_inertia, M / roberta.edge_inertia).min(axis=2), 0.025, axis=0
        )
        / res.alpha_nom
    )
    assert res.extra["alpha_hat_lo"][k] == pytest.approx(alpha_hat_mc[k], rel=0.02)
    p_mc = np.mean(M[:, k] < 0, axis=0).max()
    assert res.extra["p_tip"][k] == pytest.approx(p_mc, abs=0.01)


def test_propagation_is_exact_against_the_full_engine(roberta, reference):
    """One standard parameter with sigma: sigma_M = sigma |M(p + e) - M(p)| (linearity)."""
    traj = quintic_q1(0.6, samples=51)
    doc = {"format": "standard", "links": reference.p_std.tolist(), "std": {"m6": 0.5}}
    cov = parameters_from_dict(doc, roberta).uncertainty
    assert cov.assumed == ()  # standard parameters given: msz1 is not assumed
    links = reference.p_std.copy()
    links[5, 9] += 1.0
    shifted = parameters_from_dict({"format": "standard", "links": links.tolist()}, roberta)
    dM = analyze(roberta, shifted, traj).M - analyze(roberta, reference, traj).M
    np.testing.assert_allclose(edge_moment_std(roberta, reference, traj, cov), 0.5 * np.abs(dM), atol=1e-9)


def msz1_only(cov):
    k = cov.names.index("msz1")
    return ParameterCovariance(
        ("msz1",), cov.directions[k : k + 1], cov.matrix[k : k + 1, k : k + 1], ("msz1",)
    )


def test_msz1_spread_has_no_effect_on_a_standing_platform_but_on_a_moving_one(roberta, uncertain):
    params, cov = uncertain
    traj = quintic_q1(0.5, samples=51)
    only = msz1_only(cov)
    assert edge_moment_std(roberta, params, traj, only).max() < 1e-9
    rng = np.random.default_rng(4)
    base = BaseMotion(*rng.normal(size=(3, traj.n_samples, 3)))
    moving = edge_moment_std(roberta, params, traj, only, base)
    assert moving.max() > 1e-3
    np.testing.assert_allclose(moving, per_direction_std(roberta, params, traj, only, base), rtol=1e-9)


@pytest.mark.parametrize("moving", [False, True])
def test_compiled_variance_equals_the_per_direction_passes(roberta, reference, moving):
    """Full 41-parameter covariance plus std entries, random samples, fixed and moving base."""
    doc = {"format": "wrench", "values": reference.grouped_dict(), "std": {"m6": 0.3, "Jyy2": 0.01}}
    doc["covariance"] = full_covariance(parameters_from_dict(doc | {"std": None}, roberta))
    params = parameters_from_dict(doc, roberta)
    rng = np.random.default_rng(5)
    N = 2001  # odd: a sample pair cut short at the end
    q = rng.uniform(-np.pi, np.pi, (N, 6))
    qd, qdd = rng.normal(0, 2.0, (2, N, 6))
    from tipover.core.motion.readers import from_arrays

    traj = from_arrays(np.arange(N) * 1e-3, q, qd, qdd)
    base = BaseMotion(*rng.normal(size=(3, N, 3))) if moving else None
    got = edge_moment_std(roberta, params, traj, params.uncertainty, base)
    want = per_direction_std(roberta, params, traj, params.uncertainty, base)
    np.testing.assert_allclose(got, want, rtol=1e-9)


def test_a_file_with_spreads_adds_the_band_and_one_without_does_not(roberta, reference, uncertain):
    traj = quintic_q1(1.03, samples=121)
    plain = analyze(roberta, reference, traj)
    assert not set(UNCERTAINTY_COLUMNS) & set(plain.columns()) and "uncertainty" not in plain.summary
    doc = {"format": "wrench", "values": reference.grouped_dict()}
    no_spread = analyze(roberta, parameters_from_dict(doc, roberta), traj)
    assert list(no_spread.columns()) == list(plain.columns())
    assert set(no_spread.summary) == set(plain.summary)
    params, _ = uncertain
    res = analyze(roberta, params, traj)
    assert list(res.columns()) == [*plain.columns(), *UNCERTAINTY_COLUMNS]
    assert set(res.summary) == {*plain.summary, "uncertainty"}
    lo, hi = res.extra["alpha_hat_lo"], res.extra["alpha_hat_hi"]
    assert np.all(lo <= res.alpha_hat + 1e-12) and np.all(res.alpha_hat <= hi + 1e-12)


def test_band_on_a_moving_platform_with_a_payload(roberta, uncertain):
    """Platform motion and payloads shift M, not sigma; msz1 now has an effect."""
    from tipover.core.model.payload import make_payload
    from tipover.core.motion.platform_path import PlatformPath
    from tipover.core.motion.readers import from_arrays

    params, cov = uncertain
    base = quintic_q1(1.5, samples=151)
    x = 0.5 * (base.q[:, 0] / np.pi)
    path = PlatformPath("pose", np.column_stack([x, np.zeros_like(x), np.zeros_like(x)]), "test")
    traj = from_arrays(base.t, base.q, base.qd, base.qdd, platform=path)
    pay = (make_payload(2.0, [0.0, 0.0, 0.05], None, 0.3, 1.0),)
    res = analyze(roberta, params, traj, AnalysisOptions(payloads=pay))
    from tipover.core.stability.edge_terms import platform_terms

    _, motion, _ = platform_terms(roberta, traj)
    sigma = per_direction_std(roberta, params, traj, cov, motion)
    lo = res.extra["alpha_hat_lo"]
    inertia = roberta.edge_inertia
    want = (
        np.where(
            res.M - 1.96 * sigma > 0, (res.M - 1.96 * sigma) * inertia, (res.M - 1.96 * sigma) / inertia
        ).min(axis=1)
        / res.alpha_nom
    )
    np.testing.assert_allclose(lo, want, rtol=1e-9)
    assert edge_moment_std(roberta, params, traj, msz1_only(cov), motion).max() > 1e-3


def test_a_std_that_repeats_the_covariance_diagonal_is_counted_once(roberta, reference):
    values = {"format": "wrench", "values": reference.grouped_dict()}
    both = parameters_from_dict(values | {"std": {"msxR3": 0.02, "mR": 0.3}, "covariance": COV}, roberta)
    cov_only = parameters_from_dict(values | {"std": {"mR": 0.3}, "covariance": COV}, roberta)
    assert both.uncertainty.names == cov_only.uncertainty.names
    np.testing.assert_array_equal(both.uncertainty.matrix, cov_only.uncertainty.matrix)


@pytest.mark.parametrize(
    ("doc", "field"),
    [
        ({"std": {"Jfoo": 1.0}}, "std.Jfoo"),
        ({"std": {"mR": -1.0}}, "std.mR"),
        ({"std": {"mR": 0.1}, "covariance": {"names": ["mR"], "matrix": [[0.02]]}}, "std.mR"),
        ({"covariance": {"names": ["mR", "msR"], "matrix": [[1.0, 2.0], [2.0, 1.0]]}}, "covariance.matrix"),
        (
            {"covariance": {"names": ["mR", "msR"], "matrix": [[1.0, 0.1], [0.0, 1.0]]}},
            "covariance.matrix[0][1]",
        ),
        ({"covariance": {"names": ["mR", "msR"], "matrix": [[1.0]]}}, "covariance.matrix"),
    ],
)
@pytest.mark.parametrize("form", ["wrench", "standard"])
def test_bad_uncertainty_says_where(roberta, reference, doc, field, form):
    values = {"values": reference.grouped_dict()} if form == "wrench" else {"links": reference.p_std.tolist()}
    with pytest.raises(InputError) as e:
        parameters_from_dict({"format": form, **values, **doc}, roberta, source="p.json")
    assert e.value.field == field and e.value.source == "p.json"
