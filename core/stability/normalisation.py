"""alpha_nom and the nearest-edge margin: how a timeline's alpha is read as a number.

:func:`normalisation` picks alpha_nom for alpha_hat = alpha / alpha_nom (SPEC §4, with the
fall-backs when the start pose already tips); :func:`nearest_edge_margin` is the smallest
distance-like margin over the motion.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from tipover.core.errors import InputError

Nominal = Literal["first", "max"] | float


@dataclass(frozen=True)
class Normalisation:
    """alpha_nom (> 0, same unit as alpha: kg m^2 N m) and where it came from.

    used : ``"first"``, ``"max"``, ``"max_abs"`` or ``"value"``; note : why the requested rule
    was not used (None when it was)."""

    alpha_nom: float
    used: str
    note: str | None = None


def normalisation(alpha: np.ndarray, nominal: Nominal) -> Normalisation:
    """alpha_nom for alpha_hat = alpha / alpha_nom (SPEC §4), always > 0.

    ``"first"``: alpha at the first sample; ``"max"``: the most stable sample (largest alpha);
    a number: itself (must be positive and finite, else :class:`InputError`).  A motion that
    already tips where the requested rule looks has no positive value there; it is a valid,
    unstable input, so the scale falls back, and the summary says so: from ``"first"`` to the
    most stable sample when some sample is stable, and from there to max |alpha| when every
    sample tips (the worst sample is then alpha_hat = -1; 1 when all alpha are 0).  A positive
    alpha_nom keeps the sign of alpha, so the verdict (alpha < 0 tips) never depends on it.
    """
    if not isinstance(nominal, str):
        value = float(nominal)
        if not (np.isfinite(value) and value > 0):
            raise InputError(
                f"cannot normalise: the given nominal value is {value:.6g} (must be > 0)",
                field="nominal",
                hint="give first, max or a positive alpha_nom",
            )
        return Normalisation(value, "value")
    first, best = float(alpha[0]), float(np.max(alpha))
    if nominal == "first" and first > 0:
        return Normalisation(first, "first")
    if best > 0:
        if nominal == "max":
            return Normalisation(best, "max")
        return Normalisation(
            best,
            "max",
            f"alpha at the first sample is {first:.6g} <= 0 (the start pose already tips): "
            f"alpha_hat normalised by the most stable sample, alpha_nom = {best:.6g}",
        )
    worst = float(np.max(np.abs(alpha)))
    scale = worst if np.isfinite(worst) and worst > 0 else 1.0
    where = "the first sample" if nominal == "first" else "the most stable sample"
    return Normalisation(
        scale,
        "max_abs",
        f"every sample tips (alpha <= 0, {where} too): alpha_hat normalised by max |alpha| "
        f"= {scale:.6g}, so the worst sample is -1",
    )


def nominal_alpha(alpha: np.ndarray, nominal: Nominal) -> float:
    """alpha_nom for the normalisation alpha_hat = alpha / alpha_nom (> 0; :func:`normalisation`)."""
    return normalisation(alpha, nominal).alpha_nom


def nearest_edge_margin(
    M: np.ndarray, weight: np.ndarray | float, t: np.ndarray | None = None
) -> dict[str, Any]:
    """The smallest nearest-edge margin over the motion (summary keys, issue 13).

    M : (N, m) N m edge moments; weight : N, the weight actually carried at each sample
    ((N,) with the held payloads, or one number).  Each edge's margin is M_i / weight in mm:
    for a motion held still, the distance of the whole-system COM to edge i (SPEC §4), > 0
    inside.  Returns ``min_nearest_edge_margin_mm`` (min over samples of the min over edges),
    ``nearest_edge_at_min_margin`` (1-based) and, with ``t`` (s), ``t_min_nearest_edge_margin_mm``.
    Unlike ``margin_mm`` (the edge with the smallest alpha_i, an inertia-weighted choice) this
    is the edge nearest to tipping by distance.
    """
    mm = M * (1000.0 / np.asarray(weight, dtype=float).reshape(-1, 1))
    k, i = np.unravel_index(int(np.argmin(mm)), mm.shape)
    out: dict[str, Any] = {
        "min_nearest_edge_margin_mm": float(mm[k, i]),
        "nearest_edge_at_min_margin": int(i) + 1,
    }
    if t is not None:
        out["t_min_nearest_edge_margin_mm"] = float(t[k])
    return out
