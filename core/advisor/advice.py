"""The advice document of a motion: what ``tipover advise`` prints and ``POST /api/v1/advice``
answers (docs/advisor.md): the fastest safe time scale, the heaviest safe payload, the
analysis, the other criteria and, when the parameters carry spreads, the uncertainty."""

from __future__ import annotations

from typing import Any

from tipover.core.advisor.comparison import compare_criteria
from tipover.core.advisor.margins import Margin
from tipover.core.advisor.payload import advise_payload
from tipover.core.advisor.speed import SpeedAdvice, advise_speed
from tipover.core.analysis import AnalysisOptions, analyze
from tipover.core.errors import InputError
from tipover.core.model.system import RobotSystem
from tipover.core.motion.trajectory import Trajectory
from tipover.core.parameters.parameter_set import ParameterSet
from tipover.core.stability.criteria import criteria_timeline
from tipover.core.stability.normalisation import Nominal


def advise(
    system: RobotSystem,
    params: ParameterSet,
    traj: Trajectory,
    margin: Margin,
    nominal: Nominal = "first",
    payload_com: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> tuple[dict[str, Any], SpeedAdvice]:
    """The advice document and the speed advice.

    Document keys: the contract (``min_time_scale``, ``safe_duration_s``,
    ``time_scale_binding``, ``max_payload_kg``, ``payload_binding``; ``payload_reason``: why
    ``max_payload_kg`` is null, else null), the sections ``speed``,
    ``payload``, ``analysis``, ``criteria`` and, when the parameters carry spreads,
    ``uncertainty``, and ``warnings``.  payload_com : COM of the advised payload in S_e, m.
    """
    speed = advise_speed(system, params, traj, margin, nominal)
    payload = advise_payload(system, params, traj, payload_com, margin, nominal)
    warnings = list(params.warnings)
    out: dict[str, Any] = {
        "min_time_scale": speed.to_dict()["min_time_scale"],
        "safe_duration_s": speed.to_dict()["safe_duration_s"],
        "time_scale_binding": speed.binding,
        "max_payload_kg": payload.to_dict()["max_payload_kg"],
        "payload_reason": payload.reason,
        "payload_binding": payload.binding,
        "speed": speed.to_dict(),
        "payload": payload.to_dict(),
    }
    try:
        result = analyze(system, params, traj, AnalysisOptions(nominal=nominal))
    except InputError as e:  # the start pose tips: no alpha_hat timeline, the advice still stands
        warnings.append(f"no analysis timeline: {e}")
        result = None
    if result is not None:
        s = result.summary
        keys = ("verdict", "min_alpha_hat", "t_min_alpha_hat", "critical_edge_at_min", "unstable_intervals")
        out["analysis"] = {k: s[k] for k in keys}
        out["criteria"] = compare_criteria(result, criteria_timeline(system, params, traj, result.f_base_0))
        if "uncertainty" in s:
            out["uncertainty"] = s["uncertainty"]
    out["warnings"] = warnings
    return out, speed
