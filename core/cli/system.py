"""``tipover system``: make, export and inspect system files (docs/urdf.md).

``tipover system from-urdf ROBOT.urdf --contacts LINK[,LINK...] [--base-link LINK]
[--hold JOINT=VALUE ...] [--package-dir DIR ...] [--tool LINK] [--name NAME] --out SYSTEM.json``
writes the system file of a URDF robot; ``tipover system to-urdf SYSTEM.json [--params P.json]
[--out ROBOT.urdf]`` writes an MDH system as a URDF (stdout by default); ``tipover system show
SYSTEM.json`` prints what a system file describes.  Files are written to a temporary name and
renamed, so a failure stores nothing.  Bad input: exit code 2, one line on stderr.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

from tipover.core.cli.arguments import check_suffix
from tipover.core.errors import InputError


def add_system_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """The ``system`` subcommand and its three actions."""
    a = sub.add_parser("system", help="make a system file from a URDF, export one as URDF, show one")
    acts = a.add_subparsers(dest="action", required=True)
    f = acts.add_parser("from-urdf", help="the system file of a URDF robot (arm.tree, platform, polygon)")
    f.add_argument("urdf", metavar="ROBOT.urdf")
    f.add_argument(
        "--contacts",
        action="append",
        required=True,
        metavar="LINK[,LINK...]",
        help="the links the robot stands on (wheels, casters); comma-separated, repeatable",
    )
    f.add_argument("--base-link", metavar="LINK", help="the platform frame (default: the URDF's root link)")
    f.add_argument(
        "--hold",
        action="append",
        default=[],
        metavar="JOINT=VALUE",
        help="hold a joint at VALUE (rad or m); repeatable (contact-path joints default to 0)",
    )
    f.add_argument(
        "--package-dir",
        action="append",
        default=[],
        metavar="DIR",
        help="where package://NAME/... meshes are looked up (DIR/NAME/...); repeatable, first match wins",
    )
    f.add_argument(
        "--tool", metavar="LINK", help="the link payloads are held at (default: end of the longest chain)"
    )
    f.add_argument("--name", help="the system's name (default: the URDF robot's)")
    f.add_argument("--out", required=True, metavar="SYSTEM.json", help="the system file to write")
    f.set_defaults(run=from_urdf_command)
    t = acts.add_parser("to-urdf", help="an MDH system as a URDF (for RViz, Foxglove)")
    t.add_argument("system", metavar="SYSTEM.json")
    t.add_argument("--params", metavar="P.json", help="link inertials (default: the built-in reference set)")
    t.add_argument("--out", metavar="ROBOT.urdf", help="the URDF to write (default: stdout)")
    t.set_defaults(run=to_urdf_command)
    s = acts.add_parser("show", help="what a system file describes")
    s.add_argument("system", metavar="SYSTEM.json")
    s.set_defaults(run=show_command)


def parse_hold(items: list[str]) -> dict[str, float]:
    """``JOINT=VALUE`` options as ``{joint: value}`` (rad or m)."""
    out: dict[str, float] = {}
    for item in items:
        joint, sep, text = item.partition("=")
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not sep or not joint or not math.isfinite(value):
            raise InputError(
                f"--hold {item!r}: expected JOINT=VALUE with a finite number",
                hint="e.g. --hold wheel_left_joint=0",
            )
        out[joint] = value
    return out


def write_atomic(path: str, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder, then rename."""
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".tipover-", suffix=".part", dir=folder)
    try:
        with os.fdopen(fd, "w") as out:
            out.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def from_urdf_command(args: argparse.Namespace) -> int:
    from tipover.core.model.urdf import system_from_urdf

    check_suffix(args.out, "--out", (".json",))
    contacts = [c.strip() for item in args.contacts for c in item.split(",") if c.strip()]
    doc = system_from_urdf(
        args.urdf,
        contacts=contacts,
        base_link=args.base_link,
        hold=parse_hold(args.hold),
        package_dirs=args.package_dir,
        name=args.name,
        tool=args.tool,
    )
    write_atomic(args.out, json.dumps(doc, indent=1) + "\n")
    tree = doc["arm"]["tree"]
    n = len({b["joint"] for b in tree["bodies"] if b["mimic"] is None})
    print(
        f"wrote {args.out}: {len(tree['bodies'])} bodies, {n} trajectory coordinates, "
        f"{len(tree['held'])} held joints, support polygon of "
        f"{len(doc['platform']['support_polygon'])} points"
    )
    for w in doc["source"].get("warnings", []):
        print(f"warning: {w}", file=sys.stderr)
    return 0


def to_urdf_command(args: argparse.Namespace) -> int:
    from tipover.core.model.system import load_system
    from tipover.core.model.urdf_export import system_to_urdf
    from tipover.core.parameters.parameter_set import load_parameters

    check_suffix(args.out, "--out", (".urdf",))
    system = load_system(args.system)
    standard = load_parameters(args.params, system).p_std if args.params else None
    text = system_to_urdf(system, standard)
    if args.out:
        write_atomic(args.out, text)
    else:
        sys.stdout.write(text)
    return 0


def _fmt(v: Any) -> str:
    return "[" + ", ".join(f"{x:.6g}" for x in v) + "]"


def show_command(args: argparse.Namespace) -> int:
    import numpy as np

    from tipover.core.model.system import load_system
    from tipover.core.model.tree import PRISMATIC

    s = load_system(args.system)
    t = s.tree
    lines = [f"system: {s.name}", "units: SI (m, rad, kg, kg m^2, N, N m)"]
    if s.dh is not None:
        lines.append(
            "arm: MDH chain; base wrench columns fx fy fz mx my mz in S_0 (the arm base frame), "
            "about its origin"
        )
    else:
        lines.append(
            f"arm: kinematic tree from a URDF; base wrench columns fx fy fz mx my mz in the base link "
            f"frame {t.base_link!r} (z up), about its origin"
        )
    lines.append(f"trajectory coordinates ({t.n_coordinates}; CSV columns q1..q{t.n_coordinates}):")
    for k, joint in enumerate(t.coordinate_names):
        i = t.joint_names.index(joint)
        kind = "prismatic" if t.kind[i] == PRISMATIC else "revolute"
        unit = "m" if kind == "prismatic" else "rad"
        lo, hi = t.limits[k]
        lim = (
            "no limits" if not (np.isfinite(lo) or np.isfinite(hi)) else f"limits [{lo:.6g}, {hi:.6g}] {unit}"
        )
        lines.append(f"  q{k + 1} = {joint}: {kind}, {lim}")
    followers = [
        f"  {t.joint_names[i]} = {t.multiplier[i]:g} * {t.coordinate_names[t.coordinate[i]]} "
        f"+ {t.offset[i]:g}"
        for i in range(t.n_bodies)
        if t.joint_names[i] not in t.coordinate_names
    ]
    if followers:
        lines += ["mimic joints:", *followers]
    lines.append(f"held joints ({len(t.held)}):" + ("" if t.held else " none"))
    lines += [f"  {name} = {value:.6g}" for name, value in t.held]
    lines.append(f"bodies ({t.n_bodies}, parent first; the platform is the root):")
    for i in range(t.n_bodies):
        parent = "platform" if t.parent[i] < 0 else t.body_names[t.parent[i]]
        lines.append(f"  {t.body_names[i]} <- {parent} (joint {t.joint_names[i]})")
    lines.append(f"tool (payload site S_e): on body {t.body_names[t.tool_body]} at {_fmt(t.p_tool)} m")
    frame = "S_b" if s.dh is not None else t.base_link
    lines.append(f"platform mass {s.lower_mass:.6g} kg, COM {_fmt(_com(s))} m in {frame}")
    for name, m, c in zip(s.body_names, s.body_mass, s.body_com_b, strict=True):
        lines.append(f"  {name}: {m:.6g} kg at {_fmt(c)} m")
    d = s.drive
    lines.append(
        f"drive: wheel radius {d.wheel_radius:.6g} m, track {d.track:.6g} m, l_F {d.l_F:.6g} m, "
        f"yaw inertia {d.yaw_inertia:.6g} kg m^2"
    )
    lines += [f"  assumption: {a}" for a in (*s.assumptions, *d.assumptions())]
    lines.append(f"support polygon ({s.n_edges} points, clockwise seen from above, m in {frame}):")
    lines += [f"  p{i + 1} = {_fmt(p)}" for i, p in enumerate(s.polygon_b)]
    lines.append("edge inertias (edge i: point i -> i+1), kg m^2:")
    lines += [f"  e{i + 1}: {v:.6g}" for i, v in enumerate(s.edge_inertia)]
    print("\n".join(lines))
    return 0


def _com(s: Any) -> Any:
    """The lower bodies' common centre of mass (3,), m."""
    m = s.body_mass
    return (m[:, None] * s.body_com_b).sum(axis=0) / m.sum()
