"""Text and JSON renderings of results, and atomic output files.

Every machine-readable output carries the versions and the configuration it
was made with (see :func:`provenance`).
"""

from __future__ import annotations

import json
import math
import platform
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from .files import write_atomic

__all__ = ["provenance", "write_atomic", "write_json", "to_jsonable", "format_limits"]


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def provenance(**config: Any) -> dict:
    """Versions of this package and its numeric dependencies, plus ``config`` echoed."""
    versions = {
        name: _version(name)
        for name in ("trailer-planner", "numpy", "scipy", "shapely", "python-fcl", "ompl", "rerun-sdk")
    }
    versions["python"] = platform.python_version()
    return {"versions": versions, "config": to_jsonable(config)}


def to_jsonable(value: Any) -> Any:
    """Convert numpy values, tuples and non-finite floats into plain JSON values (inf/nan -> None)."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, Path):
        return str(value)
    return value


def write_json(path: str | Path, payload: Any) -> Path:
    return write_atomic(path, json.dumps(to_jsonable(payload), indent=2, allow_nan=False) + "\n")


def _fmt(x: float, digits: int = 4) -> str:
    return "none" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def format_limits(limit) -> str:
    """A readable table of a :class:`planner.steering.SteeringLimit`."""
    lines = [
        f"vehicle            {limit.vehicle}",
        f"gamma_max          {_fmt(limit.gamma_max)} 1/m   (min turning radius {_fmt(limit.min_turning_radius, 3)} m)",
        f"bound by           {limit.binding}",
        f"steady analysis    {_fmt(limit.steady_gamma_max)} 1/m   ({limit.steady_binding})",
        f"steering lock      {_fmt(limit.steering_lock)} 1/m",
        "dynamic analysis   "
        + (f"lowered it by {_fmt(limit.dynamic_reduction)} 1/m (tolerance {limit.tolerance:g})"
           if limit.dynamic_analysis and limit.dynamic_reduction > 0
           else ("ran, no reduction" if limit.dynamic_analysis else "not needed (inner hitches on-axle)")),
        "",
        "joint  eq.(6)    mech.(7)  back.(8)  limit(9)  binding               joint limit      "
        "steady angle  step peak  off-tracking",
    ]
    peaks = None if limit.step is None else np.degrees(limit.step.peaks)
    for k, j in enumerate(limit.joints):
        peak = "-" if peaks is None else f"{peaks[k]:.2f} deg"
        lines.append(
            f"{j.joint:>5}  {_fmt(j.equilibrium):>8}  {_fmt(j.mechanical):>8}  {_fmt(j.back_propagated):>8}"
            f"  {_fmt(j.limit):>8}  {j.binding:<20}  {math.degrees(j.effective_joint_limit):6.2f} deg "
            f"{'(' + j.joint_limit_source + ')':<8} {math.degrees(limit.steady_joint_angles[k]):8.2f} deg"
            f"  {peak:>9}  {_fmt(limit.off_tracking[k], 3):>8} m"
        )
    if not limit.joints:
        lines.append("  (no trailers)")
    lines.append("")
    lines.append("curvature in 1/m of the towing unit; joint angles at +gamma_max (a left turn is negative)")
    return "\n".join(lines)
