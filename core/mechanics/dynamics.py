"""Base wrench of the arm by Newton-Euler (SPEC §2, thesis 3.19-3.37), and its regressor.

The base wrench ``f_base_0`` (N, 6) is ``[f; mu]``: the force (N) and the moment (N m) about
the S_0 origin, expressed in S_0, that the platform exerts on link 1 (thesis 3.37).  The arm
loads the platform with ``-f_base_0``.

Forces and moments of each link are taken about its frame origin (Khalil's form), so the
wrench is linear in the 10 standard parameters per link,
``Jxx Jxy Jxz Jyy Jyz Jzz msx msy msz m`` (J about the frame origin), and the base wrench is
the sum of every link's inertial wrench moved to S_0: ``f_base_0 = sum_i X_0_i w_i``.  That
sum needs only the forward recursion, so the kernel keeps a handful of scalars per sample
and never stores per-link state.

Two implementations, held equal by the tests:

- :func:`base_wrench`: compiled (numba) scalar kernel, parallel over samples: the hot path;
- :func:`regressor_std`: numpy, built on :func:`core.mechanics.kinematics.link_motion`:
  ``f_base_0 = Y_std @ p_std`` with ``Y_std`` (N, 6, 10 n).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from tipover.core.mechanics.kinematics import BaseMotion, link_motion
from tipover.core.model.system import RobotSystem

STD_NAMES = ("Jxx", "Jxy", "Jxz", "Jyy", "Jyz", "Jzz", "msx", "msy", "msz", "m")

# sin/cos of one angle from one range reduction: Cephes sin.c (S. L. Moshier): Cody-Waite
# reduction by pi/4 in three parts, minimax polynomials on [-pi/4, pi/4].  Within 1 ulp of
# libm (tests/core/test_dynamics.py) and 2x faster than two libm calls; the joint angles'
# sin and cos were 80 % of the kernel's time.
_SIN = (
    1.58962301576546568060e-10,
    -2.50507477628578072866e-8,
    2.75573136213857245213e-6,
    -1.98412698295895385996e-4,
    8.33333333332211858878e-3,
    -1.66666666666666307295e-1,
)
_COS = (
    -1.13585365213876817300e-11,
    2.08757008419747316778e-9,
    -2.75573141792967388112e-7,
    2.48015872888517045348e-5,
    -1.38888888888730564116e-3,
    4.16666666666665929218e-2,
)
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
    ps = z + z * zz * (
        ((((_SIN[0] * zz + _SIN[1]) * zz + _SIN[2]) * zz + _SIN[3]) * zz + _SIN[4]) * zz + _SIN[5]
    )
    pc = (
        1.0
        - 0.5 * zz
        + zz
        * zz
        * (((((_COS[0] * zz + _COS[1]) * zz + _COS[2]) * zz + _COS[3]) * zz + _COS[4]) * zz + _COS[5])
    )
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


@numba.njit(parallel=True, cache=True, nogil=True)
def _wrench_kernel(q, qd, qdd, ca, sa, d, th0, r, P, w0, dw0, dv0, out):  # pragma: no cover
    N, n = q.shape
    stride = 1 if w0.shape[0] > 1 else 0  # base motion per sample, or one row for all
    for k in numba.prange(N):
        b = k * stride
        wx, wy, wz = w0[b, 0], w0[b, 1], w0[b, 2]
        ax, ay, az = dw0[b, 0], dw0[b, 1], dw0[b, 2]
        vx, vy, vz = dv0[b, 0], dv0[b, 1], dv0[b, 2]
        # pose of the current frame in S_0
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
        ox, oy, oz = 0.0, 0.0, 0.0
        fx = fy = fz = mx = my = mz = 0.0
        for i in range(n):
            st, ct = sincos(q[k, i] + th0[i])
            c_a, s_a = ca[i], sa[i]
            px, py, pz = d[i], -s_a * r[i], c_a * r[i]
            # acceleration of the new origin in the old frame: dv + dw x p + w x (w x p)
            cx, cy, cz = wy * pz - wz * py, wz * px - wx * pz, wx * py - wy * px
            ux = vx + (ay * pz - az * py) + (wy * cz - wz * cy)
            uy = vy + (az * px - ax * pz) + (wz * cx - wx * cz)
            uz = vz + (ax * py - ay * px) + (wx * cy - wy * cx)
            # rotate into the new frame with A^T, A = RotX(alpha) RotZ(theta)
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
            # pose: o += R p ; R = R A
            ox += r00 * px + r01 * py + r02 * pz
            oy += r10 * px + r11 * py + r12 * pz
            oz += r20 * px + r21 * py + r22 * pz
            a00, a01, a02 = ct, -st, 0.0
            a10, a11, a12 = c_a * st, c_a * ct, -s_a
            a20, a21, a22 = s_a * st, s_a * ct, c_a
            n00 = r00 * a00 + r01 * a10 + r02 * a20
            n01 = r00 * a01 + r01 * a11 + r02 * a21
            n02 = r00 * a02 + r01 * a12 + r02 * a22
            n10 = r10 * a00 + r11 * a10 + r12 * a20
            n11 = r10 * a01 + r11 * a11 + r12 * a21
            n12 = r10 * a02 + r11 * a12 + r12 * a22
            n20 = r20 * a00 + r21 * a10 + r22 * a20
            n21 = r20 * a01 + r21 * a11 + r22 * a21
            n22 = r20 * a02 + r21 * a12 + r22 * a22
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = n00, n01, n02, n10, n11, n12, n20, n21, n22
            # link inertial wrench about its origin, in S_i
            jxx, jxy, jxz, jyy, jyz, jzz = P[i, 0], P[i, 1], P[i, 2], P[i, 3], P[i, 4], P[i, 5]
            sx, sy, sz, m = P[i, 6], P[i, 7], P[i, 8], P[i, 9]
            cx, cy, cz = wy * sz - wz * sy, wz * sx - wx * sz, wx * sy - wy * sx
            Fx = m * vx + (ay * sz - az * sy) + (wy * cz - wz * cy)
            Fy = m * vy + (az * sx - ax * sz) + (wz * cx - wx * cz)
            Fz = m * vz + (ax * sy - ay * sx) + (wx * cy - wy * cx)
            jwx = jxx * wx + jxy * wy + jxz * wz
            jwy = jxy * wx + jyy * wy + jyz * wz
            jwz = jxz * wx + jyz * wy + jzz * wz
            Mx = jxx * ax + jxy * ay + jxz * az + (wy * jwz - wz * jwy) + (sy * vz - sz * vy)
            My = jxy * ax + jyy * ay + jyz * az + (wz * jwx - wx * jwz) + (sz * vx - sx * vz)
            Mz = jxz * ax + jyz * ay + jzz * az + (wx * jwy - wy * jwx) + (sx * vy - sy * vx)
            # to S_0: f += R F ; mu += R M + o x (R F)
            gx = r00 * Fx + r01 * Fy + r02 * Fz
            gy = r10 * Fx + r11 * Fy + r12 * Fz
            gz = r20 * Fx + r21 * Fy + r22 * Fz
            fx += gx
            fy += gy
            fz += gz
            mx += r00 * Mx + r01 * My + r02 * Mz + (oy * gz - oz * gy)
            my += r10 * Mx + r11 * My + r12 * Mz + (oz * gx - ox * gz)
            mz += r20 * Mx + r21 * My + r22 * Mz + (ox * gy - oy * gx)
        out[k, 0], out[k, 1], out[k, 2] = fx, fy, fz
        out[k, 3], out[k, 4], out[k, 5] = mx, my, mz


def _as_samples(x: np.ndarray, n: int, name: str) -> np.ndarray:
    x = np.ascontiguousarray(np.atleast_2d(np.asarray(x, dtype=np.float64)))
    if x.ndim != 2 or x.shape[1] != n:
        raise ValueError(f"expected `{name}` of shape (N, {n}), got {x.shape}")
    return x


def _base_rows(x: np.ndarray, N: int, name: str) -> np.ndarray:
    x = np.ascontiguousarray(np.atleast_2d(np.asarray(x, dtype=np.float64)))
    if x.shape not in ((1, 3), (N, 3)):
        raise ValueError(f"expected `{name}` of shape (1, 3) or ({N}, 3), got {x.shape}")
    return x


def base_wrench(
    system: RobotSystem,
    p_std: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    base: BaseMotion | None = None,
    *,
    gravity: bool = True,
) -> np.ndarray:
    """Base wrench for N samples, compiled kernel.

    Parameters
    ----------
    p_std : (n, 10)      standard parameters per link, ``STD_NAMES`` order, SI units
    q, qd, qdd : (N, n)  rad, rad/s, rad/s^2
    base : motion of S_0 (default fixed)
    gravity : False leaves gravity out (the velocity/acceleration part alone)

    Returns
    -------
    f_base_0 : (N, 6) float, N and N m, in S_0 about its origin
    """
    n = system.n_joints
    q, qd, qdd = (_as_samples(x, n, name) for x, name in ((q, "q"), (qd, "qd"), (qdd, "qdd")))
    if not (q.shape == qd.shape == qdd.shape):
        raise ValueError(f"q, qd, qdd must have the same shape, got {q.shape}, {qd.shape}, {qdd.shape}")
    P = np.ascontiguousarray(p_std, dtype=np.float64)
    if P.shape != (n, 10):
        raise ValueError(f"expected `p_std` of shape ({n}, 10), got {P.shape}")
    base = base or BaseMotion.fixed()
    N = q.shape[0]
    w0 = _base_rows(base.omega_0, N, "omega_0")
    dw0 = _base_rows(base.domega_0, N, "domega_0")
    a0 = _base_rows(base.a_0, N, "a_0")
    dv0 = np.ascontiguousarray(a0 - (system.g_0 if gravity else 0.0))  # v̇_0 = a_0 - g_0
    if not (w0.shape[0] == dw0.shape[0] == dv0.shape[0]):
        raise ValueError("base motion rows must all be (1, 3) or all (N, 3)")
    alpha, dd, th0, rr = (np.ascontiguousarray(system.dh[:, j]) for j in range(4))
    out = np.empty((N, 6))
    _wrench_kernel(q, qd, qdd, np.cos(alpha), np.sin(alpha), dd, th0, rr, P, w0, dw0, dv0, out)
    return out


def _link_regressor(omega: np.ndarray, domega: np.ndarray, dv: np.ndarray) -> np.ndarray:
    """Local regressor K (N, 6, 10) with ``[F; M] = K @ p_link`` about the link origin."""
    N = omega.shape[0]
    K = np.zeros((N, 6, 10))
    wx, wy, wz = omega.T
    ax, ay, az = domega.T

    def skew(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        S = np.zeros((N, 3, 3))
        S[:, 0, 1], S[:, 0, 2], S[:, 1, 2] = -z, y, -x
        S[:, 1, 0], S[:, 2, 0], S[:, 2, 1] = z, -y, x
        return S

    def ell(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        """(N, 3, 6) with J v = ell(v) @ [Jxx Jxy Jxz Jyy Jyz Jzz]."""
        L = np.zeros((N, 3, 6))
        L[:, 0, 0], L[:, 0, 1], L[:, 0, 2] = x, y, z
        L[:, 1, 1], L[:, 1, 3], L[:, 1, 4] = x, y, z
        L[:, 2, 2], L[:, 2, 4], L[:, 2, 5] = x, y, z
        return L

    W = skew(wx, wy, wz)
    K[:, :3, 9] = dv
    K[:, :3, 6:9] = skew(ax, ay, az) + W @ W
    K[:, 3:, 0:6] = ell(ax, ay, az) + W @ ell(wx, wy, wz)
    K[:, 3:, 6:9] = -skew(*dv.T)
    return K


def regressor_std(
    system: RobotSystem,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    base: BaseMotion | None = None,
) -> np.ndarray:
    """Standard-parameter base-wrench regressor ``Y_std`` (N, 6, 10 n), numpy.

    ``f_base_0 = Y_std @ p_std.ravel()``; columns ordered link by link, ``STD_NAMES`` within.
    Memory is N x 6 x 10 n doubles: chunk long trajectories.
    """
    lm = link_motion(system, q, qd, qdd, base)
    N, n = lm.omega.shape[:2]
    Y = np.empty((N, 6, 10 * n))
    for i in range(n):
        K = _link_regressor(lm.omega[:, i], lm.domega[:, i], lm.dv[:, i])
        R, o = lm.R_0_i[:, i], lm.p_0_i[:, i]
        top = R @ K[:, :3]
        Y[:, :3, 10 * i : 10 * i + 10] = top
        Y[:, 3:, 10 * i : 10 * i + 10] = R @ K[:, 3:] + np.cross(o[:, None, :], top.swapaxes(1, 2)).swapaxes(
            1, 2
        )
    return Y
