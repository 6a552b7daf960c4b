"""Tipover Review's stability engine: pure computation, no web or database.

Public API::

    from tipover.core import load_system, load_parameters, read_trajectory, analyze
    system = load_system()                      # built-in Roberta P80.800 on Adept Lynx
    params = load_parameters(None, system)      # approximate reference parameters
    traj = read_trajectory("motion.csv", n_joints=system.n_joints, joint_names=system.joint_names)
    result = analyze(system, params, traj)      # timeline arrays + summary dict
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from tipover.core.analysis import AnalysisOptions, AnalysisResult, analyze
    from tipover.core.errors import InputError
    from tipover.core.model.payload import Payload, make_payload
    from tipover.core.model.system import RobotSystem, load_system
    from tipover.core.motion.platform_path import PlatformPath
    from tipover.core.motion.readers import from_arrays, read_trajectory
    from tipover.core.motion.trajectory import Trajectory
    from tipover.core.parameters.parameter_set import ParameterSet, load_parameters, with_payload

_API = {
    "tipover.core.analysis": ("AnalysisOptions", "AnalysisResult", "analyze"),
    "tipover.core.errors": ("InputError",),
    "tipover.core.model.payload": ("Payload", "make_payload"),
    "tipover.core.model.system": ("RobotSystem", "load_system"),
    "tipover.core.motion.platform_path": ("PlatformPath",),
    "tipover.core.motion.readers": ("from_arrays", "read_trajectory"),
    "tipover.core.motion.trajectory": ("Trajectory",),
    "tipover.core.parameters.parameter_set": ("ParameterSet", "load_parameters", "with_payload"),
}
_MODULE_OF = {name: module for module, names in _API.items() for name in names}


def __getattr__(name: str) -> Any:
    """The public API, imported on first use: ``import tipover.core.cli`` (every CLI command)
    need not load the whole engine first."""
    if name not in _MODULE_OF:
        raise AttributeError(f"module 'tipover.core' has no attribute {name!r}")
    value = getattr(importlib.import_module(_MODULE_OF[name]), name)
    globals()[name] = value
    return value


__all__ = [
    "AnalysisOptions",
    "AnalysisResult",
    "InputError",
    "ParameterSet",
    "Payload",
    "PlatformPath",
    "RobotSystem",
    "Trajectory",
    "analyze",
    "from_arrays",
    "load_parameters",
    "load_system",
    "make_payload",
    "read_trajectory",
    "with_payload",
]
