"""A timeline reduced to the numbers of its summary, mergeable chunk by chunk.

:class:`TimelineStats` holds what the analysis summary reads from the whole timeline (extremes
with their times, the unstable intervals, the joint-limit excursions); :meth:`TimelineStats.of`
reduces one stretch of samples and :meth:`TimelineStats.merge` joins two consecutive stretches
exactly: extremes keep the first sample of equal values (as ``np.argmin`` does), an unstable
interval that runs over the border is joined with its critical edges in order.  The in-memory
analysis (:func:`core.analysis.analyze`) reduces its one stretch, the streaming analysis
(:mod:`core.stability.streaming`) its chunks; both build the summary with :func:`base_summary`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from tipover.core.engine import column_extremes
from tipover.core.model.system import RobotSystem
from tipover.core.model.tree import PRISMATIC
from tipover.core.parameters.parameter_set import ParameterSet
from tipover.core.stability.edge_terms import MSZ1_VARIATION
from tipover.core.stability.mhs import unstable_intervals
from tipover.core.stability.normalisation import Nominal, Normalisation


@dataclass(frozen=True)
class LimitExcursion:
    """One coordinate's excursions beyond its limits over a stretch: samples outside, the
    largest excess (rad or m; <= 0 when never outside) with its time (s) and value."""

    outside: int
    excess: float
    t: float
    value: float


@dataclass(frozen=True)
class TimelineStats:
    """Summary figures of a stretch of consecutive samples (times in s).

    min_alpha_hat, t_min_alpha_hat, edge_at_min (1-based) : the smallest alpha_hat
    min_margin_mm, t_min_margin_mm : the smallest margin of the alpha-critical edge, mm
    nearest_mm, nearest_edge (1-based), t_nearest : the smallest M_i / weight over edges, mm
    intervals : unstable intervals (:func:`core.stability.mhs.unstable_intervals`)
    unstable_first, unstable_last : whether the first / last sample is unstable (alpha < 0)
    limits : one :class:`LimitExcursion` per coordinate with limits
    """

    samples: int
    t_first: float
    t_last: float
    alpha_first: float
    min_alpha_hat: float
    t_min_alpha_hat: float
    edge_at_min: int
    min_margin_mm: float
    t_min_margin_mm: float
    nearest_mm: float
    nearest_edge: int
    t_nearest: float
    intervals: tuple[dict[str, Any], ...]
    unstable_first: bool
    unstable_last: bool
    limits: tuple[LimitExcursion, ...]

    @classmethod
    def of(
        cls,
        system: RobotSystem,
        t: np.ndarray,
        q: np.ndarray,
        M: np.ndarray,
        alpha: np.ndarray,
        alpha_hat: np.ndarray,
        critical: np.ndarray,
        margin_mm: np.ndarray,
        weight: np.ndarray | float,
    ) -> TimelineStats:
        """Reduce N samples: t (N,) s, q (N, n) rad or m, M (N, m) N m, alpha and alpha_hat
        (N,), critical (N,) 0-based edge, margin_mm (N,) mm, weight N ((N,) or one number)."""
        k = int(np.argmin(alpha_hat))
        km = int(np.argmin(margin_mm))
        w = np.asarray(weight, dtype=float)
        if w.ndim == 0 or bool((w == w.flat[0]).all()):  # one weight: the smallest moment is the
            kn, i = np.unravel_index(int(np.argmin(M)), M.shape)  # smallest margin, no (N, m) copy
            nearest_mm = float(M[kn, i] * (1000.0 / float(w.flat[0])))
        else:
            mm = M * (1000.0 / w.reshape(-1, 1))
            kn, i = np.unravel_index(int(np.argmin(mm)), mm.shape)
            nearest_mm = float(mm[kn, i])
        return cls(
            samples=int(t.shape[0]),
            t_first=float(t[0]),
            t_last=float(t[-1]),
            alpha_first=float(alpha[0]),
            min_alpha_hat=float(alpha_hat[k]),
            t_min_alpha_hat=float(t[k]),
            edge_at_min=int(critical[k] + 1),
            min_margin_mm=float(margin_mm[km]),
            t_min_margin_mm=float(t[km]),
            nearest_mm=nearest_mm,
            nearest_edge=int(i) + 1,
            t_nearest=float(t[kn]),
            intervals=tuple(unstable_intervals(t, alpha, critical)),
            unstable_first=bool(alpha[0] < 0),
            unstable_last=bool(alpha[-1] < 0),
            limits=_limit_excursions(system, t, q),
        )

    def merge(self, later: TimelineStats) -> TimelineStats:
        """These samples followed by ``later``'s (the next stretch of the same timeline)."""

        def first_min(a: float, b: float) -> bool:  # keep a unless b is strictly smaller
            return not b < a

        keep_alpha = first_min(self.min_alpha_hat, later.min_alpha_hat)
        keep_margin = first_min(self.min_margin_mm, later.min_margin_mm)
        keep_nearest = first_min(self.nearest_mm, later.nearest_mm)
        intervals = list(self.intervals)
        rest = list(later.intervals)
        if self.unstable_last and later.unstable_first:  # one interval across the border
            a, b = intervals.pop(), rest.pop(0)
            seam = 1 if a["edges"][-1] == b["edges"][0] else 0
            intervals.append(
                {"t_start": a["t_start"], "t_end": b["t_end"], "edges": a["edges"] + b["edges"][seam:]}
            )
        intervals += rest
        limits = tuple(
            LimitExcursion(
                x.outside + y.outside,
                *((y.excess, y.t, y.value) if y.excess > x.excess else (x.excess, x.t, x.value)),
            )
            for x, y in zip(self.limits, later.limits, strict=True)
        )
        src = (self, later)
        return replace(
            self,
            samples=self.samples + later.samples,
            t_last=later.t_last,
            min_alpha_hat=src[not keep_alpha].min_alpha_hat,
            t_min_alpha_hat=src[not keep_alpha].t_min_alpha_hat,
            edge_at_min=src[not keep_alpha].edge_at_min,
            min_margin_mm=src[not keep_margin].min_margin_mm,
            t_min_margin_mm=src[not keep_margin].t_min_margin_mm,
            nearest_mm=src[not keep_nearest].nearest_mm,
            nearest_edge=src[not keep_nearest].nearest_edge,
            t_nearest=src[not keep_nearest].t_nearest,
            intervals=tuple(intervals),
            unstable_last=later.unstable_last,
            limits=limits,
        )

    def limit_warnings(self, system: RobotSystem) -> list[str]:
        """One sentence per coordinate that leaves its limits (as
        :meth:`core.model.tree.KinematicTree.limit_warnings` says it)."""
        tree = system.tree
        out = []
        for j, (name, x) in enumerate(zip(tree.coordinate_names, self.limits, strict=True)):
            if not x.outside:
                continue
            lo, hi = tree.limits[j]
            unit = "m" if tree.kind[tree.joint_names.index(name)] == PRISMATIC else "rad"
            out.append(
                f"q{j + 1} ({name}) leaves its limits [{lo:.6g}, {hi:.6g}] {unit} in {x.outside} "
                f"sample(s), furthest at t = {x.t:.6g} s ({x.value:.6g} {unit})"
            )
        return out


def _limit_excursions(
    system: RobotSystem, t: np.ndarray, q: np.ndarray, tol: float = 1e-9
) -> tuple[LimitExcursion, ...]:
    """Per coordinate: samples outside [lo - tol, hi + tol] and the largest excess."""
    out = []
    limits = np.asarray(system.tree.limits, dtype=float).reshape(-1, 2)
    inside = np.zeros(len(limits), dtype=bool)
    if len(q) and len(limits):  # one pass for every column's extremes: most motions stay inside
        q_min, q_max = column_extremes(q)
        inside = (q_min >= limits[:, 0] - tol) & (q_max <= limits[:, 1] + tol)
    for j, (lo, hi) in enumerate(limits):
        qj = q[:, j]
        outside = 0 if inside[j] else int(((qj < lo - tol) | (qj > hi + tol)).sum())
        if not outside:  # the excess only matters where some sample is outside
            out.append(LimitExcursion(0, -np.inf, float(t[0]), float(qj[0])))
            continue
        excess = np.maximum(lo - qj, qj - hi)
        k = int(np.argmax(excess))
        out.append(LimitExcursion(outside, float(excess[k]), float(t[k]), float(qj[k])))
    return tuple(out)


def base_summary(
    system: RobotSystem,
    params: ParameterSet,
    stats: TimelineStats,
    norm: Normalisation,
    nominal: Nominal,
    *,
    total_weight: float,
    max_payload_held_kg: float,
    derived: tuple[str, ...],
    derivative_method: str | None,
    warnings: list[str],
) -> dict[str, Any]:
    """The summary keys every analysis has, in file order (``warnings``: the reader's, the
    floor's, then the parameter set's, normalisation's and joint limits' are added here);
    total_weight N of arm and lower bodies."""
    return {
        "verdict": "unstable" if stats.intervals else "stable",
        "unstable_at_start": stats.unstable_first,
        "min_alpha_hat": stats.min_alpha_hat,
        "t_min_alpha_hat": stats.t_min_alpha_hat,
        "critical_edge_at_min": stats.edge_at_min,
        "min_margin_mm": stats.min_margin_mm,  # of the alpha-critical edge
        "t_min_margin_mm": stats.t_min_margin_mm,
        "unstable_intervals": [dict(i) for i in stats.intervals],
        "samples": stats.samples,
        "duration_s": stats.t_last - stats.t_first,
        "alpha_nom": norm.alpha_nom,
        "nominal": nominal,
        "nominal_used": norm.used,
        "nominal_note": norm.note,
        "total_mass_kg": total_weight / system.gravity,  # arm + lower bodies, without payload
        "max_payload_held_kg": max_payload_held_kg,
        "carried_mass_kg": total_weight / system.gravity + max_payload_held_kg,
        "min_nearest_edge_margin_mm": stats.nearest_mm,
        "nearest_edge_at_min_margin": stats.nearest_edge,
        "t_min_nearest_edge_margin_mm": stats.t_nearest,
        "system": system.name,
        "wrench_frame": system.wrench_frame,
        "parameters": params.name,
        "parameters_label": params.label,
        "derived": list(derived),
        "derivative_method": derivative_method,
        "assumptions": list(system.assumptions),
        "warnings": [
            *warnings,
            *params.warnings,
            *([norm.note] if norm.note else []),
            *stats.limit_warnings(system),
        ],
    }


def msz1_assumption(msz1: dict[str, Any]) -> str:
    """The assumption sentence of an assumed msz1 (:func:`core.stability.edge_terms.msz1_sensitivity`)."""
    return (
        f"msz1 = {msz1['value_kg_m']:.4g} kg m from the {msz1['source']} (a fixed-base wrench "
        f"cannot identify it); min alpha_hat {msz1['min_alpha_hat_minus']:.4g} / "
        f"{msz1['min_alpha_hat_plus']:.4g} at -/+{MSZ1_VARIATION:.0%} of it"
    )
