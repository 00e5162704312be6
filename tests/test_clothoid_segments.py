"""Clothoid segments in the path format (issue 21 item 2): a Segment's curvature_end, through every reader
and writer, verify and the recordings; a path without one is written as it always was."""

import json
import math

import numpy as np
import pytest
from scipy.special import fresnel

from planner.chain.kinematics import simulate
from planner.check.verification import VerifyOptions, verify
from planner.cli.main import main
from planner.errors import PathError
from planner.io.navpath import load_nav_path, nav_path_dict, write_nav_path
from planner.io.pathio import load_path, path_from_dict, path_to_dict, samples_csv
from planner.model.grid import OccupancyGrid
from planner.model.path import Pose, Segment, TractorPath
from planner.model.vehicle import load_vehicle

SIGMA = 0.05  # 1/m^2
UP = 0.4 / SIGMA  # a clothoid from straight to 0.4 1/m is 8 m long


def clothoid_path(start=(1.0, 2.0, 0.3)) -> TractorPath:
    """Straight, clothoid up to 0.4 1/m, arc, clothoid back to straight, straight."""
    return TractorPath(Pose(*start), (Segment(0.0, 1, 3.0), Segment(0.0, 1, UP, curvature_end=0.4),
                                      Segment(0.4, 1, 2.0), Segment(0.4, 1, UP, curvature_end=0.0),
                                      Segment(0.0, 1, 3.0)))


def fresnel_point(s: float) -> np.ndarray:
    """The clothoid from straight with sharpness SIGMA, at arc length s, from the origin heading 0."""
    z = s * math.sqrt(SIGMA / math.pi)
    s_f, c_f = fresnel(z)
    return math.sqrt(math.pi / SIGMA) * np.array([c_f, s_f])


def test_a_clothoid_segment_follows_the_fresnel_form():
    path = TractorPath(Pose(0, 0, 0), (Segment(0.0, 1, UP, curvature_end=0.4),))
    nodes = path.nodes(0.1)
    for s, pose, k in zip(nodes.s, nodes.poses, nodes.curvature):
        assert pose[:2] == pytest.approx(fresnel_point(s), abs=1e-12)
        assert pose[2] == pytest.approx(SIGMA * s * s / 2, abs=1e-12)
        assert k == pytest.approx(SIGMA * s, abs=1e-12)
    end = path.end_pose()
    assert [end.x, end.y] == pytest.approx(fresnel_point(UP).tolist(), abs=1e-12)


def test_curvature_is_continuous_through_the_joins_and_sharpness_stated():
    path = clothoid_path()
    assert path.segments[1].sharpness == pytest.approx(SIGMA) and path.segments[3].sharpness == pytest.approx(-SIGMA)
    assert path.max_abs_curvature == pytest.approx(0.4)
    nodes = path.nodes(0.05)
    joins = np.flatnonzero(np.diff(nodes.s) == 0.0)
    assert len(joins) == 4
    assert np.allclose(nodes.curvature[joins], nodes.curvature[joins + 1], atol=1e-12)
    assert np.max(np.abs(np.diff(nodes.curvature))) <= SIGMA * 0.05 + 1e-12


def test_equal_end_curvature_is_the_arc_and_an_arc_reads_as_before():
    assert Segment(0.2, 1, 3.0, curvature_end=0.2) == Segment(0.2, 1, 3.0)
    assert Segment(0.2, 1, 3.0, curvature_end=0.2).curvature_end is None
    assert repr(Segment(0.2, 1, 3.0)) == "Segment(curvature=0.2, direction=1, length=3.0)"
    assert "curvature_end=0.1" in repr(Segment(0.2, 1, 3.0, curvature_end=0.1))


def test_json_round_trip_and_arcs_written_as_before(tmp_path):
    path = clothoid_path()
    data = path_to_dict(path)
    assert data["segments"][1] == {"curvature": 0.0, "direction": 1, "length": UP, "curvature_end": 0.4}
    assert "curvature_end" not in data["segments"][2]
    file = tmp_path / "p.json"
    file.write_text(json.dumps(data))
    back = load_path(file)
    assert back == path
    arcs = TractorPath(Pose(0, 0, 0), (Segment(0.1, 1, 2.0), Segment(0.0, -1, 1.0)))
    assert json.dumps(path_to_dict(arcs)) == (
        '{"format": "trailer-planner/path", "version": 1, "start": {"x": 0.0, "y": 0.0, "yaw": 0.0}, '
        '"segments": [{"curvature": 0.1, "direction": 1, "length": 2.0}, '
        '{"curvature": 0.0, "direction": -1, "length": 1.0}]}')


@pytest.mark.parametrize("value", [2000.0, -1e4, float("nan"), "steep", True])
def test_bad_curvature_end_names_the_field(value):
    data = path_to_dict(clothoid_path())
    data["segments"][3]["curvature_end"] = value
    with pytest.raises(PathError) as info:
        path_from_dict(data, source="p.json")
    assert info.value.field == "segments[3].curvature_end"
    with pytest.raises(PathError, match="segment.curvature_end"):
        Segment(0.0, 1, 1.0, curvature_end=value)


def test_cli_verify_of_a_bad_curvature_end_is_one_line_exit_2(tmp_path, capsys):
    data = path_to_dict(clothoid_path())
    data["segments"][1]["curvature_end"] = 5000.0
    file = tmp_path / "bad.json"
    file.write_text(json.dumps(data))
    code = main(["verify", "--vehicle", "auriga-alpha-like", str(file), "--map", "maps/warehouse.yaml"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "segments[1].curvature_end" in err


def test_csv_and_nav_path_carry_the_clothoid(tmp_path):
    vehicle = load_vehicle("tugger-train")
    path = clothoid_path()
    traj = simulate(vehicle, path, step=0.05)
    text = samples_csv(traj)
    rows = [line.split(",") for line in text.splitlines()]
    k = [float(r[rows[0].index("curvature")]) for r in rows[1:]]
    assert max(k) == pytest.approx(0.4, abs=1e-6)
    assert len({round(v, 6) for v in k}) > 100  # a ramp, not two levels
    message = nav_path_dict(path, step=0.05)
    xy = np.array([[p["pose"]["position"]["x"], p["pose"]["position"]["y"]] for p in message["poses"]])
    nodes = path.nodes(0.05)
    keep = np.concatenate([[True], np.diff(nodes.s) > 1e-12])
    assert np.allclose(xy, nodes.poses[keep, :2], atol=1e-12)
    write_nav_path(tmp_path / "p.yaml", path, step=0.05)
    back = load_nav_path(tmp_path / "p.yaml")
    assert back.end_pose().x == pytest.approx(path.end_pose().x, abs=1e-9)


def test_verify_checks_the_chain_along_the_clothoid_and_warns_above_the_limit():
    vehicle = load_vehicle("auriga-alpha-like")
    grid = OccupancyGrid(np.zeros((400, 400), dtype=np.uint8), 0.1, (-20.0, -20.0, 0.0))
    report = verify(vehicle, grid, clothoid_path((0.0, 0.0, 0.0)), VerifyOptions(steering_limit=0.3))
    assert report.passed
    ramp = (report.trajectory.s > 3.0) & (report.trajectory.s < 3.0 + UP)
    assert np.all(np.diff(report.trajectory.curvature[ramp]) > 0)
    # the peak of the clothoid (0.4 at its end) is above the limit: the warning names it
    assert report.warnings and "0.4000 1/m" in report.warnings[0]


def test_a_recording_of_a_clothoid_path_draws_the_clothoid(tmp_path):
    pytest.importorskip("rerun")
    from viz.recording import record_verification

    vehicle = load_vehicle("tugger-train")
    grid = OccupancyGrid(np.zeros((400, 400), dtype=np.uint8), 0.1, (-20.0, -20.0, 0.0))
    path = TractorPath(Pose(0, 0, 0), (Segment(0.0, 1, UP, curvature_end=0.4),))
    report = verify(vehicle, grid, path)
    summary = record_verification(report, grid, tmp_path / "c.rrd")
    assert {"world/path/tractor", "plots/curvature/tractor"} <= set(summary.entities)
    drawn = report.trajectory.poses[:, 0, :2]
    assert np.allclose(drawn[-1], fresnel_point(UP), atol=1e-12)


def test_cli_verify_of_a_curvature_end_beyond_the_steering_lock_is_one_line_exit_2(tmp_path, capsys):
    """Issue 21's bad input: a ramp to a curvature the tractor cannot steer (auriga's lock is below 5 1/m)."""
    data = path_to_dict(clothoid_path())
    data["segments"][1]["curvature_end"] = 5.0
    file = tmp_path / "past_lock.json"
    file.write_text(json.dumps(data))
    code = main(["verify", "--vehicle", "auriga-alpha-like", str(file), "--map", "maps/warehouse.yaml"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "segments[1].curvature_end" in err and "steering lock" in err
