"""The compiled (numba) functions of core that walk the robot's kinematic tree.

numba's on-disk cache (``cache=True``) keys a kernel on the file it is defined in: an edit of a
helper imported from another file leaves the cached machine code of its callers stale.  So the
kernels and the helpers they inline live here, importing nothing but numpy, numba and math
(the kernels over the polygon's edges, which walk no joints, are :mod:`core.edge_kernels`); the
Python wrappers that check shapes and units stay in their modules: :func:`wrench_kernel` under
``core.mechanics.dynamics.base_wrench``, :func:`variance_kernel` under
``core.stability.edge_variance.edge_moment_variance``, :func:`com_kernel` under
``core.stability.criteria.criteria_timeline``.

The forward recursion over the tree (:mod:`core.model.tree`; an MDH chain is one) is written
once (:func:`_body_step`: :func:`_from_parent`, :func:`_joint`, :func:`_motion_step`,
:func:`_pose_step`) and inlined into the three kernels. Bodies come parent first; a body whose
parent is the body before it continues from the state at hand (a chain keeps nothing), others
start from their parent's kept state (``keep``, a per-task buffer). In the helpers a 3-vector
is a tuple ``(x, y, z)``, a 3 x 3 matrix a row-major 9-tuple, and states flat tuples (numba's
parfor analysis rejects an inlined function that returns a tuple of tuples): a joint ``(A
row-major, p)``, the body frame in its parent's (m); a pose ``(R_0_i row-major, o_0_i)`` (m); a
motion ``(w, dw, dv)`` in the body frame (rad/s, rad/s^2, m/s^2). Inlined, they compile to the
scalar code written out (LLVM keeps the tuples in registers). Each kernel keeps its
floating-point flags: only :func:`variance_kernel` and :func:`_project` are ``fastmath``.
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
def _add(a, b):  # pragma: no cover
    return a[0] + b[0], a[1] + b[1], a[2] + b[2]


@numba.njit(inline="always", cache=True)
def _scale(s, a):  # pragma: no cover
    return s * a[0], s * a[1], s * a[2]


@numba.njit(inline="always", cache=True)
def _dot(a, b):  # pragma: no cover
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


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


# --- the forward recursion over the tree's joints ---------------------------------------------
_POSE_0 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)


@numba.njit(inline="always", cache=True)
def _joint(kind, Rp, pp, qj):  # pragma: no cover
    """Joint i of the tree at joint value qj (rad or m), in the kernels' frames (axis z,
    :attr:`core.model.tree.KinematicTree.align`), as the flat 12-tuple ``(A row-major, p)``:
    revolute ``A = R_pl RotZ(qj)``, ``p = p_pl``; prismatic ``A = R_pl``, ``p = p_pl + qj
    R_pl z``.  Rp (9,) R_pl row-major, pp (3,) m."""
    if kind == 0:
        s, c = sincos(qj)
        return (
            c * Rp[0] + s * Rp[1], c * Rp[1] - s * Rp[0], Rp[2],
            c * Rp[3] + s * Rp[4], c * Rp[4] - s * Rp[3], Rp[5],
            c * Rp[6] + s * Rp[7], c * Rp[7] - s * Rp[6], Rp[8],
            pp[0], pp[1], pp[2],
        )  # fmt: skip
    return (
        Rp[0], Rp[1], Rp[2], Rp[3], Rp[4], Rp[5], Rp[6], Rp[7], Rp[8],
        pp[0] + qj * Rp[2], pp[1] + qj * Rp[5], pp[2] + qj * Rp[8],
    )  # fmt: skip


@numba.njit(inline="always", cache=True)
def _joint_at(k, i, q, kind, coord, mult, off, Rp, pp):  # pragma: no cover
    """:func:`_joint` of body i at sample k (q (N, n) the coordinates)."""
    return _joint(kind[i], Rp[i], pp[i], mult[i] * q[k, coord[i]] + off[i])


@numba.njit(inline="always", cache=True)
def _pose_step(pose, J):  # pragma: no cover
    """Pose of body i from its parent's: ``o += R p``, ``R = R A`` (each row of R through A)."""
    r0, r1, r2 = _mat_t_vec(J, _part(pose, 0)), _mat_t_vec(J, _part(pose, 3)), _mat_t_vec(J, _part(pose, 6))
    o = _add(_part(pose, 9), _mat_vec(pose, _part(J, 9)))
    return r0[0], r0[1], r0[2], r1[0], r1[1], r1[2], r2[0], r2[1], r2[2], o[0], o[1], o[2]


@numba.njit(inline="always", cache=True)
def _motion_step(motion, J, kind, qd, qdd):  # pragma: no cover
    """Motion of body i from its parent's for the joint rate qd and acceleration qdd about
    (along) z: ``dv_i = A^T (dv + dw x p + w x (w x p))``; revolute ``w_i = A^T w + qd z``,
    ``dw_i = A^T dw + (A^T w) x qd z + qdd z``; prismatic ``w_i = A^T w``, ``dw_i = A^T dw``,
    ``dv_i += 2 w_i x qd z + qdd z``."""
    w, dw, dv = _part(motion, 0), _part(motion, 3), _part(motion, 6)
    p = _part(J, 9)
    acc = _mat_t_vec(J, _add(_add(dv, _cross(dw, p)), _cross(w, _cross(w, p))))
    t, b = _mat_t_vec(J, w), _mat_t_vec(J, dw)
    if kind == 0:
        return t[0], t[1], t[2] + qd, b[0] + t[1] * qd, b[1] - t[0] * qd, b[2] + qdd, acc[0], acc[1], acc[2]
    return (
        t[0], t[1], t[2], b[0], b[1], b[2],
        acc[0] + 2.0 * t[1] * qd, acc[1] - 2.0 * t[0] * qd, acc[2] + qdd,
    )  # fmt: skip


@numba.njit(inline="always", cache=True)
def _load(st, i):  # pragma: no cover
    """The kept (motion, pose) of body i: st (nb, 21) rows [w dw dv | R o]."""
    return (
        (st[i, 0], st[i, 1], st[i, 2], st[i, 3], st[i, 4], st[i, 5], st[i, 6], st[i, 7], st[i, 8]),
        (st[i, 9], st[i, 10], st[i, 11], st[i, 12], st[i, 13], st[i, 14], st[i, 15], st[i, 16], st[i, 17],
         st[i, 18], st[i, 19], st[i, 20]),
    )  # fmt: skip


@numba.njit(inline="always", cache=True)
def _from_parent(st, parent, i, motion, pose, motion0):  # pragma: no cover
    """The state body i starts from: its parent's, which is the state at hand when the parent
    is body i - 1 (a chain), else the kept one (``motion0`` and the identity for S_0)."""
    pi = parent[i]
    if pi == i - 1:
        return motion, pose
    if pi < 0:
        return motion0, _POSE_0
    return _load(st, pi)


@numba.njit(inline="always", cache=True)
def _keep(st, i, motion, pose):  # pragma: no cover
    for j in range(9):
        st[i, j] = motion[j]
    for j in range(12):
        st[i, 9 + j] = pose[j]


@numba.njit(inline="always", cache=True)
def _body_step(
    k, i, q, qd, qdd, parent, kind, coord, mult, off, Rp, pp, keep, st, motion, pose, motion0
):  # pragma: no cover
    """The state of body i at sample k, motion + pose as one flat 21-tuple, from the state at
    hand (its parent's, or the kept one): the recursion's one step.  The tree as in
    :func:`wrench_kernel`; st the task's kept states."""
    motion, pose = _from_parent(st, parent, i, motion, pose, motion0)
    J = _joint_at(k, i, q, kind, coord, mult, off, Rp, pp)
    m_i = mult[i]
    motion = _motion_step(motion, J, kind[i], m_i * qd[k, coord[i]], m_i * qdd[k, coord[i]])
    pose = _pose_step(pose, J)
    if keep[i]:
        _keep(st, i, motion, pose)
    return motion + pose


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
def _to_body_frame(a, col, TT):  # pragma: no cover
    """a[col:col + 10, e] <- TT a[col:col + 10, e] for every edge e: a body's regressor
    entries for its parameters in the kernels' frame B' become those for the parameters in
    its own frame B (TT = T^T, :attr:`core.model.tree.KinematicTree.std_to_kernel`)."""
    for e in range(a.shape[1]):
        x = (a[col, e], a[col + 1, e], a[col + 2, e], a[col + 3, e], a[col + 4, e], a[col + 5, e],
             a[col + 6, e], a[col + 7, e], a[col + 8, e], a[col + 9, e])  # fmt: skip
        for r in range(10):
            v = 0.0
            for c in range(10):
                v += TT[r, c] * x[c]
            a[col + r, e] = v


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
    q, qd, qdd, parent, kind, coord, mult, off, Rp, pp, keep, w0, dw0, dv0, HT, Lam, columns, scale, KT,
    needed, aligned, TT, out,
):  # fmt: skip  # pragma: no cover
    """Inputs as :func:`wrench_kernel` (without P) and HT (6, rho) the basis B^T of the edge rows'
    space, Lam (m, rho) with H = Lam B; columns, scale (q,) the coordinates; KT (r, q') the
    padded factor (:class:`core.stability.edge_variance.CovarianceFactor`); needed (nb,) uint8
    bodies with a coordinate; aligned (nb,) uint8, TT (nb, 10, 10) the kernels' frames' map to
    the bodies' own (coordinates are of parameters in the bodies' frames); out (N, m) Var M_e,
    (N m)^2."""
    N = q.shape[0]
    n = parent.shape[0]
    n_used = 0  # bodies after the last needed one (topological order) change no earlier body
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
        st = np.empty((n, 21))
        g = np.zeros((mp, qp))  # the padding (rows PAIR m.., coordinates q..) stays zero
        z = np.empty((mp, rank))
        gram = np.empty((m, m))
        stop = min(N, (c + 1) * CHUNK)
        for k in range(c * CHUNK, stop):
            motion0 = _vec(w0, k * stride) + _vec(dw0, k * stride) + _vec(dv0, k * stride)
            motion, pose = motion0, _POSE_0
            for i in range(n_used):
                state = _body_step(
                    k, i, q, qd, qdd, parent, kind, coord, mult, off, Rp, pp, keep, st, motion, pose, motion0
                )
                motion, pose = state[:9], state[9:]
                if needed[i]:
                    _regressor_rows(a, 10 * i, pose, motion, HT)
                    if aligned[i]:
                        _to_body_frame(a, 10 * i, TT[i])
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
