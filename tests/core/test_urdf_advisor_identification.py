"""The advisor and identification on URDF systems (issue 15 item 5): the minimal wrench
parameters by the numeric grouping, the payload held at a named link.

Robots from example-robot-data imported by ``system_from_urdf``: TIAGo without hand (10
coordinates, the prismatic torso among them; tool ``arm_tool_link``) and a UR5 on a box cart
(tool ``tool0``).  Every expectation is computed here, independently of the code under test:

1. speed: the advised time scale s* on the plain analysis of the motion retimed *here*
   (t s, qd / s, qdd / s^2): its worst margin is the target, 1e-4 faster breaks it;
2. payload: the advised heaviest payload at the tool (a COM offset in S_e) held through the plain
   analysis: its worst margin is the target, 1e-4 heavier breaks it; the payload's base wrench
   against Pinocchio's RNEA with and without a body fixed at the tool link's frame;
3. identification: synthetic force-torque logs from the URDF inertials, identified by the
   pipeline and by ``tipover identify``, against ``G @ p_std_true`` of the numeric grouping,
   whose rank is checked against Pinocchio's base wrench regressor.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import chi2

from tipover.core.advisor.margins import Margin
from tipover.core.advisor.payload import advise_payload
from tipover.core.advisor.speed import advise_speed
from tipover.core.analysis import AnalysisOptions, AnalysisResult, analyze
from tipover.core.cli.main import main
from tipover.core.errors import InputError
from tipover.core.frames import rot_x, rot_z
from tipover.core.identification import synthetic
from tipover.core.identification.logs import ForceLog, read_log, read_offset
from tipover.core.identification.pipeline import IdentifyOptions, identify
from tipover.core.identification.processing import ProcessingOptions
from tipover.core.identification.sensor import SensorSpec
from tipover.core.mechanics.payload_wrench import payload_wrench
from tipover.core.model.payload import make_payload
from tipover.core.model.system import RobotSystem
from tipover.core.motion.readers import from_arrays
from tipover.core.parameters.grouping import exactness_residual, numeric_grouping
from tipover.core.parameters.parameter_set import ParameterSet, load_parameters, parameters_from_dict

pin = pytest.importorskip("pinocchio")

from .urdf_advisor_cases import (  # noqa: E402 - after the skip
    CASES,
    Robot,
    excitation_in_limits,
    import_robot,
    pinocchio_base_wrench,
    pinocchio_model,
    pinocchio_wrench_regressor,
    random_base_motion,
    smooth_motion,
    with_point_payload,
)

ROBOTS = list(CASES)
COM_E = (0.02, -0.01, 0.08)
"""Payload COM in the tool frame S_e, m."""
STEP = 1e-4
"""s* (1 - STEP) and m* (1 + STEP) must break the margin."""


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("urdf-advisor")


@cache
def urdf_params(robot: Robot) -> ParameterSet:
    """The system's own parameters: the URDF inertials, grouped by the numeric grouping."""
    return load_parameters(None, robot.system)


def motion(
    system: RobotSystem, t: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, s: float = 1.0
):
    """The path (q) played s times slower, retimed here: t0 + s (t - t0), qd / s, qdd / s^2."""
    return from_arrays(t[0] + s * (t - t[0]), q, qd / s, qdd / s**2, joint_names=system.joint_names)


def worst(
    system: RobotSystem, res: AnalysisResult, kind: str, payload_kg: float = 0.0
) -> tuple[float, tuple[int, int]]:
    """The analysis' smallest margin over every sample and edge, and that (sample, edge):
    ``moment`` the edge moment M_i, N m; ``mm`` M_i over the total weight carried (arm,
    platform, the held payload), mm; ``alpha_hat`` alpha_i / alpha_nom (the analysis' alpha_nom)."""
    if kind == "alpha_hat":
        values = res.alpha_i / res.alpha_nom
        assert values.min() == pytest.approx(res.summary["min_alpha_hat"], rel=1e-12)
    elif kind == "moment":
        values = res.M
    else:
        values = res.M / ((res.summary["total_mass_kg"] + payload_kg) * system.gravity) * 1e3
        assert values.min() == pytest.approx(res.summary["min_nearest_edge_margin_mm"], rel=1e-12)
    k, i = np.unravel_index(int(np.argmin(values)), values.shape)
    return float(values[k, i]), (int(k), int(i))


KINDS = ["mm", "moment", "alpha_hat"]


# --- 1. the fastest safe time scale ----------------------------------------------------------


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("name", ROBOTS)
def test_advised_time_scale_is_where_the_retimed_motion_touches_the_margin(
    name: str, kind: str, folder: Path
) -> None:
    robot = import_robot(name, folder)
    system, params = robot.system, urdf_params(robot)
    t, q, qd, qdd = smooth_motion(system, seed=3)
    standing = analyze(system, params, motion(system, t, q, 0 * qd, 0 * qdd))
    a_nom = standing.alpha_nom  # alpha of the first sample standing still: independent of the speed
    opts = AnalysisOptions(nominal=a_nom)

    def margin(s: float) -> tuple[float, tuple[int, int]]:
        return worst(system, analyze(system, params, motion(system, t, q, qd, qdd, s), opts), kind)

    still = worst(system, analyze(system, params, motion(system, t, q, 0 * qd, 0 * qdd), opts), kind)[0]
    fast = margin(1.0)[0]
    assert 0 < fast < still  # the dynamics take margin away; held still the path keeps more
    target = fast + 0.5 * (still - fast)  # broken as given, kept standing still

    adv = advise_speed(system, params, motion(system, t, q, qd, qdd), Margin(kind, target))
    s = adv.min_time_scale
    assert adv.static_violation is None and s is not None and s > 1.0 and not adv.already_safe
    assert adv.safe_duration_s == pytest.approx(s * (t[-1] - t[0]), rel=1e-12)
    if kind == "alpha_hat":
        assert adv.alpha_nom == pytest.approx(a_nom, rel=1e-12)

    at, (k, i) = margin(s)
    assert at == pytest.approx(target, rel=1e-6)
    assert margin(s * (1 - STEP))[0] < target * (1 - 1e-6)
    assert adv.binding == {"t": pytest.approx(t[k], abs=1e-12), "edge": i + 1}
    print(f"\n{name} {kind}: s* = {s:.6g}, worst margin {at:.9g} (target {target:.9g})")


# --- 2. the heaviest safe payload at the tool ------------------------------------------------


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("name", ROBOTS)
def test_advised_payload_is_where_the_held_payload_touches_the_margin(
    name: str, kind: str, folder: Path
) -> None:
    robot = import_robot(name, folder)
    system, params = robot.system, urdf_params(robot)
    t, q, qd, qdd = smooth_motion(system, seed=5, T=4.0)
    traj = motion(system, t, q, qd, qdd)
    empty = analyze(system, params, traj)
    a_nom = empty.alpha_nom  # the motion's own, without the payload (what the margin is relative to)
    target = 0.5 * worst(system, empty, kind)[0]
    assert target > 0

    adv = advise_payload(system, params, traj, COM_E, Margin(kind, target))
    m = adv.max_payload_kg
    assert m is not None and 0 < m < np.inf and adv.reason is None and adv.violation is None
    if kind == "alpha_hat":
        assert adv.alpha_nom == pytest.approx(a_nom, rel=1e-12)

    def held(mass: float) -> tuple[float, tuple[int, int]]:
        opts = AnalysisOptions(nominal=a_nom, payloads=(make_payload(mass, COM_E),))
        res = analyze(system, params, traj, opts)
        assert res.summary["max_payload_held_kg"] == mass
        return worst(system, res, kind, mass)

    at, (k, i) = held(m)
    assert at == pytest.approx(target, rel=1e-6)
    assert held(m * (1 + STEP))[0] < target * (1 - 1e-6)
    assert held(m * (1 - STEP))[0] > target * (1 + 1e-6)
    assert adv.binding == {"t": pytest.approx(t[k], abs=1e-12), "edge": i + 1}
    print(f"\n{name} {kind}: max payload {m:.6g} kg at {robot.tool}, worst {at:.9g} (target {target:.9g})")


TOOLS = [
    ("tiago-no-hand", "arm_tool_link"),  # a link merged into arm_7_link, turned and offset
    ("tiago-no-hand", "arm_4_link"),  # a body's own frame, mid-arm
    ("tiago-no-hand", "head_2_link"),  # the other branch of the tree
    ("ur5-on-cart", "tool0"),
]


@pytest.mark.parametrize(("name", "tool"), TOOLS)
def test_payload_wrench_equals_pinocchio_with_a_body_fixed_at_the_tool_frame(
    name: str, tool: str, folder: Path
) -> None:
    """payload_wrench of a payload at the system's tool = Pinocchio's RNEA with the payload added
    to the joint the URDF link ``tool`` moves with, minus without it; a point mass and a rigid
    body (its inertia about the COM given in S_e), a standing and a moving base."""
    robot = import_robot(name, folder, tool)
    system = robot.system
    assert system.tree.link_bodies[tool][0] == system.tree.tool_body
    model = pinocchio_model(robot)
    t, q, qd, qdd = smooth_motion(system, seed=11, T=1.0, N=60)
    base = random_base_motion(12, len(t))
    I_e = np.array([[0.02, 0.003, -0.001], [0.003, 0.015, 0.002], [-0.001, 0.002, 0.01]])
    errors = []
    for inertia in (None, I_e):
        payload = make_payload(2.5, COM_E, inertia)
        loaded = with_point_payload(model, tool, 2.5, COM_E, inertia)
        for b in (None, base):
            ours = payload_wrench(system, [payload], t, q, qd, qdd, b)
            ref = pinocchio_base_wrench(robot, loaded, q, qd, qdd, b) - pinocchio_base_wrench(
                robot, model, q, qd, qdd, b
            )
            err = float(np.abs(ours - ref).max() / np.abs(ref).max())
            errors.append(err)
            assert err <= 1e-9, (inertia is not None, b is not None, err)
    # the payload's frame matters: the same payload 5 cm further along x of S_e is far off
    moved = make_payload(2.5, (COM_E[0] + 0.05, COM_E[1], COM_E[2]), I_e)
    off = payload_wrench(system, [moved], t, q, qd, qdd, base) - ref
    assert np.abs(off).max() > 1e-3 * np.abs(ref).max()
    print(f"\n{name} payload at {tool}: max rel. error {max(errors):.1e}")


# --- 3. identification -----------------------------------------------------------------------

PERIOD = 5.0
EXCITATION = {"amplitude_rad": 1.0, "speed_rad_s": 1.5}
NOISE = np.array(synthetic.THESIS_NOISE)


def as_log(t: np.ndarray, q: np.ndarray | None, f: np.ndarray, name: str) -> ForceLog:
    return ForceLog(t, q, f, name, "0" * 64, lambda i: i + 2)


def offset_log(noise: tuple[float, ...]) -> ForceLog:
    rows = synthetic.synthesize_offset(noise_s=noise)
    return as_log(rows[:, 0], None, rows[:, 1:], "offset.csv")


@pytest.fixture(scope="module")
def tiago(folder: Path) -> Robot:
    return import_robot("tiago-no-hand", folder)


@pytest.fixture(scope="module")
def excitation(tiago: Robot) -> dict:
    return excitation_in_limits(tiago.system, seed=0, period_s=PERIOD, **EXCITATION)


@pytest.fixture(scope="module")
def truth(tiago: Robot) -> tuple[np.ndarray, np.ndarray]:
    """The URDF inertials (n, 10) and their grouped values G @ p_std by a numeric grouping
    computed here (not the parameter set's)."""
    p_std = urdf_params(tiago).p_std
    return p_std, numeric_grouping(tiago.system).G @ p_std.ravel()


def perturbed_prior(system: RobotSystem, p_std: np.ndarray, seed: int) -> dict:
    """A standard parameter document of the same robot with every body scaled by a factor in
    [0.7, 1.3] (still physical): a prior that is not the truth."""
    k = np.random.default_rng(seed).uniform(0.7, 1.3, len(p_std))
    return {"format": "standard", "name": "perturbed URDF inertials", "links": (p_std * k[:, None]).tolist()}


def test_numeric_grouping_has_pinocchios_rank(tiago: Robot) -> None:
    """The grouping identification uses: numeric (no table applies), its rank that of
    Pinocchio's base wrench regressor of the carried bodies, and exact (Y = Y G+ G)."""
    g = urdf_params(tiago).grouping
    assert g.kind == "numeric" and g.names == numeric_grouping(tiago.system).names
    Y = pinocchio_wrench_regressor(tiago, pinocchio_model(tiago), samples=60, seed=4)
    assert Y.shape == (360, 100)
    sv = np.linalg.svd(Y, compute_uv=False)
    rank = int((sv > 1e-9 * sv[0]).sum())
    assert sv[rank - 1] > 1e-4 * sv[0] and (rank == len(sv) or sv[rank] < 1e-13 * sv[0])  # a clean gap
    assert len(g.names) == g.G.shape[0] == rank == 62
    assert exactness_residual(tiago.system, g) < 1e-10


def test_noise_free_logs_identify_the_grouped_urdf_inertials(tiago: Robot, excitation: dict, truth) -> None:
    """No noise, no quantisation: kappa = G p_std to ~1e-9 of the parameter scale (what is left
    is the filter and 5-point differences on a 500 Hz log: ~1e-10 relative on qdd)."""
    system = tiago.system
    p_true, k_true = truth
    lg = synthetic.synthesize(system, p_true, excitation, periods=3, noise_s=(0.0,) * 6, encoder_step=0.0)
    lim = system.tree.limits
    assert (lg.q_true >= lim[:, 0]).all() and (lg.q_true <= lim[:, 1]).all()  # inside every range
    assert (np.ptp(lg.q_true, axis=0) > 0.1 * np.minimum(lim[:, 1] - lim[:, 0], 2 * np.pi)).all()  # all move
    torso = system.joint_names.index("torso_lift_joint")
    assert np.ptp(lg.q_true[:, torso]) <= 0.28 and np.abs(lg.qd_true[:, torso]).max() <= 0.22  # m, m/s
    prior = parameters_from_dict(perturbed_prior(system, p_true, 1), system)
    res = identify(
        system,
        prior,
        offset_log((0.0,) * 6),
        [as_log(lg.t, lg.q, lg.f_raw_s, "log.csv")],
        IdentifyOptions(processing=ProcessingOptions(period_s=PERIOD)),
    )
    assert res.model.kind == "full" and res.model.grouping.kind == "numeric"
    assert res.model.names == numeric_grouping(system).names and len(res.kappa) == 62
    err = np.abs(res.kappa - k_true)
    scale = np.abs(k_true).max()  # 18.2: the arm's mass (mR); first moments and inertias are smaller
    print(f"\nnoise-free TIAGo: max |kappa - G p| = {err.max():.2e} ({err.max() / scale:.1e} of {scale:.3g})")
    assert err.max() <= 5e-9 * scale
    # the prior was off (the "before" misses the weight by far), so nothing came from it
    assert res.logs[0].rmse["before"]["fz"] > 1.0 and res.logs[0].rmse["after"]["fz"] < 1e-6


def test_thesis_noise_identifies_within_the_reported_covariance(
    tiago: Robot, excitation: dict, truth
) -> None:
    """Thesis Table 4.3 noise, encoder quantisation, a noisy offset: the estimate scatters as
    its covariance says (chi^2 of the error below its 99.9 % quantile, every |z| < 4), and the
    residual RMSE is the generator's noise."""
    system = tiago.system
    p_true, k_true = truth
    lg = synthetic.synthesize(system, p_true, excitation, periods=4, seed=1)
    prior = parameters_from_dict(perturbed_prior(system, p_true, 2), system)
    res = identify(
        system,
        prior,
        offset_log(synthetic.THESIS_NOISE),
        [as_log(lg.t, lg.q, lg.f_raw_s, "log.csv")],
        IdentifyOptions(processing=ProcessingOptions(period_s=PERIOD)),
    )
    d = res.kappa - k_true
    z = d / np.sqrt(np.diag(res.cov_kappa))
    r = len(d)
    assert d @ np.linalg.solve(res.cov_kappa, d) < chi2.ppf(0.999, r)
    assert np.abs(z).max() < 4.0, dict(zip(res.model.names, z.round(2), strict=True))
    after = np.array(list(res.logs[0].rmse["after"].values()))
    np.testing.assert_allclose(after, NOISE, rtol=0.05)

    # the physically consistent fit keeps the bounds of the numeric grouping's parameters: the
    # one that groups the masses alone (the arm's mass) among them
    G = res.model.grouping.G
    masses_only = np.flatnonzero((np.abs(G[:, np.arange(G.shape[1]) % 10 != 9]) == 0).all(axis=1))
    assert len(masses_only) == 1 and res.model.lower[masses_only[0]] == 0.0
    assert res.kappa[masses_only[0]] == pytest.approx(p_true[:, 9].sum(), rel=1e-3)
    con = identify(
        system,
        prior,
        offset_log(synthetic.THESIS_NOISE),
        [as_log(lg.t, lg.q, lg.f_raw_s, "log.csv")],
        IdentifyOptions(physical=True, processing=ProcessingOptions(period_s=PERIOD)),
    )
    th, m = con.estimate.theta, con.model
    assert (th >= m.lower).all() and (th <= m.upper).all()
    assert not any("--physical" in w for w in con.warnings)


def test_ext_model_is_refused_for_a_urdf_system(tiago: Robot) -> None:
    with pytest.raises(InputError, match=r"Table 3\.4"):
        identify(tiago.system, urdf_params(tiago), offset_log((0.0,) * 6), [], IdentifyOptions(model="ext"))


def test_cli_identify_on_a_urdf_system_writes_parameters_that_load(
    tiago: Robot, excitation: dict, truth, folder: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``tipover identify --system TIAGo.json --params PRIOR --sensor S --offset O LOG --period 5
    --out P``: exit 0; the parameters are the numeric grouping's; the written file loads for
    the system with the identified values and their covariance; the logs' CSV columns are
    t,q1..q10,fx..mz (the joints by number, not by name)."""
    system = tiago.system
    p_true, k_true = truth
    sensor = SensorSpec(R_s_0=rot_z(0.4) @ rot_x(-np.pi), p_s_0=np.array([0.01, -0.02, 0.3]))
    lg = synthetic.synthesize(system, p_true, excitation, periods=3, sensor=sensor, seed=3)
    d = folder / "identify"
    d.mkdir()
    log = lg.write_csv(d / "log.csv")
    assert (
        log.read_text().splitlines()[0]
        == "t," + ",".join(f"q{j}" for j in range(1, 11)) + ",fx,fy,fz,mx,my,mz"
    )
    offset = synthetic.write_offset_csv(d / "offset.csv", synthetic.synthesize_offset())
    (d / "system.json").write_text(json.dumps(tiago.doc))
    (d / "prior.json").write_text(json.dumps(perturbed_prior(system, p_true, 3)))
    (d / "sensor.json").write_text(json.dumps(sensor.to_dict()))
    out = d / "identified.json"
    args = ["identify", "--system", d / "system.json", "--params", d / "prior.json"]
    args += ["--sensor", d / "sensor.json", "--offset", offset, log, "--period", PERIOD, "--out", out]
    code = main([str(a) for a in args])
    printed = capsys.readouterr()
    assert code == 0, printed.err
    summary = json.loads(printed.out)
    names = numeric_grouping(system).names
    assert summary["model"] == "full" and [p["name"] for p in summary["parameters"]] == list(names)

    # the same pipeline in process on the files as read: the CLI wrote exactly its result
    prior = load_parameters(d / "prior.json", system)
    res = identify(
        system,
        prior,
        read_offset(offset),
        [read_log(log, system.n_joints)],
        IdentifyOptions(sensor=sensor, processing=ProcessingOptions(period_s=PERIOD)),
    )
    assert [p["estimate"] for p in summary["parameters"]] == pytest.approx(res.kappa.tolist(), rel=1e-12)
    loaded = load_parameters(out, system)
    assert loaded.grouping.names == names and loaded.form == "standard"
    scale = np.abs(k_true).max()
    assert np.abs(loaded.p_grouped - res.kappa).max() <= 1e-12 * scale
    assert loaded.uncertainty is not None
    # and the truth within the reported spread (thesis noise)
    z = (loaded.p_grouped - k_true) / np.sqrt(np.diag(res.cov_kappa))
    assert np.abs(z).max() < 4.0
    assert loaded.p_std.shape == (system.n_bodies, 10)

    # the identified file drives the advisor: a trajectory CSV with the joints by name
    t, q, qd, qdd = smooth_motion(system, seed=3)
    header = ",".join(["t", *system.joint_names, *(f"{j}_d" for j in system.joint_names)])
    header += "," + ",".join(f"{j}_dd" for j in system.joint_names)
    traj_csv = d / "motion.csv"
    np.savetxt(
        traj_csv, np.column_stack([t, q, qd, qdd]), delimiter=",", header=header, comments="", fmt="%.17g"
    )
    target = 0.5 * worst(system, analyze(system, loaded, motion(system, t, q, qd, qdd)), "mm")[0]
    adv = ["advise", traj_csv, "--system", d / "system.json", "--params", out, "--margin-mm", target]
    code = main([str(a) for a in [*adv, "--payload-com", ",".join(map(str, COM_E))]])
    printed = capsys.readouterr()
    assert code == 0, printed.err
    doc = json.loads(printed.out)
    traj = motion(system, t, q, qd, qdd)
    speed = advise_speed(system, loaded, traj, Margin("mm", target))
    payload = advise_payload(system, loaded, traj, COM_E, Margin("mm", target))
    assert doc["min_time_scale"] == pytest.approx(speed.min_time_scale, rel=1e-12)
    assert doc["max_payload_kg"] == pytest.approx(payload.max_payload_kg, rel=1e-12)
    assert doc["analysis"]["verdict"] == "stable" and "uncertainty" in doc
