"""How soon a cancelled plan returns (issue 24 item 8): the longest stretch of work between two polls of the cancel.

    python -m benchmarks.bench_cancel [--cancels 12]

A plan polls its ``cancel`` checker wherever it polls its budget (OMPL's
termination condition, between stage-2 batches, between the pre-checks) and
at the checkpoints inside units of work (:func:`planner.core.budget.checkpoint`:
verification, the continuous-curvature fit, the smoothing pass, a batch's
steps and shots). A cancel that turns true is seen at the next poll, so the
longest stretch between two polls bounds how late a cancelled plan returns.

Per case (a plan of the quick suite's kind, run once to warm the map's
tables, then once with a checker that records the CPU time and the caller of
every poll):

- polls, and the plan's CPU time;
- the longest three stretches of CPU time between two polls, and the
  functions that polled at either end;
- ``--cancels`` plans cancelled at polls spread over the plan: the CPU time
  from the cancel to the return (the latency a planner server sees), its
  largest value, and that every one came back ``cancelled`` with no path.

CPU time (``time.process_time``), because the machine may be shared.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

from planner import PlanRequest, Pose, SamplingOptions, SearchOptions, load_map, load_vehicle, plan
from planner.pipeline import PlanStatus

ROOT = Path(__file__).resolve().parents[1]
_SKIP = ("cancelled", "remaining", "expired", "checkpoint", "overrun")


def cases() -> dict[str, tuple[str, str, PlanRequest]]:
    """Three plans that use every stage: a yard dock (stage 2, reversing, the fit), the demo, the README's query."""
    counts = {"sampling": SamplingOptions(max_iterations=1000), "search": SearchOptions(max_expansions=20000)}
    return {
        "semitrailer yard dock": ("yard", "semitrailer", PlanRequest.from_flat(
            start=Pose(39.0, 34.0, 0.0), goal=Pose(29.0, 45.4, -math.pi / 2), goal_unit="last", allow_reverse=True,
            time_limit=300.0, sampling=SamplingOptions(max_iterations=2000, max_attempts=2),
            search=SearchOptions(max_expansions=600))),
        "demo (tugger, warehouse)": ("warehouse", "tugger-train", PlanRequest(
            start=Pose(18.9, 16.0, math.pi / 2), goal=Pose(8.0, 28.25, math.pi), time_limit=300.0, seed=1,
            **counts)),
        "README query (tugger, warehouse)": ("warehouse", "tugger-train", PlanRequest(
            start=Pose(18.0, 5.3, 0.0), goal=Pose(8.0, 28.25, math.pi), time_limit=300.0, seed=1, **counts)),
    }


class PollClock:
    """A cancel checker that records the CPU time and the polling function of every call; cancels at call ``at``."""

    def __init__(self, at: int | None = None):
        self.at, self.times, self.callers = at, [], []

    def __call__(self) -> bool:
        self.times.append(time.process_time())
        frame = sys._getframe(1)
        while frame is not None and frame.f_code.co_name in _SKIP:
            frame = frame.f_back
        self.callers.append(frame.f_code.co_name if frame is not None else "?")
        return self.at is not None and len(self.times) >= self.at


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cancels", type=int, default=12, help="cancelled plans per case, at polls spread over it")
    args = ap.parse_args(argv)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"cancel latency (CPU s); python {sys.version.split()[0]}, {os.cpu_count()} cpu(s), load {load:.2f}")
    print(f"{'case':34} {'polls':>5} {'plan s':>7}  longest stretches between polls (ms: after -> before)")
    worst_all = 0.0
    rows = []
    for name, (map_name, vehicle_name, request) in cases().items():
        grid, vehicle = load_map(ROOT / "maps" / f"{map_name}.yaml"), load_vehicle(vehicle_name)
        plan(grid, vehicle, request)  # warm: the map's field and world, the steering limit
        log = PollClock()
        t0 = time.process_time()
        result = plan(grid, vehicle, request, cancel=log)
        t1 = time.process_time()
        times, callers = [t0, *log.times, t1], ["start", *log.callers, "return"]
        gaps = sorted(((times[i + 1] - times[i], callers[i], callers[i + 1]) for i in range(len(times) - 1)),
                      reverse=True)[:3]
        text = "; ".join(f"{1000 * g:.0f} ({a} -> {b})" for g, a, b in gaps)
        print(f"{name:34} {len(log.times):5d} {t1 - t0:7.3f}  {result.status.value}: {text}")
        n = len(log.times)
        latencies, statuses = [], set()
        for k in sorted({max(1, round(n * (i + 1) / args.cancels)) for i in range(args.cancels)}):
            checker = PollClock(k)
            res = plan(grid, vehicle, request, cancel=checker)
            latencies.append(time.process_time() - checker.times[k - 1])
            statuses.add((res.status, res.path is None))
        worst = max(latencies)
        worst_all = max(worst_all, worst)
        ok = statuses == {(PlanStatus.CANCELLED, True)}
        rows.append((name, len(latencies), worst, ok))
    print()
    print(f"{'case':34} {'cancels':>7} {'max latency ms':>15}  all cancelled, no path")
    for name, count, worst, ok in rows:
        print(f"{name:34} {count:7d} {1000 * worst:15.1f}  {'yes' if ok else 'NO'}")
    print(f"worst latency over every case: {1000 * worst_all:.1f} ms CPU (issue 24 item 8's target: 50 ms)")
    return 0 if all(ok for *_, ok in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
