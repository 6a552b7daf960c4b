"""Force-Angle and ZMP timelines in one compiled pass over the samples.

The same quantities as the numpy reference functions of :mod:`core.stability.criteria`
(:func:`~core.stability.criteria.system_com_b`, :func:`~core.stability.criteria.net_wrench_b`,
:func:`~core.stability.criteria.zmp_b`, :func:`~core.stability.criteria.edge_distances_b`,
:func:`~core.stability.criteria.force_angle`), held equal by the tests: per sample the arm's forward
kinematics for the system COM (links, held payloads, lower bodies), the net non-support
wrench about the S_b origin, the ZMP and its distance to each edge, and the Force-Angle
measure per edge, with the critical edge of each criterion.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from tipover.core.mechanics.dynamics import sincos


@numba.njit(inline="always", cache=True)
def _row(X, j, f, k):  # pragma: no cover
    """(X f_k)_j."""
    v = 0.0
    for c in range(6):
        v += X[j, c] * f[k, c]
    return v


@numba.njit(parallel=True, cache=True, nogil=True)
def criteria_kernel(
    q, ca, sa, d, th0, r, ms, mass, R_n_e, p_n_e, pay_first_e, pay_mass, f, X, F_low, N_low,
    low_first_b, low_mass, R_b_0, p_b_0, poly, a, com, zmp, dist, theta, beta, zmp_edge, zmp_margin,
    fa_edge, fa_beta,
):  # fmt: skip  # pragma: no cover
    """Shapes: q (N, n) rad; ms (n, 3) kg m, mass (n,) kg per link; R_n_e (3, 3), p_n_e (3,) m
    flange in S_n; pay_first_e (P, 3) kg m = sum of held m_p c_p in S_e, pay_mass (P,) kg,
    P = 1 or N; f (N, 6) base wrench in S_0; X (6, 6) wrench transform S_0 -> S_b; F_low,
    N_low (L, 3) lower bodies' sum m_k (g - a_k) and sum p_k x m_k (g - a_k) in S_b, L = 1
    or N; low_first_b (3,) kg m, low_mass kg; poly (m, 3), a (m, 3) polygon points and edge
    units in S_b.  Outputs as in :class:`core.stability.criteria.CriteriaTimeline` (0-based edges)."""
    N, n = q.shape
    m = poly.shape[0]
    ps = 1 if pay_mass.shape[0] > 1 else 0
    ls = 1 if F_low.shape[0] > 1 else 0
    zp = poly[0, 2]
    for k in numba.prange(N):
        # arm first moment of mass in S_0
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
        ox, oy, oz = 0.0, 0.0, 0.0
        sx, sy, sz = 0.0, 0.0, 0.0
        for i in range(n):
            st, ct = sincos(q[k, i] + th0[i])
            c_a, s_a = ca[i], sa[i]
            px, py, pz = d[i], -s_a * r[i], c_a * r[i]
            ox += r00 * px + r01 * py + r02 * pz
            oy += r10 * px + r11 * py + r12 * pz
            oz += r20 * px + r21 * py + r22 * pz
            a10, a11, a12 = c_a * st, c_a * ct, -s_a
            a20, a21, a22 = s_a * st, s_a * ct, c_a
            n00 = r00 * ct + r01 * a10 + r02 * a20
            n01 = -r00 * st + r01 * a11 + r02 * a21
            n02 = r01 * a12 + r02 * a22
            n10 = r10 * ct + r11 * a10 + r12 * a20
            n11 = -r10 * st + r11 * a11 + r12 * a21
            n12 = r11 * a12 + r12 * a22
            n20 = r20 * ct + r21 * a10 + r22 * a20
            n21 = -r20 * st + r21 * a11 + r22 * a21
            n22 = r21 * a12 + r22 * a22
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = n00, n01, n02, n10, n11, n12, n20, n21, n22
            mx, my, mz = ms[i, 0], ms[i, 1], ms[i, 2]
            sx += r00 * mx + r01 * my + r02 * mz + mass[i] * ox
            sy += r10 * mx + r11 * my + r12 * mz + mass[i] * oy
            sz += r20 * mx + r21 * my + r22 * mz + mass[i] * oz
        # held payloads: sum m_p (R_0_e c_p + o_0_e), R_0_e = R_0_n R_n_e, o_0_e = o_0_n + R_0_n p_n_e
        mp = pay_mass[k * ps]
        cx = R_n_e[0, 0] * pay_first_e[k * ps, 0] + R_n_e[0, 1] * pay_first_e[k * ps, 1]
        cx += R_n_e[0, 2] * pay_first_e[k * ps, 2] + mp * p_n_e[0]
        cy = R_n_e[1, 0] * pay_first_e[k * ps, 0] + R_n_e[1, 1] * pay_first_e[k * ps, 1]
        cy += R_n_e[1, 2] * pay_first_e[k * ps, 2] + mp * p_n_e[1]
        cz = R_n_e[2, 0] * pay_first_e[k * ps, 0] + R_n_e[2, 1] * pay_first_e[k * ps, 1]
        cz += R_n_e[2, 2] * pay_first_e[k * ps, 2] + mp * p_n_e[2]
        sx += r00 * cx + r01 * cy + r02 * cz + mp * ox
        sy += r10 * cx + r11 * cy + r12 * cz + mp * oy
        sz += r20 * cx + r21 * cy + r22 * cz + mp * oz
        m_arm = mp
        for i in range(n):
            m_arm += mass[i]
        total = m_arm + low_mass
        for j in range(3):
            com[k, j] = (
                R_b_0[j, 0] * sx + R_b_0[j, 1] * sy + R_b_0[j, 2] * sz + m_arm * p_b_0[j] + low_first_b[j]
            ) / total
        pcx, pcy, pcz = com[k, 0], com[k, 1], com[k, 2]
        # net non-support wrench about the S_b origin: -X f plus the lower bodies
        Fx = F_low[k * ls, 0] - _row(X, 0, f, k)
        Fy = F_low[k * ls, 1] - _row(X, 1, f, k)
        Fz = F_low[k * ls, 2] - _row(X, 2, f, k)
        Nx = N_low[k * ls, 0] - _row(X, 3, f, k)
        Ny = N_low[k * ls, 1] - _row(X, 4, f, k)
        Nz = N_low[k * ls, 2] - _row(X, 5, f, k)
        # ZMP on the support plane and its signed distance to each edge line (> 0 inside)
        if Fz < 0:
            zx, zy = (zp * Fx - Ny) / Fz, (Nx + zp * Fy) / Fz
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
        fnorm = math.sqrt(Fx * Fx + Fy * Fy + Fz * Fz)
        nrx = Nx - (pcy * Fz - pcz * Fy)
        nry = Ny - (pcz * Fx - pcx * Fz)
        nrz = Nz - (pcx * Fy - pcy * Fx)
        best, arg = np.inf, 0
        for i in range(m):
            ax, ay, az = a[i, 0], a[i, 1], a[i, 2]
            j = i + 1 if i + 1 < m else 0
            ux, uy, uz = poly[j, 0] - pcx, poly[j, 1] - pcy, poly[j, 2] - pcz
            t = ax * ux + ay * uy + az * uz
            lx, ly, lz = ux - t * ax, uy - t * ay, uz - t * az
            ln = math.sqrt(lx * lx + ly * ly + lz * lz)
            hx, hy, hz = lx / ln, ly / ln, lz / ln
            t = ax * Fx + ay * Fy + az * Fz
            gx, gy, gz = Fx - t * ax, Fy - t * ay, Fz - t * az
            t = ax * nrx + ay * nry + az * nrz  # n_i = t a
            gx += (hy * az - hz * ay) * t / ln
            gy += (hz * ax - hx * az) * t / ln
            gz += (hx * ay - hy * ax) * t / ln
            gn = math.sqrt(gx * gx + gy * gy + gz * gz)
            gx, gy, gz = gx / gn, gy / gn, gz / gn
            cos = min(max(gx * hx + gy * hy + gz * hz, -1.0), 1.0)
            side = (hy * gz - hz * gy) * ax + (hz * gx - hx * gz) * ay + (hx * gy - hy * gx) * az
            th = math.acos(cos) if side < 0 else -math.acos(cos)
            t = lx * gx + ly * gy + lz * gz
            ex, ey, ez = -lx + t * gx, -ly + t * gy, -lz + t * gz
            b = th * math.sqrt(ex * ex + ey * ey + ez * ez) * fnorm
            theta[k, i], beta[k, i] = th, b
            if b < best:
                best, arg = b, i
        fa_edge[k] = arg
        fa_beta[k] = beta[k, arg]
