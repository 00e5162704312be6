"""``follow --reverse`` on gentle drawn arcs and long approaches (issue 22 item 4): the steered chain is verified in
legs, so a line many tongues long is judged by what the law does, not by an open-loop replay that a reversing chain
amplifies as exp(s / L); a drive that jack-knifes is not a success; a chain that cannot reverse is one line."""

import json
import math

import numpy as np
import pytest

from planner.analysis.follow import LEG_TOLERANCE, FollowOptions, FollowStatus, follow_line
from planner.analysis.tracking import TrackingOptions
from planner.cli.main import main
from planner.io.mapio import save_map
from planner.model.grid import OccupancyGrid
from planner.model.vehicle import load_vehicle


def arc(radius: float = 60.0, turn_deg: float = 45.0, every_deg: float = 1.5) -> np.ndarray:
    """A left arc from the origin heading east, drawn as a polyline with a vertex every ``every_deg`` (m)."""
    a = np.radians(np.arange(0.0, turn_deg + 1e-9, every_deg))
    return np.column_stack([radius * np.sin(a), radius - radius * np.cos(a)])


def approach(leg: float = 20.0, radius: float = 60.0) -> np.ndarray:
    """A straight leg east, then the arc (a dock approach)."""
    return np.vstack([[0.0, 0.0], arc(radius) + [leg, 0.0]])


@pytest.fixture(scope="module")
def grid():
    # open ground holding the lines and the chains standing ahead of their starts
    return OccupancyGrid(np.zeros((500, 700), np.int8), 0.2, (-60.0, -30.0, 0.0))


# the presets of 2 and more trailers whose one replay jack-knifed on these lines (326-375 deg at a joint)
@pytest.mark.parametrize("name", ["tugger-train", "de-agt-3-trailer", "agv-2-carts", "auriga-alpha-like"])
def test_multi_trailer_chains_hold_a_gentle_drawn_arc(grid, name):
    vehicle = load_vehicle(name)
    result = follow_line(vehicle, grid, arc(), FollowOptions(reverse=True, tolerance=0.3))
    assert result.status is FollowStatus.FOLLOWED, result.reason
    report = result.report
    assert report.passed and np.all(report.peak_joint_angles <= report.joint_limits)
    assert result.max_deviation <= 0.3
    # verified in legs, each replay ending where the steered chain is
    assert len(result.legs) > 1
    assert all(leg.departure <= LEG_TOLERANCE for leg in result.legs)
    assert [leg.s for leg in result.legs] == sorted(leg.s for leg in result.legs)
    # the joined chain covers the whole path, and its last axle ends on the line's end
    traj = report.trajectory
    assert traj.s[-1] == pytest.approx(result.path.length, abs=1e-6)
    assert np.all(np.diff(traj.s) >= -1e-12)
    end = traj.poses[-1, -1, :2]
    assert np.hypot(*(end - arc()[-1])) <= 0.3
    d = result.to_dict()
    assert len(d["verified_in_legs"]) == len(result.legs)


def test_a_long_approach_is_held_and_driven_in_closed_loop(grid):
    vehicle = load_vehicle("agv-2-carts")
    result = follow_line(vehicle, grid, approach(), FollowOptions(reverse=True, tolerance=0.15, track=True))
    assert result.status is FollowStatus.FOLLOWED, result.reason
    driven = result.tracking
    assert driven is not None and driven.closed_loop_reverse and not driven.jackknifed
    assert driven.max_deviation <= 0.05
    assert driven.min_clearance > 0.0
    figures = result.tracking_figures()
    assert figures is not None and figures["reverse"] and len(figures["units"]) == vehicle.n_units
    assert "reversing by the reverse law" in result.summary()


def test_a_drive_that_jackknifes_is_not_followed(grid):
    """The line is held by the law, but a steering lagging 0.5 s cannot reverse two 1.1 m carts: the drive
    jack-knifes, and the follow says so instead of FOLLOWED."""
    vehicle = load_vehicle("agv-2-carts")
    options = FollowOptions(reverse=True, tolerance=0.15, track=True, tracking=TrackingOptions(time_constant=0.5))
    result = follow_line(vehicle, grid, arc(), options)
    assert result.max_deviation <= 0.15 and result.report.passed  # the steered line itself is fine
    assert result.tracking is not None and result.tracking.jackknifed
    assert result.status is FollowStatus.CANNOT_HOLD and not result.ok
    assert "driven in closed loop" in result.reason and "jack-knife" in result.reason


@pytest.mark.parametrize("geometry,why", [
    ("{front: 0.5, rear: 0.2, width: 0.3, hitch_offset: -1.0, max_curvature: 0.3}\ntrailers:\n"
     "  - {tongue: 2.0, hitch_offset: 0.5, joint_limit_deg: 80, front: 0.05, rear: 0.05, width: 0.2}\n"
     "  - {tongue: 1.0, hitch_offset: 0.0, joint_limit_deg: 80, front: 0.05, rear: 0.05, width: 0.2}\n",
     "cannot be stabilised"),
    ("{front: 0.5, rear: 0.2, width: 0.3, hitch_offset: 0.0, max_curvature: 0.3}\ntrailers:\n"
     "  - {tongue: 2.0, hitch_offset: -1.0, joint_limit_deg: 80, front: 0.05, rear: 0.05, width: 0.2}\n"
     "  - {tongue: 1.0, hitch_offset: 0.0, joint_limit_deg: 80, front: 0.05, rear: 0.05, width: 0.2}\n",
     "no reverse margin"),
])
def test_cli_follow_reverse_refuses_a_chain_that_cannot_reverse_in_one_line(tmp_path, grid, capsys, geometry, why):
    vehicle = tmp_path / "chain.yaml"
    vehicle.write_text("name: odd\ntractor: " + geometry)
    map_yaml = tmp_path / "open.yaml"
    save_map(grid, map_yaml)
    line = tmp_path / "line.csv"
    line.write_text("x,y\n0,0\n20,0\n")
    assert main(["follow", "--map", str(map_yaml), "--vehicle", str(vehicle), str(line), "--reverse"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "cannot be steered backwards" in err and why in err and "no --reverse" in err
    assert "Failed to find" not in err


def test_cli_follow_reverse_json_reports_the_legs_and_the_drive(tmp_path, grid, capsys):
    map_yaml = tmp_path / "open.yaml"
    save_map(grid, map_yaml)
    line = tmp_path / "arc.csv"
    line.write_text("x,y\n" + "\n".join(f"{x},{y}" for x, y in arc()) + "\n")
    assert main(["follow", "--map", str(map_yaml), "--vehicle", "agv-2-carts", str(line), "--reverse",
                 "--tolerance", "0.15", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "followed"
    assert len(out["verified_in_legs"]) > 1
    assert out["tracking"]["reverse"] and not out["tracking"]["jackknifed"]
    assert math.isfinite(out["tracking"]["min_clearance"]) and out["tracking"]["min_clearance"] > 0
