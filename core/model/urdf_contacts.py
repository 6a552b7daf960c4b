"""Where a URDF robot touches the floor: contact points, support polygon, edge inertias.

All in the base link frame (z up, REP 103), metres, at the held configuration.

**Lowest points** of a contact link's ``<collision>`` geometry (every ``<collision>`` of the
link; the points within tolerance of the link's lowest z are kept):

- sphere: centre − r ẑ;
- cylinder (its axis u = the z axis of the collision origin): a horizontal cylinder
  (|u_z| < 1e-9) touches along a line, both ends of its bottom generator line are kept
  (centre ± L/2 u − r ẑ); an upright one (u = ±ẑ to 1e-9) stands on its lower disk, kept as 16
  points on its rim; otherwise the lowest point of the lower rim;
- box: its lowest corners (every corner within 1e-9 m of the lowest);
- mesh: its vertices within 1e-6 m of the lowest (``<mesh scale>`` applied), read with
  ``trimesh``; the file is found as :func:`resolve_mesh` says.

**Support polygon**: the convex hull in xy of every contact link's lowest points, collinear and
coincident (1e-6 m) points dropped, clockwise seen from above, z = the lowest contact z.

**Drive** (``platform.drive``, :class:`core.model.system.DriveSpec`): when exactly two contact
links are wheels (a continuous joint on their way from the base link, the only movable one, and
one cylinder collision coaxial with it) on one axle along the base link's y axis, through the
z axis: ``wheel_radius`` = their radius, ``track`` = the distance of their centres, ``l_F`` =
−x of the axle's midpoint P (the base link origin is F).

**Edge inertias**: edge i runs from polygon point i to point i+1 (the last closes the polygon),
unit direction a_i; ``I_i = a_iᵀ [I_c + m (|r|² E − r rᵀ)] a_i`` with r = platform COM − point i
and I_c the platform's inertia about its COM: the platform's moment of inertia about the edge
line, kg m^2.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from tipover.core.errors import InputError
from tipover.core.model.urdf_xml import MAX_URDF_BYTES, MOVABLE, Urdf, parse_floats, parse_origin

MESH_SUFFIXES = (".stl", ".dae", ".obj", ".ply")
HEIGHT_TOLERANCE = 1e-3
"""Contact heights (lowest z of each contact link) must agree to this, m."""


def _inside(path: Path, root: Path) -> bool:
    try:
        path.relative_to(root)
    except ValueError:
        return False
    return True


def resolve_mesh(
    filename: str, folder: Path | None, package_dirs: Sequence[Path], where: str, source: str
) -> Path:
    """The mesh file a ``<mesh filename>`` names.

    ``package://NAME/rest`` is ``DIR/NAME/rest`` for the first ``DIR`` of ``package_dirs``
    where that file exists (as ROS_PACKAGE_PATH does); ``file://`` and plain paths are relative
    to the URDF's folder.  Only files with a mesh suffix (.stl .dae .obj .ply) inside the URDF's
    folder or a package dir are read: ``..`` cannot reach anything else.
    """
    if not filename.lower().endswith(MESH_SUFFIXES):
        raise InputError(
            f"mesh file {filename!r} has no mesh suffix",
            source=source,
            field=where,
            hint=f"one of {' '.join(MESH_SUFFIXES)}",
        )
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://") :].partition("/")
        if not package_dirs:
            raise InputError(
                f"mesh file {filename!r} is in ROS package {package!r}, and no package dir is given",
                source=source,
                field=where,
                hint=f"give --package-dir DIR where DIR/{package}/{rest} exists",
            )
        for d in package_dirs:
            root = (Path(d) / package).resolve()
            cand = (root / rest).resolve()
            if not _inside(cand, root):
                raise InputError(f"mesh path {filename!r} leaves its package", source=source, field=where)
            if cand.is_file():
                return cand
        raise InputError(
            f"mesh file {filename!r} not found in any package dir "
            f"({', '.join(map(os.fspath, package_dirs))})",
            source=source,
            field=where,
            hint=f"give --package-dir DIR where DIR/{package}/{rest} exists",
        )
    text = filename[len("file://") :] if filename.startswith("file://") else filename
    path = Path(text)
    if not path.is_absolute():
        if folder is None:
            raise InputError(
                f"mesh file {filename!r} is relative to the URDF's folder, which is not known",
                source=source,
                field=where,
                hint="give the URDF as a file",
            )
        path = folder / path
    path = path.resolve()
    roots = ([folder.resolve()] if folder is not None else []) + [Path(d).resolve() for d in package_dirs]
    if not any(_inside(path, r) for r in roots):
        raise InputError(
            f"mesh file {filename!r} is outside the URDF's folder and the package dirs",
            source=source,
            field=where,
            hint="give --package-dir DIR for the folder that holds it",
        )
    if not path.is_file():
        raise InputError(f"mesh file {filename!r} not found ({path})", source=source, field=where)
    return path


def _mesh_vertices(path: Path, where: str, source: str) -> np.ndarray:
    """(k, 3) vertices of a mesh file, in its own units (m for URDF meshes)."""
    import trimesh

    if path.stat().st_size > MAX_URDF_BYTES:
        raise InputError(
            f"mesh file {path.name!r} is larger than {MAX_URDF_BYTES // 2**20} MB", source=source, field=where
        )
    try:
        mesh = trimesh.load(os.fspath(path), force="mesh")
        v = np.asarray(mesh.vertices, dtype=float)
    except Exception as e:  # trimesh raises many kinds (and needs pycollada for .dae)
        raise InputError(f"cannot read mesh file {path.name!r}: {e}", source=source, field=where) from None
    if v.ndim != 2 or v.shape[0] == 0 or not np.all(np.isfinite(v)):
        raise InputError(f"mesh file {path.name!r} has no usable vertices", source=source, field=where)
    return v


def _lowest(points: np.ndarray, tol: float) -> np.ndarray:
    return points[points[:, 2] <= points[:, 2].min() + tol]


def geometry_lowest_points(
    el: ET.Element, T: np.ndarray, where: str, source: str, folder: Path | None, package_dirs: Sequence[Path]
) -> np.ndarray:
    """Lowest points (k, 3) of one collision geometry element (sphere, cylinder, box, mesh)
    whose frame has pose ``T`` (4, 4) in the base link frame."""
    tag, R, c = el.tag, T[:3, :3], T[:3, 3]
    at = f"{where}/{tag}"
    z = np.array([0.0, 0.0, 1.0])
    if tag == "sphere":
        (r,) = parse_floats(el.get("radius"), 1, None, f"{at}@radius", source)
        return (c - r * z)[None, :]
    if tag == "cylinder":
        (r,) = parse_floats(el.get("radius"), 1, None, f"{at}@radius", source)
        (length,) = parse_floats(el.get("length"), 1, None, f"{at}@length", source)
        u = R[:, 2]
        if abs(u[2]) < 1e-9:  # lies on its side: the bottom generator line
            return np.stack([c + s * 0.5 * length * u - r * z for s in (1.0, -1.0)])
        cap = c - 0.5 * length * np.sign(u[2]) * u
        perp = z - u[2] * u
        if np.linalg.norm(perp) < 1e-9:  # upright: the lower disk's rim
            t = np.linspace(0.0, 2 * np.pi, 16, endpoint=False)
            return cap + r * np.stack([np.cos(t), np.sin(t), np.zeros_like(t)], axis=1)
        return (cap - r * perp / np.linalg.norm(perp))[None, :]
    if tag == "box":
        size = np.array(parse_floats(el.get("size"), 3, None, f"{at}@size", source))
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
        return _lowest(c + (0.5 * signs * size) @ R.T, 1e-9)
    if tag == "mesh":
        filename = el.get("filename")
        if not filename:
            raise InputError("<mesh> without filename", source=source, field=f"{at}@filename")
        scale = np.array(parse_floats(el.get("scale"), 3, (1.0, 1.0, 1.0), f"{at}@scale", source))
        path = resolve_mesh(filename, folder, package_dirs, f"{at}@filename", source)
        return _lowest(c + (_mesh_vertices(path, f"{at}@filename", source) * scale) @ R.T, 1e-6)
    raise InputError(
        f"unknown collision geometry <{tag}>", source=source, field=at, hint="sphere, cylinder, box or mesh"
    )


def link_lowest_points(
    model: Urdf, link: str, T_b_link: np.ndarray, folder: Path | None, package_dirs: Sequence[Path]
) -> np.ndarray:
    """Lowest points (k, 3) in the base link frame of every ``<collision>`` of ``link``, whose
    pose in the base link frame is ``T_b_link`` (4, 4)."""
    src = model.source
    collisions = model.links[link].element.findall("collision")
    if not collisions:
        raise InputError(
            f"contact link {link!r} has no <collision> geometry",
            source=src,
            field=f"link[@name='{link}']",
            hint="give it a <collision> (e.g. a sphere or cylinder for a wheel), or name another link",
        )
    found = []
    for k, col in enumerate(collisions, start=1):
        where = f"link[@name='{link}']/collision[{k}]"
        _, _, T = parse_origin(col.find("origin"), where, src)
        geom = col.find("geometry")
        shapes = [] if geom is None else list(geom)
        if not shapes:
            raise InputError("<collision> without a geometry", source=src, field=f"{where}/geometry")
        found.append(
            geometry_lowest_points(shapes[0], T_b_link @ T, f"{where}/geometry", src, folder, package_dirs)
        )
    return _lowest(np.concatenate(found), 1e-6)


def support_polygon(points: dict[str, np.ndarray], source: str) -> np.ndarray:
    """The support polygon (m, 3) from each contact link's lowest points {link: (k, 3)}:
    convex hull in xy, clockwise seen from above, z = the lowest contact z."""
    heights = {name: float(p[:, 2].min()) for name, p in points.items()}
    if max(heights.values()) - min(heights.values()) > HEIGHT_TOLERANCE:
        listed = ", ".join(f"{n} {h:.4f} m" for n, h in heights.items())
        raise InputError(
            f"the contact links do not stand on one floor: their lowest points are at {listed} "
            f"(must agree within {HEIGHT_TOLERANCE * 1e3:g} mm)",
            source=source,
            field="contacts",
            hint="hold the suspension joints (--hold) so that all contacts touch the floor, "
            "or name other contacts",
        )
    xy = np.concatenate(list(points.values()))[:, :2]
    hull = convex_hull_cw(xy)
    area2 = (
        0.0
        if len(hull) < 3
        else float(np.sum(hull[:, 0] * np.roll(hull[:, 1], -1) - np.roll(hull[:, 0], -1) * hull[:, 1]))
    )
    if len(hull) < 3 or abs(area2) < 1e-6:
        raise InputError(
            f"contacts do not span a polygon: {', '.join(points)} touch the floor along a line or at a point",
            source=source,
            field="contacts",
            hint="name every link the robot stands on (wheels and casters)",
        )
    z = min(heights.values())
    return np.column_stack([hull, np.full(len(hull), z)])


def convex_hull_cw(xy: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Convex hull (m, 2) of points (k, 2), clockwise seen from above (z up), without collinear
    points (turn below ``tol`` relative to the edge lengths); points closer than 1e-6 m count as
    one (Andrew's monotone chain)."""
    pts = np.unique(np.asarray(xy, dtype=float), axis=0)  # sorted by x, then y
    if len(pts) > 8:  # many (mesh vertices): the hull's corners first, then without near-duplicates
        pts = _chain(pts, tol)
        pts = pts[np.lexsort((pts[:, 1], pts[:, 0]))]
    kept: list[np.ndarray] = []
    for p in pts:
        if not any(np.linalg.norm(p - q) < 1e-6 for q in kept):
            kept.append(p)
    if len(kept) < 3:
        return np.array(kept).reshape(-1, 2)
    ccw = _chain(np.array(kept), tol)
    return np.concatenate([ccw[:1], ccw[:0:-1]]) if len(ccw) else ccw


def _chain(pts: np.ndarray, tol: float) -> np.ndarray:
    """Counter-clockwise hull of points (k, 2) sorted by x then y."""

    def turn(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
        """Positive for a left (counter-clockwise) turn, relative to the edge lengths."""
        cross = (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
        return float(cross / max(np.linalg.norm(a - o) * np.linalg.norm(b - a), 1e-300))

    def half(seq: np.ndarray) -> list[np.ndarray]:
        out: list[np.ndarray] = []
        for p in seq:
            while len(out) >= 2 and turn(out[-2], out[-1], p) <= tol:
                out.pop()
            out.append(p)
        return out

    return np.array(half(pts)[:-1] + half(pts[::-1])[:-1]).reshape(-1, 2)


def edge_inertias(polygon: np.ndarray, mass: float, com: np.ndarray, I_c: np.ndarray) -> np.ndarray:
    """Moment of inertia (m,) kg m^2 of the platform (mass kg, COM (3,) m, I_c (3, 3) about its
    COM) about each polygon edge line i -> i+1 (polygon (m, 3) in the base link frame)."""
    e = np.roll(polygon, -1, axis=0) - polygon
    a = e / np.linalg.norm(e, axis=1, keepdims=True)
    out = []
    for p, ai in zip(polygon, a, strict=True):
        r = com - p
        J = I_c + mass * (r @ r * np.eye(3) - np.outer(r, r))
        out.append(float(ai @ J @ ai))
    return np.array(out)


def drive_wheels(
    model: Urdf, contacts: Sequence[str], place: dict[str, tuple[int, np.ndarray]], up: Sequence[str]
) -> dict[str, float] | None:
    """``{"wheel_radius", "track", "l_F"}`` (m) of a differential drive recognised among the
    contact links (module docstring), None when there is none; ``place[link] = (owner, T (4, 4)
    in the base link frame)``, ``up`` the joints above the base link."""
    wheels = []
    for c in contacts:
        path = [j for j in model.ancestors(c) if j not in up and model.joints[j].type in MOVABLE]
        collisions = model.links[c].element.findall("collision")
        geometry = collisions[0].find("geometry") if len(collisions) == 1 else None
        shapes = [] if geometry is None else list(geometry)
        if len(path) != 1 or model.joints[path[0]].type != "continuous" or len(shapes) != 1:
            continue
        if shapes[0].tag != "cylinder":
            continue
        j = model.joints[path[0]]
        axis = place[j.child][1][:3, :3] @ j.axis
        T = place[c][1] @ parse_origin(collisions[0].find("origin"), "", model.source)[2]
        (r,) = parse_floats(shapes[0].get("radius"), 1, None, f"link[@name='{c}']/collision[1]", model.source)
        if abs(abs(T[:3, 2] @ axis) - 1.0) < 1e-9 and abs(abs(axis[1]) - 1.0) < 1e-9:
            wheels.append((T[:3, 3], r))
    if len(wheels) != 2:
        return None
    (c1, r1), (c2, r2) = wheels
    mid = 0.5 * (c1 + c2)
    if abs(r1 - r2) > 1e-9 or abs(c1[0] - c2[0]) > 1e-6 or abs(c1[2] - c2[2]) > 1e-6 or abs(mid[1]) > 1e-6:
        return None
    return {"wheel_radius": r1, "track": float(abs(c1[1] - c2[1])), "l_F": float(-mid[0]) + 0.0}
