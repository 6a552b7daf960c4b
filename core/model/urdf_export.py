"""An MDH system as a URDF: ``tipover system to-urdf`` (docs/urdf.md), to open it in RViz or
Foxglove, or in any URDF tool.

The URDF is a chain (lengths m, angles rad, masses kg, inertias kg m^2)::

    base_link (= S_b, z up)
      ├─ platform_joint (fixed) ─ platform       the lower bodies' mass, COM, inertia
      ├─ contact_i_joint (fixed) ─ contact_i     one per support polygon point: a sphere of
      │                                          radius CONTACT_RADIUS touching the floor there
      └─ mount (fixed: R_b_0, p_b_0) ─ arm_base (= S_0)
           └─ joint1 (origin = mdh_transform(alpha, d, theta_offset, r), axis z) ─ link1
                └─ ... ─ link_n ─ flange_joint (fixed: the flange row) ─ flange (= S_e)

A URDF joint's origin is the pose of the child frame at q = 0 and its axis is the child's z:
exactly the MDH transform ``RotX(alpha) TransX(d) RotZ(theta_offset) TransZ(r)``, so the URDF's
forward kinematics equal the MDH chain's.  Joints without limits are ``continuous``.  Link
inertials come from standard parameters (rows ``Jxx Jxy Jxz Jyy Jyz Jzz msx msy msz m`` about
the link frame origin): COM ``c = ms/m``, inertia about the COM ``J_O − m(|c|² E − c cᵀ)``.
``tipover system from-urdf`` with ``--contacts contact_1,...,contact_m`` reads the same tree
and the same support polygon back.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from importlib import resources
from typing import Any

import numpy as np

from tipover.core.errors import InputError
from tipover.core.frames import mdh_transform
from tipover.core.model.system import RobotSystem, load_system
from tipover.core.model.urdf import rpy_of

CONTACT_RADIUS = 0.01
"""Radius of the contact spheres, m (their lowest points are the polygon's points)."""
REFERENCE_PARAMETERS = "roberta_reference_params.json"


def _num(v: float) -> str:
    return repr(float(v) + 0.0)


def _vec(v: Any) -> str:
    return " ".join(_num(x) for x in v)


def _origin(parent: ET.Element, T: np.ndarray) -> None:
    ET.SubElement(parent, "origin", xyz=_vec(T[:3, 3]), rpy=_vec(rpy_of(T[:3, :3])))


def _inertial(link: ET.Element, mass: float, com: np.ndarray, I_c: np.ndarray) -> None:
    el = ET.SubElement(link, "inertial")
    ET.SubElement(el, "origin", xyz=_vec(com), rpy="0 0 0")
    ET.SubElement(el, "mass", value=_num(mass))
    names = {"ixx": (0, 0), "ixy": (0, 1), "ixz": (0, 2), "iyy": (1, 1), "iyz": (1, 2), "izz": (2, 2)}
    ET.SubElement(el, "inertia", {k: _num(I_c[i, j]) for k, (i, j) in names.items()})


def _fixed(robot: ET.Element, name: str, parent: str, child: str, T: np.ndarray) -> None:
    j = ET.SubElement(robot, "joint", name=name, type="fixed")
    ET.SubElement(j, "parent", link=parent)
    ET.SubElement(j, "child", link=child)
    _origin(j, T)


def _default_standard(system: RobotSystem) -> np.ndarray:
    """The system's own standard parameters, else the built-in Roberta reference set (when the
    arm is the built-in one)."""
    own = system.default_parameters
    if own is not None and own.get("format") == "standard":
        return np.array(own["links"], dtype=float)
    builtin = load_system()
    assert builtin.dh is not None and builtin.flange is not None and system.dh is not None
    if system.dh.shape == builtin.dh.shape and np.allclose(system.dh, builtin.dh, atol=1e-12):
        raw = resources.files("tipover.core.presets").joinpath(REFERENCE_PARAMETERS).read_text()
        return np.array(json.loads(raw)["links"], dtype=float)
    raise InputError(
        f"no link inertials for the arm of {system.name!r}: the built-in reference parameters are "
        "for the Roberta P80.800",
        hint="give a parameter file in standard form (--params)",
    )


def system_to_urdf(system: RobotSystem | dict[str, Any], standard: np.ndarray | None = None) -> str:
    """The URDF text of an MDH system (module docstring).

    ``system`` a :class:`RobotSystem` or a system-file dict; ``standard`` (n, 10) standard
    parameters of the links (default: the system file's ``parameters``, else the built-in
    Roberta reference set for the Roberta arm).
    """
    if isinstance(system, dict):
        system = load_system(system)
    if system.dh is None or system.flange is None:
        raise InputError(
            f"{system.name!r} is a kinematic tree (from a URDF): to-urdf writes MDH systems",
            field="arm.tree",
            hint="the URDF it came from is its URDF",
        )
    n = system.dh.shape[0]
    p = _default_standard(system) if standard is None else np.asarray(standard, dtype=float)
    if p.shape != (n, 10):
        raise InputError(f"expected standard parameters ({n}, 10), got {p.shape}", field="links")
    robot = ET.Element("robot", name=system.name)
    robot.append(
        ET.Comment(
            f" written by tipover system to-urdf from the system {system.name!r}: base_link = S_b (z up), "
            "arm_base = S_0 (MDH frame 0), link_i = MDH frame S_i, flange = S_e; SI units "
        )
    )
    ET.SubElement(robot, "link", name="base_link")
    platform = ET.SubElement(robot, "link", name="platform")
    if len(system.body_mass):
        m = float(system.body_mass.sum())
        com = (system.body_mass[:, None] * system.body_com_b).sum(axis=0) / m
        I_c = np.zeros((3, 3))
        bodies = system.spec.platform.bodies if system.spec is not None else []
        for b in bodies:
            r = np.array(b.com) - com
            if b.inertia is not None:
                xx, xy, xz, yy, yz, zz = b.inertia
                I_c += np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
            I_c += b.mass * (r @ r * np.eye(3) - np.outer(r, r))
        platform.append(ET.Comment(f" lower bodies: {', '.join(system.body_names)} "))
        _inertial(platform, m, com, I_c)
    _fixed(robot, "platform_joint", "base_link", "platform", np.eye(4))
    for i, pt in enumerate(system.polygon_b, start=1):
        link = ET.SubElement(robot, "link", name=f"contact_{i}")
        for tag in ("visual", "collision"):
            g = ET.SubElement(ET.SubElement(link, tag), "geometry")
            ET.SubElement(g, "sphere", radius=_num(CONTACT_RADIUS))
        T = np.eye(4)
        T[:3, 3] = pt + np.array([0.0, 0.0, CONTACT_RADIUS])
        _fixed(robot, f"contact_{i}_joint", "base_link", f"contact_{i}", T)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = system.R_b_0, system.p_b_0
    ET.SubElement(robot, "link", name="arm_base")
    _fixed(robot, "mount", "base_link", "arm_base", T)
    parent = "arm_base"
    limits = system.tree.limits
    for i in range(n):
        link = ET.SubElement(robot, "link", name=f"link{i + 1}")
        m = float(p[i, 9])
        c = p[i, 6:9] / m if m > 0 else np.zeros(3)
        xx, xy, xz, yy, yz, zz = p[i, :6]
        J_O = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        _inertial(link, m, c, J_O - m * (c @ c * np.eye(3) - np.outer(c, c)))
        lo, hi = limits[i]
        finite = bool(np.isfinite(lo) and np.isfinite(hi))
        j = ET.SubElement(
            robot, "joint", name=system.joint_names[i], type="revolute" if finite else "continuous"
        )
        ET.SubElement(j, "parent", link=parent)
        ET.SubElement(j, "child", link=f"link{i + 1}")
        _origin(j, mdh_transform(*system.dh[i]))
        ET.SubElement(j, "axis", xyz="0 0 1")
        if finite:
            ET.SubElement(j, "limit", lower=_num(lo), upper=_num(hi), effort="0", velocity="0")
        parent = f"link{i + 1}"
    ET.SubElement(robot, "link", name="flange")
    _fixed(robot, "flange_joint", parent, "flange", mdh_transform(*system.flange))
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"
