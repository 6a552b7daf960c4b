"""Platform paths: the three forms, JSON multi-DOF, the slip check, wheel torques, the CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pyarrow.csv as pc
import pytest

from tipover.core.analysis import analyze
from tipover.core.errors import InputError
from tipover.core.mechanics.dynamics import base_wrench
from tipover.core.mechanics.platform_motion import base_motion, platform_motion, wheel_torques
from tipover.core.model.system import load_system
from tipover.core.motion.platform_path import PlatformPath
from tipover.core.motion.readers import from_arrays, read_trajectory

from .conftest import random_arm, random_std_params
from .test_moving_base import motion_from_states, pinocchio_planar, random_platform_states

pin = pytest.importorskip("pinocchio")

V, W = 0.6, 0.4  # m/s, rad/s: a steady left turn on a circle of radius V/W


def steady_turn(system, t):
    """The same motion as pose, twist and wheel angles (closed form)."""
    r, b = system.drive.wheel_radius, system.drive.track
    phi = W * t
    R = V / W
    pose = np.column_stack([R * np.sin(phi), R * (1 - np.cos(phi)), phi])
    twist = np.column_stack([np.full_like(t, V), np.full_like(t, W)])
    wheels = np.column_stack([(V - W * b / 2) * t / r, (V + W * b / 2) * t / r])
    return {"pose": pose, "twist": twist, "wheels": wheels}


def test_pose_twist_and_wheel_forms_give_the_same_motion(roberta):
    t = np.linspace(0, 2, 401)
    forms = steady_turn(roberta, t)
    motions = {k: platform_motion(roberta, t, PlatformPath(k, v, k)) for k, v in forms.items()}
    for m in motions.values():
        inner = slice(2, -2)
        np.testing.assert_allclose(m.v_b[inner], np.tile([V, 0, 0], (397, 1)), atol=1e-7)
        np.testing.assert_allclose(m.a_b[inner], np.tile([0, V * W, 0], (397, 1)), atol=1e-6)  # centripetal
        np.testing.assert_allclose(m.omega[inner], W, atol=1e-7)
        np.testing.assert_allclose(m.phi, W * t, atol=1e-9)
        np.testing.assert_allclose(m.x, forms["pose"][:, 0], atol=1e-5)  # trapezoid-integrated pose
        np.testing.assert_allclose(m.y, forms["pose"][:, 1], atol=1e-5)


def test_sideways_slip_is_rejected_with_time_and_size(roberta, reference):
    t = np.linspace(0, 1, 101)
    pose = np.column_stack([np.zeros_like(t), 0.3 * t**2, np.zeros_like(t)])  # sideways, y' = 0.6 t
    with pytest.raises(InputError) as err:
        analyze(
            roberta,
            reference,
            from_arrays(t, np.zeros((101, 6)), platform=PlatformPath("pose", pose, "side.csv")),
        )
    msg = str(err.value)
    assert "not drivable" in msg and "lateral slip of 0.6 m/s at t = 1 s" in msg
    assert "first above the 0.01 m/s tolerance at t = 0.02 s" in msg  # 0.006 m/s at t = 0.01 s is allowed
    assert err.value.source == "side.csv" and "heading" in err.value.hint


def test_slip_tolerance_and_l_F_follow_the_system_file(roberta):
    spec = roberta.spec.model_dump()
    spec["platform"]["drive"] = {"l_F": 0.3}
    shifted = load_system(spec)
    t = np.linspace(0, 2, 201)
    # turning in place about P: F, 0.3 m ahead of P, moves sideways at omega l_F (allowed)
    phi = 0.5 * t**2
    pose = np.column_stack([0.3 * np.cos(phi), 0.3 * np.sin(phi), phi])
    m = platform_motion(shifted, t, PlatformPath("pose", pose, "spin"))
    assert np.abs(m.slip).max() < 1e-6
    with pytest.raises(InputError, match="lateral slip"):
        platform_motion(roberta, t, PlatformPath("pose", pose, "spin"))  # l_F = 0: not drivable


def test_wrapped_heading_is_unwrapped(roberta):
    t = np.linspace(0, 2, 201)
    phi = 3.0 + 0.4 * t  # crosses pi
    pose = np.column_stack([np.zeros_like(t), np.zeros_like(t), np.angle(np.exp(1j * phi))])
    m = platform_motion(roberta, t, PlatformPath("pose", pose, "spin"))
    np.testing.assert_allclose(m.omega, 0.4, atol=1e-9)


def moveit_doc(pose, t, quaternion=lambda phi: [0.0, 0.0, np.sin(phi / 2), np.cos(phi / 2)]):
    def stamp(x):
        return {"sec": int(x), "nanosec": round((float(x) - int(x)) * 1e9)}

    return {
        "joint_trajectory": {
            "joint_names": [f"joint{i}" for i in range(1, 7)],
            "points": [{"positions": [0.0] * 6, "time_from_start": stamp(x)} for x in t],
        },
        "multi_dof_joint_trajectory": {
            "joint_names": ["virtual_joint"],
            "points": [
                {
                    "transforms": [
                        {
                            "translation": {"x": p[0], "y": p[1], "z": 0.0},
                            "rotation": dict(zip("xyzw", quaternion(p[2]), strict=True)),
                        }
                    ],
                    "time_from_start": stamp(x),
                }
                for p, x in zip(pose, t, strict=True)
            ],
        },
    }


def test_moveit_multi_dof_trajectory_reads_as_the_pose_columns(roberta):
    t = np.round(np.linspace(0, 2, 201), 9)
    pose = steady_turn(roberta, t)["pose"]
    traj = read_trajectory(json.dumps(moveit_doc(pose, t)).encode(), n_joints=6)
    assert traj.platform.kind == "pose"
    np.testing.assert_allclose(traj.platform.values, pose, atol=1e-12)


def test_quaternion_in_w_first_order_is_rejected(roberta):
    t = np.round(np.linspace(0, 1, 11), 9)
    pose = steady_turn(roberta, t)["pose"]
    doc = moveit_doc(pose, t, quaternion=lambda phi: [np.cos(phi / 2), 0.0, 0.0, np.sin(phi / 2)])
    with pytest.raises(InputError) as err:
        read_trajectory(json.dumps(doc).encode(), n_joints=6)
    assert "tilted" in err.value.message and "x, y, z, w" in err.value.hint
    assert err.value.field == "multi_dof_joint_trajectory.points[0].transforms[0].rotation"


@pytest.mark.parametrize("seed", [0, 1])
def test_wheel_torques_equal_pinocchio_planar_generalised_forces(seed):
    """Pinocchio's x, y, yaw joint forces of arm + lower body are what the wheels supply:
    traction sum along x_b, lateral force along y_b, and (b/2)(F_r - F_l) about P = F."""
    rng = np.random.default_rng(40 + seed)
    system = random_arm(rng, 6)
    P = random_std_params(rng, 6)
    N = 50
    q = rng.uniform(-np.pi, np.pi, (N, 6))
    qd, qdd = rng.normal(0, 2.0, (2, N, 6))
    pose, vel, acc = random_platform_states(rng, N)
    pm = motion_from_states(pose, vel, acc)
    f = base_wrench(system, P, q, qd, qdd, base_motion(system, pm))
    tau = wheel_torques(system, pm, f)
    model, data, _, _ = pinocchio_planar(system, P, lower=True)
    r, b = system.drive.wheel_radius, system.drive.track
    for k in range(N):
        g = pin.rnea(model, data, np.r_[pose[k], q[k]], np.r_[vel[k], qd[k]], np.r_[acc[k], qdd[k]])
        c, s = np.cos(pose[k, 2]), np.sin(pose[k, 2])
        traction = c * g[0] + s * g[1]  # world force of the x, y joints along x_b
        assert (tau[k, 0] + tau[k, 1]) / r == pytest.approx(traction, rel=1e-9, abs=1e-9)
        assert (tau[k, 1] - tau[k, 0]) * b / (2 * r) == pytest.approx(g[2], rel=1e-9, abs=1e-9)


def test_wheel_torque_limit_flags_samples(roberta, reference):
    spec = roberta.spec.model_dump()
    spec["platform"]["drive"] = {"wheel_torque_limit": 5.0}
    limited = load_system(spec)
    t = np.linspace(0, 1, 101)
    x = 0.5 * 2.0 * t**2 * (t < 0.5) + (0.25 + 1.0 * (t - 0.5)) * (t >= 0.5)  # 2 m/s^2, then 1 m/s
    path = PlatformPath("pose", np.column_stack([x, 0 * t, 0 * t]), "accel")
    r = analyze(limited, reference, from_arrays(t, np.zeros((101, 6)), platform=path))
    cols = r.columns()
    over = cols["wheel_torque_over"].astype(bool)
    np.testing.assert_array_equal(
        over, np.abs(np.column_stack([cols["tau_l"], cols["tau_r"]])).max(axis=1) > 5.0
    )
    assert over[10:40].all() and not over[60:].any()
    # 2 m/s^2 straight ahead with the arm still: total traction = total mass x acceleration
    m_total = r.summary["total_mass_kg"]
    np.testing.assert_allclose((cols["tau_l"] + cols["tau_r"])[10:40] / 0.1, m_total * 2.0, rtol=1e-9)
    assert r.summary["platform"]["wheel_torque_over_limit"][0]["t_start"] <= 0.1
    assert (
        "wheel_torque_over"
        not in analyze(roberta, reference, from_arrays(t, np.zeros((101, 6)), platform=path)).columns()
    )


def test_cli_takes_platform_columns_and_payloads(tmp_path):
    system = load_system()
    t = np.linspace(0, 2, 201)
    pose = steady_turn(system, t)["pose"]
    q = np.tile([0.0, 1.0, 1.0, 0.0, 0.0, 0.0], (201, 1))
    header = "t,q1,q2,q3,q4,q5,q6,x,y,phi"
    rows = [",".join(f"{v:.12g}" for v in (ti, *qi, *pi)) for ti, qi, pi in zip(t, q, pose, strict=True)]
    src = tmp_path / "drive.csv"
    src.write_text(header + "\n" + "\n".join(rows) + "\n")
    out, summ = tmp_path / "tl.csv", tmp_path / "s.json"
    cmd = [sys.executable, "-m", "tipover.core.cli", "analyze", str(src), "--out", str(out)]
    cmd += ["--summary", str(summ)]
    r = subprocess.run([*cmd, "--payload", "2,0,0,0.05,0.5,1.5"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    s = json.loads(summ.read_text())
    assert s["platform"]["form"] == "pose" and s["platform"]["max_speed_mps"] == pytest.approx(V, rel=1e-6)
    assert s["msz1"]["source"] == "parameter set" and not s["msz1"]["assumed"]
    assert s["payloads"][0]["mass_kg"] == 2.0 and s["payloads"][0]["samples_held"] == 100
    names = pc.read_csv(out).column_names
    assert names[-10:] == ["x", "y", "phi", "v", "omega", "a_x", "a_y", "tau_l", "tau_r", "payload_kg"]
    assert names[:7] == ["t", "fx", "fy", "fz", "mx", "my", "mz"]
    assert "platform:" in r.stdout
    bad = subprocess.run([*cmd, "--payload", "2,0,0"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "--payload" in bad.stderr and "mass,x,y,z,t_grasp" in bad.stderr
