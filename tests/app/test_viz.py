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

from app.viz.recording import frame_samples, record_scene
from app.viz.scene import GREEN, RED, SceneInput
from core.analysis import AnalysisOptions, analyze
from core.kinematics import forward_kinematics
from core.parameters import load_parameters
from core.payload import make_payload
from core.system import load_system
from core.trajectory import from_arrays, read_trajectory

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
    path = resources.files("core.presets").joinpath("examples/q1_quintic_T0.5.csv")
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
