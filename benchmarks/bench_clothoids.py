"""What one CC-Dubins path costs, and how much longer it is than Dubins (prints a table; not a test).

    python benchmarks/bench_clothoids.py [--cases 1000]

For three vehicles' limits (the lock curvature kappa_max of an AGV, a tugger
train and a semitrailer, each with the sharpness sigma_max = 2 kappa_max /
(v_max T) of issue 21 at v_max = 1.5 m/s and a 6 s lock-to-lock time T; and the
tugger once more with T = 1.5 s, to show how the excess length shrinks with a
faster steering), draws
start/goal pairs uniformly in a 40 m square with any headings (a fixed seed, so
the same pairs on every machine) and prints:

* the time of one :func:`planner.model.clothoids.cc_dubins` call (the median over
  every pair, each timed alone, repeated three times), beside OMPL's
  ``DubinsStateSpace.distance`` on the same pairs; the C++ ``steering_functions``
  library states 14.8 us for CC-Dubins and 464 us for HC-Reeds-Shepp on one
  Xeon core;
* the distribution of the CC-Dubins length over the plain Dubins length of the
  same turning radius 1/kappa_max (Fraichard & Scheuer report CC paths about
  10 % longer than Reeds-Shepp in 82 % of their random cases);
* the same for :func:`planner.model.clothoids.cc_reeds_shepp` (a subset of the
  CC-Reeds-Shepp words) against OMPL's ``ReedsSheppStateSpace``;
* what stage 1 does with a candidate where the vehicle has a steering rate
  (:func:`planner.model.clothoids.continuous_path`, the centred clothoids and
  the closure): on the shortest Dubins path of each pair at the planning
  curvature ``kappa_max / 1.05`` (the default ``radius_margin``, the fit may
  bend arcs up to ``kappa_max``), the share it converts, the time of one
  conversion, its length over the Dubins path's, and how far it strays from
  it (the largest distance of a point of the Dubins path from the fitted one).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np
from ompl import base as ob

from planner.model.clothoids import ClothoidPiece, cc_dubins, cc_reeds_shepp, continuous_path
from planner.model.path import Pose, TractorPath
from planner.smoothing.dubins import dubins_segments

SPEED = 1.5  # m/s, SpeedLimits.max_speed's default
LOCK_TO_LOCK = 6.0  # s, the swept-path tools' default
# (name, lock curvature kappa_max 1/m, lock-to-lock time s); the last row shows a steering four times faster
VEHICLES = (("AGV", 0.73, LOCK_TO_LOCK), ("tugger train", 0.4, LOCK_TO_LOCK), ("semitrailer", 0.25, LOCK_TO_LOCK),
            ("tugger, 1.5 s", 0.4, 1.5))


def _ompl_distance(kappa: float, reverse: bool):
    space = ob.ReedsSheppStateSpace(1.0 / kappa) if reverse else ob.DubinsStateSpace(1.0 / kappa, isSymmetric=False)
    a, b = space.allocState(), space.allocState()

    def distance(start, goal) -> float:
        for state, (x, y, yaw) in ((a, start), (b, goal)):
            state.setX(x)
            state.setY(y)
            state.setYaw(yaw)
        return space.distance(a, b)

    return distance


def _median_us(call, pairs, repeats: int = 3) -> float:
    times = []
    for _ in range(repeats):
        for start, goal in pairs:
            t = time.perf_counter_ns()
            call(start, goal)
            times.append(time.perf_counter_ns() - t)
    return statistics.median(times) / 1e3


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=1000, help="start/goal pairs per vehicle")
    parser.add_argument("--fit-cases", type=int, default=300, help="of those, how many the fit is measured on")
    args = parser.parse_args(argv)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}, "
          f"numpy {np.__version__}, load {load:.2f}")
    rng = np.random.default_rng(2004)
    print(f"{args.cases} pairs per vehicle in a 40 m square, v_max {SPEED} m/s\n")
    rows = []
    for name, kappa, lock_to_lock in VEHICLES:
        sigma = 2.0 * kappa / (SPEED * lock_to_lock)
        pairs = [tuple(map(tuple, rng.uniform([-20, -20, -np.pi], [20, 20, np.pi], (2, 3)).tolist()))
                 for _ in range(args.cases)]
        rows.append((name, kappa, sigma, pairs))
    for title, steer, reverse in (("CC-Dubins against OMPL Dubins", cc_dubins, False),
                                  ("CC-Reeds-Shepp (subset of the words) against OMPL Reeds-Shepp",
                                   cc_reeds_shepp, True)):
        print(title)
        print(f"{'vehicle':<14}{'kappa':>6}{'sigma':>8}{'CC us':>8}{'OMPL us':>9}"
              f"{'ratio p5':>9}{'p25':>6}{'p50':>6}{'p75':>6}{'p95':>6}{'max':>6}{'<=1.1':>7}{'<=1.2':>7}")
        for name, kappa, sigma, pairs in rows:
            ompl = _ompl_distance(kappa, reverse)
            ratios = np.array([steer(s, g, kappa, sigma).length / ompl(s, g) for s, g in pairs])
            cc_us = _median_us(lambda s, g, f=steer, k=kappa, q=sigma: f(s, g, k, q), pairs)
            ompl_us = _median_us(ompl, pairs)
            p5, p25, p50, p75, p95 = np.percentile(ratios, [5, 25, 50, 75, 95])
            print(f"{name:<14}{kappa:>6.2f}{sigma:>8.4f}{cc_us:>8.0f}{ompl_us:>9.1f}"
                  f"{p5:>9.3f}{p25:>6.3f}{p50:>6.3f}{p75:>6.3f}{p95:>6.2f}{ratios.max():>6.2f}"
                  f"{np.mean(ratios <= 1.1):>7.0%}{np.mean(ratios <= 1.2):>7.0%}")
        print()
    _fit_table(rows, args.fit_cases)


def _points(path: TractorPath, step: float = 0.05) -> np.ndarray:
    """Points (N, 2) along a path's pieces, about ``step`` apart."""
    out, pose = [], path.start.as_array()
    for seg in path.segments:
        piece = ClothoidPiece(seg.curvature, seg.end_curvature, seg.direction, seg.length)
        out.append(piece.poses(pose, np.linspace(0.0, seg.length, max(2, int(seg.length / step) + 1)))[:, :2])
        pose = piece.end_pose(pose)
    return np.concatenate(out)


def _fit_table(rows, n_cases: int) -> None:
    from scipy.spatial import cKDTree

    print("stage 1's conversion (continuous_path) of the Dubins path at kappa_max / 1.05")
    print(f"{'vehicle':<14}{'kappa':>6}{'sigma':>8}{'fits':>6}{'us p50':>8}{'p95':>8}"
          f"{'len p5':>8}{'p50':>7}{'p95':>7}{'off m p50':>10}{'p95':>7}{'max':>7}")
    for name, kappa, sigma, pairs in rows:
        times, ratios, off = [], [], []
        fits = 0
        for start, goal in pairs[:n_cases]:
            path = TractorPath(Pose(*start), dubins_segments(Pose(*start), Pose(*goal), 1.05 / kappa))
            t = time.perf_counter_ns()
            fitted = continuous_path(path, sigma, kappa)
            times.append((time.perf_counter_ns() - t) / 1e3)
            if fitted is None:
                continue
            fits += 1
            ratios.append(fitted.length / path.length)
            off.append(float(np.max(cKDTree(_points(fitted)).query(_points(path))[0])))
        r, o = np.array(ratios), np.array(off)
        print(f"{name:<14}{kappa:>6.2f}{sigma:>8.4f}{fits / max(1, min(n_cases, len(pairs))):>6.0%}"
              f"{np.median(times):>8.0f}{np.percentile(times, 95):>8.0f}"
              f"{np.percentile(r, 5):>8.3f}{np.median(r):>7.3f}{np.percentile(r, 95):>7.3f}"
              f"{np.median(o):>10.3f}{np.percentile(o, 95):>7.3f}{o.max():>7.3f}")
    print()


if __name__ == "__main__":
    main()
