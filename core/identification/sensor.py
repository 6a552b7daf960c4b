"""The force-torque sensor under the arm: its frame S_s and its measuring range.

SPEC §1: ``R_s_0 = RotX(-pi)``, ``p_s_0 = (0, 0, 0.02) m`` (thesis 4.1, Fig. 4.2).  A reading
is the wrench the arm exerts on the sensor, so the measured base wrench is
``f_meas_s = -(f_raw_s - offset_s)`` (thesis 4.1) and the simulated one ``X_s_0 @ f_base_0``
(thesis 4.2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tipover.core.errors import InputError
from tipover.core.frames import rot_x, wrench_transform

WRENCH_COLUMNS = ("fx", "fy", "fz", "mx", "my", "mz")
"""Sensor reading columns: force N, moment N m, in S_s about its origin."""

DEFAULT_RANGE = (2500.0, 2500.0, 6250.0, 400.0, 400.0, 400.0)
"""Measuring range (N, N, N, N m, N m, N m) of a typical 6-axis sensor for a 25 kg arm: ATI
Omega160, calibration SI-2500-400 (the thesis names no sensor).  A reading at or beyond it is
taken as saturated."""
SATURATION_FRACTION = 0.999
"""A reading with ``|f| >= SATURATION_FRACTION * range`` counts as saturated."""


@dataclass(frozen=True)
class SensorSpec:
    """Pose and range of the sensor.

    R_s_0 : (3, 3) orientation of S_0 in S_s; p_s_0 : (3,) origin of S_0 in S_s, m;
    range_s : (6,) full-scale reading per component, N and N m.
    """

    R_s_0: np.ndarray = field(default_factory=lambda: rot_x(-math.pi))
    p_s_0: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.02]))
    range_s: np.ndarray = field(default_factory=lambda: np.array(DEFAULT_RANGE))

    @property
    def X_s_0(self) -> np.ndarray:
        """(6, 6) wrench transform S_0 -> S_s: ``w_s = X_s_0 @ w_0``."""
        return wrench_transform(self.R_s_0, self.p_s_0)

    def to_dict(self) -> dict[str, Any]:
        return {
            "R_s_0": np.round(self.R_s_0, 15).tolist(),
            "p_s_0": self.p_s_0.tolist(),
            "range": dict(zip(WRENCH_COLUMNS, self.range_s.tolist(), strict=True)),
        }


def sensor_from_dict(data: dict[str, Any], source: str = "sensor") -> SensorSpec:
    """``{"R_s_0": 3x3, "p_s_0": [x, y, z], "range": [6] or {fx: .., ...}}``, every key optional."""
    unknown = sorted(set(data) - {"R_s_0", "p_s_0", "range"})
    if unknown:
        raise InputError(
            f"unknown key {unknown[0]!r}",
            source=source,
            field=unknown[0],
            hint="allowed: R_s_0, p_s_0, range",
        )
    spec = SensorSpec()
    R = _array(data.get("R_s_0", spec.R_s_0), (3, 3), source, "R_s_0")
    if np.abs(R @ R.T - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
        raise InputError("R_s_0 is not a rotation matrix", source=source, field="R_s_0")
    p = _array(data.get("p_s_0", spec.p_s_0), (3,), source, "p_s_0")
    rng = data.get("range", spec.range_s)
    if isinstance(rng, dict):
        missing = [c for c in WRENCH_COLUMNS if c not in rng]
        if missing or set(rng) - set(WRENCH_COLUMNS):
            raise InputError("range needs exactly the keys fx fy fz mx my mz", source=source, field="range")
        rng = [rng[c] for c in WRENCH_COLUMNS]
    r = _array(rng, (6,), source, "range")
    if (r <= 0).any():
        raise InputError("every range value must be positive", source=source, field="range")
    return SensorSpec(R, p, r)


def _array(value: Any, shape: tuple[int, ...], source: str, where: str) -> np.ndarray:
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError("expected numbers", source=source, field=where) from None
    if a.shape != shape or not np.isfinite(a).all():
        raise InputError(
            f"expected finite numbers of shape {shape}, got {a.shape}", source=source, field=where
        )
    return a
