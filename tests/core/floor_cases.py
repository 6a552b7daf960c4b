"""Shared by the floor tests: gravity of a tilted floor from scipy's rotations, the whole
robot's mass and COM from Pinocchio, and the closed-form tipping slope of a still robot.

Nothing here uses the engine's geometry: the rotations are scipy's (``from_euler("XY")`` is
RotX(roll) RotY(pitch), intrinsic), the COM Pinocchio's, the lower bodies and the polygon the
system file's numbers.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources

import numpy as np
from scipy.spatial.transform import Rotation

G = 9.81


def rotation(roll: float, pitch: float) -> np.ndarray:
    """R (3, 3) = RotX(roll) RotY(pitch), rad (SPEC §9: platform to level axes), by scipy."""
    return Rotation.from_euler("XY", [roll, pitch]).as_matrix()


def g_b_of(roll: float, pitch: float, g: float = G) -> np.ndarray:
    """Gravity (3,) in S_b, m/s^2: R^T (0, 0, -g)."""
    return rotation(roll, pitch).T @ np.array([0.0, 0.0, -g])


def preset() -> dict:
    """The built-in system file, as JSON."""
    return json.loads(
        resources.files("tipover.core.presets").joinpath("roberta_p80_on_lynx.json").read_text()
    )


@dataclass(frozen=True)
class StillRobot:
    """A robot held still: its total mass (kg), whole COM in S_b (3,) m, and the support
    polygon (m, 3) in S_b, clockwise seen from above."""

    mass: float
    com_b: np.ndarray
    polygon_b: np.ndarray

    @property
    def height(self) -> float:
        """h, m: the COM above the polygon's plane."""
        return float(self.com_b[2] - self.polygon_b[0, 2])

    def edges(self) -> tuple[np.ndarray, np.ndarray]:
        """Outward unit normals (m, 2) and the COM's inward distances d_i (m,), m."""
        P = self.polygon_b[:, :2]
        a = np.roll(P, -1, axis=0) - P
        a /= np.linalg.norm(a, axis=1, keepdims=True)
        inward = np.column_stack([a[:, 1], -a[:, 0]])  # right of a clockwise edge
        return -inward, np.einsum("ij,ij->i", self.com_b[None, :2] - P, inward)

    def tipping_slope(self, psi: float) -> tuple[float, int]:
        """Closed form: the smallest tilt (rad) with the downhill direction psi (rad, from x_b
        toward y_b) at which the COM's vertical crosses an edge, tan(beta_i) =
        d_i / (h d . n_i) over the edges facing downhill, and that edge (0-based)."""
        beta = self.tipping_slopes(psi)
        i = int(np.argmin(beta))
        return float(beta[i]), i

    def tipping_slopes(self, psi: float) -> np.ndarray:
        """Closed form per edge (m,) rad: the tilt with the downhill direction psi at which the
        COM's vertical crosses edge i (inf for an edge not facing downhill)."""
        n_out, d = self.edges()
        facing = n_out @ np.array([np.cos(psi), np.sin(psi)])
        with np.errstate(divide="ignore"):
            return np.where(facing > 0, np.arctan(d / (self.height * facing)), np.inf)

    def worst_slope(self) -> tuple[float, int]:
        """The smallest tipping slope over every direction (rad): atan(d_i / h), its edge."""
        _, d = self.edges()
        i = int(np.argmin(d))
        return float(np.arctan(d[i] / self.height)), i


def roberta_still(pose: np.ndarray, p_std: np.ndarray) -> StillRobot:
    """The built-in Roberta on the Lynx at ``pose`` (6,) rad: the arm's mass and COM from a
    Pinocchio model of the MDH chain (tests/core/conftest.pinocchio_twin, world = S_0), the
    lower bodies and the polygon from the system file."""
    import pinocchio as pin

    from tipover.core.model.system import load_system

    from .conftest import pinocchio_twin

    doc = preset()
    model, data = pinocchio_twin(load_system(), p_std)
    q = np.r_[np.zeros(6), 1.0, pose]
    c_0 = pin.centerOfMass(model, data, q)
    m_arm = pin.computeTotalMass(model)
    R_b_0, p_b_0 = np.array(doc["mount"]["R_b_0"], float), np.array(doc["mount"]["p_b_0"], float)
    first = m_arm * (R_b_0 @ c_0 + p_b_0)
    mass = m_arm
    for body in doc["platform"]["bodies"]:
        first = first + body["mass"] * np.array(body["com"])
        mass += body["mass"]
    return StillRobot(mass, first / mass, np.array(doc["platform"]["support_polygon"], float))
