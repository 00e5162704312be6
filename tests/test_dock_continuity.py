"""Reversing docks of vehicles with a steering rate come back continuous in curvature, within sigma, verified.

Stage 2 docks by the reverse law, one arc per law step: hundreds of pieces
with a curvature step at every join. The smoothing pass's dock candidate
(:func:`planner.smoothing.profile.dock_candidate`) drives the dock again
under the rate limit. These tests plan real docks of the benchmark world
(``maps/reversing``, the yard bays) and check what is returned by counts:
continuity and rate, segment counts, the goal, and the whole-chain check
again at 1 cm.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from planner import PlanRequest, Pose, load_any, load_vehicle, plan
from planner.check.collision import ObstacleWorld
from planner.check.verification import verify
from planner.model.path import Segment, TractorPath
from planner.pipeline import GoalCheck
from planner.smoothing.metrics import continuity
from planner.smoothing.profile import dock_candidate, merge_clothoids, profile_stretch

ROOT = Path(__file__).resolve().parent.parent


def _door_1() -> PlanRequest:
    # the audit's query: general-2-trailer into door 1 of the truck yard, goal on the last unit
    return PlanRequest.from_flat(start=Pose(46.0, 27.17, 0.0), goal=Pose(25.0, 67.7, -math.pi / 2), goal_unit="last",
                                 initial_joint_angles=(math.radians(-3.122129184), math.radians(-23.64652449)),
                                 allow_reverse=True, max_iterations=2000, max_expansions=20000, seed=0,
                                 time_limit=120.0)


def _bay_1() -> PlanRequest:
    # the yard's bay 1 from the lane (planner/bench/scenarios/docking-yard-semitrailer.yaml, query 0)
    return PlanRequest.from_flat(start=Pose(27.0, 34.0, 0.0), goal=Pose(17.0, 45.4, -math.pi / 2), goal_unit="last",
                                 allow_reverse=True, seed=0, time_limit=120.0)


@pytest.mark.parametrize("case", ["general-2-trailer door 1", "semitrailer bay 1"])
def test_a_reversing_dock_comes_back_continuous_within_the_rate_and_verified(case):
    if case.startswith("general"):
        vehicle, grid, request = (load_vehicle("general-2-trailer"),
                                  load_any(str(ROOT / "maps/reversing/truck_yard.yaml")), _door_1())
    else:
        vehicle, grid, request = load_vehicle("semitrailer"), load_any(str(ROOT / "maps/yard.yaml")), _bay_1()
    result = plan(grid, vehicle, request)
    assert result.ok, result.reason
    sigma = request.sharpness(vehicle)
    assert sigma is not None
    path = result.path
    got = continuity(path, sigma, request.continuous_at_cusps)
    assert got.continuous and got.within_rate, got
    assert got.max_jump <= 1e-6 and got.max_sharpness <= sigma * (1 + 1e-6)
    assert any(seg.curvature_end is not None for seg in path.segments)
    assert result.statistics.smoothing.fitted
    # the law steps were hundreds of arcs; what is returned is fewer, longer clothoids
    before = result.statistics.smoothing.before
    assert len(path.segments) < 700, len(path.segments)
    assert before.length > 0 and abs(path.length - before.length) < 0.1 * before.length
    # the whole chain passes again at 1 cm and ends at the goal
    options = request.verify.__class__(**{**request.verify.__dict__, "step": 0.01})
    again = verify(vehicle, grid, path, options)
    assert again.passed, again.violations[:2]
    unit = request.goal_unit_index(vehicle)
    tol = request.goal_tolerance
    assert not GoalCheck(unit, request.goal, tol.position, tol.heading, None).miss(again)
    # the speed profile no longer stops at every join: it stands to re-steer at cusps only
    assert result.trajectory is not None
    assert result.trajectory.standing_time == 0.0 or result.statistics.smoothing.after.cusps > 0


def test_the_truck_door_dock_is_redriven_in_under_a_hundred_clothoids():
    vehicle, grid = load_vehicle("general-2-trailer"), load_any(str(ROOT / "maps/reversing/truck_yard.yaml"))
    request = _door_1()
    result = plan(grid, vehicle, request)
    assert result.ok, result.reason
    assert result.statistics.smoothing.before.cusps == 0
    assert len(result.path.segments) < 100, len(result.path.segments)
    assert result.trajectory.duration < 60.0  # s of the profile (a count of the plan, not a wall clock)


def test_merging_clothoids_of_one_sharpness_is_the_same_path():
    steps = [Segment(0.01 * k, -1, 0.5, curvature_end=0.01 * (k + 1)) for k in range(6)]
    steps += [Segment(0.06, -1, 0.5), Segment(0.06, -1, 0.5, curvature_end=0.05)]
    merged = merge_clothoids(steps)
    assert len(merged) == 3
    a = TractorPath(Pose(1.0, 2.0, 0.3), tuple(steps)).end_pose().as_array()
    b = TractorPath(Pose(1.0, 2.0, 0.3), tuple(merged)).end_pose().as_array()
    assert np.allclose(a, b, atol=1e-9)


def test_a_forward_run_of_short_steps_becomes_a_continuous_profile_that_ends_where_it_did():
    # a law-like forward run: 200 arcs of 5 cm whose curvature steps each time, faster than sigma
    ks = 0.08 * np.sin(np.linspace(0.0, 3.0, 200))
    stretch = [Segment(float(k), 1, 0.05) for k in ks]
    start = Pose(0.0, 0.0, 0.0)
    sigma = 0.05
    fitted = profile_stretch(start, stretch, sigma, 0.2)
    assert fitted is not None
    got = continuity(fitted, sigma)
    assert got.ok, got
    assert len(fitted) < len(stretch) // 3  # merged where the profile is nearly linear
    a = TractorPath(start, tuple(stretch)).end_pose().as_array()
    b = TractorPath(start, tuple(fitted)).end_pose().as_array()
    assert np.allclose(a, b, atol=1e-6)


def test_a_dock_candidate_that_would_fail_is_not_returned():
    # a path that is continuous already has no candidate; a forward-ending path has none
    vehicle, grid = load_vehicle("general-2-trailer"), load_any(str(ROOT / "maps/reversing/truck_yard.yaml"))
    path = TractorPath(Pose(46.0, 27.17, 0.0), (Segment(0.0, 1, 3.0), Segment(0.05, 1, 2.0)))
    options = _door_1().verify
    report = verify(vehicle, grid, path, options)
    world = ObstacleWorld.of(grid)
    assert dock_candidate(vehicle, grid, path, report, 0.043, 0.09, world=world) is None
    straight = TractorPath(Pose(46.0, 27.17, 0.0), (Segment(0.0, -1, 3.0),))
    assert dock_candidate(vehicle, grid, straight, verify(vehicle, grid, straight, options), 0.043, 0.09,
                          world=world) is None
