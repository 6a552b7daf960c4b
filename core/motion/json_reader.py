"""The JSON trajectory reader: ROS 2 ``trajectory_msgs/JointTrajectory`` (or MoveIt's
``RobotTrajectory`` wrapping it, whose ``multi_dof_joint_trajectory`` is the platform path), with a
top-level ``payloads`` list; errors name the field path (``joint_trajectory.points[3].positions``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from tipover.core.errors import InputError
from tipover.core.jsonfile import parse_json
from tipover.core.model.payload import payloads_from_json
from tipover.core.motion.platform_path import platform_from_multidof
from tipover.core.motion.ros_time import json_duration
from tipover.core.motion.trajectory import _QUANTITIES, _Samples

_JSON_KEYS = {"q": "positions", "qd": "velocities", "qdd": "accelerations"}


def _read_json(
    data: bytes, *, n_joints: int, names: tuple[str, ...] | None, source: str, platform_joint: str | None
) -> _Samples:
    doc = parse_json(data, source)  # bad UTF-8 / syntax / nesting / digits: InputError

    def error(message: str, field: str, hint: str | None = None) -> InputError:
        return InputError(message, source=source, field=field, hint=hint)

    prefix = ""
    top = doc if isinstance(doc, dict) else {}
    if isinstance(doc, dict) and "joint_trajectory" in doc:
        doc, prefix = doc["joint_trajectory"], "joint_trajectory."
    if not isinstance(doc, dict):
        raise InputError(
            "expected a JSON object with 'joint_names' and 'points' (trajectory_msgs/JointTrajectory)",
            source=source,
            field=prefix.rstrip(".") or None,
        )
    file_names = doc.get("joint_names")
    if not isinstance(file_names, list) or not all(isinstance(x, str) for x in file_names):
        raise error("missing or not a list of joint name strings", f"{prefix}joint_names")
    for k, name in enumerate(file_names):
        if name in file_names[:k]:
            raise error(f"joint name {name!r} appears twice", f"{prefix}joint_names[{k}]")
    if len(file_names) != n_joints:
        raise error(
            f"{len(file_names)} joint names, but the system has {n_joints} joints",
            f"{prefix}joint_names",
        )
    points = doc.get("points")
    if not isinstance(points, list):
        raise error("missing or not a list of trajectory points", f"{prefix}points")

    n = len(points)
    t = np.empty(n)
    values = {quantity: np.empty((n, n_joints)) for quantity in _QUANTITIES}
    present = {"q": True}
    for i, point in enumerate(points):
        where = f"{prefix}points[{i}]"
        if not isinstance(point, dict):
            raise error("must be an object with positions and time_from_start", where)
        for quantity, key in _JSON_KEYS.items():
            value = point.get(key)
            given = quantity == "q" or value not in (None, [])
            if present.setdefault(quantity, given) != given:
                raise error(
                    f"{key} given here but not in points[0]"
                    if given
                    else f"no {key} here but points[0] has them",
                    f"{where}.{key}",
                    hint=f"give {key} in every point or in none",
                )
            if given:
                values[quantity][i] = _json_vector(value, n_joints, f"{where}.{key}", error)
        t[i] = json_duration(point.get("time_from_start"), f"{where}.time_from_start", error)

    order = list(range(n_joints))
    joint_names = tuple(file_names)
    if names is not None and sorted(names) == sorted(file_names):
        order = [file_names.index(name) for name in names]
        joint_names = names

    def locate(i: int, quantity: str, j: int) -> dict[str, Any]:
        key = "time_from_start" if quantity == "t" else f"{_JSON_KEYS[quantity]}[{order[j]}]"
        return {"field": f"{prefix}points[{i}].{key}"}

    q, qd, qdd = (values[x][:, order] if present.get(x) else None for x in _QUANTITIES)
    assert q is not None
    platform = None
    if top.get("multi_dof_joint_trajectory") is not None:
        platform = platform_from_multidof(top["multi_dof_joint_trajectory"], t, source, platform_joint)
    payloads = payloads_from_json(top["payloads"], source) if "payloads" in top else ()
    return _Samples(t, q, qd, qdd, joint_names, source, locate, platform, payloads)


def _json_vector(value: Any, n_joints: int, field: str, error: Callable[..., InputError]) -> list[float]:
    """One number per joint, as floats."""
    if not isinstance(value, list):
        raise error("missing or not a list of numbers", field)
    if len(value) != n_joints:
        raise error(f"{len(value)} values, expected {n_joints} (one per joint name)", field)
    numbers = []
    for k, x in enumerate(value):
        if not isinstance(x, int | float) or isinstance(x, bool):
            raise error(f"{x!r} is not a number", f"{field}[{k}]")
        try:
            numbers.append(float(x))
        except OverflowError:
            raise error(f"{x} is too large", f"{field}[{k}]") from None
    return numbers
