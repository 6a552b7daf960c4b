"""Frames, rotations and wrench transforms: the naming convention, written once.

Naming (Drake's monogram notation, Pinocchio's ``oMi``):

- ``S_w`` world (floor, z up), ``S_b`` platform mount point F (x forward, z up), ``S_0`` arm
  base frame (MDH frame 0; z down on the Roberta), ``S_1 .. S_n`` MDH link frames, ``S_e``
  flange, ``S_s`` force-torque sensor.  See SPEC §1.
- ``R_b_0`` (3, 3): orientation of S_0 in S_b, so ``v_b = R_b_0 @ v_0``.
- ``p_b_0`` (3,): origin of S_0 expressed in S_b, metres.
- ``T_b_0`` (4, 4): pose of S_0 in S_b; ``T_w_b @ T_b_0 == T_w_0``.
- ``X_b_0`` (6, 6): wrench transform taking ``[f; mu]`` (force, moment about the origin) from
  S_0 to S_b: ``w_b = X_b_0 @ w_0``, with ``X = [[R, 0], [p^ R, R]]`` (thesis 3.3).
- A trailing frame name on a quantity says where it is expressed: ``f_base_0`` is a wrench in
  S_0 about the S_0 origin; ``p_b_com`` a point in S_b.

Batches lead: ``(N, 3, 3)`` rotations, ``(N, 6)`` wrenches.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

F64 = NDArray[np.float64]


def rot_x(angle: float) -> F64:
    """Rotation about x by ``angle`` rad, (3, 3)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_z(angle: float) -> F64:
    """Rotation about z by ``angle`` rad, (3, 3)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def skew(v: ArrayLike) -> F64:
    """Skew-symmetric matrix ``v^`` with ``v^ @ u == cross(v, u)``; (3,) -> (3, 3)."""
    x, y, z = np.asarray(v, dtype=float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def homogeneous(R: ArrayLike, p: ArrayLike) -> F64:
    """Homogeneous transform (4, 4) from rotation (3, 3) and translation (3,)."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def mdh_transform(alpha: float, d: float, theta: float, r: float) -> F64:
    """Modified DH (Khalil-Kleinfinger) link transform ``T_{i-1}_i`` (4, 4).

    ``RotX(alpha) TransX(d) RotZ(theta) TransZ(r)``; angles rad, lengths m.
    """
    R = rot_x(alpha) @ rot_z(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return homogeneous(R, [d, -sa * r, ca * r])


def wrench_transform(R_a_b: ArrayLike, p_a_b: ArrayLike) -> F64:
    """Wrench transform ``X_a_b`` (6, 6) for ``[f; mu]`` ordered force first.

    ``R_a_b`` orientation of S_b in S_a, ``p_a_b`` origin of S_b in S_a (m).  A wrench about
    the S_b origin expressed in S_b becomes, about the S_a origin in S_a,
    ``w_a = X_a_b @ w_b``.
    """
    R = np.asarray(R_a_b, dtype=float)
    X = np.zeros((6, 6))
    X[:3, :3] = R
    X[3:, 3:] = R
    X[3:, :3] = skew(p_a_b) @ R
    return X
