"""Batched forward kinematics and body motion of the robot's tree (numpy, time first).

This is the readable reference path: every per-sample quantity is an (N, ...) array and the
loop runs over joints only.  The fast base-wrench kernel in :mod:`core.mechanics.dynamics` re-derives
the same recursion in compiled scalar code; tests hold the two equal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tipover.core.model.system import RobotSystem
from tipover.core.model.tree import REVOLUTE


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
    """Per-body kinematics, all (N, nb, ...) with body index second.

    R_0_i : (N, nb, 3, 3)   orientation of body frame i in S_0
    p_0_i : (N, nb, 3) m    origin of body frame i in S_0
    omega : (N, n, 3) rad/s, domega : (N, n, 3) rad/s^2   in S_i
    dv : (N, n, 3) m/s^2   acceleration of the S_i origin minus gravity, in S_i
    """

    R_0_i: np.ndarray
    p_0_i: np.ndarray
    omega: np.ndarray
    domega: np.ndarray
    dv: np.ndarray


def link_offset(alpha: float, d: float, r: float) -> np.ndarray:
    """Origin of S_i in S_{i-1} for an MDH row, (3,) m."""
    return np.array([d, -np.sin(alpha) * r, np.cos(alpha) * r])


def forward_kinematics(system: RobotSystem, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Body poses in S_0 for coordinates ``q`` (N, n) (rad, m for a prismatic joint).

    Returns ``R_0_i`` (N, nb+1, 3, 3) and ``p_0_i`` (N, nb+1, 3) m for the bodies (an MDH
    chain's S_1..S_n) and the payload site S_e (the flange; last entry).
    """
    tree = system.tree
    q = np.atleast_2d(np.asarray(q, dtype=float))
    N, nb = q.shape[0], tree.n_bodies
    A, p = tree.body_transforms(tree.joint_values(q))
    R = np.empty((N, nb + 1, 3, 3))
    o = np.empty((N, nb + 1, 3))
    for i in range(nb):
        k = tree.parent[i]
        R_par = np.broadcast_to(np.eye(3), (N, 3, 3)) if k < 0 else R[:, k]
        o_par = np.zeros((N, 3)) if k < 0 else o[:, k]
        o[:, i] = o_par + np.einsum("nij,nj->ni", R_par, p[:, i])
        R[:, i] = R_par @ A[:, i]
    t = tree.tool_body
    o[:, nb] = o[:, t] + R[:, t] @ tree.p_tool
    R[:, nb] = R[:, t] @ tree.R_tool
    return R, o


def link_motion(
    system: RobotSystem,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    base: BaseMotion | None = None,
) -> LinkMotion:
    """Forward Newton-Euler recursion over the tree (SPEC §2), batched over N samples.

    q, qd, qdd : (N, n) coordinates (rad or m, per s, per s^2).  ``base`` defaults to a fixed
    base.  Returns every body's motion (N, nb, ...).
    """
    tree = system.tree
    base = base or BaseMotion.fixed()
    q, qd, qdd = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, qd, qdd))
    N, nb = q.shape[0], tree.n_bodies
    A, p = tree.body_transforms(tree.joint_values(q))
    qd_j, qdd_j = qd[:, tree.coordinate] * tree.multiplier, qdd[:, tree.coordinate] * tree.multiplier
    w0 = np.broadcast_to(base.omega_0, (N, 3)).astype(float)
    dw0 = np.broadcast_to(base.domega_0, (N, 3)).astype(float)
    dv0 = np.broadcast_to(base.a_0 - system.g_0, (N, 3)).astype(float)
    out = {k: np.empty((N, nb, 3)) for k in ("omega", "domega", "dv", "p")}
    R_out = np.empty((N, nb, 3, 3))
    for i in range(nb):
        k = tree.parent[i]
        if k < 0:
            w, dw, dv, R0, p0 = w0, dw0, dv0, np.broadcast_to(np.eye(3), (N, 3, 3)), np.zeros((N, 3))
        else:
            w, dw, dv = out["omega"][:, k], out["domega"][:, k], out["dv"][:, k]
            R0, p0 = R_out[:, k], out["p"][:, k]
        At = np.swapaxes(A[:, i], 1, 2)
        pi = p[:, i]
        u = tree.axis[i]
        dv_i = np.einsum("nij,nj->ni", At, dv + np.cross(dw, pi) + np.cross(w, np.cross(w, pi)))
        w_i = np.einsum("nij,nj->ni", At, w)
        dw_i = np.einsum("nij,nj->ni", At, dw)
        rate, acc = qd_j[:, i, None] * u, qdd_j[:, i, None] * u
        if tree.kind[i] == REVOLUTE:
            dw_i = dw_i + np.cross(w_i, rate) + acc
            w_i = w_i + rate
        else:
            dv_i = dv_i + 2.0 * np.cross(w_i, rate) + acc
        out["omega"][:, i], out["domega"][:, i], out["dv"][:, i] = w_i, dw_i, dv_i
        out["p"][:, i] = p0 + np.einsum("nij,nj->ni", R0, pi)
        R_out[:, i] = R0 @ A[:, i]
    return LinkMotion(R_out, out["p"], out["omega"], out["domega"], out["dv"])
