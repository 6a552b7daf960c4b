"""Shared by test_urdf_advisor_identification: URDF robots imported with a named tool link, smooth
motions inside their joint limits, Pinocchio's free-flyer model of the same URDF (with a payload
body fixed at the tool frame) and a Fourier excitation kept inside the joint limits."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from tipover.core.identification import synthetic
from tipover.core.mechanics.kinematics import BaseMotion
from tipover.core.model.system import RobotSystem, load_system
from tipover.core.model.urdf import system_from_urdf

from .urdf_cases import SHARE, TIAGO_CONTACTS, TIAGO_NO_HAND, UR5, cart_under

CART_WHEELS = ("wheel_1", "wheel_2", "wheel_3", "wheel_4")


@dataclass(frozen=True)
class Case:
    """urdf: the robot's file; contacts: the links it stands on; tool: the link payloads are
    held at; arm_root: put the arm on :func:`urdf_cases.cart_under`'s box cart by this link."""

    urdf: Path
    contacts: tuple[str, ...]
    tool: str
    arm_root: str | None = None


CASES = {
    "tiago-no-hand": Case(TIAGO_NO_HAND, tuple(TIAGO_CONTACTS), "arm_tool_link"),
    "ur5-on-cart": Case(UR5, CART_WHEELS, "tool0", arm_root="world"),
}


@dataclass(frozen=True, eq=False)
class Robot:
    """One case imported: the system file (JSON object), the system, the URDF Pinocchio reads."""

    name: str
    doc: dict
    system: RobotSystem
    urdf: Path
    tool: str


@cache
def import_robot(name: str, folder: Path, tool: str | None = None) -> Robot:
    """The case imported by ``system_from_urdf`` (default base link: the URDF's root) with
    ``tool`` (default the case's tool link)."""
    case = CASES[name]
    path = case.urdf
    if case.arm_root is not None:
        path = folder / f"{name}.urdf"
        path.write_text(cart_under(case.urdf.read_text(), case.arm_root))
    tool = tool or case.tool
    doc = system_from_urdf(path, contacts=list(case.contacts), package_dirs=[SHARE], tool=tool)
    return Robot(name, doc, load_system(doc), path, tool)


def limits_or(system: RobotSystem, cap: float) -> tuple[np.ndarray, np.ndarray]:
    """Middle and half width (n,) of every coordinate's range (+-pi where it has none), the
    half width at most ``cap``."""
    lim = np.where(np.isfinite(system.tree.limits), system.tree.limits, [[-np.pi, np.pi]])
    return lim.mean(axis=1), np.minimum(0.5 * (lim[:, 1] - lim[:, 0]), cap)


def smooth_motion(
    system: RobotSystem, seed: int, *, T: float = 2.0, N: int = 301, fraction: float = 0.9, cap: float = 1.2
) -> tuple[np.ndarray, ...]:
    """t (N,) and q, qd, qdd (N, n): per coordinate a sum of three sines (random frequencies
    1-4 rad/s, phases, weights summing to 1) about the middle of its range, at most
    ``fraction`` of the half range (itself at most ``cap``) away; derivatives analytic."""
    rng = np.random.default_rng(seed)
    mid, half = limits_or(system, cap)
    n = system.n_joints
    t = np.linspace(0.0, T, N)
    w = rng.uniform(1.0, 4.0, (n, 3))
    phi = rng.uniform(0, 2 * np.pi, (n, 3))
    c = rng.dirichlet(np.ones(3), n)
    arg = t[:, None, None] * w + phi
    amp = fraction * half
    q = mid + amp * (c * np.sin(arg)).sum(axis=2)
    qd = amp * (c * w * np.cos(arg)).sum(axis=2)
    qdd = -amp * (c * w**2 * np.sin(arg)).sum(axis=2)
    return t, q, qd, qdd


def random_base_motion(seed: int, N: int) -> BaseMotion:
    """Angular velocity, angular and linear acceleration of S_0 (N, 3) each, N(0, 1) SI."""
    w0, dw0, a0 = np.random.default_rng(seed).normal(0, 1.0, (3, N, 3))
    return BaseMotion(w0, dw0, a0)


def excitation_in_limits(
    system: RobotSystem, *, seed: int, period_s: float, amplitude_rad: float, speed_rad_s: float
) -> dict:
    """:func:`synthetic.excitation` about the middle of every joint's range, each joint's motion
    (a and b rows) scaled down so that it stays within 0.4 of its range from the middle.

    The generator moves every joint up to ``amplitude_rad`` (it thinks in radians): TIAGo's
    prismatic torso (0 .. 0.35 m) would leave its range, so its motion is scaled to +-0.14 m
    (and its speed with it, at most 0.14 / amplitude_rad x speed_rad_s m/s)."""
    mid, half = limits_or(system, np.inf)
    doc = synthetic.excitation(
        system, seed=seed, period_s=period_s, amplitude_rad=amplitude_rad, speed_rad_s=speed_rad_s, q0=mid
    )
    k = np.minimum(1.0, 0.8 * half / amplitude_rad)
    a, b = np.array(doc["a"]) * k[:, None], np.array(doc["b"]) * k[:, None]
    q0 = mid + k * (np.array(doc["q0"]) - mid)  # q = q0 + F(t): the mean-removing shift scales too
    return doc | {"a": a.tolist(), "b": b.tolist(), "q0": q0.tolist()}


# --- Pinocchio -------------------------------------------------------------------------------


def pinocchio_model(robot: Robot):  # type: ignore[no-untyped-def]
    """``pin.buildModelFromUrdf(urdf, JointModelFreeFlyer())``: the free flyer is the root link,
    which is our S_0 (the default base link)."""
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(robot.urdf), pin.JointModelFreeFlyer())
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    base = data.oMf[model.getFrameId(robot.system.tree.base_link, pin.BODY)].homogeneous
    assert np.abs(base - np.eye(4)).max() == 0.0  # the base link is the free flyer's body
    return model


def with_point_payload(model, link: str, mass: float, com_e, inertia_e=None):  # type: ignore[no-untyped-def]
    """A copy of the model with a rigid payload (mass kg, COM ``com_e`` m and inertia about it
    ``inertia_e`` kg m^2 in the frame of the URDF link ``link``) added to the joint that link
    moves with, through the link frame's placement in that joint's frame."""
    import pinocchio as pin

    out = pin.Model(model)
    frame = model.frames[model.getFrameId(link, pin.BODY)]
    X = frame.placement  # link frame in the joint frame
    I_c = np.zeros((3, 3)) if inertia_e is None else X.rotation @ np.asarray(inertia_e) @ X.rotation.T
    payload = pin.Inertia(mass, X.act(np.asarray(com_e, dtype=float)), I_c)
    out.inertias[frame.parentJoint] = out.inertias[frame.parentJoint] + payload
    return out


def pinocchio_base_wrench(
    robot: Robot, model, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, base: BaseMotion | None = None
) -> np.ndarray:  # type: ignore[no-untyped-def]
    """(N, 6) ``rnea(...)[:6]``: the wrench the root (the platform) exerts on everything it
    carries, in the root link frame about its origin; the held joints (TIAGo's wheels) at their
    held values, still; the free flyer at the identity, ``v = [0, omega]``, ``a = [a_0, domega]``."""
    import pinocchio as pin

    tree = robot.system.tree
    held = dict(tree.held)
    data = model.createData()
    out = np.empty((len(q), 6))
    for k in range(len(q)):
        pos = held | dict(zip(tree.coordinate_names, q[k], strict=True))
        vel = dict(zip(tree.coordinate_names, qd[k], strict=True))
        acc = dict(zip(tree.coordinate_names, qdd[k], strict=True))
        qp, v, a = pin.neutral(model), np.zeros(model.nv), np.zeros(model.nv)
        for jid in range(2, model.njoints):
            jm, name = model.joints[jid], model.names[jid]
            assert name in pos, name  # every joint is a coordinate or held (no mimic joints here)
            if jm.nq == 2:
                qp[jm.idx_q : jm.idx_q + 2] = [np.cos(pos[name]), np.sin(pos[name])]
            else:
                qp[jm.idx_q] = pos[name]
            v[jm.idx_v], a[jm.idx_v] = vel.get(name, 0.0), acc.get(name, 0.0)
        if base is not None:
            v[3:6], a[:3], a[3:6] = base.omega_0[k], base.a_0[k], base.domega_0[k]
        out[k] = pin.rnea(model, data, qp, v, a)[:6]
    return out


def pinocchio_wrench_regressor(robot: Robot, model, samples: int, seed: int) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Pinocchio's base wrench regressor (the free flyer's rows of
    ``computeJointTorqueRegressor``), stacked over random states (q inside the limits, qd, qdd
    N(0, 2)), with the columns of the carried bodies only: (6 samples, 10 n_carried)."""
    import pinocchio as pin

    tree = robot.system.tree
    rng = np.random.default_rng(seed)
    mid, half = limits_or(robot.system, np.pi)
    data = model.createData()
    carried = [jid for jid in range(2, model.njoints) if model.names[jid] in tree.coordinate_names]
    cols = np.concatenate([np.arange(10 * (jid - 1), 10 * jid) for jid in carried])
    rows = []
    for _ in range(samples):
        values = dict(zip(tree.coordinate_names, rng.uniform(mid - half, mid + half), strict=True))
        qp, v, a = pin.neutral(model), np.zeros(model.nv), np.zeros(model.nv)
        for jid in carried:
            jm = model.joints[jid]
            assert jm.nq == 1
            qp[jm.idx_q] = values[model.names[jid]]
            v[jm.idx_v], a[jm.idx_v] = rng.normal(0, 2.0, 2)
        rows.append(pin.computeJointTorqueRegressor(model, data, qp, v, a)[:6, cols])
    return np.vstack(rows)
