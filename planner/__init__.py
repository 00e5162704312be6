"""trailer-planner: steering-feasible paths for a tractor pulling passive trailers.

The names below are imported lazily, so ``import planner`` stays cheap and
never pulls in OMPL, fcl or rerun until they are used. Type checkers see them
through the ``TYPE_CHECKING`` imports, which never run.

Examples
--------
>>> import planner
>>> round(planner.steering_limit(planner.load_vehicle("auriga-alpha-like")).gamma_max, 2)
0.41
>>> issubclass(planner.errors.ConfigError, planner.errors.InputError)
True
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from . import errors

__version__ = "0.1.0"

if TYPE_CHECKING:
    from .dxf import write_report_dxf
    from .follow import FollowOptions, FollowResult, follow_line
    from .kinematics import ChainTrajectory, simulate
    from .lineio import load_line
    from .maps import OccupancyGrid, load_any, load_map, save_map
    from .matrices import MatrixRow, MatrixTable, matrix
    from .navpath import load_nav_path, load_path_any, nav_path_dict, write_nav_path
    from .path import Pose, SampledPath, Segment, TractorPath
    from .pathio import load_path
    from .pipeline import PlanRequest, PlanResult, PlanStatus, plan
    from .posecheck import PoseCheck, check_pose
    from .repair import RepairPolicy
    from .stations import load_stations
    from .steering import SteeringLimit, steering_limit
    from .template import TurningTemplate, turning_template
    from .trajectory import SpeedLimits, Trajectory
    from .turntest import TurnTestResult, turn_test
    from .vehicle import Body, Tractor, Trailer, Vehicle, load_vehicle, preset_names
    from .verification import (
        DEFAULT_OBSTACLE_CLEARANCE,
        VerificationReport,
        VerifyOptions,
        Violation,
        ViolationKind,
        verify,
    )

_EXPORTS = {
    "load_vehicle": "vehicle",
    "Vehicle": "vehicle",
    "Body": "vehicle",
    "Tractor": "vehicle",
    "Trailer": "vehicle",
    "preset_names": "vehicle",
    "Pose": "path",
    "Segment": "path",
    "TractorPath": "path",
    "SampledPath": "path",
    "simulate": "kinematics",
    "ChainTrajectory": "kinematics",
    "steering_limit": "steering",
    "SteeringLimit": "steering",
    "load_map": "maps",
    "load_any": "maps",
    "save_map": "maps",
    "OccupancyGrid": "maps",
    "verify": "verification",
    "VerifyOptions": "verification",
    "VerificationReport": "verification",
    "Violation": "verification",
    "ViolationKind": "verification",
    "plan": "pipeline",
    "PlanRequest": "pipeline",
    "PlanResult": "pipeline",
    "PlanStatus": "pipeline",
    "RepairPolicy": "repair",
    "SpeedLimits": "trajectory",
    "Trajectory": "trajectory",
    "load_path": "pathio",
    "turn_test": "turntest",
    "TurnTestResult": "turntest",
    "turning_template": "template",
    "TurningTemplate": "template",
    "follow_line": "follow",
    "FollowOptions": "follow",
    "FollowResult": "follow",
    "load_line": "lineio",
    "matrix": "matrices",
    "MatrixTable": "matrices",
    "MatrixRow": "matrices",
    "load_stations": "stations",
    # issue 12: what other tools read and write
    "check_pose": "posecheck",
    "PoseCheck": "posecheck",
    "nav_path_dict": "navpath",
    "write_nav_path": "navpath",
    "load_nav_path": "navpath",
    "load_path_any": "navpath",
    "write_report_dxf": "dxf",
    "DEFAULT_OBSTACLE_CLEARANCE": "verification",
}

__all__ = [
    "Body",
    "ChainTrajectory",
    "DEFAULT_OBSTACLE_CLEARANCE",
    "FollowOptions",
    "FollowResult",
    "MatrixRow",
    "MatrixTable",
    "OccupancyGrid",
    "PlanRequest",
    "PlanResult",
    "PlanStatus",
    "Pose",
    "PoseCheck",
    "RepairPolicy",
    "SampledPath",
    "Segment",
    "SpeedLimits",
    "SteeringLimit",
    "Tractor",
    "TractorPath",
    "Trailer",
    "Trajectory",
    "TurnTestResult",
    "TurningTemplate",
    "Vehicle",
    "VerificationReport",
    "VerifyOptions",
    "Violation",
    "ViolationKind",
    "check_pose",
    "errors",
    "follow_line",
    "load_any",
    "load_line",
    "load_map",
    "load_nav_path",
    "load_path",
    "load_path_any",
    "load_stations",
    "load_vehicle",
    "matrix",
    "nav_path_dict",
    "plan",
    "preset_names",
    "save_map",
    "simulate",
    "steering_limit",
    "turn_test",
    "turning_template",
    "verify",
    "write_nav_path",
    "write_report_dxf",
]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'planner' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(list(globals()) + __all__)
