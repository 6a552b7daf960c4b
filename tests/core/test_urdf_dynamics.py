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

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from tipover.core.analysis import analyze
from tipover.core.frames import homogeneous
from tipover.core.mechanics.dynamics import base_wrench
from tipover.core.mechanics.kinematics import BaseMotion
from tipover.core.model.system import RobotSystem, load_system
from tipover.core.model.tree import rpy_matrix
from tipover.core.model.urdf import system_from_urdf
from tipover.core.motion.readers import from_arrays
from tipover.core.parameters.parameter_set import ParameterSet, load_parameters

from .urdf_cases import PANDA, SHARE, TIAGO, TIAGO_CONTACTS, TIAGO_NO_HAND, UR5

pin = pytest.importorskip("pinocchio")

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
