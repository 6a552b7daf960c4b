"""MHS, Force-Angle and ZMP side by side on one timeline: first warnings, minima and how often
their critical edges agree.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tipover.core.analysis import AnalysisResult
from tipover.core.stability.criteria import CriteriaTimeline


def _first_warning(
    t: np.ndarray, value: np.ndarray, edge: np.ndarray, warn_fraction: float
) -> dict[str, Any]:
    """First sample where ``value < warn_fraction * value[0]`` (or NaN), and the minimum."""
    threshold = warn_fraction * value[0] if warn_fraction else 0.0
    bad = ~(value >= threshold)
    k = int(np.argmax(bad)) if bad.any() else None
    j = int(np.nanargmin(value))
    return {
        "first_warning_t": None if k is None else float(t[k]),
        "edge_at_first_warning": None if k is None else int(edge[k]),
        "min": float(value[j]),
        "t_min": float(t[j]),
        "edge_at_min": int(edge[j]),
    }


def compare_criteria(
    result: AnalysisResult, crit: CriteriaTimeline, warn_fraction: float = 0.0
) -> dict[str, Any]:
    """Comparison table of MHS, Force-Angle and ZMP on one timeline.

    A criterion warns at the first sample where it falls below ``warn_fraction`` times its
    value at the first sample (default 0: where it predicts tip-over).  Rows per criterion:
    first warning time and edge, minimum, its time and edge (1-based), and how often its
    critical edge agrees with MHS's.
    """
    t = result.t
    rows = {
        "mhs": _first_warning(t, result.alpha_hat, result.critical_edge, warn_fraction)
        | {"unit": "alpha_hat"},
        "force_angle": _first_warning(t, crit.fa_beta, crit.fa_edge, warn_fraction) | {"unit": "rad N m"},
        "zmp": _first_warning(t, crit.zmp_margin * 1e3, crit.zmp_edge, warn_fraction) | {"unit": "mm"},
    }
    mhs_edge = rows["mhs"]["edge_at_first_warning"]
    for name, edges in (("force_angle", crit.fa_edge), ("zmp", crit.zmp_edge)):
        rows[name]["same_edge_as_mhs_fraction"] = float(np.mean(edges == result.critical_edge))
        first = rows[name]["edge_at_first_warning"]
        rows[name]["agrees_with_mhs_at_first_warning"] = (
            None if first is None or mhs_edge is None else (first == mhs_edge)
        )
    return {"warn_fraction": warn_fraction, "criteria": rows}
