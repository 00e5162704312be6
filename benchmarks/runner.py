"""Benchmark suite: how fast and how reliably plan() finds a path the whole chain can drive.

Run it with ``python -m benchmarks`` (or ``trailer-planner bench``)::

    python -m benchmarks                       # the quick suite, 2 worker processes
    python -m benchmarks --full --jobs 2       # more seeds, every planner, scaling runs
    python -m benchmarks --scenario my.yaml --out bench.json

Scenario files
--------------
Each ``benchmarks/scenarios/*.yaml`` names a map, a vehicle, queries and how
to run them::

    name: warehouse-tugger
    description: tugger train through the rack aisles
    map: warehouse            # a bundled map (planner.scenarios) or a map_server YAML path,
                              # relative to this file
    vehicle: tugger-train     # a preset name or a vehicle YAML path (relative to this file)
    queries: bundled          # the bundled map's queries, or a list of
                              #   {start: {x: 18, y: 5.3, yaw_deg: 0}, goal: {...}, label: ...}
    request: {tractor_clearance: 0.1}   # further PlanRequest fields (SI units; no *_deg)
    quick: {planners: [bitstar, rrtconnect], seeds: 3, time_limit: 2.0, queries: [0, 2]}
    full:  {planners: all, seeds: 10, time_limit: 5.0}

``seeds`` is a count (seeds 0..N-1) or a list; ``planners: all`` means every
planner OMPL offers here; ``queries`` inside ``quick``/``full`` picks queries by
index. A file without a ``quick`` block is run only by ``--full``.

What is measured
----------------
Every (scenario, query, planner, seed) is one :func:`planner.plan` call in a
worker process, followed by the **baseline**: the tractor alone planned by
:func:`planner.planning.plan_tractor` with the same turning radius
(``radius_margin / gamma_0m``), footprint, clearance, planner, seed and
``improve_time`` as the plan's first attempt but the whole time budget, and
*no* chain verification or repair, which is what a
Nav2-style tractor planner hands over; its path is then checked with
:func:`planner.verify` for the whole chain.

Per scenario x planner the table gives: verified successes over all runs;
time to the first tractor solution and to the first verified one (median and
95th percentile over *all* runs, a run that never got there counting as
slower than any that did, so ``>T`` means that share of runs did not get there
within the budget T); path length relative to the shortest verified path any
planner or seed found for the same query; repair attempts per plan (attempts
after the first); the peak |theta_i| / theta_i,limit; the smallest obstacle
clearance of any unit; the largest off-tracking of any trailer; cusps. Path
figures are over verified paths only.

Scaling (``--scaling``, part of ``--full``) plans a tugger train on
synthetic maps of side 25-400 m at 5 cm cells, and with 0-10 carts on a
100 m map, with RRT-Connect (which stops at its first solution) and BIT* (the
default, which keeps shortening it for the request's ``improve_time``). Each
case runs in a fresh process so that its peak resident memory
(``getrusage``) belongs to that case alone.

JSON
----
Written atomically (temporary file, then ``os.replace``). Top-level keys:
``schema``, ``suite``, ``versions`` (with ``source``, the git commit of the
tree, ``+dirty`` if ``planner/`` or ``benchmarks/`` had uncommitted changes),
``machine`` (platform, cpu count, load average at the start),
``config`` (the arguments), ``scenarios`` (resolved, with their seeds),
``rows`` (the table), ``baseline`` (per scenario, pooled over planners, and
per planner), ``runs`` (one record per plan, with its seed), ``failures``
(runs whose worker raised or died, with the error text), ``scaling`` and
``wall_time``. Times in s, lengths in m, memory in MiB; ``null`` where a
figure does not exist (no verified path, or a percentile not reached within
the budget).
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import os
import platform
import sys
import time
import traceback
from collections import Counter
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import yaml

from planner.errors import ConfigError, TrailerPlannerError

__all__ = [
    "SCENARIO_DIR",
    "QuerySpec",
    "Scenario",
    "load_scenario",
    "scenario_files",
    "plan_tasks",
    "scaling_tasks",
    "run_plan_task",
    "run_scaling_task",
    "run_tasks",
    "synthetic_map",
    "tugger_chain",
    "summarise",
    "summarise_scaling",
    "format_table",
    "run_suite",
    "main",
]

SCHEMA = "trailer-planner-bench/1"
SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"
SUITES = ("quick", "full")
_SCENARIO_KEYS = {"name", "description", "map", "vehicle", "queries", "request", "quick", "full"}
_SUITE_KEYS = {"planners", "seeds", "time_limit", "queries"}
# PlanRequest fields a scenario may set besides start, goal, planner, time_limit and seed
_REQUEST_KEYS = {
    "allow_reverse", "align", "radius_margin", "tractor_clearance", "obstacle_clearance", "unit_clearance",
    "max_attempts", "max_iterations", "improve_time", "verify_step",
}


# ------------------------------------------------------------------ scenarios


@dataclass(frozen=True)
class QuerySpec:
    """A start/goal pair of tractor axle poses: (x [m], y [m], yaw [rad])."""

    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    label: str = ""

    def to_dict(self) -> dict:
        def pose(p):
            return {"x": p[0], "y": p[1], "yaw_deg": round(math.degrees(p[2]), 9)}

        return {"start": pose(self.start), "goal": pose(self.goal), "label": self.label}


@dataclass(frozen=True)
class Scenario:
    """One scenario file resolved for one suite.

    Attributes
    ----------
    name, description : str
    map : str
        A bundled map name, or the absolute path of a map YAML file.
    vehicle : str
        A preset name, or the absolute path of a vehicle YAML file.
    queries : tuple of QuerySpec
        The queries this suite runs.
    query_indices : tuple of int
        Their indices among the file's queries (for reading results back).
    planners : tuple of str
    seeds : tuple of int
    time_limit : float
        Budget of each plan (s), repairs included.
    request : dict
        Further :class:`planner.PlanRequest` fields.
    source : str
        The scenario file.
    """

    name: str
    description: str
    map: str
    vehicle: str
    queries: tuple[QuerySpec, ...]
    query_indices: tuple[int, ...]
    planners: tuple[str, ...]
    seeds: tuple[int, ...]
    time_limit: float
    request: dict = field(default_factory=dict)
    source: str = ""

    def to_dict(self) -> dict:
        return {
            "name": self.name, "description": self.description, "map": self.map, "vehicle": self.vehicle,
            "queries": [dict(q.to_dict(), index=i) for i, q in zip(self.query_indices, self.queries)],
            "planners": list(self.planners), "seeds": list(self.seeds), "time_limit": self.time_limit,
            "request": dict(self.request), "source": self.source,
        }


def _all_planners() -> tuple[str, ...]:
    from planner.planning import PlannerName

    return tuple(p.value for p in PlannerName)


def _pose_from(data: Any, field_name: str, source: str) -> tuple[float, float, float]:
    if not isinstance(data, dict) or set(data) != {"x", "y", "yaw_deg"}:
        raise ConfigError(field_name, data, "must be a mapping with exactly x, y (m) and yaw_deg (deg)", source)
    values = []
    for key in ("x", "y", "yaw_deg"):
        v = data[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(f"{field_name}.{key}", v, "must be a finite number", source)
        values.append(float(v))
    return values[0], values[1], math.radians(values[2])


def _queries_from(raw: Any, map_name: str, bundled: bool, source: str) -> list[QuerySpec]:
    if raw is None or raw == "bundled":
        if not bundled:
            raise ConfigError("queries", raw, "must list start/goal poses unless the map is a bundled one", source)
        from planner.scenarios import QUERIES

        return [QuerySpec(tuple(s), tuple(g), f"bundled {k}") for k, (s, g) in enumerate(QUERIES[map_name])]
    if not isinstance(raw, list) or not raw:
        raise ConfigError("queries", raw, "must be 'bundled' or a non-empty list of {start, goal}", source)
    out = []
    for k, item in enumerate(raw):
        where = f"queries[{k}]"
        if not isinstance(item, dict) or not {"start", "goal"} <= set(item) or set(item) - {"start", "goal", "label"}:
            raise ConfigError(where, item, "must be a mapping with start, goal and optionally label", source)
        out.append(QuerySpec(_pose_from(item["start"], f"{where}.start", source),
                             _pose_from(item["goal"], f"{where}.goal", source), str(item.get("label", ""))))
    return out


def _seeds_from(raw: Any, source: str, where: str) -> tuple[int, ...]:
    if isinstance(raw, int) and not isinstance(raw, bool):
        if raw < 1:
            raise ConfigError(where, raw, "must be a count >= 1 or a list of seeds", source)
        return tuple(range(raw))
    if (isinstance(raw, list) and raw and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in raw)
            and len(set(raw)) == len(raw)):
        return tuple(raw)
    raise ConfigError(where, raw, "must be a count >= 1 or a list of distinct integers >= 0", source)


def _planners_from(raw: Any, source: str, where: str) -> tuple[str, ...]:
    from planner.planning import PlannerName

    if raw == "all":
        return _all_planners()
    if not isinstance(raw, list) or not raw:
        raise ConfigError(where, raw, "must be 'all' or a non-empty list of planner names", source)
    out = []
    for name in raw:
        try:
            out.append(PlannerName(str(name)).value)
        except ValueError:
            raise ConfigError(where, name, f"unknown planner (choose from {', '.join(_all_planners())})",
                              source) from None
    return tuple(dict.fromkeys(out))


def load_scenario(path: str | os.PathLike, suite: str = "quick") -> Scenario | None:
    """Read a scenario file and resolve it for one suite.

    Parameters
    ----------
    path : path-like
        A scenario YAML file (see the module docstring).
    suite : {"quick", "full"}

    Returns
    -------
    Scenario or None
        ``None`` when the file has no block for ``suite`` (it is not part of it).

    Raises
    ------
    planner.errors.ConfigError
        Naming the field and value of the first problem found.
    """
    from planner.scenarios import MAP_NAMES

    if suite not in SUITES:
        raise ConfigError("suite", suite, f"must be one of {', '.join(SUITES)}")
    path = Path(path)
    source = str(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError("scenario", source, f"cannot be read ({exc.strerror or exc})") from None
    except yaml.YAMLError as exc:
        raise ConfigError("scenario", source, f"is not valid YAML ({getattr(exc, 'problem', exc)})") from None
    if not isinstance(data, dict):
        raise ConfigError("scenario", source, "must be a YAML mapping")
    unknown = sorted(set(data) - _SCENARIO_KEYS)
    if unknown:
        raise ConfigError(unknown[0], data[unknown[0]], f"unknown key (allowed: {', '.join(sorted(_SCENARIO_KEYS))})",
                          source)
    for key in ("map", "vehicle"):
        if not isinstance(data.get(key), str) or not data[key]:
            raise ConfigError(key, data.get(key), "is required: a name or a file path", source)
    name = str(data.get("name") or path.stem)
    bundled = data["map"] in MAP_NAMES
    if bundled:
        map_spec = data["map"]
    else:
        map_path = (path.parent / data["map"]).resolve()
        if not map_path.is_file():
            raise ConfigError("map", data["map"], f"is neither a bundled map ({', '.join(MAP_NAMES)}) nor a file",
                              source)
        map_spec = str(map_path)
    from planner.vehicle import preset_names

    if data["vehicle"] in preset_names():
        vehicle_spec = data["vehicle"]
    else:
        vehicle_path = (path.parent / data["vehicle"]).resolve()
        if not vehicle_path.is_file():
            raise ConfigError("vehicle", data["vehicle"],
                              f"is neither a preset ({', '.join(preset_names())}) nor a file", source)
        vehicle_spec = str(vehicle_path)
    queries = _queries_from(data.get("queries"), data["map"], bundled, source)

    request = data.get("request") or {}
    if not isinstance(request, dict):
        raise ConfigError("request", request, "must be a mapping of PlanRequest fields", source)
    bad = sorted(set(request) - _REQUEST_KEYS)
    if bad:
        raise ConfigError(f"request.{bad[0]}", request[bad[0]],
                          f"not settable here (allowed: {', '.join(sorted(_REQUEST_KEYS))})", source)

    block = data.get(suite)
    if block is None:
        return None
    if not isinstance(block, dict):
        raise ConfigError(suite, block, "must be a mapping of planners, seeds, time_limit, queries", source)
    bad = sorted(set(block) - _SUITE_KEYS)
    if bad:
        raise ConfigError(f"{suite}.{bad[0]}", block[bad[0]],
                          f"unknown key (allowed: {', '.join(sorted(_SUITE_KEYS))})", source)
    planners = _planners_from(block.get("planners", ["bitstar"]), source, f"{suite}.planners")
    seeds = _seeds_from(block.get("seeds", 3), source, f"{suite}.seeds")
    time_limit = block.get("time_limit", 2.0)
    if isinstance(time_limit, bool) or not isinstance(time_limit, (int, float)) or not (
            time_limit > 0 and math.isfinite(time_limit)):
        raise ConfigError(f"{suite}.time_limit", time_limit, "must be a positive number of seconds", source)
    indices = block.get("queries", list(range(len(queries))))
    if (not isinstance(indices, list) or not indices
            or not all(isinstance(i, int) and not isinstance(i, bool) and 0 <= i < len(queries) for i in indices)):
        raise ConfigError(f"{suite}.queries", indices, f"must list query indices in 0..{len(queries) - 1}", source)
    # check the request fields now, in the parent, rather than once per worker
    from planner.path import Pose
    from planner.pipeline import PlanRequest

    try:
        PlanRequest(start=Pose(0, 0, 0), goal=Pose(1, 0, 0), time_limit=float(time_limit), **request)
    except TypeError as exc:
        raise ConfigError("request", request, str(exc), source) from None
    except ConfigError as exc:
        raise ConfigError(f"request.{exc.field}", exc.value, exc.reason, source) from None
    return Scenario(name=name, description=str(data.get("description", "")), map=map_spec, vehicle=vehicle_spec,
                    queries=tuple(queries[i] for i in indices), query_indices=tuple(indices), planners=planners,
                    seeds=seeds, time_limit=float(time_limit), request=dict(request), source=source)


def scenario_files(folder: str | os.PathLike = SCENARIO_DIR) -> list[Path]:
    """The scenario files of a folder, sorted by name."""
    return sorted(Path(folder).glob("*.yaml"))


# ---------------------------------------------------------------------- tasks
# A task is a plain dict (picklable, and echoed into the results as it was run).


def plan_tasks(scenarios: Iterable[Scenario], baseline: bool = True) -> list[dict]:
    """One task per scenario x query x planner x seed."""
    tasks = []
    for sc in scenarios:
        for qi, q in zip(sc.query_indices, sc.queries):
            for planner in sc.planners:
                for seed in sc.seeds:
                    tasks.append({
                        "kind": "plan", "scenario": sc.name, "map": sc.map, "vehicle": sc.vehicle,
                        "query": qi, "start": list(q.start), "goal": list(q.goal), "planner": planner,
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

        import planner.collision  # noqa: F401
        import planner.planning  # noqa: F401
        from planner.scenarios import MAP_NAMES

        if spec in MAP_NAMES:
            from planner.scenarios import build

            grid = build(spec)
        else:
            from planner.maps import load_any

            grid = load_any(spec)
        grid.distance_field()
        _GRIDS[spec] = grid
    return grid


def _error_text(exc: BaseException) -> str:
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
    from planner.planning import TractorQuery, plan_tractor
    from planner.steering import steering_limit
    from planner.verification import VerifyOptions, verify

    radius = request.radius_margin / steering_limit(vehicle).gamma_max
    query = TractorQuery(start=request.start, goal=request.goal, turning_radius=radius,
                         footprint=vehicle.tractor.body, allow_reverse=request.allow_reverse,
                         planner=request.planner, time_limit=request.time_limit, seed=request.seed,
                         clearance=request.tractor_clearance, max_iterations=request.max_iterations,
                         improve_time=request.improve_time)
    tractor = plan_tractor(grid, query)
    out = {"status": tractor.status.value, "found": tractor.path is not None, "turning_radius": radius,
           "planning_time": tractor.planning_time, "time_to_first_solution": tractor.time_to_first_solution,
           "length": tractor.length, "chain_passed": None, "violations": [], "first_violation": None,
           "verify_time": None}
    if tractor.path is not None:
        options = VerifyOptions(step=request.verify_step, obstacle_clearance=request.obstacle_clearance,
                                unit_clearance=request.unit_clearance)
        t = time.perf_counter()
        report = verify(vehicle, grid, tractor.path, options)
        out["verify_time"] = time.perf_counter() - t
        out["chain_passed"] = bool(report.passed)
        out["violations"] = _violation_kinds(report)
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
    record.update(status=None, ok=False, error=None, baseline=None)
    try:
        from planner.path import Pose
        from planner.pipeline import PlanRequest, plan
        from planner.vehicle import load_vehicle

        grid = _grid(task["map"])
        vehicle = load_vehicle(task["vehicle"])
        request = PlanRequest(start=Pose(*task["start"]), goal=Pose(*task["goal"]), planner=task["planner"],
                              time_limit=float(task["time_limit"]), seed=int(task["seed"]), **task["request"])
        result = plan(grid, vehicle, request)
        stats = result.statistics
        record.update(
            status=result.status.value, ok=bool(result.ok), reason=result.reason,
            time_to_first_solution=stats.time_to_first_solution,
            time_to_first_verified=stats.time_to_first_verified, total_time=stats.total_time,
            attempts=stats.attempts, repairs=max(0, stats.attempts - 1), turning_radius=result.turning_radius,
            violations=[] if result.ok else _violation_kinds(result.report),
        )
        if result.ok:
            record.update(_report_figures(result.report, result.path))
        if task.get("baseline"):
            record["baseline"] = _baseline(grid, vehicle, request)
    except Exception as exc:  # a benchmark keeps going: the error is a result too
        record.update(error=_error_text(exc), traceback=traceback.format_exc(limit=-4))
    return record


def _failure_record(task: dict, error: str) -> dict:
    record = {k: task.get(k) for k in ("kind", "scenario", "query", "planner", "seed", "time_limit",
                                       "axis", "value")}
    record.update(status=None, ok=False, error=error)
    return record


# -------------------------------------------------------------------- scaling

MAP_SIDES = (25.0, 50.0, 100.0, 200.0, 400.0)
TRAILER_COUNTS = (0, 1, 3, 5, 10)
SCALING_RESOLUTION = 0.05
SCALING_TRAILER_MAP_SIDE = 100.0


def tugger_chain(n: int):
    """The tugger-train preset with ``n`` of its carts (the last one hitched on-axle)."""
    from dataclasses import replace

    from planner.vehicle import load_vehicle, with_trailers

    base = load_vehicle("tugger-train")
    cart = base.trailers[0]
    carts = tuple(cart for _ in range(max(n - 1, 0))) + ((replace(cart, hitch_offset=0.0),) if n else ())
    return replace(with_trailers(base, carts), name=f"tugger-{n}-carts")


def synthetic_map(side: float, resolution: float = SCALING_RESOLUTION):
    """A square map with a border wall and a few obstacles, all placed at fractions of its side.

    The lower strip (y < 0.3 side) and the right strip (x > 0.7 side) stay
    free, so the scaling query (:func:`_scaling_query`) always has a way round
    at any size; the obstacles are in the way of the direct line.

    Parameters
    ----------
    side : float
        Side of the square (m).
    resolution : float
        Cell side (m).

    Returns
    -------
    planner.maps.OccupancyGrid
    """
    import numpy as np

    from planner.maps import OCCUPIED, OccupancyGrid

    n = int(round(side / resolution))
    values = np.zeros((n, n), np.int8)
    centres = (np.arange(n) + 0.5) * resolution

    def rect(x0, y0, x1, y1):
        cols = (centres >= x0 * side) & (centres <= x1 * side)
        rows = (centres >= y0 * side) & (centres <= y1 * side)
        values[np.ix_(rows, cols)] = OCCUPIED

    wall = max(1, int(round(0.3 / resolution)))
    values[:wall], values[-wall:], values[:, :wall], values[:, -wall:] = OCCUPIED, OCCUPIED, OCCUPIED, OCCUPIED
    rect(0.15, 0.60, 0.30, 0.65)
    rect(0.55, 0.35, 0.60, 0.80)
    for cx, cy, r in ((0.40, 0.50, 0.05), (0.30, 0.85, 0.03)):
        # drawn within the disc's bounding box only: a 400 m map has 64 M cells
        cols = np.flatnonzero(np.abs(centres - cx * side) <= r * side)
        rows = np.flatnonzero(np.abs(centres - cy * side) <= r * side)
        if rows.size and cols.size:
            inside = ((centres[cols][None, :] - cx * side) ** 2 + (centres[rows][:, None] - cy * side) ** 2
                      <= (r * side) ** 2)
            values[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1][inside] = OCCUPIED
    return OccupancyGrid(values=values, resolution=resolution)


def _scaling_query(side: float, chain_length: float):
    """Start low left heading east (the chain behind it inside the map), goal up right heading north."""
    from planner.path import Pose

    start = Pose(chain_length + 2.0, 0.15 * side, 0.0)
    goal = Pose(0.85 * side, 0.85 * side, 0.5 * math.pi)
    return start, goal


SCALING_PLANNERS = ("rrtconnect", "bitstar")


def scaling_tasks(seeds: Sequence[int] = (0, 1, 2), planners: Sequence[str] = SCALING_PLANNERS,
                  time_limit: float = 10.0) -> list[dict]:
    """Map side and trailer count cases: one task per case, planner and seed."""
    tasks = []
    for planner in planners:
        for side in MAP_SIDES:
            for seed in seeds:
                tasks.append({"kind": "scaling", "axis": "map_side", "value": side, "side": side, "trailers": 4,
                              "query_chain": 4, "seed": seed, "planner": planner, "time_limit": time_limit})
        for n in TRAILER_COUNTS:
            for seed in seeds:
                # one query for every train length: placed for the longest train
                tasks.append({"kind": "scaling", "axis": "trailers", "value": n, "side": SCALING_TRAILER_MAP_SIDE,
                              "trailers": n, "query_chain": max(TRAILER_COUNTS), "seed": seed,
                              "planner": planner, "time_limit": time_limit})
    # the largest maps first, so that they do not end the run alone on one core
    return sorted(tasks, key=lambda t: -t["side"])


def _rss_mib() -> float:
    import resource  # Unix only, as is this measurement

    # ru_maxrss is in KiB on Linux, bytes on macOS
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024.0 * 1024.0) if sys.platform == "darwin" else peak / 1024.0


def run_scaling_task(task: dict) -> dict:
    """One scaling case, meant for a fresh worker process; never raises.

    Times: ``map_time`` (draw the map), ``field_time`` (its distance
    transform), ``plan_time`` (:func:`planner.plan`, which builds its own
    collision world and verifies), ``world_time`` (building the fcl world
    alone) and ``verify_time`` (one whole-chain verification of the result
    with that world). Memory: peak resident set before and after the case
    (MiB) and their difference.
    """
    record = {k: task[k] for k in ("kind", "axis", "value", "side", "trailers", "seed", "planner", "time_limit")}
    record.update(status=None, ok=False, error=None)
    try:
        import scipy.spatial  # noqa: F401  (as in _grid: one-off imports stay out of the figures)

        import planner.planning  # noqa: F401
        from planner.collision import ObstacleWorld
        from planner.pipeline import PlanRequest, plan
        from planner.steering import steering_limit
        from planner.verification import verify

        vehicle = tugger_chain(int(task["trailers"]))
        steering_limit(vehicle)  # cached per vehicle: keep its one-off cost out of the plan time
        rss_before = _rss_mib()
        t = time.perf_counter()
        grid = synthetic_map(float(task["side"]))
        record["map_time"] = time.perf_counter() - t
        t = time.perf_counter()
        grid.distance_field()
        record["field_time"] = time.perf_counter() - t
        start, goal = _scaling_query(float(task["side"]), tugger_chain(int(task["query_chain"])).total_length)
        request = PlanRequest(start=start, goal=goal, planner=task["planner"], time_limit=float(task["time_limit"]),
                              seed=int(task["seed"]))
        t = time.perf_counter()
        result = plan(grid, vehicle, request)
        record["plan_time"] = time.perf_counter() - t
        stats = result.statistics
        record.update(status=result.status.value, ok=bool(result.ok), reason=result.reason,
                      cells=int(grid.rows * grid.cols), time_to_first_solution=stats.time_to_first_solution,
                      time_to_first_verified=stats.time_to_first_verified, attempts=stats.attempts,
                      turning_radius=result.turning_radius, length=None)
        path = result.path if result.ok else next((a.path for a in reversed(result.attempts) if a.path), None)
        if path is not None:
            t = time.perf_counter()
            world = ObstacleWorld(grid)
            record["world_time"] = time.perf_counter() - t
            t = time.perf_counter()
            report = verify(vehicle, grid, path, world=world)
            record["verify_time"] = time.perf_counter() - t
            record["verify_nodes"] = int(len(report.trajectory.s))
            record["length"] = float(path.length)
        rss_after = _rss_mib()
        record.update(rss_before_mib=rss_before, peak_rss_mib=rss_after,
                      rss_growth_mib=max(0.0, rss_after - rss_before))
    except Exception as exc:
        record.update(error=_error_text(exc), traceback=traceback.format_exc(limit=-4))
    return record


# ------------------------------------------------------------------- parallel


class Progress:
    """A plain-text progress bar on a stream (redrawn in place on a terminal, a few lines otherwise)."""

    def __init__(self, total: int, label: str = "", stream=None, width: int = 30):
        self.total, self.label, self.width = total, label, width
        self.stream = stream if stream is not None else sys.stderr
        self.done = self.failed = 0
        self.t0 = time.perf_counter()
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_tenth = -1

    def update(self, failed: bool = False) -> None:
        self.done += 1
        self.failed += bool(failed)
        tenth = int(10 * self.done / max(self.total, 1))
        if self.tty or tenth != self._last_tenth or self.done == self.total:
            self._last_tenth = tenth
            self._draw()

    def _draw(self) -> None:
        frac = self.done / max(self.total, 1)
        filled = int(round(self.width * frac))
        elapsed = time.perf_counter() - self.t0
        left = elapsed / frac - elapsed if frac > 0 else float("nan")
        text = (f"{self.label} [{'#' * filled}{'.' * (self.width - filled)}] {self.done}/{self.total}"
                f" {elapsed:5.0f} s" + (f", ~{left:.0f} s left" if self.done < self.total else "")
                + (f", {self.failed} failed" if self.failed else ""))
        end = "\n" if (not self.tty or self.done == self.total) else ""
        self.stream.write(("\r" if self.tty else "") + text + end)
        self.stream.flush()


def _context():
    # spawn: workers start clean, not as copies of a parent that has OMPL and
    # fcl loaded, and each worker's peak memory is its own
    return multiprocessing.get_context("spawn")


def _run_isolated(worker: Callable[[dict], dict], task: dict) -> dict:
    with ProcessPoolExecutor(max_workers=1, mp_context=_context()) as pool:
        try:
            return pool.submit(worker, task).result()
        except BrokenProcessPool:
            return _failure_record(task, "worker process died (crash, os._exit or out of memory)")
        except Exception as exc:
            return _failure_record(task, _error_text(exc))


def run_tasks(tasks: Sequence[dict], worker: Callable[[dict], dict], jobs: int = 2,
              fresh_process: bool = False, progress: Progress | None = None) -> list[dict]:
    """Run independent tasks in worker processes and keep every result.

    Parameters
    ----------
    tasks : sequence of dict
    worker : callable
        A module-level function (it is pickled by name) taking a task and
        returning its record.
    jobs : int
        Worker processes.
    fresh_process : bool
        A new process for every task (for per-task peak memory).
    progress : Progress, optional

    Returns
    -------
    list of dict
        One record per task, in the order of ``tasks``. A task whose worker
        raised, or whose process died, gets a record with ``error`` set
        instead of being lost.

    Notes
    -----
    One dead process breaks a whole ``ProcessPoolExecutor``, taking the other
    running tasks with it. The tasks left unfinished then run again, each in
    a process of its own, so that only the task that kills its process is
    recorded as failed.
    """
    if jobs < 1:
        raise ConfigError("jobs", jobs, "must be an integer >= 1")
    results: list[dict | None] = [None] * len(tasks)

    def done(i: int, record: dict) -> None:
        results[i] = record
        if progress is not None:
            progress.update(failed=record.get("error") is not None)

    pending = list(range(len(tasks)))
    if pending:
        with ProcessPoolExecutor(max_workers=min(jobs, len(pending)), mp_context=_context(),
                                 max_tasks_per_child=1 if fresh_process else None) as pool:
            futures = {pool.submit(worker, tasks[i]): i for i in pending}
            for fut in as_completed(futures):
                i = futures[fut]
                try:
                    done(i, fut.result())
                except BrokenProcessPool:
                    pass  # run again below, in a process of its own
                except Exception as exc:  # e.g. a record that cannot be pickled back
                    done(i, _failure_record(tasks[i], _error_text(exc)))
        pending = [i for i in pending if results[i] is None]
    if pending:
        with ThreadPoolExecutor(max_workers=jobs) as threads:
            futures = {threads.submit(_run_isolated, worker, tasks[i]): i for i in pending}
            for fut in as_completed(futures):
                done(futures[fut], fut.result())
    return results  # type: ignore[return-value]


# ---------------------------------------------------------------- aggregation


def _percentile(values: Sequence[float], q: float) -> float | None:
    """Linear-interpolation percentile; ``inf`` entries (not reached) sort last and propagate."""
    xs = sorted(values)
    if not xs:
        return None
    pos = (len(xs) - 1) * q / 100.0
    lo, hi = math.floor(pos), math.ceil(pos)
    if lo == hi or pos == lo:
        return xs[lo]
    if math.isinf(xs[lo]) or math.isinf(xs[hi]):
        return math.inf
    return xs[lo] + (xs[hi] - xs[lo]) * (pos - lo)


def _time_stats(values: Sequence[float | None]) -> dict:
    """Median and p95 over all runs, ``None`` (never reached) counting as slower than any time."""
    xs = [math.inf if v is None else float(v) for v in values]
    return {"median": _percentile(xs, 50), "p95": _percentile(xs, 95), "reached": sum(map(math.isfinite, xs)),
            "runs": len(xs)}


def _mean(xs):
    xs = [x for x in xs if x is not None]
    return sum(xs) / len(xs) if xs else None


def _best_lengths(runs: Sequence[dict]) -> dict:
    best: dict = {}
    for r in runs:
        if r.get("ok") and r.get("length") is not None:
            key = (r["scenario"], r["query"])
            best[key] = min(best.get(key, math.inf), r["length"])
    return best


def summarise(runs: Sequence[dict], scenarios: Sequence[Scenario]) -> tuple[list[dict], list[dict]]:
    """Per scenario x planner rows, and the baseline per scenario.

    Returns
    -------
    rows : list of dict
        One per scenario and planner, in scenario-file order.
    baseline : list of dict
        One per scenario (pooled over planners and seeds), each with a
        ``by_planner`` breakdown.
    """
    best = _best_lengths(runs)
    rows, base_rows = [], []
    for sc in scenarios:
        mine = [r for r in runs if r.get("kind") == "plan" and r.get("scenario") == sc.name]
        for planner in sc.planners:
            rs = [r for r in mine if r.get("planner") == planner]
            ran = [r for r in rs if r.get("error") is None]
            ok = [r for r in ran if r.get("ok")]
            ratios = [r["length"] / best[(r["scenario"], r["query"])] for r in ok
                      if best.get((r["scenario"], r["query"]), 0) > 0]
            units = max((len(r["min_clearance_per_unit"]) for r in ok), default=0)
            clear = [min(r["min_clearance_per_unit"][u] for r in ok) for u in range(units)]
            peaks = [r["peak_theta_ratio"] for r in ok if r.get("peak_theta_ratio") is not None]
            offs = [r["max_off_tracking"] for r in ok if r.get("max_off_tracking") is not None]
            rows.append({
                "scenario": sc.name, "planner": planner, "time_limit": sc.time_limit,
                "runs": len(rs), "errors": len(rs) - len(ran), "successes": len(ok),
                "success_rate": len(ok) / len(rs) if rs else None,
                "statuses": dict(Counter(r["status"] for r in ran)),
                "failed_checks": dict(Counter(k for r in ran for k in r.get("violations", []))),
                # error runs are left out of the times: they say nothing about the planner
                "time_to_first_solution": _time_stats([r.get("time_to_first_solution") for r in ran]),
                "time_to_first_verified": _time_stats([r.get("time_to_first_verified") for r in ran]),
                "total_time_median": _percentile([r["total_time"] for r in ran], 50),
                "length_ratio": {"median": _percentile(ratios, 50), "max": max(ratios, default=None)},
                "repairs": {"mean": _mean([r.get("repairs") for r in ran if r.get("attempts")]),
                            "max": max((r["repairs"] for r in ran if r.get("attempts")), default=None)},
                "peak_theta_ratio": {"median": _percentile(peaks, 50), "max": max(peaks, default=None)},
                "min_clearance_per_unit": clear,
                "min_clearance": min(clear, default=None),
                "max_off_tracking": max(offs, default=None),
                "cusps": {"mean": _mean([r["cusps"] for r in ok]), "max": max((r["cusps"] for r in ok), default=None)},
            })

        def pool(rs):
            bs = [r["baseline"] for r in rs if r.get("error") is None and r.get("baseline")]
            found = [b for b in bs if b["found"]]
            failed = [b for b in found if not b["chain_passed"]]
            kinds = Counter(k for b in failed for k in b["violations"])
            return {"runs": len(bs), "found": len(found), "chain_failed": len(failed),
                    "chain_fail_rate": len(failed) / len(found) if found else None,
                    "violations": dict(kinds), "verify_time_median": _percentile(
                        [b["verify_time"] for b in found], 50),
                    "example": next((b["first_violation"] for b in failed), None)}

        entry = {"scenario": sc.name, **pool(mine)}
        entry["by_planner"] = {p: pool([r for r in mine if r.get("planner") == p]) for p in sc.planners}
        base_rows.append(entry)
    return rows, base_rows


def summarise_scaling(runs: Sequence[dict]) -> list[dict]:
    """Medians over seeds per scaling case and planner."""
    out = []
    planners = list(dict.fromkeys(r.get("planner") for r in runs))
    for planner in planners:
        for axis in ("map_side", "trailers"):
            mine = [r for r in runs if r.get("axis") == axis and r.get("planner") == planner]
            for value in sorted({r["value"] for r in mine}):
                rs = [r for r in mine if r["value"] == value]
                ran = [r for r in rs if r.get("error") is None]

                def med(key):
                    return _percentile([r[key] for r in ran if r.get(key) is not None], 50)

                out.append({
                    "planner": planner, "axis": axis, "value": value, "side": rs[0].get("side"),
                    "trailers": rs[0].get("trailers"), "runs": len(rs), "errors": len(rs) - len(ran),
                    "successes": sum(1 for r in ran if r.get("ok")),
                    "statuses": dict(Counter(r["status"] for r in ran)),
                    "cells": med("cells"), "map_time": med("map_time"), "field_time": med("field_time"),
                    "plan_time": med("plan_time"), "time_to_first_solution": med("time_to_first_solution"),
                    "world_time": med("world_time"), "verify_time": med("verify_time"),
                    "verify_nodes": med("verify_nodes"), "length": med("length"),
                    "turning_radius": med("turning_radius"), "peak_rss_mib": med("peak_rss_mib"),
                    "rss_growth_mib": med("rss_growth_mib"),
                })
    return out


# --------------------------------------------------------------------- tables


def _f(x, digits: int = 2, budget: float | None = None) -> str:
    if x is None:
        return "-"
    if math.isinf(x):
        return f">{budget:g}" if budget is not None else "inf"
    return f"{x:.{digits}f}"


def format_table(rows: Sequence[dict], baseline: Sequence[dict]) -> str:
    """The plain-text tables printed at the end of a run."""
    w = max([len("scenario")] + [len(r["scenario"]) for r in rows] + [len(b["scenario"]) for b in baseline])
    head = (f"{'scenario':<{w}} {'planner':<15} {'verified':>9} {'t_first med/p95 s':>18} "
            f"{'t_verif med/p95 s':>18} {'len/best':>8} {'repairs':>7} {'|th|/lim':>8} {'clear m':>7} "
            f"{'offtr m':>7} {'cusps':>5} {'err':>3}")
    lines = [head, "-" * len(head)]
    for r in rows:
        T = r["time_limit"]
        tf, tv = r["time_to_first_solution"], r["time_to_first_verified"]
        lines.append(
            f"{r['scenario']:<{w}} {r['planner']:<15} {r['successes']:>4}/{r['runs']:<4}"
            f" {_f(tf['median'], 2, T):>8}/{_f(tf['p95'], 2, T):<9}"
            f" {_f(tv['median'], 2, T):>8}/{_f(tv['p95'], 2, T):<9}"
            f" {_f(r['length_ratio']['median'], 3):>8} {_f(r['repairs']['mean'], 1):>7}"
            f" {_f(r['peak_theta_ratio']['max'], 2):>8} {_f(r['min_clearance'], 2):>7}"
            f" {_f(r['max_off_tracking'], 2):>7} {_f(r['cusps']['max'], 0):>5} {r['errors']:>3}")
    lines.append("times: median/95th percentile over all runs ('>T': that share of runs did not get there within "
                 "the budget T s);")
    lines.append("len/best: median path length over the shortest verified one for the query; repairs: mean attempts "
                 "after the first;")
    lines.append("|th|/lim: worst peak joint angle over its limit; clear: smallest obstacle clearance of any unit; "
                 "offtr: largest off-tracking; cusps: max (verified paths only).")
    lines.append("")
    head = (f"{'baseline (tractor only)':<{w}} {'runs':>5} {'path found':>10} {'chain fails':>12}  "
            f"{'failed checks (runs)':<40}")
    lines += [head, "-" * len(head)]
    for b in baseline:
        rate = f"{b['chain_failed']} ({100 * b['chain_fail_rate']:.0f} %)" if b["chain_fail_rate"] is not None else "-"
        kinds = ", ".join(f"{k} {n}" for k, n in sorted(b["violations"].items(), key=lambda kv: -kv[1])) or "-"
        lines.append(f"{b['scenario']:<{w}} {b['runs']:>5} {b['found']:>10} {rate:>12}  {kinds}")
    lines.append("baseline: plan_tractor with the same radius, footprint, clearance, planner, seed and budget, "
                 "no chain check; chain fails: its path fails verify().")
    return "\n".join(lines)


def format_scaling(rows: Sequence[dict]) -> str:
    """The scaling table: one line per case and planner."""
    head = (f"{'planner':<11} {'case':<11} {'cells':>11} {'ok':>5} {'field s':>7} {'plan s':>7} {'t_first s':>9} "
            f"{'world s':>7} {'verify s':>8} {'nodes':>6} {'path m':>6} {'radius m':>8} {'peak RSS MiB':>12} "
            f"{'growth MiB':>10}")
    lines = [head, "-" * len(head)]
    for r in rows:
        case = f"{r['value']:g} m" if r["axis"] == "map_side" else f"{r['value']} carts"
        cells = f"{r['cells']:,.0f}" if r["cells"] is not None else "-"
        lines.append(f"{r['planner']:<11} {case:<11} {cells:>11} {r['successes']:>2}/{r['runs']:<2}"
                     f" {_f(r['field_time']):>7} {_f(r['plan_time']):>7} {_f(r['time_to_first_solution'], 3):>9}"
                     f" {_f(r['world_time']):>7} {_f(r['verify_time'], 3):>8} {_f(r['verify_nodes'], 0):>6}"
                     f" {_f(r['length'], 1):>6} {_f(r['turning_radius'], 2):>8} {_f(r['peak_rss_mib'], 0):>12}"
                     f" {_f(r['rss_growth_mib'], 0):>10}")
    lines.append("medians over seeds. m cases: tugger train with 4 carts on a square map of that side; carts cases: "
                 f"{SCALING_TRAILER_MAP_SIDE:g} m map; 5 cm cells.")
    lines.append("field: distance transform; plan: plan() (its own collision world and verification included); "
                 "world, verify: one")
    lines.append("verification of the result (or last candidate) with a prebuilt fcl world; growth: peak RSS of the "
                 "case minus the worker's before it.")
    return "\n".join(lines)


# ------------------------------------------------------------------ the suite


def source_revision() -> str | None:
    """The git commit of the source tree the suite runs from, with ``+dirty`` for uncommitted changes.

    The package version alone does not say which code was measured while the
    tree is being worked on; ``None`` outside a git checkout.
    """
    import subprocess

    tree = Path(__file__).resolve().parent.parent
    try:
        commit = subprocess.run(["git", "-C", str(tree), "rev-parse", "--short=12", "HEAD"], capture_output=True,
                                text=True, timeout=10, check=True).stdout.strip()
        status = subprocess.run(["git", "-C", str(tree), "status", "--porcelain", "--untracked-files=all", "--",
                                 "planner", "benchmarks"], capture_output=True, text=True, timeout=10,
                                check=True).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return commit + ("+dirty" if status.strip() else "")


def machine() -> dict:
    """Where the figures were measured."""
    info = {"platform": platform.platform(), "machine": platform.machine(), "processor": platform.processor(),
            "python": platform.python_version(), "cpu_count": os.cpu_count()}
    try:
        # other work on the machine slows every figure down: say how busy it was
        info["load_average_at_start"] = list(os.getloadavg())
    except (AttributeError, OSError):
        pass
    try:
        info["cpu_affinity"] = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        pass
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            info["cpu_model"] = next((line.split(":", 1)[1].strip() for line in fh if line.startswith("model name")),
                                     None)
    except OSError:
        pass
    return info


def run_suite(scenario_paths: Sequence[str | os.PathLike] | None = None, *, suite: str = "quick",
              jobs: int = 2, scaling: bool | None = None, baseline: bool = True,
              progress: bool = True, plan_worker: Callable[[dict], dict] = run_plan_task,
              scaling_seeds: Sequence[int] = (0, 1, 2), config: dict | None = None) -> dict:
    """Run the benchmark suite and return everything it measured.

    Workers are started with ``spawn``, so a script calling this must do so
    under ``if __name__ == "__main__":``.

    Parameters
    ----------
    scenario_paths : sequence of path-like, optional
        Scenario files; default every file in :data:`SCENARIO_DIR` that has a
        block for ``suite``. A file named here must have one.
    suite : {"quick", "full"}
    jobs : int
        Worker processes.
    scaling : bool, optional
        Run the scaling cases; default only for the full suite.
    baseline : bool
        Run the tractor-only baseline after each plan.
    progress : bool
        Draw a progress bar on stderr.
    plan_worker : callable
        The function a worker runs per plan task (replaceable for tests).
    scaling_seeds : sequence of int
    config : dict, optional
        Echoed into the document (the command line passes its arguments);
        default these parameters.

    Returns
    -------
    dict
        The JSON document (see the module docstring).
    """
    from planner.outputs import provenance

    t0 = time.perf_counter()
    info = machine()
    explicit = scenario_paths is not None
    paths = [Path(p) for p in scenario_paths] if explicit else scenario_files()
    scenarios = []
    for p in paths:
        sc = load_scenario(p, suite)
        if sc is None:
            if explicit:
                raise ConfigError(suite, None, f"the scenario has no '{suite}' block", str(p))
            continue
        scenarios.append(sc)
    names = [sc.name for sc in scenarios]
    dup = next((n for n in names if names.count(n) > 1), None)
    if dup is not None:
        raise ConfigError("name", dup, "two scenario files share this name")
    scaling = (suite == "full") if scaling is None else scaling
    if config is None:
        config = {"suite": suite, "jobs": jobs, "scenario": [str(p) for p in paths], "scaling": scaling,
                  "baseline": baseline, "scaling_seeds": list(scaling_seeds)}
    prov = provenance(**config)

    tasks = plan_tasks(scenarios, baseline=baseline)
    bar = Progress(len(tasks), "plans") if progress and tasks else None
    runs = run_tasks(tasks, plan_worker, jobs=jobs, progress=bar)
    rows, base_rows = summarise(runs, scenarios)
    doc: dict[str, Any] = {
        "schema": SCHEMA,
        "suite": suite,
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "versions": dict(prov["versions"], source=source_revision()),
        "machine": info,
        "config": prov["config"],
        "scenarios": [sc.to_dict() for sc in scenarios],
        "rows": rows,
        "baseline": base_rows,
        "runs": runs,
    }
    scaling_runs: list[dict] = []
    if scaling:
        stasks = scaling_tasks(scaling_seeds)
        sbar = Progress(len(stasks), "scaling") if progress else None
        scaling_runs = run_tasks(stasks, run_scaling_task, jobs=jobs, fresh_process=True, progress=sbar)
        doc["scaling"] = {"rows": summarise_scaling(scaling_runs), "runs": scaling_runs,
                          "seeds": list(scaling_seeds), "resolution": SCALING_RESOLUTION}
    else:
        doc["scaling"] = None
    doc["failures"] = [r for r in runs + scaling_runs if r.get("error") is not None]
    doc["wall_time"] = time.perf_counter() - t0
    return doc


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``python -m benchmarks`` (shared with ``trailer-planner bench``)."""
    from planner.bench_cli import add_arguments as shared

    shared(parser)


def run_from_args(args: argparse.Namespace) -> int:
    """Run the suite as the command line asked, print the tables, write the JSON.

    Returns
    -------
    int
        0 when every run completed (whatever the planners achieved), 1 when
        some worker failed.
    """
    from planner.outputs import write_json

    if args.jobs < 1:
        raise ConfigError("--jobs", args.jobs, "must be an integer >= 1")
    suite = "full" if args.full else "quick"
    config = {"suite": suite, "jobs": args.jobs, "scenario": args.scenario, "out": args.out,
              "scaling": args.scaling or suite == "full", "baseline": not args.no_baseline}
    doc = run_suite(args.scenario, suite=suite, jobs=args.jobs, scaling=config["scaling"],
                    baseline=config["baseline"], progress=not args.no_progress, config=config)
    m = doc["machine"]
    print(f"{suite} suite on {m['platform']}, {m.get('cpu_model') or m['processor']}, {m['cpu_count']} cpu(s), "
          f"{args.jobs} job(s), python {m['python']}, ompl {doc['versions'].get('ompl')}; "
          f"{doc['wall_time']:.0f} s wall" + (f"; load average {m['load_average_at_start'][0]:.2f} at the start"
                                              if "load_average_at_start" in m else ""))
    print(format_table(doc["rows"], doc["baseline"]))
    if doc["scaling"]:
        print()
        print(format_scaling(doc["scaling"]["rows"]))
    for r in doc["failures"]:
        where = (f"{r.get('scenario')} query {r.get('query')} {r.get('planner')} seed {r.get('seed')}"
                 if r.get("kind") == "plan"
                 else f"scaling {r.get('axis')}={r.get('value')} {r.get('planner')} seed {r.get('seed')}")
        print(f"FAILED {where}: {r['error']}", file=sys.stderr)
    if args.out:
        write_json(args.out, doc)
        print(f"wrote {args.out}")
    return 1 if doc["failures"] else 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m benchmarks``: bad input prints one line on stderr and exits with 2."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return run_from_args(args)
    except TrailerPlannerError as exc:
        print(f"{parser.prog}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{parser.prog}: interrupted", file=sys.stderr)
        return 130
