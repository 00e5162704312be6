"""The benchmark world for multi-trailer reversing: committed files, and a known answer for every query."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from benchmarks import bench_reversing, reversing_world
from planner.io.mapio import load_map
from planner.model.path import Pose

WORLD = reversing_world.WORLD_DIR


@pytest.fixture(scope="module")
def grids():
    return {name: build() for name, build in reversing_world.MAPS.items()}


@pytest.fixture(scope="module")
def scenarios():
    return {s.name: s for s in bench_reversing.load_world()}


@pytest.mark.parametrize("name", sorted(reversing_world.MAPS))
def test_committed_maps_are_what_the_generator_draws(grids, name):
    committed = load_map(WORLD / f"{name}.yaml")
    assert np.array_equal(committed.values, grids[name].values)
    assert committed.resolution == grids[name].resolution


def test_the_world_has_the_doors_slots_and_queries_the_issue_asks_for(scenarios):
    counts = {name: len(s.queries) for name, s in scenarios.items()}
    assert counts == {"docking-yard-2trailer": 4, "docking-hall-agv-2-carts": 4, "docking-hall-2trailer-robot": 3,
                      "parking-yard-de-agt": 3}
    assert len(reversing_world.YARD_DOORS_X) >= 4
    assert {s.vehicle for s in scenarios.values()} == {"general-2-trailer", "agv-2-carts", "auriga-alpha-like",
                                                      "de-agt-3-trailer"}
    for s in scenarios.values():
        assert s.request["allow_reverse"] is True and len(s.seeds) == 5 and s.time_limit == 20.0
        for q in s.queries:
            assert q.goal_unit == "last" and q.start_joints is not None
            assert max(abs(a) for a in q.start_joints) > math.radians(2.0)  # bent: the chain has just turned


def _sets_by_stem():
    return {stem: (map_name, vehicle, pullouts)
            for stem, _, map_name, vehicle, pullouts in reversing_world.query_sets()}


@pytest.mark.parametrize("stem", [s[0] for s in reversing_world.query_sets()])
def test_each_query_is_the_end_of_its_pull_out_and_the_pull_out_reversed_docks_it(grids, scenarios, stem):
    map_name, vehicle, pullouts = _sets_by_stem()[stem]
    scenario = scenarios[stem]
    for pullout, q in zip(pullouts, scenario.queries, strict=True):
        grid = grids[map_name]
        assert reversing_world.check_pullout(vehicle, grid, pullout).passed, pullout.label
        made = reversing_world.make_query(vehicle, pullout)
        # the file says what the simulation gave (poses to 1 um, joints to 1e-9 deg)
        np.testing.assert_allclose(q.start, made.start.as_array(), atol=2e-6)
        np.testing.assert_allclose(q.start_joints, made.start_joints, atol=1e-10)
        np.testing.assert_allclose(q.goal, made.goal.as_array(), atol=2e-6)
        # the known answer, from the file's own start and joints: the whole chain passes and docks
        answer = reversing_world.Query(q.label, Pose(*q.start), tuple(q.start_joints), Pose(*q.goal),
                                       made.reverse_path)
        report = reversing_world.reversed_pullout(vehicle, grid, answer)
        assert report.passed, (q.label, report.violations[0].describe(report.unit_names) if report.violations else "")
        last = report.trajectory.poses[-1, -1]
        assert math.hypot(last[0] - q.goal[0], last[1] - q.goal[1]) < 1e-3
        assert abs(math.remainder(last[2] - q.goal[2], 2 * math.pi)) < 1e-3
        assert np.all(np.abs(report.trajectory.joint_angles[-1]) < 1e-3)  # docked straight


def test_a_run_request_carries_the_query_and_the_table_counts_docked_runs(scenarios):
    s = scenarios["docking-yard-2trailer"]
    q = s.queries[1]
    request = bench_reversing.request_for(s, q, seed=3, time_limit=20.0)
    assert request.allow_reverse and request.goal_unit == "last" and request.seed == 3
    assert request.verify.initial_joint_angles == pytest.approx(q.start_joints, abs=0)
    assert request.verify.obstacle_clearance == reversing_world.CLEARANCE
    runs = [("success", 1.0, 0.5, 10), ("no_path", 20.0, 9.0, 900), ("success", 3.0, 2.5, 30)]
    records = [{"scenario": "a", "query": 0, "label": "door", "seed": k, "status": st, "docked": st == "success",
                "time": t, "cpu": c, "expansions": e} for k, (st, t, c, e) in enumerate(runs)]
    text = bench_reversing.table(records)
    row = text.splitlines()[1]
    assert "2/3" in row and " 3.00 " in row and " 2.50 " in row and " 30" in row and "no_path, success" in row
    assert text.splitlines()[-2].startswith("all")
    assert text.splitlines()[-1] == "CPU seconds: 12.0 in all, 9.00 the longest run"


@pytest.mark.slow
def test_benchmark_statistics_every_query_five_seeds(capsys):
    # the statistical run (minutes): every query x 5 seeds at 20 s; prints the table the README quotes
    assert bench_reversing.main(["--seeds", "5", "--time-limit", "20"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[-2].startswith("all")


def test_the_recheck_measures_the_goal_units_miss_on_the_replay():
    from planner.chain.kinematics import simulate
    from planner.model.path import Segment, TractorPath
    from planner.model.vehicle import load_vehicle

    vehicle = load_vehicle("general-2-trailer")
    traj = simulate(vehicle, TractorPath(Pose(0.0, 0.0, 0.0), (Segment(0.0, 1, 20.0),)), step=0.01)
    last = traj.poses[-1, -1]
    # 0.3 m to the side and 4 deg off: a plan that ends so is not docked, whatever its own check said
    dist, heading = bench_reversing.goal_error(traj, 2, Pose(last[0], last[1] + 0.3, math.radians(4.0)))
    assert dist == pytest.approx(0.3) and heading == pytest.approx(math.radians(4.0))
    assert bench_reversing.goal_error(traj, 0, Pose(*traj.poses[-1, 0])) == (0.0, 0.0)


_TWO_PROCESS_SCRIPT = """
import json, sys
from benchmarks import bench_reversing
from planner import load_any, load_vehicle, plan
from planner.io.pathio import path_to_dict
s = {s.name: s for s in bench_reversing.load_world()}["docking-hall-agv-2-carts"]
request = bench_reversing.request_for(s, s.queries[1], seed=0, time_limit=300.0, max_iterations=300, max_attempts=1,
                                      max_expansions=3000)
result = plan(load_any(s.map), load_vehicle(s.vehicle), request)
json.dump({"status": result.status.value, "segments": path_to_dict(result.path)["segments"]}, sys.stdout)
"""


def test_a_two_trailer_dock_gives_the_same_path_in_two_processes():
    """Issue 22's acceptance: the same query, planned in two fresh interpreters, gives the same segments."""
    import json
    import os
    import subprocess
    import sys

    root = Path(__file__).resolve().parent.parent
    env = dict(os.environ, PYTHONPATH=str(root), PYTHONHASHSEED="random")
    outs = [subprocess.run([sys.executable, "-c", _TWO_PROCESS_SCRIPT], cwd=root, env=env, capture_output=True,
                           text=True, check=True, timeout=600).stdout for _ in range(2)]
    first, second = (json.loads(o) for o in outs)
    assert first["status"] == "success" and first["segments"]
    assert any(sg["direction"] < 0 for sg in first["segments"])
    assert first == second


def test_the_recheck_refines_a_one_cm_replay_that_has_not_converged():
    """A 25 m reverse of DE-AGT's three 2 m trailers: at 1 cm the replay ends 0.3 m off the converged one."""
    from planner import PlanRequest
    from planner.chain.kinematics import simulate
    from planner.model.grid import OccupancyGrid
    from planner.model.path import TractorPath
    from planner.model.vehicle import load_vehicle
    from planner.search.dock import reverse_dock_shot

    vehicle = load_vehicle("de-agt-3-trailer")
    joints = np.array([0.02, 0.0, -0.02])
    yaws = -math.pi / 2 + 0.02 - np.concatenate([[0.0], np.cumsum(joints[::-1])])[::-1]  # units 0..3
    x, y = 1.0, -25.0
    for i in range(2, -1, -1):  # from the last axle forward along the tongues (hitches on the axles)
        x, y = x + 2.0 * math.cos(yaws[i + 1]), y + 2.0 * math.sin(yaws[i + 1])
    state = np.concatenate([[x, y, yaws[0]], joints])
    segs = reverse_dock_shot(vehicle, state, Pose(0.0, 0.0, -math.pi / 2), gamma=0.285, step=0.05, max_length=100.0,
                             stop_unit=3)
    assert segs is not None
    path = TractorPath(Pose(*state[:3]), segs)
    fine = simulate(vehicle, path, step=0.001, initial_joint_angles=joints).poses[-1, -1]
    coarse = simulate(vehicle, path, step=0.01, initial_joint_angles=joints).poses[-1, -1]
    assert math.dist(coarse[:2], fine[:2]) > 0.1  # the case: 1 cm is not enough here
    grid = OccupancyGrid(np.zeros((400, 400), np.int8), 0.25, origin=(-50.0, -50.0, 0.0))
    request = PlanRequest.from_flat(start=Pose(*state[:3]), goal=Pose(0.0, 0.0, -math.pi / 2),
                                    initial_joint_angles=tuple(joints))
    report, step = bench_reversing.recheck(vehicle, grid, path, request)
    assert step < 0.01
    assert math.dist(report.trajectory.poses[-1, -1, :2], fine[:2]) < 0.05


@pytest.mark.stepped_path("two trailers reversed into a slot: the rate-limited reverse law loses this chain, so "
                          "neither the re-driven dock nor the continuous retry makes it continuous")
def test_robot_slot_3_docks_and_ends_within_the_tolerance_on_every_replay_that_judges_it():
    """The search judges a reversed chain's end where verification's replays put it (issue 22).

    The robot's last trailer reached slot 3 at 2.97° of the 3° tolerance on the search's own replay, and
    verification's converged replay put it at 3.02°: the plan failed verification. Now the search goes on to
    a path whose end passes verification and the 1 cm re-check alike.
    """
    from planner import load_any, load_vehicle, plan

    s = {s.name: s for s in bench_reversing.load_world()}["docking-hall-2trailer-robot"]
    vehicle, grid = load_vehicle(s.vehicle), load_any(s.map)
    request = bench_reversing.request_for(s, s.queries[2], seed=0, time_limit=300.0, max_iterations=300,
                                          max_attempts=1, max_expansions=3000)
    result = plan(grid, vehicle, request)
    assert result.ok, result.reason
    assert result.statistics.stage == "chain"
    tol = request.goal_tolerance
    for report in (result.report, bench_reversing.recheck(vehicle, grid, result.path, request)[0]):
        assert report.passed
        miss, turn = bench_reversing.goal_error(report.trajectory, vehicle.n_trailers, request.goal)
        assert miss <= tol.position and turn <= tol.heading


def test_verify_rechecks_a_two_cart_dock_from_the_start_joints_its_file_records(tmp_path, capsys):
    """Issue 22's acceptance: ``verify`` re-checks a reversing plan of two trailers from its recorded bent start.

    The plan (``plan --start-joints``, the AGV's two carts backed into slot 2) writes its start joints into its
    file; ``verify`` on that file alone starts from them and sees the chain the plan saw; from a straight chain
    the same tractor path is another motion.
    """
    import json

    from planner.check.verification import verify
    from planner.cli.main import main
    from planner.io.pathio import load_path
    from planner.model.path import TractorPath
    from planner.model.vehicle import load_vehicle

    s = {s.name: s for s in bench_reversing.load_world()}["docking-hall-agv-2-carts"]
    q = s.queries[1]
    out = tmp_path / "dock.json"
    joints_deg = ",".join(f"{math.degrees(a):.9f}" for a in q.start_joints)
    fmt = "{:.6f},{:.6f},{:.9f}"
    assert main(["plan", "--map", s.map, "--vehicle", s.vehicle, "--start", fmt.format(*q.start[:2],
                 math.degrees(q.start[2])), "--goal", fmt.format(*q.goal[:2], math.degrees(q.goal[2])),
                 "--goal-unit", "last", "--allow-reverse", "--clearance", str(reversing_world.CLEARANCE),
                 f"--start-joints={joints_deg}", "--iterations", "300", "--max-expansions", "3000", "--time", "300",
                 "--out", str(out)]) == 0, capsys.readouterr()
    planned = json.loads(out.read_text())
    assert any(sg["direction"] < 0 for sg in planned["segments"])
    capsys.readouterr()
    assert main(["verify", "--map", s.map, "--vehicle", s.vehicle, str(out), "--clearance",
                 str(reversing_world.CLEARANCE), "--json"]) == 0, capsys.readouterr()
    report = json.loads(capsys.readouterr().out)
    assert report["passed"]
    assert report["options"]["initial_joint_angles"] == pytest.approx(list(q.start_joints), abs=1e-9)
    assert report["peak_joint_angles_deg"] == pytest.approx(planned["report"]["peak_joint_angles_deg"], abs=1e-9)
    vehicle, grid = load_vehicle(s.vehicle), load_map(s.map)
    path = load_path(out)
    recorded_end = np.asarray(planned["chain"]["unit_poses"][-1])
    np.testing.assert_allclose(verify(vehicle, grid, path).trajectory.poses[-1], recorded_end, atol=1e-6)
    straight = verify(vehicle, grid, TractorPath(path.start, path.segments))
    assert np.hypot(*(straight.trajectory.poses[-1, -1, :2] - recorded_end[-1, :2])) > 0.1


def test_a_tractor_goal_in_front_of_a_slot_docks_two_carts_and_shunts():
    """The shunt reverses the last cart onto the slot's axis (it steered the first one's pose, the last only
    for one trailer, so a chain of two never shunted: 'no shunt brought the tractor to its goal')."""
    from planner import PlanRequest, load_any, load_vehicle, plan
    from planner.search.dock import straight_chain_tractor_pose

    s = {s.name: s for s in bench_reversing.load_world()}["docking-hall-agv-2-carts"]
    vehicle, grid = load_vehicle(s.vehicle), load_any(s.map)
    q = s.queries[1]
    goal = straight_chain_tractor_pose(vehicle, 2, Pose(*q.goal))  # the tractor square to slot 2, carts in it
    request = PlanRequest.from_flat(start=Pose(*q.start), goal=goal, goal_unit="tractor", seed=0, time_limit=300.0,
                                    initial_joint_angles=tuple(q.start_joints), max_iterations=300, max_attempts=1,
                                    max_expansions=3000, **dict(s.request))
    result = plan(grid, vehicle, request)
    assert result.ok, result.reason
    assert result.statistics.stage == "chain" and "shunt" in result.reason
    report, _ = bench_reversing.recheck(vehicle, grid, result.path, request)
    assert report.passed
    miss, turn = bench_reversing.goal_error(report.trajectory, 0, goal)
    assert miss <= request.goal_tolerance.position and turn <= request.goal_tolerance.heading
