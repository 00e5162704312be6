"""The warehouse corner: the scenario that motivates whole-chain verification and repair."""

import json
import math

import pytest
import shapely

from planner import SamplingOptions, SearchOptions
from planner.check.verification import VerifyOptions, ViolationKind, verify
from planner.io.scenarios import QUERIES, build
from planner.model.path import Pose, Segment, TractorPath
from planner.model.vehicle import load_vehicle
from planner.pipeline import PlanRequest, PlanStatus, plan
from planner.sampling.tractor import tractor_path_valid

INNER_CORNER = (16.7, 26.0)  # top of the rack west of aisle 0


@pytest.fixture(scope="module")
def warehouse():
    return build("warehouse")


@pytest.fixture(scope="module")
def tugger():
    return load_vehicle("tugger-train")


def tight_left_turn(radius=4.0):
    """Up the middle of aisle 0, then the tightest left turn into the cross aisle."""
    x = 18.4
    y_turn = 28.0 - radius
    return TractorPath(Pose(x, 14.0, math.pi / 2),
                       (Segment(0.0, 1, y_turn - 14.0), Segment(1 / radius, 1, radius * math.pi / 2),
                        Segment(0.0, 1, 4.0)))


def test_tractor_alone_clears_the_corner_but_a_trailer_does_not(warehouse, tugger, tmp_path):
    path = tight_left_turn()
    assert tractor_path_valid(warehouse, path, tugger.tractor.body, 0.0, 0.025)
    report = verify(tugger, warehouse, path)
    assert not report.passed
    hits = [v for v in report.violations if v.kind is ViolationKind.UNIT_OBSTACLE]
    assert hits and all(v.unit >= 1 for v in hits)          # only trailers hit, never the tractor
    v = hits[0]
    assert v.side == "left"                                   # the inside of a left turn
    assert math.dist(v.obstacle_xy, INNER_CORNER) < 0.3       # at the rack corner
    assert 0.0 < v.s < path.length
    text = v.describe(report.unit_names)
    assert f"trailer {v.unit}" in text and "left" in text and f"s = {v.s:.2f}" in text
    gj = report.to_geojson()
    points = [f for f in gj["features"] if f["properties"].get("violation") == "unit_obstacle"]
    assert points and points[0]["properties"]["name"] == f"trailer {v.unit}"
    trailer_env = next(f for f in gj["features"] if f["properties"].get("name") == f"trailer {v.unit}"
                       and "violation" not in f["properties"])
    assert shapely.geometry.shape(trailer_env["geometry"]).contains(shapely.Point(INNER_CORNER).buffer(0.01))
    # the tractor's envelope stays clear of the corner
    assert not report.envelopes[0].contains(shapely.Point(INNER_CORNER))
    (tmp_path / "envelopes.geojson").write_text(json.dumps(gj))


def test_repair_loop_solves_the_corner(warehouse, tugger):
    start, goal = (Pose(*p) for p in QUERIES["warehouse"][1])
    # an iteration count makes this bit-reproducible: the first tractor path is the naive one. The
    # repair loop is calibrated on this corner at touching clearance; at the default 0.10 m its four
    # stage-1 attempts fall short for seed 0 and the chain search (stage 2) finds the path instead
    # stage 2 when it runs, on a count too; the time limit is only a cap (stage 1 may use half of it, ~9 s here)
    # the probe of the chain search that would follow the first candidate is off: this is about the repairs
    # seed 11: its first solution clips and the repair's second passes (seed 0's first verifies (issue 23); with
    # this round's continuous-curvature fit seed 6's repair found no tractor path and stage 2 took over)
    request = PlanRequest(start=start, goal=goal, seed=11, time_limit=300.0,
                          sampling=SamplingOptions(max_iterations=1500, probe_expansions=0),
                          search=SearchOptions(max_expansions=20000), verify=VerifyOptions(obstacle_clearance=0.0))
    result = plan(warehouse, tugger, request)
    assert result.status is PlanStatus.SUCCESS, result.reason
    first = result.attempts[0]
    assert first.report is not None and not first.report.passed
    assert any(v.kind is ViolationKind.UNIT_OBSTACLE and v.unit >= 1 for v in first.report.violations)
    assert first.repair  # it said what it changed
    assert len(result.attempts) >= 2 and result.attempts[-1].report.passed
    again = verify(tugger, warehouse, result.path, VerifyOptions(step=0.01))
    assert again.passed, again.summary()


def test_probe_after_the_first_clipped_candidate_solves_the_corner(warehouse, tugger):
    # the same corner at the default 0.10 m clearance: the first candidate's cart clips the rack end, and the
    # count-bound chain search that follows it (before any repair) finds the path within its 300 expansions
    start, goal = (Pose(*p) for p in QUERIES["warehouse"][1])
    # seed 1: stage 1 returns a first solution that verifies, as seed 0's now does (issue 23); seed 1's clips
    request = PlanRequest(start=start, goal=goal, seed=1, time_limit=300.0,
                          sampling=SamplingOptions(max_iterations=1500), search=SearchOptions(max_expansions=20000))
    result = plan(warehouse, tugger, request)
    assert result.status is PlanStatus.SUCCESS, result.reason
    assert result.statistics.stage == "chain"
    assert "probe after attempt 1" in result.reason
    (first,) = result.attempts
    assert any(v.kind is ViolationKind.UNIT_OBSTACLE and v.unit >= 1 for v in first.report.violations)
    assert 0 < result.statistics.expansions <= request.sampling.probe_expansions
    again = verify(tugger, warehouse, result.path, VerifyOptions(step=0.01))
    assert again.passed, again.summary()


def test_cli_verify_exit_1_names_the_trailer(tmp_path, capsys):
    from planner.cli.main import main
    from planner.io.pathio import path_to_dict

    path_file = tmp_path / "tight.json"
    path_file.write_text(json.dumps(path_to_dict(tight_left_turn())))
    geojson = tmp_path / "env.geojson"
    code = main(["verify", "--map", "maps/warehouse.yaml", "--vehicle", "tugger-train", str(path_file),
                 "--geojson", str(geojson)])
    out = capsys.readouterr().out
    assert code == 1
    assert "FAIL" in out and "trailer" in out and "obstacle on its left" in out
    assert json.loads(geojson.read_text())["type"] == "FeatureCollection"
