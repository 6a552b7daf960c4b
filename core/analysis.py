"""The pipeline: trajectory -> base wrench -> MHS timeline -> summary.

``analyze(system, params, trajectory, options)`` is what the CLI, the service's worker and
the tests call.  Pure computation: no files, no database.

A standing platform without payloads takes the plain path (and gives exactly the columns and
summary keys it always did).  A trajectory with a platform path adds the base motion to the
Newton-Euler start and the lower bodies' inertial forces to the edge moments (SPEC §5), the
wheel torques (thesis 3.99-3.100) and the sensitivity to msz1 (SPEC §3); payloads add their
exact base wrench while held; a parameter set with spreads adds the uncertainty band
(:mod:`core.uncertainty`).  Extra timeline columns (:data:`PLATFORM_COLUMNS`, ``payload_kg``,
:data:`core.uncertainty.UNCERTAINTY_COLUMNS`) and summary keys (``platform``, ``msz1``,
``payloads``, ``uncertainty``) appear only then.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from core.dynamics import base_wrench
from core.errors import InputError
from core.kinematics import BaseMotion
from core.parameters import ParameterSet, payload_std
from core.payload import Payload, held_mass
from core.platform_motion import (
    PlatformMotion,
    base_motion,
    lower_body_accelerations,
    platform_motion,
    wheel_torques,
)
from core.stability import (
    EdgeMap,
    MHSTimeline,
    edge_map,
    lower_body_moments,
    mhs_timeline,
    unstable_intervals,
)
from core.system import RobotSystem
from core.trajectory import Trajectory
from core.uncertainty import propagate

Nominal = Literal["first", "max"] | float

PLATFORM_COLUMNS = ("x", "y", "phi", "v", "omega", "a_x", "a_y", "tau_l", "tau_r")
"""Timeline columns of a moving platform: pose of F in W (m, m, rad), speed of P (m/s), yaw
rate (rad/s), acceleration of F in S_b (m/s^2), drive torques (N m); plus
``wheel_torque_over`` (1 where |tau| exceeds ``drive.wheel_torque_limit``) when a limit is
configured."""
MSZ1_VARIATION = 0.5
"""Relative change of msz1 for the sensitivity in the summary (SPEC §3: it is assumed)."""


@dataclass(frozen=True)
class AnalysisOptions:
    """nominal : ``"first"`` (alpha of the first sample, the thesis's §5.4 choice), ``"max"``
    (the most stable sample, §5.5) or a positive value for alpha_nom.
    payloads : payloads held during the trajectory, in addition to the trajectory's own."""

    nominal: Nominal = "first"
    payloads: tuple[Payload, ...] = ()


@dataclass(frozen=True, eq=False)
class AnalysisResult:
    """Timeline arrays (N samples, m edges) and the summary.

    f_base_0 : (N, 6) N, N m   base wrench in S_0 (thesis 3.37)
    M : (N, m) N m             edge moments (> 0 stabilising)
    alpha_i : (N, m)           per-edge MHS, alpha : (N,), alpha_hat : (N,)
    critical_edge : (N,) int   1-based edge of the minimum
    margin_mm : (N,) mm        M of the critical edge over the total weight (with payload)
    extra : name -> (N,)       platform and payload columns (empty for a standing platform)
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
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    def columns(self) -> dict[str, np.ndarray]:
        """Timeline columns in file order: t, fx..mz, M_1.., alpha_1.., alpha, alpha_hat,
        critical_edge, margin_mm, then the ``extra`` ones (moving platform, payloads)."""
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
        return cols | self.extra


def warm_up(system: RobotSystem) -> None:
    """Load (or compile) the compiled kernels on a tiny input.

    Loading them from numba's cache costs ~0.5-1 s of mostly Python work; the CLI runs this
    in a thread while pyarrow parses the trajectory file (which releases the GIL).
    """
    z = np.zeros((1, system.n_joints))
    f = base_wrench(system, np.zeros((system.n_joints, 10)), z, z, z)
    mhs_timeline(EdgeMap(np.zeros((1, 6)), np.zeros(1), np.ones(1), 1.0), f)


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


def platform_terms(
    system: RobotSystem, traj: Trajectory
) -> tuple[PlatformMotion | None, BaseMotion | None, np.ndarray | None]:
    """The platform's motion, the base motion of S_0 and the lower bodies' edge moments
    (N, m), N m, of a trajectory with a platform path (SPEC §5); all None when it stands."""
    if traj.platform is None:
        return None, None, None
    pm = platform_motion(system, traj.t, traj.platform)
    return pm, base_motion(system, pm), lower_body_moments(system, lower_body_accelerations(system, pm))


def edge_moments_split(
    system: RobotSystem, params: ParameterSet, traj: Trajectory, payloads: Sequence[Payload] = ()
) -> tuple[np.ndarray, np.ndarray]:
    """Static and dynamic parts of the edge moments, (N, m) each, N m (SPEC §2 time scaling).

    Played ``s`` times slower (qd/s, qdd/s^2, the platform path and the payload times alike),
    the same path gives ``M(s) = S + D / s^2``: ``S`` from gravity alone at the poses q (arm,
    held payloads, lower bodies' weights), ``D`` from the motion without gravity (the arm's and
    the payloads' inertial wrench with the base motion, the lower bodies' inertial forces).
    payloads : held in addition to the trajectory's own.
    """
    em = edge_map(system, params.arm_mass)
    held = (*traj.payloads, *payloads)
    _, base, lower = platform_terms(system, traj)
    zero = np.zeros_like(traj.q)
    f_S = base_wrench(system, params.p_std, traj.q, zero, zero)
    f_D = base_wrench(system, params.p_std, traj.q, traj.qd, traj.qdd, base, gravity=False)
    if held:
        f_S = f_S + payload_wrench(system, held, traj.t, traj.q, zero, zero)
        f_D = f_D + payload_wrench(system, held, traj.t, traj.q, traj.qd, traj.qdd, base, gravity=False)
    S = f_S @ em.H.T + em.c
    D = f_D @ em.H.T + (0.0 if lower is None else lower - em.c)
    return S, D


def payload_wrench(
    system: RobotSystem,
    payloads: Sequence[Payload],
    t: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    base: BaseMotion | None = None,
    *,
    gravity: bool = True,
) -> np.ndarray:
    """Base wrench of the held payloads, (N, 6) N and N m in S_0 about its origin.

    Each payload is a rigid addition to the last link while held (SPEC §3, exact).
    t : (N,) s; q, qd, qdd : (N, n); base : motion of S_0, rows (1, 3) or (N, 3);
    gravity : False leaves gravity out (the inertial part alone).
    """
    f = np.zeros((len(t), 6))
    for p in payloads:
        idx = np.flatnonzero(p.held(t))
        if len(idx) == 0:
            continue
        P = np.zeros((system.n_joints, 10))
        inertia = None if p.inertia_e is None else np.array(p.inertia_e)
        P[-1] = payload_std(system, p.mass, np.array(p.com_e), inertia)
        sub = None
        if base is not None:
            sub = BaseMotion(*(x if len(x) == 1 else x[idx] for x in (base.omega_0, base.domega_0, base.a_0)))
        f[idx] += base_wrench(system, P, q[idx], qd[idx], qdd[idx], sub, gravity=gravity)
    return f


def msz1_sensitivity(
    system: RobotSystem,
    params: ParameterSet,
    traj: Trajectory,
    base: BaseMotion,
    f_base_0: np.ndarray,
    lower: np.ndarray,
    alpha_nom: float,
) -> dict[str, Any]:
    """min alpha_hat with msz1 (link 1, kg m) changed by -/+ ``MSZ1_VARIATION`` (SPEC §3).

    A fixed-base wrench cannot see msz1, a moving base can: unless the parameter set gives
    standard parameters, its value comes from the completion of the grouped set and is
    assumed.  The wrench is linear in msz1, so each variant costs one link-1 kernel pass.
    alpha_nom is kept, so the variants compare on the same scale.
    """
    value = float(params.p_std[0, 8])
    dP = np.zeros_like(params.p_std)
    dP[0, 8] = MSZ1_VARIATION * value
    df = base_wrench(system, dP, traj.q, traj.qd, traj.qdd, base)
    em = edge_map(system, params.arm_mass)
    source = "parameter set" if params.std_is_given else (params.completion or "minimum-norm completion")
    out: dict[str, Any] = {
        "value_kg_m": value,
        "source": source,
        "assumed": not params.std_is_given,
        "variation": MSZ1_VARIATION,
    }
    for sign, tag in ((-1.0, "minus"), (1.0, "plus")):
        tl = mhs_timeline(em, f_base_0 + sign * df, lower)
        out[f"min_alpha_hat_{tag}"] = float((tl.alpha / alpha_nom).min())
        out[f"verdict_{tag}"] = "unstable" if (tl.alpha < 0).any() else "stable"
    return out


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


def _runs(t: np.ndarray, mask: np.ndarray) -> list[dict[str, float]]:
    """First and last sample time (s) of each run of True samples."""
    edges = np.flatnonzero(np.diff(np.concatenate(([0], mask.view(np.int8), [0]))))
    return [
        {"t_start": float(t[a]), "t_end": float(t[b - 1])}
        for a, b in zip(edges[::2], edges[1::2], strict=True)
    ]


def _platform_outputs(
    system: RobotSystem, traj: Trajectory, pm: PlatformMotion, f_base_0: np.ndarray
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Timeline columns and summary entry of a moving platform."""
    tau = wheel_torques(system, pm, f_base_0)
    cols = dict(
        zip(
            PLATFORM_COLUMNS,
            (pm.x, pm.y, pm.phi, pm.speed, pm.omega, pm.a_b[:, 0], pm.a_b[:, 1], tau[:, 0], tau[:, 1]),
            strict=True,
        )
    )
    limit = system.drive.wheel_torque_limit
    over = None
    if limit is not None:
        mask = (np.abs(tau) > limit).any(axis=1)
        cols["wheel_torque_over"] = mask.astype(np.int8)
        over = _runs(traj.t, mask)
    k = int(np.argmax(np.abs(tau).max(axis=1)))
    assert traj.platform is not None
    summary = {
        "form": traj.platform.kind,
        "method": pm.method,
        "distance_m": float(np.sum(np.abs(np.diff(pm.x + 1j * pm.y)))),
        "max_speed_mps": float(np.abs(pm.speed).max()),
        "max_acceleration_mps2": float(np.linalg.norm(pm.a_b, axis=1).max()),
        "max_yaw_rate_radps": float(np.abs(pm.omega).max()),
        "max_lateral_slip_mps": float(np.abs(pm.slip).max()),
        "slip_tolerance_mps": system.drive.slip_tolerance,
        "max_wheel_torque_nm": float(np.abs(tau[k]).max()),
        "t_max_wheel_torque": float(traj.t[k]),
        "wheel_torque_limit_nm": limit,
        "wheel_torque_over_limit": over,
        "assumptions": system.drive.assumptions(),
    }
    return cols, summary


def analyze(
    system: RobotSystem,
    params: ParameterSet,
    traj: Trajectory,
    options: AnalysisOptions | None = None,
) -> AnalysisResult:
    """Base wrench and MHS timeline for one trajectory: standing or moving platform, with
    the payloads of the trajectory and of ``options``."""
    options = options or AnalysisOptions()
    if traj.n_joints != system.n_joints:
        raise InputError(
            f"trajectory has {traj.n_joints} joints, system {system.name!r} has {system.n_joints}",
            source=traj.source,
        )
    payloads = (*traj.payloads, *options.payloads)
    pm, base, lower = platform_terms(system, traj)
    f = base_wrench(system, params.p_std, traj.q, traj.qd, traj.qdd, base)
    if payloads:
        f = f + payload_wrench(system, payloads, traj.t, traj.q, traj.qd, traj.qdd, base)
    em = edge_map(system, params.arm_mass)
    tl: MHSTimeline = mhs_timeline(em, f, lower)
    M, alpha_i, alpha, crit, margin_mm = tl.M, tl.alpha_i, tl.alpha, tl.critical, tl.margin_mm
    m_held = held_mass(payloads, traj.t)
    if payloads:
        margin_mm = margin_mm * em.total_weight / (em.total_weight + m_held * system.gravity)
    nearest = nearest_edge_margin(M, em.total_weight + m_held * system.gravity, traj.t)
    norm = normalisation(alpha, options.nominal)
    a_nom = norm.alpha_nom
    alpha_hat = alpha / a_nom
    k = int(np.argmin(alpha_hat))
    intervals = unstable_intervals(traj.t, alpha, crit)
    summary: dict[str, Any] = {
        "verdict": "unstable" if intervals else "stable",
        "unstable_at_start": bool(alpha[0] < 0),
        "min_alpha_hat": float(alpha_hat[k]),
        "t_min_alpha_hat": float(traj.t[k]),
        "critical_edge_at_min": int(crit[k] + 1),
        "min_margin_mm": float(margin_mm.min()),  # of the alpha-critical edge
        "t_min_margin_mm": float(traj.t[int(np.argmin(margin_mm))]),
        "unstable_intervals": intervals,
        "samples": int(traj.n_samples),
        "duration_s": float(traj.t[-1] - traj.t[0]),
        "alpha_nom": a_nom,
        "nominal": options.nominal,
        "nominal_used": norm.used,
        "nominal_note": norm.note,
        "total_mass_kg": em.total_weight / system.gravity,  # arm + lower bodies, without payload
        "max_payload_held_kg": float(m_held.max()),
        "carried_mass_kg": em.total_weight / system.gravity + float(m_held.max()),
        **nearest,
        "system": system.name,
        "parameters": params.name,
        "parameters_label": params.label,
        "derived": list(traj.derived),
        "derivative_method": traj.derivative_method,
        "assumptions": list(system.assumptions),
        "warnings": [*params.warnings, *([norm.note] if norm.note else [])],
    }
    extra: dict[str, np.ndarray] = {}
    if pm is not None:
        assert base is not None and lower is not None
        extra, summary["platform"] = _platform_outputs(system, traj, pm, f)
        msz1 = msz1_sensitivity(system, params, traj, base, f, lower, a_nom)
        summary["msz1"] = msz1
        summary["assumptions"] += summary["platform"]["assumptions"]
        if msz1["assumed"]:
            summary["assumptions"].append(
                f"msz1 = {msz1['value_kg_m']:.4g} kg m from the {msz1['source']} (a fixed-base wrench "
                f"cannot identify it); min alpha_hat {msz1['min_alpha_hat_minus']:.4g} / "
                f"{msz1['min_alpha_hat_plus']:.4g} at -/+{MSZ1_VARIATION:.0%} of it"
            )
    if payloads:
        extra["payload_kg"] = m_held
        summary["payloads"] = [p.describe() | {"samples_held": int(p.held(traj.t).sum())} for p in payloads]
    if params.uncertainty is not None:
        unc = propagate(system, params, traj, M, alpha, a_nom, params.uncertainty, base)
        extra |= unc.columns()
        summary["uncertainty"] = unc.summary()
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
        extra=extra,
    )
