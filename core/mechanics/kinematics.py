"""Batched forward kinematics and link motion of an MDH arm (numpy, time first).

This is the readable reference path: every per-sample quantity is an (N, ...) array and the
loop runs over joints only.  The fast base-wrench kernel in :mod:`core.mechanics.dynamics` re-derives
the same recursion in compiled scalar code; tests hold the two equal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tipover.core.model.system import RobotSystem


@dataclass(frozen=True)
class BaseMotion:
    """Motion of S_0 in an inertial frame, expressed in S_0 (SPEC §5), time first.

    omega_0 : (N, 3) or (1, 3) rad/s      angular velocity of S_0
    domega_0 : (N, 3) or (1, 3) rad/s^2   angular acceleration
    a_0 : (N, 3) or (1, 3) m/s^2          linear acceleration of the S_0 origin (gravity not in it)
    """

    omega_0: np.ndarray
    domega_0: np.ndarray
    a_0: np.ndarray

    @staticmethod
    def fixed() -> BaseMotion:
        z = np.zeros((1, 3))
        return BaseMotion(z, z, z)


@dataclass(frozen=True)
class LinkMotion:
    """Per-link kinematics, all (N, n, ...) with link index second.

    R_0_i : (N, n, 3, 3)   orientation of S_i in S_0
    p_0_i : (N, n, 3) m    origin of S_i in S_0
    omega : (N, n, 3) rad/s, domega : (N, n, 3) rad/s^2   in S_i
    dv : (N, n, 3) m/s^2   acceleration of the S_i origin minus gravity, in S_i
    """

    R_0_i: np.ndarray
    p_0_i: np.ndarray
    omega: np.ndarray
    domega: np.ndarray
    dv: np.ndarray


def _link_rotation(alpha: float, theta: np.ndarray) -> np.ndarray:
    """``A_{i-1}_i = RotX(alpha) RotZ(theta)`` for (N,) theta -> (N, 3, 3)."""
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    A = np.empty((*theta.shape, 3, 3))
    A[:, 0, 0], A[:, 0, 1], A[:, 0, 2] = ct, -st, 0.0
    A[:, 1, 0], A[:, 1, 1], A[:, 1, 2] = ca * st, ca * ct, -sa
    A[:, 2, 0], A[:, 2, 1], A[:, 2, 2] = sa * st, sa * ct, ca
    return A


def link_offset(alpha: float, d: float, r: float) -> np.ndarray:
    """Origin of S_i in S_{i-1} for an MDH row, (3,) m."""
    return np.array([d, -np.sin(alpha) * r, np.cos(alpha) * r])


def forward_kinematics(system: RobotSystem, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Frame poses in S_0 for joint positions ``q`` (N, n) rad.

    Returns ``R_0_i`` (N, n+1, 3, 3) and ``p_0_i`` (N, n+1, 3) m for S_1..S_n and the flange
    S_e (last entry).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    N, n = q.shape
    R = np.broadcast_to(np.eye(3), (N, 3, 3))
    p = np.zeros((N, 3))
    Rs, ps = [], []
    rows = [*system.dh, system.flange]
    for i, (alpha, d, th0, r) in enumerate(rows):
        theta = (q[:, i] if i < n else np.zeros(N)) + th0
        p = p + R @ link_offset(alpha, d, r)
        R = R @ _link_rotation(alpha, theta)
        Rs.append(R)
        ps.append(p)
    return np.stack(Rs, axis=1), np.stack(ps, axis=1)


def link_motion(
    system: RobotSystem,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    base: BaseMotion | None = None,
) -> LinkMotion:
    """Forward Newton-Euler recursion (SPEC §2), batched over N samples.

    q, qd, qdd : (N, n) rad, rad/s, rad/s^2.  ``base`` defaults to a fixed base.
    """
    base = base or BaseMotion.fixed()
    q, qd, qdd = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, qd, qdd))
    N, n = q.shape
    w = np.broadcast_to(base.omega_0, (N, 3)).astype(float)
    dw = np.broadcast_to(base.domega_0, (N, 3)).astype(float)
    dv = np.broadcast_to(base.a_0 - system.g_0, (N, 3)).astype(float)
    R0 = np.broadcast_to(np.eye(3), (N, 3, 3))
    p0 = np.zeros((N, 3))
    out = {k: np.empty((N, n, 3)) for k in ("omega", "domega", "dv", "p")}
    R_out = np.empty((N, n, 3, 3))
    ez = np.array([0.0, 0.0, 1.0])
    for i, (alpha, d, th0, r) in enumerate(system.dh):
        A = _link_rotation(alpha, q[:, i] + th0)
        At = np.swapaxes(A, 1, 2)
        p = link_offset(alpha, d, r)
        dv = np.einsum("nij,nj->ni", At, dv + np.cross(dw, p) + np.cross(w, np.cross(w, p)))
        w_prev = np.einsum("nij,nj->ni", At, w)
        w = w_prev + qd[:, i, None] * ez
        dw = np.einsum("nij,nj->ni", At, dw) + qdd[:, i, None] * ez + np.cross(w_prev, qd[:, i, None] * ez)
        p0 = p0 + R0 @ p
        R0 = R0 @ A
        out["omega"][:, i], out["domega"][:, i], out["dv"][:, i], out["p"][:, i] = w, dw, dv, p0
        R_out[:, i] = R0
    return LinkMotion(R_out, out["p"], out["omega"], out["domega"], out["dv"])
