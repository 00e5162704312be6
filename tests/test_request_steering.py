"""PlanRequest's steering-rate fields: ``continuous_at_cusps`` and ``sharpness`` (issue 21)."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from planner import Pose
from planner.chain.trajectory import SpeedLimits
from planner.cli.main import _build_parser, _request_from_args
from planner.errors import ConfigError
from planner.model.vehicle import load_vehicle
from planner.pipeline import PlanRequest


def _request(**given) -> PlanRequest:
    return PlanRequest(start=Pose(0.0, 0.0, 0.0), goal=Pose(10.0, 0.0, 0.0), **given)


def test_continuous_at_cusps_defaults_off_and_is_echoed():
    assert _request().continuous_at_cusps is False
    assert _request().to_dict()["continuous_at_cusps"] is False
    assert _request(continuous_at_cusps=True).to_dict()["continuous_at_cusps"] is True


def test_continuous_at_cusps_must_be_a_bool():
    with pytest.raises(ConfigError) as info:
        _request(continuous_at_cusps="yes")
    assert "continuous_at_cusps" in str(info.value)


def test_sharpness_is_the_tractors_at_the_speed_profiles_maximum():
    tugger = load_vehicle("tugger-train")
    tractor = tugger.tractor
    assert tractor.lock_to_lock_time is not None
    for speed in (1.5, 0.75):
        sigma = _request(speed=SpeedLimits(max_speed=speed)).sharpness(tugger)
        expected = 2.0 * tractor.max_curvature / (speed * tractor.lock_to_lock_time)
        assert sigma == pytest.approx(expected, rel=1e-12)


def test_sharpness_is_none_without_a_lock_to_lock_time():
    agv = load_vehicle("agv-cart")
    if agv.tractor.lock_to_lock_time is not None:
        pytest.fail("agv-cart was expected to have no lock_to_lock_time (a differential-drive AGV)")
    assert _request().sharpness(agv) is None


def test_cli_takes_continuous_at_cusps():
    out = subprocess.run([sys.executable, "-m", "planner.cli", "plan", "--help"], capture_output=True, text=True,
                         check=True).stdout
    assert "--continuous-at-cusps" in out
    parser = _build_parser()
    base = ["plan", "--map", "maps/warehouse.yaml", "--vehicle", "tugger-train", "--start", "18,5.3,0",
            "--goal", "8,28.25,180"]
    for flags, expected in (([], False), (["--continuous-at-cusps"], True)):
        args = parser.parse_args(base + flags)
        request = _request_from_args(args, Pose(18.0, 5.3, 0.0), Pose(8.0, 28.25, math.pi))
        assert request.continuous_at_cusps is expected
