"""Random kinematic trees and their Pinocchio twins, built joint by joint (no URDF in between).

A twin has a free-flyer root at S_0 (its body massless), then one Pinocchio joint per body of
our tree with the same placement, a ``RevoluteUnaligned`` / ``PrismaticUnaligned`` joint about
the same axis, and the same inertia.  A mimic joint is an ordinary joint in the twin whose q, v
and a the caller sets from its leader's (:func:`twin_state`).  Pinocchio's RNEA then gives the
root joint's wrench: the platform's wrench on everything it carries, in S_0.
"""

from __future__ import annotations

import numpy as np

from tipover.core.model.system import RobotSystem, SystemSpec, system_from_spec
from tipover.core.model.tree import REVOLUTE

BOX_POLYGON = [[0.3, 0.25, 0.0], [0.3, -0.25, 0.0], [-0.3, -0.25, 0.0], [-0.3, 0.25, 0.0]]


def random_tree_system(rng: np.random.Generator, n_bodies: int, *, mimic: bool = True) -> RobotSystem:
    """A random tree of ``n_bodies`` (branches, prismatic joints, unaligned axes, a mimic joint)
    on a box platform, S_0 = S_b (z up)."""
    bodies = []
    coordinates: list[str] = []
    for i in range(n_bodies):
        parent = None if i == 0 else (None if rng.random() < 0.15 else f"b{int(rng.integers(0, i))}")
        axis = rng.normal(size=3)
        if rng.random() < 0.3:  # many real axes are a frame axis
            axis = np.eye(3)[int(rng.integers(0, 3))] * rng.choice([-1.0, 1.0])
        body = {
            "name": f"b{i}",
            "joint": f"j{i}",
            "type": "prismatic" if rng.random() < 0.25 else "revolute",
            "parent": parent,
            "xyz": rng.uniform(-0.3, 0.3, 3).tolist(),
            "rpy": rng.uniform(-np.pi, np.pi, 3).tolist(),
            "axis": axis.tolist(),
        }
        if mimic and i == n_bodies - 1 and coordinates:
            body["mimic"] = {"joint": coordinates[0], "multiplier": -1.7, "offset": 0.3}
        else:
            coordinates.append(f"j{i}")
        bodies.append(body)
    spec = SystemSpec.model_validate(
        {
            "name": f"random-tree-{n_bodies}",
            "arm": {"tree": {"base_link": "base", "bodies": bodies, "tool": {"body": f"b{n_bodies - 1}"}}},
            "mount": {"R_b_0": np.eye(3).tolist(), "p_b_0": [0.0, 0.0, 0.0]},
            "platform": {
                "support_polygon": BOX_POLYGON,
                "edge_inertia": [3.0] * 4,
                "bodies": [{"name": "platform", "mass": 40.0, "com": [0.0, 0.0, 0.2]}],
            },
        }
    )
    return system_from_spec(spec)


def pinocchio_tree_twin(system: RobotSystem, p_std: np.ndarray):  # type: ignore[no-untyped-def]
    """The tree as a Pinocchio model on a massless free-flyer at S_0 (world = S_0)."""
    import pinocchio as pin

    tree = system.tree
    model = pin.Model()
    model.gravity = pin.Motion(np.r_[system.g_0, 0.0, 0.0, 0.0])
    root = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    ids = []
    for i in range(tree.n_bodies):
        parent = root if tree.parent[i] < 0 else ids[tree.parent[i]]
        x, y, z = tree.axis[i]
        joint = (
            pin.JointModelRevoluteUnaligned(x, y, z)
            if tree.kind[i] == REVOLUTE
            else pin.JointModelPrismaticUnaligned(x, y, z)
        )
        jid = model.addJoint(parent, joint, pin.SE3(tree.R_pl[i], tree.p_pl[i]), tree.joint_names[i])
        Jxx, Jxy, Jxz, Jyy, Jyz, Jzz, sx, sy, sz, m = p_std[i]
        c = np.array([sx, sy, sz]) / m
        J_O = np.array([[Jxx, Jxy, Jxz], [Jxy, Jyy, Jyz], [Jxz, Jyz, Jzz]])
        model.appendBodyToJoint(
            jid, pin.Inertia(m, c, J_O - m * (c @ c * np.eye(3) - np.outer(c, c))), pin.SE3.Identity()
        )
        ids.append(jid)
    return model, model.createData()


def twin_state(
    system: RobotSystem, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, base: tuple | None = None
):  # type: ignore[no-untyped-def]
    """Pinocchio's (q, v, a) for one sample of our coordinates q, qd, qdd (n,), the root at
    the identity pose; ``base`` = (omega_0, domega_0, a_0) in S_0 (a_0 the classical
    acceleration of the S_0 origin; its velocity is taken 0, which changes no wrench)."""
    tree = system.tree
    qj = q[tree.coordinate] * tree.multiplier + tree.offset
    vj, aj = (x[tree.coordinate] * tree.multiplier for x in (qd, qdd))
    w0, dw0, a0 = (np.zeros(3),) * 3 if base is None else base
    q_pin = np.r_[np.zeros(3), 0.0, 0.0, 0.0, 1.0, qj]
    v_pin = np.r_[np.zeros(3), w0, vj]
    a_pin = np.r_[a0, dw0, aj]  # spatial = classical linear acceleration when v_lin = 0
    return q_pin, v_pin, a_pin
