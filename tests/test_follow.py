"""Following a drawn line: pure pursuit tolerance, untrackable corners, line files, the CLI."""

import json
import math

import numpy as np
import pytest

from planner.analysis.follow import FollowOptions, FollowStatus, follow_line, lookahead_distance
from planner.chain.steering import steering_limit
from planner.cli.main import main
from planner.errors import PathError
from planner.io.lineio import line_from_points, load_line
from planner.io.mapio import save_map
from planner.model.grid import OccupancyGrid
from planner.model.vehicle import load_vehicle

PRESETS = ["semitrailer", "tugger-train", "auriga-alpha-like", "drawbar-truck", "farm-tractor"]


def l_line(radius, leg=30.0, step_deg=2.0):
    """An L: a straight leg, a quarter arc of ``radius`` drawn every ``step_deg``, a straight leg (m)."""
    a = np.radians(np.arange(step_deg, 90.0, step_deg))
    arc = np.column_stack([leg + radius * np.sin(a), radius - radius * np.cos(a)])
    return np.vstack([[0, 0], [leg, 0], arc, [leg + radius, radius], [leg + radius, radius + leg]])


@pytest.fixture(scope="module")
def grid():
    # free ground holding the L and the chain standing behind its start
    return OccupancyGrid(np.zeros((400, 400), np.int8), 0.2, (-30.0, -20.0, 0.0))


@pytest.mark.parametrize("name", PRESETS)
def test_l_shaped_line_is_followed_within_the_stated_tolerance(grid, name):
    v = load_vehicle(name)
    radius = 1.5 * max(1.0 / steering_limit(v).gamma_max, 1.0 / v.tractor.max_curvature)
    line = l_line(radius)
    result = follow_line(v, grid, line)
    lookahead = lookahead_distance(v)
    tolerance = lookahead ** 2 / (8 * radius)  # the module's stated bound for pure pursuit entering an arc
    assert result.status is FollowStatus.FOLLOWED, result.reason
    assert result.reached_end and not result.corners
    assert result.max_deviation <= tolerance
    # it strays where the curvature changes, near the arc's ends, not on the legs' far parts
    assert 30.0 - 2 * lookahead < result.deviation_station < 30.0 + radius * math.pi / 2 + 2 * lookahead
    end = result.path.end_pose()
    assert math.hypot(end.x - line[-1, 0], end.y - line[-1, 1]) < 0.05


def test_a_longer_lookahead_cuts_more(grid):
    v = load_vehicle("semitrailer")
    line = l_line(12.0)
    short = follow_line(v, grid, line)
    long = follow_line(v, grid, line, FollowOptions(lookahead=2 * short.lookahead))
    assert long.max_deviation > 3 * short.max_deviation


def test_kinked_line_reports_its_kink(grid):
    v = load_vehicle("semitrailer")
    line = np.array([[0.0, 0.0], [30.0, 0.0], [30.0, 30.0]])
    result = follow_line(v, grid, line)
    assert result.status is FollowStatus.UNTRACKABLE_CORNER and not result.ok
    (corner,) = result.corners
    assert (corner.x, corner.y) == (30.0, 0.0) and corner.station == pytest.approx(30.0)
    assert corner.turn == pytest.approx(math.pi / 2)
    # the largest fillet within 0.1 m of the vertex: 0.1 / (sec 45 deg - 1)
    assert corner.radius == pytest.approx(0.1 / (math.sqrt(2) - 1), rel=1e-9)
    assert corner.lock_radius == pytest.approx(1 / 0.28)
    assert corner.deviation == pytest.approx(result.max_deviation) and corner.deviation > 0.5
    assert "untrackable corner at (30.00, 0.00)" in result.reason


def test_drawn_arc_tighter_than_the_lock_is_one_corner_with_its_radius(grid):
    v = load_vehicle("semitrailer")  # lock radius 3.57 m
    result = follow_line(v, grid, l_line(2.5, step_deg=1.0))
    (corner,) = result.corners
    assert corner.radius == pytest.approx(2.5, rel=0.01)
    assert corner.turn == pytest.approx(math.pi / 2, abs=0.02)
    assert corner.station_start == pytest.approx(30.0, abs=0.1)


def test_follow_result_to_dict(grid):
    result = follow_line(load_vehicle("tugger-train"), grid, l_line(6.0))
    d = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    assert d["status"] == "followed" and d["lookahead_rule"].startswith("L_d = half")
    assert d["report"]["passed"] is True


# ---------------------------------------------------------------- line files


def test_line_formats_read_the_same_points(tmp_path):
    pts = [[0.0, 0.0], [10.0, 0.0], [10.0, 5.0]]
    (tmp_path / "a.geojson").write_text(json.dumps({"type": "LineString", "coordinates": pts}))
    (tmp_path / "b.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {}, "geometry": {"type": "Point", "coordinates": [1, 1]}},
        {"type": "Feature", "properties": {}, "geometry": {"type": "LineString", "coordinates": pts}}]}))
    (tmp_path / "c.csv").write_text("# drawn by hand\nx,y\n0,0\n10,0\n10,0\n10,5\n")
    (tmp_path / "d.csv").write_text("0,0\n10,0\n10,5\n")
    for name in ("a.geojson", "b.geojson", "c.csv", "d.csv"):
        assert load_line(tmp_path / name).points.tolist() == pts, name


def test_dxf_lwpolyline_with_a_bulge_is_flattened_onto_its_arc(tmp_path):
    import ezdxf

    doc = ezdxf.new()
    # a straight, then a quarter arc of radius 10 (bulge tan(90 deg / 4)), then a straight
    doc.modelspace().add_lwpolyline([(0, 0, 0, 0, 0), (20, 0, 0, 0, math.tan(math.pi / 8)), (30, 10, 0, 0, 0),
                                     (30, 30, 0, 0, 0)], format="xyseb")
    doc.saveas(tmp_path / "l.dxf")
    line = load_line(tmp_path / "l.dxf")
    on_arc = line.points[(line.points[:, 0] > 20.01) & (line.points[:, 1] < 9.99)]
    assert len(on_arc) > 10
    assert np.allclose(np.hypot(on_arc[:, 0] - 20, on_arc[:, 1] - 10), 10.0, atol=1e-3)
    assert line.length == pytest.approx(20 + 5 * math.pi + 20, abs=0.01)
    # the same L turning right (negative bulge) is its mirror image
    doc = ezdxf.new()
    doc.modelspace().add_lwpolyline([(0, 0, 0, 0, 0), (20, 0, 0, 0, -math.tan(math.pi / 8)), (30, -10, 0, 0, 0),
                                     (30, -30, 0, 0, 0)], format="xyseb")
    doc.saveas(tmp_path / "r.dxf")
    right = load_line(tmp_path / "r.dxf")
    assert np.allclose(right.points * [1, -1], line.points, atol=1e-9)


@pytest.mark.parametrize("name,text,field", [
    ("one.csv", "1,2\n", "points"),
    ("nan.csv", "0,0\nnan,1\n", "points[1]"),
    ("three.csv", "0,0,0\n1,1,1\n", "line 1"),
    ("words.csv", "x,y\n0,0\na,b\n", "line 3"),
    ("head.csv", "east,north\n0,0\n", "line 1"),
    ("two.geojson", json.dumps({"type": "FeatureCollection", "features": []}), "features"),
    ("poly.geojson", json.dumps({"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [0, 1], [0, 0]]]}),
     "geometry.type"),
    ("bad.geojson", "{", "json"),
    ("line.txt", "0,0\n1,1\n", "line"),
])
def test_bad_line_files_raise_path_errors(tmp_path, name, text, field):
    (tmp_path / name).write_text(text)
    with pytest.raises(PathError) as err:
        load_line(tmp_path / name)
    assert err.value.field == field


def test_dxf_needs_exactly_one_lwpolyline(tmp_path):
    import ezdxf

    doc = ezdxf.new()
    doc.modelspace().add_line((0, 0), (1, 1))
    doc.saveas(tmp_path / "none.dxf")
    with pytest.raises(PathError, match="exactly one LWPOLYLINE"):
        load_line(tmp_path / "none.dxf")


def test_line_from_points_drops_repeats():
    assert line_from_points([[0, 0], [0, 0], [1, 0]]).points.tolist() == [[0, 0], [1, 0]]


# ---------------------------------------------------------------- command line


def test_cli_follow(tmp_path, grid, capsys):
    map_yaml = save_map(grid, tmp_path / "open.yaml")
    line = tmp_path / "l.csv"
    line.write_text("x,y\n" + "\n".join(f"{x},{y}" for x, y in l_line(6.0)))
    outs = {k: tmp_path / f"f.{k}" for k in ("png", "geojson", "json", "csv", "rrd")}
    code = main(["follow", "--map", str(map_yaml), "--vehicle", "tugger-train", str(line),
                 "--png", str(outs["png"]), "--geojson", str(outs["geojson"]), "--out", str(outs["json"]),
                 "--csv", str(outs["csv"]), "--rrd", str(outs["rrd"])])
    assert code == 0, capsys.readouterr()
    assert all(p.stat().st_size > 500 for p in outs.values())
    saved = json.loads(outs["json"].read_text())
    assert saved["follow"]["status"] == "followed" and saved["report"]["passed"]
    # the command drives the followed path in closed loop too, and reports every unit's deviation (issue 21)
    assert 0.0 < saved["follow"]["tracking"]["max_deviation"] <= 0.05
    assert len(saved["follow"]["tracking"]["units"]) == len(saved["report"]["peak_joint_angles_deg"]) + 1
    # one run id in the JSON, the CSV's provenance comment and the PNG's text chunk (read back)
    from PIL import Image

    from planner.core.outputs import PNG_RUN_ID

    run_id = saved["provenance"]["run_id"]
    comment = outs["csv"].read_text().splitlines()[1]
    assert json.loads(comment[len("# provenance: "):])["run_id"] == run_id
    assert Image.open(outs["png"]).text[PNG_RUN_ID] == run_id and len(run_id) == 16
    printed = capsys.readouterr().out
    assert "follow: FOLLOWED" in printed and "driven in closed loop" in printed
    kinked = tmp_path / "k.csv"
    kinked.write_text("0,0\n30,0\n30,30\n")
    assert main(["follow", "--map", str(map_yaml), "--vehicle", "semitrailer", str(kinked), "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["corners"][0]["x"] == 30.0
    bad = tmp_path / "bad.csv"
    bad.write_text("0,0\n")
    assert main(["follow", "--map", str(map_yaml), "--vehicle", "semitrailer", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.csv" in err[0]
    assert main(["follow", "--map", str(map_yaml), "--vehicle", "semitrailer", str(line), "--lookahead", "0"]) == 2


def test_cli_follow_out_is_read_back_by_verify_and_takes_per_unit_clearances(tmp_path, grid, capsys):
    """What follow --out writes, verify reads (its `follow` object is read past, as plan's extras are);
    --clearance-tractor / --clearance-trailers work as on verify."""
    map_yaml = save_map(grid, tmp_path / "open.yaml")
    line = tmp_path / "l.csv"
    line.write_text("x,y\n" + "\n".join(f"{x},{y}" for x, y in l_line(6.0)))
    out = tmp_path / "f.json"
    common = ["--map", str(map_yaml), "--vehicle", "tugger-train"]
    assert main(["follow", *common, str(line), "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["verify", *common, str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["passed"] and report["step"] == pytest.approx(json.loads(out.read_text())["report"]["step"])
    # a trailer clearance no unit on this map can keep fails the trailers only, exit 1
    assert main(["follow", *common, str(line), "--clearance-trailers", "50", "--json"]) == 1
    failed = json.loads(capsys.readouterr().out)
    units = {v["unit"] for v in failed["report"]["violations"]}
    assert failed["status"] == "verification_failed" and units and 0 not in units
    assert main(["follow", *common, str(line), "--clearance-tractor", "-1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--clearance-tractor" in err[0]


def test_drawn_line_on_the_yard_map_is_followed_and_verified():
    from pathlib import Path

    from planner.io.mapio import load_map

    root = Path(__file__).parent.parent
    v = load_vehicle("semitrailer")
    line = load_line(Path(__file__).parent / "data" / "yard-l.geojson")
    result = follow_line(v, load_map(root / "maps" / "yard.yaml"), line)
    assert result.status is FollowStatus.FOLLOWED, result.reason
    assert result.max_deviation <= lookahead_distance(v) ** 2 / (8 * 12.0)
    assert result.report.min_obstacle_clearance > 1.0


# the swept-path example (examples/swept_path_api.py) runs in tests/test_docs_snippets.py, with and without a
# folder for its pictures, side by side
