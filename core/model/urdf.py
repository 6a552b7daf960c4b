"""A URDF robot as a system file: ``tipover system from-urdf`` (docs/urdf.md, SPEC §8).

:func:`system_from_urdf` reads a URDF (:mod:`core.model.urdf_xml`: safe parsing, tree check)
and returns the system-file JSON object (:func:`core.model.system.load_system` accepts it):

- the **platform** is the base link (default: the URDF's root), every link attached to it by
  fixed joints (also above it, when the base link is not the root: re-rooting over fixed
  joints), and the movable joints on the way from the base link to each contact link (and,
  when there is one, every joint below that contact link: a wheel's parts), **held** rigid;
- every other revolute, continuous or prismatic joint is **carried**: it starts a body of
  ``arm.tree`` (:mod:`core.model.tree`); fixed and held joints merge a link into its parent
  body (placement composed; inertial summed; listed in the body's ``links``);
- held joints (``hold``, and the contact-path joints at their ``hold`` value or 0 clipped into
  their limits) are fixed at that value (placement ``origin · Rot(axis, v)`` or
  ``origin · Trans(v axis)``); a mimic joint follows its leader, and is held at
  ``multiplier v + offset`` when its leader is held;
- ``parameters``: standard parameters, one row per body in body order,
  ``[Jxx, Jxy, Jxz, Jyy, Jyz, Jzz, msx, msy, msz, m]`` with ``J_O = Σ R I_c Rᵀ + m(|c|² E − c cᵀ)``
  about the body frame origin in body axes and ``ms = Σ m c`` (c the link COM in the body frame,
  R the inertial frame's orientation in it); kg m^2, kg m, kg;
- ``platform``: mass, COM and inertia about the COM (base link axes) of every platform link's
  inertial; the support polygon and edge inertias (:mod:`core.model.urdf_contacts`);
  ``drive.yaw_inertia`` = the platform's Izz about its COM, and the drive wheels' radius and
  track when two contact links are recognised as a differential drive's wheels;
- frames: the base link frame is S_b = S_0 (mount identity, z up, REP 103): the base wrench
  columns are in the base link frame, about its origin.

Every problem raises :class:`~core.errors.InputError` naming the URDF element.
"""

from __future__ import annotations

import hashlib
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tipover.core.errors import InputError
from tipover.core.frames import homogeneous
from tipover.core.model.system import load_system
from tipover.core.model.tree import axis_rotation
from tipover.core.model.urdf_contacts import drive_wheels, edge_inertias, link_lowest_points, support_polygon
from tipover.core.model.urdf_xml import MAX_URDF_BYTES, MOVABLE, Joint, Urdf, read_urdf

UrdfSource = str | os.PathLike[str] | bytes
NO_DRIVE = (
    "drive: no two contact links were recognised as a differential drive's wheels; "
    "platform.drive's wheel_radius, track and l_F are the Adept Lynx defaults"
)


def rpy_of(R: np.ndarray) -> tuple[float, float, float]:
    """URDF roll, pitch, yaw of a rotation (3, 3), with ``Rz(y) Ry(p) Rx(r)`` reproducing R to
    rounding also near pitch = ±π/2 (roll is taken from what yaw and pitch leave)."""
    c = math.hypot(R[0, 0], R[1, 0])
    pitch = math.atan2(-R[2, 0], c)
    yaw = math.atan2(R[1, 0], R[0, 0]) if c > 0 else 0.0
    cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    Rzy = np.array([[cy * cp, -sy, cy * sp], [sy * cp, cy, sy * sp], [-sp, 0.0, cp]])  # Rz(y) Ry(p)
    M = Rzy.T @ R
    return math.atan2(M[2, 1], M[1, 1]), pitch, yaw


def pose_of(T: np.ndarray) -> dict[str, list[float]]:
    """``{"xyz", "rpy"}`` of a pose (4, 4) (no negative zeros)."""
    return {"xyz": [float(v) + 0.0 for v in T[:3, 3]], "rpy": [v + 0.0 for v in rpy_of(T[:3, :3])]}


def _inverse(T: np.ndarray) -> np.ndarray:
    return homogeneous(T[:3, :3].T, -T[:3, :3].T @ T[:3, 3])


def joint_motion(j: Joint, value: float) -> np.ndarray:
    """The joint's own motion (4, 4) at ``value`` rad or m: Rot(axis, v) or Trans(v axis)."""
    if j.type == "prismatic":
        return homogeneous(np.eye(3), value * j.axis)
    if j.type in ("revolute", "continuous"):
        return homogeneous(axis_rotation(j.axis, np.array([value]))[0], np.zeros(3))
    return np.eye(4)


def _jw(name: str, rest: str = "") -> str:
    return f"joint[@name='{name}']{rest}"


def _read(urdf: UrdfSource) -> tuple[bytes, str, Path | None]:
    if isinstance(urdf, bytes):
        return urdf, "URDF", None
    path = Path(urdf)
    source = path.name
    if path.stat().st_size > MAX_URDF_BYTES:
        raise InputError(f"the URDF is larger than {MAX_URDF_BYTES // 2**20} MB", source=source)
    return path.read_bytes(), source, path.parent


def _check_options(model: Urdf, base: str, contacts: Sequence[str], hold: Mapping[str, float]) -> None:
    links = ", ".join(list(model.links)[:8]) + (", ..." if len(model.links) > 8 else "")
    if base not in model.links:
        raise model.error(f"--base-link {base!r} is not a link of the URDF", "base_link", f"links: {links}")
    if not contacts:
        raise model.error(
            "no contact links given", "contacts", "--contacts LINK[,LINK...]: the links the robot stands on"
        )
    for c in contacts:
        if c not in model.links:
            raise model.error(f"contact link {c!r} is not a link of the URDF", "contacts", f"links: {links}")
    for j, v in hold.items():
        if j not in model.joints:
            raise model.error(
                f"--hold names joint {j!r}, which the URDF does not define", "hold", "give a joint's name"
            )
        if model.joints[j].type not in MOVABLE:
            raise model.error(
                f"--hold {j}: the joint is {model.joints[j].type}, not movable", _jw(j, "@type")
            )
        if not math.isfinite(v):
            raise model.error(f"--hold {j}={v}: the value must be finite", "hold")
    for j in model.ancestors(base):
        kind = model.joints[j].type
        if kind != "fixed":
            raise model.error(
                f"the {kind} joint {j!r} lies between the root link {model.root!r} and the base link "
                f"{base!r}: everything above the base link must be rigid",
                _jw(j, "@type"),
                hint="choose a --base-link above that joint (e.g. the root), or make it fixed",
            )
    for jt in model.joints.values():
        if jt.type in ("floating", "planar"):
            raise model.error(
                f"{jt.type} joint {jt.name!r} above the platform: only revolute, continuous, prismatic and "
                "fixed joints can be carried",
                _jw(jt.name, "@type"),
                hint="make it fixed, or choose the base link below it",
            )


def _default(j: Joint) -> float:
    return float(np.clip(0.0, *j.limits)) if j.limits is not None else 0.0


def held_joints(
    model: Urdf, base: str, contacts: Sequence[str], hold: Mapping[str, float]
) -> dict[str, float]:
    """Every held joint with its value: the movable joints on the way from the base link to
    each contact link, and below the contact link when there is one (``hold`` value, else 0
    clipped into the limits), the joints ``hold`` names, and the mimic joints whose leader is
    held.  A movable joint on a contact's way that also carries joints not held means the
    contact moves with the arm: an error (unless ``hold`` holds that joint)."""
    up = model.ancestors(base)
    held: dict[str, float] = {}
    for c in contacts:
        path = [j for j in model.ancestors(c) if j not in up]
        moves = any(model.joints[j].type in MOVABLE for j in path)
        below = model.subtree_joints(c) if moves else []  # a wheel's parts ride with it
        for j in path + below:
            if model.joints[j].type in MOVABLE:
                held[j] = hold.get(j, _default(model.joints[j]))
        for j in path:
            if model.joints[j].type not in MOVABLE or j in hold:
                continue
            moving = [
                k
                for k in model.subtree_joints(model.joints[j].child)
                if model.joints[k].type in MOVABLE and k not in held and k not in hold
            ]
            if moving:
                raise model.error(
                    f"contact link {c!r} is not on the platform: it moves with joint {j!r}, which also "
                    f"carries {', '.join(moving[:3])}{' ...' if len(moving) > 3 else ''}",
                    _jw(j),
                    hint="name the links the robot stands on (wheels, casters) as contacts, or --hold "
                    f"{j}=VALUE if it is rigid",
                )
    for j, v in hold.items():
        lim = model.joints[j].limits
        if lim is not None and not lim[0] - 1e-12 <= v <= lim[1] + 1e-12:
            raise model.error(
                f"--hold {j}={v:g} is outside the joint's limits [{lim[0]:g}, {lim[1]:g}]", _jw(j, "/limit")
            )
        held[j] = float(v)
    for _ in range(len(model.joints)):
        changed = False
        for jt in model.joints.values():
            if jt.mimic is None:
                continue
            leader = _leader(model, jt)
            if leader in held and jt.name not in hold:
                value = jt.mimic[1] * held[leader] + jt.mimic[2]
                changed |= held.get(jt.name) != value
                held[jt.name] = value
        if not changed:
            break
    return held


def _leader(model: Urdf, j: Joint) -> str:
    assert j.mimic is not None
    leader = j.mimic[0]
    if leader not in model.joints:
        raise model.error(
            f"mimic joint {j.name!r} follows joint {leader!r}, which the URDF does not define",
            _jw(j.name, "/mimic@joint"),
        )
    if model.joints[leader].type not in MOVABLE:
        raise model.error(
            f"mimic joint {j.name!r} follows the {model.joints[leader].type} joint {leader!r}",
            _jw(j.name, "/mimic@joint"),
            hint="a mimic joint follows a revolute, continuous or prismatic joint",
        )
    return leader


def _mimic_spec(model: Urdf, j: Joint, held: Mapping[str, float]) -> dict[str, Any] | None:
    """``{"joint", "multiplier", "offset"}`` on the leader coordinate (mimic chains composed)."""
    if j.mimic is None:
        return None
    mult, off, k, seen = 1.0, 0.0, j, {j.name}
    while k.mimic is not None:
        leader = _leader(model, k)
        mult, off = mult * k.mimic[1], mult * k.mimic[2] + off
        k = model.joints[leader]
        if k.name in seen:
            raise model.error(
                f"mimic joints follow each other in a circle ({j.name!r})", _jw(j.name, "/mimic")
            )
        seen.add(k.name)
    return {"joint": k.name, "multiplier": mult, "offset": off}


def layout(
    model: Urdf, base: str, held: Mapping[str, float]
) -> tuple[dict[str, tuple[int, np.ndarray]], list[dict]]:
    """Where every link is: ``{link: (owner, T_owner_link (4, 4))}``, owner -1 for the platform
    (frame: the base link) else the body index; and the bodies ``[{"joint", "parent", "T"}]``
    (parent body index or -1, T the joint frame in the parent's frame at q = 0), parents
    first, in the URDF's order (depth first)."""
    place: dict[str, tuple[int, np.ndarray]] = {model.root: (-1, np.eye(4))}
    bodies: list[dict] = []
    stack = list(reversed(model.children[model.root]))
    while stack:
        j = model.joints[stack.pop()]
        owner, T_o_p = place[j.parent]
        if j.type in MOVABLE and j.name not in held:
            bodies.append({"joint": j, "parent": owner, "T_parent_link": T_o_p, "T": T_o_p @ j.T})
            place[j.child] = (len(bodies) - 1, np.eye(4))
        else:
            place[j.child] = (owner, T_o_p @ j.T @ joint_motion(j, held.get(j.name, 0.0)))
        stack.extend(reversed(model.children[j.child]))
    T_base_root = _inverse(place[base][1])
    for link, (owner, T) in place.items():
        if owner == -1:
            place[link] = (-1, T_base_root @ T)
    for b in bodies:
        if b["parent"] == -1:
            b["T"], b["T_parent_link"] = T_base_root @ b["T"], T_base_root @ b["T_parent_link"]
    return place, bodies


def mass_properties(
    model: Urdf, links: Sequence[tuple[str, np.ndarray]]
) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass kg, first moment ms (3,) kg m and inertia J_O (3, 3) kg m^2 about the frame origin
    of the links' inertials, each link given with its pose (4, 4) in that frame."""
    m_tot, ms, J = 0.0, np.zeros(3), np.zeros((3, 3))
    for name, T in links:
        inertial = model.links[name].inertial
        if inertial is None or (inertial.mass == 0.0 and not inertial.I_c.any()):
            continue
        TI = T @ inertial.T
        R, c, m = TI[:3, :3], TI[:3, 3], inertial.mass
        J += R @ inertial.I_c @ R.T + m * (c @ c * np.eye(3) - np.outer(c, c))
        ms += m * c
        m_tot += m
    return m_tot, ms, J


def _six(J: np.ndarray) -> list[float]:
    return [float(J[0, 0]), float(J[0, 1]), float(J[0, 2]), float(J[1, 1]), float(J[1, 2]), float(J[2, 2])]


def system_from_urdf(
    urdf: UrdfSource,
    *,
    contacts: Sequence[str],
    base_link: str | None = None,
    hold: Mapping[str, float] | None = None,
    package_dirs: Sequence[str | os.PathLike[str]] = (),
    name: str | None = None,
    tool: str | None = None,
) -> dict[str, Any]:
    """The system-file JSON object of a URDF robot (module docstring; docs/urdf.md).

    ``urdf`` a path or the file's bytes (then relative mesh paths cannot be resolved);
    ``contacts`` the links the robot stands on; ``base_link`` the platform frame (default the
    root); ``hold`` joint values (rad or m) to hold; ``package_dirs`` where ``package://``
    meshes are looked up; ``name`` the system's name (default the robot's); ``tool`` the link
    payloads are held at (default the last body of the longest chain).
    """
    data, source, folder = _read(urdf)
    model = read_urdf(data, source)
    hold = dict(hold or {})
    contacts = list(dict.fromkeys(contacts))
    base = base_link or model.root
    _check_options(model, base, contacts, hold)
    held = held_joints(model, base, contacts, hold)
    place, bodies = layout(model, base, held)
    if not bodies:
        raise model.error(
            "nothing moves above the platform: every joint is fixed or held", hint="hold fewer joints"
        )
    names = [b["joint"].child for b in bodies]
    owned: list[list[tuple[str, np.ndarray]]] = [[] for _ in bodies]
    platform_links: list[tuple[str, np.ndarray]] = []
    for link, (owner, T) in place.items():
        (platform_links if owner == -1 else owned[owner]).append((link, T))

    specs, rows = [], []
    for i, b in enumerate(bodies):
        j: Joint = b["joint"]
        m, ms, J = mass_properties(model, owned[i])
        if not m > 0:
            listed = ", ".join(n for n, _ in owned[i])
            raise model.error(
                f"body {names[i]!r} moves with joint {j.name!r} but has no mass: none of its links "
                f"({listed}) has an <inertial> with mass > 0",
                f"link[@name='{names[i]}']/inertial",
                hint=f"give the link its <inertial>, or --hold {j.name}=VALUE to make it part of its parent",
            )
        rows.append([*_six(J), *(float(v) for v in ms), m])
        if np.array_equal(b["T_parent_link"], np.eye(4)):
            pose = {"xyz": list(j.xyz), "rpy": list(j.rpy)}  # the URDF's own numbers, exactly
        else:
            pose = pose_of(b["T"])
        specs.append(
            {
                "name": names[i],
                "joint": j.name,
                "type": j.type,
                "parent": None if b["parent"] == -1 else names[b["parent"]],
                **pose,
                "axis": [float(v) for v in j.axis],
                "limits": None if j.limits is None else list(j.limits),
                "mimic": _mimic_spec(model, j, held),
                "links": [{"name": n, **pose_of(T)} for n, T in owned[i] if n != names[i]],
            }
        )

    M, ms_p, J_p = mass_properties(model, platform_links)
    if not M > 0:
        raise model.error(
            f"the platform ({base!r} and the links fixed or held to it) has no mass",
            f"link[@name='{base}']/inertial",
            hint="give the platform links their <inertial>",
        )
    com = ms_p / M
    I_c = J_p - M * (com @ com * np.eye(3) - np.outer(com, com))
    points = {
        c: link_lowest_points(model, c, place[c][1], folder, [Path(d) for d in package_dirs])
        for c in contacts
    }
    polygon = support_polygon(points, source)
    drive = drive_wheels(model, contacts, place, model.ancestors(base))
    tool_spec = _tool(model, tool, place, names, bodies)
    sha = hashlib.sha256(data).hexdigest()
    doc: dict[str, Any] = {
        "name": name or model.name,
        "description": f"imported from {source} (tipover system from-urdf): base link {base!r}, "
        f"contacts {', '.join(contacts)}",
        "gravity": 9.81,
        "arm": {"tree": {"base_link": base, "bodies": specs, "tool": tool_spec, "held": held}},
        "mount": {"R_b_0": np.eye(3).tolist(), "p_b_0": [0.0, 0.0, 0.0]},
        "platform": {
            "support_polygon": polygon.tolist(),
            "edge_inertia": edge_inertias(polygon, M, com, I_c).tolist(),
            "bodies": [{"name": "platform", "mass": M, "com": com.tolist(), "inertia": _six(I_c)}],
            "contacts": contacts,
            "drive": {**(drive or {}), "yaw_inertia": float(I_c[2, 2])},
            "assumptions": [] if drive else [NO_DRIVE],
        },
        "parameters": {
            "format": "standard",
            "name": f"{model.name} URDF inertials",
            "label": "from the URDF's <inertial> elements",
            "provenance": {"method": "URDF <inertial> elements", "urdf": source, "urdf_sha256": sha},
            "links": rows,
        },
        "source": {
            "urdf": source,
            "sha256": sha,
            "contacts": contacts,
            "base_link": base,
            "hold": hold,
            "package_dirs": [os.fspath(d) for d in package_dirs],
            **({"tool": tool} if tool else {}),
            **({"warnings": model.warnings} if model.warnings else {}),
        },
    }
    load_system(doc)  # the written file must load: raises if this importer made a bad one
    return doc


def _tool(
    model: Urdf,
    tool: str | None,
    place: Mapping[str, tuple[int, np.ndarray]],
    names: list[str],
    bodies: list[dict],
) -> dict[str, Any]:
    """``arm.tree.tool``: the link ``tool`` (any link of a body), else the last body of the
    longest chain (the first such in body order)."""
    if tool is not None:
        if tool not in model.links:
            raise model.error(f"--tool {tool!r} is not a link of the URDF", "tool")
        if place[tool][0] == -1:
            raise model.error(
                f"--tool {tool!r} is on the platform, not on a moving body", f"link[@name='{tool}']"
            )
        return {"body": tool}
    depth: list[int] = []
    for b in bodies:
        depth.append(1 if b["parent"] == -1 else depth[b["parent"]] + 1)
    return {"body": names[int(np.argmax(depth))]}
