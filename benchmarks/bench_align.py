"""Issue 24 item 7: every bundled query planned with ``align`` (every joint straight at the goal).

    python -m benchmarks.bench_align [--seeds 3] [--only MAP] [--time-limit 10] [--profile FILE]

The queries: every query of :data:`planner.io.scenarios.QUERIES`, each map
with the vehicle the bundled scenario on that map uses
(``planner/bench/scenarios/*.yaml``), as :data:`VEHICLES` states:

============  ==================  ==========================================
map           vehicle             scenario
============  ==================  ==========================================
warehouse     tugger-train        warehouse-tugger
yard          semitrailer         yard-semitrailer
farm          farm-tractor        farm-tractor
sbend         auriga-alpha-like   sbend-auriga
open_field    drawbar-truck       open-field-drawbar
parking       agv-cart            docking-parking-agv
============  ==================  ==========================================

Every run is one call of :func:`planner.plan` with ``align=True``, the
default goal tolerance (2 deg for every joint), the API's defaults otherwise
(forward only, the default clearances: the lane queries of ``parking`` are
not the docking scenario's reversing ones), seeds 0 .. ``--seeds`` - 1 and
``--time-limit`` (default 10 s, the issue's target). Each call is timed in
wall and in this process's CPU time (the machine may be shared: a wall-clock
budget then buys less CPU, and ``--time-limit`` larger than 10 keeps the
plans those of an idle machine, judged by the CPU column; ``--cpu-clock``
runs the budget itself on CPU time).

Per query: verified k/n (``success`` within 10 s of wall, and of CPU), the
wall and CPU time (median / max over the seeds), which stage delivered
(``t`` stage 1, ``c`` the chain search), stage 2's expansions (median /
max) and the statuses. The ``all`` line gives the shares verified within
10 s (wall, CPU) over every run; the target is >= 95 %.
"""

from __future__ import annotations

import argparse
import cProfile
import math
import os
import platform
import statistics
import time
from collections import Counter

from planner import PlanRequest, Pose, SearchOptions, load_vehicle, plan
from planner.io.scenarios import QUERIES, build

#: The vehicle of the bundled scenario on each map (see the module docstring).
VEHICLES = {
    "warehouse": "tugger-train",
    "yard": "semitrailer",
    "farm": "farm-tractor",
    "sbend": "auriga-alpha-like",
    "open_field": "drawbar-truck",
    "parking": "agv-cart",
}
TARGET_S = 10.0  # the "verified within 10 s"


def _median(values) -> float:
    return statistics.median(values) if values else math.nan


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--only", default="", help="maps whose name holds this")
    ap.add_argument("--time-limit", type=float, default=TARGET_S,
                    help="each plan's budget (s); on a loaded machine a larger one keeps the plans those of an "
                         "idle machine (judge by the CPU column)")
    ap.add_argument("--cpu-clock", action="store_true",
                    help="run each plan's budget on this process's CPU time (plan's clock=time.process_time): on a "
                         "loaded machine the budget then buys what it buys on an idle one (OMPL's own stop stays "
                         "on the wall clock, so stage 1 gets less, never more)")
    ap.add_argument("--profile", default=None, help="write a cProfile (CPU time) of the plans here")
    ap.add_argument("--via-pregoal", action="store_true",
                    help="guide the search via the pre-goal (SearchOptions.align_via_pregoal; off by default)")
    args = ap.parse_args(argv)

    load = os.getloadavg() if hasattr(os, "getloadavg") else (math.nan,) * 3
    maps = [m for m in QUERIES if args.only in m]
    print(f"align: {sum(len(QUERIES[m]) for m in maps)} queries x {args.seeds} seeds, time limit "
          f"{args.time_limit:g} s ({'CPU' if args.cpu_clock else 'wall'} clock"
          f"{', via the pre-goal' if args.via_pregoal else ''}); python "
          f"{platform.python_version()}, {os.cpu_count()} cpu(s), load average "
          f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f} at the start")
    profiler = cProfile.Profile(time.process_time) if args.profile else None
    print(f"{'query':<14} {'wall<=10':>8} {'cpu<=10':>8} {'wall p50/max s':>15} {'cpu p50/max s':>15} "
          f"{'stage':>6} {'expansions p50/max':>19}  status")
    runs = []
    for name in maps:
        grid, vehicle = build(name), load_vehicle(VEHICLES[name])
        # untimed: the steering limit, the distance field, the collision world (what a server pays once)
        s0, g0 = QUERIES[name][0]
        plan(grid, vehicle, PlanRequest.from_flat(start=Pose(*s0), goal=Pose(*g0), time_limit=2.0,
                                                  max_expansions=1, max_attempts=1))
        for qi, (start, goal) in enumerate(QUERIES[name]):
            rows = []
            for seed in range(args.seeds):
                request = PlanRequest(start=Pose(*start), goal=Pose(*goal), align=True, seed=seed,
                                      time_limit=args.time_limit,
                                      search=SearchOptions(align_via_pregoal=args.via_pregoal))
                if profiler is not None:
                    profiler.enable()
                w, c = time.perf_counter(), time.process_time()
                result = plan(grid, vehicle, request, clock=time.process_time if args.cpu_clock else None)
                w, c = time.perf_counter() - w, time.process_time() - c
                if profiler is not None:
                    profiler.disable()
                rows.append((result.ok, w, c, result.statistics.stage or "-", result.statistics.expansions,
                             result.status.value))
            runs += rows
            ok_w = sum(ok and w <= TARGET_S for ok, w, *_ in rows)
            ok_c = sum(ok and c <= TARGET_S for ok, _w, c, *_ in rows)
            walls, cpus, exps = [r[1] for r in rows], [r[2] for r in rows], [r[4] for r in rows]
            stages = Counter(r[3][0] for r in rows if r[0])
            statuses = Counter(r[5] for r in rows)
            print(f"{name + ' q' + str(qi):<14} {ok_w:>4}/{len(rows):<3} {ok_c:>4}/{len(rows):<3} "
                  f"{_median(walls):>7.2f}/{max(walls):<7.2f} {_median(cpus):>7.2f}/{max(cpus):<7.2f} "
                  f"{' '.join(f'{s}{k}' for s, k in sorted(stages.items())):>6} "
                  f"{_median(exps):>9.0f}/{max(exps):<9d}  "
                  f"{', '.join(f'{s} {k}' for s, k in sorted(statuses.items()))}", flush=True)
    if profiler is not None:
        profiler.dump_stats(args.profile)
    n = len(runs)
    ok_w = sum(ok and w <= TARGET_S for ok, w, *_ in runs)
    ok_c = sum(ok and c <= TARGET_S for ok, _w, c, *_ in runs)
    load = os.getloadavg() if hasattr(os, "getloadavg") else (math.nan,) * 3
    print(f"{'all':<14} {ok_w:>4}/{n:<3} {ok_c:>4}/{n:<3} {_median([r[1] for r in runs]):>7.2f}/"
          f"{max(r[1] for r in runs):<7.2f} {_median([r[2] for r in runs]):>7.2f}/{max(r[2] for r in runs):<7.2f}")
    print(f"verified within {TARGET_S:g} s: wall {100.0 * ok_w / n:.1f} %, CPU {100.0 * ok_c / n:.1f} % "
          f"(target >= 95 %); CPU total {sum(r[2] for r in runs):.1f} s; load average {load[0]:.2f} "
          f"{load[1]:.2f} {load[2]:.2f} at the end")


if __name__ == "__main__":
    main()
