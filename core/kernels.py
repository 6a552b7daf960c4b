"""Every compiled (numba) function of core, in this one module.

numba's on-disk cache (``cache=True``) keys a kernel on the file it is defined in: an edit of a
helper imported from another file leaves the cached machine code of its callers stale.  So the
kernels and the helpers they inline live here, importing nothing but numpy, numba and math; the
Python wrappers that check shapes and units stay in their modules: :func:`wrench_kernel` under
``core.mechanics.dynamics.base_wrench``, :func:`variance_kernel` under
``core.stability.edge_variance.edge_moment_variance``, :func:`criteria_kernel` under
``core.stability.criteria.criteria_timeline``, :func:`mhs_kernel` under
``core.stability.mhs.mhs_timeline`` and :func:`band_kernel` under ``core.stability.uncertainty.propagate``.

The forward recursion over the MDH joints is written once (:func:`_joint`, :func:`_pose_step`,
:func:`_motion_step`) and inlined into the three kernels that walk the arm.  In the helpers a
3-vector is a tuple ``(x, y, z)``, a 3 x 3 matrix a row-major 9-tuple, and the state of frame
S_i flat tuples (numba's parfor analysis rejects an inlined function that returns a tuple of
tuples): a joint ``(sin theta, cos theta, cos alpha, sin alpha, p)``, p the origin of S_i in
S_{i-1} (m); a pose ``(R_0_i row-major, o_0_i)`` (m); a motion ``(w, dw, dv)`` in S_i (rad/s,
rad/s^2, m/s^2).  Inlined, they compile to the scalar code written out (LLVM keeps the tuples in
registers).  Each kernel keeps its floating-point flags: only :func:`variance_kernel` and
:func:`_project` are ``fastmath``.
"""

from __future__ import annotations

import math

import numba
import numpy as np

CHUNK = 1024
"""Samples per task of the variance kernel's parallel loop (each task allocates its buffers once)."""
PAIR = 2
"""Samples projected together by the variance kernel: 2 x 3 rows share each load of K^T."""
BLOCK = 4
"""Columns of the covariance factor per block, and the padding of the coordinates (fastest of 4, 8, 16)."""

# sin/cos of one angle from one range reduction: Cephes sin.c (S. L. Moshier): Cody-Waite
# reduction by pi/4 in three parts, minimax polynomials on [-pi/4, pi/4].  Within 1 ulp of
# libm (tests/core/test_dynamics.py) and 2x faster than two libm calls; the joint angles'
# sin and cos were 80 % of the wrench kernel's time.
_SIN = (
    1.58962301576546568060e-10, -2.50507477628578072866e-8, 2.75573136213857245213e-6,
    -1.98412698295895385996e-4, 8.33333333332211858878e-3, -1.66666666666666307295e-1,
)  # fmt: skip
_COS = (
    -1.13585365213876817300e-11, 2.08757008419747316778e-9, -2.75573141792967388112e-7,
    2.48015872888517045348e-5, -1.38888888888730564116e-3, 4.16666666666665929218e-2,
)  # fmt: skip
_DP1, _DP2, _DP3 = 7.85398125648498535156e-1, 3.77489470793079817668e-8, 2.69515142907905952645e-15


@numba.njit(inline="always", cache=True)
def sincos(x: float) -> tuple[float, float]:  # pragma: no cover
    """(sin x, cos x); libm beyond |x| = 1e5 rad, where the reduction loses accuracy."""
    if not abs(x) < 1.0e5:
        return math.sin(x), math.cos(x)
    ax = abs(x)
    j = int(ax * 1.27323954473516268615)  # 4/pi
    j += j & 1
    y = float(j)
    z = ((ax - y * _DP1) - y * _DP2) - y * _DP3
    zz = z * z
    qs = ((((_SIN[0] * zz + _SIN[1]) * zz + _SIN[2]) * zz + _SIN[3]) * zz + _SIN[4]) * zz + _SIN[5]
    qc = ((((_COS[0] * zz + _COS[1]) * zz + _COS[2]) * zz + _COS[3]) * zz + _COS[4]) * zz + _COS[5]
    ps = z + z * zz * qs
    pc = 1.0 - 0.5 * zz + zz * zz * qc
    octant = j & 7  # 0, 2, 4 or 6: ax = octant * pi/4 + z (mod 2 pi)
    if octant == 0:
        s, c = ps, pc
    elif octant == 2:
        s, c = pc, -ps
    elif octant == 4:
        s, c = -ps, -pc
    else:
        s, c = -pc, ps
    return (s if x >= 0 else -s), c


# --- 3-vectors (tuples) and 3 x 3 matrices (row-major 9-tuples) -------------------------------
@numba.njit(inline="always", cache=True)
def _vec(x, k):  # pragma: no cover
    """Row k of an (N, 3) array as a 3-vector."""
    return x[k, 0], x[k, 1], x[k, 2]


@numba.njit(inline="always", cache=True)
def _pose(R, o):  # pragma: no cover
    """The pose (R (3, 3), o (3,)) as a flat 12-tuple."""
    return R[0, 0], R[0, 1], R[0, 2], R[1, 0], R[1, 1], R[1, 2], R[2, 0], R[2, 1], R[2, 2], o[0], o[1], o[2]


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


@numba.njit(inline="always", cache=True)
def _part(t, i):  # pragma: no cover
    """The 3-vector (t[i], t[i + 1], t[i + 2]) of a flat tuple."""
    return t[i], t[i + 1], t[i + 2]


@numba.njit(inline="always", cache=True)
def _mat_vec(R, v):  # pragma: no cover
    """R v (R's first nine entries)."""
    return _dot(_part(R, 0), v), _dot(_part(R, 3), v), _dot(_part(R, 6), v)


@numba.njit(inline="always", cache=True)
def _mat_t_vec(R, v):  # pragma: no cover
    """R^T v."""
    return _mat_vec((R[0], R[3], R[6], R[1], R[4], R[7], R[2], R[5], R[8]), v)


@numba.njit(inline="always", cache=True)
def _first_moment(pose, c, m):  # pragma: no cover
    """First moment of mass R c + m o (kg m) of a body of m kg, c = m times its COM in its
    frame, whose frame has the pose (R, o)."""
    return _add(_mat_vec(pose, c), _scale(m, _part(pose, 9)))


# --- the forward recursion over the MDH joints -------------------------------------------------
_POSE_0 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)


@numba.njit(inline="always", cache=True)
def _joint(q, th0, c_a, s_a, d, r):  # pragma: no cover
    """Joint i of the MDH chain at angle q (rad): ``A = RotX(alpha) RotZ(theta)``, theta =
    q + th0, and ``p = (d, -sin(alpha) r, cos(alpha) r)``."""
    st, ct = sincos(q + th0)
    return st, ct, c_a, s_a, d, -s_a * r, c_a * r


@numba.njit(inline="always", cache=True)
def _mdh_t(J, v):  # pragma: no cover
    """A^T v for the rotation A of the joint J."""
    st, ct, c_a, s_a = J[0], J[1], J[2], J[3]
    return (
        ct * v[0] + c_a * st * v[1] + s_a * st * v[2],
        -st * v[0] + c_a * ct * v[1] + s_a * ct * v[2],
        -s_a * v[1] + c_a * v[2],
    )


@numba.njit(inline="always", cache=True)
def _pose_step(pose, J):  # pragma: no cover
    """Pose of S_i from that of S_{i-1}: ``o += R p``, ``R = R A`` (each row of R through A^T)."""
    r0, r1, r2 = _mdh_t(J, _part(pose, 0)), _mdh_t(J, _part(pose, 3)), _mdh_t(J, _part(pose, 6))
    o = _add(_part(pose, 9), _mat_vec(pose, _part(J, 4)))
    return r0[0], r0[1], r0[2], r1[0], r1[1], r1[2], r2[0], r2[1], r2[2], o[0], o[1], o[2]


@numba.njit(inline="always", cache=True)
def _motion_step(motion, J, qd, qdd):  # pragma: no cover
    """Motion of S_i from that of S_{i-1} for the joint rate qd and acceleration qdd:
    ``dv_i = A^T (dv + dw x p + w x (w x p))``, ``w_i = A^T w + qd z``,
    ``dw_i = A^T dw + (A^T w) x qd z + qdd z``."""
    w, dw, dv = _part(motion, 0), _part(motion, 3), _part(motion, 6)
    p = _part(J, 4)
    u = _mdh_t(J, _add(_add(dv, _cross(dw, p)), _cross(w, _cross(w, p))))
    t, b = _mdh_t(J, w), _mdh_t(J, dw)
    return t[0], t[1], t[2] + qd, b[0] + t[1] * qd, b[1] - t[0] * qd, b[2] + qdd, u[0], u[1], u[2]


# --- base wrench ---------------------------------------------------------------------------------
@numba.njit(inline="always", cache=True)
def _link_wrench(P, i, motion):  # pragma: no cover
    """Inertial force F (N) and moment M (N m) of link i about its origin, in S_i, as (F, M)
    (Khalil's form, linear in its parameters P[i] = Jxx Jxy Jxz Jyy Jyz Jzz msx msy msz m)."""
    w, dw, dv = _part(motion, 0), _part(motion, 3), _part(motion, 6)
    J = (P[i, 0], P[i, 1], P[i, 2], P[i, 1], P[i, 3], P[i, 4], P[i, 2], P[i, 4], P[i, 5])
    s = (P[i, 6], P[i, 7], P[i, 8])
    F = _add(_add(_scale(P[i, 9], dv), _cross(dw, s)), _cross(w, _cross(w, s)))
    M = _add(_add(_mat_vec(J, dw), _cross(w, _mat_vec(J, w))), _cross(s, dv))
    return F[0], F[1], F[2], M[0], M[1], M[2]


@numba.njit(parallel=True, cache=True, nogil=True)
def wrench_kernel(q, qd, qdd, ca, sa, d, th0, r, P, w0, dw0, dv0, out):  # pragma: no cover
    """q, qd, qdd (N, n) rad, rad/s, rad/s^2; ca, sa, d, th0, r (n,) the MDH rows (cos and
    sin alpha, d m, theta offset rad, r m); P (n, 10) standard parameters; w0, dw0, dv0 (B, 3)
    motion of S_0 (B = 1 or N; dv0 with -g); out (N, 6): f_base_0 = sum_i X_0_i w_i."""
    N, n = q.shape
    stride = 1 if w0.shape[0] > 1 else 0  # base motion per sample, or one row for all
    for k in numba.prange(N):
        motion, pose = _vec(w0, k * stride) + _vec(dw0, k * stride) + _vec(dv0, k * stride), _POSE_0
        f = mu = (0.0, 0.0, 0.0)
        for i in range(n):
            J = _joint(q[k, i], th0[i], ca[i], sa[i], d[i], r[i])
            motion = _motion_step(motion, J, qd[k, i], qdd[k, i])
            pose = _pose_step(pose, J)
            wrench = _link_wrench(P, i, motion)
            g = _mat_vec(pose, _part(wrench, 0))  # to S_0: f += R F ; mu += R M + o x (R F)
            f = _add(f, g)
            mu = _add(mu, _add(_mat_vec(pose, _part(wrench, 3)), _cross(_part(pose, 9), g)))
        out[k, 0], out[k, 1], out[k, 2] = f
        out[k, 3], out[k, 4], out[k, 5] = mu


# --- MHS and the band on it ------------------------------------------------------------------------
@numba.njit(inline="always", cache=True)
def _alpha(M, inertia):  # pragma: no cover
    """MHS of one edge: ``I^(+1 if M > 0 else -1) M``."""
    return M * inertia if M > 0 else M / inertia


@numba.njit(parallel=True, cache=True, nogil=True)
def mhs_kernel(f, H, c, inertia, mm_per_nm, M, alpha_i, alpha, crit, margin_mm):  # pragma: no cover
    """f (N, 6) base wrench; H (m, 6); c (C, m) N m, C = 1 or N; inertia (m,); outputs M,
    alpha_i (N, m), alpha (N,), crit (N,) 0-based, margin_mm (N,) = M of crit * mm_per_nm."""
    N, m = M.shape
    stride = 1 if c.shape[0] > 1 else 0
    for k in numba.prange(N):
        best, arg = np.inf, 0
        for i in range(m):
            v = c[k * stride, i]
            for j in range(6):
                v += f[k, j] * H[i, j]
            a = _alpha(v, inertia[i])
            M[k, i], alpha_i[k, i] = v, a
            if a < best:
                best, arg = a, i
        alpha[k], crit[k] = best, arg
        margin_mm[k] = M[k, arg] * mm_per_nm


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


# --- variance of the edge moments ------------------------------------------------------------------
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


@numba.njit(inline="always", cache=True)
def _regressor_rows(a, col, pose, motion, HT):  # pragma: no cover
    """Link i's ten entries of every edge's projected regressor row, a[col:col + 10, e] for
    the edge lines HT (6, m) in S_0: the coefficients of ``l_f . F_i + l_m . M_i`` in the
    link's parameters, with ``l_f = R^T (h_f + h_m x o)``, ``l_m = R^T h_m`` the line in S_i."""
    wx, wy, wz = _part(motion, 0)
    ax, ay, az = _part(motion, 3)
    dv, o = _part(motion, 6), _part(pose, 9)
    # J columns: l_m^T E, E = ell(dw) + skew(w) ell(w) (3 x 6) with J y = ell(y) [Jxx .. Jzz],
    # as its left and right 3 x 3 halves
    E_l = (
        ax, ay - wz * wx, az + wy * wx,
        wz * wx, ax + wz * wy, wz * wz - wx * wx,
        -wy * wx, wx * wx - wy * wy, ax - wy * wz,
    )  # fmt: skip
    E_r = (
        -wz * wy, wy * wy - wz * wz, wy * wz,
        ay, az - wx * wy, -wx * wz,
        wx * wy, ay + wx * wz, az,
    )  # fmt: skip
    # ms columns: P^T l_f + dv x l_m, P = skew(dw) + skew(w)^2
    Pm = (
        -(wy * wy + wz * wz), wx * wy - az, wx * wz + ay,
        wx * wy + az, -(wx * wx + wz * wz), wy * wz - ax,
        wx * wz - ay, wy * wz + ax, -(wx * wx + wy * wy),
    )  # fmt: skip
    for e in range(HT.shape[1]):  # edges innermost and contiguous: vectorised
        h_m = (HT[3, e], HT[4, e], HT[5, e])
        l_f = _mat_t_vec(pose, _add((HT[0, e], HT[1, e], HT[2, e]), _cross(h_m, o)))
        l_m = _mat_t_vec(pose, h_m)
        a[col, e], a[col + 1, e], a[col + 2, e] = _mat_t_vec(E_l, l_m)
        a[col + 3, e], a[col + 4, e], a[col + 5, e] = _mat_t_vec(E_r, l_m)
        a[col + 6, e], a[col + 7, e], a[col + 8, e] = _add(_mat_t_vec(Pm, l_f), _cross(dv, l_m))
        a[col + 9, e] = _dot(l_f, dv)


@numba.njit(inline="always", cache=True)
def _gram_variances(z, o, m, Lam, gram, out, k):  # pragma: no cover
    """Var M_e = Lam_e^T (Z Z^T) Lam_e for the sample whose m projected rows start at z[o];
    gram (m, m) a buffer."""
    for u in range(m):
        for v in range(u, m):
            dot = 0.0
            for j in range(z.shape[1]):
                dot += z[o + u, j] * z[o + v, j]
            gram[u, v] = dot
            gram[v, u] = dot
    for e in range(Lam.shape[0]):
        total = 0.0
        for u in range(m):
            for v in range(m):
                total += Lam[e, u] * Lam[e, v] * gram[u, v]
        out[k, e] = total


@numba.njit(parallel=True, cache=True, nogil=True, fastmath=True)
def variance_kernel(
    q, qd, qdd, ca, sa, d, th0, r, w0, dw0, dv0, HT, Lam, columns, scale, KT, needed, out
):  # pragma: no cover
    """Inputs as :func:`wrench_kernel` (without P) and HT (6, rho) the basis B^T of the edge rows'
    space, Lam (m, rho) with H = Lam B; columns, scale (q,) the coordinates; KT (r, q') the
    padded factor (:class:`core.stability.edge_variance.CovarianceFactor`); needed (n,) uint8
    links with a coordinate; out (N, m) Var M_e, (N m)^2."""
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
            motion, pose = _vec(w0, k * stride) + _vec(dw0, k * stride) + _vec(dv0, k * stride), _POSE_0
            for i in range(n_used):
                J = _joint(q[k, i], th0[i], ca[i], sa[i], d[i], r[i])
                motion = _motion_step(motion, J, qd[k, i], qdd[k, i])
                pose = _pose_step(pose, J)
                if needed[i]:
                    _regressor_rows(a, 10 * i, pose, motion, HT)
            h = (k - c * CHUNK) % PAIR  # this sample's rows in g: h m .. h m + m
            for e in range(m):
                for s in range(nq):
                    g[h * m + e, s] = a[columns[s], e] * scale[s]
            if h < PAIR - 1 and k < stop - 1:
                continue
            for u in range((h + 1) * m, PAIR * m):  # a pair cut short at the end of the chunk
                g[u, :] = 0.0
            _project(KT, g, z)
            for hh in range(h + 1):
                _gram_variances(z, hh * m, m, Lam, gram, out, k - h + hh)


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
    T_n_e, T_b_0 = _pose(R_n_e, p_n_e), _pose(R_b_0, p_b_0)
    lower = (low_first_b[0], low_first_b[1], low_first_b[2])
    for k in numba.prange(N):
        # arm first moment of mass in S_0
        pose, s = _POSE_0, (0.0, 0.0, 0.0)
        for i in range(n):
            pose = _pose_step(pose, _joint(q[k, i], th0[i], ca[i], sa[i], d[i], r[i]))
            s = _add(s, _first_moment(pose, _vec(ms, i), mass[i]))
        # held payloads: sum m_p (R_0_e c_p + o_0_e), R_0_e = R_0_n R_n_e, o_0_e = o_0_n + R_0_n p_n_e
        mp = pay_mass[k * ps]
        s = _add(s, _first_moment(pose, _first_moment(T_n_e, _vec(pay_first_e, k * ps), mp), mp))
        m_arm = mp
        for i in range(n):
            m_arm += mass[i]
        pc = _div(_add(_first_moment(T_b_0, s, m_arm), lower), m_arm + low_mass)
        com[k, 0], com[k, 1], com[k, 2] = pc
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
