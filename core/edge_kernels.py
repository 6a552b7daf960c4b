"""The compiled functions over the support polygon's edges: MHS, its band, Force-Angle and ZMP.

Self-contained like :mod:`core.kernels` (numba's cache keys a kernel on its own file): it imports
nothing but numpy, numba and math, and walks no joints: the centre of mass and the base wrench
come in from :mod:`core.kernels`.  Python wrappers: :func:`mhs_kernel` under
``core.stability.mhs.mhs_timeline``, :func:`band_kernel` under ``core.stability.uncertainty.propagate``,
:func:`criteria_kernel` under ``core.stability.criteria.criteria_timeline``.  3-vectors are tuples.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(inline="always", cache=True)
def _vec(x, k):  # pragma: no cover
    return x[k, 0], x[k, 1], x[k, 2]


@numba.njit(inline="always", cache=True)
def _add(a, b):  # pragma: no cover
    return a[0] + b[0], a[1] + b[1], a[2] + b[2]


@numba.njit(inline="always", cache=True)
def _sub(a, b):  # pragma: no cover
    return a[0] - b[0], a[1] - b[1], a[2] - b[2]


@numba.njit(inline="always", cache=True)
def _scale(s, a):  # pragma: no cover
    return s * a[0], s * a[1], s * a[2]


@numba.njit(inline="always", cache=True)
def _div(a, s):  # pragma: no cover
    return a[0] / s, a[1] / s, a[2] / s


@numba.njit(inline="always", cache=True)
def _dot(a, b):  # pragma: no cover
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@numba.njit(inline="always", cache=True)
def _norm(a):  # pragma: no cover
    return math.sqrt(_dot(a, a))


@numba.njit(inline="always", cache=True)
def _cross(a, b):  # pragma: no cover
    return a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]


# --- MHS and the band on it ------------------------------------------------------------------------
@numba.njit(inline="always", cache=True)
def _alpha(M, inertia):  # pragma: no cover
    """MHS of one edge: ``I^(+1 if M > 0 else -1) M``."""
    return M * inertia if M > 0 else M / inertia


@numba.njit(parallel=True, cache=True, nogil=True)
def band_kernel(M, sigma, inertia, alpha_nom, z, lo, hi, p_tip, worst):  # pragma: no cover
    """M, sigma (N, m) N m; inertia (m,); outputs lo, hi (N,) alpha_hat of M -+ z sigma,
    p_tip (N,) largest Phi(-M_i / sigma_i), worst (N,) its 0-based edge."""
    N, m = M.shape
    for k in numba.prange(N):
        a_lo, a_hi, ratio, arg = np.inf, np.inf, np.inf, 0
        for i in range(m):
            x, s = M[k, i], sigma[k, i]
            a_lo = min(a_lo, _alpha(x - z * s, inertia[i]))
            a_hi = min(a_hi, _alpha(x + z * s, inertia[i]))
            # Phi(-x/s) is largest where x/s is smallest; s = 0: certain (inf or -inf)
            rr = x / s if s > 0 else (np.inf if x >= 0 else -np.inf)
            if rr < ratio:
                ratio, arg = rr, i
        lo[k], hi[k] = a_lo / alpha_nom, a_hi / alpha_nom
        p_tip[k] = 0.5 * math.erfc(ratio / math.sqrt(2.0))
        worst[k] = arg


# --- Force-Angle and ZMP -----------------------------------------------------------------------
@numba.njit(inline="always", cache=True)
def _wrench_rows(X, f, k, top):  # pragma: no cover
    """Rows top, top + 1, top + 2 of X f_k: X (6, 6), f (N, 6)."""
    x = y = z = 0.0
    for c in range(6):
        x, y, z = x + X[top, c] * f[k, c], y + X[top + 1, c] * f[k, c], z + X[top + 2, c] * f[k, c]
    return x, y, z


@numba.njit(inline="always", cache=True)
def _force_angle(F, f_norm, n_r, pc, p_next, a):  # pragma: no cover
    """Force-Angle theta (rad) and beta (rad N m) of the tip-over axis a (unit, edge toward
    the point p_next) for the net force F (N, norm f_norm) and moment n_r (N m) about the
    COM pc (m)."""
    u = _sub(p_next, pc)
    l_i = _sub(u, _scale(_dot(a, u), a))
    ln = _norm(l_i)
    h = _div(l_i, ln)
    f_s = _sub(F, _scale(_dot(a, F), a))
    f_s = _add(f_s, _div(_scale(_dot(a, n_r), _cross(h, a)), ln))  # + l^ x (a a^T n_r) / |l|
    f_s = _div(f_s, _norm(f_s))
    cos = min(max(_dot(f_s, h), -1.0), 1.0)
    th = math.acos(cos) if _dot(_cross(h, f_s), a) < 0 else -math.acos(cos)
    return th, th * _norm(_sub(_scale(_dot(l_i, f_s), f_s), l_i)) * f_norm


@numba.njit(parallel=True, cache=True, nogil=True)
def criteria_kernel(
    com, f, X, F_low, N_low, poly, a, zmp, dist, theta, beta, zmp_edge, zmp_margin, fa_edge, fa_beta
):  # pragma: no cover
    """Shapes: com (N, 3) m the centre of mass in S_b (:func:`core.kernels.com_kernel`); f (N, 6)
    base wrench in S_0; X (6, 6) wrench transform S_0 -> S_b; F_low, N_low (L, 3) lower bodies'
    sum m_k (g - a_k) and sum p_k x m_k (g - a_k) in S_b, L = 1 or N; poly (m, 3), a (m, 3)
    polygon points and edge units in S_b.  Outputs as in
    :class:`core.stability.criteria.CriteriaTimeline` (0-based edges)."""
    N = com.shape[0]
    m = poly.shape[0]
    ls = 1 if F_low.shape[0] > 1 else 0
    zp = poly[0, 2]
    for k in numba.prange(N):
        pc = _vec(com, k)
        # net non-support wrench about the S_b origin: -X f plus the lower bodies
        F = _sub(_vec(F_low, k * ls), _wrench_rows(X, f, k, 0))
        N_O = _sub(_vec(N_low, k * ls), _wrench_rows(X, f, k, 3))
        # ZMP on the support plane and its signed distance to each edge line (> 0 inside)
        if F[2] < 0:
            zx, zy = (zp * F[0] - N_O[1]) / F[2], (N_O[0] + zp * F[1]) / F[2]
        else:
            zx, zy = np.nan, np.nan
        zmp[k, 0], zmp[k, 1] = zx, zy
        best, arg = np.inf, 0
        for i in range(m):
            di = a[i, 1] * (zx - poly[i, 0]) - a[i, 0] * (zy - poly[i, 1])
            dist[k, i] = di
            if di < best:
                best, arg = di, i
        zmp_edge[k] = arg
        zmp_margin[k] = dist[k, arg]
        # Force-Angle per tip-over axis
        f_norm, n_r = _norm(F), _sub(N_O, _cross(pc, F))
        best, arg = np.inf, 0
        for i in range(m):
            th, b = _force_angle(F, f_norm, n_r, pc, _vec(poly, i + 1 if i + 1 < m else 0), _vec(a, i))
            theta[k, i], beta[k, i] = th, b
            if b < best:
                best, arg = b, i
        fa_edge[k] = arg
        fa_beta[k] = beta[k, arg]
