"""Variance of every edge moment, exactly, in one compiled pass over the samples.

The base wrench is linear in the standard parameters, ``f_base_0(t) = Y_std(t) p_std``
(:mod:`core.mechanics.dynamics`), and the edge moments are ``M(t) = H f_base_0(t) + c``
(:mod:`core.stability.mhs`), so a parameter covariance ``C_std`` (10 n x 10 n) gives::

    Var M_e(t) = a_e(t)^T C_std a_e(t),      a_e(t) = (H Y_std(t))_e   (10 n,)

Link i's ten entries of ``a_e`` depend only on link i's motion: with the edge's line
``[h_f; h_m]`` (row e of H, in S_0) pulled to S_i, ``l_f = R_0_i^T (h_f + h_m x o_0_i)`` and
``l_m = R_0_i^T h_m``, they are the coefficients of ``l_f . F_i + l_m . M_i`` in the link's
parameters (``F_i``, ``M_i`` its inertial force and moment about its origin, SPEC §2).

**Fixed base: grouped coordinates.**  There ``Y_std = Y_g G`` exactly (SPEC §3), so
``a_e = G^T a_g`` and ``Var M_e = a_g^T (G C_std G^T) a_g``; each grouped parameter j has a
standard column c_j that appears in no other (``G[:, c_j] = G[j, c_j] e_j``), so
``a_g[j] = a_e[c_j] / G[j, c_j]``: 41 coordinates for the Roberta instead of 60.  A moving
base breaks the grouping (msz1 and more matter, SPEC §3): there the standard coordinates are
used.  Coordinates without variance are dropped.

**Factor.**  The remaining covariance ``C`` (q x q) is factored by pivoted Cholesky,
``P^T C P = L L^T`` (L lower trapezoidal, q x r, r its rank), so that
``Var M_e = |L^T P^T a|^2``: about q r / 2 multiply-adds per edge and sample.

**Edges.**  The edge rows are lines of the support polygon's plane, so H (m x 6) has rank 3
for a horizontal polygon: with ``H = Lam B`` (B a basis of its row space, from the SVD) the
kernel projects on the rows of B only, ``z_u = L^T P^T a_u``, and
``Var M_e = Lam_e^T (Z Z^T) Lam_e``: half the work of the six edges.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from tipover.core.mechanics.dynamics import sincos
from tipover.core.mechanics.kinematics import BaseMotion
from tipover.core.model.system import RobotSystem
from tipover.core.parameters.grouping import Grouping

CHUNK = 1024
"""Samples per task of the parallel loop (each task allocates its small buffers once)."""
NEGLIGIBLE_VARIANCE = 1e-13
"""Coordinates whose variance is below this fraction of the largest are dropped (the round-off
of ``G G^+`` leaves ~1e-17 where a grouped spread has no effect)."""
ROW_SPACE_TOL = 1e-12
"""Singular values of H below this fraction of the largest are zero (rank of its row space)."""
PAIR = 2
"""Samples projected together: 2 x 3 rows share each load of K^T."""
BLOCK = 4
"""Columns of the factor per block, and the padding of the coordinates (fastest of 4, 8, 16)."""


@dataclass(frozen=True, eq=False)
class CovarianceFactor:
    """``Var M_e = |K^T a_sel|^2`` with ``a_sel[k] = a_e[columns[k]] * scale[k]``.

    columns : (q,) int, standard-parameter columns (link-major, ``STD_NAMES`` within);
    scale : (q,) factor per coordinate; K : (q, r) lower trapezoidal (``K[s, j] = 0`` for s < j).
    """

    columns: np.ndarray
    scale: np.ndarray
    K: np.ndarray

    def KT_padded(self) -> np.ndarray:
        """K^T (r, q') with q' = q rounded up to a multiple of BLOCK, zeros in the padding."""
        q, r = self.K.shape
        KT = np.zeros((r, -(-max(q, 1) // BLOCK) * BLOCK))
        KT[:, :q] = self.K.T
        return KT


def _unique_columns(G: np.ndarray) -> np.ndarray | None:
    """For each row j of G a column c_j non-zero in row j only, or None if some row has none."""
    nz = np.abs(G) > 0
    single = nz.sum(axis=0) == 1
    cols = []
    for j in range(G.shape[0]):
        own = np.flatnonzero(nz[j] & single)
        if len(own) == 0:
            return None
        cols.append(int(own[0]))
    return np.array(cols)


def covariance_factor(grouping: Grouping, C_std: np.ndarray, fixed_base: bool) -> CovarianceFactor:
    """Factor of the covariance ``C_std`` (10 n x 10 n, standard parameters, SI units squared)
    in grouped coordinates for a fixed base (when the grouping allows), else standard ones."""
    from scipy.linalg.lapack import dpstrf

    G = grouping.G
    cols = _unique_columns(G) if fixed_base else None
    if cols is None:
        columns, scale, C = np.arange(G.shape[1]), np.ones(G.shape[1]), C_std
    else:
        columns, scale, C = cols, 1.0 / G[np.arange(len(cols)), cols], G @ C_std @ G.T
    keep = np.diag(C) > NEGLIGIBLE_VARIANCE * max(float(np.diag(C).max(initial=0.0)), 0.0)
    columns, scale, C = columns[keep], scale[keep], C[np.ix_(keep, keep)]
    if len(columns) == 0:
        return CovarianceFactor(np.zeros(0, np.int64), np.zeros(0), np.zeros((0, 0)))
    L, piv, rank, info = dpstrf(0.5 * (C + C.T), lower=1)
    if info < 0:
        raise ValueError(f"pivoted Cholesky failed (LAPACK dpstrf info {info})")
    order = piv - 1  # LAPACK is 1-based
    K = np.ascontiguousarray(np.tril(L)[:, :rank])
    return CovarianceFactor(
        np.ascontiguousarray(columns[order], dtype=np.int64), np.ascontiguousarray(scale[order]), K
    )


@numba.njit(cache=True, nogil=True, fastmath=True)
def _project(KT, g, z):  # pragma: no cover
    """z_u = K^T g_u for six rows u at a time (one load of K^T for six), by blocks of BLOCK
    columns: K^T is zero left of its diagonal, so the columns of the block at s0 need only
    g[s0:], a loop of fixed length per block.  KT (r, q'), g (6 k, q'), z (6 k, r)."""
    rank, qp = KT.shape
    for eb in range(g.shape[0] // 6):
        e = 6 * eb
        for blk in range((rank + BLOCK - 1) // BLOCK):  # (stepped ranges defeat LLVM here)
            s0 = blk * BLOCK
            span = qp - s0
            for j in range(s0, min(s0 + BLOCK, rank)):
                d0 = d1 = d2 = d3 = d4 = d5 = 0.0
                for s in range(span):
                    kv = KT[j, s0 + s]
                    d0 += kv * g[e, s0 + s]
                    d1 += kv * g[e + 1, s0 + s]
                    d2 += kv * g[e + 2, s0 + s]
                    d3 += kv * g[e + 3, s0 + s]
                    d4 += kv * g[e + 4, s0 + s]
                    d5 += kv * g[e + 5, s0 + s]
                z[e, j], z[e + 1, j], z[e + 2, j] = d0, d1, d2
                z[e + 3, j], z[e + 4, j], z[e + 5, j] = d3, d4, d5


@numba.njit(parallel=True, cache=True, nogil=True, fastmath=True)
def _variance_kernel(
    q, qd, qdd, ca, sa, d, th0, r, w0, dw0, dv0, HT, Lam, columns, scale, KT, needed, out
):  # pragma: no cover
    N, n = q.shape
    n_used = 0  # links after the last needed one do not change the earlier links' motion
    for i in range(n):
        if needed[i]:
            n_used = i + 1
    m = HT.shape[1]
    rank, qp = KT.shape
    nq = columns.shape[0]
    mp = -(-(PAIR * m) // 6) * 6  # rows of g: PAIR samples' m rows, padded for _project
    stride = 1 if w0.shape[0] > 1 else 0
    for c in numba.prange((N + CHUNK - 1) // CHUNK):
        a = np.empty((10 * n, m))
        g = np.zeros((mp, qp))  # the padding (rows PAIR m.., coordinates q..) stays zero
        z = np.empty((mp, rank))
        gram = np.empty((m, m))
        stop = min(N, (c + 1) * CHUNK)
        for k in range(c * CHUNK, stop):
            b = k * stride
            wx, wy, wz = w0[b, 0], w0[b, 1], w0[b, 2]
            ax, ay, az = dw0[b, 0], dw0[b, 1], dw0[b, 2]
            vx, vy, vz = dv0[b, 0], dv0[b, 1], dv0[b, 2]
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
            ox, oy, oz = 0.0, 0.0, 0.0
            for i in range(n_used):
                # forward recursion, as in core.mechanics.dynamics._wrench_kernel
                st, ct = sincos(q[k, i] + th0[i])
                c_a, s_a = ca[i], sa[i]
                px, py, pz = d[i], -s_a * r[i], c_a * r[i]
                cx, cy, cz = wy * pz - wz * py, wz * px - wx * pz, wx * py - wy * px
                ux = vx + (ay * pz - az * py) + (wy * cz - wz * cy)
                uy = vy + (az * px - ax * pz) + (wz * cx - wx * cz)
                uz = vz + (ax * py - ay * px) + (wx * cy - wy * cx)
                vx = ct * ux + c_a * st * uy + s_a * st * uz
                vy = -st * ux + c_a * ct * uy + s_a * ct * uz
                vz = -s_a * uy + c_a * uz
                tx = ct * wx + c_a * st * wy + s_a * st * wz
                ty = -st * wx + c_a * ct * wy + s_a * ct * wz
                tz = -s_a * wy + c_a * wz
                bx = ct * ax + c_a * st * ay + s_a * st * az
                by = -st * ax + c_a * ct * ay + s_a * ct * az
                bz = -s_a * ay + c_a * az
                qdi = qd[k, i]
                wx, wy, wz = tx, ty, tz + qdi
                ax, ay, az = bx + ty * qdi, by - tx * qdi, bz + qdd[k, i]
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
                if not needed[i]:
                    continue
                # J columns: l_m^T E with E = ell(dw) + skew(w) ell(w) (3 x 6), where
                # J y = ell(y) [Jxx Jxy Jxz Jyy Jyz Jzz]
                e00, e01, e02, e03, e04, e05 = (
                    ax,
                    ay - wz * wx,
                    az + wy * wx,
                    -wz * wy,
                    wy * wy - wz * wz,
                    wy * wz,
                )
                e10, e11, e12, e13, e14, e15 = (
                    wz * wx,
                    ax + wz * wy,
                    wz * wz - wx * wx,
                    ay,
                    az - wx * wy,
                    -wx * wz,
                )
                e20, e21, e22, e23, e24, e25 = (
                    -wy * wx,
                    wx * wx - wy * wy,
                    ax - wy * wz,
                    wx * wy,
                    ay + wx * wz,
                    az,
                )
                # ms columns: P^T l_f + dv x l_m, P = skew(dw) + skew(w)^2
                p00, p11, p22 = -(wy * wy + wz * wz), -(wx * wx + wz * wz), -(wx * wx + wy * wy)
                p01, p10 = wx * wy - az, wx * wy + az
                p02, p20 = wx * wz + ay, wx * wz - ay
                p12, p21 = wy * wz - ax, wy * wz + ax
                col = 10 * i
                for e in range(m):  # edges innermost and contiguous: vectorised
                    hmx, hmy, hmz = HT[3, e], HT[4, e], HT[5, e]
                    # the edge's line in S_i: l_f = R^T (h_f + h_m x o), l_m = R^T h_m
                    gx = HT[0, e] + (hmy * oz - hmz * oy)
                    gy = HT[1, e] + (hmz * ox - hmx * oz)
                    gz = HT[2, e] + (hmx * oy - hmy * ox)
                    fx = r00 * gx + r10 * gy + r20 * gz
                    fy = r01 * gx + r11 * gy + r21 * gz
                    fz = r02 * gx + r12 * gy + r22 * gz
                    mx = r00 * hmx + r10 * hmy + r20 * hmz
                    my = r01 * hmx + r11 * hmy + r21 * hmz
                    mz = r02 * hmx + r12 * hmy + r22 * hmz
                    a[col, e] = mx * e00 + my * e10 + mz * e20
                    a[col + 1, e] = mx * e01 + my * e11 + mz * e21
                    a[col + 2, e] = mx * e02 + my * e12 + mz * e22
                    a[col + 3, e] = mx * e03 + my * e13 + mz * e23
                    a[col + 4, e] = mx * e04 + my * e14 + mz * e24
                    a[col + 5, e] = mx * e05 + my * e15 + mz * e25
                    a[col + 6, e] = fx * p00 + fy * p10 + fz * p20 + (vy * mz - vz * my)
                    a[col + 7, e] = fx * p01 + fy * p11 + fz * p21 + (vz * mx - vx * mz)
                    a[col + 8, e] = fx * p02 + fy * p12 + fz * p22 + (vx * my - vy * mx)
                    a[col + 9, e] = fx * vx + fy * vy + fz * vz
            h = (k - c * CHUNK) % PAIR  # this sample's rows in g: h m .. h m + m
            for e in range(m):
                for s in range(nq):
                    g[h * m + e, s] = a[columns[s], e] * scale[s]
            if h < PAIR - 1 and k < stop - 1:
                continue
            for u in range((h + 1) * m, PAIR * m):  # a pair cut short at the end of the chunk
                g[u, :] = 0.0
            _project(KT, g, z)
            for hh in range(h + 1):  # Var M_e = Lam_e^T (Z Z^T) Lam_e per sample of the pair
                o = hh * m
                for u in range(m):
                    for v in range(u, m):
                        dot = 0.0
                        for j in range(rank):
                            dot += z[o + u, j] * z[o + v, j]
                        gram[u, v] = dot
                        gram[v, u] = dot
                for e in range(Lam.shape[0]):
                    total = 0.0
                    for u in range(m):
                        for v in range(m):
                            total += Lam[e, u] * Lam[e, v] * gram[u, v]
                    out[k - h + hh, e] = total


def edge_moment_variance(
    system: RobotSystem,
    H: np.ndarray,
    factor: CovarianceFactor,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    base: BaseMotion | None = None,
) -> np.ndarray:
    """Var M_e(t) (N, m), (N m)^2, for edge rows H (m, 6) in S_0 (:class:`core.stability.mhs.EdgeMap`).

    q, qd, qdd : (N, n) rad, rad/s, rad/s^2; base : motion of S_0 (default fixed; a moving
    base needs a factor in standard coordinates, ``fixed_base=False``).
    """
    from tipover.core.mechanics.dynamics import _as_samples, _base_rows

    n = system.n_joints
    q, qd, qdd = (_as_samples(x, n, name) for x, name in ((q, "q"), (qd, "qd"), (qdd, "qdd")))
    N = q.shape[0]
    base = base or BaseMotion.fixed()
    w0, dw0 = _base_rows(base.omega_0, N, "omega_0"), _base_rows(base.domega_0, N, "domega_0")
    dv0 = np.ascontiguousarray(_base_rows(base.a_0, N, "a_0") - system.g_0)
    alpha, dd, th0, rr = (np.ascontiguousarray(system.dh[:, j]) for j in range(4))
    # H = Lam B with B a basis of its row space: 3 rows for a horizontal polygon (its edges are
    # lines of one plane), so the kernel works on 3 "edges" and maps them to the m edges
    U, S, Vt = np.linalg.svd(np.asarray(H, dtype=np.float64), full_matrices=False)
    rho = max(int(np.sum(S > ROW_SPACE_TOL * S[0])), 1)
    B, Lam = S[:rho, None] * Vt[:rho], np.ascontiguousarray(U[:, :rho])
    needed = np.zeros(n, np.uint8)
    needed[factor.columns // 10] = 1
    out = np.empty((N, H.shape[0]))
    _variance_kernel(
        q, qd, qdd, np.cos(alpha), np.sin(alpha), dd, th0, rr, w0, dw0, dv0,
        np.ascontiguousarray(B.T), Lam, factor.columns, factor.scale, factor.KT_padded(), needed, out,
    )  # fmt: skip
    return out
