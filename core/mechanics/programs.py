"""Motion programs and Fourier-series trajectories, sampled into a :class:`Trajectory`.

A **program** (JSON, ``"format": "program"``; schema :class:`Program`, documented in
docs/advisor.md) is a start pose and a list of moves run one after the other:

- ``ptp``: joint target (rad).  All joints move on the straight joint-space line
  ``q = q0 + (q1 - q0) sigma(t)``, so they start and stop together; sigma is a quintic or a
  trapezoidal (constant-acceleration) profile, the fastest whose joint speeds and
  accelerations stay within the limits (program ``limits``, overridable per move);
- ``lin``: flange target position (m) and optionally orientation in S_b.  Straight line in
  position, constant-axis rotation in orientation, sigma limited by the Cartesian limits;
  joint positions by numerical IK at every sample (:mod:`core.mechanics.ik`), qd = J^-1 [v; w] and
  qdd = J^-1 ([a; dw] - Jdot qd), exact for the sampled path;
- ``wait``: hold the pose for ``duration`` s;
- ``grasp`` / ``release``: the payload (mass, COM and inertia in S_e) is held from the grasp
  to the release (or the end): the program's payload schedule (``Trajectory.payloads``);
- ``platform``: the platform drives ``distance`` (m, forward) while turning by ``rotation``
  (rad, left positive) over ``duration`` s, on a circular arc (a straight line or a turn on the
  spot as special cases), quintic in time; the arm holds its pose.  The program then carries a
  ``pose`` platform path (x, y, phi of F in W from (0, 0, 0)), drivable by construction.

A **Fourier** trajectory (``"format": "fourier"``, thesis ch. 4 excitation form, Swevers'
parametrisation) per joint j, with w_f = 2 pi f_base::

    q_j(t) = q0_j + sum_l  a_jl / (w_f l) sin(w_f l t) - b_jl / (w_f l) cos(w_f l t)

Each move is sampled on its own uniform grid (spacing <= 1 / rate_hz) whose ends are the
move's ends, so every waypoint is a sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError
from scipy.spatial.transform import Rotation

from tipover.core.errors import InputError
from tipover.core.mechanics.ik import SINGULAR_SIGMA, flange_bias_0, flange_pose_0, jacobian_0, solve_ik
from tipover.core.model.payload import Payload, make_payload
from tipover.core.model.system import RobotSystem, pydantic_to_input_error
from tipover.core.motion.platform_path import PlatformPath
from tipover.core.motion.readers import from_arrays
from tipover.core.motion.trajectory import SampleLimits, Trajectory

PROGRAM_FORMATS = ("program", "fourier")
Pos = Annotated[float, Field(gt=0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]
Vec3 = tuple[Finite, Finite, Finite]
PerJoint = Pos | list[Pos]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class JointLimits(_Strict):
    velocity: PerJoint | None = Field(None, description="rad/s, one value or one per joint")
    acceleration: PerJoint | None = Field(None, description="rad/s^2, one value or one per joint")


class CartesianLimits(_Strict):
    linear_velocity: Pos | None = Field(None, description="m/s")
    linear_acceleration: Pos | None = Field(None, description="m/s^2")
    angular_velocity: Pos | None = Field(None, description="rad/s")
    angular_acceleration: Pos | None = Field(None, description="rad/s^2")


Profile = Literal["quintic", "trapezoid"]


class PTP(_Strict):
    type: Literal["ptp"]
    target: list[Finite] = Field(description="joint positions, rad")
    profile: Profile = "quintic"
    limits: JointLimits | None = None
    duration: Pos | None = Field(
        None, description="s; slower than the limits allow is fine, faster is an error"
    )


class LIN(_Strict):
    type: Literal["lin"]
    position: Vec3 = Field(description="flange origin in S_b, m")
    orientation: tuple[Vec3, Vec3, Vec3] | None = Field(None, description="R_b_e rows; default: keep")
    profile: Profile = "quintic"
    limits: CartesianLimits | None = None
    duration: Pos | None = None


class Wait(_Strict):
    type: Literal["wait"]
    duration: Pos


class Grasp(_Strict):
    type: Literal["grasp"]
    mass: Pos = Field(description="kg")
    com: Vec3 = Field((0.0, 0.0, 0.0), description="payload COM in S_e, m")
    inertia: tuple[Vec3, Vec3, Vec3] | None = Field(None, description="about the COM, in S_e, kg m^2")


class Release(_Strict):
    type: Literal["release"]


class PlatformMove(_Strict):
    type: Literal["platform"]
    duration: Pos = Field(description="s")
    distance: Finite = Field(0.0, description="arc length driven by F, m, forward positive")
    rotation: Finite = Field(0.0, description="heading change, rad, left (counter-clockwise) positive")


Move = Annotated[PTP | LIN | Wait | Grasp | Release | PlatformMove, Field(discriminator="type")]


class Program(_Strict):
    format: Literal["program"]
    name: str | None = None
    rate_hz: Pos = Field(description="sampling rate, Hz")
    start: list[Finite] = Field(description="start joint positions, rad")
    limits: JointLimits = JointLimits()
    cartesian_limits: CartesianLimits = CartesianLimits()
    moves: list[Move] = Field(min_length=1)


class Fourier(_Strict):
    format: Literal["fourier"]
    name: str | None = None
    rate_hz: Pos
    base_frequency_hz: Pos
    periods: Annotated[int, Field(ge=1)] = 1
    q0: list[Finite] = Field(description="offsets, rad")
    a: list[list[Finite]] = Field(description="(n, L) sine coefficients, rad/s")
    b: list[list[Finite]] = Field(description="(n, L) cosine coefficients, rad/s")


@dataclass(frozen=True, eq=False)
class SampledProgram:
    """A sampled program: the trajectory, the move boundaries and the markers.

    segments : per move {"move", "type", "t_start", "t_end"} (s); waypoints : (M + 1, n) rad,
    the pose at the start and after each move; events : grasp/release/platform markers with
    their time.
    """

    trajectory: Trajectory
    segments: list[dict[str, Any]]
    waypoints: np.ndarray
    events: list[dict[str, Any]] = field(default_factory=list)


def is_program(data: dict[str, Any]) -> bool:
    """True when a JSON document is a program or a Fourier trajectory (not samples)."""
    return data.get("format") in PROGRAM_FORMATS


def _per_joint(value: float | list[float] | None, n: int, where: str, src: str) -> np.ndarray | None:
    if value is None:
        return None
    arr = np.full(n, float(value)) if isinstance(value, int | float) else np.array(value, dtype=float)
    if arr.shape != (n,):
        raise InputError(
            f"expected one value or {n} (one per joint), got {len(arr)}", source=src, field=where
        )
    return arr


# --- scalar profiles sigma(tau) on [0, T]: 0 -> 1 -------------------------------------


def quintic_time(v: float, a: float) -> float:
    """Shortest T of ``10x^3 - 15x^4 + 6x^5`` with peak speed <= v, acceleration <= a (per unit)."""
    return max(15.0 / (8.0 * v), math.sqrt(10.0 / (math.sqrt(3.0) * a)))


def trapezoid_time(v: float, a: float) -> float:
    """Shortest T of a constant-acceleration profile over a unit distance."""
    return 1.0 / v + v / a if v * v < a else 2.0 / math.sqrt(a)


def profile(kind: Profile, T: float, v: float, a: float, tau: np.ndarray) -> tuple[np.ndarray, ...]:
    """sigma, dsigma, ddsigma at local times tau (s) for a move of duration T >= the shortest.

    Trapezoid: the stretched profile keeps the acceleration a and lowers the cruise speed to
    ``v' = (a T - sqrt(a^2 T^2 - 4 a)) / 2`` so that it still ends at T.
    """
    if kind == "quintic":
        x = tau / T
        return (
            10 * x**3 - 15 * x**4 + 6 * x**5,
            (30 * x**2 - 60 * x**3 + 30 * x**4) / T,
            (60 * x - 180 * x**2 + 120 * x**3) / T**2,
        )
    vc = 0.5 * (a * T - math.sqrt(max(a * a * T * T - 4.0 * a, 0.0)))
    ta = vc / a
    up, down = tau < ta, tau > T - ta
    s = np.where(up, 0.5 * a * tau**2, np.where(down, 1.0 - 0.5 * a * (T - tau) ** 2, vc * (tau - 0.5 * ta)))
    ds = np.where(up, a * tau, np.where(down, a * (T - tau), vc))
    dds = np.where(up, a, np.where(down, -a, 0.0))
    return s, ds, dds


def _duration(kind: Profile, v: float, a: float, asked: float | None, where: str, src: str) -> float:
    T = quintic_time(v, a) if kind == "quintic" else trapezoid_time(v, a)
    if asked is None:
        return T
    if asked < T * (1 - 1e-12):
        raise InputError(
            f"duration {asked:g} s is shorter than the limits allow ({T:.6g} s)",
            source=src,
            field=f"{where}.duration",
            hint="raise the limits or the duration",
        )
    return asked


def _grid(T: float, rate_hz: float) -> np.ndarray:
    return np.linspace(0.0, T, max(math.ceil(T * rate_hz - 1e-9), 1) + 1)


Segment = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # tau, q, qd, qdd


def _ptp(move: PTP, q0: np.ndarray, prog: Program, rate: float, where: str, src: str) -> Segment:
    n = len(q0)
    q1 = np.array(move.target, dtype=float)
    if q1.shape != (n,):
        raise InputError(f"target has {len(q1)} joints, the arm has {n}", source=src, field=f"{where}.target")
    delta = q1 - q0
    lim = move.limits or JointLimits()
    v = _per_joint(
        lim.velocity if lim.velocity is not None else prog.limits.velocity, n, f"{where}.limits", src
    )
    a = _per_joint(
        lim.acceleration if lim.acceleration is not None else prog.limits.acceleration,
        n,
        f"{where}.limits",
        src,
    )
    if v is None or a is None:
        raise InputError(
            "a PTP move needs joint velocity and acceleration limits",
            source=src,
            field=f"{where}.limits",
            hint="give program 'limits': {'velocity': ..., 'acceleration': ...} (rad/s, rad/s^2)",
        )
    moving = np.abs(delta) > 0
    if not moving.any():
        tau = _grid(move.duration or 0.0, rate) if move.duration else np.zeros(1)
        z = np.zeros((len(tau), n))
        return tau, np.tile(q0, (len(tau), 1)), z, z
    # sigma's own limits: the tightest joint, per unit of its stroke
    vs = float(np.min(v[moving] / np.abs(delta[moving])))
    as_ = float(np.min(a[moving] / np.abs(delta[moving])))
    T = _duration(move.profile, vs, as_, move.duration, where, src)
    tau = _grid(T, rate)
    s, ds, dds = profile(move.profile, T, vs, as_, tau)
    return tau, q0 + np.outer(s, delta), np.outer(ds, delta), np.outer(dds, delta)


def _lin(move: LIN, q0: np.ndarray, system: RobotSystem, prog: Program, where: str, src: str) -> Segment:
    R_start, p_start = (x[0] for x in flange_pose_0(system, q0[None]))
    p_end = system.R_b_0.T @ (np.array(move.position) - system.p_b_0)
    R_end = R_start if move.orientation is None else system.R_b_0.T @ np.array(move.orientation)
    if move.orientation is not None:
        Rb = np.array(move.orientation)
        if np.abs(Rb.T @ Rb - np.eye(3)).max() > 1e-6 or np.linalg.det(Rb) < 0:
            raise InputError(
                "orientation must be a rotation matrix to 1e-6", source=src, field=f"{where}.orientation"
            )
    phi_0 = R_start @ Rotation.from_matrix(R_start.T @ R_end).as_rotvec()  # rotation axis*angle, S_0
    dp = p_end - p_start
    lim = move.limits or CartesianLimits()
    base = prog.cartesian_limits

    def pick(name: str) -> float | None:
        own = getattr(lim, name)
        return own if own is not None else getattr(base, name)

    parts = [(float(np.linalg.norm(dp)), "linear"), (float(np.linalg.norm(phi_0)), "angular")]
    v_unit, a_unit = np.inf, np.inf
    for length, kind in parts:
        if length == 0:
            continue
        v, a = pick(f"{kind}_velocity"), pick(f"{kind}_acceleration")
        if v is None or a is None:
            raise InputError(
                f"a LIN move with {kind} motion needs {kind}_velocity and {kind}_acceleration limits",
                source=src,
                field=f"{where}.limits",
                hint="give program 'cartesian_limits' or the move's 'limits'",
            )
        v_unit, a_unit = min(v_unit, v / length), min(a_unit, a / length)
    if not np.isfinite(v_unit):
        raise InputError(
            "LIN target equals the current flange pose", source=src, field=where, hint="use a wait"
        )
    T = _duration(move.profile, v_unit, a_unit, move.duration, where, src)
    tau = _grid(T, prog.rate_hz)
    s, ds, dds = profile(move.profile, T, v_unit, a_unit, tau)
    N, n = len(tau), len(q0)
    q = np.empty((N, n))
    q_prev = q0
    for k, sk in enumerate(s):
        R_k = Rotation.from_rotvec(sk * phi_0).as_matrix() @ R_start
        res = solve_ik(system, R_k, p_start + sk * dp, q_prev)
        at = f"at t = {tau[k]:.6g} s into the move (path fraction {sk:.3g})"
        if not res.converged:
            near = (
                f"; the arm is at a singular pose there (smallest singular value {res.sigma_min:.2g}): "
                "the line leaves the workspace or crosses a singularity"
                if res.sigma_min < 10 * SINGULAR_SIGMA
                else ""
            )
            raise InputError(
                f"LIN path not reachable {at}: pose error {np.linalg.norm(res.error):.3g}{near}",
                source=src,
                field=where,
                hint="move the target closer to the arm or reach it with a PTP move",
            )
        if res.singular:
            raise InputError(
                f"LIN path passes through a singular pose {at} (smallest singular value of the "
                f"Jacobian {res.sigma_min:.2g})",
                source=src,
                field=where,
                hint="shift the line away from the singular pose or use a PTP move",
            )
        q[k] = q_prev = res.q
    twist = np.concatenate([np.outer(ds, dp), np.outer(ds, phi_0)], axis=1)
    accel = np.concatenate([np.outer(dds, dp), np.outer(dds, phi_0)], axis=1)
    J = jacobian_0(system, q)
    qd = np.linalg.solve(J, twist[..., None])[..., 0]
    qdd = np.linalg.solve(J, (accel - flange_bias_0(system, q, qd))[..., None])[..., 0]
    return tau, q, qd, qdd


def _hold(q0: np.ndarray, T: float, rate: float) -> Segment:
    tau = _grid(T, rate)
    z = np.zeros((len(tau), len(q0)))
    return tau, np.tile(q0, (len(tau), 1)), z, z


def _validate(model: type[BaseModel], data: dict[str, Any], src: str) -> Any:
    try:
        return model.model_validate(data)
    except ValidationError as e:
        raise pydantic_to_input_error(e, src) from e


def sample_program(system: RobotSystem, data: dict[str, Any], source: str = "program") -> SampledProgram:
    """Validate a program or Fourier document and sample it (module docstring)."""
    if data.get("format") == "fourier":
        return _sample_fourier(system, _validate(Fourier, data, source), source)
    prog: Program = _validate(Program, data, source)
    n = system.n_joints
    q = np.array(prog.start, dtype=float)
    if q.shape != (n,):
        raise InputError(f"start has {len(q)} joints, the arm has {n}", source=source, field="start")
    pieces: list[Segment] = []
    poses: list[np.ndarray] = []  # platform pose (x, y, phi) per sample of each piece
    segments, events, waypoints = [], [], [q]
    payloads: list[Payload] = []
    holding: tuple[int, Grasp, float] | None = None
    pose = np.zeros(3)
    t0 = 0.0
    for i, move in enumerate(prog.moves):
        where = f"moves[{i}]"
        if isinstance(move, Grasp | Release):
            events.append({"t": t0, "move": i, **move.model_dump()})
            if isinstance(move, Grasp):
                if holding is not None:
                    raise InputError(
                        f"grasp while still holding the payload of moves[{holding[0]}]",
                        source=source,
                        field=where,
                        hint="release it first",
                    )
                holding = (i, move, t0)
            else:
                if holding is None:
                    raise InputError("release without a grasp before it", source=source, field=where)
                payloads.append(_payload(holding, t0, source))
                holding = None
            continue
        if isinstance(move, PTP):
            tau, qs, qds, qdds = _ptp(move, q, prog, prog.rate_hz, where, source)
        elif isinstance(move, LIN):
            tau, qs, qds, qdds = _lin(move, q, system, prog, where, source)
        else:  # wait, platform: the arm holds its pose
            tau, qs, qds, qdds = _hold(q, move.duration, prog.rate_hz)
        if isinstance(move, PlatformMove):
            events.append({"t": t0, "t_end": t0 + float(tau[-1]), "move": i, **move.model_dump()})
            poses.append(_arc(pose, move, tau))
        else:
            poses.append(np.tile(pose, (len(tau), 1)))
        pose = poses[-1][-1]
        pieces.append((t0 + tau, qs, qds, qdds))
        segments.append({"move": i, "type": move.type, "t_start": t0, "t_end": t0 + float(tau[-1])})
        t0 += float(tau[-1])
        q = qs[-1]
        waypoints.append(q)
    if not pieces:
        raise InputError("the program has no motion (only markers)", source=source, field="moves")
    if holding is not None:
        payloads.append(_payload(holding, None, source))
    # consecutive moves share their boundary sample: keep the first move's
    t = np.concatenate([pieces[0][0]] + [p[0][1:] for p in pieces[1:]])
    cols = [np.concatenate([pieces[0][j]] + [p[j][1:] for p in pieces[1:]]) for j in (1, 2, 3)]
    platform = None
    if any(isinstance(m, PlatformMove) for m in prog.moves):
        platform = PlatformPath("pose", np.concatenate([poses[0]] + [p[1:] for p in poses[1:]]), source)
    q, qd, qdd = cols
    traj = _to_trajectory(t, q, qd, qdd, system, prog.name or source, platform, payloads)
    return SampledProgram(traj, segments, np.array(waypoints), events)


def _payload(holding: tuple[int, Grasp, float], t_release: float | None, source: str) -> Payload:
    i, g, t_grasp = holding
    inertia = None if g.inertia is None else [list(r) for r in g.inertia]
    return make_payload(g.mass, g.com, inertia, t_grasp, t_release, source=source, field=f"moves[{i}]")


def _arc(pose: np.ndarray, move: PlatformMove, tau: np.ndarray) -> np.ndarray:
    """Poses (N, 3) x m, y m, phi rad of F in W along a circular arc from ``pose``: arc length
    ``distance sigma(tau)``, heading ``phi0 + rotation sigma(tau)``, sigma the quintic 0 -> 1.
    Moving along its heading, F never slips sideways (eq. 2.46 with l_F = 0)."""
    x = tau / move.duration
    sigma = 10 * x**3 - 15 * x**4 + 6 * x**5
    x0, y0, phi0 = pose
    phi = phi0 + move.rotation * sigma
    if abs(move.rotation) < 1e-12:  # straight line
        arc_x, arc_y = np.cos(phi0) * move.distance * sigma, np.sin(phi0) * move.distance * sigma
    else:  # radius distance / rotation (infinite curvature: a turn on the spot)
        radius = move.distance / move.rotation
        arc_x, arc_y = radius * (np.sin(phi) - np.sin(phi0)), -radius * (np.cos(phi) - np.cos(phi0))
    return np.column_stack([x0 + arc_x, y0 + arc_y, phi])


def _to_trajectory(
    t: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    system: RobotSystem,
    source: str,
    platform: PlatformPath | None = None,
    payloads: list[Payload] | None = None,
) -> Trajectory:
    if len(t) < 2:
        raise InputError("the program lasts no time", source=source, field="moves")
    dt = np.diff(t)
    limits = SampleLimits(min_dt_s=min(1e-6, float(dt.min())), max_dt_s=max(1.0, float(dt.max())))
    return from_arrays(
        t,
        q,
        qd,
        qdd,
        joint_names=system.joint_names,
        source=source,
        limits=limits,
        platform=platform,
        payloads=payloads or (),
    )


def _sample_fourier(system: RobotSystem, f: Fourier, source: str) -> SampledProgram:
    n = system.n_joints
    q0 = np.array(f.q0, dtype=float)
    a, b = np.array(f.a, dtype=float), np.array(f.b, dtype=float)
    if q0.shape != (n,) or a.ndim != 2 or a.shape[0] != n or a.shape != b.shape:
        raise InputError(
            f"expected q0 of {n} values and a, b of shape ({n}, L) each, got q0 {q0.shape}, a {a.shape}, "
            f"b {b.shape}",
            source=source,
            field="a",
        )
    wf = 2 * math.pi * f.base_frequency_hz
    T = f.periods / f.base_frequency_hz
    t = _grid(T, f.rate_hz)
    wl = wf * np.arange(1, a.shape[1] + 1)  # (L,)
    S, C = np.sin(np.outer(t, wl)), np.cos(np.outer(t, wl))  # (N, L)
    q = q0 + (S / wl) @ a.T - (C / wl) @ b.T
    qd = C @ a.T + S @ b.T
    qdd = -(S * wl) @ a.T + (C * wl) @ b.T
    traj = _to_trajectory(t, q, qd, qdd, system, f.name or source)
    seg = [{"move": 0, "type": "fourier", "t_start": 0.0, "t_end": float(T)}]
    return SampledProgram(traj, seg, np.array([q[0], q[-1]]))


def program_schema() -> dict[str, Any]:
    """JSON Schema of the program document (for docs and the API)."""
    return Program.model_json_schema()
