"""``system_from_urdf`` on real URDFs (example-robot-data: TIAGo, UR5, Panda): the support
polygon against contact points computed by hand from the URDF's numbers, masses read from the
file with plain ElementTree, the kinematics and inertias against Pinocchio."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from tipover.core.errors import InputError
from tipover.core.model.system import load_system
from tipover.core.model.urdf import system_from_urdf

from .urdf_cases import (
    PANDA,
    SHARE,
    TIAGO,
    TIAGO_CONTACTS,
    TIAGO_NO_HAND,
    UR5,
    cart_under,
    masses,
    max_pose_error,
    random_coordinates,
    subtree_links,
)

ARM_AND_HEAD = ["torso_lift_joint", "head_1_joint", "head_2_joint", *[f"arm_{i}_joint" for i in range(1, 8)]]


def tiago(path=TIAGO, **kw):
    kw.setdefault("contacts", TIAGO_CONTACTS)
    return system_from_urdf(path, package_dirs=[SHARE], **kw)


@pytest.fixture(scope="module")
def tiago_base_link():
    return tiago(base_link="base_link")


def hand_holds(path=TIAGO) -> dict[str, float]:
    """Every hand joint at 0 clipped into its limits (read with ElementTree)."""
    import xml.etree.ElementTree as ET

    out = {}
    for j in ET.parse(path).getroot().findall("joint"):
        if j.get("name").startswith("hand_") and j.get("type") == "revolute":
            lim = j.find("limit")
            out[j.get("name")] = float(np.clip(0.0, float(lim.get("lower")), float(lim.get("upper"))))
    return out


# --- the support polygon, by hand from tiago.urdf's numbers -------------------------------------
# wheels: wheel_{right,left}_joint origin xyz (0, ∓0.2022, 0) in base_link, rpy (-pi/2, 0, 0): the
#   cylinder axis (link z) lies along y; radius 0.0985, length 0.04: it touches along the line
#   x = 0, z = -0.0985, y from ±(0.2022 - 0.04/2) to ±(0.2022 + 0.04/2); the outer ends are corners.
WHEEL_Y = 0.2022 + 0.04 / 2  # 0.2222
# casters: caster_*_1_joint at (0.1695 | -0.1735, ±0.102, -0.0335), then caster_*_2_joint at
#   (-0.016, 0, -0.040) below it: sphere r = 0.025 centred at z = -0.0335 - 0.040 = -0.0735, its
#   lowest point at -0.0735 - 0.025 = -0.0985 (the wheels' too).
FRONT_X = 0.1695 - 0.016  # 0.1535
BACK_X = -0.1735 - 0.016  # -0.1895
FLOOR_Z = -0.0335 - 0.040 - 0.025  # -0.0985 in base_link; base_footprint_joint puts base_link 0.0985 up
HEXAGON = [
    (BACK_X, -0.102),
    (BACK_X, 0.102),
    (0.0, WHEEL_Y),
    (FRONT_X, 0.102),
    (FRONT_X, -0.102),
    (0.0, -WHEEL_Y),
]  # clockwise seen from above


def same_polygon(got: np.ndarray, expected: list[tuple[float, float]], z: float, tol: float = 1e-9) -> None:
    """Same points in the same cyclic (clockwise) order, any starting point."""
    exp = np.array(expected)
    assert got.shape == (len(exp), 3)
    k = int(np.argmin(np.linalg.norm(got[:, :2] - exp[0], axis=1)))
    np.testing.assert_allclose(np.roll(got[:, :2], -k, axis=0), exp, atol=tol)
    np.testing.assert_allclose(got[:, 2], z, atol=tol)


def test_tiago_support_polygon_is_the_hexagon_computed_by_hand(tiago_base_link):
    same_polygon(np.array(tiago_base_link["platform"]["support_polygon"]), HEXAGON, FLOOR_Z)
    root = tiago()  # default base link: the root, base_footprint, 0.0985 m below base_link
    same_polygon(np.array(root["platform"]["support_polygon"]), HEXAGON, FLOOR_Z + 0.0985)
    assert root["arm"]["tree"]["base_link"] == "base_footprint"
    assert root["platform"]["contacts"] == TIAGO_CONTACTS


def test_tiago_edge_inertias_are_the_platforms_inertia_about_each_edge_line(tiago_base_link):
    pl = tiago_base_link["platform"]
    body = pl["bodies"][0]
    m, c = body["mass"], np.array(body["com"])
    xx, xy, xz, yy, yz, zz = body["inertia"]
    I_c = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    poly = np.array(pl["support_polygon"])
    for i, got in enumerate(pl["edge_inertia"]):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        u = (b - a) / np.linalg.norm(b - a)
        # sum over the edge-parallel axis theorem: I about the COM axis along u, plus m d^2
        d = (c - a) - ((c - a) @ u) * u
        assert got == pytest.approx(u @ I_c @ u + m * d @ d, rel=1e-12)
    assert pl["drive"]["yaw_inertia"] == pytest.approx(zz)


def test_tiago_coordinates_held_joints_and_tool():
    doc = tiago()
    s = load_system(doc)
    hand = [n for n in s.tree.coordinate_names if n.startswith("hand_")]
    assert list(s.tree.coordinate_names) == ARM_AND_HEAD + hand and len(hand) == 36
    assert doc["arm"]["tree"]["held"] == {"wheel_right_joint": 0.0, "wheel_left_joint": 0.0}
    held = tiago(hold=hand_holds())
    s = load_system(held)
    assert list(s.tree.coordinate_names) == ARM_AND_HEAD
    assert held["arm"]["tree"]["held"] == {"wheel_right_joint": 0.0, "wheel_left_joint": 0.0, **hand_holds()}
    assert held["arm"]["tree"]["tool"] == {"body": "arm_7_link"}  # the end of the longest chain
    links = {lk["name"] for lk in held["arm"]["tree"]["bodies"][-1]["links"]}
    assert {"arm_tool_link", "hand_palm_link", "hand_index_flex_3_link"} <= links
    s = load_system(tiago(TIAGO_NO_HAND, tool="arm_tool_link"))
    assert list(s.tree.coordinate_names) == ARM_AND_HEAD
    assert s.tree.body_names[s.tree.tool_body] == "arm_7_link"
    R, p = s.tree.link_bodies["arm_tool_link"][1:]
    np.testing.assert_allclose(s.tree.p_tool, p) and np.testing.assert_allclose(s.tree.R_tool, R)


@pytest.mark.parametrize("path", [TIAGO, TIAGO_NO_HAND])
def test_tiago_masses_split_between_platform_and_bodies(path):
    m = masses(path)
    carried = subtree_links(path, "torso_lift_joint")
    platform = sum(v for k, v in m.items() if k not in carried)
    doc = tiago(path)
    assert doc["platform"]["bodies"][0]["mass"] == pytest.approx(platform, rel=1e-12)
    rows = np.array(doc["parameters"]["links"])
    assert rows[:, 9].sum() == pytest.approx(sum(m.values()) - platform, rel=1e-12)
    assert doc["parameters"]["format"] == "standard" and len(rows) == len(doc["arm"]["tree"]["bodies"])
    assert doc["parameters"]["provenance"]["method"] == "URDF <inertial> elements"
    assert doc["source"]["sha256"] == doc["parameters"]["provenance"]["urdf_sha256"]
    assert doc["source"]["urdf"] == path.name and doc["source"]["contacts"] == TIAGO_CONTACTS


def _pinocchio_platform(model, data, base: str):
    """Mass, COM and inertia about the COM (base link axes) of Pinocchio's universe body (the
    links fixed to the root) plus the wheel joints' bodies at q = 0, in the base link frame."""
    total = model.inertias[0]
    for name in ("wheel_left_joint", "wheel_right_joint"):
        jid = model.getJointId(name)
        total = total + model.jointPlacements[jid].act(model.inertias[jid])
    return data.oMf[model.getFrameId(base, pin.BODY)].actInv(total)


@pytest.mark.parametrize(("path", "base"), [(TIAGO, "base_link"), (TIAGO_NO_HAND, "base_footprint")])
def test_tiago_inertias_equal_pinocchios_merged_bodies(path, base):
    """Pinocchio's URDF parser merges fixed links into their joint's body, in the joint frame:
    exactly our body frame; its spatial inertia's rotational block is J about the frame origin."""
    doc = tiago(path, base_link=base)
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    for body, row in zip(doc["arm"]["tree"]["bodies"], doc["parameters"]["links"], strict=True):
        Y = model.inertias[model.getJointId(body["joint"])]
        J = Y.matrix()[3:, 3:]
        expected = [J[0, 0], J[0, 1], J[0, 2], J[1, 1], J[1, 2], J[2, 2], *(Y.mass * Y.lever), Y.mass]
        np.testing.assert_allclose(row, expected, rtol=1e-10, atol=1e-12, err_msg=body["name"])
    Y = _pinocchio_platform(model, data, base)
    got = doc["platform"]["bodies"][0]
    assert got["mass"] == pytest.approx(Y.mass, rel=1e-12)
    np.testing.assert_allclose(got["com"], Y.lever, atol=1e-12)
    I_c = Y.inertia
    np.testing.assert_allclose(
        got["inertia"], [I_c[0, 0], I_c[0, 1], I_c[0, 2], I_c[1, 1], I_c[1, 2], I_c[2, 2]], atol=1e-12
    )


@pytest.mark.parametrize(
    ("path", "kw"),
    [
        (TIAGO, {}),
        (TIAGO, {"base_link": "base_link"}),
        (TIAGO, {"hold": {"hand_thumb_joint": 0.5, "hand_index_joint": 0.3, "arm_4_joint": 1.0}}),
        (TIAGO_NO_HAND, {"base_link": "base_link", "hold": {"wheel_left_joint": 0.7}}),
    ],
)
def test_tiago_link_poses_equal_pinocchios(path, kw):
    """Every body frame and merged link, in the base link frame, at random coordinates (held
    joints at their held values in Pinocchio's q)."""
    s = load_system(tiago(path, **kw))
    model = pin.buildModelFromUrdf(str(path))
    rng = np.random.default_rng(15)
    for _ in range(10):
        err, n = max_pose_error(s, model, random_coordinates(s, rng))
        assert err < 1e-12
    assert n == len(subtree_links(path, "torso_lift_joint"))  # every carried link compared


def test_tiago_held_value_enters_the_placement():
    """A held revolute joint is its origin then Rot(axis, v): arm_4 held at 1.0 rad puts arm_5 on
    arm_3's body at that angle, compared with the unheld tree at arm_4 = 1.0."""
    free = load_system(tiago(TIAGO_NO_HAND))
    held = load_system(tiago(TIAGO_NO_HAND, hold={"arm_4_joint": 1.0}))
    assert "arm_4_joint" not in held.tree.coordinate_names and dict(held.tree.held)["arm_4_joint"] == 1.0
    from .urdf_cases import tree_link_poses

    q = random_coordinates(held, np.random.default_rng(3))
    q_free = np.insert(q, free.tree.coordinate_names.index("arm_4_joint"), 1.0)
    a, b = tree_link_poses(held, q), tree_link_poses(free, q_free)
    assert set(a) == set(b)
    for k in a:
        np.testing.assert_allclose(a[k], b[k], atol=1e-13, err_msg=k)


def test_base_link_below_the_root_takes_the_links_above_it_into_the_platform(tiago_base_link):
    root = tiago()
    a, b = root["platform"]["bodies"][0], tiago_base_link["platform"]["bodies"][0]
    assert a["mass"] == pytest.approx(b["mass"], rel=1e-14)  # base_cover_link hangs from base_footprint
    assert masses(TIAGO)["base_cover_link"] > 0
    np.testing.assert_allclose(np.array(a["com"]) - b["com"], [0, 0, 0.0985], atol=1e-14)
    np.testing.assert_allclose(a["inertia"], b["inertia"], atol=1e-12)
    first = {bd["name"]: bd for bd in root["arm"]["tree"]["bodies"]}["torso_lift_link"]
    first_b = {bd["name"]: bd for bd in tiago_base_link["arm"]["tree"]["bodies"]}["torso_lift_link"]
    np.testing.assert_allclose(np.array(first["xyz"]) - first_b["xyz"], [0, 0, 0.0985], atol=1e-14)
    with pytest.raises(InputError, match="torso_lift_joint") as e:
        tiago(base_link="arm_3_link")
    assert e.value.field == "joint[@name='torso_lift_joint']@type"


# --- arms from the catalogue on a box platform ------------------------------------------------------
CART_POLYGON = [(-0.3, -0.2), (-0.3, 0.2), (0.3, 0.2), (0.3, -0.2)]  # wheels at (±0.3, ±0.2), clockwise
WHEELS = [f"wheel_{k}" for k in range(1, 5)]


@pytest.mark.parametrize(("path", "arm_root"), [(UR5, "world"), (PANDA, "panda_link0")])
def test_catalogue_arm_on_a_box_platform(path, arm_root):
    text = cart_under(path.read_text(), arm_root)
    doc = system_from_urdf(text.encode(), contacts=WHEELS)
    s = load_system(doc)
    same_polygon(s.polygon_b, CART_POLYGON, -0.5)  # sphere centres at z = -0.45, r = 0.05
    m = masses(text)
    first = doc["arm"]["tree"]["bodies"][0]["joint"]
    carried = subtree_links(text, first)
    assert doc["platform"]["bodies"][0]["mass"] == pytest.approx(
        sum(v for k, v in m.items() if k not in carried)
    )
    model = pin.buildModelFromXML(text)
    rng = np.random.default_rng(7)
    for _ in range(10):
        assert max_pose_error(s, model, random_coordinates(s, rng))[0] < 1e-12
    if path == UR5:
        assert s.tree.coordinate_names == tuple(
            f"{j}_joint" for j in ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
        )
    else:
        assert s.tree.coordinate_names == (*(f"panda_joint{i}" for i in range(1, 8)), "panda_finger_joint1")
        finger2 = next(b for b in doc["arm"]["tree"]["bodies"] if b["joint"] == "panda_finger_joint2")
        assert finger2["mimic"] == {"joint": "panda_finger_joint1", "multiplier": 1.0, "offset": 0.0}


def test_panda_finger_held_holds_its_mimic():
    text = cart_under(PANDA.read_text(), "panda_link0")
    doc = system_from_urdf(text.encode(), contacts=WHEELS, hold={"panda_finger_joint1": 0.02})
    assert doc["arm"]["tree"]["held"] == {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}
    s = load_system(doc)
    assert s.tree.coordinate_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    model = pin.buildModelFromXML(text)
    assert max_pose_error(s, model, random_coordinates(s, np.random.default_rng(1)))[0] < 1e-12


def test_tiago_drive_wheels_are_recognised(tiago_base_link):
    # wheel_{right,left}_joint continuous at y = ∓0.2022 on base_link, cylinders r = 0.0985
    drive = tiago_base_link["platform"]["drive"]
    assert drive["wheel_radius"] == pytest.approx(0.0985, abs=1e-15)
    assert drive["track"] == pytest.approx(2 * 0.2022, abs=1e-15)
    assert drive["l_F"] == pytest.approx(0.0, abs=1e-15)  # the axle's midpoint is under base_link
    assert tiago_base_link["platform"]["assumptions"] == []
    s = load_system(tiago_base_link)
    assert s.drive.track == pytest.approx(0.4044) and not any(
        "wheel_radius" in a for a in s.drive.assumptions()
    )
    cart = system_from_urdf(cart_under(UR5.read_text(), "world").encode(), contacts=WHEELS)
    assert "Adept Lynx defaults" in cart["platform"]["assumptions"][0]
    assert set(cart["platform"]["drive"]) == {"yaw_inertia"}
