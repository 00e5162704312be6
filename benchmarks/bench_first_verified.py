"""Issue 23's first table: the time to the first verified plan, and the whole chain against the tractor alone.

    python -m benchmarks.bench_first_verified [--seeds 10] [--only SUBSTRING] [--profile FILE]

The queries: every query the quick suite runs on the bundled synthetic maps
(the scenarios of ``planner/bench/scenarios`` with a ``quick`` block, less
``real-*``, which are public maps, and ``docking-*``, which issue 23 measures
on their own), each with the scenario's request and time limit, the API's
default planner, seeds 0 .. ``--seeds`` - 1. Every run is one call of
:func:`planner.plan`, timed around the call (wall and this process's CPU
time, beside each other because the machine may be shared).

Two tables:

- per query: the verified share, the plan's ``time_to_first_verified`` and
  the call's wall and CPU time (medians), and which stage delivered;
- the whole chain against the tractor alone: per query, the plan's CPU time
  over that of :func:`planner.sampling.tractor.plan_tractor` planning the
  same tractor at the same radius (``radius_margin / gamma_0m``), clearance,
  planner, seed and improve time with no chain in it (the benchmark suite's
  baseline), medians over the seeds; and the lengths likewise.

Then the summary rows of issue 23's first table: p50 / p95 of the time to the
first verified plan over all queries x seeds (the plan's own figure, the
call's wall time, the call's CPU time) and the range of the per-query ratios.

One-off costs are paid before any timed run, as the suite's workers pay them:
each map's distance field and collision world, the vehicle's steering limit
(one untimed plan per scenario). ``--profile FILE`` writes a cProfile of the
timed plans (not the baselines) in CPU time, for ``python -m pstats``.
``--time-limit`` gives every plan another budget: the budget is wall time,
so on a loaded machine the scenario's buys a fraction of the CPU it buys on
an idle one, and plans run out of it that would not.
"""

from __future__ import annotations

import argparse
import cProfile
import math
import os
import platform
import statistics
import time

import numpy as np

from planner import PlanRequest, Pose, load_vehicle, plan
from planner.bench.scenario import load_scenario, scenario_files
from planner.bench.tasks import _grid
from planner.chain.steering import steering_limit
from planner.sampling.tractor import TractorQuery, plan_tractor

# public maps and the docking queries are issue 23's other rows
EXCLUDED_PREFIXES = ("real-", "docking-")


def synthetic_scenarios(only: str = ""):
    """The quick suite's scenarios on the bundled synthetic maps (optionally those whose name holds ``only``)."""
    out = []
    for path in scenario_files():
        sc = load_scenario(path, "quick")
        if sc is None or sc.name.startswith(EXCLUDED_PREFIXES) or only not in sc.name:
            continue
        out.append(sc)
    return out


def request_of(sc, q, seed: int, time_limit: float | None = None) -> PlanRequest:
    """The API request of one query: the scenario's request fields, its time limit, the default planner."""
    extra = {} if q.start_joints is None else {"initial_joint_angles": tuple(q.start_joints)}
    return PlanRequest.from_flat(start=Pose(*q.start), goal=Pose(*q.goal), goal_unit=q.goal_unit,
                                 time_limit=time_limit or sc.time_limit, seed=seed, **sc.request, **extra)


def tractor_only(grid, vehicle, request: PlanRequest) -> tuple[float, float, float | None]:
    """The tractor alone on the same request (wall s, CPU s, length m or None): the suite's baseline planner."""
    radius = request.planning_radius(steering_limit(vehicle))
    query = TractorQuery(start=request.start, goal=request.goal, turning_radius=radius,
                         footprint=vehicle.tractor.body, allow_reverse=request.allow_reverse,
                         planner=request.sampling.planner, time_limit=request.time_limit, seed=request.seed,
                         clearance=request.sampling.tractor_clearance, max_iterations=request.sampling.max_iterations,
                         improve_time=request.sampling.improve_time)
    w, c = time.perf_counter(), time.process_time()
    found = plan_tractor(grid, query)
    return time.perf_counter() - w, time.process_time() - c, found.length


def pct(values, q: float) -> float:
    return float(np.percentile(np.asarray(values, float), q)) if values else math.nan


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--only", default="", help="scenarios whose name holds this")
    ap.add_argument("--profile", default=None, help="write a cProfile (CPU time) of the timed plans here")
    ap.add_argument("--time-limit", type=float, default=None,
                    help="each plan's budget (s) instead of the scenario's: on a loaded machine the wall-clock "
                         "budget buys less CPU, and a larger one keeps the plans those of an idle machine")
    args = ap.parse_args(argv)

    scenarios = synthetic_scenarios(args.only)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    print(f"first verified plan: {len(scenarios)} scenarios, "
          f"{sum(len(sc.queries) for sc in scenarios)} queries x {args.seeds} seeds, time limit "
          f"{args.time_limit or 'of the scenario'}; python "
          f"{platform.python_version()}, {os.cpu_count()} cpu(s), load average {load:.2f} at the start")
    # CPU time: the machine may be shared, and wall time would charge other processes to whatever ran
    profiler = cProfile.Profile(time.process_time) if args.profile else None
    rows, firsts, walls, cpus, ratios, length_ratios = [], [], [], [], [], []
    for sc in scenarios:
        grid = _grid(sc.map)
        vehicle = load_vehicle(sc.vehicle)
        # untimed: the steering limit, the collision world, the caches
        plan(grid, vehicle, request_of(sc, sc.queries[0], 10_000, args.time_limit))
        for qi, q in zip(sc.query_indices, sc.queries):
            ok, first, wall, cpu, stages, lengths, t_wall, t_cpu, t_lengths = 0, [], [], [], [], [], [], [], []
            for seed in range(args.seeds):
                request = request_of(sc, q, seed, args.time_limit)
                if profiler is not None:
                    profiler.enable()
                w, c = time.perf_counter(), time.process_time()
                result = plan(grid, vehicle, request)
                w, c = time.perf_counter() - w, time.process_time() - c
                if profiler is not None:
                    profiler.disable()
                if result.ok:
                    ok += 1
                    first.append(result.statistics.time_to_first_verified)
                    wall.append(w)
                    cpu.append(c)
                    stages.append((result.statistics.stage or "?")[0])
                    lengths.append(result.path.length)
                tw, tc, tl = tractor_only(grid, vehicle, request)
                t_wall.append(tw)
                t_cpu.append(tc)
                if tl is not None:
                    t_lengths.append(tl)
            firsts += first
            walls += wall
            cpus += cpu
            ratio = statistics.median(cpu) / statistics.median(t_cpu) if cpu and t_cpu else math.nan
            length_ratio = statistics.median(lengths) / statistics.median(t_lengths) if lengths and t_lengths \
                else math.nan
            ratios.append(ratio)
            length_ratios.append(length_ratio)
            rows.append((f"{sc.name} q{qi}", ok, args.seeds, first, wall, cpu, stages, t_wall, t_cpu, ratio,
                         length_ratio))
    if profiler is not None:
        profiler.dump_stats(args.profile)

    print(f"{'query':<30} {'verified':>8} {'t_verif p50/p95 s':>18} {'wall p50 s':>10} {'cpu p50 s':>9} "
          f"{'stage':>6} {'tractor cpu s':>13} {'cpu ratio':>9} {'len ratio':>9}")
    for name, ok, n, first, wall, cpu, stages, _t_wall, t_cpu, ratio, length_ratio in rows:
        stage = " ".join(f"{s}{stages.count(s)}" for s in sorted(set(stages)))
        print(f"{name:<30} {ok:>4}/{n:<3} {pct(first, 50):>8.3f}/{pct(first, 95):<9.3f} {pct(wall, 50):>10.3f} "
              f"{pct(cpu, 50):>9.3f} {stage:>6} {pct(t_cpu, 50):>13.3f} {ratio:>9.2f} {length_ratio:>9.2f}")
    n_ok, n_all = sum(r[1] for r in rows), sum(r[2] for r in rows)
    print(f"\nverified {n_ok}/{n_all}")
    print(f"time to the first verified plan, p50 / p95 (s): plan's figure {pct(firsts, 50):.3f} / "
          f"{pct(firsts, 95):.3f}; call wall {pct(walls, 50):.3f} / {pct(walls, 95):.3f}; "
          f"call CPU {pct(cpus, 50):.3f} / {pct(cpus, 95):.3f}  (target <= 0.050 / <= 0.200)")
    finite = [r for r in ratios if math.isfinite(r)]
    finite_len = [r for r in length_ratios if math.isfinite(r)]
    if finite:
        print(f"whole chain / tractor alone, CPU time (median per query): {min(finite):.2f}-{max(finite):.2f}x, "
              f"median {statistics.median(finite):.2f}x  (target <= 1.1x)")
    if finite_len:
        print(f"whole chain / tractor alone, path length (median per query): {min(finite_len):.2f}-"
              f"{max(finite_len):.2f}x, median {statistics.median(finite_len):.2f}x")


if __name__ == "__main__":
    main()
