"""ROS time fields: ``builtin_interfaces/Duration`` ``{sec, nanosec}`` to seconds."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from tipover.core.errors import InputError


def json_duration(value: Any, field: str, error: Callable[..., InputError]) -> float:
    """Seconds of a ROS 2 ``builtin_interfaces/Duration`` ``{"sec": int, "nanosec": int}``."""
    if not isinstance(value, dict):
        raise error("missing or not an object {'sec': ..., 'nanosec': ...}", field)
    if "secs" in value or "nsecs" in value:
        raise error("uses ROS 1 keys secs/nsecs", field, hint="ROS 2 uses sec and nanosec")
    parts = []
    for key in ("sec", "nanosec"):
        part = value.get(key)
        if not isinstance(part, int) or isinstance(part, bool):
            raise error(f"{key} must be an integer", f"{field}.{key}")
        parts.append(part)
    sec, nanosec = parts
    if not -(2**31) <= sec < 2**31:
        raise error(f"sec {sec} is outside the int32 range of a ROS 2 Duration", f"{field}.sec")
    if not 0 <= nanosec < 1_000_000_000:
        raise error(
            f"nanosec {nanosec} is outside [0, 1e9)",
            f"{field}.nanosec",
            hint="carry whole seconds into sec",
        )
    return sec + nanosec * 1e-9
