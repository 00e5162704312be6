"""Weave before and after smoothing on every bundled query, per steering-change cost (prints tables; not a test).

    python -m benchmarks.bench_weave [--change-costs 0,0.5,1,2] [--only SUBSTRING] [--no-smoothing]
                                     [--cost-of-smoothing]

For every query of ``maps/*.queries.yaml`` (with the vehicle that belongs on
the map) stage 1 alone forward, stage 1 alone with reverse and stage 2 alone
with reverse, and every query of the benchmark's scenarios through the whole
pipeline with the scenario's request: the same cases and counts as
``python -m benchmarks.record_plans``, so every run ends on a count and the
paths do not depend on the machine (the times do; the load is printed). For
each case and each steering-change cost (``SearchOptions.change_cost``) it
prints the status, the stage, the curvature sign flips and the steering
effort (1/m per 10 m, :mod:`planner.smoothing.metrics`) of the path as the
stage found it and as returned after smoothing, both lengths, the time the
smoothing took and the plan's whole time (wall and this process's CPU: on a
shared machine the CPU time is the steadier figure); then per cost the
successes, the flips and effort summed over the cases every cost solved, and
the median times, and how many paths of vehicles with a steering rate came
out with continuous curvature within it (column ``cc``: ``yes``, ``fit``
when the smoothing's fit made it so, ``steps`` when not; ``-`` without a
rate). ``--cost-of-smoothing`` plans every case a second time with
the smoothing off and prints the ratio of the CPU times of the plans both
solved (the median and the total).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from pathlib import Path

from planner import PlanRequest, load_any, load_vehicle, plan
from planner.search.options import SearchOptions
from planner.smoothing.options import SmoothingOptions

from .record_plans import SEED, TIME_LIMIT, cases

ROOT = Path(__file__).resolve().parent.parent


def _search_options(fields: dict, change_cost: float) -> dict:
    """The request's fields with the search's options carrying ``change_cost`` (its flat fields moved in)."""
    fields = dict(fields)
    flat = {"search_resolution": "xy_resolution", "search_heading_resolution": "yaw_resolution",
            "search_joint_resolution": "joint_resolution", "max_expansions": "max_expansions"}
    given = {option: fields.pop(name) for name, option in flat.items() if name in fields}
    fields["search"] = SearchOptions(change_cost=change_cost, **given)
    return fields


def run(change_costs: list[float], only: str | None, smoothing: bool, compare: bool = False) -> int:
    grids: dict = {}
    ratios: list[tuple[float, float]] = []  # (CPU s with smoothing, without) of plans solved both ways
    rows: dict[float, dict[str, tuple]] = {c: {} for c in change_costs}
    continuity: dict[float, list[str]] = {c: [] for c in change_costs}
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"load average {load:.2f} at the start; smoothing {'on' if smoothing else 'off'}")
    head = (f"{'case':<44} {'cost':>4} {'status':<20} {'stage':<6} {'flips':>7} {'effort':>11} "
            f"{'length m':>13} {'smooth s':>8} {'cc':>5} {'plan s':>7} {'cpu s':>6}"
            + (f" {'off cpu':>7}" if compare else ""))
    print(head)
    print("-" * len(head))
    for name, map_spec, vehicle_spec, fields in cases():
        if only and only not in name:
            continue
        grid = grids.get(map_spec)
        if grid is None:
            grid = grids[map_spec] = load_any(map_spec)
        vehicle = load_vehicle(vehicle_spec)
        for cost in change_costs:
            request = PlanRequest.from_flat(time_limit=TIME_LIMIT, seed=SEED, smoothing=SmoothingOptions(enabled=smoothing),
                                  **_search_options(fields, cost))
            cpu = time.process_time()
            result = plan(grid, vehicle, request)
            cpu = time.process_time() - cpu
            s = result.statistics
            off_text = ""
            if compare:
                off_cpu = time.process_time()
                off = plan(grid, vehicle, PlanRequest.from_flat(time_limit=TIME_LIMIT, seed=SEED,
                                                      smoothing=SmoothingOptions(enabled=False),
                                                      **_search_options(fields, cost)))
                off_cpu = time.process_time() - off_cpu
                off_text = f" {off_cpu:7.2f}"
                if result.ok and off.ok:
                    ratios.append((cpu, off_cpu))
            sm = s.smoothing
            rate = result.steering_rate()
            # cc: the returned path's curvature continuous within the rate ("fit": made so by the smoothing's fit),
            # "steps" when it is not, "-" for a vehicle without a steering rate or without a path
            cc = "-" if rate["sharpness_limit"] is None or not result.ok else (
                ("fit" if sm is not None and sm.fitted else "yes")
                if rate["continuous_curvature"] and rate["within_rate"] else "steps")
            continuity[cost].append(cc)
            if result.ok and sm is not None:
                b, a = sm.before, sm.after
                row = (True, b.flips, a.flips, b.effort, a.effort, b.length, a.length, sm.time, s.total_time)
                figures = (f"{b.flips:>3}>{a.flips:<3} {b.effort:5.2f}>{a.effort:<5.2f} "
                           f"{b.length:6.1f}>{a.length:<6.1f} {sm.time:8.2f} {cc:>5}")
            else:
                row = (False,) + (math.nan,) * 7 + (s.total_time,)
                figures = f"{'-':>7} {'-':>11} {'-':>13} {'-':>8} {cc:>5}"
            rows[cost][name] = row
            print(f"{name:<44} {cost:>4g} {result.status.value:<20} {str(s.stage):<6} {figures} "
                  f"{s.total_time:7.2f} {cpu:6.2f}{off_text}", flush=True)
    print()
    solved_by_all = [n for n in next(iter(rows.values())) if all(rows[c][n][0] for c in change_costs)]
    print(f"per cost, over the {len(solved_by_all)} case(s) every cost solved: flips and effort (mean) "
          "as found > as returned")
    for cost in change_costs:
        r = rows[cost]
        ok = [v for v in r.values() if v[0]]
        common = [r[n] for n in solved_by_all]
        flips_b = sum(v[1] for v in common)
        flips_a = sum(v[2] for v in common)
        eff_b = statistics.fmean(v[3] for v in common) if common else math.nan
        eff_a = statistics.fmean(v[4] for v in common) if common else math.nan
        len_b = sum(v[5] for v in common)
        len_a = sum(v[6] for v in common)
        smooth_t = statistics.median(v[7] for v in ok) if ok else math.nan
        plan_t = statistics.median(v[8] for v in r.values()) if r else math.nan
        print(f"change_cost {cost:>4g}: {len(ok)}/{len(r)} solved; flips {flips_b}>{flips_a}; "
              f"effort {eff_b:.3f}>{eff_a:.3f}; length {len_b:.1f}>{len_a:.1f} m; "
              f"median smoothing {smooth_t:.2f} s, median plan {plan_t:.2f} s")
        marks = [m for m in continuity[cost] if m != "-"]
        print(f"  with a steering rate: {sum(m != 'steps' for m in marks)}/{len(marks)} solved paths continuous "
              f"within it ({marks.count('fit')} made so by the smoothing's fit), {marks.count('steps')} with steps")
    if ratios:
        per = statistics.median(a / b for a, b in ratios)
        total = sum(a for a, _ in ratios) / sum(b for _, b in ratios)
        print(f"cost of smoothing over {len(ratios)} plan(s) solved with and without it: CPU time x{per:.3f} "
              f"(median of the ratios), x{total:.3f} (total)")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_weave", description=__doc__.splitlines()[0])
    parser.add_argument("--change-costs", default="0", help="comma-separated SearchOptions.change_cost values (m)")
    parser.add_argument("--only", help="run only the cases whose name contains this")
    parser.add_argument("--no-smoothing", action="store_true", help="return paths as the stages found them")
    parser.add_argument("--cost-of-smoothing", action="store_true",
                        help="also plan every case with the smoothing off and compare the CPU times")
    args = parser.parse_args(argv)
    costs = [float(c) for c in args.change_costs.split(",") if c.strip()]
    return run(costs, args.only, not args.no_smoothing, args.cost_of_smoothing)


if __name__ == "__main__":
    sys.exit(main())
