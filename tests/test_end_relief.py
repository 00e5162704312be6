"""Starts and goals inside the margin (issue 24 item 6): clear of obstacles but closer than required.

The warehouse's pallet block at the west end of the staging area (x 0.3-2.5 m,
y 0.3-4.5 m) is the wall: the tugger train stands heading east with the rear of
trailer 4 2.5 cm from its east face, inside the 0.10 m default clearance.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from planner.check.collision import ObstacleWorld
from planner.check.posecheck import check_pose, end_relief
from planner.check.relief import EndRelief, floor_clearance
from planner.check.verification import VerifyOptions, ViolationKind, verify
from planner.errors import ConfigError
from planner.io.scenarios import build
from planner.model.path import Pose, Segment, TractorPath
from planner.model.vehicle import load_vehicle
from planner.pipeline import PlanRequest, PlanStatus, plan
from planner.sampling.problem import end_lead, exact_tractor_check
from planner.sampling.tractor import TractorQuery, TractorStatus, plan_tractor, tractor_validity_checker

NEAR_PALLETS = Pose(12.475, 2.4, 0.0)  # trailer 4's rear at x = 2.525 m, 0.025 m from the pallets
GAP = 0.025


@pytest.fixture(scope="module")
def warehouse():
    return build("warehouse")


@pytest.fixture(scope="module")
def train():
    return load_vehicle("tugger-train")


def test_a_trailer_25_mm_from_a_wall_is_planned_out_of(warehouse, train):
    # before: invalid_start against the 0.10 m default, though the train stands clear and can drive away
    result = plan(warehouse, train, PlanRequest.from_flat(start=NEAR_PALLETS, goal=Pose(30.0, 2.4, 0.0), max_iterations=300,
                                                max_attempts=1, chain_search=False, time_limit=120.0))
    assert result.status is PlanStatus.SUCCESS, result.reason
    relief = result.report.options.relief
    assert relief is not None and relief.goal == ()
    assert [u for u, _ in relief.start] == [4] and relief.start[0][1] == pytest.approx(GAP, abs=1e-5)
    # the result says so, naming the unit and its clearance
    assert any(w.startswith("trailer 4 starts 0.025 m from an obstacle, inside its 0.100 m clearance")
               for w in result.report.warnings), result.report.warnings
    assert result.to_dict()["report"]["options"]["relief"]["start"][0]["unit"] == 4
    # its tightest point is the start itself: never closer than the pose's own clearance
    assert result.report.obstacle_clearance[4].clearance >= relief.start[0][1]


def test_a_start_in_collision_is_still_invalid(warehouse, train):
    into = Pose(NEAR_PALLETS.x - 0.05, NEAR_PALLETS.y, 0.0)  # trailer 4 2.5 cm into the pallets
    result = plan(warehouse, train, PlanRequest.from_flat(start=into, goal=Pose(30.0, 2.4, 0.0), max_iterations=50,
                                                max_attempts=1, chain_search=False))
    assert result.status is PlanStatus.INVALID_START and "trailer 4" in result.reason, result.reason
    check = check_pose(warehouse, train, into)
    assert not check.passed and check.in_collision
    inside = check_pose(warehouse, train, NEAR_PALLETS)
    assert not inside.passed and not inside.in_collision and "inside the margin" in inside.summary()


def test_a_tractor_inside_its_planning_margin_but_clear_is_planned_out_of(warehouse, train):
    """The tractor 0.20 m from the staging area's south wall, its planning margin 0.30 m: stage 1's OMPL
    query refuses the start, and the plan used to end there as invalid_start though the start check
    (0.10 m) passed. The chain search, which keeps the verification's clearances, plans out of it."""
    start = Pose(18.0, 1.0, 0.0)  # the body's edge at y = 0.5 m, the wall's face at y = 0.3 m
    request = PlanRequest.from_flat(start=start, goal=Pose(30.0, 2.4, 0.0), tractor_clearance=0.3,
                                    max_iterations=300, max_attempts=1, max_expansions=3000, time_limit=120.0)
    result = plan(warehouse, train, request)
    assert result.status is PlanStatus.SUCCESS, result.reason
    assert result.statistics.stage == "chain"
    # the result says why stage 1 handed over
    assert "the tractor starts clear of obstacles but inside its 0.30 m planning margin" in result.reason
    assert result.report.passed and result.report.options.relief is None  # 0.20 m: outside the 0.10 m clearance

    # issue 24 item 6: without the chain search stage 1 plans out of it too (before: invalid_start), along a
    # lead that keeps the clearance verification requires, and the reason says so
    alone = plan(warehouse, train, PlanRequest.from_flat(start=start, goal=Pose(30.0, 2.4, 0.0), tractor_clearance=0.3,
                                                         max_iterations=300, max_attempts=1, chain_search=False,
                                                         time_limit=120.0))
    assert alone.status is PlanStatus.SUCCESS and alone.statistics.stage == "tractor", alone.reason
    assert "the tractor starts clear of obstacles but inside its 0.30 m planning margin: stage 1 plans out of it" \
        in alone.reason, alone.reason
    assert alone.report.passed and alone.report.obstacle_clearance[0].clearance >= 0.1
    assert alone.path.start == start


def test_stage_1_alone_plans_into_a_goal_inside_the_tractors_planning_margin(warehouse, train):
    """The tractor's goal 0.20 m from the south wall, its planning margin 0.30 m: OMPL refuses such a goal, and
    stage 1 alone used to end as invalid_goal; it plans into it along a gentle lead (a tight one swings the body's
    front into the wall)."""
    goal = Pose(32.0, 1.0, 0.0)
    result = plan(warehouse, train, PlanRequest.from_flat(start=Pose(18.0, 2.4, 0.0), goal=goal, tractor_clearance=0.3,
                                                          max_iterations=300, max_attempts=1, chain_search=False,
                                                          time_limit=120.0))
    assert result.status is PlanStatus.SUCCESS, result.reason
    assert "the tractor ends clear of obstacles but inside its 0.30 m planning margin: stage 1 plans into it" \
        in result.reason, result.reason
    end = result.report.trajectory.poses[-1, 0]
    assert math.hypot(end[0] - goal.x, end[1] - goal.y) <= 0.15
    assert result.report.passed and result.report.obstacle_clearance[0].clearance >= 0.1


def test_a_lead_keeps_what_verification_requires_and_none_leads_out_of_a_collision(warehouse, train):
    world = ObstacleWorld.of(warehouse)
    body = train.tractor.body
    valid = tractor_validity_checker(warehouse, body, 0.35, exact_valid=exact_tractor_check(world, train, 0.35))
    lead = end_lead(world, train, Pose(18.0, 1.0, 0.0), valid, keep=0.1, curvature=1 / 3.95, step=0.05)
    assert lead is not None
    segment, handover = lead
    assert segment.direction == 1 and 0.0 < segment.length <= 6.0 * body.half_length
    assert valid(handover.x, handover.y, handover.yaw)
    driven = TractorPath(Pose(18.0, 1.0, 0.0), (segment,)).end_pose()
    assert driven.x == pytest.approx(handover.x) and driven.y == pytest.approx(handover.y)
    # asked to keep more than the wall leaves anywhere on the way out: no lead
    assert end_lead(world, train, Pose(18.0, 1.0, 0.0), valid, keep=0.25, curvature=1 / 3.95, step=0.05) is None
    assert end_lead(world, train, Pose(18.0, 0.6, 0.0), valid, keep=0.1, curvature=1 / 3.95, step=0.05) is None


def test_verification_keeps_the_poses_own_clearance_near_it_and_the_full_one_beyond(warehouse, train):
    ends = end_relief(warehouse, train, NEAR_PALLETS, Pose(30.0, 2.4, 0.0), 0, VerifyOptions())
    assert ends.invalid is None and ends.notes and "trailer 4" in ends.notes[0]
    relieved, plain = ends.options, VerifyOptions()
    away = TractorPath(NEAR_PALLETS, (Segment(0.0, 1, 3.0),))
    assert verify(train, warehouse, away, relieved).passed
    assert not verify(train, warehouse, away, plain).passed  # what today's rule says of the same path
    # backing 1 cm towards the pallets: closer than the pose's own clearance, rejected against it
    back = verify(train, warehouse, TractorPath(NEAR_PALLETS, (Segment(0.0, -1, 0.01),)), relieved)
    bad = [v for v in back.violations if v.kind is ViolationKind.UNIT_OBSTACLE]
    assert bad and bad[0].unit == 4 and bad[0].limit == pytest.approx(GAP, abs=1e-5)
    assert bad[0].value == pytest.approx(GAP - 0.01, abs=2e-3)


def test_the_relief_lifts_over_the_units_second_body_length():
    relief = EndRelief(start=((2, 0.02),), goal=((3, 0.05),))
    travelled = np.linspace(0.0, 10.0, 1001)
    start = relief.required_along(2, 0.1, travelled, 1.6)
    assert np.all(start[travelled <= 1.6] == pytest.approx(0.02))
    assert np.all(start[travelled >= 3.2] == pytest.approx(0.1))
    assert np.all(np.diff(start) >= 0) and start[240] == pytest.approx(0.02 + 0.08 * 0.5)
    goal = relief.required_along(3, 0.1, travelled, 1.6)
    assert goal[-1] == pytest.approx(0.05) and goal[0] == pytest.approx(0.1)
    assert relief.required_along(1, 0.1, travelled, 1.6) == 0.1  # not relieved
    assert relief.floor(2) == 0.02 and relief.floor(1) is None
    assert floor_clearance(0.0250000001) == pytest.approx(0.025) and floor_clearance(0.0250000001) <= 0.0250000001


def test_a_goal_inside_the_margin_is_relieved_and_one_in_collision_is_not(warehouse, train):
    # the tractor's body 3 cm from the pallets' east face, heading east
    near = Pose(2.5 + 0.03 - (train.bodies[0].center_offset - train.bodies[0].half_length), 2.4, 0.0)
    ends = end_relief(warehouse, train, Pose(30.0, 2.4, 0.0), near, 0, VerifyOptions())
    assert ends.invalid is None and ends.options.relief.goal[0][0] == 0
    assert ends.options.relief.goal[0][1] == pytest.approx(0.03, abs=1e-5)
    assert ends.options.least_clearance(0) == pytest.approx(0.03, abs=1e-5)
    assert ends.options.least_clearance(1) == 0.1
    inside = Pose(near.x - 0.06, near.y, near.yaw)
    ends = end_relief(warehouse, train, Pose(30.0, 2.4, 0.0), inside, 0, VerifyOptions())
    assert ends.invalid is not None and ends.invalid[0] == "goal" and "in collision" in ends.invalid[1]


@pytest.mark.parametrize("bad, field", [
    (((0, 0.0),), "relief.start[0].clearance"),
    (((0, math.nan),), "relief.start[0].clearance"),
    (((-1, 0.05),), "relief.start[0].unit"),
    (((1, 0.05), (1, 0.04)), "relief.start"),
    ("no", "relief.start"),
])
def test_a_bad_relief_is_a_config_error_naming_the_field(bad, field):
    with pytest.raises(ConfigError) as caught:
        EndRelief(start=bad)
    assert caught.value.field == field
    with pytest.raises(ConfigError, match="relief"):
        VerifyOptions(relief=((0, 0.05),))


def test_verify_re_checks_a_relieved_plan_as_plan_checked_it(warehouse, train, tmp_path, capsys):
    # before: trailer-planner verify applied the full clearance at the start and rejected the plan's own path
    from planner.cli.main import main
    from planner.io.mapio import save_map

    save_map(warehouse, tmp_path / "w.yaml")
    out = tmp_path / "plan.json"
    common = ["--map", str(tmp_path / "w.yaml"), "--vehicle", "tugger-train"]
    assert main(["plan", *common, "--start", "12.475,2.4,0", "--goal", "30,2.4,0", "--iterations", "300",
                 "--max-expansions", "2000", "--out", str(out)]) == 0, capsys.readouterr().err
    capsys.readouterr()
    assert main(["verify", *common, str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["options"]["relief"]["start"][0]["unit"] == 4
    assert any(w.startswith("trailer 4 starts 0.025 m from an obstacle") for w in report["warnings"])


def test_verify_holds_a_hand_drawn_path_to_the_full_clearance_at_its_start(warehouse, train, tmp_path, capsys):
    # the relief is the plan's, recorded in its JSON: a path without it is checked as drawn
    from planner.cli.main import main
    from planner.io.mapio import save_map
    from planner.io.pathio import path_to_dict

    save_map(warehouse, tmp_path / "w.yaml")
    drawn = tmp_path / "drawn.json"
    drawn.write_text(json.dumps(path_to_dict(TractorPath(NEAR_PALLETS, (Segment(0.0, 1, 5.0),)))))
    assert main(["verify", "--map", str(tmp_path / "w.yaml"), "--vehicle", "tugger-train", str(drawn)]) == 1
    assert "trailer 4" in capsys.readouterr().out


def test_stage_1_says_margin_not_collision_for_a_tractor_that_stands_clear(warehouse, train):
    """plan_tractor's own reason (the API's stage 1): a tractor 0.20 m from the wall against a 0.30 m margin stands
    inside the margin, and only a body short of the margin by more than the margin itself is in collision."""
    radius = 1.0 / train.tractor.max_curvature
    for start, clearance, words in ((Pose(18.0, 1.0, 0.0), 0.3, "stands inside the tractor's planning margin"),
                                    (Pose(18.0, 0.6, 0.0), 0.1, "is in collision")):
        found = plan_tractor(warehouse, TractorQuery(start=start, goal=Pose(30.0, 2.4, 0.0), turning_radius=radius,
                                                     footprint=train.tractor.body, clearance=clearance,
                                                     max_iterations=10))
        assert found.status is TractorStatus.INVALID_START
        assert words in found.reason, found.reason
