"""URDF robots end to end (issue 15, "What it must show"): our base wrench of an imported URDF
against Pinocchio's free-flyer RNEA built by Pinocchio's own URDF parser, the edge moments of
still poses against first-principles statics, and the UR5 as an MDH chain against its URDF.

Robots from example-robot-data: TIAGo (hand joints carried, hand joints held, no hand), and a
Panda and a UR5 each mounted on a box platform with four sphere wheels (a URDF written here).

The reference (SPEC §8): ``pin.buildModelFromUrdf(urdf, JointModelFreeFlyer())``, the platform
joints (wheels) and the held joints locked at their held values by ``buildReducedModel``, the
root body's inertia (the platform, with every link fixed or locked to it) set to zero after the
reduction; then ``rnea(q_ff = identity, v_ff = [0, omega], a_ff = [a_0, domega])[:6]`` is the
wrench the platform exerts on everything it carries, in the base link frame about its origin.
"""

from __future__ import annotations

import importlib.metadata
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from tipover.core.analysis import analyze
from tipover.core.frames import homogeneous, wrench_transform
from tipover.core.mechanics.dynamics import base_wrench
from tipover.core.mechanics.kinematics import BaseMotion, forward_kinematics
from tipover.core.model.system import RobotSystem, load_system
from tipover.core.model.tree import rpy_matrix
from tipover.core.model.urdf import system_from_urdf
from tipover.core.motion.readers import from_arrays
from tipover.core.parameters.parameter_set import ParameterSet, load_parameters, parameters_from_dict

pin = pytest.importorskip("pinocchio")

try:
    SHARE = Path(str(importlib.metadata.distribution("example-robot-data").locate_file("cmeel.prefix/share")))
except importlib.metadata.PackageNotFoundError:  # pragma: no cover - a dev dependency
    pytest.skip("example-robot-data is not installed", allow_module_level=True)
ROBOTS = SHARE / "example-robot-data" / "robots"
TIAGO = ROBOTS / "tiago_description" / "robots" / "tiago.urdf"
TIAGO_NO_HAND = ROBOTS / "tiago_description" / "robots" / "tiago_no_hand.urdf"
PANDA = ROBOTS / "panda_description" / "urdf" / "panda.urdf"
UR5 = ROBOTS / "ur_description" / "urdf" / "ur5_robot.urdf"
TIAGO_CONTACTS = (
    "wheel_right_link",
    "wheel_left_link",
    "caster_front_right_2_link",
    "caster_front_left_2_link",
    "caster_back_right_2_link",
    "caster_back_left_2_link",
)
WHEELS = ("wheel_1", "wheel_2", "wheel_3", "wheel_4")
MOUNT_XYZ = (0.12, -0.03, 0.2)
MOUNT_RPY = (0.02, -0.03, 0.3)
"""The arm's root link on the box: on its top face, tilted slightly, yawed 0.3 rad."""
N_SAMPLES = 240
REL = 1e-9


def box_platform(urdf_text: str, arm_root: str) -> str:
    """The arm's URDF with a root link ``platform`` under ``arm_root``: a 0.7 x 0.5 x 0.4 m box
    (35 kg, its COM off centre), four sphere wheels (r = 0.05 m) on fixed joints at its bottom
    corners, and a fixed joint to the arm's root link on the top face (``MOUNT_XYZ``,
    ``MOUNT_RPY``)."""
    corners = [(0.3, 0.2), (0.3, -0.2), (-0.3, -0.2), (-0.3, 0.2)]
    wheels = "".join(
        f"""
  <link name="{name}"><collision><geometry><sphere radius="0.05"/></geometry></collision></link>
  <joint name="{name}_joint" type="fixed"><parent link="platform"/><child link="{name}"/>
    <origin xyz="{x} {y} -0.25"/></joint>"""
        for name, (x, y) in zip(WHEELS, corners, strict=True)
    )
    extra = f"""
  <link name="platform">
    <inertial><origin xyz="0.02 -0.01 -0.05" rpy="0.1 0 0.2"/><mass value="35"/>
      <inertia ixx="1.2" ixy="0.01" ixz="0" iyy="1.9" iyz="0.02" izz="2.3"/></inertial>
    <collision><geometry><box size="0.7 0.5 0.4"/></geometry></collision>
  </link>
  <joint name="platform_to_arm" type="fixed"><parent link="platform"/><child link="{arm_root}"/>
    <origin xyz="{" ".join(map(str, MOUNT_XYZ))}" rpy="{" ".join(map(str, MOUNT_RPY))}"/></joint>{wheels}
"""
    head, _, _ = urdf_text.rpartition("</robot>")
    return head + extra + "</robot>\n"


@dataclass(frozen=True)
class Case:
    """urdf: the robot's file; contacts: the links it stands on; arm_root: put the arm on the
    box platform (root link "platform") by this link; hold: hold the movable joints whose name
    starts so at random values in their limits; wheels: the platform's movable joints, which the
    importer holds at 0 (TIAGo's drive wheels, on the way to the contact links)."""

    urdf: Path
    contacts: tuple[str, ...]
    arm_root: str | None = None
    hold: str | None = None
    wheels: tuple[str, ...] = ()


TIAGO_WHEELS = ("wheel_right_joint", "wheel_left_joint")
CASES = {
    "tiago": Case(TIAGO, TIAGO_CONTACTS, wheels=TIAGO_WHEELS),  # the hand's 36 joints carried
    "tiago-hand-held": Case(TIAGO, TIAGO_CONTACTS, hold="hand_", wheels=TIAGO_WHEELS),
    "tiago-no-hand": Case(TIAGO_NO_HAND, TIAGO_CONTACTS, wheels=TIAGO_WHEELS),
    "panda-on-box": Case(PANDA, WHEELS, arm_root="panda_link0"),  # a mimic finger joint
    "ur5-on-box": Case(UR5, WHEELS, arm_root="world"),
}


@dataclass(frozen=True, eq=False)
class Imported:
    """One case imported: our system and parameters, the URDF file Pinocchio reads, the
    joints held (name -> value), the mimic joints (name -> leader, multiplier, offset)."""

    case: Case
    system: RobotSystem
    params: ParameterSet
    urdf: Path
    held: dict[str, float]
    mimic: dict[str, tuple[str, float, float]]


def _urdf_joints(path: Path) -> dict[str, ET.Element]:
    return {j.get("name"): j for j in ET.parse(path).getroot().findall("joint")}


def _origin(element: ET.Element, key: str) -> np.ndarray:
    """``<origin xyz>`` or ``<origin rpy>`` of a joint or a collision (0 0 0 where absent)."""
    origin = element.find("origin")
    return np.array(("0 0 0" if origin is None else origin.get(key, "0 0 0")).split(), dtype=float)


def _limits(joint: ET.Element) -> tuple[float, float]:
    lim = joint.find("limit")
    assert lim is not None
    return float(lim.get("lower", "0")), float(lim.get("upper", "0"))


@cache
def imported(name: str, folder: Path) -> Imported:
    case = CASES[name]
    path = case.urdf
    if case.arm_root is not None:
        path = folder / f"{name}.urdf"
        path.write_text(box_platform(case.urdf.read_text(), case.arm_root))
    joints = _urdf_joints(path)
    rng = np.random.default_rng(sum(map(ord, name)))
    hold: dict[str, float] = {}
    for jname, j in joints.items():
        if case.hold and jname.startswith(case.hold) and j.get("type") in ("revolute", "prismatic"):
            hold[jname] = float(rng.uniform(*_limits(j)))
    doc = system_from_urdf(path, contacts=list(case.contacts), hold=hold, package_dirs=[SHARE])
    system = load_system(doc)
    held = dict.fromkeys(case.wheels, 0.0) | hold
    mimic = {}
    for jname, j in joints.items():
        m = j.find("mimic")
        if m is not None:
            mimic[jname] = (m.get("joint"), float(m.get("multiplier", "1")), float(m.get("offset", "0")))
    return Imported(case, system, load_parameters(None, system), path, held, mimic)


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("urdf")


def pinocchio_q(model, values: dict[str, float]) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Configuration with the free flyer at the identity and each named joint at its value
    (continuous joints: cos, sin)."""
    q = pin.neutral(model)
    for jid in range(2, model.njoints):
        jm = model.joints[jid]
        v = values[model.names[jid]]
        if jm.nq == 2:
            q[jm.idx_q : jm.idx_q + 2] = [np.cos(v), np.sin(v)]
        else:
            assert jm.nq == 1
            q[jm.idx_q] = v
    return q


def full_model(imp: Imported):  # type: ignore[no-untyped-def]
    """Pinocchio's model of the whole URDF on a free flyer (nothing locked, platform inertia
    kept)."""
    return pin.buildModelFromUrdf(str(imp.urdf), pin.JointModelFreeFlyer())


def reduced_model(imp: Imported, *, zero_platform: bool = True):  # type: ignore[no-untyped-def]
    """The reference model: held joints locked at their values, the root body's inertia (the
    platform and everything merged into it) zero."""
    model = full_model(imp)
    lock = [model.getJointId(j) for j in imp.held]
    assert all(0 < jid < model.njoints for jid in lock), imp.held
    q_ref = pinocchio_q(model, {n: imp.held.get(n, 0.0) for n in model.names[2:]})
    reduced = pin.buildReducedModel(model, lock, q_ref)
    platform = pin.Inertia(reduced.inertias[1])
    if zero_platform:
        reduced.inertias[1] = pin.Inertia.Zero()
    return reduced, platform


def smooth_trajectory(
    rng: np.random.Generator, limits: np.ndarray, N: int = N_SAMPLES, T: float = 3.0
) -> tuple[np.ndarray, ...]:
    """t (N,), and q, qd, qdd (N, n): per coordinate a sum of three sines with random
    frequencies, phases and weights, inside the coordinate's limits (+-pi where it has none),
    derivatives analytic."""
    lim = np.where(np.isfinite(limits), limits, [[-np.pi, np.pi]])
    assert np.all(lim[:, 1] > lim[:, 0])
    n = len(lim)
    t = np.linspace(0.0, T, N)
    mid, half = lim.mean(axis=1), 0.45 * (lim[:, 1] - lim[:, 0])
    w = rng.uniform(0.5, 4.0, (n, 3))
    phi = rng.uniform(0, 2 * np.pi, (n, 3))
    c = rng.dirichlet(np.ones(3), n)  # weights summing to 1: |q - mid| <= half
    arg = t[:, None, None] * w + phi
    q = mid + half * (c * np.sin(arg)).sum(axis=2)
    qd = half * (c * w * np.cos(arg)).sum(axis=2)
    qdd = -half * (c * w**2 * np.sin(arg)).sum(axis=2)
    return t, q, qd, qdd


def pinocchio_state(  # type: ignore[no-untyped-def]
    imp: Imported, model, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, base: tuple | None
) -> tuple[np.ndarray, ...]:
    """Pinocchio's (q, v, a) for one sample of our coordinates, mapped by joint name (mimic
    joints from their leader as the URDF says, held joints at their values, still); ``base``
    = (omega_0, domega_0, a_0) in S_0 = the root link frame, or None (fixed)."""
    names = imp.system.tree.coordinate_names
    pos, vel, acc = (dict(zip(names, x, strict=True)) for x in (q, qd, qdd))
    pos |= imp.held  # in the full model (test 2); locked away in the reduced one
    vel |= dict.fromkeys(imp.held, 0.0)
    acc |= dict.fromkeys(imp.held, 0.0)
    for jname, (leader, k, off) in imp.mimic.items():
        if jname not in imp.held and leader in pos:
            pos[jname], vel[jname], acc[jname] = k * pos[leader] + off, k * vel[leader], k * acc[leader]
    qp = pinocchio_q(model, pos)
    w0, dw0, a0 = (np.zeros(3),) * 3 if base is None else base
    v, a = np.zeros(model.nv), np.zeros(model.nv)
    v[3:6], a[:3], a[3:6] = w0, a0, dw0  # free flyer, local frame; v_lin = 0: a_lin classical
    for jid in range(2, model.njoints):
        jm = model.joints[jid]
        assert jm.nv == 1
        v[jm.idx_v], a[jm.idx_v] = vel[model.names[jid]], acc[model.names[jid]]
    return qp, v, a


def pinocchio_wrench(imp: Imported, model, q, qd, qdd, base=None) -> np.ndarray:  # type: ignore[no-untyped-def]
    data = model.createData()
    out = np.empty((len(q), 6))
    for k in range(len(q)):
        b = None if base is None else tuple(x[k] for x in base)
        out[k] = pin.rnea(model, data, *pinocchio_state(imp, model, q[k], qd[k], qdd[k], b))[:6]
    return out


def _rel(ours: np.ndarray, ref: np.ndarray) -> float:
    return float(np.abs(ours - ref).max() / np.abs(ref).max())


# --- 1. base wrench against Pinocchio's URDF parser ------------------------------------------


@pytest.mark.parametrize("name", list(CASES))
def test_base_wrench_equals_pinocchio_urdf_free_flyer(name: str, folder: Path) -> None:
    imp = imported(name, folder)
    system = imp.system
    tree = system.tree
    assert dict(tree.held) == pytest.approx(imp.held)  # the importer held what the reference locks
    model, platform = reduced_model(imp)
    carried = [n for n in model.names[2:] if n not in imp.mimic]
    assert sorted(carried) == sorted(tree.coordinate_names)  # every carried joint is a coordinate
    rng = np.random.default_rng(sum(map(ord, name)))
    _, q, qd, qdd = smooth_trajectory(rng, tree.limits)

    fixed = base_wrench(system, imp.params.p_std, q, qd, qdd)
    ref = pinocchio_wrench(imp, model, q, qd, qdd)
    err_fixed = _rel(fixed, ref)

    w0, dw0, a0 = rng.normal(0, 1.0, (3, N_SAMPLES, 3))
    moving = base_wrench(system, imp.params.p_std, q, qd, qdd, BaseMotion(w0, dw0, a0))
    ref_moving = pinocchio_wrench(imp, model, q, qd, qdd, (w0, dw0, a0))
    err_moving = _rel(moving, ref_moving)
    print(
        f"\n{name}: {system.n_joints} coordinates, rel. error {err_fixed:.1e} fixed, {err_moving:.1e} moving"
    )
    assert err_fixed <= REL
    assert err_moving <= REL
    assert np.abs(moving - fixed).max() > 1e-2 * np.abs(ref).max()  # the base motion mattered

    # the platform is not carried: keeping its inertia in the reference adds exactly its weight
    M, c = platform.mass, platform.lever
    assert M * system.gravity > 1e6 * REL * np.abs(ref).max()  # far above the tolerance
    with_platform = pinocchio_wrench(imp, reduced_model(imp, zero_platform=False)[0], q, qd, qdd)
    weight = np.r_[0.0, 0.0, M * system.gravity, np.cross(c, [0.0, 0.0, M * system.gravity])]
    assert np.abs(with_platform - fixed - weight).max() <= REL * np.abs(with_platform).max()
    assert M == pytest.approx(system.lower_mass, rel=1e-12)


# --- 2. edge moments of still poses against first-principles statics -------------------------


def contact_points(imp: Imported, model, q_pin: np.ndarray) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Lowest points (k, 3) of the contact links' collision shapes in the base link frame, from
    Pinocchio's link placements and the URDF's <collision> elements (spheres; cylinders lying on
    their side: both ends of the bottom line)."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, q_pin)
    links = {link.get("name"): link for link in ET.parse(imp.urdf).getroot().findall("link")}
    z = np.array([0.0, 0.0, 1.0])
    points = []
    for name in imp.case.contacts:
        (col,) = links[name].findall("collision")
        placement = homogeneous(rpy_matrix(_origin(col, "rpy")), _origin(col, "xyz"))
        T = data.oMf[model.getFrameId(name, pin.BODY)].homogeneous @ placement
        (shape,) = list(col.find("geometry"))
        r = float(shape.get("radius"))
        if shape.tag == "sphere":
            points.append(T[:3, 3] - r * z)
        else:
            assert shape.tag == "cylinder" and abs(T[2, 2]) < 1e-9  # a wheel on its side
            half = 0.5 * float(shape.get("length")) * T[:3, 2]
            points += [T[:3, 3] + half - r * z, T[:3, 3] - half - r * z]
    return np.array(points)


@pytest.mark.parametrize("name", list(CASES))
def test_still_pose_edge_moments_equal_weight_times_com_lever(name: str, folder: Path) -> None:
    """M_i = m g (signed horizontal distance of the whole robot's COM inside edge i), the COM
    and the mass from Pinocchio's full model (platform inertia included, nothing locked)."""
    from scipy.spatial import ConvexHull

    imp = imported(name, folder)
    system, tree = imp.system, imp.system.tree
    model = full_model(imp)
    data = model.createData()
    m_total = pin.computeTotalMass(model)
    rng = np.random.default_rng(7 + len(name))
    g = system.gravity
    errors = []
    for _ in range(6):
        lim = np.where(np.isfinite(tree.limits), tree.limits, [[-np.pi, np.pi]])
        pose = rng.uniform(lim[:, 0], lim[:, 1])
        q = np.tile(pose, (3, 1))
        zero = np.zeros_like(q)
        result = analyze(system, imp.params, from_arrays(np.arange(3) * 0.01, q, zero, zero))
        q_pin = pinocchio_state(imp, model, pose, pose * 0, pose * 0, None)[0]
        com = pin.centerOfMass(model, data, q_pin)

        # the polygon: the convex hull of the contacts' lowest points, clockwise from above
        pts = contact_points(imp, model, q_pin)
        hull = pts[ConvexHull(pts[:, :2]).vertices]  # counter-clockwise
        P = system.polygon_b
        assert len(P) == len(hull)
        gap = np.linalg.norm(P[:, None, :2] - hull[None, :, :2], axis=2)
        assert gap.min(axis=1).max() <= 1e-9 and gap.min(axis=0).max() <= 1e-9  # the same points
        assert np.abs(P[:, 2] - pts[:, 2].min()).max() <= 1e-9
        a = np.roll(P, -1, axis=0) - P
        a /= np.linalg.norm(a, axis=1, keepdims=True)
        inward = np.stack([a[:, 1], -a[:, 0]], axis=1)  # right of the edge: inside when clockwise
        assert np.all(np.einsum("ij,ij->i", P.mean(axis=0)[None, :2] - P[:, :2], inward) > 0)
        lever = np.einsum("ij,ij->i", com[None, :2] - P[:, :2], inward)  # > 0: COM inside edge i
        expected = m_total * g * lever
        assert result.M.shape == (3, len(P))
        err = float(np.abs(result.M - expected).max() / np.abs(expected).max())
        errors.append(err)
        assert err <= REL
    assert result.summary["total_mass_kg"] == pytest.approx(m_total, rel=1e-12)
    print(f"\n{name}: edge moments of still poses, max rel. error {max(errors):.2e}")


# --- 3. the UR5 as an MDH chain against its URDF ---------------------------------------------

UR5_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
UR5_DH = {"d1": 0.089159, "a2": -0.425, "a3": -0.39225, "d4": 0.10915, "d5": 0.09465, "d6": 0.0823}
"""The UR5's published (standard) DH lengths, m."""


def ur5_mdh(joints: dict[str, ET.Element]) -> tuple[list[list[float]], list[float]]:
    """MDH rows [alpha, d, theta_offset, r] and flange of the UR5 from the URDF's joint origins,
    with S_0 = the URDF's base_link frame and every z_i the URDF joint axis itself (same sense),
    so that q_i is the URDF joint angle.

    At q = 0 the URDF arm lies along +x with axes z, y, y, y, -z, y: the shoulder_lift and wrist_1
    origins turn by pitch p (the file's 1.57079632679 ~ pi/2) about y, their own axis, so the
    pitch is joint 2's and joint 4's theta offset p - pi/2 (0 to 5e-12) of an MDH frame whose
    x is +x for p = pi/2.  Axes 1 and 2 meet at height d1; axes 2, 3, 4 are parallel
    (d = |a2|, |a3| along x); axes 4 and 5 meet d4 along y; axes 5 and 6 meet d5 below that;
    the flange is d6 along z_6."""
    xyz = {n: _origin(j, "xyz") for n, j in joints.items()}
    rpy = {n: _origin(j, "rpy") for n, j in joints.items()}
    axis = {n: tuple(float(v) for v in joints[n].find("axis").get("xyz").split()) for n in UR5_JOINTS}
    assert [axis[n] for n in UR5_JOINTS] == [(0, 0, 1), (0, 1, 0), (0, 1, 0), (0, 1, 0), (0, 0, 1), (0, 1, 0)]
    p2, p4 = rpy["shoulder_lift_joint"][1], rpy["wrist_1_joint"][1]
    assert abs(p2 - np.pi / 2) < 1e-10 and abs(p4 - np.pi / 2) < 1e-10
    assert all(
        abs(rpy[n]).max() == 0 for n in UR5_JOINTS if n not in ("shoulder_lift_joint", "wrist_1_joint")
    )
    assert rpy["shoulder_lift_joint"][[0, 2]].tolist() == rpy["wrist_1_joint"][[0, 2]].tolist() == [0, 0]
    offsets = np.array([xyz[n] for n in (*UR5_JOINTS, "ee_fixed_joint")])
    used = np.zeros_like(offsets, dtype=bool)  # the components the table takes; the others are 0
    used[[0, 2, 3, 5], 2] = used[[1, 2, 4, 6], 1] = True
    assert np.all(offsets[~used] == 0)
    d1 = xyz["shoulder_pan_joint"][2]
    a2, a3 = xyz["elbow_joint"][2], xyz["wrist_1_joint"][2]
    d4 = xyz["shoulder_lift_joint"][1] + xyz["elbow_joint"][1] + xyz["wrist_2_joint"][1]
    d5, d6 = xyz["wrist_3_joint"][2], xyz["ee_fixed_joint"][1]
    ours = {"d1": d1, "a2": -a2, "a3": -a3, "d4": d4, "d5": d5, "d6": d6}  # UR's DH base is turned by pi
    assert ours == pytest.approx(UR5_DH, abs=1e-12)
    h = np.pi / 2
    dh = [
        [0, 0, 0, d1],
        [-h, 0, p2 - h, 0],
        [0, a2, 0, 0],
        [0, a3, p4 - h, d4],
        [-h, 0, 0, d5],
        [h, 0, 0, 0],
    ]
    return [[float(v) for v in row] for row in dh], [0.0, 0.0, 0.0, float(d6)]


def _std_row(inertia) -> list[float]:  # type: ignore[no-untyped-def]
    """Standard parameters of a Pinocchio inertia (J about the frame origin)."""
    m, c, I_c = inertia.mass, inertia.lever, inertia.inertia
    J = I_c + m * (c @ c * np.eye(3) - np.outer(c, c))
    return [J[0, 0], J[0, 1], J[0, 2], J[1, 1], J[1, 2], J[2, 2], *(m * c), m]


def test_ur5_mdh_chain_equals_its_urdf(folder: Path) -> None:
    imp = imported("ur5-on-box", folder)
    urdf_system = imp.system
    joints = _urdf_joints(imp.urdf)
    dh, flange = ur5_mdh(joints)
    model = full_model(imp)
    data = model.createData()
    assert list(model.names)[2:] == list(UR5_JOINTS)
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    T_b_0 = data.oMf[model.getFrameId("base_link", pin.BODY)].homogeneous  # S_0 on the box
    assert np.abs(T_b_0[:3, :3] - rpy_matrix(MOUNT_RPY)).max() <= 1e-12
    assert np.abs(T_b_0[:3, 3] - MOUNT_XYZ).max() <= 1e-12
    R_b_0, p_b_0 = T_b_0[:3, :3], T_b_0[:3, 3]

    platform = urdf_system.spec.platform
    mdh_doc = {
        "name": "ur5-mdh",
        "gravity": urdf_system.gravity,
        "arm": {"dh": dh, "flange": flange, "joint_names": list(UR5_JOINTS)},
        "mount": {"R_b_0": R_b_0.tolist(), "p_b_0": p_b_0.tolist()},
        "platform": {
            "support_polygon": urdf_system.polygon_b.tolist(),
            "edge_inertia": urdf_system.edge_inertia.tolist(),
            "bodies": [{"name": b.name, "mass": b.mass, "com": list(b.com)} for b in platform.bodies],
        },
    }
    mdh_system = load_system(mdh_doc)
    assert np.array_equal(mdh_system.polygon_b, urdf_system.polygon_b)
    assert np.array_equal(mdh_system.edge_inertia, urdf_system.edge_inertia)

    # the constant transform C_i from the URDF link frame i (Pinocchio's joint frame) to MDH frame i
    def poses(q: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
        R, p = forward_kinematics(mdh_system, q[None, :])
        mdh = [T_b_0 @ homogeneous(R[0, i], p[0, i]) for i in range(6)]
        pin.forwardKinematics(model, data, pinocchio_state(imp, model, q, q * 0, q * 0, None)[0])
        return [data.oMi[i + 2].homogeneous for i in range(6)], mdh

    urdf0, mdh0 = poses(np.zeros(6))
    C = [np.linalg.inv(U) @ D for U, D in zip(urdf0, mdh0, strict=True)]
    for i, name in enumerate(UR5_JOINTS):
        axis = np.array(joints[name].find("axis").get("xyz").split(), dtype=float)
        assert np.abs(C[i][:3, 2] - axis).max() <= 1e-12  # z_i is the URDF axis, same sense
        assert np.abs(np.cross(C[i][:3, 3], axis)).max() <= 1e-12  # the MDH origin is on the axis
    rng = np.random.default_rng(5)
    t, q, qd, qdd = smooth_trajectory(rng, urdf_system.tree.limits)
    for k in range(0, N_SAMPLES, 24):  # q means the same joint angle in both
        urdf_k, mdh_k = poses(q[k])
        for i in range(6):
            assert np.abs(urdf_k[i] @ C[i] - mdh_k[i]).max() <= 1e-12

    # the URDF's inertials (Pinocchio's, per joint) moved into the MDH link frames
    P = np.array([_std_row(pin.SE3(C[i]).actInv(model.inertias[i + 2])) for i in range(6)])
    mdh_params = parameters_from_dict({"format": "standard", "links": P.tolist()}, mdh_system)
    assert mdh_params.arm_mass == pytest.approx(imp.params.arm_mass, rel=1e-14)

    X_b_0 = wrench_transform(R_b_0, p_b_0)
    ours_urdf = analyze(urdf_system, imp.params, from_arrays(t, q, qd, qdd))
    ours_mdh = analyze(mdh_system, mdh_params, from_arrays(t, q, qd, qdd))
    errors = {"wrench": _rel(ours_mdh.f_base_0 @ X_b_0.T, ours_urdf.f_base_0)}
    for key in ("M", "alpha_i", "alpha", "alpha_hat", "margin_mm"):
        errors[key] = _rel(getattr(ours_mdh, key), getattr(ours_urdf, key))
    assert np.array_equal(ours_mdh.critical_edge, ours_urdf.critical_edge)
    assert ours_mdh.alpha_nom == pytest.approx(ours_urdf.alpha_nom, rel=REL)

    # a moving platform: the same motion of S_b, given to the MDH system as the motion of S_0
    w_b, dw_b, a_b = rng.normal(0, 1.0, (3, N_SAMPLES, 3))
    a_0b = a_b + np.cross(dw_b, p_b_0) + np.cross(w_b, np.cross(w_b, p_b_0))  # the S_0 origin, in S_b
    moving_urdf = base_wrench(urdf_system, imp.params.p_std, q, qd, qdd, BaseMotion(w_b, dw_b, a_b))
    base_0 = BaseMotion(w_b @ R_b_0, dw_b @ R_b_0, a_0b @ R_b_0)
    moving_mdh = base_wrench(mdh_system, P, q, qd, qdd, base_0)
    errors["moving wrench"] = _rel(moving_mdh @ X_b_0.T, moving_urdf)
    print("\nur5 MDH vs URDF, max rel. errors: " + ", ".join(f"{k} {v:.2e}" for k, v in errors.items()))
    print(f"critical edges visited: {sorted(set(ours_urdf.critical_edge.tolist()))}")
    assert max(errors.values()) <= REL
