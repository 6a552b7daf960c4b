"""The UR5 as an MDH chain against the UR5 imported from its URDF (issue 15): the same base
wrench (in one frame) and the same MHS timeline, the MDH table read from the URDF's joint
origins and checked against the published DH values."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from tipover.core.analysis import analyze
from tipover.core.frames import homogeneous, wrench_transform
from tipover.core.mechanics.dynamics import base_wrench
from tipover.core.mechanics.kinematics import BaseMotion, forward_kinematics
from tipover.core.model.system import load_system
from tipover.core.model.tree import rpy_matrix
from tipover.core.motion.readers import from_arrays
from tipover.core.parameters.parameter_set import parameters_from_dict

from .test_urdf_dynamics import (
    MOUNT_RPY,
    MOUNT_XYZ,
    N_SAMPLES,
    REL,
    UR5_DH,
    UR5_JOINTS,
    _origin,
    _rel,
    _urdf_joints,
    full_model,
    imported,
    pin,
    pinocchio_state,
    smooth_trajectory,
)


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("urdf")


def ur5_mdh(joints: dict[str, ET.Element]) -> tuple[list[list[float]], list[float]]:
    """MDH rows [alpha, d, theta_offset, r] and flange of the UR5 from the URDF's joint origins,
    with S_0 = the URDF's base_link frame and every z_i the URDF joint axis itself (same sense),
    so that q_i is the URDF joint angle.

    At q = 0 the URDF arm lies along +x with axes z, y, y, y, -z, y: the shoulder_lift and wrist_1
    origins turn by pitch p (the file's 1.57079632679 ~ pi/2) about y, their own axis, so the
    pitch is joint 2's and joint 4's theta offset p - pi/2 (0 to 5e-12) of an MDH frame whose
    x is +x for p = pi/2.  Axes 1 and 2 meet at height d1; axes 2, 3, 4 are parallel
    (d = |a2|, |a3| along x); axes 4 and 5 meet d4 along y; axes 5 and 6 meet d5 below that;
    the flange is d6 along z_6."""
    xyz = {n: _origin(j, "xyz") for n, j in joints.items()}
    rpy = {n: _origin(j, "rpy") for n, j in joints.items()}
    axis = {n: tuple(float(v) for v in joints[n].find("axis").get("xyz").split()) for n in UR5_JOINTS}
    assert [axis[n] for n in UR5_JOINTS] == [(0, 0, 1), (0, 1, 0), (0, 1, 0), (0, 1, 0), (0, 0, 1), (0, 1, 0)]
    p2, p4 = rpy["shoulder_lift_joint"][1], rpy["wrist_1_joint"][1]
    assert abs(p2 - np.pi / 2) < 1e-10 and abs(p4 - np.pi / 2) < 1e-10
    assert all(
        abs(rpy[n]).max() == 0 for n in UR5_JOINTS if n not in ("shoulder_lift_joint", "wrist_1_joint")
    )
    assert rpy["shoulder_lift_joint"][[0, 2]].tolist() == rpy["wrist_1_joint"][[0, 2]].tolist() == [0, 0]
    offsets = np.array([xyz[n] for n in (*UR5_JOINTS, "ee_fixed_joint")])
    used = np.zeros_like(offsets, dtype=bool)  # the components the table takes; the others are 0
    used[[0, 2, 3, 5], 2] = used[[1, 2, 4, 6], 1] = True
    assert np.all(offsets[~used] == 0)
    d1 = xyz["shoulder_pan_joint"][2]
    a2, a3 = xyz["elbow_joint"][2], xyz["wrist_1_joint"][2]
    d4 = xyz["shoulder_lift_joint"][1] + xyz["elbow_joint"][1] + xyz["wrist_2_joint"][1]
    d5, d6 = xyz["wrist_3_joint"][2], xyz["ee_fixed_joint"][1]
    ours = {"d1": d1, "a2": -a2, "a3": -a3, "d4": d4, "d5": d5, "d6": d6}  # UR's DH base is turned by pi
    assert ours == pytest.approx(UR5_DH, abs=1e-12)
    h = np.pi / 2
    dh = [
        [0, 0, 0, d1],
        [-h, 0, p2 - h, 0],
        [0, a2, 0, 0],
        [0, a3, p4 - h, d4],
        [-h, 0, 0, d5],
        [h, 0, 0, 0],
    ]
    return [[float(v) for v in row] for row in dh], [0.0, 0.0, 0.0, float(d6)]


def _std_row(inertia) -> list[float]:  # type: ignore[no-untyped-def]
    """Standard parameters of a Pinocchio inertia (J about the frame origin)."""
    m, c, I_c = inertia.mass, inertia.lever, inertia.inertia
    J = I_c + m * (c @ c * np.eye(3) - np.outer(c, c))
    return [J[0, 0], J[0, 1], J[0, 2], J[1, 1], J[1, 2], J[2, 2], *(m * c), m]


def test_ur5_mdh_chain_equals_its_urdf(folder: Path) -> None:
    imp = imported("ur5-on-box", folder)
    urdf_system = imp.system
    joints = _urdf_joints(imp.urdf)
    dh, flange = ur5_mdh(joints)
    model = full_model(imp)
    data = model.createData()
    assert list(model.names)[2:] == list(UR5_JOINTS)
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    T_b_0 = data.oMf[model.getFrameId("base_link", pin.BODY)].homogeneous  # S_0 on the box
    assert np.abs(T_b_0[:3, :3] - rpy_matrix(MOUNT_RPY)).max() <= 1e-12
    assert np.abs(T_b_0[:3, 3] - MOUNT_XYZ).max() <= 1e-12
    R_b_0, p_b_0 = T_b_0[:3, :3], T_b_0[:3, 3]

    platform = urdf_system.spec.platform
    mdh_doc = {
        "name": "ur5-mdh",
        "gravity": urdf_system.gravity,
        "arm": {"dh": dh, "flange": flange, "joint_names": list(UR5_JOINTS)},
        "mount": {"R_b_0": R_b_0.tolist(), "p_b_0": p_b_0.tolist()},
        "platform": {
            "support_polygon": urdf_system.polygon_b.tolist(),
            "edge_inertia": urdf_system.edge_inertia.tolist(),
            "bodies": [{"name": b.name, "mass": b.mass, "com": list(b.com)} for b in platform.bodies],
        },
    }
    mdh_system = load_system(mdh_doc)
    assert np.array_equal(mdh_system.polygon_b, urdf_system.polygon_b)
    assert np.array_equal(mdh_system.edge_inertia, urdf_system.edge_inertia)

    # the constant transform C_i from the URDF link frame i (Pinocchio's joint frame) to MDH frame i
    def poses(q: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
        R, p = forward_kinematics(mdh_system, q[None, :])
        mdh = [T_b_0 @ homogeneous(R[0, i], p[0, i]) for i in range(6)]
        pin.forwardKinematics(model, data, pinocchio_state(imp, model, q, q * 0, q * 0, None)[0])
        return [data.oMi[i + 2].homogeneous for i in range(6)], mdh

    urdf0, mdh0 = poses(np.zeros(6))
    C = [np.linalg.inv(U) @ D for U, D in zip(urdf0, mdh0, strict=True)]
    for i, name in enumerate(UR5_JOINTS):
        axis = np.array(joints[name].find("axis").get("xyz").split(), dtype=float)
        assert np.abs(C[i][:3, 2] - axis).max() <= 1e-12  # z_i is the URDF axis, same sense
        assert np.abs(np.cross(C[i][:3, 3], axis)).max() <= 1e-12  # the MDH origin is on the axis
    rng = np.random.default_rng(5)
    t, q, qd, qdd = smooth_trajectory(rng, urdf_system.tree.limits)
    for k in range(0, N_SAMPLES, 24):  # q means the same joint angle in both
        urdf_k, mdh_k = poses(q[k])
        for i in range(6):
            assert np.abs(urdf_k[i] @ C[i] - mdh_k[i]).max() <= 1e-12

    # the URDF's inertials (Pinocchio's, per joint) moved into the MDH link frames
    P = np.array([_std_row(pin.SE3(C[i]).actInv(model.inertias[i + 2])) for i in range(6)])
    mdh_params = parameters_from_dict({"format": "standard", "links": P.tolist()}, mdh_system)
    assert mdh_params.arm_mass == pytest.approx(imp.params.arm_mass, rel=1e-14)

    X_b_0 = wrench_transform(R_b_0, p_b_0)
    ours_urdf = analyze(urdf_system, imp.params, from_arrays(t, q, qd, qdd))
    ours_mdh = analyze(mdh_system, mdh_params, from_arrays(t, q, qd, qdd))
    errors = {"wrench": _rel(ours_mdh.f_base_0 @ X_b_0.T, ours_urdf.f_base_0)}
    for key in ("M", "alpha_i", "alpha", "alpha_hat", "margin_mm"):
        errors[key] = _rel(getattr(ours_mdh, key), getattr(ours_urdf, key))
    assert np.array_equal(ours_mdh.critical_edge, ours_urdf.critical_edge)
    assert ours_mdh.alpha_nom == pytest.approx(ours_urdf.alpha_nom, rel=REL)

    # a moving platform: the same motion of S_b, given to the MDH system as the motion of S_0
    w_b, dw_b, a_b = rng.normal(0, 1.0, (3, N_SAMPLES, 3))
    a_0b = a_b + np.cross(dw_b, p_b_0) + np.cross(w_b, np.cross(w_b, p_b_0))  # the S_0 origin, in S_b
    moving_urdf = base_wrench(urdf_system, imp.params.p_std, q, qd, qdd, BaseMotion(w_b, dw_b, a_b))
    base_0 = BaseMotion(w_b @ R_b_0, dw_b @ R_b_0, a_0b @ R_b_0)
    moving_mdh = base_wrench(mdh_system, P, q, qd, qdd, base_0)
    errors["moving wrench"] = _rel(moving_mdh @ X_b_0.T, moving_urdf)
    print("\nur5 MDH vs URDF, max rel. errors: " + ", ".join(f"{k} {v:.2e}" for k, v in errors.items()))
    print(f"critical edges visited: {sorted(set(ours_urdf.critical_edge.tolist()))}")
    assert max(errors.values()) <= REL
