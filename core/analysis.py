"""The pipeline: trajectory -> base wrench -> MHS timeline -> summary.

``analyze(system, params, trajectory, options)`` is what the CLI, the service's worker and
the tests call.  Pure computation: no files, no database.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from core.dynamics import base_wrench
from core.errors import InputError
from core.parameters import ParameterSet
from core.stability import EdgeMap, edge_map, mhs_timeline, unstable_intervals
from core.system import RobotSystem
from core.trajectory import Trajectory

Nominal = Literal["first", "max"] | float


@dataclass(frozen=True)
class AnalysisOptions:
    """nominal : ``"first"`` (alpha of the first sample, the thesis's §5.4 choice), ``"max"``
    (the most stable sample, §5.5) or a positive value for alpha_nom."""

    nominal: Nominal = "first"


@dataclass(frozen=True, eq=False)
class AnalysisResult:
    """Timeline arrays (N samples, m edges) and the summary.

    f_base_0 : (N, 6) N, N m   base wrench in S_0 (thesis 3.37)
    M : (N, m) N m             edge moments (> 0 stabilising)
    alpha_i : (N, m)           per-edge MHS, alpha : (N,), alpha_hat : (N,)
    critical_edge : (N,) int   1-based edge of the minimum
    margin_mm : (N,) mm        M of the critical edge over the total weight
    """

    t: np.ndarray
    f_base_0: np.ndarray
    M: np.ndarray
    alpha_i: np.ndarray
    alpha: np.ndarray
    alpha_hat: np.ndarray
    critical_edge: np.ndarray
    margin_mm: np.ndarray
    alpha_nom: float
    summary: dict[str, Any] = field(default_factory=dict)

    def columns(self) -> dict[str, np.ndarray]:
        """Timeline columns in file order: t, fx..mz, M_1.., alpha_1.., alpha, alpha_hat,
        critical_edge, margin_mm."""
        cols: dict[str, np.ndarray] = {"t": self.t}
        cols |= {k: self.f_base_0[:, j] for j, k in enumerate(("fx", "fy", "fz", "mx", "my", "mz"))}
        cols |= {f"M_{i + 1}": self.M[:, i] for i in range(self.M.shape[1])}
        cols |= {f"alpha_{i + 1}": self.alpha_i[:, i] for i in range(self.M.shape[1])}
        cols |= {
            "alpha": self.alpha,
            "alpha_hat": self.alpha_hat,
            "critical_edge": self.critical_edge,
            "margin_mm": self.margin_mm,
        }
        return cols


def warm_up(system: RobotSystem) -> None:
    """Load (or compile) the compiled kernels on a tiny input.

    Loading them from numba's cache costs ~0.5-1 s of mostly Python work; the CLI runs this
    in a thread while pyarrow parses the trajectory file (which releases the GIL).
    """
    z = np.zeros((1, system.n_joints))
    f = base_wrench(system, np.zeros((system.n_joints, 10)), z, z, z)
    mhs_timeline(EdgeMap(np.zeros((1, 6)), np.zeros(1), np.ones(1), 1.0), f)


def nominal_alpha(alpha: np.ndarray, nominal: Nominal) -> float:
    """alpha_nom for the normalisation alpha_hat = alpha / alpha_nom (must be > 0)."""
    if nominal == "first":
        value, what = float(alpha[0]), "alpha at the first sample"
    elif nominal == "max":
        value, what = float(alpha.max()), "the largest alpha of the trajectory"
    else:
        value, what = float(nominal), "the given nominal value"
    if not (np.isfinite(value) and value > 0):
        raise InputError(
            f"cannot normalise: {what} is {value:.6g} (must be > 0)",
            field="nominal",
            hint="the start pose already tips; use --nominal max or a positive value",
        )
    return value


def edge_moments_split(
    system: RobotSystem, params: ParameterSet, traj: Trajectory
) -> tuple[np.ndarray, np.ndarray]:
    """Static and dynamic parts of the edge moments, (N, m) each, N m (SPEC §2 time scaling).

    Played ``s`` times slower (qd/s, qdd/s^2), the same path gives ``M(s) = S + D / s^2``:
    ``S`` from gravity alone at the poses q, ``D`` from the motion without gravity.
    """
    em = edge_map(system, params.arm_mass)
    zero = np.zeros_like(traj.q)
    S = base_wrench(system, params.p_std, traj.q, zero, zero) @ em.H.T + em.c
    D = base_wrench(system, params.p_std, traj.q, traj.qd, traj.qdd, gravity=False) @ em.H.T
    return S, D


def analyze(
    system: RobotSystem,
    params: ParameterSet,
    traj: Trajectory,
    options: AnalysisOptions | None = None,
) -> AnalysisResult:
    """Base wrench and MHS timeline of a standing platform for one trajectory."""
    options = options or AnalysisOptions()
    if traj.n_joints != system.n_joints:
        raise InputError(
            f"trajectory has {traj.n_joints} joints, system {system.name!r} has {system.n_joints}",
            source=traj.source,
        )
    f = base_wrench(system, params.p_std, traj.q, traj.qd, traj.qdd)
    em = edge_map(system, params.arm_mass)
    tl = mhs_timeline(em, f)
    M, alpha_i, alpha, crit, margin_mm = tl.M, tl.alpha_i, tl.alpha, tl.critical, tl.margin_mm
    a_nom = nominal_alpha(alpha, options.nominal)
    alpha_hat = alpha / a_nom
    k = int(np.argmin(alpha_hat))
    intervals = unstable_intervals(traj.t, alpha, crit)
    summary: dict[str, Any] = {
        "verdict": "unstable" if intervals else "stable",
        "min_alpha_hat": float(alpha_hat[k]),
        "t_min_alpha_hat": float(traj.t[k]),
        "critical_edge_at_min": int(crit[k] + 1),
        "min_margin_mm": float(margin_mm.min()),
        "t_min_margin_mm": float(traj.t[int(np.argmin(margin_mm))]),
        "unstable_intervals": intervals,
        "samples": int(traj.n_samples),
        "duration_s": float(traj.t[-1] - traj.t[0]),
        "alpha_nom": a_nom,
        "nominal": options.nominal,
        "total_mass_kg": em.total_weight / system.gravity,
        "system": system.name,
        "parameters": params.name,
        "parameters_label": params.label,
        "derived": list(traj.derived),
        "derivative_method": traj.derivative_method,
        "assumptions": list(system.assumptions),
        "warnings": list(params.warnings),
    }
    return AnalysisResult(
        t=traj.t,
        f_base_0=f,
        M=M,
        alpha_i=alpha_i,
        alpha=alpha,
        alpha_hat=alpha_hat,
        critical_edge=crit + 1,
        margin_mm=margin_mm,
        alpha_nom=a_nom,
        summary=summary,
    )
