"""Synthetic force-torque logs from a known parameter set: for tests and for trying the tool.

A Fourier excitation (thesis ch. 4 form, :mod:`core.mechanics.programs`) is sampled at the log rate,
the base wrench simulated with the true standard parameters, moved to S_s (4.2), turned into
a raw reading ``f_raw_s = offset_s - X_s_0 f_base_0`` (the sensor carries the arm: 4.1) and
white noise added.  Joint positions carry encoder quantisation.

Defaults and their sources:

- noise per component ``THESIS_NOISE``: the RMSE after identification of thesis Table 4.3,
  which the thesis itself reads as the measurement noise (f_x, f_y barely change);
- ``RATE_HZ`` 500 Hz: a typical controller / sensor logging rate (not stated in the thesis);
- ``ENCODER_STEP`` 2 pi / 2^19 rad: a 19-bit absolute encoder (assumption);
- ``OFFSET``: an arbitrary sensor bias of realistic size (assumption).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tipover.core.identification.sensor import WRENCH_COLUMNS, SensorSpec
from tipover.core.mechanics.dynamics import base_wrench
from tipover.core.mechanics.programs import sample_program
from tipover.core.model.system import RobotSystem

THESIS_NOISE = (12.379, 14.198, 10.349, 11.682, 9.464, 1.960)
"""N, N, N, N m, N m, N m: thesis Table 4.3, RMSE_fin."""
RATE_HZ = 500.0
ENCODER_STEP = 2 * math.pi / 2**19
OFFSET = (4.0, -6.5, 18.0, 0.9, -1.3, 0.25)
"""N and N m, raw sensor bias in S_s (arbitrary)."""


@dataclass(frozen=True, eq=False)
class SyntheticLog:
    """t (N,) s; q (N, n) rad, measured (quantised); f_raw_s (N, 6) raw readings in S_s;
    q_true, qd_true, qdd_true (N, n) the exact motion; f_base_0 (N, 6) the exact base wrench."""

    t: np.ndarray
    q: np.ndarray
    f_raw_s: np.ndarray
    q_true: np.ndarray
    qd_true: np.ndarray
    qdd_true: np.ndarray
    f_base_0: np.ndarray

    def write_csv(self, path: str | Path) -> Path:
        """CSV ``t,q1..qn,fx,fy,fz,mx,my,mz``."""
        n = self.q.shape[1]
        header = ",".join(["t", *(f"q{j + 1}" for j in range(n)), *WRENCH_COLUMNS])
        np.savetxt(
            path,
            np.column_stack([self.t, self.q, self.f_raw_s]),
            delimiter=",",
            header=header,
            comments="",
            fmt="%.10g",
        )
        return Path(path)


def excitation(
    system: RobotSystem,
    *,
    seed: int = 0,
    period_s: float = 10.0,
    harmonics: int = 5,
    amplitude_rad: float = 0.8,
    speed_rad_s: float = 1.0,
    q0: np.ndarray | None = None,
    still: tuple[int, ...] = (),
) -> dict:
    """A random Fourier excitation document (``"format": "fourier"``), one period.

    Every joint moves at most ``amplitude_rad`` from q0 and at most ``speed_rad_s`` fast;
    joints in ``still`` (1-based) do not move.
    """
    rng = np.random.default_rng(seed)
    n = system.n_joints
    wf = 2 * math.pi / period_s
    wl = wf * np.arange(1, harmonics + 1)
    a, b = rng.normal(size=(2, n, harmonics)) / np.arange(1, harmonics + 1)
    t = np.linspace(0, period_s, 2001)
    S, C = np.sin(np.outer(t, wl)), np.cos(np.outer(t, wl))
    dq = (S / wl) @ a.T - (C / wl) @ b.T
    dq -= dq.mean(axis=0)
    qd = C @ a.T + S @ b.T
    scale = np.minimum(amplitude_rad / np.abs(dq).max(axis=0), speed_rad_s / np.abs(qd).max(axis=0))
    for j in still:
        scale[j - 1] = 0.0
    a, b = a * scale[:, None], b * scale[:, None]
    shift = -((S / wl) @ a.T - (C / wl) @ b.T).mean(axis=0)
    base = np.zeros(n) if q0 is None else np.asarray(q0, dtype=float)
    return {
        "format": "fourier",
        "name": f"excitation-{seed}",
        "rate_hz": RATE_HZ,
        "base_frequency_hz": 1 / period_s,
        "periods": 1,
        "q0": (base + shift).tolist(),
        "a": a.tolist(),
        "b": b.tolist(),
    }


def synthesize(
    system: RobotSystem,
    p_std: np.ndarray,
    fourier: dict,
    *,
    periods: int = 5,
    rate_hz: float = RATE_HZ,
    sensor: SensorSpec | None = None,
    noise_s: tuple[float, ...] = THESIS_NOISE,
    offset_s: tuple[float, ...] = OFFSET,
    encoder_step: float = ENCODER_STEP,
    seed: int = 1,
) -> SyntheticLog:
    """Sensor log of ``periods`` periods of the excitation, with noise, offset and quantisation.

    p_std : (n, 10) true standard parameters; noise_s : (6,) white-noise std, N and N m.
    """
    sensor = sensor or SensorSpec()
    rng = np.random.default_rng(seed)
    doc = {**fourier, "rate_hz": rate_hz, "periods": periods}
    tr = sample_program(system, doc, source=str(doc.get("name", "excitation"))).trajectory
    t, q, qd, qdd = (np.array(x[:-1]) for x in (tr.t, tr.q, tr.qd, tr.qdd))  # the last sample starts a period
    f_base_0 = base_wrench(system, p_std, q, qd, qdd)
    f_raw = (
        np.asarray(offset_s)
        - f_base_0 @ sensor.X_s_0.T
        + rng.normal(size=f_base_0.shape) * np.asarray(noise_s)
    )
    q_meas = np.round(q / encoder_step) * encoder_step if encoder_step > 0 else q
    return SyntheticLog(t, q_meas, f_raw, q, qd, qdd, f_base_0)


def synthesize_offset(
    n_samples: int = 2000,
    *,
    rate_hz: float = RATE_HZ,
    noise_s: tuple[float, ...] = THESIS_NOISE,
    offset_s: tuple[float, ...] = OFFSET,
    seed: int = 2,
) -> np.ndarray:
    """Offset recording (n_samples, 7): columns t, fx..mz (unloaded sensor: offset + noise)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_samples) / rate_hz
    return np.column_stack([t, np.asarray(offset_s) + rng.normal(size=(n_samples, 6)) * np.asarray(noise_s)])


def write_offset_csv(path: str | Path, rows: np.ndarray) -> Path:
    np.savetxt(path, rows, delimiter=",", header=",".join(["t", *WRENCH_COLUMNS]), comments="", fmt="%.10g")
    return Path(path)
