"""Platform paths as read: the platform's pose, twist or wheel angles, one row per sample.

Three forms (``PlatformPath.kind``): ``"pose"`` ``x, y`` (m) and ``phi`` (rad), the pose of F in
W (CSV columns ``x, y, phi``; JSON ``multi_dof_joint_trajectory`` transforms, ROS quaternion
order x, y, z, w); ``"twist"`` ``v`` (m/s) and ``omega`` (rad/s); ``"wheels"`` ``theta_l,
theta_r`` (rad).  What a path does to the arm is :mod:`core.mechanics.platform_motion`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from tipover.core.errors import InputError
from tipover.core.motion.ros_time import json_duration

PlatformKind = Literal["pose", "twist", "wheels"]
CSV_GROUPS: dict[PlatformKind, tuple[str, ...]] = {
    "pose": ("x", "y", "phi"),
    "twist": ("v", "omega"),
    "wheels": ("theta_l", "theta_r"),
}
CSV_COLUMNS = tuple(name for group in CSV_GROUPS.values() for name in group)
TILT_TOLERANCE_RAD = 1e-3
"""Largest accepted roll/pitch of a JSON platform orientation (the model is planar)."""


@dataclass(frozen=True, eq=False)
class PlatformPath:
    """Platform samples as read, one row per trajectory sample.

    kind : "pose" (x m, y m, phi rad), "twist" (v m/s, omega rad/s) or "wheels"
        (theta_l rad, theta_r rad); see the module docstring.
    values : (N, 3) for "pose", (N, 2) otherwise.
    source : label of the input, for messages.
    """

    kind: PlatformKind
    values: np.ndarray
    source: str


def platform_from_columns(
    columns: Mapping[str, np.ndarray], source: str, locate: Callable[[int, str], dict[str, Any]]
) -> PlatformPath | None:
    """The platform path of CSV columns (name -> (N,) values), None when there are none.

    locate(sample, column) -> InputError location (row, column) of a cell.
    """
    present = [kind for kind, group in CSV_GROUPS.items() if any(c in columns for c in group)]
    if not present:
        return None
    forms = "x,y,phi (pose of F), or v,omega (speed and yaw rate), or theta_l,theta_r (wheel angles)"
    if len(present) > 1:
        raise InputError(
            f"platform columns of more than one form ({' and '.join(present)})",
            source=source,
            hint=f"give one of {forms}",
        )
    kind = present[0]
    group = CSV_GROUPS[kind]
    missing = [c for c in group if c not in columns]
    if missing:
        raise InputError(
            f"platform column{'s' if len(missing) > 1 else ''} {', '.join(missing)} missing "
            f"(the {kind} form needs {', '.join(group)})",
            source=source,
            hint=f"give one of {forms}",
        )
    values = np.column_stack([columns[c] for c in group])
    bad = ~np.isfinite(values)
    if bad.any():
        i, j = divmod(int(np.flatnonzero(bad)[0]), values.shape[1])
        raise InputError("value is not a finite number", source=source, **locate(i, group[j]))
    return PlatformPath(kind, values, source)


def platform_from_multidof(
    doc: Any, t: np.ndarray, source: str, joint: str | None = None, field: str = "multi_dof_joint_trajectory"
) -> PlatformPath | None:
    """Pose path from a ROS 2 ``trajectory_msgs/MultiDOFJointTrajectory`` object; None when it
    has no points (MoveIt writes an empty one for a fixed base).

    t : (N,) s, the arm trajectory's sample times: the points must have the same times.
    joint : name of the platform joint when there are several (default: the only one).
    Only ``transforms`` are read (translation x, y; rotation quaternion x, y, z, w, which must
    be a rotation about z); velocities and accelerations are derived from them.
    """

    def error(message: str, where: str, hint: str | None = None) -> InputError:
        return InputError(message, source=source, field=where, hint=hint)

    if not isinstance(doc, dict):
        raise error("must be an object with joint_names and points (MultiDOFJointTrajectory)", field)
    if doc.get("points") == []:
        return None
    names = doc.get("joint_names")
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise error("missing or not a list of joint name strings", f"{field}.joint_names")
    if joint is not None and joint in names:
        k = names.index(joint)
    elif len(names) == 1:
        k = 0
    else:
        raise error(
            f"{len(names)} joints {names}, cannot tell which one is the platform",
            f"{field}.joint_names",
            hint="set platform.drive.joint_name in the system file",
        )
    points = doc.get("points")
    if not isinstance(points, list) or len(points) != len(t):
        got = len(points) if isinstance(points, list) else "no list of"
        raise error(
            f"{got} points, but the arm trajectory has {len(t)}",
            f"{field}.points",
            hint="give one platform point per arm point, at the same times",
        )
    values = np.empty((len(t), 3))
    for i, point in enumerate(points):
        where = f"{field}.points[{i}]"
        if not isinstance(point, dict):
            raise error("must be an object with transforms and time_from_start", where)
        ti = json_duration(point.get("time_from_start"), f"{where}.time_from_start", error)
        if abs(ti - t[i]) > 1e-9:
            raise error(
                f"time {ti:.9g} s differs from the arm's point {i} at {t[i]:.9g} s",
                f"{where}.time_from_start",
                hint="platform and arm points must be sampled at the same times",
            )
        transforms = point.get("transforms")
        if not isinstance(transforms, list) or len(transforms) != len(names):
            raise error(f"needs {len(names)} transform(s), one per joint name", f"{where}.transforms")
        values[i] = _planar_pose(transforms[k], f"{where}.transforms[{k}]", error)
    return PlatformPath("pose", values, source)


def _planar_pose(tf: Any, where: str, error: Callable[..., InputError]) -> tuple[float, float, float]:
    """(x, y, yaw) of a geometry_msgs/Transform whose rotation is about z."""
    parts = {}
    for key, axes in (("translation", "xyz"), ("rotation", "xyzw")):
        obj = tf.get(key) if isinstance(tf, dict) else None
        if not isinstance(obj, dict):
            raise error(f"missing or not an object {{{', '.join(axes)}}}", f"{where}.{key}")
        for a in axes:
            v = obj.get(a)
            if not isinstance(v, int | float) or isinstance(v, bool) or not math.isfinite(v):
                raise error(f"{a} must be a finite number", f"{where}.{key}.{a}")
        parts[key] = [float(obj[a]) for a in axes]
    qx, qy, qz, qw = parts["rotation"]
    norm2 = qx * qx + qy * qy + qz * qz + qw * qw
    if abs(math.sqrt(norm2) - 1.0) > 1e-3:
        raise error(
            f"quaternion norm {math.sqrt(norm2):.6g} is not 1",
            f"{where}.rotation",
            hint="ROS order is x, y, z, w; normalise the quaternion",
        )
    tilt = 2.0 * math.asin(min(1.0, math.sqrt((qx * qx + qy * qy) / norm2)))
    if tilt > TILT_TOLERANCE_RAD:
        raise error(
            f"orientation is tilted by {math.degrees(tilt):.3g} deg; the platform turns about z only",
            f"{where}.rotation",
            hint="ROS quaternion order is x, y, z, w (w last)",
        )
    yaw = 2.0 * math.atan2(qz, qw)
    return parts["translation"][0], parts["translation"][1], yaw
