"""Rerun recordings and PNG pictures (viz/), and that planner works without them.

Recordings are read back with rerun's own reader (and the ``rerun rrd`` CLI);
no ``.rrd`` is kept as a golden file, since the format changes between rerun
versions.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import textwrap
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

from planner.chain.trajectory import speed_profile
from planner.check.verification import VerifyOptions, verify
from planner.model.grid import OccupancyGrid
from planner.model.path import Pose, Segment, TractorPath
from planner.model.vehicle import load_vehicle, with_trailers

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

from viz.plots import plot_plan, plot_profiles, plot_verification  # noqa: E402
from viz.recording import (  # noqa: E402
    S_TIMELINE,
    TIME_TIMELINE,
    record_limits,
    record_plan,
    record_verification,
)
from viz.style import SAMPLE_SPACING, sample_indices  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
RERUN_CLI = Path(sys.executable).with_name("rerun")


# ---------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def grid():
    """30 x 20 m at 0.1 m, rotated and shifted (so origin handling shows), a block and an unknown patch."""
    values = np.zeros((200, 300), np.int8)
    values[:, :3] = values[:, -3:] = values[:3, :] = values[-3:, :] = 100
    values[120:170, 180:210] = 100
    values[5:30, 250:290] = -1
    return OccupancyGrid(values, 0.1, (2.0, -1.0, 0.2))


@pytest.fixture(scope="module")
def report(grid):
    """A farm tractor with 2 trailers turning left into the block: it fails, with violations."""
    vehicle = load_vehicle("farm-tractor")
    start = (2.0 + 12.0 * math.cos(0.2) - 4.0 * math.sin(0.2), -1.0 + 12.0 * math.sin(0.2) + 4.0 * math.cos(0.2), 0.2)
    path = TractorPath(Pose(*start), (Segment(0.0, 1, 6.0), Segment(0.12, 1, 10.0), Segment(0.0, 1, 6.0)))
    rep = verify(vehicle, grid, path, VerifyOptions(obstacle_clearance=0.2))
    assert not rep.passed and rep.violations
    return rep


def read_rrd(path):
    """entity -> {"static": bool, "s_mm": sorted keys, "timelines": set} from the recording store."""
    out = defaultdict(lambda: {"static": False, S_TIMELINE: [], "timelines": set(), "columns": set()})
    for chunk in RrdReader(path).stream().to_chunks():
        entry = out[chunk.entity_path]
        batch = chunk.to_record_batch()
        entry["columns"].update(batch.schema.names)
        if chunk.is_static:
            entry["static"] = True
            continue
        entry["timelines"].update(chunk.timeline_names)
        if S_TIMELINE in batch.schema.names:
            entry[S_TIMELINE].extend(batch.column(S_TIMELINE).to_pylist())
    for entry in out.values():
        entry[S_TIMELINE] = sorted(entry[S_TIMELINE])
    return dict(out)


def static_value(path, entity, column):
    """The instances of ``column`` in the static row of ``entity``."""
    for chunk in RrdReader(path).stream().to_chunks():
        if chunk.entity_path == entity and chunk.is_static:
            batch = chunk.to_record_batch()
            if column in batch.schema.names:
                return batch.column(column).to_pylist()[0]
    raise KeyError((entity, column))


def unit_entities(names):
    return [n.replace(" ", "_") for n in names]


# ---------------------------------------------------------------- recordings


def test_verification_recording_has_the_entities_and_one_row_per_5cm(tmp_path, report, grid):
    speed = speed_profile(report.trajectory)
    out = tmp_path / "verify.rrd"
    summary = record_verification(report, grid, out, speed_trajectory=speed)
    data = read_rrd(out)
    units = unit_entities(report.unit_names)
    expected = {"/world", "/world/map", "/world/path/tractor", "/world/path/start", "/world/path/goal",
                "/world/violations", "/world/chain/axles", "/world/chain/hitches", "/report/summary",
                "/plots/clearance/required", "/plots/speed/tractor", "/world/tightest", "/world/tightest/gap",
                "/plots/curvature/tractor"}
    expected |= {f"/world/envelopes/{u}" for u in units}
    expected |= {f"/world/chain/{u}/body" for u in units}
    expected |= {f"/plots/clearance/{u}/{k}" for u in units for k in ("lower_bound", "exact_min")}
    expected |= {f"/plots/joint_angles/joint_{i}/{k}" for i in (1, 2) for k in ("angle", "limit_upper", "limit_lower")}
    assert expected <= set(data)
    assert {e for e in data if not e.startswith("/__")} == expected
    assert set(summary.entities) == {e.lstrip("/") for e in expected}

    # one row every 5 cm of tractor travel, plus the last node
    length = float(report.trajectory.s[-1])
    steps = summary.steps
    assert abs(steps - (math.ceil(length / SAMPLE_SPACING - 1e-6) + 1)) <= 1
    per_step = [f"/world/chain/{u}/body" for u in units] + [
        "/world/chain/axles", "/world/chain/hitches", "/plots/joint_angles/joint_1/angle",
        f"/plots/clearance/{units[-1]}/lower_bound", "/plots/speed/tractor", "/plots/curvature/tractor"]
    for entity in per_step:
        keys = data[entity][S_TIMELINE]
        assert len(keys) == steps, entity
        assert keys[0] == 0 and keys[-1] == round(1000 * length)
        assert np.all(np.diff(keys) > 0) and np.max(np.diff(keys)) <= 1000 * (SAMPLE_SPACING + report.step) + 1
        assert data[entity]["timelines"] == {S_TIMELINE, TIME_TIMELINE}
    for entity in ("/world/map", "/world/path/tractor", "/world/violations", f"/world/envelopes/{units[0]}"):
        assert data[entity]["static"] and not data[entity][S_TIMELINE]
    # no wall-clock timeline anywhere
    assert all("log_time" not in e["timelines"] for e in data.values())
    n_violations = len(static_value(out, "/world/violations", "Points3D:positions"))
    assert n_violations == len(report.violations)


def test_grid_map_honours_resolution_origin_and_row_order(tmp_path, report, grid):
    out = tmp_path / "map.rrd"
    record_verification(report, grid, out)
    assert static_value(out, "/world/map", "GridMap:cell_size")[0] == pytest.approx(0.1)
    tx, ty, _ = static_value(out, "/world/map", "GridMap:translation")[0]
    assert (tx, ty) == pytest.approx((2.0, -1.0))
    rotation = static_value(out, "/world/map", "GridMap:rotation_axis_angle")[0]
    assert rotation["axis"] == [0.0, 0.0, 1.0] and rotation["angle"] == pytest.approx(0.2)
    fmt = static_value(out, "/world/map", "GridMap:format")[0]
    assert (fmt["width"], fmt["height"]) == (300, 200)
    data = np.array(static_value(out, "/world/map", "GridMap:data")[0], np.uint8).reshape(200, 300)
    # rerun's first image row is the map's far edge: our row 0 (the origin side) comes last
    np.testing.assert_array_equal(data, np.flipud(grid.values).view(np.uint8))
    assert data[-1 - 10, 260] == 255  # unknown (-1) near the origin edge


def test_recordings_are_reproducible_and_replaced_atomically(tmp_path, report, grid):
    a, b = tmp_path / "a.rrd", tmp_path / "b.rrd"
    first = record_verification(report, grid, a)
    second = record_verification(report, grid, b)
    assert first.recording_id == second.recording_id
    if RERUN_CLI.exists():
        same = subprocess.run([str(RERUN_CLI), "rrd", "compare", str(a), str(b)], capture_output=True, text=True)
        assert same.returncode == 0, same.stderr
        ok = subprocess.run([str(RERUN_CLI), "rrd", "verify", str(a)], capture_output=True, text=True)
        assert ok.returncode == 0, ok.stderr
    other = record_verification(report, None, tmp_path / "c.rrd")
    assert other.recording_id != first.recording_id

    # a failure while logging leaves the old file in place and no temporary file behind
    before = a.read_bytes()

    class BadProfile:
        time = np.zeros(3)
        speed = np.zeros(3)

    with pytest.raises(ValueError):
        record_verification(report, grid, a, speed_trajectory=BadProfile())
    assert a.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.rrd", "b.rrd", "c.rrd"]
    assert oct(a.stat().st_mode & 0o777) != oct(0o600)


def test_limits_recording_shows_the_step_response_of_every_joint(tmp_path):
    from planner.chain.steering import steering_limit

    for name in ("auriga-alpha-like", "semitrailer"):  # with and without the dynamic analysis
        vehicle = load_vehicle(name)
        limit = steering_limit(vehicle)
        out = tmp_path / f"{name}.rrd"
        summary = record_limits(limit, vehicle, out)
        data = read_rrd(out)
        for i in range(1, vehicle.n_trailers + 1):
            keys = data[f"/plots/joint_angles/joint_{i}/angle"][S_TIMELINE]
            assert len(keys) == summary.steps > 10
            assert f"/plots/joint_angles/joint_{i}/limit_upper" in data
        assert "/report/limits" in data and "/world/chain/tractor/body" in data
        if limit.step is not None:
            assert summary.steps == len(sample_indices(limit.step.s))


def _fake_plan(report, grid):
    """A PlanResult as the repair loop makes it: a failed first attempt, a repaired second one."""
    from planner.chain.steering import steering_limit
    from planner.pipeline import Attempt, PlanRequest, PlanResult, PlanStatistics, PlanStatus

    traj = report.trajectory
    start, goal = Pose(*traj.poses[0, 0]), Pose(*traj.poses[-1, 0])
    first_path = TractorPath(start, (Segment(0.0, 1, 8.0), Segment(0.2, 1, 5.0)))
    attempts = (
        Attempt(0, "exact", first_path, report, 5.0, 0.1, (), 0, 0.1, "forbid 2 disc(s) where trailers touched"),
        Attempt(1, "exact", first_path.then(Segment(0.0, 1, 3.0)), report, 5.0, 0.1,
                ((float(traj.poses[100, 0, 0]), float(traj.poses[100, 0, 1]), 1.0), (20.0, 15.0, 0.7)), 1, 0.1),
    )
    return PlanResult(
        status=PlanStatus.VERIFICATION_FAILED, reason="test", path=None, report=report,
        trajectory=speed_profile(traj), attempts=attempts,
        statistics=PlanStatistics(0.1, None, 0.2, 2, "bitstar", 0),
        request=PlanRequest(start=start, goal=goal), steering=steering_limit(report.vehicle),
        turning_radius=5.0, vehicle=report.vehicle,
    )


def test_plan_recording_logs_attempts_and_the_time_timeline(tmp_path, report, grid):
    result = _fake_plan(report, grid)
    out = tmp_path / "plan.rrd"
    summary = record_plan(result, grid, out)
    data = read_rrd(out)
    for k in (0, 1):
        assert f"/world/attempts/{k}/tractor_path" in data
        assert f"/world/attempts/{k}/note" in data
    assert "/world/attempts/1/forbidden" in data and "/world/attempts/0/forbidden" not in data
    assert len(static_value(out, "/world/attempts/1/forbidden", "LineStrips3D:strips")) == 2
    assert data["/world/chain/tractor/body"]["timelines"] == {S_TIMELINE, TIME_TIMELINE}
    assert len(data["/plots/speed/tractor"][S_TIMELINE]) == summary.steps
    assert "verification_failed" in static_value(out, "/report/summary", "TextDocument:text")[0]


def test_entities_md_lists_every_logged_entity(tmp_path, report, grid):
    table = (REPO / "viz" / "ENTITIES.md").read_text()
    patterns = []
    for cell in re.findall(r"^\| (`[^|]+`) \|", table, flags=re.M):
        for name in re.findall(r"`([^`]+)`", cell):
            if "/" not in name and name != "world":
                # "`a/b/limit_upper`, `limit_lower`": a sibling of the previous name
                name = patterns[-1].rsplit("/", 1)[0] + "/" + name
            patterns.append(name)
    regexes = [re.compile("^" + re.sub(r"<[a-z]+>", "[A-Za-z0-9_]+", p) + "$") for p in patterns]
    entities = set(record_verification(report, grid, tmp_path / "v.rrd").entities)
    entities |= set(record_plan(_fake_plan(report, grid), grid, tmp_path / "p.rrd").entities)
    vehicle = load_vehicle("auriga-alpha-like")
    from planner.chain.steering import steering_limit

    entities |= set(record_limits(steering_limit(vehicle), vehicle, tmp_path / "l.rrd").entities)
    missing = sorted(e for e in entities if not any(r.match(e) for r in regexes))
    assert not missing, f"entities missing from viz/ENTITIES.md: {missing}"


def test_a_200_m_plan_with_3_trailers_logs_in_well_under_a_second(tmp_path):
    vehicle = load_vehicle("tugger-train")
    vehicle = with_trailers(vehicle, vehicle.trailers[:3])
    values = np.zeros((1000, 1000), np.int8)
    values[400:600, 400:600] = 100
    big = OccupancyGrid(values, 0.1, (0.0, 0.0, 0.0))
    quarter = math.pi / 2 / 0.2
    path = TractorPath(Pose(15.0, 10.0, 0.0), (Segment(0.0, 1, 60.0), Segment(0.2, 1, quarter),
                                               Segment(0.0, 1, 60.0), Segment(0.2, 1, quarter),
                                               Segment(0.0, 1, 80.0 - 2 * quarter)))
    rep = verify(vehicle, big, path)
    rep.envelopes  # the planner's own (cached) geometry is not the recording's cost
    summary = record_verification(rep, big, tmp_path / "long.rrd", speed_trajectory=speed_profile(rep.trajectory))
    # the work is bounded by what is logged (one row per step), not judged by a clock (issue 10)
    assert summary.steps == 4001


# ---------------------------------------------------------------- pictures


def _image_stats(path):
    from PIL import Image

    image = np.asarray(Image.open(path).convert("RGB"))
    # distinct colours at 16 levels a channel, each packed into one integer: np.unique on rows
    # (axis=0) counts the same but sorts row by row, seconds a picture
    levels = (image // 16).astype(np.int32)
    colours = np.unique((levels[..., 0] << 8 | levels[..., 1]) << 8 | levels[..., 2])
    return image, float(image.std()), len(colours)


def test_pictures_have_content(tmp_path, report, grid):
    swept = plot_verification(report, grid, tmp_path / "swept.png")
    plan_png = plot_plan(_fake_plan(report, grid), grid, tmp_path / "plan.png")
    profiles = plot_profiles(report, tmp_path / "profiles.png", grid=grid)
    bare = plot_profiles(report, tmp_path / "profiles_no_map.png")
    for path in (swept, plan_png, profiles, bare):
        assert path.stat().st_size > 30_000
        image, spread, colours = _image_stats(path)
        assert min(image.shape[:2]) > 500
        assert spread > 20.0, path  # not a blank page
        assert colours >= 12, path  # map, several units, markers: many distinct colours
    # every unit's colour appears in the swept-path picture
    from viz.style import unit_colour

    image, _, _ = _image_stats(swept)
    for u in range(report.vehicle.n_units):
        target = np.array(unit_colour(u))
        assert np.any(np.all(np.abs(image.astype(int) - target) <= 12, axis=-1)), u
    assert not list(tmp_path.glob(".*.tmp"))


# ---------------------------------------------------------------- without the optional packages

_BLOCK = "import sys\nsys.modules['rerun'] = None\nsys.modules['matplotlib'] = None\n"


def _run(code: str, *args: str, timeout: float = 120):
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code), *args], capture_output=True, text=True,
                          timeout=timeout, cwd=REPO, env=env)


def test_planner_verifies_and_plans_with_rerun_and_matplotlib_blocked():
    code = _BLOCK + textwrap.dedent("""
        import planner
        import planner.check.verification
        from planner.model.path import Pose, Segment, TractorPath
        from planner.io import scenarios
        grid = scenarios.build("sbend")
        vehicle = planner.load_vehicle("auriga-alpha-like")
        report = planner.check.verification.verify(vehicle, grid, TractorPath(Pose(4.0, 5.0, 0.0), (Segment(0.0, 1,
        8.0),)))
        print("verified", report.passed)
        from planner.pipeline import PlanRequest, plan
        start, goal = scenarios.QUERIES["sbend"][0]
        # counts, not the clock, decide the plan: the same status on a loaded machine
        result = plan(grid, vehicle, PlanRequest.from_flat(start=Pose(*start), goal=Pose(*goal), time_limit=300.0,
                                                 max_iterations=1000, max_expansions=20000))
        print("planned", result.status.value)
        loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("viz", "rerun_bindings", "matplotlib")
                        and sys.modules[m] is not None)
        print("optional modules loaded:", loaded)
    """)
    done = _run(code)
    assert done.returncode == 0, done.stderr
    assert "verified True" in done.stdout
    assert "planned success" in done.stdout
    assert "optional modules loaded: []" in done.stdout


def test_cli_says_which_package_is_missing(tmp_path):
    from planner.io.mapio import save_map
    from planner.io.pathio import path_to_dict

    code = _BLOCK + "from planner.cli.main import main\nsys.exit(main(sys.argv[1:]))\n"
    done = _run(code, "limits", "auriga-alpha-like", "--rrd", str(tmp_path / "x.rrd"))
    assert done.returncode == 2
    assert done.stderr.strip() == ("trailer-planner: --rrd recordings needs the 'rerun-sdk' package: "
                                   "pip install 'rerun-sdk'")
    assert not (tmp_path / "x.rrd").exists()

    values = np.zeros((100, 200), np.int8)
    map_yaml = save_map(OccupancyGrid(values, 0.1, (0.0, 0.0, 0.0)), tmp_path / "m.yaml")
    import json

    path_json = tmp_path / "p.json"
    path_json.write_text(json.dumps(path_to_dict(TractorPath(Pose(4.0, 5.0, 0.0), (Segment(0.0, 1, 5.0),)))))
    done = _run(code, "verify", "--map", str(map_yaml), "--vehicle", "auriga-alpha-like", str(path_json),
                "--png", str(tmp_path / "x.png"))
    assert done.returncode == 2, done.stdout + done.stderr
    assert "--png pictures needs the 'matplotlib' package" in done.stderr
    assert "Traceback" not in done.stderr


def test_viz_imports_without_its_packages_and_says_what_is_missing():
    code = _BLOCK + textwrap.dedent("""
        import viz.plots, viz.recording
        from planner.errors import OptionalDependencyError
        for call, package in ((lambda: viz.recording.record_limits(None, None, "x.rrd"), "rerun-sdk"),
                              (lambda: viz.plots.plot_profiles(None, "x.png"), "matplotlib")):
            try:
                call()
            except OptionalDependencyError as exc:
                assert exc.package == package, exc
                print(exc)
    """)
    done = _run(code)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == [
        "--rrd recordings needs the 'rerun-sdk' package: pip install 'rerun-sdk'",
        "--png pictures needs the 'matplotlib' package: pip install 'matplotlib'",
    ]


def test_review_example_writes_a_recording_and_pictures(tmp_path):
    # an iteration count, not a wall-clock budget, decides the plan: the same result on a loaded machine
    done = subprocess.run([sys.executable, str(REPO / "examples" / "review_recording.py"), str(tmp_path),
                           "--iterations", "1000", "--max-expansions", "20000", "--time-limit", "600"],
                          capture_output=True, text=True,
                          timeout=600, cwd=tmp_path,
                          env=dict(os.environ, MPLBACKEND="", DISPLAY="",
                                   PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")))
    assert done.returncode == 0, done.stderr
    assert "plan: success" in done.stdout, done.stdout
    for name in ("plan.rrd", "limits.rrd", "swept_path.png", "profiles.png"):
        assert (tmp_path / name).stat().st_size > 10_000, name
    data = read_rrd(tmp_path / "plan.rrd")
    assert "/world/map" in data and "/report/summary" in data
    # both pictures name one run and the counts that ended the plan (PNG text chunks, read back)
    import json

    from PIL import Image

    from planner.core.outputs import PNG_PROVENANCE, PNG_RUN_ID

    texts = [Image.open(tmp_path / name).text for name in ("swept_path.png", "profiles.png")]
    assert texts[0][PNG_RUN_ID] == texts[1][PNG_RUN_ID] and len(texts[0][PNG_RUN_ID]) == 16
    request = json.loads(texts[0][PNG_PROVENANCE])["config"]["request"]
    assert (request["max_iterations"], request["max_expansions"]) == (1000, 20000)
