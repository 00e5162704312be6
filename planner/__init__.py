"""trailer-planner: steering-feasible paths for a tractor pulling passive trailers.

The names below are imported lazily, so ``import planner`` stays cheap and
never pulls in OMPL, fcl or rerun until they are used.

Examples
--------
>>> import planner
>>> round(planner.steering_limit(planner.load_vehicle("auriga-alpha-like")).gamma_max, 2)
0.41
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "load_vehicle": "vehicle",
    "Vehicle": "vehicle",
    "preset_names": "vehicle",
    "Pose": "path",
    "Segment": "path",
    "TractorPath": "path",
    "SampledPath": "path",
    "simulate": "kinematics",
    "steering_limit": "steering",
    "SteeringLimit": "steering",
    "load_map": "maps",
    "load_any": "maps",
    "OccupancyGrid": "maps",
    "verify": "verification",
    "VerifyOptions": "verification",
    "VerificationReport": "verification",
    "plan": "pipeline",
    "PlanRequest": "pipeline",
    "PlanResult": "pipeline",
    "PlanStatus": "pipeline",
    "SpeedLimits": "trajectory",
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
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'planner' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(list(globals()) + __all__)
