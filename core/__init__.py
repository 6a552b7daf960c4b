"""Tipover Review's stability engine: pure computation, no web or database.

Public API::

    from tipover.core import load_system, load_parameters, read_trajectory, analyze
    system = load_system()                      # built-in Roberta P80.800 on Adept Lynx
    params = load_parameters(None, system)      # approximate reference parameters
    traj = read_trajectory("motion.csv", n_joints=system.n_joints, joint_names=system.joint_names)
    result = analyze(system, params, traj)      # timeline arrays + summary dict
"""

from tipover.core.analysis import AnalysisOptions, AnalysisResult, analyze
from tipover.core.errors import InputError
from tipover.core.model.payload import Payload, make_payload
from tipover.core.model.system import RobotSystem, load_system
from tipover.core.motion.platform_path import PlatformPath
from tipover.core.motion.readers import from_arrays, read_trajectory
from tipover.core.motion.trajectory import Trajectory
from tipover.core.parameters.parameter_set import ParameterSet, load_parameters, with_payload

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
