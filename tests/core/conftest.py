"""Shared fixtures: the built-in system, random arms, and a Pinocchio twin of an arm."""

from __future__ import annotations

import numpy as np
import pytest

from tipover.core.model.system import RobotSystem, SystemSpec, load_system, system_from_spec
from tipover.core.parameters.parameter_set import load_parameters

THESIS_EXT_4_2 = {
    "Jd1": 4.063,
    "Jd2": -1.155,
    "JxzR1": 1.139,
    "JyzR1": 0.701,
    "msxR1": -0.588,
    "msR": -0.314,
    "mR": 23.157,
}
"""The lab's kappa_ext guess (thesis Table 4.2): rotor inertias and the platform-side terms."""

LYNX_POLYGON = [
    [-0.22262, -0.15116, -0.743],
    [-0.22262, 0.15116, -0.743],
    [0.0, 0.19664, -0.743],
    [0.20317, 0.10245, -0.743],
    [0.20317, -0.10245, -0.743],
    [0.0, -0.19664, -0.743],
]


@pytest.fixture(scope="session")
def roberta() -> RobotSystem:
    return load_system()


@pytest.fixture(scope="session")
def reference(roberta):
    return load_parameters(None, roberta)


def random_arm(rng: np.random.Generator, n: int) -> RobotSystem:
    """A random revolute MDH chain on the Lynx polygon, with a random mount rotation."""
    dh = np.column_stack(
        [
            rng.choice([0.0, np.pi / 2, -np.pi / 2, rng.uniform(-np.pi, np.pi)], n),
            rng.uniform(-0.4, 0.4, n) * rng.integers(0, 2, n),
            rng.uniform(-np.pi, np.pi, n),
            rng.uniform(-0.4, 0.4, n) * rng.integers(0, 2, n),
        ]
    )
    A, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    A *= np.sign(np.linalg.det(A))
    spec = SystemSpec.model_validate(
        {
            "name": f"random-{n}",
            "arm": {"dh": dh.tolist(), "flange": [0.0, 0.0, 0.0, 0.1]},
            "mount": {"R_b_0": A.tolist(), "p_b_0": rng.uniform(-0.1, 0.1, 3).tolist()},
            "platform": {
                "support_polygon": LYNX_POLYGON,
                "edge_inertia": [14.0] * 6,
                "bodies": [{"name": "platform", "mass": 60.0, "com": [0.01, -0.02, -0.5]}],
            },
        }
    )
    return system_from_spec(spec)


def random_std_params(rng: np.random.Generator, n: int) -> np.ndarray:
    """Physically consistent random standard parameters (n, 10), J about the frame origin."""
    rows = []
    for _ in range(n):
        m = rng.uniform(0.5, 8.0)
        c = rng.uniform(-0.2, 0.2, 3)
        B = rng.normal(size=(3, 3)) * 0.1
        I_G = B @ B.T + 0.01 * np.eye(3)
        J = I_G + m * (c @ c * np.eye(3) - np.outer(c, c))
        rows.append([J[0, 0], J[0, 1], J[0, 2], J[1, 1], J[1, 2], J[2, 2], *(m * c), m])
    return np.array(rows)


def pinocchio_twin(system: RobotSystem, p_std: np.ndarray):
    """The same arm as a Pinocchio model on a free-flyer root placed at S_0 (world = S_0)."""
    import pinocchio as pin

    model = pin.Model()
    model.gravity = pin.Motion(np.r_[system.g_0, 0.0, 0.0, 0.0])
    parent = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    for i, (alpha, d, th0, r) in enumerate(system.dh):
        ca, sa = np.cos(alpha), np.sin(alpha)
        R = pin.utils.rotate("x", alpha) @ pin.utils.rotate("z", th0)
        placement = pin.SE3(R, np.array([d, -sa * r, ca * r]))
        parent = model.addJoint(parent, pin.JointModelRZ(), placement, f"j{i + 1}")
        Jxx, Jxy, Jxz, Jyy, Jyz, Jzz, sx, sy, sz, m = p_std[i]
        c = np.array([sx, sy, sz]) / m
        J_O = np.array([[Jxx, Jxy, Jxz], [Jxy, Jyy, Jyz], [Jxz, Jyz, Jzz]])
        I_G = J_O - m * (c @ c * np.eye(3) - np.outer(c, c))
        model.appendBodyToJoint(parent, pin.Inertia(m, c, I_G), pin.SE3.Identity())
    return model, model.createData()
