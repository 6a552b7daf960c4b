"""Identification from force-torque logs (thesis ch. 4) on synthetic logs from known parameters.

The truth is a random physically consistent parameter set, never the prior; expected values
are computed here from the truth and the generator's settings, not copied from the output.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from tests.core.conftest import THESIS_EXT_4_2, random_arm, random_std_params
from tipover.core.errors import InputError
from tipover.core.frames import rot_x, rot_z
from tipover.core.identification import synthetic
from tipover.core.identification.estimation import estimate
from tipover.core.identification.logs import ForceLog
from tipover.core.identification.models import EXT_NAMES, make_model
from tipover.core.identification.pipeline import IdentifyOptions, identify
from tipover.core.identification.processing import ProcessingOptions, offset_mean, process_log
from tipover.core.identification.sensor import SensorSpec
from tipover.core.parameters.grouping import WRENCH_NAMES_3_4
from tipover.core.parameters.parameter_set import parameters_from_dict

PERIOD = 5.0
DYNAMIC = {"speed_rad_s": 2.0, "amplitude_rad": 1.0}
"""The identification excitation: 5 s period, up to 2 rad/s (thesis-like joint accelerations)."""
NOISE = np.array(synthetic.THESIS_NOISE)
IDX = {n: i for i, n in enumerate(WRENCH_NAMES_3_4)}


def as_log(t: np.ndarray, q: np.ndarray | None, f: np.ndarray, name: str = "log.csv") -> ForceLog:
    return ForceLog(t, q, f, name, "0" * 64, lambda i: i + 2)


def offset_log(seed: int = 2, **kw) -> ForceLog:
    rows = synthetic.synthesize_offset(seed=seed, **kw)
    return as_log(rows[:, 0], None, rows[:, 1:], "offset.csv")


def sim_log(system, p_std, *, seed=0, periods=5, noise_seed=1, still=(), sensor=None, **exc) -> ForceLog:
    doc = synthetic.excitation(system, seed=seed, period_s=PERIOD, still=still, **exc)
    lg = synthetic.synthesize(system, p_std, doc, periods=periods, seed=noise_seed, sensor=sensor)
    return as_log(lg.t, lg.q, lg.f_raw_s)


@pytest.fixture(scope="module")
def truth(roberta):
    """A random physically consistent arm on the Roberta geometry (not the reference set)."""
    return random_std_params(np.random.default_rng(42), 6)


@pytest.fixture(scope="module")
def thesis_prior(roberta, truth, reference):
    """The lab's situation (SPEC §3): kappa known from torque identification, with the rotor
    inertias J_d1, J_d2 inside JzzR1 / JzzR2, and a guess for kappa_ext (Table 4.2)."""
    kf = reference.grouping.group(truth)
    base = {n: float(kf[IDX[n]]) for n in WRENCH_NAMES_3_4[6:]} | {"JzzR1": float(kf[IDX["JzzR1"]]) + 4.063}
    base["JzzR2"] += 1.2
    base |= {f"JdR{i}": 0.5 for i in (3, 4, 5, 6)}
    ext = dict(THESIS_EXT_4_2)
    return parameters_from_dict(
        {"format": "thesis", "base": base, "ext": ext}, roberta, source="thesis prior"
    )


@pytest.fixture(scope="module")
def id_log(roberta, truth):
    return sim_log(roberta, truth, periods=10, **DYNAMIC)


def ext_truth(roberta, truth) -> np.ndarray:
    kf = make_model("full", parameters_from_dict(_std_doc(truth), roberta)).grouping.group(truth)
    return np.array([4.063, 1.2, *(kf[IDX[n]] for n in ("JxzR1", "JyzR1", "msxR1", "msR", "mR"))])


def identify_periodic(roberta, prior, id_log, model: str):
    """The offset log and the periodic identification log, averaged over periods."""
    options = IdentifyOptions(model=model, processing=ProcessingOptions(period_s=PERIOD))
    return identify(roberta, prior, offset_log(), [id_log], options)


def _std_doc(p_std):
    return {"format": "standard", "links": np.asarray(p_std).tolist()}


def test_full_model_recovers_truth_within_3_sigma_and_rmse_at_noise_floor(roberta, reference, truth, id_log):
    res = identify_periodic(roberta, reference, id_log, "full")
    k_true = reference.grouping.group(truth)
    z = (res.kappa - k_true) / np.sqrt(np.diag(res.cov_kappa))
    assert len(res.kappa) == 41
    assert np.abs(z).max() < 3.0, dict(zip(res.model.names, z.round(2), strict=True))
    d = res.kappa - k_true  # and jointly: chi^2 with 41 dof below its 99.9 % quantile
    assert d @ np.linalg.solve(res.cov_kappa, d) < chi2.ppf(0.999, 41)
    after = np.array(list(res.logs[0].rmse["after"].values()))
    np.testing.assert_allclose(after, NOISE, rtol=0.03)  # the generator's noise, not the estimate
    assert res.logs[0].rmse["M"] == res.logs[0].rmse["N"] - 41


def test_thesis_pipeline_step_by_step(roberta, truth, thesis_prior, id_log):
    """Table 4.3 on synthetic data: before = kappa_f* (3.61), after = kappa_ext identified."""
    res = identify_periodic(roberta, thesis_prior, id_log, "ext")
    t = res.logs[0].rmse
    before, after = np.array(list(t["before"].values())), np.array(list(t["after"].values()))
    m_R = truth[:, 9].sum()
    # f_z: the missing arm weight (Table 4.1, eps_3 = -9.81 m_R) dominates "before"
    assert before[2] == pytest.approx(9.81 * m_R, rel=0.03)
    assert np.argmax(before / NOISE) == 2
    # mu_z: J_d1 q1'' and the missing kappa_w put it well above its noise before, at it after
    assert before[5] > 3 * NOISE[5]
    np.testing.assert_allclose(after, NOISE, rtol=0.03)
    est = res.estimate
    z = (est.theta - ext_truth(roberta, truth)) / est.std
    assert est.names == EXT_NAMES and np.abs(z).max() < 3.0, dict(zip(EXT_NAMES, z.round(2), strict=True))
    # the result converts as SPEC §3: JzzR1 = kappa_JzzR1 - J_d1, the rest of kappa copied
    kf = res.kappa
    assert kf[IDX["JzzR1"]] == pytest.approx(thesis_prior.given["base"]["JzzR1"] - est.theta[0])
    assert kf[IDX["JxxR4"]] == thesis_prior.given["base"]["JxxR4"]


def test_before_rmse_matches_the_symbolic_error(roberta, truth, thesis_prior, id_log):
    """ "before" RMSE = sqrt(mean(eps^2) + sigma^2) with eps = W (kappa_true - kappa_f*), here
    from the exact motion and the true parameters."""
    from tipover.core.mechanics.dynamics import base_wrench

    doc = synthetic.excitation(roberta, seed=0, period_s=PERIOD, **DYNAMIC)
    lg = synthetic.synthesize(roberta, truth, doc, periods=1)
    model = make_model("ext", thesis_prior)
    p_star = model.grouping.std_equivalent(model.before)
    eps = base_wrench(roberta, truth, lg.q_true, lg.qd_true, lg.qdd_true) - base_wrench(
        roberta, p_star, lg.q_true, lg.qd_true, lg.qdd_true
    )
    eps_s = eps @ SensorSpec().X_s_0.T
    expected = np.sqrt((eps_s**2).mean(axis=0) + NOISE**2)
    res = identify_periodic(roberta, thesis_prior, id_log, "ext")
    np.testing.assert_allclose(list(res.logs[0].rmse["before"].values()), expected, rtol=0.03)


def test_reported_sigma_matches_the_scatter_over_noise_realisations(roberta, truth, thesis_prior):
    """The covariance is right: over 16 noise draws the estimates scatter as reported."""
    doc = synthetic.excitation(roberta, seed=3, period_s=PERIOD, **DYNAMIC)
    clean = synthetic.synthesize(roberta, truth, doc, periods=3, noise_s=(0.0,) * 6)
    model = make_model("ext", thesis_prior)
    off = np.asarray(synthetic.OFFSET)
    rng = np.random.default_rng(5)
    thetas, stds = [], []
    for _ in range(16):
        f = clean.f_raw_s + rng.normal(size=clean.f_raw_s.shape) * NOISE
        proc = process_log(as_log(clean.t, clean.q, f), off, SensorSpec(), ProcessingOptions(period_s=PERIOD))
        e = estimate(roberta, SensorSpec(), model, proc)
        thetas.append(e.theta)
        stds.append(e.std)
    ratio = np.std(thetas, axis=0, ddof=1) / np.mean(stds, axis=0)
    assert ((ratio > 0.55) & (ratio < 1.6)).all(), ratio  # 16 draws: the sample std is within ~35 %
    bias = (np.mean(thetas, axis=0) - ext_truth(roberta, truth)) / (np.mean(stds, axis=0) / 4)
    assert np.abs(bias).max() < 3.5, bias


def test_noise_estimated_from_periods(roberta, truth, id_log):
    off = offset_log()
    proc = process_log(
        id_log, offset_mean(off, SensorSpec())[0], SensorSpec(), ProcessingOptions(period_s=PERIOD)
    )
    np.testing.assert_allclose(proc.noise_std_s, NOISE, rtol=0.03)
    assert proc.info["periods"] == 10 and proc.info["samples_per_period"] == PERIOD * synthetic.RATE_HZ


def test_filtered_derivatives_match_the_exact_motion(roberta, truth):
    doc = synthetic.excitation(roberta, seed=0, period_s=PERIOD, **DYNAMIC)
    lg = synthetic.synthesize(roberta, truth, doc, periods=3)
    M = int(PERIOD * synthetic.RATE_HZ)
    for period in (PERIOD, None):
        proc = process_log(
            as_log(lg.t, lg.q, lg.f_raw_s), np.zeros(6), SensorSpec(), ProcessingOptions(period_s=period)
        )
        use = proc.usable
        exact = lg.qdd_true[:M] if period else lg.qdd_true[use]
        got = proc.qdd if period else proc.qdd[use]
        assert np.abs(got - exact).max() < 0.01 * np.abs(lg.qdd_true).max()
        assert (
            np.abs(
                (proc.qd if period else proc.qd[use]) - (lg.qd_true[:M] if period else lg.qd_true[use])
            ).max()
            < 1e-3
        )


def test_aperiodic_log_estimates_noise_from_residuals(roberta, truth, thesis_prior, id_log):
    res = identify(roberta, thesis_prior, offset_log(), [id_log], IdentifyOptions(model="ext"))
    np.testing.assert_allclose(res.estimate.sigma_s, NOISE, rtol=0.03)
    z = (res.estimate.theta - ext_truth(roberta, truth)) / res.estimate.std
    assert np.abs(z).max() < 3.0


def test_cross_validation_on_other_logs(roberta, truth, thesis_prior, id_log):
    other = sim_log(roberta, truth, seed=7, periods=2, noise_seed=11)
    res = identify(
        roberta,
        thesis_prior,
        offset_log(),
        [id_log, other],
        IdentifyOptions(model="ext", processing=ProcessingOptions(period_s=PERIOD)),
    )
    v = res.logs[1]
    assert v.role == "validation" and v.rmse["r"] == 0 and v.rmse["M"] == v.rmse["N"]
    np.testing.assert_allclose(list(v.rmse["after"].values()), NOISE, rtol=0.05)
    assert v.rmse["before"]["fz"] > 10 * NOISE[2]


def test_unphysical_estimate_warned_and_physical_fit_enforces_bounds(roberta, truth, thesis_prior, id_log):
    """A known JzzR2 that is too small by 0.3 makes J_d2 = -0.3 (the thesis's J_d2 < 0 case)."""
    base = dict(thesis_prior.given["base"])
    base["JzzR2"] -= 1.5  # true J_d2 was 1.2
    prior = parameters_from_dict({**thesis_prior.given, "base": base}, roberta)
    opts = IdentifyOptions(model="ext", processing=ProcessingOptions(period_s=PERIOD))
    free = identify(roberta, prior, offset_log(), [id_log], opts)
    assert free.estimate.theta[1] < -3 * free.estimate.std[1]
    assert any(w.startswith("Jd2 = ") and "--physical" in w for w in free.warnings)
    con = identify(
        roberta,
        prior,
        offset_log(),
        [id_log],
        IdentifyOptions(model="ext", physical=True, processing=opts.processing),
    )
    th, m = con.estimate.theta, con.model
    assert (th >= m.lower).all() and (th <= m.upper).all()
    assert th[1] == 0.0 and con.estimate.at_bound[1] and con.estimate.std[1] == 0.0
    assert any("Jd2 is at its physical bound" in w for w in con.warnings)
    assert not any("--physical" in w for w in con.warnings)


def test_physical_bounds_of_the_full_model(reference):
    m = make_model("full", reference)
    bounded = {n for n, lo in zip(m.names, m.lower, strict=True) if lo == 0.0}
    assert bounded == {"mR", "JzzR1", "JzzR2", "JzzR4", "JzzR5", "JzzR6"}


@pytest.mark.parametrize(
    ("model", "still", "named"),
    [
        ("ext", (1,), {"Jd1", "JxzR1", "JyzR1"}),  # q1'' = q1' = 0: columns 1, 2, 3 vanish
        ("full", (1, 2, 3, 4, 5, 6), {"JxzR1", "JyzR1"}),
        ("full", (6,), {"JzzR6", "JxzR6", "JyzR6"}),
    ],
)
def test_unexcited_parameters_refused_by_name(roberta, truth, thesis_prior, model, still, named):
    log = sim_log(roberta, truth, still=still, periods=2)
    with pytest.raises(InputError, match="rank-deficient") as err:
        identify(
            roberta,
            thesis_prior,
            offset_log(),
            [log],
            IdentifyOptions(model=model, processing=ProcessingOptions(period_s=PERIOD)),
        )
    msg = str(err.value)
    assert all(n in msg for n in named), msg
    assert f"joint(s) {', '.join(map(str, still))} stand still" in msg


def test_too_short_logs_refused(roberta, truth, thesis_prior):
    log = sim_log(roberta, truth, periods=2)
    n = int(1.4 * PERIOD * synthetic.RATE_HZ)  # 1.4 periods
    cut = as_log(log.t[:n], log.q[:n], log.f_raw_s[:n])
    with pytest.raises(InputError, match="too short"):
        identify(
            roberta,
            thesis_prior,
            offset_log(),
            [cut],
            IdentifyOptions(model="ext", processing=ProcessingOptions(period_s=PERIOD)),
        )
    tiny = as_log(log.t[:3], log.q[:3], log.f_raw_s[:3])
    with pytest.raises(InputError, match="too short"):
        identify(roberta, thesis_prior, offset_log(), [tiny], IdentifyOptions(model="full"))


def test_custom_sensor_frame_is_used(roberta, truth, thesis_prior):
    sensor = SensorSpec(R_s_0=rot_z(0.5) @ rot_x(-np.pi), p_s_0=np.array([0.01, -0.02, 0.05]))
    log = sim_log(roberta, truth, sensor=sensor, periods=3, **DYNAMIC)
    opts = ProcessingOptions(period_s=PERIOD)
    good = identify(
        roberta,
        thesis_prior,
        offset_log(),
        [log],
        IdentifyOptions(model="ext", sensor=sensor, processing=opts),
    )
    np.testing.assert_allclose(list(good.logs[0].rmse["after"].values()), NOISE, rtol=0.03)
    wrong = identify(
        roberta, thesis_prior, offset_log(), [log], IdentifyOptions(model="ext", processing=opts)
    )
    assert wrong.estimate.chi2_dof > 1.5  # the default frame cannot explain these readings


def test_generic_arm_full_model(roberta):
    rng = np.random.default_rng(3)
    arm = random_arm(rng, 4)
    p_true = random_std_params(rng, 4)
    prior = parameters_from_dict(_std_doc(random_std_params(rng, 4)), arm)
    assert prior.grouping.kind == "numeric"
    log = sim_log(arm, p_true, periods=3, **DYNAMIC)
    with pytest.raises(InputError, match=r"Table 3\.4"):
        identify(arm, prior, offset_log(), [log], IdentifyOptions(model="ext"))
    res = identify(
        arm, prior, offset_log(), [log], IdentifyOptions(processing=ProcessingOptions(period_s=PERIOD))
    )
    assert res.model.kind == "full"
    z = (res.kappa - prior.grouping.group(p_true)) / np.sqrt(np.diag(res.cov_kappa))
    assert np.abs(z).max() < 3.0
