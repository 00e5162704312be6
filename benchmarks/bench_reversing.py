"""Docking chains of two and more trailers by reversing (issue 22): success, time, expansions (prints a table).

    python -m benchmarks.bench_reversing [--seeds 5] [--time-limit 20] [--jobs 1] [--only SUBSTRING]
                                         [--json FILE]

Every query of the benchmark world (``maps/reversing/*.yaml``, written by
:mod:`benchmarks.reversing_world`: the 2-trailer truck into 4 doors, the AGV
with 2 carts into 4 slots, the 2-trailer research robot into 3 slots, the
DE-AGT chain into 3 bays) is planned once per seed through
:func:`planner.plan` with the file's request (``allow_reverse``, its
clearance), ``goal_unit: last``, the query's start joints and the time limit.
A run counts as docked when the plan succeeds *and* its path passes the
whole-chain check again at 1 cm from the recorded start joints (finer where
the 1 cm replay of a long reverse has not converged: :func:`recheck`), its
goal unit ending within the request's goal tolerances on that replay. Per
query the table gives docked runs of all, the median time of all runs (s,
the plan's own ``total_time``), the median CPU time of a plan (s,
``time.process_time`` of its process: what a loaded machine inflates least)
and the median of stage 2's expansions, then the totals, the CPU seconds of
all runs and the machine's load average. Wall-clock figures: run it on a
quiet machine, and say the load with the figures.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import yaml

from planner import PlanRequest, Pose, load_any, load_vehicle, plan
from planner.bench.scenario import Scenario, load_scenario
from planner.check.verification import VerifyOptions, verify

WORLD_DIR = Path(__file__).resolve().parent.parent / "maps" / "reversing"
VERIFY_STEP = 0.01
FINEST_STEP = 0.0025  # m: the re-check's finest replay
CONVERGED = 0.005  # m: two replays this close at every node have converged


def scenario_paths(folder: Path = WORLD_DIR) -> list[Path]:
    """The query files of the benchmark world (its YAML files that are not maps), sorted."""
    out = []
    for path in sorted(folder.glob("*.yaml")):
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
        if isinstance(doc, dict) and "queries" in doc:
            out.append(path)
    return out


def load_world(folder: Path = WORLD_DIR) -> list[Scenario]:
    """Every query file, read with the suite's scenario reader (its ``full`` block)."""
    scenarios = []
    for path in scenario_paths(folder):
        scenario = load_scenario(path, "full")
        if scenario is not None:
            scenarios.append(scenario)
    return scenarios


def request_for(scenario: Scenario, query, seed: int, time_limit: float, **extra) -> PlanRequest:
    """The plan request of one run: the file's request, the query's goal unit and start joints, the seed."""
    fields = dict(scenario.request)
    fields.update(extra)
    return PlanRequest.from_flat(start=Pose(*query.start), goal=Pose(*query.goal), seed=seed, time_limit=time_limit,
                       goal_unit=query.goal_unit,
                       initial_joint_angles=None if query.start_joints is None else tuple(query.start_joints),
                       **fields)


_GRIDS: dict[str, object] = {}


def run_one(job: tuple) -> dict:
    """One plan and the re-check of its path; a JSON-ready record."""
    scenario, index, seed, time_limit = job
    query = scenario.queries[index]
    grid = _GRIDS.get(scenario.map)
    if grid is None:
        grid = _GRIDS[scenario.map] = load_any(scenario.map)
    vehicle = load_vehicle(scenario.vehicle)
    request = request_for(scenario, query, seed, time_limit)
    cpu = time.process_time()
    result = plan(grid, vehicle, request)
    cpu = time.process_time() - cpu
    rechecked = False
    goal_miss = None
    recheck_step = None
    if result.ok and result.path is not None:
        report, recheck_step = recheck(vehicle, grid, result.path, request)
        goal_miss = goal_error(report.trajectory, request.goal_unit_index(vehicle), request.goal)
        tol = request.goal_tolerance
        rechecked = report.passed and goal_miss[0] <= tol.position and goal_miss[1] <= tol.heading
    stats = result.statistics
    return {"scenario": scenario.name, "query": index, "label": query.label, "seed": seed,
            "status": result.status.value, "docked": bool(result.ok and rechecked), "planned": bool(result.ok),
            "time": stats.total_time, "cpu": cpu, "expansions": stats.expansions, "stage": stats.stage,
            "reason": result.reason,
            "recheck_step": recheck_step, "goal_miss_m": None if goal_miss is None else goal_miss[0],
            "goal_miss_deg": None if goal_miss is None else math.degrees(goal_miss[1])}


def recheck(vehicle, grid, path, request, step: float = VERIFY_STEP):
    """The whole-chain check of ``path`` at ``step`` (1 cm), or finer where that replay has not converged.

    A long reverse behind short tongues amplifies the replay's own
    integration error (about ``exp(s / L_f)``): at 1 cm it can put the last
    trailer a decimetre from where finer replays agree it ends. The step is
    halved (to at most :data:`FINEST_STEP`) until two replays agree within
    :data:`CONVERGED` m at every node, as :func:`planner.check.verification.verify`
    does from its default step; the finer replay is the one checked.
    Returns the report and its step (m).
    """
    def at(h):
        return verify(vehicle, grid, path, VerifyOptions(step=h, obstacle_clearance=request.verify.obstacle_clearance,
                                                         initial_joint_angles=request.verify.initial_joint_angles))

    report = at(step)
    while step / 2.0 >= FINEST_STEP:
        finer = at(step / 2.0)
        a, b = report.trajectory, finer.trajectory
        moved = max(float(np.max(np.abs(np.interp(a.s, b.s, b.poses[:, u, c]) - a.poses[:, u, c])))
                    for u in range(a.poses.shape[1]) for c in (0, 1))
        report, step = finer, step / 2.0
        if moved <= CONVERGED:
            break
    return report, step


def goal_error(trajectory, unit: int, goal: Pose) -> tuple[float, float]:
    """How far the goal unit's axle ends from its goal on a replay: distance (m) and |heading error| (rad)."""
    x, y, yaw = (float(v) for v in trajectory.poses[-1, unit])
    return math.hypot(x - goal.x, y - goal.y), abs((yaw - goal.yaw + math.pi) % (2.0 * math.pi) - math.pi)


def _median(values):
    return statistics.median(values) if values else math.nan


def table(records: list[dict]) -> str:
    """The per-query table and the totals."""
    rows = {}
    for r in records:
        rows.setdefault((r["scenario"], r["query"], r["label"]), []).append(r)
    lines = [f"{'query':<58} {'docked':>7} {'time median s':>14} {'cpu median s':>13} {'expansions median':>18}"
             "  statuses"]
    for (name, index, label), runs in rows.items():
        docked = sum(r["docked"] for r in runs)
        statuses = ", ".join(sorted({r["status"] for r in runs}))
        lines.append(f"{(name + ' q' + str(index) + ': ' + label)[:58]:<58} {docked:>3}/{len(runs):<3} "
                     f"{_median([r['time'] for r in runs]):>14.2f} {_median([r['cpu'] for r in runs]):>13.2f} "
                     f"{_median([r['expansions'] for r in runs]):>18.0f}  {statuses}")
    docked = sum(r["docked"] for r in records)
    lines.append(f"{'all':<58} {docked:>3}/{len(records):<3} {_median([r['time'] for r in records]):>14.2f} "
                 f"{_median([r['cpu'] for r in records]):>13.2f} {_median([r['expansions'] for r in records]):>18.0f}")
    cpu = [r["cpu"] for r in records]
    lines.append(f"CPU seconds: {sum(cpu):.1f} in all, {max(cpu):.2f} the longest run")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_reversing", description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5, help="seeds per query (0, 1, ...)")
    parser.add_argument("--time-limit", type=float, default=20.0, metavar="S", help="time limit of each plan")
    parser.add_argument("--jobs", type=int, default=1, help="plans run at once (processes)")
    parser.add_argument("--only", metavar="SUBSTRING", help="only the query files whose name contains this")
    parser.add_argument("--json", metavar="FILE", help="also write every run's record as JSON")
    args = parser.parse_args(argv)
    scenarios = [s for s in load_world() if args.only is None or args.only in s.name]
    jobs = [(s, k, seed, args.time_limit) for s in scenarios for k in range(len(s.queries))
            for seed in range(args.seeds)]
    load_before = os.getloadavg()
    if args.jobs > 1:
        with ProcessPoolExecutor(args.jobs) as pool:
            records = list(pool.map(run_one, jobs))
    else:
        records = [run_one(job) for job in jobs]
    load_after = os.getloadavg()
    print(table(records))
    print(f"{len(records)} runs, {args.seeds} seed(s) per query, time limit {args.time_limit:g} s, "
          f"{args.jobs} job(s); load average (1 min) {load_before[0]:.2f} before, {load_after[0]:.2f} after; "
          f"{os.cpu_count()} cores")
    if args.json:
        Path(args.json).write_text(json.dumps(records, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
