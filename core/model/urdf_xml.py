"""Read a URDF safely into plain records, and check that it describes one tree.

Hostile input is expected (the service takes uploads): the XML goes through
``defusedxml.ElementTree`` with DTDs and entity declarations refused (no entity expansion, no
external references), and a file of more than :data:`MAX_URDF_BYTES` is refused before parsing.
Only the URDF elements the model needs are read, with our own code: ``robot``, its ``link``
children (``inertial``: ``origin``, ``mass``, ``inertia``; ``collision`` elements are kept as
XML for :mod:`core.model.urdf_contacts`) and its ``joint`` children (``parent``, ``child``,
``origin``, ``axis``, ``limit``, ``mimic``); ``gazebo``, ``transmission`` and the rest are
ignored.

Every problem is an :class:`~core.errors.InputError` whose ``field`` names the URDF element in
an XPath-like form, e.g. ``joint[@name='arm_1_joint']/origin@rpy`` or
``link[@name='x']/inertial/mass@value``.

Units as in the URDF: m, rad, kg, kg m^2.  Poses are homogeneous (4, 4) transforms: a joint's
``T`` is its ``<origin>``, the pose of the child link frame in the parent link frame at q = 0
(``R = Rz(yaw) Ry(pitch) Rx(roll)``, SPEC §8).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import defusedxml
import defusedxml.ElementTree as SafeET
import numpy as np

from tipover.core.errors import InputError
from tipover.core.frames import homogeneous
from tipover.core.model.tree import rpy_matrix

MAX_URDF_BYTES = 50 * 1024 * 1024
"""Largest URDF (and mesh file) read, bytes: refused before parsing."""
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
MOVABLE = ("revolute", "continuous", "prismatic")
INERTIA_TOLERANCE = 1e-6
"""An inertia whose smallest eigenvalue is below -1e-12 kg m^2 is reported; below -this, refused
(real files carry tiny inconsistent ones, e.g. TIAGo's antennas: -3.5e-8 kg m^2 for 1 mg)."""


@dataclass(frozen=True, eq=False)
class Inertial:
    """A link's ``<inertial>``: mass kg, ``T`` (4, 4) the inertial frame in the link frame (its
    origin the COM), ``I_c`` (3, 3) kg m^2 about the COM in the inertial frame's axes."""

    mass: float
    T: np.ndarray
    I_c: np.ndarray
    warning: str | None = None


@dataclass(frozen=True, eq=False)
class Link:
    name: str
    inertial: Inertial | None
    element: ET.Element = field(repr=False)


@dataclass(frozen=True, eq=False)
class Joint:
    """A ``<joint>``: ``T`` (4, 4) its origin in the parent link frame, ``axis`` (3,) unit, in
    the joint (= child link) frame; ``limits`` (lower, upper) rad or m, None when unlimited
    (continuous) or not given; ``mimic`` (leader joint, multiplier, offset) or None."""

    name: str
    type: str
    parent: str
    child: str
    T: np.ndarray
    axis: np.ndarray
    limits: tuple[float, float] | None
    mimic: tuple[str, float, float] | None
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]


@dataclass(frozen=True, eq=False)
class Urdf:
    """A parsed, tree-checked URDF: links and joints in document order, ``root`` the link no
    joint hangs from, ``parent_joint[link]`` the joint a link hangs from, ``children[link]``
    the joints hanging from it (document order)."""

    name: str
    source: str
    links: dict[str, Link]
    joints: dict[str, Joint]
    root: str
    parent_joint: dict[str, str]
    children: dict[str, list[str]]

    @property
    def warnings(self) -> list[str]:
        """What was accepted but is doubtful (slightly non-physical inertias)."""
        return [lk.inertial.warning for lk in self.links.values() if lk.inertial and lk.inertial.warning]

    def error(self, message: str, where: str | None = None, hint: str | None = None) -> InputError:
        """An :class:`InputError` about this file; ``where`` the element (XPath-like)."""
        return InputError(message, source=self.source, field=where, hint=hint)

    def ancestors(self, link: str) -> list[str]:
        """The joints from the root down to ``link`` (root first)."""
        out: list[str] = []
        while link in self.parent_joint:
            j = self.parent_joint[link]
            out.append(j)
            link = self.joints[j].parent
        return out[::-1]

    def subtree_joints(self, link: str) -> list[str]:
        """Every joint below ``link`` (depth first, document order)."""
        out: list[str] = []
        stack = list(reversed(self.children[link]))
        while stack:
            j = stack.pop()
            out.append(j)
            stack.extend(reversed(self.children[self.joints[j].child]))
        return out


def _where(kind: str, name: str | None, rest: str = "") -> str:
    return f"{kind}[@name='{name}']{rest}" if name is not None else f"{kind}{rest}"


def parse_floats(
    text: str | None, n: int, default: tuple[float, ...] | None, where: str, source: str
) -> tuple:
    """``n`` finite numbers separated by white space from an attribute's text; ``default`` when
    the attribute is absent (None: it is required)."""
    if text is None:
        if default is None:
            raise InputError("required attribute missing", source=source, field=where)
        return default
    parts = text.split()
    if len(parts) != n:
        raise InputError(
            f"expected {n} number{'s' if n > 1 else ''}, got {len(parts)} ({text.strip()!r})",
            source=source,
            field=where,
            hint=f"write {n} numbers separated by spaces" if n > 1 else "write one number",
        )
    out = []
    for p in parts:
        try:
            v = float(p)
        except ValueError:
            raise InputError(f"{p!r} is not a number", source=source, field=where) from None
        if not math.isfinite(v):
            raise InputError(f"{p!r} is not a finite number", source=source, field=where)
        out.append(v)
    return tuple(out)


def parse_origin(elem: ET.Element | None, where: str, source: str) -> tuple[tuple, tuple, np.ndarray]:
    """``<origin xyz rpy>`` (both default 0) -> (xyz, rpy, T (4, 4))."""
    if elem is None:
        xyz: tuple = (0.0, 0.0, 0.0)
        rpy: tuple = (0.0, 0.0, 0.0)
    else:
        xyz = parse_floats(elem.get("xyz"), 3, (0.0, 0.0, 0.0), f"{where}/origin@xyz", source)
        rpy = parse_floats(elem.get("rpy"), 3, (0.0, 0.0, 0.0), f"{where}/origin@rpy", source)
    return xyz, rpy, homogeneous(rpy_matrix(rpy), xyz)


def parse_xml(data: bytes, source: str) -> ET.Element:
    """The ``<robot>`` element of URDF bytes, parsed with DTDs and entities refused."""
    if len(data) > MAX_URDF_BYTES:
        raise InputError(
            f"the URDF is {len(data) / 2**20:.1f} MB, more than the {MAX_URDF_BYTES // 2**20} MB accepted",
            source=source,
        )
    try:
        root = SafeET.fromstring(data, forbid_dtd=True, forbid_entities=True, forbid_external=True)
    except defusedxml.DTDForbidden:
        raise InputError(
            "the file declares a DTD (<!DOCTYPE ...>), which is refused (entity expansion)",
            source=source,
            hint="a URDF needs no DTD: remove the <!DOCTYPE> declaration",
        ) from None
    except defusedxml.DefusedXmlException as e:
        raise InputError(f"refused XML construct: {e}", source=source) from None
    except ET.ParseError as e:
        line, col = e.position
        raise InputError(
            f"not well-formed XML: {e.msg if hasattr(e, 'msg') else e}",
            source=source,
            row=line,
            hint=f"at line {line}, column {col + 1}",
        ) from None
    tag = root.tag.rsplit("}", 1)[-1]
    if tag != "robot":
        raise InputError(
            f"the root element is <{tag}>, not <robot>", source=source, field=tag, hint="is this a URDF file?"
        )
    return root


def _inertial(elem: ET.Element, link: str, source: str) -> Inertial:
    where = _where("link", link, "/inertial")
    _, _, T = parse_origin(elem.find("origin"), where, source)
    mass_el = elem.find("mass")
    if mass_el is None:
        raise InputError("<inertial> without <mass>", source=source, field=where)
    (m,) = parse_floats(mass_el.get("value"), 1, None, f"{where}/mass@value", source)
    if m < 0:
        raise InputError(
            f"negative mass {m:g} kg", source=source, field=f"{where}/mass@value", hint="a mass is >= 0"
        )
    in_el = elem.find("inertia")
    if in_el is None:
        raise InputError("<inertial> without <inertia>", source=source, field=where)
    names = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    v = [parse_floats(in_el.get(k), 1, None, f"{where}/inertia@{k}", source)[0] for k in names]
    I_c = np.array([[v[0], v[1], v[2]], [v[1], v[3], v[4]], [v[2], v[4], v[5]]])
    low = float(np.linalg.eigvalsh(I_c).min())
    if low < -INERTIA_TOLERANCE:
        raise InputError(
            f"the inertia matrix is not positive semi-definite (smallest eigenvalue {low:.3g} kg m^2)",
            source=source,
            field=f"{where}/inertia",
            hint="check the signs of ixy ixz iyz (URDF: the inertia tensor's entries, "
            "not products of inertia)",
        )
    warning = None
    if low < -1e-12:
        warning = (
            f"{where}/inertia: not positive semi-definite (smallest eigenvalue {low:.3g} kg m^2, "
            f"within the {INERTIA_TOLERANCE:g} tolerated), used as given"
        )
    return Inertial(mass=m, T=T, I_c=I_c, warning=warning)


def _link(elem: ET.Element, source: str) -> Link:
    name = elem.get("name")
    if not name:
        raise InputError("a <link> without a name", source=source, field="link", hint='add name="..."')
    inertial = elem.find("inertial")
    return Link(
        name=name, inertial=None if inertial is None else _inertial(inertial, name, source), element=elem
    )


def _joint(elem: ET.Element, source: str) -> Joint:
    name = elem.get("name")
    if not name:
        raise InputError("a <joint> without a name", source=source, field="joint", hint='add name="..."')
    where = _where("joint", name)
    kind = elem.get("type")
    if kind not in JOINT_TYPES:
        raise InputError(
            f"unknown joint type {kind!r}",
            source=source,
            field=f"{where}@type",
            hint=f"one of {', '.join(JOINT_TYPES)}",
        )
    ends = []
    for tag in ("parent", "child"):
        el = elem.find(tag)
        link = None if el is None else el.get("link")
        if not link:
            raise InputError(f"joint without <{tag} link=...>", source=source, field=f"{where}/{tag}@link")
        ends.append(link)
    xyz, rpy, T = parse_origin(elem.find("origin"), where, source)
    axis_el = elem.find("axis")
    axis = np.array(
        parse_floats(
            None if axis_el is None else axis_el.get("xyz"), 3, (1.0, 0.0, 0.0), f"{where}/axis@xyz", source
        )
    )
    norm = float(np.linalg.norm(axis))
    if kind in MOVABLE and not norm > 1e-9:
        raise InputError(
            "the joint axis is zero", source=source, field=f"{where}/axis@xyz", hint="give a unit vector"
        )
    axis = axis / norm if norm > 1e-9 else np.array([1.0, 0.0, 0.0])
    limits = None
    lim = elem.find("limit")
    if kind in ("revolute", "prismatic") and lim is not None:
        (lo,) = parse_floats(lim.get("lower"), 1, (0.0,), f"{where}/limit@lower", source)
        (hi,) = parse_floats(lim.get("upper"), 1, (0.0,), f"{where}/limit@upper", source)
        if lo > hi:
            raise InputError(
                f"lower limit {lo:g} > upper limit {hi:g}", source=source, field=f"{where}/limit"
            )
        limits = (lo, hi)
    mimic = None
    mim = elem.find("mimic")
    if mim is not None and kind in MOVABLE:
        leader = mim.get("joint")
        if not leader:
            raise InputError("<mimic> without joint=...", source=source, field=f"{where}/mimic@joint")
        (mult,) = parse_floats(mim.get("multiplier"), 1, (1.0,), f"{where}/mimic@multiplier", source)
        (off,) = parse_floats(mim.get("offset"), 1, (0.0,), f"{where}/mimic@offset", source)
        mimic = (leader, mult, off)
    return Joint(name, kind, ends[0], ends[1], T, axis, limits, mimic, xyz, rpy)


def read_urdf(data: bytes, source: str) -> Urdf:
    """Parse URDF bytes and check the tree: unique names, joints between defined links, at most
    one parent per link (a second one closes a chain), exactly one root, no cycle."""
    robot = parse_xml(data, source)
    links: dict[str, Link] = {}
    joints: dict[str, Joint] = {}
    for el in robot.findall("link"):
        lk = _link(el, source)
        if lk.name in links:
            raise InputError("link defined twice", source=source, field=_where("link", lk.name))
        links[lk.name] = lk
    for el in robot.findall("joint"):
        j = _joint(el, source)
        if j.name in joints:
            raise InputError("joint defined twice", source=source, field=_where("joint", j.name))
        joints[j.name] = j
    if not links:
        raise InputError("the URDF defines no <link>", source=source, field="robot")
    parent_joint: dict[str, str] = {}
    children: dict[str, list[str]] = {name: [] for name in links}
    for j in joints.values():
        for tag, link in (("parent", j.parent), ("child", j.child)):
            if link not in links:
                raise InputError(
                    f"joint {j.name!r} names {tag} link {link!r}, which the URDF does not define",
                    source=source,
                    field=_where("joint", j.name, f"/{tag}@link"),
                    hint="define the link or correct the name",
                )
        if j.parent == j.child:
            raise InputError("a joint from a link to itself", source=source, field=_where("joint", j.name))
        if j.child in parent_joint:
            raise InputError(
                f"closed chain: link {j.child!r} is the child of joint {parent_joint[j.child]!r} and of "
                f"joint {j.name!r}",
                source=source,
                field=_where("joint", j.name, "/child@link"),
                hint="a URDF is a tree: every link hangs from at most one joint; cut the loop",
            )
        parent_joint[j.child] = j.name
        children[j.parent].append(j.name)
    roots = [name for name in links if name not in parent_joint]
    if len(roots) > 1:
        raise InputError(
            f"the URDF has {len(roots)} root links (links no joint hangs from): {', '.join(roots)}",
            source=source,
            field=_where("link", roots[1]),
            hint="connect every link to the robot by a joint, or remove the stray links",
        )
    if not roots:
        first = next(iter(joints))
        raise InputError(
            "the joints form a cycle: no link is the root", source=source, field=_where("joint", first)
        )
    model = Urdf(robot.get("name") or "robot", source, links, joints, roots[0], parent_joint, children)
    reached = {roots[0]} | {joints[j].child for j in model.subtree_joints(roots[0])}
    lost = [name for name in links if name not in reached]
    if lost:
        raise InputError(
            f"the joints form a cycle through link {lost[0]!r} (not reachable from the root {roots[0]!r})",
            source=source,
            field=_where("joint", parent_joint[lost[0]]),
            hint="a URDF is a tree: cut the loop",
        )
    return model
