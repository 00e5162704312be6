"""The steering rate of the vehicle model (issue 21 item 1): lock_to_lock_time, sigma, and `limits`."""

import json
import math

import pytest

from planner.chain.trajectory import SpeedLimits
from planner.cli.main import main
from planner.errors import VehicleError
from planner.model.path import Pose
from planner.model.vehicle import Body, Tractor, load_vehicle, preset_names, vehicle_from_dict, vehicle_to_dict
from planner.pipeline import PlanRequest, plan
from planner.sampling.options import SamplingOptions

TRACTOR = {"front": 1.0, "rear": 0.5, "width": 1.0, "max_curvature": 0.5}


def test_sigma_is_twice_the_lock_over_speed_and_time():
    tractor = vehicle_from_dict({"tractor": dict(TRACTOR, lock_to_lock_time=4.0)}).tractor
    assert tractor.curvature_rate == pytest.approx(2 * 0.5 / 4.0, rel=1e-15)
    assert tractor.sharpness_limit(2.0) == pytest.approx(2 * 0.5 / (2.0 * 4.0), rel=1e-15)
    # slower driving allows a sharper curvature change per metre: sigma scales with 1 / v_max
    assert tractor.sharpness_limit(1.0) == pytest.approx(2 * tractor.sharpness_limit(2.0), rel=1e-15)


def test_without_the_field_the_steering_is_instant_and_the_file_unchanged():
    vehicle = vehicle_from_dict({"tractor": TRACTOR})
    assert vehicle.tractor.lock_to_lock_time is None and vehicle.tractor.curvature_rate is None
    assert vehicle.tractor.sharpness_limit(1.5) is None
    assert "lock_to_lock_time" not in vehicle_to_dict(vehicle)["tractor"]
    assert "wheelbase" not in vehicle_to_dict(vehicle)["tractor"]


def test_round_trip_keeps_the_rate_and_the_wheelbase():
    vehicle = vehicle_from_dict({"tractor": dict(TRACTOR, lock_to_lock_time=6.0, wheelbase=2.0)})
    assert vehicle_from_dict(vehicle_to_dict(vehicle)) == vehicle
    assert vehicle.tractor.steering_angle(0.5) == pytest.approx(math.atan(1.0), abs=1e-15)


def test_the_dataclass_checks_as_the_file_does():
    with pytest.raises(VehicleError, match="tractor.lock_to_lock_time"):
        Tractor(Body(1.0, 0.5, 1.0), max_curvature=0.5, lock_to_lock_time=0.0)
    with pytest.raises(VehicleError, match="tractor.lock_to_lock_time.*max_curvature"):
        Tractor(Body(1.0, 0.5, 1.0), lock_to_lock_time=6.0)
    assert Tractor(Body(1.0, 0.5, 1.0), max_curvature=0.5, lock_to_lock_time=60.0).lock_to_lock_time == 60.0


def test_every_preset_with_a_steering_lock_has_a_rate():
    for name in preset_names():
        tractor = load_vehicle(name).tractor
        if math.isfinite(tractor.max_curvature):
            assert tractor.lock_to_lock_time is not None, name
        else:  # a differential drive: no lock to run between
            assert tractor.lock_to_lock_time is None, name


def test_the_vehicles_page_states_each_presets_rate_and_wheelbase_as_its_file_does():
    """docs/guide/vehicles.md's table of steering rates and wheelbases says what each preset file holds."""
    from pathlib import Path

    page = (Path(__file__).resolve().parents[1] / "docs" / "guide" / "vehicles.md").read_text()
    head = "| preset | lock_to_lock_time (s) | σ at 1.5 m/s (1/m²) | wheelbase (m) |"
    rows = page[page.index(head):].split("\n")[2:]
    table = {}
    for row in rows:
        if not row.startswith("|"):
            break
        cells = [c.strip() for c in row.strip("|").split("|")]
        table[cells[0]] = cells
    assert set(table) == set(preset_names())
    for name, cells in table.items():
        tractor = load_vehicle(name).tractor
        rate = "—" if tractor.lock_to_lock_time is None else f"{tractor.lock_to_lock_time:g}"
        wheelbase = "—" if tractor.wheelbase is None else f"{tractor.wheelbase:g}"
        assert cells[1] == rate and (cells[3] == wheelbase if wheelbase == "—" else float(cells[3]) == tractor.wheelbase), name


def test_limits_prints_sigma_beside_gamma_and_in_json(capsys):
    assert main(["limits", "semitrailer"]) == 0
    lines = capsys.readouterr().out.splitlines()
    sigma = 2 * 0.28 / (SpeedLimits().max_speed * 6.0)
    assert lines[1].startswith("gamma_max") and lines[2].startswith("curvature rate")
    assert f"{sigma:.4f} 1/m^2" in lines[2]
    assert main(["limits", "semitrailer", "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["steering_rate"]["sharpness_limit"] == pytest.approx(sigma, rel=1e-12)
    assert payload["steering_rate"]["lock_to_lock_time"] == 6.0
    assert main(["limits", "agv-cart"]) == 0
    assert "instant" in capsys.readouterr().out


def test_the_plan_output_says_what_it_assumed_of_the_steering(capsys):
    # issue 21: a vehicle without lock_to_lock_time gets a plan that says its steering is taken as instant
    from planner.io.scenarios import build

    for vehicle, instant in (("agv-cart", True), ("tugger-train", False)):
        result = plan(build("warehouse"), load_vehicle(vehicle),
                      PlanRequest(start=Pose(18.0, 5.3, 0.0), goal=Pose(26.0, 5.3, 0.0), chain_search=False,
                                  sampling=SamplingOptions(max_iterations=200)))
        rate = json.loads(json.dumps(result.to_dict()["statistics"]["steering_rate"]))
        # what the path delivers, read from it: a straight run is continuous either way
        assert rate["assumed_instant"] is instant and rate["continuous_curvature"] is True
        assert rate["max_sharpness"] == pytest.approx(0.0, abs=1e-12) and rate["within_rate"] is (None if instant
                                                                                                 else True)
        assert (rate["sharpness_limit"] is None) is instant
    assert main(["plan", "--map", "maps/warehouse.yaml", "--vehicle", "agv-cart", "--start", "18,5.3,0",
                 "--goal", "26,5.3,0", "--iterations", "200"]) == 0
    assert "steering: assumed instant (the vehicle has no lock_to_lock_time)" in capsys.readouterr().out


def test_max_speed_on_the_command_line_sets_sigma_for_limits_and_plan(capsys, tmp_path):
    """Issue 21 item 1: ``--max-speed`` is v_max of sigma = 2 max_curvature / (v_max T), on limits and plan."""
    assert main(["limits", "semitrailer", "--max-speed", "3", "--json"]) == 0
    rate = json.loads(capsys.readouterr().out)["steering_rate"]
    assert rate["max_speed"] == 3.0 and rate["sharpness_limit"] == pytest.approx(2 * 0.28 / (3.0 * 6.0), rel=1e-12)
    out = tmp_path / "p.json"
    code = main(["plan", "--map", "maps/yard.yaml", "--vehicle", "semitrailer", "--start", "30,12,0", "--goal",
                 "29,33,90", "--max-speed", "1", "--iterations", "300", "--max-expansions", "3000", "--time", "300",
                 "--out", str(out)])
    assert code == 0
    steering = json.loads(out.read_text())["statistics"]["steering_rate"]
    assert steering["max_speed"] == 1.0 and steering["sharpness_limit"] == pytest.approx(2 * 0.28 / 6.0, rel=1e-12)
    assert "at 1 m/s" in capsys.readouterr().out
    for bad in ("0", "-1", "nan", "101"):
        assert main(["limits", "semitrailer", "--max-speed", bad]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "--max-speed" in err


def test_the_plan_output_reports_the_weave_before_and_after_smoothing(capsys, tmp_path):
    """Issue 21 item 3: the plan output (not only its JSON) gives flips and steering effort, as found and returned."""
    out = tmp_path / "p.json"
    assert main(["plan", "--map", "maps/warehouse.yaml", "--vehicle", "tugger-train", "--start", "18,5.3,0",
                 "--goal", "8,28.25,180", "--iterations", "1000", "--max-expansions", "20000", "--time", "300",
                 "--out", str(out)]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.strip().startswith("weave:"))
    smoothing = json.loads(out.read_text())["statistics"]["smoothing"]
    before, after = smoothing["before"], smoothing["after"]
    assert f"{before['curvature_sign_flips']} -> {after['curvature_sign_flips']} curvature sign flip(s)" in line
    assert f"{before['steering_effort_per_10m']:.3f} -> {after['steering_effort_per_10m']:.3f} 1/m per 10 m" in line
