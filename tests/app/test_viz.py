"""The 3D scene (app/viz): recordings decoded as viser's client decodes them, checked against
the engine (the live server: test_live_security.py).

The ``.viser`` layout (viser/infra/_infra.py ``StateSerializer.serialize``, client
``PlaybackDecode.ts``): 8-byte little-endian decompressed size, then one zstd frame holding
an 8-byte msgpack length, the msgpack document ``{durationSeconds, messages: [(t, msg)],
viserVersion, binaryBufferLengths}``, and the binary buffers, each 8-byte aligned, that
``{"__binary_index", "dtype"}`` placeholders in the messages point to.
"""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path
from typing import Any

import msgspec
import numpy as np
import pytest
import viser
import zstandard
from scipy.spatial.transform import Rotation

from tipover.app.viz.recording import frame_samples, record_scene
from tipover.app.viz.scene import GREEN, RED, SceneInput
from tipover.core.analysis import AnalysisOptions, analyze
from tipover.core.mechanics.kinematics import forward_kinematics
from tipover.core.model.payload import make_payload
from tipover.core.model.system import load_system
from tipover.core.motion.readers import from_arrays, read_trajectory
from tipover.core.parameters.parameter_set import load_parameters

AMBER_RGB = (245, 158, 11)
WARN_MM = 20.0
FPS = 30.0


def decode(data: bytes) -> dict[str, Any]:
    """The recording's msgpack document with binary placeholders replaced by flat arrays."""
    size = int.from_bytes(data[:8], "little")
    inner = zstandard.ZstdDecompressor().decompress(data[8:], max_output_size=size)
    assert len(inner) == size
    n = int.from_bytes(inner[:8], "little")
    doc = msgspec.msgpack.decode(inner[8 : 8 + n])
    buffers, offset = [], 8 + n
    for length in doc["binaryBufferLengths"]:
        offset += (8 - offset % 8) % 8
        buffers.append(inner[offset : offset + length])
        offset += length

    def resolve(v: Any) -> Any:
        if isinstance(v, dict) and "__binary_index" in v:
            return np.frombuffer(buffers[v["__binary_index"]], dtype=np.dtype(v["dtype"]))
        if isinstance(v, dict):
            return {k: resolve(x) for k, x in v.items()}
        if isinstance(v, list):
            return [resolve(x) for x in v]
        return v

    doc["messages"] = [(t, resolve(m)) for t, m in doc["messages"]]
    return doc


def replay(doc: dict[str, Any], until: float) -> dict[str, dict[str, Any]]:
    """Scene state after every message with time <= until: name -> type, props, pose, visible."""
    nodes: dict[str, dict[str, Any]] = {}

    def node(name: str) -> dict[str, Any]:  # the root "" and parents exist without a message
        fresh = {"type": None, "props": {}, "position": np.zeros(3), "wxyz": np.array([1.0, 0, 0, 0])}
        return nodes.setdefault(name, fresh | {"visible": True})

    for t, m in doc["messages"]:
        if t > until + 1e-9:
            break
        kind, name = m["type"], m.get("name")
        if "props" in m and name is not None:
            nodes.pop(name, None)
            node(name).update(type=kind, props=dict(m["props"]))
        elif kind == "RemoveSceneNodeMessage":
            for key in [k for k in nodes if k == name or k.startswith(name + "/")]:
                del nodes[key]
        elif kind == "SceneNodeUpdateMessage":
            node(name)["props"].update(m["updates"])
        elif kind == "SetPositionMessage":
            node(name)["position"] = np.array(m["position"])
        elif kind == "SetOrientationMessage":
            node(name)["wxyz"] = np.array(m["wxyz"])
        elif kind == "SetSceneNodeVisibilityMessage":
            node(name)["visible"] = m["visible"]
    return nodes


def rotation(wxyz: np.ndarray) -> np.ndarray:
    w, x, y, z = wxyz
    return Rotation.from_quat([x, y, z, w]).as_matrix()


def edge_rgb(node: dict[str, Any]) -> tuple[int, ...]:
    colors = np.asarray(node["props"]["colors"]).reshape(-1, 3)
    assert (colors == colors[0]).all()
    return tuple(int(c) for c in colors[0])


@pytest.fixture(scope="module")
def system():  # type: ignore[no-untyped-def]
    return load_system(None)


@pytest.fixture(scope="module")
def params(system):  # type: ignore[no-untyped-def]
    return load_parameters(None, system)


@pytest.fixture(scope="module")
def quintic(system, params) -> SceneInput:  # type: ignore[no-untyped-def]
    path = resources.files("tipover.core.presets").joinpath("examples/q1_quintic_T0.5.csv")
    traj = read_trajectory(Path(str(path)), n_joints=system.n_joints)
    result = analyze(system, params, traj)
    return SceneInput(system, traj.t, traj.q, result.columns(), params, warn_margin_mm=WARN_MM)


@pytest.fixture(scope="module")
def quintic_doc(quintic: SceneInput) -> dict[str, Any]:
    return decode(record_scene(quintic, fps=FPS))


def frame_times(doc: dict[str, Any]) -> list[float]:
    return sorted({t for t, _ in doc["messages"]})


def test_recording_is_a_viser_file_of_this_version(quintic_doc):  # type: ignore[no-untyped-def]
    assert quintic_doc["viserVersion"] == viser.__version__
    names = {m.get("name") for _, m in quintic_doc["messages"]}
    assert {"/platform", "/arm/link_3", "/arm/flange", "/polygon/e4", "/com", "/platform/wrench"} <= names


def test_frame_count_is_duration_times_fps(quintic, quintic_doc):  # type: ignore[no-untyped-def]
    duration = float(quintic.t[-1] - quintic.t[0])  # 0.5 s
    frames = math.floor(duration * FPS) + 1
    times = frame_times(quintic_doc)
    assert len(times) == frames  # the arm moves every frame, so every frame sends messages
    np.testing.assert_allclose(times, np.arange(frames) / FPS, atol=1e-9)
    assert quintic_doc["durationSeconds"] == pytest.approx(frames / FPS)


def test_long_motion_is_decimated_to_max_frames(quintic):  # type: ignore[no-untyped-def]
    doc = decode(record_scene(quintic, fps=FPS, max_frames=5))
    duration = float(quintic.t[-1] - quintic.t[0])
    np.testing.assert_allclose(frame_times(doc), np.arange(5) * duration / 4, atol=1e-9)
    assert doc["durationSeconds"] == pytest.approx(5 * duration / 4)  # real time kept


def test_frames_show_nearby_samples_and_keep_the_worst(quintic):  # type: ignore[no-untyped-def]
    alpha_hat = quintic.columns["alpha_hat"]
    t_frame, k = frame_samples(quintic.t, alpha_hat, FPS, 1500)
    assert np.abs(quintic.t[k] - t_frame).max() <= 0.5 / FPS + 1e-12
    assert int(np.argmin(alpha_hat)) in set(k.tolist())


def test_edge_colours_follow_the_engine_margins(quintic, quintic_doc):  # type: ignore[no-untyped-def]
    c = quintic.columns
    t_frame, k = frame_samples(quintic.t, c["alpha_hat"], FPS, 1500)
    m = quintic.system.n_edges
    seen_critical, seen_colours = set(), set()
    for tj, kj in zip(t_frame, k, strict=True):
        nodes = replay(quintic_doc, tj)
        thick = [i + 1 for i in range(m) if nodes[f"/polygon/e{i + 1}"]["props"]["thickness"] > 0.02]
        assert thick == [int(c["critical_edge"][kj])]
        crit = thick[0]
        margin = c["margin_mm"][kj]
        expected = RED if margin < 0 else AMBER_RGB if margin < WARN_MM else GREEN
        assert edge_rgb(nodes[f"/polygon/e{crit}"]) == expected
        for i in range(1, m + 1):
            assert (edge_rgb(nodes[f"/polygon/e{i}"]) == RED) == (c[f"M_{i}"][kj] < 0)
        seen_critical.add(crit)
        seen_colours.add(expected)
    assert len(seen_critical) >= 3  # the critical edge changes over this motion (SPEC §6)
    assert {RED, GREEN} <= seen_colours


def test_link_poses_equal_forward_kinematics(quintic, quintic_doc):  # type: ignore[no-untyped-def]
    t_frame, k = frame_samples(quintic.t, quintic.columns["alpha_hat"], FPS, 1500)
    system = quintic.system
    for j in (0, len(k) // 2, len(k) - 1):
        nodes = replay(quintic_doc, t_frame[j])
        R, p = forward_kinematics(system, quintic.q[k[j]][None])
        names = [f"/arm/link_{i + 1}" for i in range(system.n_joints)] + ["/arm/flange"]
        for i, name in enumerate(names):
            np.testing.assert_allclose(nodes[name]["position"], p[0, i], atol=1e-9)
            np.testing.assert_allclose(rotation(nodes[name]["wxyz"]), R[0, i], atol=1e-9)
        # S_0 in W: the mount 0.743 m above the floor, z down (SPEC §1)
        np.testing.assert_allclose(nodes["/arm"]["position"], [0, 0, 0.743], atol=1e-12)
        np.testing.assert_allclose(rotation(nodes["/arm"]["wxyz"]), np.diag([1.0, -1, -1]), atol=1e-12)


@pytest.mark.parametrize("payload_kg", [0.0, 5.0])
def test_com_projection_gives_the_engine_static_moments(system, params, payload_kg):  # type: ignore[no-untyped-def]
    """For a held pose M_i = total weight x signed distance of the system COM to edge i (SPEC §4)."""
    t = np.linspace(0.0, 1.0, 11)
    q = np.tile([0.3, 1.2, 1.0, -0.4, 0.8, 0.2], (len(t), 1))
    traj = from_arrays(t, q, np.zeros_like(q), np.zeros_like(q))
    com_e = (0.0, 0.02, 0.05)
    payloads = (make_payload(payload_kg, com_e, None, -1.0),) if payload_kg else ()
    result = analyze(system, params, traj, AnalysisOptions(payloads=payloads))
    specs = [(payload_kg, com_e, -1.0, math.inf)] if payload_kg else []
    inp = SceneInput(system, t, q, result.columns(), params, payloads=specs)
    nodes = replay(decode(record_scene(inp, fps=10)), 0.0)
    c = nodes["/com"]["position"][:2]
    p = system.polygon_b[:, :2]
    e = np.roll(p, -1, axis=0) - p
    inside = -(e[:, 0] * (c[1] - p[:, 1]) - e[:, 1] * (c[0] - p[:, 0])) / np.linalg.norm(e, axis=1)
    weight = (params.arm_mass + system.lower_mass + payload_kg) * system.gravity
    M = np.array([result.columns()[f"M_{i + 1}"][0] for i in range(system.n_edges)])
    np.testing.assert_allclose(weight * inside, M, rtol=1e-9, atol=1e-9)
    assert nodes.get("/arm/flange/payload_1", {"visible": False})["visible"] == bool(payload_kg)


def test_next_recording_starts_clean(system, params, quintic):  # type: ignore[no-untyped-def]
    t = np.linspace(0.0, 0.2, 3)
    q = np.zeros((3, 6))
    traj = from_arrays(t, q, q, q)
    loads = (make_payload(2.0, (0, 0, 0.05), None, 0.0),)
    other = SceneInput(
        system, t, q, analyze(system, params, traj, AnalysisOptions(payloads=loads)).columns(), params,
        payloads=[(2.0, (0, 0, 0.05), 0.0, math.inf)],
    )  # fmt: skip
    assert "/arm/flange/payload_1" in replay(decode(record_scene(other)), 0.0)
    doc = decode(record_scene(quintic))
    kinds = {m["type"] for _, m in doc["messages"]}
    assert "RemoveSceneNodeMessage" not in kinds
    assert "/arm/flange/payload_1" not in replay(doc, doc["durationSeconds"])


def test_scene_input_says_what_shape_it_expected(quintic):  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match=r"expected `q` of shape \(501, 6\), got \(501, 5\)"):
        SceneInput(quintic.system, quintic.t, quintic.q[:, :5], quintic.columns, quintic.params)


def test_moving_platform_and_payload_in_the_recording(system, params):  # type: ignore[no-untyped-def]
    """A platform driving an arc while the arm holds a load for part of the way: /platform
    and /arm follow the x, y, phi columns of the engine's timeline (S_b in W, S_0 on top of
    it) and the payload box is visible exactly while the payload is held."""
    t = np.linspace(0.0, 2.0, 201)
    R_arc, w = 2.0, 0.4  # m, rad/s: F drives on a circle, heading tangent (no slip)
    phi = w * t
    x, y = R_arc * np.sin(phi), R_arc * (1 - np.cos(phi))
    q = np.tile([0.2, 1.0, 0.8, 0.0, 0.5, 0.0], (len(t), 1))
    csv = "t,q1,q2,q3,q4,q5,q6,x,y,phi\n" + "\n".join(
        ",".join(f"{v:.15g}" for v in (ti, *qi, xi, yi, pi))
        for ti, qi, xi, yi, pi in zip(t, q, x, y, phi, strict=True)
    )
    traj = read_trajectory(csv.encode(), n_joints=system.n_joints, fmt="csv", source="arc.csv")
    load = make_payload(3.0, (0.0, 0.0, 0.05), None, 0.5, 1.5)
    result = analyze(system, params, traj, AnalysisOptions(payloads=(load,)))
    cols = result.columns()
    assert {"x", "y", "phi"} <= set(cols)
    inp = SceneInput(system, traj.t, traj.q, cols, params, payloads=[(3.0, (0.0, 0.0, 0.05), 0.5, 1.5)])
    doc = decode(record_scene(inp, fps=10))
    t_frame, k = frame_samples(inp.t, cols["alpha_hat"], 10, 1500)
    moved = 0
    for tf, kj in zip(t_frame, k, strict=True):
        nodes = replay(doc, tf)
        np.testing.assert_allclose(nodes["/platform"]["position"][:2], [x[kj], y[kj]], atol=1e-9)
        R_wb = rotation(nodes["/platform"]["wxyz"])
        np.testing.assert_allclose(R_wb[:2, 0], [np.cos(phi[kj]), np.sin(phi[kj])], atol=1e-9)
        # S_0 rides on the platform: its origin is F, 0.743 m above the floor, wherever F is
        np.testing.assert_allclose(nodes["/arm"]["position"], [x[kj], y[kj], 0.743], atol=1e-9)
        held = 0.5 <= t[kj] < 1.5
        assert nodes["/arm/flange/payload_1"]["visible"] == held, t[kj]
        moved += np.hypot(x[kj], y[kj]) > 0.5
    assert moved >= 5  # the check saw the platform far from where it started


# --- issue 13 (defects 6-8): a readable scene -------------------------------------------------


def test_com_moves_with_the_motion_as_the_engine_com(quintic, quintic_doc):  # type: ignore[no-untyped-def]
    """/com is the engine's whole-system COM (core.stability.criteria.system_com_b) projected on the
    floor at each frame's sample, and /com_drop runs from that COM down to it."""
    from tipover.core.stability.criteria import system_com_b

    t_frame, k = frame_samples(quintic.t, quintic.columns["alpha_hat"], FPS, 1500)
    com_b = system_com_b(quintic.system, quintic.params.p_std, quintic.q[k])
    h = 0.743  # S_b above the floor (SPEC §1), the platform stands at the origin
    shown = []
    for j, tj in enumerate(t_frame):
        nodes = replay(quintic_doc, tj)
        np.testing.assert_allclose(nodes["/com"]["position"][:2], com_b[j, :2], atol=1e-9)
        drop = np.asarray(nodes["/com_drop"]["props"]["points"]).reshape(2, 3)
        np.testing.assert_allclose(drop[0], com_b[j] + [0, 0, h], atol=1e-9)
        np.testing.assert_allclose(drop[1, :2], com_b[j, :2], atol=1e-9)
        shown.append(nodes["/com"]["position"][:2])
    assert np.ptp(np.array(shown), axis=0).max() > 0.01  # it moves (> 1 cm) while the arm swings


def test_zmp_on_the_floor_gives_the_engine_edge_moments(quintic, quintic_doc):  # type: ignore[no-untyped-def]
    """The ZMP's signed distance to edge i times the vertical non-support force -F_z is the
    engine's M_i (core/criteria.py: the ZMP leaves the polygon over edge i exactly when M_i < 0)."""
    from tipover.core.stability.criteria import edge_distances_b, net_wrench_b

    c = quintic.columns
    t_frame, k = frame_samples(quintic.t, c["alpha_hat"], FPS, 1500)
    f_0 = np.column_stack([c[x] for x in ("fx", "fy", "fz", "mx", "my", "mz")])
    F, _ = net_wrench_b(quintic.system, f_0)
    m = quintic.system.n_edges
    for tj, kj in zip(t_frame, k, strict=True):
        nodes = replay(quintic_doc, tj)
        zmp = nodes["/zmp"]["position"]
        assert zmp[2] < 0.01  # on the floor
        d = edge_distances_b(quintic.system, zmp[None, :2])[0]
        M = np.array([c[f"M_{i + 1}"][kj] for i in range(m)])
        np.testing.assert_allclose(d * -F[kj, 2], M, rtol=1e-7, atol=1e-6)


def test_force_arrow_fits_and_points_as_the_arm_load(system, params):  # type: ignore[no-untyped-def]
    """A fast swing: the arrow is the arm's force on the platform, R_b_0 (-f_0), at one scale
    for every frame, and its longest is ARROW_MAX_M (not 2 mm/N off the screen)."""
    from tipover.app.viz.scene import ARROW_MAX_M

    t = np.linspace(0.0, 0.6, 301)
    q = np.column_stack(
        [2.5 * np.sin(2 * np.pi * 2.5 * t), np.full_like(t, 1.5), np.full_like(t, 1.5), 0 * t, 0 * t, 0 * t]
    )
    traj = from_arrays(t, q)
    cols = analyze(system, params, traj).columns()
    inp = SceneInput(system, t, q, cols, params)
    f = np.column_stack([cols[x] for x in ("fx", "fy", "fz")])
    assert np.linalg.norm(f, axis=1).max() * 0.002 > ARROW_MAX_M  # 2 mm/N would not fit
    doc = decode(record_scene(inp, fps=20))
    t_frame, k = frame_samples(t, cols["alpha_hat"], 20, 1500)
    lengths, scales = [], []
    for tj, kj in zip(t_frame, k, strict=True):
        tail, head = np.asarray(replay(doc, tj)["/platform/wrench"]["props"]["points"]).reshape(2, 3)
        f_b = system.R_b_0 @ -f[kj]
        arrow = head - tail
        u = f_b / np.linalg.norm(f_b)  # the points are float32 in the file
        np.testing.assert_allclose(arrow / np.linalg.norm(arrow), u, atol=1e-6)
        lengths.append(np.linalg.norm(arrow))
        scales.append(np.linalg.norm(arrow) / np.linalg.norm(f_b))
    np.testing.assert_allclose(scales, scales[0], rtol=1e-5)
    assert max(lengths) <= ARROW_MAX_M * (1 + 1e-6)
    assert max(lengths) == pytest.approx(
        ARROW_MAX_M * np.linalg.norm(f[k], axis=1).max() / np.linalg.norm(f, axis=1).max()
    )


def test_labels_carry_margins_and_the_time_in_ms(quintic, quintic_doc):  # type: ignore[no-untyped-def]
    c = quintic.columns
    t_frame, k = frame_samples(quintic.t, c["alpha_hat"], FPS, 1500)
    weight = (quintic.params.arm_mass + quintic.system.lower_mass) * quintic.system.gravity
    for tj, kj in list(zip(t_frame, k, strict=True))[::4]:
        nodes = replay(quintic_doc, tj)
        assert nodes["/time"]["props"]["text"] == f"t = {1000 * quintic.t[kj]:.0f} ms"
        for i in range(quintic.system.n_edges):
            mm = 1000 * c[f"M_{i + 1}"][kj] / weight
            assert nodes[f"/polygon/e{i + 1}/label"]["props"]["text"] == f"e{i + 1} {mm:+.0f} mm"


def test_camera_frames_the_polygon_and_the_arm(quintic, quintic_doc):  # type: ignore[no-untyped-def]
    """Every joint origin over the motion and every polygon corner lie inside the initial
    view cone (viser's vertical field of view, 75 degrees, the narrower one on a wide view)."""
    msgs = {m["type"]: m for _, m in quintic_doc["messages"] if "Camera" in m["type"]}
    eye = np.array(msgs["SetCameraPositionMessage"]["position"])
    look = np.array(msgs["SetCameraLookAtMessage"]["look_at"])
    axis = (look - eye) / np.linalg.norm(look - eye)
    _, p = forward_kinematics(quintic.system, quintic.q)
    arm_w = p.reshape(-1, 3) * [1, -1, -1] + [0, 0, 0.743]  # S_0 in W: z down at the mount
    pts = np.vstack([arm_w, quintic.system.polygon_b + np.array([0, 0, 0.743])])
    v = pts - eye
    angle = np.degrees(np.arccos(v @ axis / np.linalg.norm(v, axis=1)))
    assert angle.max() < 37.5
    assert angle.max() > 32  # and fills it (the old fixed camera: 29.5 degrees)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    np.testing.assert_allclose(look, (lo + hi) / 2, atol=0.05)  # aimed at the middle of it all
    assert (v @ axis > 0).all()


def test_dashboard_and_scene_share_the_edge_palette():  # type: ignore[no-untyped-def]
    import re

    from tipover.app.viz.scene import EDGE_PALETTE

    js = (Path(__file__).resolve().parents[2] / "static/js/names.js").read_text()
    m = re.search(r"EDGE_PALETTE = \[([^\]]*)\]", js)
    assert m, "static/js/names.js exports EDGE_PALETTE"
    assert tuple(re.findall(r'"(#[0-9A-Fa-f]{6})"', m[1])) == EDGE_PALETTE
    # the pairs operators mixed up (e1 amber / e4 yellow, the two blues) are not neighbours
    blues, warm = {"#0072B2", "#56B4E9"}, {"#E69F00", "#D55E00", "#F0E442"}
    n = 6  # the Lynx polygon
    for i in range(n):
        pair = {EDGE_PALETTE[i], EDGE_PALETTE[(i + 1) % n]}
        assert not (pair <= blues or pair <= warm), pair


def test_live_plot_x_range_is_the_motion():  # type: ignore[no-untyped-def]
    from tipover.app.viz.live import plot_scales

    t = np.linspace(0.0, 1.0, 1001)
    s = plot_scales(t, np.cos(t))
    assert s["x"]["range"] == (0.0, 1.0) and s["x"]["auto"] is False
    lo, hi = s["y"]["range"]
    assert lo < np.cos(1.0) and hi > 1.0 and hi - lo < 0.6
