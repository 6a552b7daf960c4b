"""The advisor's steepest safe floor slope (issue 16 item 2, SPEC §9).

- A still pose: the advisor's answer equals the closed-form tipping slope atan(d_i / h) (worst
  direction: an edge's outward normal) and atan(d_i / (h n_i . d)) per axis, with the COM and
  the mass from Pinocchio (Roberta, with a payload held at the flange; a UR5 on a box).
- A motion: the answer against the plain analysis on the floor it names: the margin holds a
  hair below the advised tilt and breaks a hair above, for every margin kind, and holds a hair
  below it in any other downhill direction (the worst direction is the worst).
- The advice document, the CLI and the unsafe-on-level case.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tipover.core.advisor.advice import advise
from tipover.core.advisor.margins import Margin
from tipover.core.advisor.slope import AXES, advise_slope
from tipover.core.analysis import AnalysisOptions, analyze
from tipover.core.model.payload import make_payload
from tipover.core.motion.readers import from_arrays

from .floor_cases import G, StillRobot, roberta_still
from .test_floor_slope import STRETCHED, smooth_motion, still

pin = pytest.importorskip("pinocchio")
REL = 1e-6


def attitude_deg(beta: float, psi: float) -> tuple[float, float]:
    """(roll, pitch) deg whose down vector is (sin b cos psi, sin b sin psi, -cos b): written
    from SPEC §9's u = R^T (0, 0, -1) = (sin p cos r, -sin r, -cos p cos r)."""
    u = np.array([np.sin(beta) * np.cos(psi), np.sin(beta) * np.sin(psi), -np.cos(beta)])
    return float(np.degrees(np.arcsin(-u[1]))), float(np.degrees(np.arctan2(u[0], -u[2])))


def check_still(robot: StillRobot, advice) -> None:  # type: ignore[no-untyped-def]
    worst, _ = robot.worst_slope()
    assert advice.max_slope_deg == pytest.approx(np.degrees(worst), rel=REL)
    # the binding edge: one whose own tipping slope is the worst (edges the pose's symmetry makes
    # equally near tie to the last bits, and either is the answer)
    n_out, d = robot.edges()
    edge = advice.binding["edge"] - 1
    assert d[edge] == pytest.approx(d.min(), rel=1e-12)
    assert np.radians(advice.downhill_deg) == pytest.approx(
        np.arctan2(n_out[edge, 1], n_out[edge, 0]), abs=1e-9
    )
    for name, psi in AXES.items():
        beta, _ = robot.tipping_slope(psi)
        entry = advice.axes[name]
        assert entry["max_slope_deg"] == pytest.approx(np.degrees(beta), rel=REL), name
        assert robot.tipping_slopes(psi)[entry["binding"]["edge"] - 1] == pytest.approx(beta, rel=1e-12), name
        roll, pitch = attitude_deg(beta, psi)
        assert entry["roll_deg"] == pytest.approx(roll, abs=1e-6) and entry["pitch_deg"] == pytest.approx(
            pitch, abs=1e-6
        )


@pytest.mark.parametrize("pose", [STRETCHED, np.zeros(6), np.array([0.7, 1.2, 0.4, 0.3, -0.8, 0.1])])
def test_still_roberta_steepest_safe_slope_is_the_closed_form(roberta, reference, pose):
    robot = roberta_still(pose, reference.p_std)
    advice = advise_slope(roberta, reference, still(pose))
    check_still(robot, advice)
    print(
        f"\nRoberta {pose.round(2)}: steepest safe slope {advice.max_slope_deg:.6f} deg "
        f"toward {advice.downhill_deg:.2f} deg"
    )


def test_still_roberta_with_a_payload_at_the_flange(roberta, reference):
    """A 3 kg point mass at the flange origin (0.318 m along z_6 from S_6, SPEC Table 2.1):
    its position from Pinocchio's placement of link 6."""
    from .conftest import pinocchio_twin
    from .floor_cases import preset

    pose = STRETCHED
    model, data = pinocchio_twin(roberta, reference.p_std)
    pin.forwardKinematics(model, data, np.r_[np.zeros(6), 1.0, pose])
    flange_0 = data.oMi[model.njoints - 1].act(np.array([0.0, 0.0, 0.318]))
    R_b_0 = np.array(preset()["mount"]["R_b_0"], float)
    arm = roberta_still(pose, reference.p_std)
    m = 3.0
    com = (arm.mass * arm.com_b + m * (R_b_0 @ flange_0)) / (arm.mass + m)
    robot = StillRobot(arm.mass + m, com, arm.polygon_b)
    traj = still(pose, payloads=[make_payload(m, (0.0, 0.0, 0.0), None, 0.0)])
    check_still(robot, advise_slope(roberta, reference, traj))


def test_still_ur5_on_a_box_steepest_safe_slope(tmp_path: Path):
    from .test_urdf_dynamics import full_model, imported, pinocchio_state

    imp = imported("ur5-on-box", tmp_path)
    model = full_model(imp)
    pose = np.array([0.3, -1.1, 1.4, -0.7, 0.9, 0.2])
    com = pin.centerOfMass(
        model, model.createData(), pinocchio_state(imp, model, pose, 0 * pose, 0 * pose, None)[0]
    )
    corners = np.array([[-0.3, 0.2], [0.3, 0.2], [0.3, -0.2], [-0.3, -0.2]])
    robot = StillRobot(pin.computeTotalMass(model), com, np.column_stack([corners, np.full(4, -0.3)]))
    advice = advise_slope(imp.system, imp.params, still(pose))
    worst, _ = robot.worst_slope()
    assert advice.max_slope_deg == pytest.approx(np.degrees(worst), rel=REL)
    for name, psi in AXES.items():
        assert advice.axes[name]["max_slope_deg"] == pytest.approx(
            np.degrees(robot.tipping_slope(psi)[0]), rel=REL
        )


def margin_kept(system, params, traj, margin: Margin, beta: float, psi: float, alpha_nom: float) -> float:  # type: ignore[no-untyped-def]
    """The smallest margin left (> 0: kept) of the plain analysis on the floor tilted by beta
    (rad) toward psi (rad), in the margin's own unit."""
    res = analyze(system, params, traj, AnalysisOptions(floor_slope_deg=attitude_deg(beta, psi)))
    if margin.kind == "moment":
        return float(res.M.min() - margin.value)
    if margin.kind == "mm":
        return float((res.M * 1000.0 / (res.summary["carried_mass_kg"] * G)).min() - margin.value)
    return float((res.alpha / alpha_nom).min() - margin.value)


@pytest.mark.parametrize(
    "margin", [Margin(), Margin("alpha_hat", 0.3), Margin("mm", 25.0), Margin("moment", 40.0)], ids=str
)
def test_motion_steepest_safe_slope_against_the_analysis(roberta, reference, margin):
    rng = np.random.default_rng(12)
    t, q, qd, qdd = smooth_motion(rng, N=80, T=4.0)
    traj = from_arrays(t, q, qd / 3, qdd / 9)  # a slow motion: safe on a level floor
    advice = advise_slope(roberta, reference, traj, margin)
    a_nom = analyze(roberta, reference, traj).alpha_nom
    if margin.needs_nominal:
        assert advice.alpha_nom == pytest.approx(a_nom, rel=1e-12)
    assert advice.max_slope_deg is not None and 1.0 < advice.max_slope_deg < 60.0
    beta, psi = np.radians(advice.max_slope_deg), np.radians(advice.downhill_deg)
    assert attitude_deg(beta, psi) == pytest.approx((advice.roll_deg, advice.pitch_deg), abs=1e-9)
    assert margin_kept(roberta, reference, traj, margin, beta * (1 - REL), psi, a_nom) >= 0
    assert margin_kept(roberta, reference, traj, margin, beta * (1 + REL), psi, a_nom) < 0
    for other in np.random.default_rng(1).uniform(-np.pi, np.pi, 12):  # no direction is worse
        assert margin_kept(roberta, reference, traj, margin, beta * (1 - REL), other, a_nom) >= 0
    for name, axis in AXES.items():
        b = np.radians(advice.axes[name]["max_slope_deg"])
        assert margin_kept(roberta, reference, traj, margin, b * (1 - REL), axis, a_nom) >= 0, name
        assert margin_kept(roberta, reference, traj, margin, b * (1 + REL), axis, a_nom) < 0, name


def test_a_motion_that_tips_on_a_level_floor_has_no_safe_slope(roberta, reference):
    t = np.linspace(0.0, 0.2, 101)
    s = 10 * (t / 0.2) ** 3 - 15 * (t / 0.2) ** 4 + 6 * (t / 0.2) ** 5
    q = np.zeros((len(t), 6))
    q[:, 0] = np.pi * s  # SPEC §5.4 at T = 0.2 s: tips
    advice = advise_slope(roberta, reference, from_arrays(t, q))
    assert advice.max_slope_deg is None and advice.violation is not None
    assert "on a level floor the motion already tips" in (advice.reason or "")
    assert all(entry["max_slope_deg"] is None for entry in advice.axes.values())


def test_advice_document_and_cli(roberta, reference, tmp_path: Path, capsys):
    from tipover.core.cli.main import main

    traj = still(STRETCHED)
    doc, _ = advise(roberta, reference, traj, Margin(), floor_slope_deg=(0.0, 5.0))
    robot = roberta_still(STRETCHED, reference.p_std)
    assert doc["max_floor_slope_deg"] == pytest.approx(np.degrees(robot.worst_slope()[0]), rel=REL)
    assert doc["slope"]["note"].startswith("for a constant floor slope replacing")
    assert doc["floor"]["pitch_deg"] == 5.0 and doc["floor_slope_binding"]["edge"] == 4
    # the other criteria on the given floor: the ZMP is the COM's vertical on the support plane,
    # nearest to e4 at d - h tan(5 deg) (docs/floors.md; test_floor_slope has the general case)
    d, h = robot.polygon_b[3, 0] - robot.com_b[0], robot.height
    zmp_mm = doc["criteria"]["criteria"]["zmp"]["min"]
    assert zmp_mm == pytest.approx(1e3 * (d - h * np.tan(np.radians(5.0))), rel=1e-9)
    path = tmp_path / "still.csv"
    rows = np.column_stack([np.arange(5) * 0.1, np.tile(STRETCHED, (5, 1))])
    path.write_text("t," + ",".join(f"q{j + 1}" for j in range(6)) + "\n")
    with path.open("a") as f:
        np.savetxt(f, rows, delimiter=",", fmt="%.17g")
    assert main(["advise", str(path), "--floor-slope", "0,5"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["floor"] == doc["floor"] and out["criteria"]["criteria"]["zmp"]["min"] == pytest.approx(zmp_mm)
    assert out["max_floor_slope_deg"] == pytest.approx(doc["max_floor_slope_deg"], rel=1e-12)
    assert out["slope"]["axes"]["pitch_nose_down"]["pitch_deg"] == pytest.approx(out["max_floor_slope_deg"])
