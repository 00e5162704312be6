"""follow reports the closed-loop tracker's figures beside the line's own (issue 21 item 5)."""

import json

import numpy as np
import pytest

from planner.analysis.follow import FollowOptions, follow_line
from planner.analysis.tracking import TrackingOptions
from planner.errors import ConfigError
from planner.model.grid import OccupancyGrid
from planner.model.vehicle import load_vehicle


def short_l(radius=12.0, leg=8.0):
    a = np.radians(np.arange(3.0, 90.0, 3.0))
    arc = np.column_stack([leg + radius * np.sin(a), radius - radius * np.cos(a)])
    return np.vstack([[0, 0], [leg, 0], arc, [leg + radius, radius], [leg + radius, radius + leg]])


@pytest.fixture(scope="module")
def followed():
    grid = OccupancyGrid(np.zeros((300, 300), np.int8), 0.2, (-25.0, -15.0, 0.0))
    vehicle = load_vehicle("tugger-train")
    return vehicle, follow_line(vehicle, grid, short_l(), FollowOptions(track=True))


def test_follow_drives_the_followed_path_in_closed_loop_and_reports_every_unit(followed):
    vehicle, result = followed
    assert result.ok and result.tracking is not None
    figures = result.tracking_figures()
    assert [u["unit"] for u in figures["units"]] == list(result.report.unit_names)
    # the acceptance: every unit within 5 cm of its planned track, through the lagged, rate-limited steering
    assert 0.0 < figures["max_deviation"] <= 0.05
    assert figures["max_deviation"] == pytest.approx(max(u["deviation"] for u in figures["units"]))
    assert figures["curvature_rate"] == pytest.approx(vehicle.tractor.curvature_rate)
    assert figures["tracker"] == TrackingOptions().tracker and figures["end_error"] < 0.05
    payload = json.loads(json.dumps(result.to_dict()))
    assert payload["tracking"]["max_deviation"] == pytest.approx(figures["max_deviation"])
    assert "driven in closed loop" in result.summary() and f"{figures['max_deviation']:.3f} m" in result.summary()


def test_follow_leaves_the_drive_out_unless_asked_and_refuses_bad_options():
    assert FollowOptions().track is False
    with pytest.raises(ConfigError, match="track"):
        FollowOptions(track="yes")
    with pytest.raises(ConfigError, match="tracking"):
        FollowOptions(tracking={"tracker": "preview"})
