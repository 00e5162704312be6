"""Arriving aligned (issue 24 item 7): the forward aligning law, its run, and the chain search's align shot."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.chain.aligning import AlignSteering, AlignWeights, align_length, align_run, settling_distance
from planner.chain.kinematics import simulate
from planner.chain.steering import steering_limit
from planner.check.verification import VerifyOptions, verify
from planner.errors import ConfigError
from planner.model.grid import OccupancyGrid
from planner.model.path import Pose, Segment, TractorPath
from planner.model.vehicle import load_vehicle
from planner.search.options import GoalSpec, SearchOptions, SearchStatus
from planner.search.passes import search_chain

TOL = math.radians(2.0)


@pytest.fixture(scope="module")
def tugger():
    vehicle = load_vehicle("tugger-train")
    return vehicle, steering_limit(vehicle).gamma_max / 1.05


def _after_turn(vehicle, gamma, turn=math.pi / 2):
    """The chain as a left turn of ``turn`` at ``gamma`` after a long straight leaves it, heading 0."""
    before = TractorPath(Pose(0.0, 0.0, -turn), (Segment(0.0, 1, 2 * vehicle.total_length),
                                                  Segment(gamma, 1, turn / gamma)))
    traj = simulate(vehicle, before, step=0.02)
    return np.concatenate([traj.poses[-1, 0], traj.joint_angles[-1]])


def test_the_law_aligns_a_chain_leaving_a_turn_in_less_road_than_a_straight_run_in(tugger):
    vehicle, gamma = tugger
    state = _after_turn(vehicle, gamma)
    steered = settling_distance(vehicle, state, gamma=gamma, tolerance=TOL)
    straight = settling_distance(vehicle, state, gamma=gamma, tolerance=TOL,
                                 law=AlignSteering(gamma, np.zeros(vehicle.n_trailers + 2)))
    assert math.isfinite(steered) and math.isfinite(straight)
    assert steered < 0.9 * straight
    assert align_length(vehicle, gamma, TOL) == pytest.approx(steered)


def test_an_align_run_ends_level_with_its_goal_and_simulate_replays_it(tugger):
    vehicle, gamma = tugger
    state = _after_turn(vehicle, gamma)
    goal = Pose(float(state[0]) + 1.2 * align_length(vehicle, gamma, TOL), float(state[1]), 0.0)
    run = align_run(vehicle, state, goal, gamma=gamma, step=0.1, max_length=60.0)
    assert run is not None
    assert run.worst_joint <= TOL and abs(run.lateral) <= 0.15 and abs(run.heading) <= math.radians(3.0)
    assert max(abs(s.curvature) for s in run.segments) <= gamma * (1 + 1e-12)
    traj = simulate(vehicle, TractorPath(Pose(*state[:3]), run.segments), step=0.02, initial_joint_angles=state[3:])
    assert traj.poses[-1, 0, 0] == pytest.approx(goal.x, abs=1e-6)
    np.testing.assert_allclose(traj.joint_angles[-1], run.joints, atol=1e-4)


def test_an_align_run_that_cannot_reach_its_goal_is_none(tugger):
    vehicle, gamma = tugger
    state = _after_turn(vehicle, gamma)
    behind = Pose(float(state[0]) - 5.0, float(state[1]), math.pi)  # the goal faces the other way
    assert align_run(vehicle, state, behind, gamma=gamma, step=0.1, max_length=60.0) is None


def test_bad_weights_name_the_field():
    with pytest.raises(ConfigError, match="weights.lateral"):
        AlignWeights(lateral=0.0)


@pytest.mark.parametrize("start,goal", [(Pose(10.0, 14.0, math.pi / 2), Pose(40.0, 32.0, 0.0)),
                                        (Pose(14.0, 25.0, 0.0), Pose(40.0, 25.0, 0.3))])
def test_the_chain_search_arrives_aligned_on_open_ground_in_few_expansions(tugger, start, goal):
    """Before the align shot, primitives on a 15 deg joint grid hit a 2 deg window by chance only:
    the same search stopped at its expansion cap without a path."""
    vehicle, gamma = tugger
    grid = OccupancyGrid(np.zeros((500, 500), np.int8), 0.1)
    found = search_chain(grid, vehicle, start, None, GoalSpec(0, goal, 0.15, math.radians(3.0), TOL), gamma=gamma,
                         allow_reverse=False, step=0.025, options=SearchOptions(max_expansions=300))
    assert found.status is SearchStatus.FOUND, found.reason
    assert "align shot" in found.reason
    report = verify(vehicle, grid, found.path, VerifyOptions(step=0.025))
    assert report.passed, report.summary()
    assert np.max(np.abs(report.trajectory.joint_angles[-1])) <= TOL
    end = report.trajectory.poses[-1, 0]
    assert math.hypot(end[0] - goal.x, end[1] - goal.y) <= 0.15


def test_stage_1s_run_in_is_steered_where_a_straight_one_leaves_the_chain_bent(tugger):
    """After a 90 deg turn at the planning radius 14 m of straight leave the last joint beyond 2 deg; the
    law's run over the same 14 m ends aligned and on the goal (within the goal's tolerances)."""
    from planner.chain.aligning import aligned_run_in

    vehicle, gamma = tugger
    turn = TractorPath(Pose(0.0, 0.0, -math.pi / 2), (Segment(0.0, 1, 2 * vehicle.total_length),
                                                       Segment(gamma, 1, (math.pi / 2) / gamma)))
    end = turn.end_pose()
    goal = Pose(end.x + 14.0, end.y, 0.0)
    kw = dict(gamma=gamma, tolerance=TOL, position=0.15, heading=math.radians(3.0))
    straight = simulate(vehicle, turn.then(Segment(0.0, 1, 14.0)), step=0.02)
    assert np.max(np.abs(straight.joint_angles[-1])) > TOL
    steered = aligned_run_in(vehicle, turn, 14.0, **kw)
    traj = simulate(vehicle, steered, step=0.02)
    assert np.max(np.abs(traj.joint_angles[-1])) <= TOL
    tip = traj.poses[-1, 0]
    assert math.hypot(tip[0] - goal.x, tip[1] - goal.y) <= 0.15 and abs(tip[2] - goal.yaw) <= math.radians(3.0)
    # where the straight run-in is enough, it is kept as it was
    long_straight = aligned_run_in(vehicle, turn, 20.0, **kw)
    assert long_straight.segments == turn.then(Segment(0.0, 1, 20.0)).segments
