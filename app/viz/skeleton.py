"""The robot drawn as a skeleton: one frame per body, bones between joint origins, joint housings.

Frames (poses in S_0, set per sample by :func:`app.viz.scene.update_frame`): ``/arm/link_0`` is
S_0, ``/arm/link_1 .. /arm/link_nb`` the bodies in the tree's order (an MDH chain's S_1..S_n),
``/arm/flange`` the payload site S_e with axes.  Bones are children of a body's frame, constant
in it: an MDH row's two (RotX TransX first, then RotZ TransZ) for a chain; for a tree, the bone
from the parent's origin to the joint's placement ``p_pl`` (a prismatic joint's travel is the
gap to the child).  The housing of a joint is a cylinder along its axis.  Sizes are for display
only.  With the robot's own meshes (:mod:`app.viz.robot_meshes`) the bones are left out.
"""

from __future__ import annotations

import numpy as np
import viser
import viser.transforms as vtf

from tipover.core.mechanics.kinematics import link_offset
from tipover.core.model.system import RobotSystem

BONE_RADIUS_M = 0.04
JOINT_RADIUS_M, JOINT_LENGTH_M = 0.055, 0.12
BONE_RGB, JOINT_RGB = (190, 194, 204), (90, 110, 140)


def _along(u: np.ndarray) -> vtf.SO3:
    """The rotation taking z to the unit vector u."""
    axis = np.cross([0.0, 0.0, 1.0], u)
    s = float(np.linalg.norm(axis))
    if s > 1e-12:
        return vtf.SO3.exp(axis / s * float(np.arctan2(s, u[2])))
    return vtf.SO3.from_x_radians(0.0 if u[2] > 0 else np.pi)


def add_bone(
    scene: viser.SceneApi, name: str, a: np.ndarray, b: np.ndarray, radius: float = BONE_RADIUS_M
) -> None:
    """A cylinder from a to b (3,) m, in the parent frame (viser cylinders run along local z)."""
    d = b - a
    length = float(np.linalg.norm(d))
    if length < 1e-9:
        return
    rot = _along(d / length)
    scene.add_cylinder(
        name, radius=radius, height=length, color=BONE_RGB, wxyz=rot.wxyz, position=(a + b) / 2
    )


def add_skeleton(
    scene: viser.SceneApi, system: RobotSystem, *, bones: bool = True
) -> tuple[viser.FrameHandle, list[viser.FrameHandle]]:
    """``/arm`` and its body frames; returns (``/arm``, [bodies..., flange])."""
    tree = system.tree
    arm = scene.add_frame("/arm", show_axes=False)
    nb = tree.n_bodies
    names = [f"/arm/link_{k}" for k in range(nb + 1)] + ["/arm/flange"]
    frames = [scene.add_frame(name, show_axes=False) for name in names[: nb + 1]]
    frames.append(scene.add_frame(names[-1], axes_length=0.1, axes_radius=0.006))
    if not bones:
        return arm, frames[1:]
    if system.dh is not None and system.flange is not None:  # the MDH rows' two bones each
        for k, (alpha, d, _, r) in enumerate([*system.dh, system.flange]):
            elbow = np.array([d, 0.0, 0.0])
            add_bone(scene, f"{names[k]}/bone_d", np.zeros(3), elbow)
            add_bone(scene, f"{names[k]}/bone_r", elbow, link_offset(alpha, d, r))
    else:
        radius = BONE_RADIUS_M / 2  # a tree's bodies are many and small
        for i in range(nb):
            parent = names[int(tree.parent[i]) + 1]
            add_bone(scene, f"{parent}/bone_{i + 1}", np.zeros(3), np.asarray(tree.p_pl[i]), radius)
        add_bone(scene, f"{names[tree.tool_body + 1]}/bone_e", np.zeros(3), np.asarray(tree.p_tool), radius)
    for i in range(nb):
        scene.add_cylinder(
            f"{names[i + 1]}/joint",
            radius=JOINT_RADIUS_M if system.dh is not None else JOINT_RADIUS_M / 2,
            height=JOINT_LENGTH_M if system.dh is not None else JOINT_LENGTH_M / 2,
            color=JOINT_RGB,
            wxyz=_along(np.asarray(tree.axis[i])).wxyz,
        )
    return arm, frames[1:]
