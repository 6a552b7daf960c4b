"""The 3D scene of one analysis, drawn into a viser scene (``server.scene``).

World frame W: z up, floor at z = 0.  The platform frame S_b stands at the height of the mount
point above the floor (``-polygon_b[:, 2]``, 0.743 m for the Lynx) with pose ``(x, y, phi)``
in W, so ``T_w_b = Trans(x, y, h) RotZ(phi)`` and the arm base is ``T_w_0 = T_w_b T_b_0``.

Scene tree (names carry the frame the node's pose is expressed in):

- ``/platform`` pose T_w_b; children ``/platform/<body>`` (one box per lower body, centred
  on its COM) and ``/platform/wrench`` (arrow, S_b);
- ``/polygon`` pose T_w_b; children ``/polygon/e1 .. /polygon/em`` (one line segment per
  support-polygon edge, edge i from point i to point i+1, on the floor) with labels;
- ``/arm`` pose T_w_0; ``/arm/link_0`` = S_0, ``/arm/link_1 .. /arm/link_nb`` the bodies' poses
  T_0_i (:func:`core.mechanics.kinematics.forward_kinematics`), ``/arm/flange`` pose T_0_e with
  axes and ``/arm/flange/payload_j`` boxes while held; the bones and joint housings on them
  (:mod:`app.viz.skeleton`), or, for a system imported from a robot description package,
  ``/robot`` with the robot's own meshes posed per sample (:mod:`app.viz.robot_meshes`);
- ``/com`` the whole-system static COM projected on the floor (W), ``/com_drop`` the line
  from the COM itself down to it; ``/zmp`` the ZMP on the floor (W, :func:`core.stability.criteria.zmp_b`);
- ``/polygon/e<i>/label`` "e<i> <margin> mm" (M_i / total weight at the frame's sample) and
  ``/polygon/e<i>/key`` a dot in the edge's palette colour (:data:`EDGE_PALETTE`, the
  dashboard's plots and shading use the same list); ``/time`` the sample's time in ms;
- ``/floor`` a grid.

Edge colours (per edge i, per sample): red when M_i < 0 (the weight and inertial forces tip
the system about that edge), amber when 0 <= M_i but within a warning threshold (alpha_hat_i
= alpha_i / alpha_nom below ``warn_alpha_hat``, or the equivalent distance M_i / (total
weight) below ``warn_margin_mm``), green otherwise.  The critical edge (argmin alpha_i, the
engine's ``critical_edge``) is drawn thicker.  Without thresholds there is no amber band.

Box sizes, radii and the force scale are for display only; no computation uses them.  The
force arrow is 2 mm per N unless the motion's largest force would make it longer than
:data:`ARROW_MAX_M`; then every frame uses the scale that fits (:attr:`SceneInput.force_scale`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import viser
import viser.transforms as vtf

from tipover.app.viz.robot_meshes import RobotMeshes, add_meshes
from tipover.app.viz.skeleton import add_skeleton
from tipover.core.frames import homogeneous, rot_z
from tipover.core.mechanics.kinematics import forward_kinematics
from tipover.core.model.system import RobotSystem
from tipover.core.parameters.parameter_set import ParameterSet
from tipover.core.stability.criteria import net_wrench_b, zmp_b

PayloadSpec = tuple[float, Sequence[float], float, float]
"""(mass kg, COM in S_e (3,) m, t_grasp s, t_release s): held for t_grasp <= t < t_release
(``math.inf``: to the end), as :class:`core.model.payload.Payload`."""

GREEN, AMBER, RED = (22, 163, 74), (245, 158, 11), (220, 38, 38)
LEVEL_COLORS = (GREEN, AMBER, RED)
"""Edge colour by level: 0 safe, 1 within the warning threshold, 2 negative margin."""
EDGE_THICKNESS_M = 0.015
CRITICAL_THICKNESS_M = 0.04
FORCE_SCALE_M_PER_N = 0.002
"""Length of the wrench arrow: 2 mm per N (the reference arm's weight, 227 N, is 0.45 m)."""
ARROW_MAX_M = 0.5
"""The longest the wrench arrow gets, m (the force scale shrinks to fit the motion's peak)."""
EDGE_PALETTE = ("#0072B2", "#E69F00", "#009E73", "#CC79A7", "#000000", "#D55E00", "#56B4E9", "#F0E442")
"""Edge identity colours, e1 first (Okabe & Ito's colour-blind-safe set, ordered so that the
look-alike pairs, the two blues and orange / vermillion / yellow, are not neighbouring edges);
static/js/names.js ``EDGE_PALETTE`` is the same list (tests/app/test_viz.py checks)."""
COM_RGB, ZMP_RGB = (17, 17, 17), (204, 121, 167)
CAMERA_FOV_RAD = 75.0 * np.pi / 180.0
"""viser's default vertical field of view (``InitialCameraConfig``), for the framing."""
PAYLOAD_DENSITY = 1000.0
"""kg/m^3: a payload is drawn as a cube of water of its mass (display only)."""
UPPER_BODY_FOOTPRINT = 0.6
"""Footprint of the lower bodies above the first, relative to the polygon's bounding box."""


@dataclass(frozen=True, eq=False)
class SceneInput:
    """Everything the scene shows, N samples of an n-joint arm on an m-edge polygon.

    system : the robot system; params : the parameter set of the analysis (link masses and
        first moments ``p_std[:, 6:10]`` for the COM)
    t : (N,) s; q : (N, n) rad
    columns : the engine's timeline columns (``AnalysisResult.columns()``): ``fx, fy, fz``
        (N, in S_0), ``M_1..M_m`` (N m), ``alpha_1..alpha_m``, ``alpha``, ``alpha_hat``,
        ``critical_edge`` (1-based), ``margin_mm``; each (N,)
    platform_pose : (N, 3) x m, y m, phi rad, pose of S_b in W; default the ``x, y, phi``
        columns of a moving-platform analysis, else standing at the origin
    payloads : held payloads (:data:`PayloadSpec`)
    warn_alpha_hat, warn_margin_mm : warning thresholds of the system (amber band)
    meshes : the robot's own URDF and meshes (a system imported from a package), else the
        skeleton and boxes for the platform's bodies
    """

    system: RobotSystem
    t: np.ndarray
    q: np.ndarray
    columns: Mapping[str, np.ndarray]
    params: ParameterSet
    platform_pose: np.ndarray | None = None
    payloads: Sequence[PayloadSpec] = ()
    warn_alpha_hat: float | None = None
    warn_margin_mm: float | None = None
    meshes: RobotMeshes | None = None

    def __post_init__(self) -> None:
        N, n, m = len(self.t), self.system.n_joints, self.system.n_edges
        if np.shape(self.t) != (N,) or N < 1:
            raise ValueError(f"expected `t` of shape (N,) with N >= 1, got {np.shape(self.t)}")
        if np.shape(self.q) != (N, n):
            raise ValueError(f"expected `q` of shape ({N}, {n}), got {np.shape(self.q)}")
        needed = ["fx", "fy", "fz", "alpha", "alpha_hat", "critical_edge", "margin_mm"]
        needed += [f"{c}_{i + 1}" for c in ("M", "alpha") for i in range(m)]
        missing = [c for c in needed if c not in self.columns]
        if missing:
            raise ValueError(f"timeline columns missing: {', '.join(missing)}")
        bad = [c for c in needed if np.shape(self.columns[c]) != (N,)]
        if bad:
            raise ValueError(
                f"expected timeline columns of shape ({N},), got {bad[0]} {np.shape(self.columns[bad[0]])}"
            )
        if self.platform_pose is not None and np.shape(self.platform_pose) != (N, 3):
            raise ValueError(
                f"expected `platform_pose` of shape ({N}, 3), got {np.shape(self.platform_pose)}"
            )

    @cached_property
    def pose_w_b(self) -> np.ndarray | None:
        """(N, 3) x, y, phi of S_b in W, or None for a platform standing at the origin."""
        if self.platform_pose is not None:
            return np.asarray(self.platform_pose, dtype=float)
        if all(c in self.columns for c in ("x", "y", "phi")):
            return np.column_stack([self.columns[c] for c in ("x", "y", "phi")]).astype(float)
        return None

    @cached_property
    def held(self) -> np.ndarray:
        """(N, p) bool: payload j held at sample k."""
        t = np.asarray(self.t, dtype=float)
        return (
            np.array([(t >= tg) & (t < tr) for _, _, tg, tr in self.payloads], dtype=bool)
            .reshape(len(self.payloads), len(t))
            .T
        )

    @cached_property
    def total_weight(self) -> np.ndarray:
        """(N,) N: (arm + lower bodies + held payloads) x g, as the engine's margin_mm uses."""
        masses = np.array([p[0] for p in self.payloads], dtype=float)
        m_total = self.params.arm_mass + self.system.lower_mass + self.held @ masses
        return m_total * self.system.gravity

    @cached_property
    def edge_moments(self) -> np.ndarray:
        """(N, m) N m, M_i (> 0 stabilising)."""
        return np.column_stack([self.columns[f"M_{i + 1}"] for i in range(self.system.n_edges)])

    @cached_property
    def edge_margin_mm(self) -> np.ndarray:
        """(N, m) mm: M_i / total weight, the equivalent COM distance to edge i."""
        return 1000.0 * self.edge_moments / self.total_weight[:, None]

    @cached_property
    def alpha_nom(self) -> float:
        """alpha / alpha_hat of the analysis (its normalisation)."""
        alpha, alpha_hat = (np.asarray(self.columns[c], dtype=float) for c in ("alpha", "alpha_hat"))
        k = int(np.argmax(np.abs(alpha_hat)))
        return float(alpha[k] / alpha_hat[k])

    @cached_property
    def edge_level(self) -> np.ndarray:
        """(N, m) int8: 0 safe, 1 within a warning threshold, 2 negative (index of LEVEL_COLORS)."""
        m = self.system.n_edges
        near = np.zeros_like(self.edge_moments, dtype=bool)
        if self.warn_alpha_hat is not None:
            alpha_i = np.column_stack([self.columns[f"alpha_{i + 1}"] for i in range(m)])
            near |= alpha_i / self.alpha_nom < self.warn_alpha_hat
        if self.warn_margin_mm is not None:
            near |= self.edge_margin_mm < self.warn_margin_mm
        return np.where(self.edge_moments < 0, 2, np.where(near, 1, 0)).astype(np.int8)

    @cached_property
    def force_scale(self) -> float:
        """m per N of the wrench arrow: 2 mm/N, smaller when the motion's largest arm force
        would give an arrow longer than ARROW_MAX_M."""
        f = np.column_stack([self.columns[c] for c in ("fx", "fy", "fz")]).astype(float)
        peak = float(np.nanmax(np.linalg.norm(f, axis=1), initial=0.0))
        return FORCE_SCALE_M_PER_N if peak * FORCE_SCALE_M_PER_N <= ARROW_MAX_M else ARROW_MAX_M / peak

    @cached_property
    def zmp_b(self) -> np.ndarray | None:
        """(N, 2) m: ZMP (x, y) in S_b on the floor (NaN without ground force), from the
        engine's ``zmp_x_b, zmp_y_b`` columns when present, else :func:`core.stability.criteria.zmp_b`
        of the net wrench of a standing platform (arm load from the ``fx..mz`` columns plus
        the lower bodies' weights); None for a moving platform without those columns (the
        lower bodies' inertial forces are not in the timeline)."""
        if all(c in self.columns for c in ("zmp_x_b", "zmp_y_b")):
            return np.column_stack([self.columns["zmp_x_b"], self.columns["zmp_y_b"]]).astype(float)
        if self.pose_w_b is not None or not all(c in self.columns for c in ("mx", "my", "mz")):
            return None
        f_0 = np.column_stack([self.columns[c] for c in ("fx", "fy", "fz", "mx", "my", "mz")])
        F, N_O = net_wrench_b(self.system, f_0.astype(float))
        return zmp_b(self.system, F, N_O)

    @cached_property
    def critical(self) -> np.ndarray:
        """(N,) 0-based critical edge."""
        return np.asarray(self.columns["critical_edge"]).astype(np.int64) - 1


@dataclass
class SceneHandles:
    """The nodes :func:`update_frame` moves (``links``: S_1..S_n and S_e, FK order)."""

    platform: viser.FrameHandle
    polygon: viser.FrameHandle
    arm: viser.FrameHandle
    links: list[viser.FrameHandle]
    edges: list[viser.LineSegmentsHandle]
    payloads: list[viser.BoxHandle]
    com: viser.CylinderHandle
    wrench: viser.ArrowsHandle
    com_drop: viser.LineSegmentsHandle | None = None
    zmp: viser.BoxHandle | None = None
    labels: list[viser.LabelHandle] | None = None
    time: viser.LabelHandle | None = None
    robot: viser.FrameHandle | None = None  # /robot, the URDF's root (with meshes)
    robot_urdf: Any = None  # its viser.extras.ViserUrdf


def floor_height(system: RobotSystem) -> float:
    """Height of the S_b origin above the floor, m (the support polygon lies on the floor)."""
    return float(-system.polygon_b[:, 2].mean())


def T_w_b(system: RobotSystem, pose: np.ndarray | None) -> np.ndarray:
    """Pose of S_b in W (4, 4) for a platform pose (x m, y m, phi rad), None: the origin."""
    x, y, phi = (0.0, 0.0, 0.0) if pose is None else (float(v) for v in pose)
    return homogeneous(rot_z(phi), [x, y, floor_height(system)])


def p_b_com(
    system: RobotSystem,
    params: ParameterSet,
    q: np.ndarray,
    payloads: Sequence[tuple[float, Sequence[float]]] = (),
) -> np.ndarray:
    """Static centre of mass of the whole system in S_b, (3,) m, for one pose q (n,) rad.

    ``p_com = (sum_i (m_i p_i + R_i ms_i) + sum_k m_k p_k + sum_j m_j T_b_e c_j) / sum m``
    with, for link i, ``p_i, R_i`` the pose of S_i in S_b (``T_b_0`` times forward
    kinematics), ``ms_i = p_std[i, 6:9]`` its first moment in S_i (kg m) and ``m_i =
    p_std[i, 9]``; lower bodies k with mass m_k at p_k (S_b); held payloads j with mass m_j
    and COM c_j in S_e.  Static: the inertial forces of the motion are not in it (the
    edge colours and the wrench arrow carry them).
    """
    R_0, p_0 = forward_kinematics(system, np.asarray(q, dtype=float)[None])
    R_b, p_b = system.R_b_0 @ R_0[0], p_0[0] @ system.R_b_0.T + system.p_b_0
    n = system.n_bodies
    ms, m = params.p_std[:, 6:9], params.p_std[:, 9]
    first = (m[:, None] * p_b[:n]).sum(axis=0) + np.einsum("ijk,ik->j", R_b[:n], ms)
    first += system.body_mass @ system.body_com_b
    mass = m.sum() + system.lower_mass
    for m_j, c_e in payloads:
        first += m_j * (R_b[n] @ np.asarray(c_e, dtype=float) + p_b[n])
        mass += m_j
    return first / mass


def hex_rgb(color: str) -> tuple[int, int, int]:
    """ "#RRGGBB" -> (r, g, b) 0..255."""
    return int(color[1:3], 16), int(color[3:5], 16), int(color[5:7], 16)


def edge_label(i: int, margin_mm: float) -> str:
    """The 3D label of edge i (1-based) with its margin M_i / (total weight), mm."""
    return f"e{i} {margin_mm:+.0f} mm" if np.isfinite(margin_mm) else f"e{i}"


def time_label(t: float) -> str:
    """The time of a frame's sample in ms (0.054 s -> "t = 54 ms"; sub-ms sampling keeps a decimal)."""
    ms = 1000.0 * t
    return f"t = {ms:.0f} ms" if abs(ms - round(ms)) < 1e-6 else f"t = {ms:.1f} ms"


def camera_framing(inp: SceneInput) -> tuple[np.ndarray, np.ndarray]:
    """Initial camera (position, look_at) in W, m: looking from front-right-above at the
    centre of the sphere around the support polygon and every arm joint origin over the
    motion (platform pose included), far enough for that sphere to fill the view."""
    system = inp.system
    every = max(1, len(inp.t) // 200)
    pts = []
    for k in range(0, len(inp.t), every):
        T_wb = T_w_b(system, None if inp.pose_w_b is None else inp.pose_w_b[k])
        T_w0 = T_wb @ homogeneous(system.R_b_0, system.p_b_0)
        _, p_0 = forward_kinematics(system, inp.q[k][None])
        pts.append(p_0[0] @ T_w0[:3, :3].T + T_w0[:3, 3])
        pts.append(system.polygon_b @ T_wb[:3, :3].T + T_wb[:3, 3])
    p = np.vstack(pts)
    lo, hi = p.min(axis=0), p.max(axis=0)
    centre = (lo + hi) / 2
    radius = max(float(np.linalg.norm(p - centre, axis=1).max()), 0.2)
    view = np.array([1.0, -1.2, 0.9]) / np.linalg.norm([1.0, -1.2, 0.9])
    distance = 1.02 * radius / np.sin(CAMERA_FOV_RAD / 2)
    return centre + distance * view, centre


def _wxyz(R: np.ndarray) -> np.ndarray:
    return vtf.SO3.from_matrix(R).wxyz


def _add_platform(scene: viser.SceneApi, system: RobotSystem, *, boxes: bool = True) -> viser.FrameHandle:
    platform = scene.add_frame("/platform", show_axes=False)
    if not boxes:
        return platform
    xy = system.polygon_b[:, :2]
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    bottom = float(system.polygon_b[:, 2].mean())
    order = np.argsort(system.body_com_b[:, 2])
    for j, k in enumerate(order):
        com = system.body_com_b[k]
        height = 2.0 * (com[2] - bottom)
        if height <= 0:
            continue
        scale = 1.0 if j == 0 else UPPER_BODY_FOOTPRINT
        size = (hi - lo) * scale
        scene.add_box(
            f"/platform/{system.body_names[k]}",
            color=(70, 80, 95) if j == 0 else (150, 160, 175),
            dimensions=(float(size[0]), float(size[1]), height),
            opacity=0.35,
            position=(float(com[0]), float(com[1]), float(com[2])),
        )
        bottom += height
    return platform


def _add_polygon(scene: viser.SceneApi, system: RobotSystem) -> tuple[viser.FrameHandle, list, list]:
    polygon = scene.add_frame("/polygon", show_axes=False)
    labels = []
    p = system.polygon_b.copy()
    p[:, 2] += 0.002  # just above the floor grid
    centre = p.mean(axis=0)
    edges = []
    for i in range(system.n_edges):
        a, b = p[i], p[(i + 1) % system.n_edges]
        edges.append(
            scene.add_line_segments(
                f"/polygon/e{i + 1}",
                points=np.array([[a, b]]),
                colors=np.array([[GREEN, GREEN]], dtype=np.uint8),
                thickness=EDGE_THICKNESS_M,
            )
        )
        mid = (a + b) / 2
        out = mid - centre
        out[2] = 0.0
        at = mid + 0.1 * out / np.linalg.norm(out)
        labels.append(scene.add_label(f"/polygon/e{i + 1}/label", f"e{i + 1}", position=at))
        key = hex_rgb(EDGE_PALETTE[i % len(EDGE_PALETTE)])
        scene.add_icosphere(
            f"/polygon/e{i + 1}/key", radius=0.018, color=key, position=at - 0.04 * out / np.linalg.norm(out)
        )
    return polygon, edges, labels


def build_static(scene: viser.SceneApi, inp: SceneInput, k: int = 0) -> SceneHandles:
    """Create every node of the scene, posed at sample k; returns the handles to animate."""
    system = inp.system
    scene.add_grid("/floor", width=4.0, height=4.0, cell_size=0.1, section_size=0.5)
    platform = _add_platform(scene, system, boxes=inp.meshes is None)
    polygon, edges, labels = _add_polygon(scene, system)
    arm, links = add_skeleton(scene, system, bones=inp.meshes is None)
    robot, robot_urdf = (None, None)
    if inp.meshes is not None:
        robot, robot_urdf = add_meshes(scene, inp.meshes, set(system.tree.link_bodies))
    payloads = [
        scene.add_box(
            f"/arm/flange/payload_{j + 1}",
            color=(147, 51, 234),
            dimensions=((mass / PAYLOAD_DENSITY) ** (1 / 3),) * 3,
            position=tuple(float(c) for c in com_e),
            visible=False,
        )
        for j, (mass, com_e, _, _) in enumerate(inp.payloads)
    ]
    com = scene.add_cylinder("/com", radius=0.035, height=0.006, color=COM_RGB)
    scene.add_label("/com/label", "COM", position=(0.04, 0.0, 0.01))
    com_drop = scene.add_line_segments(
        "/com_drop", points=np.zeros((1, 2, 3)), colors=COM_RGB, thickness=0.006
    )
    zmp = None
    if inp.zmp_b is not None:
        zmp = scene.add_box("/zmp", color=ZMP_RGB, dimensions=(0.05, 0.05, 0.006))
        scene.add_label("/zmp/label", "ZMP", position=(0.04, 0.0, 0.01))
    time = scene.add_label("/time", "t", position=(0.0, 0.0, 2.0 * floor_height(system) + 0.3))
    wrench = scene.add_arrows(
        "/platform/wrench",
        points=np.zeros((1, 2, 3)),
        colors=(234, 88, 12),
        shaft_radius=0.012,
        head_radius=0.03,
        head_length=0.06,
    )
    handles = SceneHandles(
        platform,
        polygon,
        arm,
        links,
        edges,
        payloads,
        com,
        wrench,
        com_drop,
        zmp,
        labels,
        time,
        robot,
        robot_urdf,
    )
    update_frame(handles, inp, k)
    return handles


def update_frame(handles: SceneHandles, inp: SceneInput, k: int) -> None:
    """Pose and colour the scene for sample k (only changed values are sent)."""
    system = inp.system
    pose = None if inp.pose_w_b is None else inp.pose_w_b[k]
    T_wb = T_w_b(system, pose)
    T_w0 = T_wb @ homogeneous(system.R_b_0, system.p_b_0)
    for node, T in ((handles.platform, T_wb), (handles.polygon, T_wb), (handles.arm, T_w0)):
        node.wxyz, node.position = _wxyz(T[:3, :3]), T[:3, 3]
    R_0, p_0 = forward_kinematics(system, inp.q[k][None])
    for node, R, p in zip(handles.links, R_0[0], p_0[0], strict=True):
        node.wxyz, node.position = _wxyz(R), p
    if handles.robot is not None and inp.meshes is not None:
        handles.robot_urdf.update_cfg(inp.meshes.cfg_of(system, inp.q[k]))
        T = T_wb @ inp.meshes.T_b_root()
        handles.robot.wxyz, handles.robot.position = _wxyz(T[:3, :3]), T[:3, 3]
    crit = int(inp.critical[k])
    for i, edge in enumerate(handles.edges):
        color = LEVEL_COLORS[int(inp.edge_level[k, i])]
        edge.colors = np.array([[color, color]], dtype=np.uint8)
        edge.thickness = CRITICAL_THICKNESS_M if i == crit else EDGE_THICKNESS_M
    held = inp.held[k]
    for box, on in zip(handles.payloads, held, strict=True):
        box.visible = bool(on)
    loads = [(m, c) for (m, c, _, _), on in zip(inp.payloads, held, strict=True) if on]
    com_w = T_wb @ np.append(p_b_com(system, inp.params, inp.q[k], loads), 1.0)
    handles.com.position = (com_w[0], com_w[1], 0.003)
    if handles.com_drop is not None:
        handles.com_drop.points = np.array([[com_w[:3], [com_w[0], com_w[1], 0.003]]])
    if handles.zmp is not None and inp.zmp_b is not None:
        z = inp.zmp_b[k]
        handles.zmp.visible = bool(np.isfinite(z).all())
        if handles.zmp.visible:
            zmp_w = T_wb @ np.array([z[0], z[1], -floor_height(system), 1.0])
            handles.zmp.position = (zmp_w[0], zmp_w[1], 0.004)
    for i, label in enumerate(handles.labels or []):
        label.text = edge_label(i + 1, float(inp.edge_margin_mm[k, i]))
    if handles.time is not None:
        handles.time.text = time_label(float(inp.t[k]))
    f_0 = np.array([inp.columns[c][k] for c in ("fx", "fy", "fz")], dtype=float)
    f_b = system.R_b_0 @ -f_0  # the arm's load on the platform (thesis 3.38)
    handles.wrench.points = np.array([[system.p_b_0, system.p_b_0 + inp.force_scale * f_b]])
