"""``--align`` on the bundled queries (issue 24 item 7): the chain search heads for the pre-goal, not the goal.

Guided to the goal pose itself, an aligned search headed for the turns that
reach the goal soonest, which end a few metres short of it: from there no
chain arrives within 2 deg, and the search ran out of its budget (warehouse
query 2, the bay to the staging area: no path within 6,000 expansions).
Guided via the pre-goal (:class:`planner.search.align.ApproachHeuristic`,
``SearchOptions.align_via_pregoal``, off by default) it turns onto the goal's
axis where there is room to settle. Counts, not time: stage 1 gets one OMPL
iteration (it finds nothing), stage 2 a cap.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.chain.aligning import align_length
from planner.chain.steering import steering_limit
from planner.io.scenarios import QUERIES, build
from planner.model.path import Pose
from planner.model.vehicle import load_vehicle
from planner.pipeline import PlanRequest, PlanStatus, plan
from planner.sampling.options import SamplingOptions
from planner.search.align import ApproachHeuristic, _on_approach
from planner.search.options import SearchOptions

TOL = math.radians(2.0)


@pytest.mark.parametrize("name, index, vehicle, cap", [
    ("warehouse", 2, "tugger-train", 400),  # before: no path within 6,000 expansions; now 158
    ("farm", 1, "farm-tractor", 300),  # now 86
])
def test_an_aligned_bundled_query_that_ran_out_before_now_verifies(name, index, vehicle, cap):
    start, goal = QUERIES[name][index]
    train = load_vehicle(vehicle)
    request = PlanRequest(start=Pose(*start), goal=Pose(*goal), align=True, time_limit=600.0,
                          sampling=SamplingOptions(max_iterations=1, max_attempts=1),
                          search=SearchOptions(max_expansions=cap, align_via_pregoal=True))
    result = plan(build(name), train, request)
    assert result.status is PlanStatus.SUCCESS, result.reason
    assert result.statistics.stage == "chain" and "align shot" in result.reason, result.reason
    assert result.statistics.expansions <= cap
    # the final verification passed, and the chain ends straight within the tolerance, on the goal
    assert result.report.passed
    assert np.max(np.abs(result.report.trajectory.joint_angles[-1])) <= TOL
    end = result.report.trajectory.poses[-1, 0]
    assert math.hypot(end[0] - goal[0], end[1] - goal[1]) <= request.goal_tolerance.position


def test_the_approach_heuristic_charges_a_turn_onto_the_axis_close_to_the_goal_as_a_detour():
    """Poses close behind the goal (less than half the run-in), or across the axis, cost what reaching the pre-goal
    and the run-in cost; on the approach between half the run-in and the pre-goal the pass's own estimate stands;
    an estimate to the pre-goal that is infinite (a blocked pre-goal) never cuts a pose off."""
    train = load_vehicle("tugger-train")
    gamma = steering_limit(train).gamma_max / 1.05
    run_in = align_length(train, gamma, TOL)
    goal = Pose(50.0, 10.0, 0.0)

    def own(poses):
        return np.hypot(poses[:, 0] - goal.x, poses[:, 1] - goal.y)

    pre = np.array([goal.x - run_in, goal.y])

    def via(poses):
        return np.hypot(poses[:, 0] - pre[0], poses[:, 1] - pre[1])

    h = ApproachHeuristic(own, via, goal, run_in, 1.0)
    poses = np.array([[goal.x - 3.0, goal.y, 0.0],  # turned onto the axis 3 m before the goal
                      [goal.x - 0.75 * run_in, goal.y, 0.0],  # on the approach
                      [goal.x - 0.75 * run_in, goal.y + 5.0, 0.0],  # beside it
                      [goal.x - 0.75 * run_in, goal.y, math.pi / 2]])  # across it
    assert _on_approach(goal, poses, run_in).tolist() == [False, True, False, False]
    values = h(poses)
    assert values[0] == pytest.approx(run_in - 3.0 + run_in)  # back to the pre-goal, then the run-in
    assert values[1] == pytest.approx(0.75 * run_in)
    assert values[2] == pytest.approx(math.hypot(0.25 * run_in, 5.0) + run_in)
    blocked = ApproachHeuristic(own, lambda p: np.full(len(p), np.inf), goal, run_in, 1.0)
    np.testing.assert_allclose(blocked(poses), own(poses))
