"""How a trajectory's derivatives are obtained: measured or computed velocities, and an optional
zero-phase low-pass filter (the same rules for every input format).

:class:`DerivativeOptions` has two settings:

- ``velocities``: ``"measured"`` (default) keeps the velocities (and accelerations) the input
  gives (CSV/Parquet ``qd``/``qdd`` columns, JSON ``velocities``, a JointState's velocities)
  and computes only the missing ones; ``"from-positions"`` ignores them and computes both from q.
- ``cutoff_hz``: None (default) filters nothing, so the samples are used as given;
  a number (Hz) or ``"auto"`` (``fs / CUTOFF_DIVISOR``, fs the median sample rate) low-pass
  filters every joint signal that is kept (q, and the given qd, qdd in use) with a Butterworth
  filter of order ``FILTER_ORDER`` run forwards and backwards (``scipy.signal.sosfiltfilt``:
  zero phase, amplitude response squared, -6 dB at the cut-off), before the 5-point Lagrange
  differences (:mod:`core.motion.differentiation`).  The trajectory then holds the filtered q.

**Non-uniform sample times** (jitter, dropped samples) are resampled: the filter needs a
constant rate, so the samples are interpolated linearly onto the uniform grid of the median
spacing from the first to the last time, filtered and differentiated there (uniform 5-point
differences), and the results interpolated linearly back to the sample times (on a uniform
input both steps are the identity to rounding).  A gap is bridged by the straight line for the
filter only; times so irregular that the grid needs more than ``MAX_GRID_FACTOR`` points per
sample are refused (:class:`~core.errors.InputError`).  The first and last ~``fs / fc``
samples carry the filter's end transient (an odd extension of ``PAD_PERIODS * fs / fc``
samples, which keeps the value and slope at the ends).

:func:`zero_phase_lowpass` and :func:`resolve_cutoff` are shared with the identification
(:mod:`core.identification.processing`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from tipover.core.errors import InputError
from tipover.core.motion.differentiation import stencil_derivatives, stencil_points

FILTER_ORDER = 4
"""Order of the Butterworth low-pass (run twice: forwards and backwards)."""
CUTOFF_DIVISOR = 40.0
"""Default cut-off = fs / 40 (12.5 Hz at 500 Hz): well above the few-hertz band of a robot
motion, well below the Nyquist frequency."""
PAD_PERIODS = 5.0
"""The filter's odd end extension spans PAD_PERIODS * fs / fc samples (five cut-off periods)."""
MAX_GRID_FACTOR = 2.0
"""The uniform grid of the median spacing may have at most this many points per sample."""

Velocities = Literal["measured", "from-positions"]
VELOCITIES: tuple[Velocities, ...] = ("measured", "from-positions")


@dataclass(frozen=True)
class DerivativeOptions:
    """How derivatives are obtained (module docstring); the defaults use the samples as given.

    Parameters
    ----------
    velocities : ``"measured"``: given qd/qdd used, missing ones computed; ``"from-positions"``:
        qd, qdd computed from q, given ones ignored.
    cutoff_hz : low-pass cut-off in Hz, ``"auto"`` for fs / ``CUTOFF_DIVISOR``, or None for no
        filter.  Must lie below the Nyquist frequency fs / 2 of the trajectory (checked when read).
    """

    velocities: Velocities = "measured"
    cutoff_hz: float | Literal["auto"] | None = None

    def __post_init__(self) -> None:
        if self.velocities not in VELOCITIES:
            raise ValueError(f"velocities must be one of {', '.join(VELOCITIES)}, not {self.velocities!r}")
        c = self.cutoff_hz
        if c is not None and c != "auto" and not (isinstance(c, int | float) and math.isfinite(c) and c > 0):
            raise ValueError(f"cutoff_hz must be a positive number of Hz, 'auto' or None, not {c!r}")


DEFAULT_DERIVATIVES = DerivativeOptions()


def resolve_cutoff(cutoff_hz: float | None, fs: float, **where: Any) -> float:
    """The cut-off in Hz: ``cutoff_hz``, or ``fs / CUTOFF_DIVISOR`` when None.

    Raises
    ------
    InputError
        (located by ``where``: source, field) unless 0 < cut-off < fs / 2.
    """
    fc = cutoff_hz if cutoff_hz is not None else fs / CUTOFF_DIVISOR
    if not 0.0 < fc < 0.5 * fs:
        raise InputError(
            f"cut-off {fc:g} Hz must lie between 0 and the Nyquist frequency {0.5 * fs:g} Hz", **where
        )
    return fc


def zero_phase_lowpass(y: np.ndarray, fs: float, cutoff_hz: float, *, padlen: int) -> np.ndarray:
    """Butterworth low-pass of order ``FILTER_ORDER`` run forwards and backwards along axis 0.

    Parameters
    ----------
    y : (N,) or (N, n) uniformly sampled values.
    fs : sample rate, Hz.
    cutoff_hz : cut-off, Hz, 0 < cutoff_hz < fs / 2.
    padlen : samples of the odd end extension (at most N - 1 are used).

    Returns
    -------
    np.ndarray
        the filtered values, same shape and units as y.
    """
    from scipy.signal import butter, sosfiltfilt  # ~0.3 s to import: only when filtering

    sos = butter(FILTER_ORDER, cutoff_hz, btype="low", fs=fs, output="sos")
    return sosfiltfilt(sos, y, axis=0, padtype="odd", padlen=min(padlen, y.shape[0] - 1))


def complete_derivatives(
    t: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray | None,
    qdd: np.ndarray | None,
    cutoff: float | Literal["auto"] | None,
    source: str,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, str | None]:
    """Compute the missing derivatives, low-pass filtering first when a cut-off is given.

    Parameters
    ----------
    t : (N,) strictly increasing times, s; N >= 3 when qd or qdd is None.
    q : (N, n) positions, rad (m for a prismatic joint).
    qd, qdd : (N, n) velocities, accelerations to keep (filtered too), or None to compute them.
    cutoff : :attr:`DerivativeOptions.cutoff_hz`.
    source : label for error messages.

    Returns
    -------
    q, qd, qdd : (N, n) positions (filtered when a cut-off is given) and derivatives at t.
    method : how they were obtained, one sentence; None when nothing was computed or filtered.

    Raises
    ------
    InputError
        for a cut-off at or above fs / 2 (field ``cutoff_hz``) or times too irregular to resample.
    """
    missing = [name for name, arr in (("qd", qd), ("qdd", qdd)) if arr is None]
    what = "qdd from the given qd" if qd is not None else ", ".join(missing) + " from q"
    if cutoff is not None:
        q, qd, qdd, filtered, points = _filtered(t, q, qd, qdd, cutoff, source)
        if not missing:
            return q, qd, qdd, filtered
        return q, qd, qdd, f"{filtered}; {what}, filtered, by {_lagrange(points, 'uniform grid')}"
    if not missing:
        assert qd is not None and qdd is not None
        return q, qd, qdd, None
    if qd is None:
        qd, d2 = stencil_derivatives(t, q, second=qdd is None)
        qdd = d2 if qdd is None else qdd
    else:
        qdd, _ = stencil_derivatives(t, qd, second=False)
    assert qd is not None and qdd is not None
    return q, qd, qdd, f"{what} by {_lagrange(stencil_points(t.shape[0]), 'sample times')}"


def _filtered(
    t: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray | None,
    qdd: np.ndarray | None,
    cutoff: float | Literal["auto"],
    source: str,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, str, int]:
    """Low-pass q (and the given qd, qdd) on the uniform grid, differentiate there, sample back
    at t (module docstring); arguments and results as :func:`complete_derivatives`, and the
    points of the difference stencils."""
    n = t.shape[0]
    span = float(t[-1] - t[0])
    dt_median = float(np.median(np.diff(t)))
    k_grid = round(span / dt_median) + 1
    if k_grid > MAX_GRID_FACTOR * n:
        raise InputError(
            f"the sample times are too irregular to filter: the uniform grid of their median spacing "
            f"{dt_median:.6g} s needs {k_grid} points for {n} samples (at most {MAX_GRID_FACTOR:g} per "
            "sample)",
            source=source,
            field="cutoff_hz",
            hint="analyse without a cut-off, or resample the trajectory",
        )
    t_grid = np.linspace(t[0], t[-1], k_grid)
    fs = (k_grid - 1) / span
    fc = resolve_cutoff(None if cutoff == "auto" else cutoff, fs, source=source, field="cutoff_hz")
    pad = math.ceil(PAD_PERIODS * fs / fc)

    def on_grid(y: np.ndarray) -> np.ndarray:
        return zero_phase_lowpass(_resample(t, y, t_grid), fs, fc, padlen=pad)

    qf = on_grid(q)
    d1, d2 = stencil_derivatives(t_grid, qf, second=qdd is None) if qd is None else (on_grid(qd), None)
    assert d1 is not None
    qdf = d1
    if qdd is None and qd is not None:
        d2 = stencil_derivatives(t_grid, qdf, second=False)[0]
    qddf = on_grid(qdd) if qdd is not None else d2
    assert qddf is not None
    rule = f"fs / {CUTOFF_DIVISOR:g}" if cutoff == "auto" else "given"
    names = "q" + ("" if qd is None else ", qd") + ("" if qdd is None else ", qdd")
    method = (
        f"{names} low-pass filtered (Butterworth order {FILTER_ORDER}, zero phase: forwards and "
        f"backwards; cut-off {fc:.6g} Hz, {rule}; on the uniform {fs:.6g} Hz grid of the median "
        f"spacing, {k_grid} points, interpolated linearly to it and back)"
    )
    q_out, qd_out, qdd_out = (_resample(t_grid, y, t) for y in (qf, qdf, qddf))
    return q_out, qd_out, qdd_out, method, stencil_points(k_grid)


def _resample(t_from: np.ndarray, y: np.ndarray, t_to: np.ndarray) -> np.ndarray:
    """(len(t_to), n) linear interpolation of the (len(t_from), n) samples y(t_from)."""
    out = np.empty((t_to.shape[0], y.shape[1]))
    for j in range(y.shape[1]):
        out[:, j] = np.interp(t_to, t_from, y[:, j])
    return out


def _lagrange(points: int, times: str) -> str:
    return (
        f"{points}-point Lagrange finite differences on the {times} "
        f"(exact for polynomials up to degree {points - 1}, one-sided at the ends)"
    )
