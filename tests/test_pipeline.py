import json
import math
import subprocess
import sys
import time

import numpy as np
import pytest

from planner import SamplingOptions
from planner.check.verification import VerifyOptions, verify
from planner.cli.main import main
from planner.errors import ConfigError
from planner.io.mapio import save_map
from planner.model.grid import OccupancyGrid
from planner.model.path import Pose
from planner.pipeline import PlanRequest, PlanStatus, plan


def yard(walled_goal=False):
    """40 m x 30 m at 0.1 m with one wall; optionally a walled-in pocket around (35, 25)."""
    values = np.zeros((300, 400), np.int8)
    values[100:300, 180:200] = 100
    if walled_goal:
        values[200:300, 300:310] = 100
        values[200:210, 300:400] = 100
    return OccupancyGrid(values=values, resolution=0.1)


START = Pose(12.0, 5.0, 0.0)
# runs end on counts, so the outcome does not depend on the machine's load; the time limit is only a cap
BOUNDED = {"max_iterations": 1000, "max_expansions": 20000, "time_limit": 300.0}
GOAL = Pose(30.0, 22.0, math.pi / 2)


def test_plan_returns_a_verified_path(auriga):
    grid = yard()
    result = plan(grid, auriga, PlanRequest.from_flat(start=START, goal=GOAL, seed=3, **BOUNDED))
    assert result.status is PlanStatus.SUCCESS, result.reason
    assert result.report.passed
    # independent re-check at a finer step
    again = verify(auriga, grid, result.path, VerifyOptions(step=0.01))
    assert again.passed, again.summary()
    end = result.path.end_pose()
    assert (end.x, end.y) == pytest.approx((GOAL.x, GOAL.y), abs=1e-6)
    assert all(abs(s.curvature) <= 1 / result.turning_radius + 1e-9 for s in result.path.segments)
    assert all(s.direction == 1 for s in result.path.segments)
    assert result.trajectory.speed[0] == 0 and result.trajectory.speed[-1] == 0
    assert result.joint_angles_at_goal.shape == (2,)


@pytest.mark.parametrize("start,goal,status", [
    (Pose(18.5, 15.0, 0.0), GOAL, PlanStatus.INVALID_START),      # in the wall
    (START, Pose(18.5, 15.0, 0.0), PlanStatus.INVALID_GOAL),
    (Pose(-5.0, 5.0, 0.0), GOAL, PlanStatus.START_OUTSIDE_MAP),
    (START, Pose(50.0, 5.0, 0.0), PlanStatus.GOAL_OUTSIDE_MAP),
    (Pose(2.0, 5.0, 0.0), GOAL, PlanStatus.INVALID_START),        # the trailers stick out of the map
])
def test_bad_start_and_goal_statuses(auriga, start, goal, status):
    result = plan(yard(), auriga, PlanRequest(start=start, goal=goal, time_limit=1.0))
    assert result.status is status, result.reason
    assert result.path is None and not result.ok
    assert result.reason


def test_unreachable_goal_gives_no_path_within_budget(auriga):
    # without the chain search, a walled-in goal is only "not found in the budget"
    grid = yard(walled_goal=True)
    t = time.perf_counter()
    result = plan(grid, auriga, PlanRequest(start=START, goal=Pose(36.0, 26.0, 0.0), time_limit=1.0,
                                            chain_search=False))
    elapsed = time.perf_counter() - t
    assert result.status is PlanStatus.NO_PATH, result.reason
    assert result.path is None
    assert elapsed < 1.0 + 30.0  # a guard against hanging, loose enough for any load


def test_no_path_reason_names_the_iteration_count_that_stopped_it(auriga):
    # every attempt ends at max_iterations long before the cap: the reason must say so, not quote the 300 s
    result = plan(yard(walled_goal=True), auriga, PlanRequest(start=START, goal=Pose(36.0, 26.0, 0.0), time_limit=300.0, chain_search=False, sampling=SamplingOptions(max_iterations=50, max_attempts=3)))
    assert result.status is PlanStatus.NO_PATH, result.reason
    assert result.reason.startswith("no tractor path in 3 attempt(s), each stopped at max_iterations 50 ("), \
        result.reason
    assert "300" not in result.reason and "budget" not in result.reason


@pytest.mark.parametrize("counted,stage2,expected", [
    ([True, True], False, "no tractor path in 2 attempt(s), each stopped at max_iterations 7 (1.50 s)"),
    ([True], False, "no tractor path before the 9 s time budget ran out (1 attempt(s), 1.50 s; 1 stopped at "
                    "max_iterations 7)"),
    ([True, False], True, "no tractor path before stage 1's 4.50 s share of the 9 s time budget ran out "
                          "(2 attempt(s), 1.50 s; 1 stopped at max_iterations 7)"),
    ([False, True], False, "no tractor path in 2 attempt(s) (1.50 s): 1 stopped at max_iterations 7, 1 at their "
                           "share of the 9 s time budget"),
    ([], True, "no tractor path before stage 1's 4.50 s share of the 9 s time budget ran out (0 attempt(s), "
               "1.50 s)"),
])
def test_no_path_reason_says_whether_counts_or_the_clock_stopped_stage_1(counted, stage2, expected):
    from planner.pipeline import _no_tractor_path

    request = PlanRequest(start=START, goal=GOAL, time_limit=9.0, sampling=SamplingOptions(max_iterations=7))
    assert _no_tractor_path(request, counted, 2, 4.5, stage2, 1.5) == expected


def test_walled_in_goal_is_search_exhausted_before_any_planning(auriga):
    # with it, the goal's unit cannot get out even as a disc: a real "no", with no attempt spent
    result = plan(yard(walled_goal=True), auriga, PlanRequest(start=START, goal=Pose(36.0, 26.0, 0.0),
                                                              time_limit=30.0))
    assert result.status is PlanStatus.SEARCH_EXHAUSTED, result.reason
    assert "cannot get from its start to its goal" in result.reason
    assert result.attempts == () and result.path is None


@pytest.mark.parametrize("kwargs,field", [
    ({"time_limit": 0.0}, "time_limit"),
    ({"time_limit": -1.0}, "time_limit"),
    ({"radius_margin": 0.5}, "radius_margin"),
    ({"seed": -1}, "seed"),
    ({"max_attempts": 0}, "max_attempts"),
    ({"probe_expansions": -1}, "probe_expansions"),
    ({"probe_expansions": 1.5}, "probe_expansions"),
    ({"probe_expansions": True}, "probe_expansions"),
])
def test_bad_requests_raise_config_errors(kwargs, field):
    with pytest.raises(ConfigError) as info:
        PlanRequest.from_flat(start=START, goal=GOAL, **kwargs)
    assert info.value.field == field


def test_unknown_planner(auriga):
    with pytest.raises(ConfigError) as info:
        plan(yard(), auriga, PlanRequest(start=START, goal=GOAL, sampling=SamplingOptions(planner="prm")))
    assert info.value.field == "planner"


def test_align_arrives_straight(auriga):
    grid = yard()
    request = PlanRequest.from_flat(start=START, goal=GOAL, seed=2, align=True, **BOUNDED)
    result = plan(grid, auriga, request)
    assert result.ok, result.reason
    assert np.all(np.abs(result.joint_angles_at_goal) <= request.goal_tolerance.align)
    assert result.path.segments[-1].curvature == 0.0


_SCRIPT = """
import json, math, numpy as np
from planner.model.grid import OccupancyGrid
from planner.pipeline import PlanRequest, plan
from planner.model.path import Pose
from planner.model.vehicle import load_vehicle
values = np.zeros((300, 400), np.int8); values[100:300, 180:200] = 100
grid = OccupancyGrid(values=values, resolution=0.1)
r = plan(grid, load_vehicle("tugger-train"), PlanRequest(start=Pose(12, 5, 0), goal=Pose(30, 22, math.pi / 2),
         seed=7, time_limit=30.0, max_iterations=3000))
print(json.dumps([[s.curvature, s.direction, s.length] for s in r.path.segments]))
"""


def test_same_seed_same_path_in_two_processes():
    # the two processes run side by side (independent, each its own hash seed): the wall time of one
    procs = [subprocess.Popen([sys.executable, "-c", _SCRIPT], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for _ in range(2)]
    outs = []
    for proc in procs:
        out, err = proc.communicate()
        assert proc.returncode == 0, err
        outs.append(out)
    assert outs[0] == outs[1]
    assert json.loads(outs[0])


def test_cli_plan_exit_codes_and_outputs(tmp_path, capsys):
    yaml_path = save_map(yard(), tmp_path / "yard.yaml")
    out = tmp_path / "plan.json"
    code = main(["plan", "--map", str(yaml_path), "--vehicle", "auriga-alpha-like", "--start", "12,5,0",
                 "--goal", "30,22,90", "--iterations", "1000", "--max-expansions", "20000", "--time", "300",
                 "--out", str(out), "--csv", str(tmp_path / "p.csv"),
                 "--geojson", str(tmp_path / "e.geojson")])
    assert code == 0, capsys.readouterr()
    data = json.loads(out.read_text())
    assert data["status"] == "success" and data["segments"] and data["report"]["passed"]
    assert data["provenance"]["config"]["request"]["seed"] == 0
    assert len(data["chain"]["unit_poses"][0]) == 3
    # the written path verifies again through the CLI
    assert main(["verify", "--map", str(yaml_path), "--vehicle", "auriga-alpha-like", str(out)]) == 0
    capsys.readouterr()
    # a goal in the wall: no path, exit 1; malformed pose: exit 2, one line
    assert main(["plan", "--map", str(yaml_path), "--vehicle", "auriga-alpha-like", "--start", "12,5,0",
                 "--goal", "18.5,15,0", "--time", "1"]) == 1
    capsys.readouterr()
    assert main(["plan", "--map", str(yaml_path), "--vehicle", "auriga-alpha-like", "--start", "12,5",
                 "--goal", "30,22,90"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--start" in err
    for bad in (["--time", "0"], ["--planner", "prm"], ["--seed", "-3"]):
        assert main(["plan", "--map", str(yaml_path), "--vehicle", "auriga-alpha-like", "--start", "12,5,0",
                     "--goal", "30,22,90", *bad]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1


def test_an_exhausted_probe_is_the_answer_and_is_not_searched_again():
    # a 1.4 m corridor closed by a gap one cell narrower than the 0.7 m units: stage 1 finds no tractor
    # path, the probe empties its open set, and that (deterministic) answer stands without a second search
    from planner.model.vehicle import Body, Tractor, Trailer, Vehicle

    res = 0.05
    cart = Vehicle("agv-with-cart", Tractor(Body(0.45, 0.45, 0.7), hitch_offset=-0.45, max_curvature=2.0),
                   (Trailer(1.2, math.radians(60.0), Body(0.6, 0.6, 0.7), hitch_offset=0.0),))
    cells = np.full((120, 400), 100, np.int8)
    cells[40:68, 10:390] = 0  # y 2.0-3.4 m, x 0.5-19.5 m
    gap = 0.7 - res
    cells[40:68, 240:244] = 100
    cells[round((2.7 - gap / 2) / res):round((2.7 + gap / 2) / res), 240:244] = 0
    grid = OccupancyGrid(cells, res)
    common = dict(start=Pose(4.0, 2.7, 0.0), goal=Pose(17.0, 2.7, 0.0), time_limit=300.0, max_iterations=500,
                  max_attempts=2, max_expansions=50000)
    stages: list[str] = []
    probed = plan(grid, cart, PlanRequest.from_flat(**common), progress=lambda p: stages.append(p.stage))
    alone = plan(grid, cart, PlanRequest.from_flat(**common, sampling=SamplingOptions(probe_expansions=0)))
    for result in (probed, alone):
        assert result.status is PlanStatus.SEARCH_EXHAUSTED, result.reason
        assert result.path is None
    assert stages.count("chain search (probe)") == 1 and "chain search" not in stages
    assert probed.statistics.expansions == alone.statistics.expansions <= probed.request.sampling.probe_expansions
