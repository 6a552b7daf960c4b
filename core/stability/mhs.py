"""Moment-Height Stability (thesis ch. 5, corrected formula of SPEC §4) on a timeline.

Per sample and support-polygon edge i (point p_i -> p_{i+1}, unit direction a_i, in S_b)::

    M_v_i = sum_k (p_k - p_i) x m_k (g_b - a_k)  +  (0 - p_i) x f_b  +  mu_b
    M_i   = M_v_i . a_i                         (N m, > 0 stabilising)
    alpha_i = I_i^(+1 if M_i > 0 else -1) * M_i
    alpha = min_i alpha_i,  critical edge = argmin,  alpha_hat = alpha / alpha_nom

where ``[f_b; mu_b] = X_b_0 (-f_base_0)`` is the arm's load on the platform (thesis 3.38) and
k runs over the lower bodies; g_b is gravity in S_b ((0, 0, -g) on a level floor, per sample on
a slope: :mod:`core.mechanics.gravity`).  Because M_i is affine in the base wrench, it is evaluated as
``M = c + f_base_0 @ H.T`` with ``H[i] = -[p_i x a_i, a_i] X_b_0`` (the edge's Plücker line
pulled back to S_0): one small matrix product for any number of samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tipover.core.frames import wrench_transform
from tipover.core.mechanics.dynamics import EdgeOutputs, EdgeRows, edge_outputs, wrench_mhs
from tipover.core.mechanics.kinematics import BaseMotion
from tipover.core.model.system import RobotSystem


@dataclass(frozen=True)
class EdgeMap:
    """Affine map from base wrench to edge moments for one system.

    H : (m, 6) N m per (N, N m) of f_base_0 (S_0)
    c : (m,) N m   lower bodies' weight moments about each edge (standing platform)
    inertia : (m,) kg m^2
    total_weight : N   (arm + lower bodies) x g, to turn moments into distances
    """

    H: np.ndarray
    c: np.ndarray
    inertia: np.ndarray
    total_weight: float


def edge_map(system: RobotSystem, arm_mass: float) -> EdgeMap:
    """Precompute the edge geometry of ``system`` for an arm of ``arm_mass`` kg."""
    p = system.polygon_b
    a = system.edge_unit_b
    L = np.hstack([np.cross(p, a), a])  # (m, 6) Plücker rows: M_i = L_i . [f_b; mu_b]
    H = -L @ wrench_transform(system.R_b_0, system.p_b_0)
    c = lower_body_moments(system, None)[0]
    weight = (arm_mass + system.lower_mass) * system.gravity
    return EdgeMap(H, c, np.asarray(system.edge_inertia, dtype=float), weight)


def lower_body_moments(
    system: RobotSystem, a_bodies_b: np.ndarray | None, g_b: np.ndarray | None = None
) -> np.ndarray:
    """Moments of the lower bodies' weight and inertial forces about each edge.

    a_bodies_b : (N, k, 3) m/s^2 accelerations of the lower bodies' COMs in S_b, or None for
    a standing platform; g_b : gravity in S_b, rows (1, 3) or (N, 3) m/s^2, None: level.
    Returns (N, m) N m ((1, m) when both are None or one row).
    """
    p, a = system.polygon_b, system.edge_unit_b
    m_k, r_k = system.body_mass, system.body_com_b
    if len(m_k) == 0:
        return np.zeros((1 if g_b is None else len(g_b), len(p)))
    acc = np.zeros((1, len(m_k), 3)) if a_bodies_b is None else np.asarray(a_bodies_b, dtype=float)
    g = system.g_b[None, None, :] if g_b is None else np.asarray(g_b, dtype=float)[:, None, :]
    force = m_k[None, :, None] * (g - acc)  # (N, k, 3)
    # sum_k ((r_k - p_i) x F_k) . a_i = (sum_k r_k x F_k) . a_i + (sum_k F_k) . (p_i x a_i)
    moment_origin = np.cross(r_k[None], force).sum(axis=1)  # (N, 3)
    f_sum = force.sum(axis=1)  # (N, 3)
    return moment_origin @ a.T + f_sum @ np.cross(p, a).T


def edge_moments(em: EdgeMap, f_base_0: np.ndarray, lower: np.ndarray | None = None) -> np.ndarray:
    """Edge moments M (N, m), N m, from the base wrench (N, 6) in S_0.

    lower : (N, m) lower-body moments (moving platform); default the standing ones in ``em``.
    """
    c = em.c if lower is None else lower
    return f_base_0 @ em.H.T + c


def mhs(M: np.ndarray, inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-edge and overall MHS measure.

    Returns ``alpha_i`` (N, m), ``alpha`` (N,), ``critical`` (N,) 0-based edge index.
    """
    alpha_i = np.where(M > 0, M * inertia, M / inertia)
    critical = np.argmin(alpha_i, axis=1)
    alpha = np.take_along_axis(alpha_i, critical[:, None], axis=1)[:, 0]
    return alpha_i, alpha, critical


@dataclass(frozen=True, eq=False)
class MHSTimeline:
    """M (N, m) N m, alpha_i (N, m), alpha (N,), critical (N,) 0-based edge, margin_mm (N,)."""

    M: np.ndarray
    alpha_i: np.ndarray
    alpha: np.ndarray
    critical: np.ndarray
    margin_mm: np.ndarray


def edge_rows(em: EdgeMap, lower: np.ndarray | None = None) -> EdgeRows:
    """The compiled kernel's edge rows for ``em``: lower (N, m) lower-body moments or None (the
    standing ones in ``em``)."""
    c = np.atleast_2d(em.c if lower is None else lower)
    return EdgeRows(em.H, c, em.inertia, 1000.0 / em.total_weight)


def _timeline(out: EdgeOutputs) -> MHSTimeline:
    return MHSTimeline(out.M, out.alpha_i, out.alpha, out.critical, out.margin_mm)


def mhs_timeline(em: EdgeMap, f_base_0: np.ndarray, lower: np.ndarray | None = None) -> MHSTimeline:
    """Edge moments and MHS in one compiled pass: the same numbers as :func:`edge_moments`
    followed by :func:`mhs`, plus the margin of the critical edge in mm (M / total weight)
    (:func:`core.mechanics.dynamics.edge_outputs`).

    f_base_0 : (N, 6) base wrench in S_0; lower : (N, m) lower-body moments or None.
    """
    N, m = np.shape(f_base_0)[0], em.H.shape[0]
    if lower is not None and np.shape(np.atleast_2d(lower)) not in ((1, m), (N, m)):
        raise ValueError(f"expected `lower` of shape ({N}, {m}), got {np.shape(lower)}")
    return _timeline(edge_outputs(f_base_0, edge_rows(em, lower)))


def arm_timeline(
    system: RobotSystem,
    p_std: np.ndarray,
    em: EdgeMap,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    base: BaseMotion | None = None,
    lower: np.ndarray | None = None,
    *,
    g_b: np.ndarray | None = None,
) -> tuple[np.ndarray, MHSTimeline]:
    """The arm's base wrench f_base_0 (N, 6) (N, N m, S_0) and its MHS timeline, without payloads,
    in one pass of the compiled kernel (:func:`core.mechanics.dynamics.wrench_mhs`; arguments as
    :func:`core.mechanics.dynamics.base_wrench` and :func:`mhs_timeline`)."""
    N, m = np.shape(q)[0], em.H.shape[0]
    if lower is not None and np.shape(np.atleast_2d(lower)) not in ((1, m), (N, m)):
        raise ValueError(f"expected `lower` of shape ({N}, {m}), got {np.shape(lower)}")
    f, out = wrench_mhs(system, p_std, q, qd, qdd, base, g_b=g_b, edges=edge_rows(em, lower))
    assert out is not None
    return f, _timeline(out)


def unstable_intervals(t: np.ndarray, alpha: np.ndarray, critical: np.ndarray) -> list[dict[str, object]]:
    """Runs of samples with alpha < 0: first and last unstable sample time (s) and the
    critical edges (1-based) in the order they occur."""
    bad = alpha < 0
    if not bad.any():
        return []
    edges = np.flatnonzero(np.diff(np.concatenate(([0], bad.view(np.int8), [0]))))
    out = []
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        seq = critical[start:stop] + 1
        change = np.concatenate(([True], seq[1:] != seq[:-1]))
        ordered = [int(e) for e in seq[change]]
        out.append({"t_start": float(t[start]), "t_end": float(t[stop - 1]), "edges": ordered})
    return out
