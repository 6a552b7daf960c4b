"""The bundled example trajectories (thesis §5.4): q1 follows a quintic 0 -> pi over T.

Regenerate with ``python -m core.presets.make_examples``.

- ``q1_quintic_T0.5.csv``: 1 kHz, t, q1..q6, qd1..qd6, qdd1..qdd6 (rad, rad/s, rad/s^2);
- ``q1_quintic_T1.0_positions.json``: ROS 2 ``trajectory_msgs/JointTrajectory`` at 250 Hz
  with positions only (velocities and accelerations are derived on reading).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).with_name("examples")


def quintic(T: float, rate_hz: float, n: int = 6) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(round(T * rate_hz) + 1) / rate_hz
    x = t / T
    q, qd, qdd = (np.zeros((len(t), n)) for _ in range(3))
    q[:, 0] = np.pi * (10 * x**3 - 15 * x**4 + 6 * x**5)
    qd[:, 0] = np.pi * (30 * x**2 - 60 * x**3 + 30 * x**4) / T
    qdd[:, 0] = np.pi * (60 * x - 180 * x**2 + 120 * x**3) / T**2
    return t, q, qd, qdd


def main() -> None:
    HERE.mkdir(exist_ok=True)
    t, q, qd, qdd = quintic(0.5, 1000.0)
    header = ["t"] + [f"{p}{j + 1}" for p in ("q", "qd", "qdd") for j in range(6)]
    rows = np.column_stack([t, q, qd, qdd])
    lines = [",".join(header)] + [",".join(f"{v:.12g}" for v in row) for row in rows]
    (HERE / "q1_quintic_T0.5.csv").write_text("\n".join(lines) + "\n")
    t, q, _, _ = quintic(1.0, 250.0)
    points = []
    for tk, qk in zip(t, q, strict=True):
        sec = int(np.floor(tk + 1e-12))
        points.append(
            {
                "positions": [round(float(v), 12) for v in qk],
                "time_from_start": {"sec": sec, "nanosec": round((tk - sec) * 1e9)},
            }
        )
    doc = {"joint_names": [f"joint{j + 1}" for j in range(6)], "points": points}
    (HERE / "q1_quintic_T1.0_positions.json").write_text(json.dumps(doc) + "\n")


if __name__ == "__main__":
    main()
