"""A URDF system analysed: the summary names the wrench frame, and a motion that leaves a
joint's URDF limits is analysed with a stated warning (never silently)."""

from __future__ import annotations

import numpy as np

from tipover.core.analysis import analyze
from tipover.core.model.system import load_system
from tipover.core.model.urdf import system_from_urdf
from tipover.core.motion.readers import from_arrays
from tipover.core.parameters.parameter_set import load_parameters

from .urdf_cases import SHARE, TIAGO_CONTACTS, TIAGO_NO_HAND


def test_the_summary_states_the_frame_and_every_limit_left():
    system = load_system(system_from_urdf(TIAGO_NO_HAND, contacts=TIAGO_CONTACTS, package_dirs=[SHARE]))
    params = load_parameters(None, system)
    names = system.joint_names
    t = np.linspace(0.0, 1.0, 101)
    mid = system.tree.limits.mean(axis=1)
    q = np.tile(mid, (len(t), 1))
    inside = analyze(system, params, from_arrays(t, q, np.zeros_like(q), np.zeros_like(q))).summary
    assert inside["wrench_frame"] == "base_footprint"
    assert not any("leaves its limits" in w for w in inside["warnings"])
    torso, arm4 = names.index("torso_lift_joint"), names.index("arm_4_joint")
    q = q.copy()
    q[40:45, torso] = system.tree.limits[torso, 1] + 0.01  # 1 cm above the lift's top
    q[70, arm4] = system.tree.limits[arm4, 0] - 0.2
    s = analyze(system, params, from_arrays(t, q, np.zeros_like(q), np.zeros_like(q))).summary
    warned = [w for w in s["warnings"] if "leaves its limits" in w]
    assert len(warned) == 2
    assert (
        f"q{torso + 1} (torso_lift_joint)" in warned[0] and "5 sample(s)" in warned[0] and " m " in warned[0]
    )
    assert f"q{arm4 + 1} (arm_4_joint)" in warned[1] and "t = 0.7 s" in warned[1] and "rad" in warned[1]
