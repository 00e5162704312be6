"""Stage 2, the chain-state search: docking, rack ends, a real "no", determinism.

No wall-clock budget decides any outcome here: stage 1 runs on OMPL iteration
counts (``max_iterations``), stage 2 on ``max_expansions``, and the time limits
are generous caps that these cases never reach.
"""

import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from planner import SamplingOptions
from planner.check.verification import VerifyOptions, verify
from planner.model.grid import OccupancyGrid
from planner.model.path import Pose
from planner.model.vehicle import Body, Tractor, Trailer, Vehicle, load_vehicle
from planner.pipeline import PlanRequest, PlanStatus, plan
from planner.search.heuristics import goal_heading_distance, heading_distance, passable_distance
from planner.search.options import GoalSpec, SearchOptions, SearchStatus
from planner.search.passes import ChainSearch, search_chain
from planner.smoothing.options import SmoothingOptions

RES = 0.05
ROOT = Path(__file__).resolve().parents[1]


def agv_with_cart() -> Vehicle:
    """A small tug (0.7 m wide, steering lock 1/m) towing one 0.7 m wide cart on a 1 m drawbar."""
    return Vehicle("agv-cart", Tractor(Body(0.8, 0.3, 0.7), 0.3, 1.0),
                   (Trailer(1.0, math.radians(80), Body(0.3, 0.6, 0.7), 0.0),))


def instant(vehicle: Vehicle) -> Vehicle:
    """``vehicle`` with its steering taken as instant (no lock-to-lock time): the search of arcs, whose counts
    these tests pin (the search with a steering rate is tests/test_search_cc.py's)."""
    from dataclasses import replace

    return replace(vehicle, tractor=replace(vehicle.tractor, lock_to_lock_time=None))


def _cells(m: float) -> int:
    return int(round(m / RES))


def dock_map(slot: float = 1.3) -> OccupancyGrid:
    """20 m x 14 m hall; north wall from y = 12.5 m with a bay ``slot`` wide and 1.1 m deep at x = 10 m."""
    v = np.zeros((280, 400), np.int8)
    v[:4, :] = v[-4:, :] = 100
    v[:, :4] = v[:, -4:] = 100
    v[250:, :] = 100
    v[250:272, _cells(10 - slot / 2):_cells(10 + slot / 2)] = 0
    return OccupancyGrid(v, RES)


def rack_map(width: float = 2.4) -> OccupancyGrid:
    """Racks everywhere but an L of aisles ``width`` wide: east along y = 2 m, then north at x = 20 m."""
    v = np.full((400, 500), 100, np.int8)
    v[_cells(2):_cells(2 + width), _cells(0.5):_cells(20)] = 0
    v[_cells(2):_cells(19.5), _cells(20 - width):_cells(20)] = 0
    v[_cells(2):_cells(5 + width), _cells(20):_cells(24.5)] = 0
    return OccupancyGrid(v, RES)


DOCK_TRAILER_GOAL = Pose(10.0, 12.6, -math.pi / 2)  # the cart's axle 0.1 m into the bay, facing out
DOCK_TRACTOR_GOAL = Pose(10.0, 11.3, -math.pi / 2)  # the tug in front of it with the chain straight


def _reverified(vehicle, grid, result):
    fine = verify(vehicle, grid, result.path, VerifyOptions(step=0.01))
    assert fine.passed, fine.summary()
    return fine


def test_cart_reverses_into_a_bay_with_the_goal_on_the_cart():
    vehicle, grid = agv_with_cart(), dock_map()
    request = PlanRequest(start=Pose(5.0, 6.0, 0.0), goal=DOCK_TRAILER_GOAL, goal_unit="last", allow_reverse=True, time_limit=120.0, sampling=SamplingOptions(max_iterations=3000, max_attempts=3), search=SearchOptions(max_expansions=5000))
    result = plan(grid, vehicle, request)
    assert result.status is PlanStatus.SUCCESS, result.reason
    assert result.statistics.stage == "chain"
    assert result.statistics.expansions > 0 and result.statistics.rollouts > 0
    assert result.report.passed
    fine = _reverified(vehicle, grid, result)
    cart = fine.trajectory.poses[-1, 1]
    assert math.hypot(cart[0] - 10.0, cart[1] - 12.6) <= request.goal_tolerance.position + 0.01
    assert abs(math.remainder(cart[2] + math.pi / 2, 2 * math.pi)) <= request.goal_tolerance.heading + 1e-3
    # it docks backwards: the last stretch is driven in reverse
    assert result.path.segments[-1].direction == -1


def test_dock_bay_stage1_fails_and_the_chain_search_delivers():
    # the tug's own goal in front of the bay: stage 1's Reeds-Shepp paths jack-knife the cart
    vehicle, grid = agv_with_cart(), dock_map()
    request = PlanRequest(start=Pose(5.0, 6.0, 0.0), goal=DOCK_TRACTOR_GOAL, allow_reverse=True, time_limit=300.0, sampling=SamplingOptions(max_iterations=3000, max_attempts=3), search=SearchOptions(max_expansions=20000))
    result = plan(grid, vehicle, request)
    assert result.status is PlanStatus.SUCCESS, result.reason
    assert result.statistics.stage == "chain"
    # jack-knife -> forward only -> no tractor path: stage 1 hands over instead of shrinking discs
    assert len(result.attempts) == 2 and all(a.report is None or not a.report.passed for a in result.attempts)
    assert result.attempts[-1].path is None and "hand over" in result.attempts[-1].repair
    fine = _reverified(vehicle, grid, result)
    tug = fine.trajectory.poses[-1, 0]
    assert math.hypot(tug[0] - DOCK_TRACTOR_GOAL.x, tug[1] - DOCK_TRACTOR_GOAL.y) <= 0.15 + 0.01
    # the cart's body really is in the bay (its rear beyond the wall line y = 12.5 m)
    cart = fine.trajectory.poses[-1, 1]
    assert cart[1] - 0.6 * math.sin(cart[2]) > 12.5 + 0.5


def test_rack_end_that_stage1_clips_is_passed_by_the_chain_search():
    vehicle, grid = load_vehicle("auriga-alpha-like"), rack_map(2.4)
    # seed 3: a first OMPL solution that clips the rack end (stage 1 returns a first solution that verifies)
    request = PlanRequest(start=Pose(6.0, 3.2, 0.0), goal=Pose(18.8, 16.0, math.pi / 2), time_limit=300.0, seed=3,
                          sampling=SamplingOptions(max_iterations=2000, max_attempts=1),
                          search=SearchOptions(max_expansions=20000))
    result = plan(grid, vehicle, request)
    assert result.status is PlanStatus.SUCCESS, result.reason
    assert result.statistics.stage == "chain"
    (attempt,) = result.attempts
    clipped = [v for v in attempt.report.violations if v.kind.value == "unit_obstacle" and v.unit > 0]
    assert clipped, "stage 1 was meant to clip the rack end with a trailer"
    _reverified(vehicle, grid, result)
    end = result.path.end_pose()
    assert (end.x, end.y) == pytest.approx((18.8, 16.0), abs=1e-6)  # an analytic shot reaches it exactly


def test_gap_one_cell_narrower_than_the_narrowest_unit_is_search_exhausted():
    vehicle = agv_with_cart()  # both units 0.7 m wide
    v = np.full((120, 400), 100, np.int8)  # 20 m x 6 m of wall
    v[_cells(2):_cells(3.4), _cells(0.5):_cells(19.5)] = 0  # a 1.4 m corridor along y = 2.7 m
    gap = 0.7 - RES
    v[_cells(2):_cells(3.4), _cells(12):_cells(12.2)] = 100
    v[_cells(2.7 - gap / 2):_cells(2.7 + gap / 2), _cells(12):_cells(12.2)] = 0
    grid = OccupancyGrid(v, RES)
    request = PlanRequest(start=Pose(4.0, 2.7, 0.0), goal=Pose(17.0, 2.7, 0.0), time_limit=300.0, sampling=SamplingOptions(max_iterations=500, max_attempts=2), search=SearchOptions(max_expansions=50000))
    result = plan(grid, vehicle, request)
    assert result.status is PlanStatus.SEARCH_EXHAUSTED, result.reason
    assert "no path at 0.5 m / 7.5° resolution" in result.reason
    assert result.statistics.expansions < 50000  # the open set emptied; the limit did not decide
    assert result.path is None


def test_walled_in_goal_is_exhausted_at_once_with_the_reason():
    vehicle = agv_with_cart()
    grid = dock_map()
    v = grid.values.copy()
    v[_cells(8):_cells(10), _cells(14):_cells(16.5)] = 100
    v[_cells(8.3):_cells(9.7), _cells(14.3):_cells(16.2)] = 0  # a closed room
    grid = OccupancyGrid(v, RES)
    result = plan(grid, vehicle, PlanRequest(start=Pose(5.0, 6.0, 0.0), goal=Pose(15.2, 9.0, 0.0), time_limit=300.0, sampling=SamplingOptions(max_iterations=500)))
    assert result.status is PlanStatus.SEARCH_EXHAUSTED, result.reason
    assert result.attempts == ()  # answered before any planning
    assert result.statistics.total_time < 30.0  # a sanity bound against hangs, not a timing assertion


def test_plan_request_contract():
    with pytest.raises(Exception) as info:
        PlanRequest(start=Pose(0, 0, 0), goal=Pose(1, 0, 0), goal_unit="middle")
    assert info.value.field == "goal_unit"
    with pytest.raises(Exception) as info:
        plan(dock_map(), agv_with_cart(), PlanRequest(start=Pose(5, 6, 0), goal=Pose(8, 6, 0), goal_unit=2))
    assert info.value.field == "goal_unit"
    with pytest.raises(Exception) as info:
        PlanRequest(start=Pose(0, 0, 0), goal=Pose(1, 0, 0), search=SearchOptions(max_expansions=0))
    assert info.value.field == "max_expansions"
    assert PlanStatus.SEARCH_EXHAUSTED.value == "search_exhausted"


_DETERMINISM = textwrap.dedent("""
    import math, sys
    sys.path.insert(0, {root!r}); sys.path.insert(0, {tests!r})
    from test_chainsearch import agv_with_cart, dock_map, DOCK_TRAILER_GOAL
    from planner.search.options import GoalSpec, SearchOptions
    from planner.search.passes import search_chain
    from planner.model.path import Pose
    r = search_chain(dock_map(), agv_with_cart(), Pose(5.0, 6.0, 0.0), None,
                     GoalSpec(1, DOCK_TRAILER_GOAL, 0.15, math.radians(3)), gamma=1.0, allow_reverse=True,
                     step=0.025, options=SearchOptions(max_expansions=5000))
    print(r.status.value, r.expansions, [(s.curvature.hex(), s.direction, s.length.hex()) for s in r.path.segments])
""")


def test_chain_search_is_deterministic_across_processes():
    code = _DETERMINISM.format(root=str(ROOT), tests=str(ROOT / "tests"))
    # the two processes run side by side (independent, each its own hash seed): the wall time of one
    procs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              cwd=ROOT) for _ in range(2)]
    runs = []
    for proc in procs:
        out, err = proc.communicate()
        assert proc.returncode == 0, err
        runs.append(out)
    assert runs[0].startswith("found")
    assert runs[0] == runs[1]


def test_search_alone_reports_the_expansion_limit_as_not_exhausted():
    vehicle, grid = agv_with_cart(), dock_map()
    r = search_chain(grid, vehicle, Pose(5.0, 6.0, 0.0), None,
                     GoalSpec(0, DOCK_TRACTOR_GOAL, 0.15, math.radians(3)), gamma=1.0, allow_reverse=True,
                     step=0.025, options=SearchOptions(max_expansions=16))
    assert r.status is SearchStatus.EXPANSION_LIMIT and r.path is None
    assert r.expansions >= 16 and r.rollouts == 10 * r.expansions


AGV_YAML = """name: agv-cart
tractor: {front: 0.8, rear: 0.3, width: 0.7, hitch_offset: 0.3, max_curvature: 1.0}
trailers:
  - {tongue: 1.0, hitch_offset: 0.0, joint_limit_deg: 80, front: 0.3, rear: 0.6, width: 0.7}
"""


@pytest.mark.parametrize("args,needle", [
    (["--goal-unit", "middle"], "--goal-unit"),
    (["--goal-unit", "3"], "--goal-unit"),
    (["--start-joints", "5,5"], "--start-joints"),
    (["--start-joints", "five"], "--start-joints"),
    (["--max-expansions", "0"], "--max-expansions"),
])
def test_cli_rejects_bad_chain_options_with_one_line(tmp_path, capsys, args, needle):
    from planner.cli.main import main
    from planner.io.mapio import save_map

    save_map(dock_map(), tmp_path / "dock.yaml")
    (tmp_path / "agv.yaml").write_text(AGV_YAML)
    code = main(["plan", "--map", str(tmp_path / "dock.yaml"), "--vehicle", str(tmp_path / "agv.yaml"),
                 "--start", "5,6,0", "--goal", "10,12.6,-90", *args])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and needle in err[0]


def test_cli_docks_the_cart_with_goal_unit_last_and_start_joints(tmp_path, capsys):
    import json

    from planner.cli.main import main
    from planner.io.mapio import save_map

    save_map(dock_map(), tmp_path / "dock.yaml")
    (tmp_path / "agv.yaml").write_text(AGV_YAML)
    out = tmp_path / "plan.json"
    code = main(["plan", "--map", str(tmp_path / "dock.yaml"), "--vehicle", str(tmp_path / "agv.yaml"),
                 "--start", "5,6,0", "--start-joints", "4", "--goal", "10,12.6,-90", "--goal-unit", "last",
                 "--allow-reverse", "--time", "120", "--iterations", "2000", "--max-expansions", "5000",
                 "--out", str(out)])
    text = capsys.readouterr().out
    assert code == 0, text
    assert "chain search:" in text
    data = json.loads(out.read_text())
    assert data["status"] == "success" and data["statistics"]["stage"] == "chain"
    assert data["statistics"]["expansions"] > 0
    assert data["chain"]["joint_angles"][0][0] == pytest.approx(math.radians(4), abs=1e-9)


def _yard_dock(start: Pose, goal: Pose, cap: int, **options):
    """plan() docking the semitrailer's trailer at ``goal`` (stage 2 within ``cap`` expansions), checked at 1 cm,
    and search_chain alone on the same query with ``options`` changed."""
    from planner.chain.steering import steering_limit
    from planner.io.mapio import load_map

    grid = load_map(ROOT / "maps" / "yard.yaml")
    vehicle = instant(load_vehicle("semitrailer"))
    request = PlanRequest(start=start, goal=goal, goal_unit="last", allow_reverse=True, time_limit=300.0, sampling=SamplingOptions(max_iterations=2000, max_attempts=2), search=SearchOptions(max_expansions=cap))
    result = plan(grid, vehicle, request)
    assert result.status is PlanStatus.SUCCESS, result.reason
    assert result.statistics.stage == "chain"
    assert result.statistics.expansions <= cap
    report = _reverified(vehicle, grid, result)
    axle = report.trajectory.poses[-1, 1]
    assert math.hypot(axle[0] - goal.x, axle[1] - goal.y) <= 0.15 + 1e-9
    assert abs((axle[2] - goal.yaw + math.pi) % (2 * math.pi) - math.pi) <= math.radians(3.0) + 1e-9
    assert any(s.direction < 0 for s in result.path.segments)  # it reverses in
    radius = request.radius_margin / steering_limit(vehicle).gamma_max
    return search_chain(grid, vehicle, start, None, GoalSpec(1, goal, 0.15, math.radians(3.0)),
                        gamma=1.0 / radius, allow_reverse=True, step=VerifyOptions().resolved_step(grid),
                        shot_radius=radius, obstacle_clearance=0.10,
                        options=SearchOptions(max_expansions=cap, **options))


def test_semitrailer_reverses_into_a_yard_bay_within_a_few_hundred_expansions():
    """Issue 9's yard manoeuvre: the 16.5 m semitrailer backs its trailer into bay 3 (goal on the trailer).

    Stage 1 has no room for the aligning run-in, so stage 2 must deliver;
    the coarse pass (primitives of a quarter of the vehicle's length) does
    within a few hundred expansions (90 in all, 81 of them coarse, measured),
    where the fine primitives alone do not.
    """
    fine = _yard_dock(Pose(39.0, 34.0, 0.0), Pose(29.0, 45.4, -math.pi / 2), 600, coarse_fraction=0.0)
    assert fine.status is SearchStatus.EXPANSION_LIMIT


def test_coarse_pass_that_exhausts_hands_over_to_the_fine_primitives():
    """A gap narrower than the cart: the coarse pass exhausts, the fine pass runs and exhausts too, and says so."""
    vehicle = agv_with_cart()  # coarse_fraction 1: primitives the length of the vehicle, over 3x the default
    v = np.full((120, 400), 100, np.int8)
    v[_cells(2):_cells(3.4), _cells(0.5):_cells(19.5)] = 0
    gap = 0.7 - RES
    v[_cells(2):_cells(3.4), _cells(12):_cells(12.2)] = 100
    v[_cells(2.7 - gap / 2):_cells(2.7 + gap / 2), _cells(12):_cells(12.2)] = 0
    grid = OccupancyGrid(v, RES)
    goal = GoalSpec(0, Pose(17.0, 2.7, 0.0), 0.15, math.radians(3.0))
    both = search_chain(grid, vehicle, Pose(4.0, 2.7, 0.0), None, goal, gamma=0.95, allow_reverse=False,
                        step=0.025, options=SearchOptions(max_expansions=50000, coarse_fraction=1.0))
    fine = search_chain(grid, vehicle, Pose(4.0, 2.7, 0.0), None, goal, gamma=0.95, allow_reverse=False,
                        step=0.025, options=SearchOptions(max_expansions=50000))
    assert fine.status is SearchStatus.EXHAUSTED and both.status is SearchStatus.EXHAUSTED
    assert f"{vehicle.total_length:.2f} m primitives exhausted" in both.reason
    assert both.expansions > fine.expansions  # the counters add both passes


def test_a_start_closer_than_the_search_margin_but_clear_enough_still_expands():
    """The start chain keeps 0.12 m from a wall, 0.10 m is required: the search must leave it (issue 9)."""
    vehicle = agv_with_cart()
    v = np.zeros((100, 280), np.int8)
    v[50:, :120] = 100  # a wall along x < 6 m, its face y = 2.5 m: the 0.7 m wide chain on y = 2.03 m keeps 0.12 m
    grid = OccupancyGrid(v, RES)
    r = search_chain(grid, vehicle, Pose(3.0, 2.03, 0.0), None, GoalSpec(0, Pose(11.0, 3.0, 0.0), 0.15,
                                                                        math.radians(3)),
                     gamma=0.95, allow_reverse=False, step=0.025, obstacle_clearance=0.10,
                     options=SearchOptions(max_expansions=3000))
    assert r.status is SearchStatus.FOUND, r.reason
    assert r.expansions > 1
    fine = verify(vehicle, grid, r.path, VerifyOptions(step=0.01, obstacle_clearance=0.10))
    assert fine.passed, fine.summary()


@pytest.mark.parametrize("goal,unit", [(Pose(41.0, 45.4, -math.pi / 2), 1), (Pose(41.0, 38.1, -math.pi / 2), 0)])
def test_yard_start_whose_trailer_keeps_less_than_the_search_margin_is_not_exhausted(goal, unit):
    """Issue 9's start (20, 25, 0): its trailer keeps 0.125 m, the sub-sampled check 0.18 m. It was "exhausted
    after 1 expansion"; now every primitive the margin alone rejected is checked again at every node."""
    from planner.chain.steering import steering_limit
    from planner.io.mapio import load_map

    grid = load_map(ROOT / "maps" / "yard.yaml")
    vehicle = load_vehicle("semitrailer")
    radius = 1.05 / steering_limit(vehicle).gamma_max
    r = search_chain(grid, vehicle, Pose(20.0, 25.0, 0.0), None, GoalSpec(unit, goal, 0.15, math.radians(3.0)),
                     gamma=1.0 / radius, allow_reverse=True, step=VerifyOptions().resolved_step(grid),
                     shot_radius=radius, obstacle_clearance=0.10, options=SearchOptions(max_expansions=60))
    assert r.status is SearchStatus.EXPANSION_LIMIT, r.reason


def test_semitrailer_docks_from_issue_9s_start_through_a_set_up_pose():
    """Bay 5 from (20, 25, 0): a forward curve to a set-up pose (pulled past the bay, the chain straight) lets
    the search dock within a few hundred expansions (261 in all, 214 of them coarse, measured); without set-up
    shots 400 are not enough (1,309)."""
    without = _yard_dock(Pose(20.0, 25.0, 0.0), Pose(41.0, 45.4, -math.pi / 2), 400, setups=())
    assert without.status is SearchStatus.EXPANSION_LIMIT


def test_issue_9s_tractor_goal_in_front_of_a_bay_docks_the_trailer_and_shunts():
    """`plan --start 20,25,0 --goal 41,38.1,-90 --allow-reverse` (goal on the tractor, its trailer in bay 5).

    A reversing dock ends with the chain bent, so the tractor cannot stand
    square to the bay straight from a dock; the search docks the trailer
    first (with the chain straight at the goal as its target), then pulls
    forward onto the bay's axis and reverses straight back. Without the shunt
    the same cap is not enough.
    """
    from planner.chain.steering import steering_limit
    from planner.io.mapio import load_map

    grid = load_map(ROOT / "maps" / "yard.yaml")
    vehicle = instant(load_vehicle("semitrailer"))
    start, goal = Pose(20.0, 25.0, 0.0), Pose(41.0, 38.1, -math.pi / 2)
    request = PlanRequest(start=start, goal=goal, allow_reverse=True, time_limit=300.0, sampling=SamplingOptions(max_iterations=1500, max_attempts=1), search=SearchOptions(max_expansions=1000))
    result = plan(grid, vehicle, request)
    assert result.status is PlanStatus.SUCCESS, result.reason
    assert result.statistics.stage == "chain" and "shunt" in result.reason
    fine = _reverified(vehicle, grid, result)
    tractor = fine.trajectory.poses[-1, 0]
    assert math.hypot(tractor[0] - goal.x, tractor[1] - goal.y) <= 0.15 + 1e-9
    assert abs(math.remainder(tractor[2] - goal.yaw, 2 * math.pi)) <= math.radians(3.0) + 1e-9
    assert result.path.segments[-1].direction == -1
    radius = request.radius_margin / steering_limit(vehicle).gamma_max
    direct = search_chain(grid, vehicle, start, None, GoalSpec(0, goal, 0.15, math.radians(3.0)),
                          gamma=1.0 / radius, allow_reverse=True, step=VerifyOptions().resolved_step(grid),
                          shot_radius=radius, obstacle_clearance=0.10,
                          options=SearchOptions(max_expansions=1000, shunts=()))
    assert direct.status is SearchStatus.EXPANSION_LIMIT


def _corridor_off_a_hall() -> OccupancyGrid:
    """A 12 m x 12 m hall (x 0-12 m) with a 4 m wide, 18 m long corridor east of it (x 12-30 m, y 4-8 m)."""
    v = np.full((_cells(12), _cells(30)), 100, np.int8)
    v[_cells(0.5):_cells(11.5), _cells(0.5):_cells(12)] = 0
    v[_cells(4):_cells(8), _cells(12):_cells(29.5)] = 0
    return OccupancyGrid(v, RES)


def test_heading_distance_sends_a_tractor_facing_away_back_to_where_it_can_turn():
    """In a 4 m corridor a 4 m-radius tractor cannot turn round: facing away from its goal it must drive
    back into the hall and return, which the 2-D distance cannot see (issue 9's Nav2 aisles)."""
    grid = _corridor_off_a_hall()
    vehicle = load_vehicle("tugger-train")
    goal = Pose(27.0, 6.0, 0.0)
    d = heading_distance(grid, vehicle, goal, 4.0, 0.5, 48, False)
    flat = passable_distance(grid, (goal.x, goal.y), 0.5, 0.5)
    here = np.array([[20.0, 6.0]])
    toward, away = d(np.array([[20.0, 6.0, 0.0], [20.0, 6.0, math.pi]]))
    # straight on, less the lattice's rounding (a cell diagonal) and its goal region (a cell)
    assert 7.0 - 0.5 * (1.0 + math.sqrt(2.0)) - 1e-9 <= toward <= 7.0 + 1e-9
    # facing west: 8 m back to the hall, a turn there (~2 pi r / 2), and 15 m back east at the least
    assert away >= 8.0 + 15.0 + math.pi * 4.0 - 2.0
    assert away > 3.0 * float(flat(here)[0])
    # deterministic, and the same call gives the same table
    again = heading_distance(grid, vehicle, goal, 4.0, 0.5, 48, False)
    assert np.array_equal(d(np.array([[20.0, 6.0, math.pi]])), again(np.array([[20.0, 6.0, math.pi]])))


def test_heading_distance_is_used_only_for_a_tractor_goal_with_a_radius_of_four_cells():
    """Tighter radii round too coarsely (the AGV maps took 4-8 times the expansions with it)."""
    grid = _corridor_off_a_hall()
    vehicle = load_vehicle("tugger-train")
    tractor = GoalSpec(0, Pose(27.0, 6.0, 0.0), 0.15, math.radians(3.0))
    assert goal_heading_distance(grid, vehicle, tractor, gamma=0.25, allow_reverse=False) is not None
    assert goal_heading_distance(grid, vehicle, tractor, gamma=0.6, allow_reverse=False) is None
    trailer = GoalSpec(1, Pose(27.0, 6.0, 0.0), 0.15, math.radians(3.0))
    assert goal_heading_distance(grid, vehicle, trailer, gamma=0.25, allow_reverse=False) is None


def test_nav2_warehouse_aisle_to_aisle_within_two_hundred_expansions():
    """The Nav2 warehouse's aisle 1 to aisle 2 (tugger train): 158 expansions in all, 120 of them coarse
    (stage 2 alone, as the pipeline calls it; 142 coarse, and the fine pass after them, before the
    heading-aware distance and the coarse pass's seven curvatures)."""
    from planner.chain.steering import steering_limit
    from planner.io.mapio import load_map

    grid = load_map(ROOT / "planner" / "bench" / "maps" / "nav2_bringup" / "warehouse.yaml")
    vehicle = load_vehicle("tugger-train")
    radius = 1.05 / steering_limit(vehicle).gamma_max
    found = search_chain(grid, vehicle, Pose(-5.5, -6.0, math.pi / 2), None,
                         GoalSpec(0, Pose(2.0, -16.0, -math.pi / 2), 0.15, math.radians(3.0)),
                         gamma=1.0 / radius, allow_reverse=False, step=VerifyOptions().resolved_step(grid),
                         shot_radius=radius, obstacle_clearance=0.05,
                         options=SearchOptions(max_expansions=200))
    assert found.status is SearchStatus.FOUND, found.reason
    checked = verify(vehicle, grid, found.path, VerifyOptions(obstacle_clearance=0.05, step=0.01))
    assert checked.passed


def _nav2_warehouse_search(start: Pose, goal: Pose, **options):
    """The Nav2 warehouse with the tugger train, as the pipeline sets up stage 2 (its tractor goal)."""
    from planner.chain.steering import steering_limit
    from planner.io.mapio import load_map

    grid = load_map(ROOT / "planner" / "bench" / "maps" / "nav2_bringup" / "warehouse.yaml")
    vehicle = load_vehicle("tugger-train")
    radius = 1.05 / steering_limit(vehicle).gamma_max
    search = ChainSearch(grid, vehicle, start, None, GoalSpec(0, goal, 0.15, math.radians(3.0)),
                         gamma=1.0 / radius, allow_reverse=False, step=VerifyOptions().resolved_step(grid),
                         shot_radius=radius, obstacle_clearance=0.05, options=SearchOptions(**options))
    return grid, vehicle, search


def test_a_search_stopped_at_counts_goes_on_to_the_path_one_run_finds():
    """A probe stopped at its count is not searched again: resumed, the search makes the same expansions."""
    start, goal = Pose(-5.5, -6.0, math.pi / 2), Pose(2.0, -16.0, -math.pi / 2)
    _, _, whole = _nav2_warehouse_search(start, goal)
    one = whole.run(1000)
    _, _, cut = _nav2_warehouse_search(start, goal)
    first = cut.run(40)
    assert first.status is SearchStatus.EXPANSION_LIMIT and first.path is None
    assert first.expansions >= 40 and not cut.finished
    assert cut.run(100).status is SearchStatus.EXPANSION_LIMIT
    last = cut.run(1000)
    assert last.status is one.status is SearchStatus.FOUND and cut.finished
    assert last.expansions == one.expansions and last.rollouts == one.rollouts
    assert last.path.segments == one.path.segments
    again = cut.run(1)  # an ended search only repeats its answer
    assert again.path.segments == one.path.segments and again.expansions == one.expansions


@pytest.mark.parametrize("start, goal, cap", [
    # query 0 (cross aisle to the far end of aisle 2): 62 expansions in all (48 coarse); with five coarse
    # curvatures and the passes one after the other, the coarse pass found nothing in 7,500
    (Pose(-2.0, 1.5, 0.0), Pose(2.0, -18.0, -math.pi / 2), 200),
    # query 4 (east side to the far end of aisle 1, a 76 m way round two rack ends): 1,606 in all
    # (1,224 coarse); it took 23,342 before the heading-aware distance and the seven coarse curvatures
    (Pose(11.0, -8.0, -math.pi / 2), Pose(-5.5, -18.0, -math.pi / 2), 2000),
])
def test_nav2_warehouse_queries_that_missed_ten_seconds_are_found_within_a_few_thousand_expansions(start, goal, cap):
    grid, vehicle, search = _nav2_warehouse_search(start, goal)
    found = search.run(cap)
    assert found.status is SearchStatus.FOUND, found.reason
    checked = verify(vehicle, grid, found.path, VerifyOptions(obstacle_clearance=0.05, step=0.01))
    assert checked.passed, checked.summary()
    end = checked.trajectory.poses[-1, 0]
    assert math.hypot(end[0] - goal.x, end[1] - goal.y) <= 0.15 + 1e-9
    assert abs(math.remainder(end[2] - goal.yaw, 2 * math.pi)) <= math.radians(3.0) + 1e-9


def test_plan_goes_on_from_its_probe_instead_of_searching_again():
    """The Nav2 warehouse's north corridor: a 700-expansion probe after stage 1's first attempt, then the
    full search; it goes on from the probe, so plan() counts what the search alone makes (758)."""
    from planner.io.mapio import load_map

    start, goal = Pose(2.0, -8.0, math.pi / 2), Pose(0.0, 14.0, 0.0)
    _, _, alone = _nav2_warehouse_search(start, goal)
    expected = alone.run(3000)
    assert expected.status is SearchStatus.FOUND and expected.expansions > 700
    grid = load_map(ROOT / "planner" / "bench" / "maps" / "nav2_bringup" / "warehouse.yaml")
    # smoothing off: the path compared is the search's own (the smoothing pass is tested in test_smoothing.py)
    request = PlanRequest(start=start, goal=goal, time_limit=300.0, verify=VerifyOptions(obstacle_clearance=0.05),
                          sampling=SamplingOptions(max_iterations=1500, max_attempts=3, probe_expansions=700),
                          smoothing=SmoothingOptions(enabled=False))
    result = plan(grid, instant(load_vehicle("tugger-train")), request)
    assert result.status is PlanStatus.SUCCESS, result.reason
    assert result.statistics.stage == "chain" and "probe" not in result.reason.split(";")[0]
    assert result.statistics.expansions == expected.expansions
    assert result.path.segments == expected.path.segments
