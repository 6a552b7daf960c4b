"""Flange kinematics of an MDH arm: pose, geometric Jacobian, bias acceleration, and a
numerical inverse kinematics that says why it fails.

All in S_0 (the arm base frame).  The flange twist is ``[v; w] = J(q) qd`` with v the velocity
of the flange origin and w the angular velocity, both in S_0; its acceleration is
``J qdd + bias(q, qd)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from tipover.core.mechanics.kinematics import forward_kinematics, link_motion
from tipover.core.model.system import RobotSystem
from tipover.core.model.tree import REVOLUTE

SINGULAR_SIGMA = 1e-3
"""Smallest singular value of J (m or rad per rad) below which a pose counts as singular."""
IK_TOL = 1e-11
"""Pose error |[dp (m); dtheta (rad)]| at which the Newton iteration stops."""


def flange_pose_0(system: RobotSystem, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flange orientation R_0_e (N, 3, 3) and position p_0_e (N, 3), m, for q (N, n) rad."""
    R, p = forward_kinematics(system, q)
    return R[:, -1], p[:, -1]


def jacobian_0(system: RobotSystem, q: np.ndarray) -> np.ndarray:
    """Geometric Jacobian (N, 6, n) of the flange in S_0: rows v then w, per coordinate
    (m and rad per rad; per m for a prismatic joint).  Only the bodies the flange hangs from
    count; a mimic joint adds its multiplier times its own column to its leader's."""
    tree = system.tree
    R, p = forward_kinematics(system, np.atleast_2d(q))
    J = np.zeros((R.shape[0], 6, system.n_joints))
    i = tree.tool_body
    while i >= 0:
        u = R[:, i] @ tree.axis[i]  # the joint axis in S_0
        if tree.kind[i] == REVOLUTE:
            col = np.concatenate([np.cross(u, p[:, -1] - p[:, i]), u], axis=1)
        else:
            col = np.concatenate([u, np.zeros_like(u)], axis=1)
        J[:, :, tree.coordinate[i]] += tree.multiplier[i] * col
        i = int(tree.parent[i])
    return J


def flange_bias_0(system: RobotSystem, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """``Jdot qd`` (N, 6): flange acceleration [a (m/s^2); dw (rad/s^2)] in S_0 at qdd = 0."""
    lm = link_motion(system, q, qd, np.zeros_like(q))
    t = system.tree.tool_body
    R = lm.R_0_i[:, t]
    w, dw = lm.omega[:, t], lm.domega[:, t]
    g_n = np.einsum("nji,j->ni", R, system.g_0)
    r = system.tree.p_tool
    a_n = lm.dv[:, t] + g_n + np.cross(dw, r) + np.cross(w, np.cross(w, r))
    return np.concatenate([np.einsum("nij,nj->ni", R, a_n), np.einsum("nij,nj->ni", R, dw)], axis=1)


def pose_error_0(R_target: np.ndarray, p_target: np.ndarray, R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """(6,) [p_target - p (m); rotation vector of R_target R^T (rad)], in S_0."""
    return np.concatenate([p_target - p, Rotation.from_matrix(R_target @ R.T).as_rotvec()])


@dataclass(frozen=True)
class IKResult:
    """q (n,) rad; converged: pose error below IK_TOL; error (6,) m and rad at q;
    sigma_min: smallest singular value of J at q."""

    q: np.ndarray
    converged: bool
    error: np.ndarray
    sigma_min: float

    @property
    def singular(self) -> bool:
        return self.sigma_min < SINGULAR_SIGMA


def solve_ik(
    system: RobotSystem,
    R_target_0: np.ndarray,
    p_target_0: np.ndarray,
    q_seed: np.ndarray,
    max_iter: int = 100,
) -> IKResult:
    """Flange pose (R_target_0 (3, 3), p_target_0 (3,) m, in S_0) -> joint positions (n,) rad.

    Damped Newton (Levenberg-Marquardt) from ``q_seed``: ``dq = J^T (J J^T + l^2 I)^-1 e``
    with l shrinking as the error falls, so it stays well defined near singular poses and
    converges quadratically away from them.
    """
    q = np.array(q_seed, dtype=float)
    lam = 1e-2
    for _ in range(max_iter):
        R, p = flange_pose_0(system, q[None])
        err = pose_error_0(R_target_0, p_target_0, R[0], p[0])
        size = float(np.linalg.norm(err))
        if size < IK_TOL:
            break
        J = jacobian_0(system, q[None])[0]
        step = J.T @ np.linalg.solve(J @ J.T + lam**2 * np.eye(6), err)
        R1, p1 = flange_pose_0(system, (q + step)[None])
        if np.linalg.norm(pose_error_0(R_target_0, p_target_0, R1[0], p1[0])) < size:
            q, lam = q + step, max(lam * 0.1, 1e-12)
        else:
            lam *= 10.0
            if lam > 1e3:
                break
    R, p = flange_pose_0(system, q[None])
    err = pose_error_0(R_target_0, p_target_0, R[0], p[0])
    sigma = np.linalg.svd(jacobian_0(system, q[None])[0], compute_uv=False)
    return IKResult(q, bool(np.linalg.norm(err) < IK_TOL), err, float(sigma.min()))
