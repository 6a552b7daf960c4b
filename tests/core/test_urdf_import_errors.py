"""``tipover system from-urdf`` on malformed and hostile URDFs: exit code 2, one line on stderr
naming the URDF element, and no --out file; plus the collision geometries' lowest points and
``tipover system show``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tipover.core.cli.main import main
from tipover.core.model.system import load_system
from tipover.core.model.urdf import system_from_urdf
from tipover.core.model.urdf_contacts import geometry_lowest_points

from .urdf_cases import SHARE, TIAGO, TIAGO_CONTACTS

CART = """<?xml version="1.0"?>
<robot name="cart">
  <link name="platform">
    <inertial><origin xyz="0 0 0.2"/><mass value="20"/>
      <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
  </link>
  <link name="w1"><collision><geometry><sphere radius="0.05"/></geometry></collision></link>
  <link name="w2"><collision><geometry><sphere radius="0.05"/></geometry></collision></link>
  <link name="w3"><collision><geometry><sphere radius="0.05"/></geometry></collision></link>
  <link name="w4"><collision><geometry><sphere radius="0.05"/></geometry></collision></link>
  <joint name="w1_joint" type="fixed"><parent link="platform"/><child link="w1"/>
    <origin xyz="0.3 0.2 0"/></joint>
  <joint name="w2_joint" type="fixed"><parent link="platform"/><child link="w2"/>
    <origin xyz="0.3 -0.2 0"/></joint>
  <joint name="w3_joint" type="fixed"><parent link="platform"/><child link="w3"/>
    <origin xyz="-0.3 -0.2 0"/></joint>
  <joint name="w4_joint" type="fixed"><parent link="platform"/><child link="w4"/>
    <origin xyz="-0.3 0.2 0"/></joint>
  <link name="link1">
    <inertial><origin xyz="0 0 0.1"/><mass value="2"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <joint name="j1" type="revolute"><parent link="platform"/><child link="link1"/>
    <origin xyz="0 0 0.4" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <link name="link2">
    <inertial><mass value="1"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <joint name="j2" type="revolute"><parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0.2"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <link name="finger">
    <inertial><mass value="0.1"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <collision><geometry><sphere radius="0.01"/></geometry></collision>
  </link>
  <joint name="jf" type="prismatic"><parent link="link1"/><child link="finger"/>
    <origin xyz="0.1 0 0.1"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.05" effort="1" velocity="1"/></joint>
</robot>
"""
CONTACTS = "w1,w2,w3,w4"
BOMB = b"""<?xml version="1.0"?>
<!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
<!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">]>
<robot name="&lol3;"><link name="a"/></robot>
"""
EXTERNAL = b"""<?xml version="1.0"?>
<!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]><robot name="&x;"><link name="a"/></robot>
"""


def edit(old: str, new: str) -> str:
    assert old in CART
    return CART.replace(old, new, 1)


J1_ORIGIN = '<origin xyz="0 0 0.4" rpy="0 0 0"/>'
MALFORMED = [
    # (id, URDF text, extra CLI arguments, what stderr must name)
    ("not-xml", "this is <not xml", [], "not well-formed XML"),
    ("xml-bomb", BOMB, [], "DTD"),
    ("external-entity", EXTERNAL, [], "DTD"),
    ("root-not-robot", "<model name='x'><link name='a'/></model>", [], "<model>"),
    (
        "missing-link",
        edit('<parent link="link1"/><child link="link2"/>', '<parent link="nope"/><child link="link2"/>'),
        [],
        "joint[@name='j2']/parent@link",
    ),
    ("two-roots", edit("</robot>", '<link name="stray"/></robot>'), [], "stray"),
    (
        "closed-chain",
        edit(
            "</robot>",
            '<joint name="loop" type="fixed"><parent link="platform"/><child link="link2"/></joint></robot>',
        ),
        [],
        "joint[@name='loop']/child@link",
    ),
    (
        "floating-joint",
        edit('name="j2" type="revolute"', 'name="j2" type="floating"'),
        [],
        "joint[@name='j2']@type",
    ),
    (
        "planar-base",
        edit('name="j1" type="revolute"', 'name="j1" type="planar"'),
        [],
        "joint[@name='j1']@type",
    ),
    (
        "unknown-joint-type",
        edit('name="j1" type="revolute"', 'name="j1" type="ball"'),
        [],
        "joint[@name='j1']@type",
    ),
    (
        "missing-mesh",
        edit(
            '<link name="w1"><collision><geometry><sphere radius="0.05"/>',
            '<link name="w1"><collision><geometry><mesh filename="meshes/w1.stl"/>',
        ),
        [],
        "link[@name='w1']/collision[1]/geometry/mesh@filename",
    ),
    (
        "not-a-mesh-file",
        edit(
            '<link name="w1"><collision><geometry><sphere radius="0.05"/>',
            '<link name="w1"><collision><geometry><mesh filename="/etc/passwd"/>',
        ),
        [],
        "no mesh suffix",
    ),
    (
        "mesh-escapes-package",
        edit(
            '<link name="w1"><collision><geometry><sphere radius="0.05"/>',
            '<link name="w1"><collision><geometry>'
            '<mesh filename="package://example-robot-data/../../x.stl"/>',
        ),
        ["--package-dir", str(SHARE)],
        "leaves its package",
    ),
    (
        "body-without-mass",
        edit(
            '<link name="link2">\n    <inertial><mass value="1"/>\n      <inertia ixx="0.01" '
            'ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>',
            '<link name="link2">',
        ),
        [],
        "link[@name='link2']/inertial",
    ),
    (
        "negative-mass",
        edit('<mass value="2"/>', '<mass value="-2"/>'),
        [],
        "link[@name='link1']/inertial/mass@value",
    ),
    (
        "inertia-not-psd",
        edit('ixx="0.01" ixy="0" ixz="0" iyy="0.01"', 'ixx="-0.01" ixy="0" ixz="0" iyy="0.01"'),
        [],
        "link[@name='link1']/inertial/inertia",
    ),
    (
        "origin-two-numbers",
        edit(J1_ORIGIN, '<origin xyz="1 2" rpy="0 0 0"/>'),
        [],
        "joint[@name='j1']/origin@xyz",
    ),
    (
        "origin-not-a-number",
        edit(J1_ORIGIN, '<origin xyz="0 0 0.4" rpy="0 zero 0"/>'),
        [],
        "joint[@name='j1']/origin@rpy",
    ),
    ("zero-axis", edit('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>'), [], "joint[@name='j1']/axis@xyz"),
    ("contact-not-on-platform", CART, ["--contacts", "finger"], "joint[@name='j1']"),
    ("contacts-on-a-line", CART, ["--contacts", "w1,w2"], "do not span a polygon"),
    (
        "contacts-heights-differ",
        edit('<origin xyz="0.3 0.2 0"/>', '<origin xyz="0.3 0.2 -0.01"/>'),
        [],
        "w1 -0.0600 m",
    ),
    ("contact-without-collision", CART, ["--contacts", "platform,w1,w2,w3"], "link[@name='platform']"),
    ("unknown-hold", CART, ["--hold", "nope_joint=0"], "'nope_joint'"),
    ("hold-not-a-number", CART, ["--hold", "j1=abc"], "JOINT=VALUE"),
    ("hold-outside-limits", CART, ["--hold", "j2=2.5"], "joint[@name='j2']/limit"),
    ("unknown-contact", CART, ["--contacts", "w1,w2,w9"], "'w9'"),
    ("unknown-base-link", CART, ["--base-link", "chassis"], "'chassis'"),
    ("base-link-above-moving-joint", CART, ["--base-link", "link2"], "joint[@name='j1']@type"),
    (
        "mimic-missing-joint",
        edit('<axis xyz="0 1 0"/>', '<axis xyz="0 1 0"/><mimic joint="ghost"/>'),
        [],
        "joint[@name='j2']/mimic@joint",
    ),
    ("everything-held", CART, ["--hold", "j1=0", "--hold", "j2=0", "--hold", "jf=0"], "nothing moves"),
]


@pytest.mark.parametrize(
    ("text", "extra", "needle"), [m[1:] for m in MALFORMED], ids=[m[0] for m in MALFORMED]
)
def test_malformed_urdf_exit_2_names_the_element_and_writes_nothing(tmp_path, capsys, text, extra, needle):
    urdf = tmp_path / "robot.urdf"
    urdf.write_bytes(text if isinstance(text, bytes) else text.encode())
    out = tmp_path / "system.json"
    args = ["system", "from-urdf", str(urdf), "--out", str(out)]
    if "--contacts" not in extra:
        args += ["--contacts", CONTACTS]
    rc = main(args + extra)
    err = capsys.readouterr().err
    assert rc == 2
    assert needle in err and ("robot.urdf" in err or "JOINT=VALUE" in needle)
    assert err.startswith("tipover: error: ") and err.count("\n") == 1, err
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["robot.urdf"]


def test_the_cart_template_itself_imports():
    s = load_system(system_from_urdf(CART.encode(), contacts=CONTACTS.split(",")))
    assert s.tree.coordinate_names == ("j1", "j2", "jf")
    np.testing.assert_allclose(s.polygon_b[:, 2], -0.05)


def test_too_large_file_is_refused_before_parsing(tmp_path, capsys):
    big = tmp_path / "big.urdf"
    with open(big, "wb") as f:
        f.truncate(50 * 1024 * 1024 + 1)
    assert main(["system", "from-urdf", str(big), "--contacts", "a", "--out", str(tmp_path / "s.json")]) == 2
    assert "50 MB" in capsys.readouterr().err


def test_real_process_from_urdf_error_and_success(tmp_path):
    cmd = [sys.executable, "-m", "tipover.core.cli", "system", "from-urdf"]
    out = tmp_path / "tiago.json"
    r = subprocess.run(
        [
            *cmd,
            str(TIAGO),
            "--contacts",
            "wheel_right_link,wheel_left_link",
            "--package-dir",
            str(SHARE),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2 and "do not span a polygon" in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()
    r = subprocess.run(
        [
            *cmd,
            str(TIAGO),
            "--contacts",
            ",".join(TIAGO_CONTACTS),
            "--package-dir",
            str(SHARE),
            "--hold",
            "hand_thumb_joint=0",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert "wrote" in r.stdout and "base_antenna_left_link" in r.stderr  # its inertia, tolerated: a warning
    s = load_system(out)
    assert dict(s.tree.held)["hand_thumb_joint"] == 0.0 and s.tree.base_link == "base_footprint"


def test_show_prints_coordinates_held_joints_bodies_platform_polygon(tmp_path, capsys):
    out = tmp_path / "tiago.json"
    args = [
        "system",
        "from-urdf",
        str(TIAGO),
        "--contacts",
        ",".join(TIAGO_CONTACTS[:2]),
        "--contacts",
        ",".join(TIAGO_CONTACTS[2:]),
        "--package-dir",
        str(SHARE),
        "--base-link",
        "base_link",
    ]
    holds = ["--hold", "hand_thumb_joint=0.25"]
    assert main([*args, *holds, "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["system", "show", str(out)]) == 0
    text = capsys.readouterr().out
    assert "system: tiago" in text and "SI" in text
    assert "in the base link frame 'base_link' (z up)" in text
    assert "q1 = torso_lift_joint: prismatic, limits [0, 0.35] m" in text
    assert "q2 = head_1_joint: revolute, limits [-1.309, 1.309] rad" in text
    assert "hand_thumb_joint = 0.25" in text and "wheel_left_joint = 0" in text
    assert "arm_2_link <- arm_1_link (joint arm_2_joint)" in text
    assert "torso_lift_link <- platform (joint torso_lift_joint)" in text
    assert "platform mass " in text and " kg, COM [" in text
    assert "p3 = [0, 0.2222, -0.0985]" in text and "e6: " in text
    assert "drive: wheel radius 0.0985 m, track 0.4044 m, l_F 0 m" in text
    assert (
        main(["system", "show", str(Path(__file__).parents[2] / "core/presets/roberta_p80_on_lynx.json")])
        == 0
    )
    text = capsys.readouterr().out
    assert "q6 = joint6: revolute, no limits" in text and "in S_0" in text


# --- the lowest points of each collision geometry, by hand ---------------------------------------
def lowest(xml: str, T: np.ndarray | None = None, **kw) -> np.ndarray:
    import xml.etree.ElementTree as ET

    return geometry_lowest_points(ET.fromstring(xml), np.eye(4) if T is None else T, "g", "t", **kw)


def pose(rx: float, t=(0.0, 0.0, 0.0)) -> np.ndarray:
    c, s = np.cos(rx), np.sin(rx)
    T = np.eye(4)
    T[:3, :3] = [[1, 0, 0], [0, c, -s], [0, s, c]]
    T[:3, 3] = t
    return T


def test_lowest_points_of_each_geometry():
    no_files = {"folder": None, "package_dirs": []}
    np.testing.assert_allclose(
        lowest('<sphere radius="0.1"/>', pose(0, (1, 2, 3)), **no_files), [[1, 2, 2.9]]
    )
    # box 0.2 x 0.4 x 0.6 upright: its four bottom corners
    got = lowest('<box size="0.2 0.4 0.6"/>', **no_files)
    assert sorted(map(tuple, np.round(got, 12))) == [(x, y, -0.3) for x in (-0.1, 0.1) for y in (-0.2, 0.2)]
    # tilted 45 deg about x: the bottom edge through the corners (±0.1, ., .) at y = 0.2 cos - ... by hand
    c = np.cos(np.pi / 4)
    got = lowest('<box size="0.2 0.4 0.6"/>', pose(np.pi / 4), **no_files)
    # corner (x, y, z) -> (x, c y - c z, c y + c z): lowest for y = -0.2, z = -0.3: z' = -0.5 c
    np.testing.assert_allclose(
        sorted(got.tolist()), [[-0.1, c * 0.1, -0.5 * c], [0.1, c * 0.1, -0.5 * c]], atol=1e-12
    )
    # cylinder r 0.1, length 0.4 on its side (axis along y): both ends of the bottom line
    got = lowest('<cylinder radius="0.1" length="0.4"/>', pose(np.pi / 2), **no_files)
    np.testing.assert_allclose(sorted(got.tolist()), [[0, -0.2, -0.1], [0, 0.2, -0.1]], atol=1e-12)
    # upright: its lower disk's rim at z = -0.2
    got = lowest('<cylinder radius="0.1" length="0.4"/>', **no_files)
    assert len(got) == 16
    np.testing.assert_allclose(np.linalg.norm(got[:, :2], axis=1), 0.1) and np.testing.assert_allclose(
        got[:, 2], -0.2
    )
    # tilted by 30 deg about x: the lower cap centre (0, 0.2 sin, -0.2 cos), then r down the slope
    a = np.pi / 6
    got = lowest('<cylinder radius="0.1" length="0.4"/>', pose(a), **no_files)
    np.testing.assert_allclose(
        got, [[0, 0.2 * np.sin(a) - 0.1 * np.cos(a), -0.2 * np.cos(a) - 0.1 * np.sin(a)]]
    )


def test_mesh_contacts_with_scale_and_package_dirs(tmp_path):
    """A tetrahedron written as ASCII STL: lowest vertices by hand, with <mesh scale>."""
    mesh = tmp_path / "meshes" / "foot.stl"
    mesh.parent.mkdir()
    v = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, -1)]
    faces = [(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)]
    body = "".join(
        "facet normal 0 0 0\nouter loop\n"
        + "".join(f"vertex {' '.join(map(str, v[i]))}\n" for i in f)
        + "endloop\nendfacet\n"
        for f in faces
    )
    mesh.write_text(f"solid foot\n{body}endsolid foot\n")
    el = '<mesh filename="{}" scale="0.1 0.2 0.05"/>'
    args = {"folder": tmp_path, "package_dirs": []}
    np.testing.assert_allclose(
        lowest(el.format("meshes/foot.stl"), pose(0, (1, 1, 0)), **args), [[1, 1, -0.05]]
    )
    np.testing.assert_allclose(lowest(el.format(f"file://{mesh}"), **args), [[0, 0, -0.05]])
    pkg = {"folder": None, "package_dirs": [tmp_path / "nothing", tmp_path.parent]}
    found = lowest(el.format(f"package://{tmp_path.name}/meshes/foot.stl"), **pkg)
    np.testing.assert_allclose(found, [[0, 0, -0.05]])
    # TIAGo's own base collision mesh (package://example-robot-data/...): its lowest vertices are
    # at most its bounding box's lowest z, read here with plain struct from the binary STL
    import struct

    stl = SHARE / "example-robot-data/robots/tiago_description/meshes/pmb2/base/base_collision.stl"
    data = stl.read_bytes()
    (n,) = struct.unpack("<I", data[80:84])
    tri = np.frombuffer(data[84 : 84 + 50 * n], dtype=np.dtype([("n", "<3f4"), ("v", "<9f4"), ("a", "<u2")]))
    z_min = float(tri["v"].reshape(-1, 3)[:, 2].min())
    url = "package://example-robot-data/robots/tiago_description/meshes/pmb2/base/base_collision.stl"
    got = lowest(f'<mesh filename="{url}"/>', folder=None, package_dirs=[SHARE])
    np.testing.assert_allclose(got[:, 2], z_min, atol=1e-6)
