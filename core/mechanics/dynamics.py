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

- :func:`base_wrench`: the compiled kernel (C, SIMD across samples, on threads): the hot path
  (:mod:`core.engine`, core/native/wrench.c), which :func:`wrench_mhs` also runs with the
  edge moments and MHS fused in;
- :func:`regressor_std`: numpy, built on :func:`core.mechanics.kinematics.link_motion`:
  ``f_base_0 = Y_std @ p_std`` with ``Y_std`` (N, 6, 10 n).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tipover.core.engine import f64, i64, ptr, run
from tipover.core.mechanics.kinematics import BaseMotion, link_motion
from tipover.core.model.system import RobotSystem

STD_NAMES = ("Jxx", "Jxy", "Jxz", "Jyy", "Jyz", "Jzz", "msx", "msy", "msz", "m")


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


def recursion_inputs(
    system: RobotSystem,
    base: BaseMotion | None,
    gravity: bool,
    *q_qd_qdd: np.ndarray,
    g_b: np.ndarray | None = None,
) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """The compiled forward recursion's inputs, checked and contiguous (float64), for the
    samples ``q, qd, qdd`` (N, n) and the motion ``base`` of S_0 (None: fixed).

    g_b : gravity in S_b, rows (1, 3) or (N, 3) m/s^2 (a floor that is not flat,
    :mod:`core.mechanics.gravity`); None: the system's level ``g_0``.

    Returns ``(q, qd, qdd, *tree)`` ((N, n) coordinates; the tree's
    :attr:`~core.model.tree.KinematicTree.kernel_arrays`) and the motion of S_0 ``(omega_0, domega_0, dv_0)``,
    rows (1, 3) or (N, 3) in rad/s, rad/s^2, m/s^2, with ``dv_0 = a_0 - g_0`` and
    ``g_0 = R_0_b g_b`` (``a_0`` alone when ``gravity`` is False).
    """
    n = system.n_joints
    q, qd, qdd = (_as_samples(x, n, name) for x, name in zip(q_qd_qdd, ("q", "qd", "qdd"), strict=True))
    if not (q.shape == qd.shape == qdd.shape):
        raise ValueError(f"q, qd, qdd must have the same shape, got {q.shape}, {qd.shape}, {qdd.shape}")
    base = base or BaseMotion.fixed()
    N = q.shape[0]
    w0 = _base_rows(base.omega_0, N, "omega_0")
    dw0 = _base_rows(base.domega_0, N, "domega_0")
    a0 = _base_rows(base.a_0, N, "a_0")
    if g_b is None or not gravity:
        dv0 = np.ascontiguousarray(a0 - (system.g_0 if gravity else 0.0))  # v̇_0 = a_0 - g_0
    else:
        g_0 = _base_rows(g_b, N, "g_b") @ system.R_b_0  # rows of R_0_b g_b
        dv0 = np.ascontiguousarray(a0 - g_0)
        if dv0.shape[0] > w0.shape[0] == dw0.shape[0]:  # gravity per sample, one base row
            w0, dw0 = (np.ascontiguousarray(np.broadcast_to(x, dv0.shape)) for x in (w0, dw0))
    if not (w0.shape[0] == dw0.shape[0] == dv0.shape[0]):
        raise ValueError("base motion rows must all be (1, 3) or all (N, 3)")
    return (q, qd, qdd, *system.tree.kernel_arrays), (w0, dw0, dv0)


@dataclass(frozen=True)
class EdgeRows:
    """The affine map from base wrench to edge moments and MHS (:class:`core.stability.mhs.EdgeMap`
    as plain arrays): H (m, 6) N m per (N, N m) of f_base_0; c (1, m) or (N, m) N m; inertia (m,);
    mm_per_nm = 1000 / total weight (1/N)."""

    H: np.ndarray
    c: np.ndarray
    inertia: np.ndarray
    mm_per_nm: float


@dataclass(frozen=True, eq=False)
class EdgeOutputs:
    """M, alpha_i (N, m); alpha (N,); critical (N,) 0-based edge; margin_mm (N,)."""

    M: np.ndarray
    alpha_i: np.ndarray
    alpha: np.ndarray
    critical: np.ndarray
    margin_mm: np.ndarray

    @classmethod
    def empty(cls, N: int, m: int) -> EdgeOutputs:
        return cls(np.empty((N, m)), np.empty((N, m)), np.empty(N), np.empty(N, np.int64), np.empty(N))


def _edge_arrays(edges: EdgeRows | None, N: int) -> tuple[np.ndarray, np.ndarray, int, np.ndarray, int]:
    """(H, c, c_stride, inertia, m) checked for N samples; m = 0 without edges."""
    if edges is None:
        return np.zeros((0, 6)), np.zeros((1, 0)), 0, np.zeros(0), 0
    H = f64(edges.H)
    m = H.shape[0]
    if H.shape != (m, 6):
        raise ValueError(f"expected H of shape (m, 6), got {H.shape}")
    c = f64(np.atleast_2d(edges.c))
    if c.shape not in ((1, m), (N, m)):
        raise ValueError(f"expected edge constants of shape (1, {m}) or ({N}, {m}), got {c.shape}")
    return H, c, int(c.shape[0] > 1), f64(edges.inertia, (m,)), m


def wrench_mhs(
    system: RobotSystem,
    p_std: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    base: BaseMotion | None = None,
    *,
    gravity: bool = True,
    g_b: np.ndarray | None = None,
    edges: EdgeRows | None = None,
) -> tuple[np.ndarray, EdgeOutputs | None]:
    """Base wrench for N samples and, with ``edges``, its edge moments and MHS in the same pass.

    Parameters
    ----------
    p_std : (nb, 10)     standard parameters per body, ``STD_NAMES`` order, SI units
    q, qd, qdd : (N, n)  coordinates: rad (m for a prismatic joint), per s, per s^2
    base : motion of S_0 (default fixed)
    gravity : False leaves gravity out (the velocity/acceleration part alone)
    g_b : gravity in S_b, rows (1, 3) or (N, 3) m/s^2; None: level (``system.g_b``)
    edges : the polygon's edge rows, or None for the wrench alone

    Returns
    -------
    f_base_0 : (N, 6) float, N and N m, in S_0 about its origin; the MHS outputs or None
    """
    joints, base_rows = recursion_inputs(system, base, gravity, q, qd, qdd, g_b=g_b)
    q, qd, qdd, parent, kind, coord, mult, off, Rp, pp, _keep = joints
    w0, dw0, dv0 = base_rows
    nb = system.n_bodies
    P = np.ascontiguousarray(p_std, dtype=np.float64)
    if P.shape != (nb, 10):
        raise ValueError(f"expected `p_std` of shape ({nb}, 10), got {P.shape}")
    P = f64(system.tree.kernel_params(P))
    N, n = q.shape
    H, c, c_stride, inertia, m = _edge_arrays(edges, N)
    f = np.empty((N, 6))
    out = EdgeOutputs.empty(N, m)
    mm_per_nm = edges.mm_per_nm if edges is not None else 0.0
    tree = tuple(map(ptr, (q, qd, qdd, i64(parent), i64(kind), i64(coord))))
    tree += tuple(map(ptr, (f64(mult), f64(off), f64(Rp), f64(pp), P)))
    rows = tuple(map(ptr, (w0, dw0, dv0)))
    stride = int(w0.shape[0] > 1)
    outs = tuple(map(ptr, (f, out.M, out.alpha_i, out.alpha, out.critical, out.margin_mm)))
    keep = (joints, P, H, c, inertia)  # the arrays stay alive while the kernel reads them
    run(
        "tipover_wrench_mhs",
        N,
        lambda lo, hi: (
            lo,
            hi,
            n,
            nb,
            m,
            *tree,
            *rows,
            stride,
            ptr(H),
            ptr(c),
            c_stride,
            ptr(inertia),
            mm_per_nm,
            *outs,
        ),
    )
    del keep
    return f, (out if edges is not None else None)


def base_wrench(
    system: RobotSystem,
    p_std: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    base: BaseMotion | None = None,
    *,
    gravity: bool = True,
    g_b: np.ndarray | None = None,
) -> np.ndarray:
    """Base wrench f_base_0 (N, 6) (N, N m, in S_0 about its origin) for N samples: arguments as
    :func:`wrench_mhs`."""
    return wrench_mhs(system, p_std, q, qd, qdd, base, gravity=gravity, g_b=g_b)[0]


def edge_outputs(f_base_0: np.ndarray, edges: EdgeRows) -> EdgeOutputs:
    """The edge moments and MHS of a given base wrench (N, 6) (the compiled kernel's MHS part)."""
    f = f64(f_base_0)
    N = f.shape[0]
    if f.shape != (N, 6):
        raise ValueError(f"expected f_base_0 of shape (N, 6), got {f.shape}")
    H, c, c_stride, inertia, m = _edge_arrays(edges, N)
    out = EdgeOutputs.empty(N, m)
    outs = tuple(map(ptr, (out.M, out.alpha_i, out.alpha, out.critical, out.margin_mm)))
    run(
        "tipover_mhs",
        N,
        lambda lo, hi: (
            lo,
            hi,
            m,
            ptr(f),
            ptr(H),
            ptr(c),
            c_stride,
            ptr(inertia),
            edges.mm_per_nm,
            *outs,
        ),
    )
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


def compiled_com_b(
    system: RobotSystem,
    p_std: np.ndarray,
    q: np.ndarray,
    pay_first_e: np.ndarray,
    pay_mass: np.ndarray,
) -> np.ndarray:
    """Centre of mass of the whole system (the bodies of ``p_std``, the held payloads and the
    platform's bodies) in S_b, (N, 3) m, compiled (core/native/wrench.c ``tipover_com``).

    q (N, n) coordinates; pay_first_e (P, 3) kg m the held payloads' sum of m_p c_p in the
    payload site S_e and pay_mass (P,) kg their mass, P = 1 (constant) or N."""
    tree = system.tree
    q = _as_samples(q, system.n_joints, "q")
    N, n = q.shape
    pay_first_e, pay_mass = f64(np.atleast_2d(pay_first_e)), f64(np.atleast_1d(pay_mass))
    if pay_mass.shape not in ((1,), (N,)) or pay_first_e.shape != (pay_mass.shape[0], 3):
        raise ValueError(f"expected payload rows (1 or {N}) x 3 and (1 or {N},), got {pay_first_e.shape}")
    P = f64(tree.kernel_params(f64(p_std, (system.n_bodies, 10))))
    ms, mass = f64(P[:, 6:9]), f64(P[:, 9])
    R_t_e, p_t_e = (f64(x) for x in tree.kernel_tool)
    low_first = system.body_mass @ system.body_com_b if len(system.body_mass) else np.zeros(3)
    low_first, R_b_0, p_b_0 = f64(low_first), f64(system.R_b_0), f64(system.p_b_0)
    parent, kind, coord, mult, off, Rp, pp, _keep = tree.kernel_arrays
    arrays = (q, i64(parent), i64(kind), i64(coord), f64(mult), f64(off), f64(Rp), f64(pp))
    com = np.empty((N, 3))
    head = tuple(map(ptr, arrays))
    tail = (ptr(pay_first_e), ptr(pay_mass), int(pay_mass.shape[0] > 1), ptr(low_first))
    keep = (arrays, ms, mass, R_t_e, p_t_e, pay_first_e, pay_mass, low_first, R_b_0, p_b_0)
    run(
        "tipover_com",
        N,
        lambda lo, hi: (
            lo,
            hi,
            n,
            system.n_bodies,
            *head,
            tree.tool_body,
            ptr(ms),
            ptr(mass),
            ptr(R_t_e),
            ptr(p_t_e),
            *tail,
            float(system.lower_mass),
            ptr(R_b_0),
            ptr(p_b_0),
            ptr(com),
        ),
    )
    del keep
    return com
