"""Margins the advisor keeps (alpha_hat, moment, mm) and the closed-form windows they give.

Every edge moment is affine in one scalar (``M = a + b x``): :func:`affine_window` turns the
bounds of every sample and edge into the interval of safe x, with the binding sample and edge.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from tipover.core.stability.mhs import mhs
from tipover.core.stability.normalisation import Nominal, nominal_alpha

MarginKind = Literal["alpha_hat", "moment", "mm"]
MARGIN_UNITS = {"alpha_hat": "1", "moment": "N m", "mm": "mm"}


@dataclass(frozen=True)
class Margin:
    """Required margin on every sample and edge.

    kind : ``"alpha_hat"`` (alpha_i / alpha_nom >= value, SPEC §4), ``"moment"`` (M_i >= value,
        N m) or ``"mm"`` (M_i / total weight >= value, mm).  ``value = 0`` is the plain
        "no edge tips" condition for every kind.
    """

    kind: MarginKind = "alpha_hat"
    value: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in MARGIN_UNITS:
            raise ValueError(f"margin kind must be one of {', '.join(MARGIN_UNITS)}, not {self.kind!r}")
        if not np.isfinite(self.value):
            raise ValueError(f"margin value must be finite, got {self.value}")

    @property
    def needs_nominal(self) -> bool:
        """alpha_nom matters only for a non-zero alpha_hat margin."""
        return self.kind == "alpha_hat" and self.value != 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "value": self.value, "unit": MARGIN_UNITS[self.kind]}

    def describe(self) -> str:
        """The margin in words, e.g. ``alpha_hat >= 0.1`` or ``edge moments >= 5 N m``."""
        if self.kind == "alpha_hat":
            return f"alpha_hat >= {self.value:g}"
        unit = "N m" if self.kind == "moment" else "mm x total weight"
        return f"every edge moment >= {self.value:g} {unit}"


def alpha_to_moment(alpha: np.ndarray | float, inertia: np.ndarray) -> np.ndarray:
    """Inverse of the MHS map ``alpha_i = I_i^(+-1) M_i`` (SPEC §4): (m,) N m."""
    alpha = np.asarray(alpha, dtype=float)
    return np.where(alpha > 0, alpha / inertia, alpha * inertia)


def required_moments(
    margin: Margin, inertia: np.ndarray, alpha_nom: float, total_weight: float | np.ndarray
) -> np.ndarray:
    """The margin as the smallest allowed edge moment R_i, (m,) or (N, m), N m.

    inertia : (m,) kg m^2; alpha_nom : the normalisation of alpha_hat; total_weight : N, a
    number or (N,) per sample (with the payloads held at each sample).
    """
    if margin.kind == "alpha_hat":
        if margin.value == 0.0:
            return np.zeros(len(inertia))
        return alpha_to_moment(margin.value * alpha_nom, inertia)
    if margin.kind == "moment":
        return np.full(len(inertia), margin.value)
    return margin.value * 1e-3 * np.asarray(total_weight, dtype=float)[..., None] * np.ones(len(inertia))


def static_nominal(S: np.ndarray, inertia: np.ndarray, nominal: Nominal) -> float:
    """alpha_nom from the static edge moments S (N, m), so it does not change with the speed.

    For a trajectory that starts at rest, ``"first"`` equals :func:`core.analysis.analyze`'s.
    """
    return nominal_alpha(mhs(S, inertia)[1], nominal)


@dataclass(frozen=True)
class Window:
    """Feasible range ``lo <= x <= hi`` of the scalar x from ``a + x b >= 0`` at all (t, i).

    lo, hi : bounds (``hi = inf``: unbounded); ``arg_lo``, ``arg_hi`` : (sample, edge) that
    give them, None when the bound is 0 or inf; ``blocked`` : a (sample, edge) that fails for
    every x >= 0 (a < 0 and b <= 0), else None.
    """

    lo: float
    hi: float
    arg_lo: tuple[int, int] | None
    arg_hi: tuple[int, int] | None
    blocked: tuple[int, int] | None

    @property
    def feasible(self) -> bool:
        return self.blocked is None and self.lo <= self.hi


def affine_window(a: np.ndarray, b: np.ndarray) -> Window:
    """Range of x >= 0 with ``a + x b >= 0`` elementwise, a, b (N, m)."""
    blocked = (a < 0) & (b <= 0)
    if blocked.any():
        k = np.unravel_index(np.argmin(np.where(blocked, a, np.inf)), a.shape)
        return Window(np.nan, np.nan, None, None, (int(k[0]), int(k[1])))
    with np.errstate(divide="ignore", invalid="ignore"):
        upper = np.where(b < 0, a / -b, np.inf)
        lower = np.where((b > 0) & (a < 0), -a / b, 0.0)
    k_hi = np.unravel_index(np.argmin(upper), a.shape)
    k_lo = np.unravel_index(np.argmax(lower), a.shape)
    hi, lo = float(upper[k_hi]), float(lower[k_lo])
    return Window(
        lo,
        hi,
        (int(k_lo[0]), int(k_lo[1])) if lo > 0 else None,
        (int(k_hi[0]), int(k_hi[1])) if np.isfinite(hi) else None,
        None,
    )


def _binding(t: np.ndarray, arg: tuple[int, int] | None) -> dict[str, Any]:
    if arg is None:
        return {"t": None, "edge": None}
    return {"t": float(t[arg[0]]), "edge": arg[1] + 1}


def _opt(x: float | None) -> float | None:
    """JSON-ready number: None for None, NaN or inf."""
    return None if x is None or not np.isfinite(x) else float(x)
