"""Benchmark tasks: one plan (and its tractor-only baseline) per scenario x query x planner x seed.

A task is a plain dict, picklable and echoed into the results as it was run.
:func:`run_plan_task` is what a worker process runs on it.
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Iterable
from typing import Any

from planner.model.goalunit import goal_unit_index

from .scenario import Scenario

__all__ = ["baseline_goal", "error_text", "failure_record", "plan_request", "plan_tasks",
           "run_plan_task"]


def plan_tasks(scenarios: Iterable[Scenario], baseline: bool = True) -> list[dict]:
    """One task per scenario x query x planner x seed."""
    tasks = []
    for sc in scenarios:
        for qi, q in zip(sc.query_indices, sc.queries):
            for planner in sc.planners:
                for seed in sc.seeds:
                    tasks.append({
                        "kind": "plan", "scenario": sc.name, "map": sc.map, "vehicle": sc.vehicle,
                        "query": qi, "start": list(q.start), "goal": list(q.goal), "goal_unit": q.goal_unit,
                        "start_joints": None if q.start_joints is None else list(q.start_joints), "planner": planner,
                        "seed": seed, "time_limit": sc.time_limit, "request": dict(sc.request),
                        "baseline": baseline,
                    })
    return tasks


_GRIDS: dict[str, Any] = {}


def _grid(spec: str):
    """The map of a task, loaded once per worker process, with the one-off costs paid up front.

    The map's distance field is computed here, and the modules a plan loads
    on first use (OMPL, fcl, scipy.spatial for off-tracking: 0.2-0.3 s
    together) are imported, so that whichever seed a worker happens to run
    first does not carry them in its planning time.
    """
    grid = _GRIDS.get(spec)
    if grid is None:
        import scipy.spatial  # noqa: F401

        import planner.check.collision  # noqa: F401
        import planner.sampling.tractor  # noqa: F401
        from planner.io.scenarios import MAP_NAMES

        if spec in MAP_NAMES:
            from planner.io.scenarios import build

            grid = build(spec)
        else:
            from planner.io.mapio import load_any

            grid = load_any(spec)
        grid.distance_field()
        _GRIDS[spec] = grid
    return grid


def error_text(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def _report_figures(report, path) -> dict:
    """Path and chain figures of a verified path (SI units; angles as ratios to their limits)."""
    import numpy as np

    peaks, limits = np.asarray(report.peak_joint_angles), np.asarray(report.joint_limits)
    return {
        "length": float(path.length),
        "cusps": int(path.cusps),
        "peak_theta_ratio": float(np.max(peaks / limits)) if peaks.size else None,
        "peak_theta_deg": np.degrees(peaks).tolist(),
        "joint_limits_deg": np.degrees(limits).tolist(),
        "min_clearance_per_unit": [float(c.clearance) for c in report.obstacle_clearance],
        "max_off_tracking": float(np.max(report.max_off_tracking)) if report.max_off_tracking.size else None,
    }


def _violation_kinds(report) -> list[str]:
    return sorted({v.kind.value for v in report.violations}) if report is not None else []


def _baseline(grid, vehicle, request) -> dict:
    """The tractor alone, as a chain-unaware planner would plan it, then checked for the whole chain."""
    from planner.analysis.baseline import tractor_only

    t = time.perf_counter()
    only = tractor_only(grid, vehicle, request)
    tractor, report = only.tractor, only.report
    out = {"status": tractor.status.value, "found": tractor.path is not None, "turning_radius": only.turning_radius,
           "planning_time": tractor.planning_time, "time_to_first_solution": tractor.time_to_first_solution,
           "length": tractor.length, "chain_passed": only.chain_passed, "violations": _violation_kinds(report),
           "first_violation": None, "verify_time": None}
    if report is not None:
        out["verify_time"] = time.perf_counter() - t - tractor.planning_time
        v = report.first_violation()
        out["first_violation"] = v.describe(report.unit_names) if v is not None else None
    return out


def run_plan_task(task: dict) -> dict:
    """Run one plan (and its baseline) and return its figures; never raises.

    Parameters
    ----------
    task : dict
        From :func:`plan_tasks`.

    Returns
    -------
    dict
        The task's keys plus ``status``, ``ok``, the times, attempts, the path
        figures of a verified path, ``baseline`` and ``error`` (``None``, or
        the text of the exception that stopped the run).
    """
    record = {k: task[k] for k in ("kind", "scenario", "query", "planner", "seed", "time_limit")}
    record.update(goal_unit=task["goal_unit"], status=None, ok=False, error=None, baseline=None,
                  stage=None, expansions=None, analytic_shots=None)
    try:
        from planner.model.vehicle import load_vehicle
        from planner.pipeline import plan

        grid = _grid(task["map"])
        vehicle = load_vehicle(task["vehicle"])
        request = plan_request(task)
        result = plan(grid, vehicle, request)
        stats = result.statistics
        record.update(
            status=result.status.value, ok=bool(result.ok), reason=result.reason,
            time_to_first_solution=stats.time_to_first_solution,
            time_to_first_verified=stats.time_to_first_verified, total_time=stats.total_time,
            attempts=stats.attempts, repairs=max(0, stats.attempts - 1), turning_radius=result.turning_radius,
            violations=[] if result.ok else _violation_kinds(result.report),
            # the chain-state search's figures, where the planner reports them
            stage=_stage(getattr(stats, "stage", None)), expansions=getattr(stats, "expansions", None),
            analytic_shots=getattr(stats, "analytic_shots", None),
        )
        if result.ok:
            record.update(_report_figures(result.report, result.path))
        if task.get("baseline"):
            goal = baseline_goal(task, vehicle)
            record["baseline"] = _baseline(grid, vehicle, plan_request(dict(task, goal=list(goal),
                                                                            goal_unit="tractor")))
            record["baseline"]["goal"] = list(goal)
    except Exception as exc:  # a benchmark keeps going: the error is a result too
        record.update(error=error_text(exc), traceback=traceback.format_exc(limit=-4))
    return record


def baseline_goal(task: dict, vehicle) -> tuple[float, float, float]:
    """The tractor pose (m, m, rad) the baseline plans to.

    The goal itself, or for a trailer's goal the tractor's pose with the chain
    straight ahead of that trailer: what a user of a tractor-only planner
    would type in (issue 9's ``--goal 41,38.1,-90`` for a yard dock bay).
    """
    from .checks import tractor_pose_ahead_of

    x, y, yaw = task["goal"]
    return tractor_pose_ahead_of(vehicle, (x, y, yaw), goal_unit_index(task["goal_unit"], vehicle.n_trailers))


def _stage(value) -> str | None:
    return None if value is None else str(getattr(value, "value", value))


def plan_request(task: dict):
    """The :class:`planner.PlanRequest` of a task (its goal unit, start joints and the scenario's request fields)."""
    from planner import Pose
    from planner.pipeline import PlanRequest

    extra: dict[str, Any] = {}
    if task.get("start_joints") is not None:
        extra["initial_joint_angles"] = tuple(float(a) for a in task["start_joints"])
    return PlanRequest.from_flat(start=Pose(*task["start"]), goal=Pose(*task["goal"]), planner=task["planner"],
                       time_limit=float(task["time_limit"]), seed=int(task["seed"]),
                       goal_unit=task["goal_unit"], **task["request"], **extra)


def failure_record(task: dict, error: str) -> dict:
    record = {k: task.get(k) for k in ("kind", "scenario", "query", "planner", "seed", "time_limit",
                                       "axis", "value")}
    record.update(status=None, ok=False, error=error)
    return record

