"""Joint trajectories: read a CSV or ROS 2 JSON file, validate it, complete missing qd and qdd.

Every problem with the input raises :class:`core.errors.InputError`, located by file line and
column (CSV), field path (JSON) or array element (:func:`from_arrays`). Positions are in rad,
velocities in rad/s, accelerations in rad/s², time in s (SPEC §1); CSV columns ending in
``_deg`` are in degrees and converted once, here.

Missing derivatives are computed by :func:`differentiate`: Lagrange finite differences on the
five nearest samples, on the actual (possibly non-uniform) sample times.

A trajectory may carry a platform path (:mod:`core.platform_motion`: CSV columns ``x, y,
phi`` or ``v, omega`` or ``theta_l, theta_r``; JSON ``multi_dof_joint_trajectory``) and
payloads (:mod:`core.payload`: CSV ``payload_*`` columns; JSON ``payloads``).
"""

from __future__ import annotations

import csv
import io
import os
import re
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
from numpy.lib.stride_tricks import sliding_window_view

from core import payload as payload_io
from core import platform_motion
from core.errors import InputError
from core.jsonfile import parse_json
from core.payload import Payload
from core.platform_motion import PlatformPath

__all__ = ["SampleLimits", "Trajectory", "differentiate", "from_arrays", "read_trajectory"]

STENCIL_POINTS = 5
"""Samples per finite-difference stencil (fewer if the trajectory is shorter)."""

_WEIGHT_BLOCK = 1 << 14
"""Samples per block of stencil-weight computation (keeps the temporaries in cache)."""
_SCAN_BLOCK = 1 << 22
"""Bytes per piece when locating an error in a large CSV file (about 10^4 lines)."""
_THREADED_PARSE_BYTES = 16 << 20
"""CSV data larger than this is parsed by pyarrow's thread pool (see ``_parse_numbers``)."""
_QUANTITIES = ("q", "qd", "qdd")
_JSON_KEYS = {"q": "positions", "qd": "velocities", "qdd": "accelerations"}
_UTF8_BOM = b"\xef\xbb\xbf"


@dataclass(frozen=True)
class SampleLimits:
    """Accepted number and spacing of samples.

    Parameters
    ----------
    min_dt_s : smallest accepted spacing of consecutive sample times, s.
    max_dt_s : largest accepted spacing of consecutive sample times, s.
    min_samples : fewest accepted samples (at least 3 are needed whenever qd or qdd must be
        computed).
    """

    min_dt_s: float = 1e-6
    max_dt_s: float = 1.0
    min_samples: int = 2

    def __post_init__(self) -> None:
        if not 0.0 < self.min_dt_s <= self.max_dt_s:
            raise ValueError("SampleLimits needs 0 < min_dt_s <= max_dt_s")
        if self.min_samples < 2:
            raise ValueError("SampleLimits.min_samples must be at least 2")


DEFAULT_LIMITS = SampleLimits()


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A validated joint trajectory with positions, velocities and accelerations.

    The arrays are read-only. Equality is identity (compare the arrays to compare contents).

    Attributes
    ----------
    t : (N,) float64, s. Sample times, strictly increasing, as given (not shifted to 0).
    q : (N, n) float64, rad. Joint positions.
    qd : (N, n) float64, rad/s. Joint velocities.
    qdd : (N, n) float64, rad/s². Joint accelerations.
    joint_names : n names, in the column order of ``q``.
    derived : which of ``"qd"``, ``"qdd"`` were computed rather than read.
    derivative_method : one sentence saying how they were computed; None if nothing was.
    source : file name or other label of the input.
    platform : the platform path, one row per sample; None for a standing platform.
    payloads : payloads held during the trajectory.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    joint_names: tuple[str, ...]
    derived: tuple[str, ...]
    derivative_method: str | None
    source: str
    platform: PlatformPath | None = None
    payloads: tuple[Payload, ...] = ()

    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return int(self.t.shape[0])

    @property
    def n_joints(self) -> int:
        """Number of joints n."""
        return int(self.q.shape[1])

    @property
    def duration_s(self) -> float:
        """Time from the first to the last sample, s."""
        return float(self.t[-1] - self.t[0])


def read_trajectory(
    src: str | os.PathLike[str] | bytes,
    *,
    n_joints: int,
    joint_names: Sequence[str] | None = None,
    fmt: Literal["csv", "json"] | None = None,
    source: str | None = None,
    limits: SampleLimits = DEFAULT_LIMITS,
    platform_joint: str | None = None,
) -> Trajectory:
    """Read, validate and complete a joint trajectory file.

    Parameters
    ----------
    src : path of a ``.csv`` or ``.json`` file, or the file's contents as bytes.
    n_joints : number of joints n of the system.
    joint_names : the system's n joint names. A JSON file whose names are a permutation of
        them is reordered to this order (other JSON names keep the file's order and names);
        CSV joints are named by them, default ``q1..qn``.
    fmt : ``"csv"`` or ``"json"``; None infers it from the file suffix or, for bytes, from the
        first non-blank character (``{`` means JSON).
    source : label used in error messages and :attr:`Trajectory.source`; default the file
        name, or ``"<bytes>"``.
    limits : accepted number and spacing of samples.
    platform_joint : the platform joint of a ``multi_dof_joint_trajectory`` with several.

    Returns
    -------
    Trajectory
        with (N,) times in s and (N, n) q in rad, qd in rad/s, qdd in rad/s².

    Raises
    ------
    InputError
        for anything wrong with the input, with its location and, where obvious, a fix.
    ValueError
        for wrong arguments (``n_joints < 1``, ``len(joint_names) != n_joints``, unknown fmt).

    Notes
    -----
    CSV: header ``t, q1..qn``, optionally ``qd1..qdn`` and ``qdd1..qdn``, any order; a name
    ending in ``_deg`` (``q3_deg``) holds degrees. Lines starting with ``#`` may precede the
    header; platform and payload columns as in :mod:`core.platform_motion` and
    :mod:`core.payload`. JSON: ROS 2 ``trajectory_msgs/JointTrajectory`` (optionally wrapped as
    ``{"joint_trajectory": {...}}`` like MoveIt's ``RobotTrajectory``, whose
    ``multi_dof_joint_trajectory`` is then the platform path), positions in rad; a top-level
    ``"payloads"`` list.
    """
    names = _system_joint_names(n_joints, joint_names)
    if isinstance(src, bytes | bytearray | memoryview):
        label = source or "<bytes>"
        buffer = pa.py_buffer(src)
        if fmt is None:
            fmt = "json" if re.match(rb"(?:\xef\xbb\xbf)?\s*\{", bytes(src[:4096])) else "csv"
    else:
        path = Path(src)
        label = source or path.name
        if fmt is None:
            fmt = _format_from_suffix(path, label)
        buffer = _map_file(path, label)
    if fmt == "csv":
        default_names = tuple(f"q{j + 1}" for j in range(n_joints))
        samples = _read_csv(buffer, joint_names=names or default_names, source=label)
    elif fmt == "json":
        samples = _read_json(
            buffer.to_pybytes(), n_joints=n_joints, names=names, source=label, platform_joint=platform_joint
        )
    else:
        raise ValueError(f"fmt must be 'csv', 'json' or None, not {fmt!r}")
    return _complete(samples, limits)


def from_arrays(
    t: Any,
    q: Any,
    qd: Any = None,
    qdd: Any = None,
    *,
    joint_names: Sequence[str] | None = None,
    source: str = "arrays",
    limits: SampleLimits = DEFAULT_LIMITS,
    platform: PlatformPath | None = None,
    payloads: Sequence[Payload] = (),
) -> Trajectory:
    """Validate and complete a trajectory given as arrays (same rules as the file readers).

    Parameters
    ----------
    t : (N,) sample times, s.
    q : (N, n) joint positions, rad.
    qd : (N, n) joint velocities, rad/s, or None to compute them.
    qdd : (N, n) joint accelerations, rad/s², or None to compute them.
    joint_names : n names; default ``q1..qn``.
    source : label used in error messages.
    limits : accepted number and spacing of samples.
    platform : platform path with one row per sample, or None for a standing platform.
    payloads : payloads held during the trajectory.

    Returns
    -------
    Trajectory
        holding copies of the arrays.

    Raises
    ------
    InputError
        for non-numeric, mis-shaped, non-finite or badly timed data, located as ``t[i]`` or
        ``q[i, j]`` in ``field``.
    """
    t_arr = _float_array(t, "t", 1, source)
    q_arr = _float_array(q, "q", 2, source)
    if q_arr.shape[0] != t_arr.shape[0]:
        raise InputError(
            f"q has {q_arr.shape[0]} rows but t has {t_arr.shape[0]} samples",
            source=source,
            field="q",
        )
    given: dict[str, np.ndarray | None] = {"qd": None, "qdd": None}
    for name, value in (("qd", qd), ("qdd", qdd)):
        if value is not None:
            arr = _float_array(value, name, 2, source)
            if arr.shape != q_arr.shape:
                raise InputError(
                    f"{name} has shape {arr.shape}, q has {q_arr.shape}", source=source, field=name
                )
            given[name] = arr
    n_joints = q_arr.shape[1]
    names = _system_joint_names(n_joints, joint_names) or tuple(f"q{j + 1}" for j in range(n_joints))

    def locate(i: int, quantity: str, j: int) -> dict[str, Any]:
        return {"field": f"t[{i}]" if quantity == "t" else f"{quantity}[{i}, {j}]"}

    if platform is not None and platform.values.shape[0] != t_arr.shape[0]:
        raise InputError(
            f"platform path has {platform.values.shape[0]} rows but t has {t_arr.shape[0]} samples",
            source=source,
            field="platform",
        )
    samples = _Samples(
        t_arr, q_arr, given["qd"], given["qdd"], names, source, locate, platform, tuple(payloads)
    )
    return _complete(samples, limits)


def differentiate(t: np.ndarray, y: np.ndarray, *, order: Literal[1, 2] = 1) -> np.ndarray:
    """Derivative of samples y(t) by Lagrange finite differences on the actual sample times.

    Each sample's derivative is that of the polynomial through the ``STENCIL_POINTS`` (5)
    nearest samples: centred (i-2..i+2) inside, shifted one-sided stencils at the first and
    last two samples, fewer points if there are fewer samples. Both orders use the weights of
    that same polynomial, so both are exact (to rounding) for polynomials of degree <= 4.

    Parameters
    ----------
    t : (N,) strictly increasing sample times, s.
    y : (N,) or (N, n) sampled values.
    order : 1 for dy/dt, 2 for d²y/dt².

    Returns
    -------
    np.ndarray
        same shape as y: dy/dt in [y]/s or d²y/dt² in [y]/s².

    Raises
    ------
    ValueError
        if the shapes disagree, ``order`` is not 1 or 2, or N < order + 1.
    """
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if t.ndim != 1 or y.ndim not in (1, 2) or y.shape[0] != t.shape[0]:
        raise ValueError(f"need t of shape (N,) and y of shape (N,) or (N, n), got {t.shape}, {y.shape}")
    if order not in (1, 2):
        raise ValueError(f"order must be 1 or 2, not {order!r}")
    if t.shape[0] < order + 1:
        raise ValueError(f"an order-{order} derivative needs at least {order + 1} samples")
    first, second = _stencil_weights(t)
    return _apply_stencil(first if order == 1 else second, y)


def _stencil_weights(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First- and second-derivative weights of every sample over its stencil.

    Parameters
    ----------
    t : (N,) strictly increasing times, N >= 2.

    Returns
    -------
    first, second : (m, N) each, m = min(5, N). Sample i's derivative is
        ``sum_k w[k, i] * y[s_i + k]`` with stencil start ``s_i = clip(i - m // 2, 0, N - m)``.
    """
    n = t.shape[0]
    m = min(STENCIL_POINTS, n)
    h = m // 2
    inner = n - m + 1  # samples h .. h + inner - 1 have a centred stencil
    first = np.empty((m, n))
    second = np.empty((m, n))
    for lo in range(0, inner, _WEIGHT_BLOCK):  # blocks of centred stencils, vectorised within
        hi = min(lo + _WEIGHT_BLOCK, inner)
        offsets = np.stack([t[lo + k : hi + k] - t[lo + h : hi + h] for k in range(m)])
        first[:, h + lo : h + hi], second[:, h + lo : h + hi] = _node_weights(offsets, h)
    for c in range(m):  # the first/last samples: evaluation node c of the first/last stencil
        if c == h:
            continue
        window = t[:m] if c < h else t[n - m :]
        i = c if c < h else n - m + c
        first[:, i : i + 1], second[:, i : i + 1] = _node_weights((window - window[c])[:, None], c)
    return first, second


def _node_weights(x: np.ndarray, c: int) -> tuple[np.ndarray, np.ndarray]:
    """Lagrange derivative weights at stencil node c, for K stencils at once.

    Parameters
    ----------
    x : (m, K) node offsets from the evaluation point; ``x[c] == 0``, others distinct, non-zero.
    c : index of the evaluation node.

    Returns
    -------
    first, second : (m, K) weights L_k'(0) and L_k''(0) of the Lagrange basis polynomials.

    Notes
    -----
    For k != c, ``L_k(ξ) = ξ · Π_{j≠k,c} (ξ - x_j) / (x_k · Π_{j≠k,c} (x_k - x_j))``, so
    L_k'(0) and L_k''(0)/2 are the constant and linear coefficients of the product over j
    divided by the denominator. The weights of node c make each set sum to zero (exact
    derivative of a constant).
    """
    m = x.shape[0]
    others = [j for j in range(m) if j != c]
    first = np.empty_like(x)
    second = np.empty_like(x)
    for k in others:
        p0: np.ndarray | float = 1.0  # constant and linear coefficients of Π_{j≠k,c} (ξ - x_j)
        p1: np.ndarray | float = 0.0
        denominator = x[k].copy()
        for j in others:
            if j != k:
                p0, p1 = -x[j] * p0, p0 - x[j] * p1
                denominator *= x[k] - x[j]
        first[k] = p0 / denominator
        second[k] = 2.0 * p1 / denominator
    first[c] = -first[others].sum(axis=0)
    second[c] = -second[others].sum(axis=0)
    return first, second


def _apply_stencil(weights: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``out[i] = sum_k weights[k, i] * y[s_i + k]`` (see :func:`_stencil_weights`).

    Parameters
    ----------
    weights : (m, N) stencil weights.
    y : (N,) or (N, n) samples.

    Returns
    -------
    np.ndarray
        same shape as y.
    """
    m, n = weights.shape
    h = m // 2
    inner = n - m + 1
    y2 = y.reshape(n, -1)
    out = np.empty_like(y2)
    windows = sliding_window_view(y2, m, axis=0)  # (inner, n_cols, m)
    out[h : h + inner] = np.einsum("ki,ijk->ij", weights[:, h : h + inner], windows)
    out[:h] = np.einsum("ki,kj->ij", weights[:, :h], y2[:m])
    out[h + inner :] = np.einsum("ki,kj->ij", weights[:, h + inner :], y2[n - m :])
    return out.reshape(y.shape)


Locate = Callable[[int, str, int], dict[str, Any]]
"""(sample index, quantity "t"/"q"/"qd"/"qdd", joint index) -> InputError location kwargs."""


@dataclass
class _Samples:
    """Samples as read, before validation: t (N,) s; q, qd, qdd (N, n) rad-based or None."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray | None
    qdd: np.ndarray | None
    joint_names: tuple[str, ...]
    source: str
    locate: Locate
    platform: PlatformPath | None = None
    payloads: tuple[Payload, ...] = ()


def _complete(s: _Samples, limits: SampleLimits) -> Trajectory:
    """Validate samples, compute the missing derivatives, freeze the result."""
    n = s.t.shape[0]
    if n < limits.min_samples:
        raise InputError(
            f"{n} sample{'s' if n != 1 else ''}, at least {limits.min_samples} needed",
            source=s.source,
        )
    missing = tuple(name for name, arr in (("qd", s.qd), ("qdd", s.qdd)) if arr is None)
    if missing and n < 3:
        raise InputError(
            f"{n} samples: at least 3 are needed to compute {', '.join(missing)}",
            source=s.source,
            hint="give more samples, or give qd and qdd",
        )
    _check_finite(s)
    _check_times(s, limits)

    qd, qdd, method = s.qd, s.qdd, None
    if missing:
        first, second = _stencil_weights(s.t)
        m = first.shape[0]
        if qd is None:
            qd = _apply_stencil(first, s.q)
            qdd = _apply_stencil(second, s.q) if qdd is None else qdd
            what = "qd, qdd from q" if len(missing) == 2 else "qd from q"
        else:
            qdd = _apply_stencil(first, qd)
            what = "qdd from the given qd"
        method = (
            f"{what} by {m}-point Lagrange finite differences on the sample times "
            f"(exact for polynomials up to degree {m - 1}, one-sided at the ends)"
        )
    assert qd is not None and qdd is not None
    arrays = [s.t, s.q, qd, qdd]
    for arr in arrays:
        arr.flags.writeable = False
    return Trajectory(*arrays, s.joint_names, missing, method, s.source, s.platform, s.payloads)


def _check_finite(s: _Samples) -> None:
    """Raise at the earliest sample holding a NaN or infinite value."""
    first: tuple[int, int, str, int, float] | None = None  # sample, rank, quantity, joint, value
    columns = [("t", s.t[:, None]), ("q", s.q), ("qd", s.qd), ("qdd", s.qdd)]
    for rank, (name, arr) in enumerate(columns):
        if arr is None or np.isfinite(arr).all():
            continue
        i, j = divmod(int(np.flatnonzero(~np.isfinite(arr))[0]), arr.shape[1])
        if first is None or (i, rank) < first[:2]:
            first = (i, rank, name, j, float(arr[i, j]))
    if first is not None:
        i, _, name, j, value = first
        raise _nonfinite_error(value, source=s.source, **s.locate(i, name, j))


def _nonfinite_error(value: float, **location: Any) -> InputError:
    text = "NaN" if np.isnan(value) else ("inf" if value > 0 else "-inf")
    return InputError(f"value {text} is not a finite number", hint="every value must be finite", **location)


def _check_times(s: _Samples, limits: SampleLimits) -> None:
    """Raise unless times strictly increase with spacings within the limits."""
    t = s.t
    dt = np.diff(t)
    if (dt <= 0).any():
        i = int(np.flatnonzero(dt <= 0)[0]) + 1
        problem = (
            "duplicate time" if dt[i - 1] == 0 else "time goes backwards"
        ) + f": t = {t[i]:.9g} s follows t = {t[i - 1]:.9g} s"
        raise InputError(
            problem,
            source=s.source,
            hint="samples must be sorted by strictly increasing time",
            **s.locate(i, "t", 0),
        )
    i = int(np.argmin(dt)) + 1
    if dt[i - 1] < limits.min_dt_s:
        raise _spacing_error(
            s,
            i,
            f"below the minimum {limits.min_dt_s:g} s",
            "is time in seconds? Near-duplicate samples also cause this",
        )
    i = int(np.argmax(dt)) + 1
    if dt[i - 1] > limits.max_dt_s:
        raise _spacing_error(
            s,
            i,
            f"above the maximum {limits.max_dt_s:g} s",
            "is time in seconds? Times in ms or ns must be converted to s",
        )


def _spacing_error(s: _Samples, i: int, problem: str, hint: str) -> InputError:
    """Error for the spacing between samples i - 1 and i."""
    t0, t1 = s.t[i - 1], s.t[i]
    return InputError(
        f"sample spacing {t1 - t0:.6g} s (t = {t0:.9g} s to {t1:.9g} s) is {problem}",
        source=s.source,
        hint=hint,
        **s.locate(i, "t", 0),
    )


def _system_joint_names(n_joints: int, joint_names: Sequence[str] | None) -> tuple[str, ...] | None:
    if n_joints < 1:
        raise ValueError(f"n_joints must be at least 1, not {n_joints}")
    if joint_names is None:
        return None
    names = tuple(joint_names)
    if len(names) != n_joints:
        raise ValueError(f"{len(names)} joint_names given for {n_joints} joints")
    return names


def _float_array(value: Any, name: str, ndim: int, source: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InputError(f"{name} is not an array of numbers ({err})", source=source, field=name) from None
    if arr.ndim != ndim:
        shape = "(N,)" if ndim == 1 else "(N, n)"
        raise InputError(f"{name} has shape {arr.shape}, expected {shape}", source=source, field=name)
    return arr


def _format_from_suffix(path: Path, label: str) -> Literal["csv", "json"]:
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return "csv"
    if suffix == ".json":
        return "json"
    raise InputError(
        f"cannot tell the format from the file name suffix {suffix!r}",
        source=label,
        hint="name the file .csv or .json, or pass fmt='csv' or fmt='json'",
    )


def _map_file(path: Path, label: str) -> pa.Buffer:
    """The file's bytes, memory-mapped (zero copy for the CSV fast path)."""
    try:
        if path.stat().st_size == 0:
            return pa.py_buffer(b"")
        return pa.memory_map(os.fspath(path)).read_buffer()
    except FileNotFoundError:
        raise InputError("file not found", source=label, hint=f"check the path {str(path)!r}") from None
    except OSError as err:
        raise InputError(
            f"cannot read the file: {err.strerror or err}", source=label, hint="check the path"
        ) from None


_COLUMN_NAME = re.compile(r"(qdd|qd|q)([1-9][0-9]*)(_deg)?")
_EXTRA_COLUMNS = frozenset(platform_motion.CSV_COLUMNS + payload_io.CSV_COLUMNS)
_NUMBER = re.compile(
    r"[+-]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|nan|inf|infinity)",
    re.IGNORECASE,
)
_NOT_UTF8 = re.compile("[\udc80-\udcff]")  # bytes that failed to decode (surrogateescape)


@dataclass(frozen=True)
class _Column:
    name: str  # as written in the header (stripped)
    quantity: str  # "t", "q", "qd", "qdd" or "extra" (platform and payload columns)
    joint: int  # 0-based joint index (0 for t, the header position for extras)
    degrees: bool


def _read_csv(buffer: pa.Buffer, *, joint_names: tuple[str, ...], source: str) -> _Samples:
    n_joints = len(joint_names)
    header_line, offset, names = _csv_header(buffer, source)
    columns = _csv_columns(names, n_joints, source, header_line)
    data = buffer.slice(offset)
    try:
        table = _parse_numbers(data, names)
    except pa.ArrowException as err:
        raise _diagnose_csv(data, header_line + 1, names, source, str(err)) from None
    if table.num_rows == 0:
        raise _no_rows_error(source, header_line)
    if any(column.null_count for column in table.columns):
        raise _diagnose_csv(data, header_line + 1, names, source, "empty cell")

    arrays = {
        quantity: _stack(table, [columns[(quantity, j)] for j in range(n_joints)])
        for quantity in _QUANTITIES
        if (quantity, 0) in columns
    }
    t = table.column(columns[("t", 0)].name).to_numpy()

    def locate(i: int, quantity: str, j: int) -> dict[str, Any]:
        return {
            "row": _record_line(data, header_line + 1, names, source, i),
            "column": columns[(quantity, j)].name,
        }

    def locate_extra(i: int, name: str) -> dict[str, Any]:
        return {"row": _record_line(data, header_line + 1, names, source, i), "column": name}

    extras = {c.name: table.column(c.name).to_numpy() for c in columns.values() if c.quantity == "extra"}
    platform = platform_motion.platform_from_columns(extras, source, locate_extra)
    payloads = payload_io.payloads_from_columns(t, extras, source, locate_extra)
    q, qd, qdd = arrays["q"], arrays.get("qd"), arrays.get("qdd")
    return _Samples(t, q, qd, qdd, joint_names, source, locate, platform, payloads)


def _stack(table: pa.Table, columns: list[_Column]) -> np.ndarray:
    """(N, n) C-ordered array of the given float64 columns, ``_deg`` columns in rad.

    Filled record batch by record batch, which keeps the copies in cache.
    """
    out = np.empty((table.num_rows, len(columns)))
    to_rad = np.where([c.degrees for c in columns], np.pi / 180.0, 1.0)
    start = 0
    for batch in table.select([c.name for c in columns]).to_batches():
        block = out[start : start + batch.num_rows]
        for j, array in enumerate(batch.columns):
            block[:, j] = array.to_numpy()
        if any(c.degrees for c in columns):
            block *= to_rad
        start += batch.num_rows
    return out


def _csv_header(buffer: pa.Buffer, source: str) -> tuple[int, int, list[str]]:
    """Find the header: the first line that is neither blank nor a ``#`` comment.

    Returns
    -------
    line, offset, names : 1-based header line number, byte offset of the data after it, and
        the stripped column names.
    """
    size = min(buffer.size, 1 << 16)  # the header is nearly always in the first 64 KiB
    while True:
        head = buffer.slice(0, size).to_pybytes()
        complete = size == buffer.size
        pos = len(_UTF8_BOM) if head.startswith(_UTF8_BOM) else 0
        line_no = 1
        while pos < len(head):
            end = head.find(b"\n", pos)
            if end < 0 and not complete:
                break  # the line may continue beyond this chunk
            stop = len(head) if end < 0 else end
            line = head[pos:stop]
            if line.strip() and not line.lstrip().startswith(b"#"):
                offset = min(stop + 1, len(head))
                return line_no, offset, _parse_header(line, line_no, source)
            pos, line_no = stop + 1, line_no + 1
        if complete:
            break
        size = buffer.size
    raise InputError(
        "the file is empty (no header line)",
        source=source,
        hint="the first line must be a header such as t,q1,q2,...",
    )


def _parse_header(line: bytes, line_no: int, source: str) -> list[str]:
    try:
        text = line.decode("utf-8")
        fields = next(csv.reader([text.rstrip("\r")]))
    except UnicodeDecodeError:
        raise InputError(
            "header is not valid UTF-8", source=source, row=line_no, hint="save the file as UTF-8"
        ) from None
    except csv.Error as err:
        bare_cr = "\r" in text.rstrip("\r")
        raise InputError(
            f"cannot parse the header: {err}",
            source=source,
            row=line_no,
            hint="save the file with LF or CRLF line endings" if bare_cr else None,
        ) from None
    return [name.strip() for name in fields]


def _csv_columns(names: list[str], n_joints: int, source: str, line: int) -> dict[tuple[str, int], _Column]:
    """Check the header names; map (quantity, joint) to its column."""
    accepted = (
        f"accepted: t, q1..q{n_joints}, qd1..qd{n_joints}, qdd1..qdd{n_joints}, each q/qd/qdd "
        "name optionally ending in _deg for degrees; platform x,y,phi or v,omega or "
        "theta_l,theta_r; payload_mass, payload_x.. (see core/payload.py)"
    )
    columns: dict[tuple[str, int], _Column] = {}
    seen: set[str] = set()
    for index, name in enumerate(names):
        where = {"source": source, "row": line, "column": name}
        if not name:
            raise InputError(
                f"header column {index + 1} has no name",
                source=source,
                row=line,
                hint="remove the trailing comma" if index == len(names) - 1 else accepted,
            )
        if name in seen:
            raise InputError(f"duplicate column {name!r}", hint="keep one of them", **where)
        seen.add(name)
        match = _COLUMN_NAME.fullmatch(name)
        if name == "t":
            column = _Column(name, "t", 0, False)
        elif name in _EXTRA_COLUMNS:
            column = _Column(name, "extra", index, False)
        elif match is None:
            raise InputError(f"unknown column {name!r}; {accepted}", hint=_column_hint(name), **where)
        else:
            quantity, number, deg = match.groups()
            if int(number) > n_joints:
                raise InputError(
                    f"column {name!r}: the system has {n_joints} joints ({quantity}1..{quantity}{n_joints})",
                    **where,
                )
            column = _Column(name, quantity, int(number) - 1, deg is not None)
        key = (column.quantity, column.joint)
        if key in columns:
            raise InputError(
                f"joint {column.joint + 1} is given twice, as {columns[key].name!r} and {name!r}",
                hint="keep either the radian or the _deg column",
                **where,
            )
        columns[key] = column
    if ("t", 0) not in columns:
        raise InputError("no time column 't'", source=source, row=line, hint="add a column 't' in seconds")
    for quantity in _QUANTITIES:
        absent = [f"{quantity}{j + 1}" for j in range(n_joints) if (quantity, j) not in columns]
        if absent and (quantity == "q" or len(absent) < n_joints):
            raise InputError(
                f"missing column{'s' if len(absent) > 1 else ''} {', '.join(absent)}",
                source=source,
                row=line,
                hint=f"the system has {n_joints} joints: give all of "
                f"{quantity}1..{quantity}{n_joints}" + (" or none" if quantity != "q" else ""),
            )
    return columns


def _column_hint(name: str) -> str | None:
    if name.lower() in ("t", "time", "time_s", "t_s", "timestamp", "stamp"):
        return "the time column is named 't', in seconds"
    if _COLUMN_NAME.fullmatch(name.lower()):
        return f"names are lower case: {name.lower()!r}"
    return None


def _parse_numbers(data: pa.Buffer, names: list[str]) -> pa.Table:
    """pyarrow's CSV parse of headerless data, every column float64 (empty = null).

    Multi-threaded only for files over ``_THREADED_PARSE_BYTES``: below, the threads' hand-offs
    cost more CPU than they save wall time (2 MiB, 10^4 samples: 8.7-11.3 ms of CPU threaded
    against 6.0-7.0 ms single, wall 5.5-6.5 against 6.0-7.0 ms), and a service parses many
    uploads at once anyway."""
    threads = data.size > _THREADED_PARSE_BYTES
    return pacsv.read_csv(
        pa.BufferReader(data),
        read_options=pacsv.ReadOptions(column_names=names, use_threads=threads),
        convert_options=pacsv.ConvertOptions(
            column_types=dict.fromkeys(names, pa.float64()), null_values=[""]
        ),
    )


def _blocks(raw: bytes) -> Iterator[tuple[int, int, int]]:
    """Pieces of about ``_SCAN_BLOCK`` bytes, each ending after a newline.

    Yields
    ------
    start, stop, lines_before : byte range of the piece and the number of lines before it.
    """
    start, lines_before = 0, 0
    while start < len(raw):
        cut = raw.find(b"\n", start + _SCAN_BLOCK)
        stop = len(raw) if cut < 0 else cut + 1
        yield start, stop, lines_before
        lines_before += raw.count(b"\n", start, stop)
        start = stop


def _record_line(data: pa.Buffer, first_line: int, names: list[str], source: str, record: int) -> int:
    """File line of data record ``record`` (0-based, blank lines skipped as pyarrow does).

    pyarrow finds the piece of the file that holds the record, Python's csv module the line
    inside that piece. Only called to locate an error.
    """
    raw = data.to_pybytes()
    for start, stop, lines_before in _blocks(raw):
        rows = _parse_numbers(data.slice(start, stop - start), names).num_rows
        if record < rows:
            text = raw[start:stop].decode("utf-8", errors="surrogateescape")
            return [line for line, _ in _records(text, first_line + lines_before, source)][record]
        record -= rows
    raise IndexError(f"no data record {record}")


def _records(text: str, first_line: int, source: str) -> Iterator[tuple[int, list[str]]]:
    """Non-blank CSV records of ``text`` and the file line each starts on."""
    reader = csv.reader(io.StringIO(text, newline=""))
    consumed = 0
    try:
        for fields in reader:
            if fields:
                yield first_line + consumed, fields
            consumed = reader.line_num
    except csv.Error as err:
        raise InputError(f"cannot parse the line: {err}", source=source, row=first_line + consumed) from None


def _diagnose_csv(data: pa.Buffer, first_line: int, names: list[str], source: str, reason: str) -> InputError:
    """Locate the first bad line and cell of data that pyarrow rejected or read with nulls.

    pyarrow finds the first piece of the file with a problem; a precise, slow Python scan of
    that piece finds the line and the column.
    """
    raw = data.to_pybytes()
    for start, stop, lines_before in _blocks(raw):
        try:
            if not any(c.null_count for c in _parse_numbers(data.slice(start, stop - start), names).columns):
                continue
        except pa.ArrowException:
            pass
        text = raw[start:stop].decode("utf-8", errors="surrogateescape")
        first = first_line + lines_before
        problem = _first_bad_record(text, first, names, source)
        if problem is None:  # pyarrow and Python's csv module disagree, e.g. on a quoted newline
            detail = reason.partition("\n")[0]
            problem = InputError(f"cannot read the CSV data near line {first}: {detail}", source=source)
        return problem
    return _no_rows_error(source, first_line - 1)


def _first_bad_record(text: str, first_line: int, names: list[str], source: str) -> InputError | None:
    """The problem with the first bad record of ``text``, or None if every record is good."""
    for line, fields in _records(text, first_line, source):
        if fields[0].lstrip().startswith("#"):
            return InputError(
                "comment line inside the data",
                source=source,
                row=line,
                hint="comments are only allowed before the header",
            )
        if len(fields) != len(names):
            trailing = len(fields) > len(names) and not any(f.strip() for f in fields[len(names) :])
            return InputError(
                f"{len(fields)} field{'s' if len(fields) > 1 else ''}, "
                f"but the header has {len(names)} columns",
                source=source,
                row=line,
                hint="remove the trailing comma" if trailing else None,
            )
        for name, cell in zip(names, fields, strict=True):
            problem = _cell_error(cell, source=source, row=line, column=name)
            if problem is not None:
                return problem
    return None


def _cell_error(cell: str, **location: Any) -> InputError | None:
    """The problem with one CSV cell, or None if it is a finite number."""
    value = cell.strip()
    bad_bytes = _NOT_UTF8.search(cell)
    if bad_bytes:
        byte = ord(bad_bytes.group()) - 0xDC00
        return InputError(f"not valid UTF-8 (byte 0x{byte:02x})", hint="save the file as UTF-8", **location)
    if "\n" in cell or "\r" in cell:
        return InputError(
            "quoted value spans lines", hint="remove the line break inside the quotes", **location
        )
    if not value:
        return InputError("empty cell", hint="every cell must hold a number", **location)
    if not _NUMBER.fullmatch(value):
        return InputError(
            f"{value!r} is not a number", hint="use a decimal number such as 0.25 or -1.5e-3", **location
        )
    number = float(value)
    return None if np.isfinite(number) else _nonfinite_error(number, **location)


def _no_rows_error(source: str, header_line: int) -> InputError:
    return InputError(
        f"no data rows after the header (line {header_line})",
        source=source,
        hint="add one line of numbers per sample below the header",
    )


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
        platform = platform_motion.platform_from_multidof(
            top["multi_dof_joint_trajectory"], t, source, platform_joint
        )
    payloads = payload_io.payloads_from_json(top["payloads"], source) if "payloads" in top else ()
    return _Samples(t, q, qd, qdd, joint_names, source, locate, platform, payloads)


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
