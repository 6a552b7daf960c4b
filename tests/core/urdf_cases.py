"""Shared by the URDF tests: where example-robot-data's URDFs are, a small URDF template, and
the poses of our tree and of Pinocchio's model to compare."""

from __future__ import annotations

import importlib.metadata
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from tipover.core.frames import homogeneous
from tipover.core.model.system import RobotSystem

SHARE = Path(str(importlib.metadata.distribution("example-robot-data").locate_file("cmeel.prefix/share")))
"""The ``share/`` folder of example-robot-data: its meshes are ``package://example-robot-data/...``."""
ROBOTS = SHARE / "example-robot-data" / "robots"
TIAGO = ROBOTS / "tiago_description" / "robots" / "tiago.urdf"
TIAGO_NO_HAND = ROBOTS / "tiago_description" / "robots" / "tiago_no_hand.urdf"
UR5 = ROBOTS / "ur_description" / "urdf" / "ur5_robot.urdf"
PANDA = ROBOTS / "panda_description" / "urdf" / "panda.urdf"
TIAGO_CONTACTS = [
    "wheel_right_link",
    "wheel_left_link",
    "caster_front_right_2_link",
    "caster_front_left_2_link",
    "caster_back_right_2_link",
    "caster_back_left_2_link",
]


def cart_under(urdf_text: str, arm_root: str, mount_xyz: str = "0.1 0 0.5") -> str:
    """The URDF with a box platform link ``cart`` (50 kg) under its root link ``arm_root`` (a
    fixed joint at ``mount_xyz``) and four sphere wheels (r = 0.05 m) at (±0.3, ±0.2, −0.45) in
    the cart frame: their lowest points at (±0.3, ±0.2, −0.5)."""
    wheels = "".join(
        f"""
  <link name="wheel_{k}"><collision><geometry><sphere radius="0.05"/></geometry></collision></link>
  <joint name="wheel_{k}_joint" type="fixed"><parent link="cart"/><child link="wheel_{k}"/>
    <origin xyz="{x} {y} -0.45"/></joint>"""
        for k, (x, y) in enumerate([(0.3, 0.2), (0.3, -0.2), (-0.3, -0.2), (-0.3, 0.2)], start=1)
    )
    extra = f"""
  <link name="cart">
    <inertial><origin xyz="0 0 -0.2"/><mass value="50"/>
      <inertia ixx="2" ixy="0" ixz="0" iyy="3" iyz="0" izz="4"/></inertial>
    <collision><geometry><box size="0.7 0.5 0.4"/></geometry></collision>
  </link>
  <joint name="cart_to_arm" type="fixed"><parent link="cart"/><child link="{arm_root}"/>
    <origin xyz="{mount_xyz}"/></joint>{wheels}
"""
    head, _, _ = urdf_text.rpartition("</robot>")
    return head + extra + "</robot>\n"


def masses(urdf: str | Path) -> dict[str, float]:
    """Every link's ``<inertial><mass value>`` (0 without inertial), read with plain ElementTree."""
    root = ET.fromstring(Path(urdf).read_text()) if isinstance(urdf, Path) else ET.fromstring(urdf)
    out = {}
    for link in root.findall("link"):
        m = link.find("inertial/mass")
        out[link.get("name")] = 0.0 if m is None else float(m.get("value"))
    return out


def subtree_links(urdf: str | Path, joint: str) -> set[str]:
    """The links below ``joint`` (its child and everything under it), read with ElementTree."""
    root = ET.fromstring(Path(urdf).read_text()) if isinstance(urdf, Path) else ET.fromstring(urdf)
    kids: dict[str, list[str]] = {}
    child_of = {}
    for j in root.findall("joint"):
        kids.setdefault(j.find("parent").get("link"), []).append(j.find("child").get("link"))
        child_of[j.get("name")] = j.find("child").get("link")
    out, stack = set(), [child_of[joint]]
    while stack:
        link = stack.pop()
        out.add(link)
        stack += kids.get(link, [])
    return out


def tree_link_poses(system: RobotSystem, q: np.ndarray) -> dict[str, np.ndarray]:
    """Pose (4, 4) of every body frame and merged link in the base link frame at coordinates
    q (n,): ``KinematicTree.body_transforms`` composed along the parents."""
    tree = system.tree
    A, p = tree.body_transforms(tree.joint_values(q[None, :]))
    T: list[np.ndarray] = []
    for i in range(tree.n_bodies):
        Ti = homogeneous(A[0, i], p[0, i])
        T.append(Ti if tree.parent[i] < 0 else T[tree.parent[i]] @ Ti)
    return {name: T[b] @ homogeneous(R, x) for name, (b, R, x) in tree.link_bodies.items()}


def pinocchio_q(model, values: dict[str, float]):
    """Pinocchio configuration with each named joint at its value (continuous joints: cos, sin;
    joints not named at 0)."""
    import pinocchio as pin

    q = pin.neutral(model)
    for jid in range(1, model.njoints):
        jm, v = model.joints[jid], values.get(model.names[jid], 0.0)
        if jm.nq == 2:
            q[jm.idx_q : jm.idx_q + 2] = [np.cos(v), np.sin(v)]
        else:
            q[jm.idx_q] = v
    return q


def joint_values(system: RobotSystem, q: np.ndarray) -> dict[str, float]:
    """Every joint's value: the trajectory coordinates q, the mimic joints, the held joints."""
    tree = system.tree
    out = dict(tree.held)
    out.update(zip(tree.joint_names, tree.joint_values(q[None, :])[0], strict=True))
    return out


def random_coordinates(system: RobotSystem, rng: np.random.Generator) -> np.ndarray:
    lim = np.where(np.isfinite(system.tree.limits), system.tree.limits, [[-np.pi, np.pi]])
    return rng.uniform(lim[:, 0], lim[:, 1])


def max_pose_error(system: RobotSystem, model, q: np.ndarray) -> tuple[float, int]:
    """Largest difference between our link poses and Pinocchio's ``oMf`` relative to the base
    link's, over every link of the tree, and the number of links compared."""
    import pinocchio as pin

    data = model.createData()
    pin.forwardKinematics(model, data, pinocchio_q(model, joint_values(system, q)))
    pin.updateFramePlacements(model, data)
    base = data.oMf[model.getFrameId(system.tree.base_link, pin.BODY)].homogeneous
    ours = tree_link_poses(system, q)
    err = 0.0
    for name, T in ours.items():
        theirs = np.linalg.inv(base) @ data.oMf[model.getFrameId(name, pin.BODY)].homogeneous
        err = max(err, float(np.abs(T - theirs).max()))
    return err, len(ours)
