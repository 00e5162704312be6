"""Issue 19, the edges: the time budget before planning, special and stale output files, a recording on a
full disk, typed API misuse and messages in the user's terms.

Nothing here decides by the wall clock: the budget runs on a clock the test moves (``plan(..., clock=)``),
and the steps that spend it are counted.
"""

from __future__ import annotations

import math
import os
import stat
from pathlib import Path

import numpy as np
import pytest

from planner import SamplingOptions, pipeline
from planner.chain import steering
from planner.check import posecheck
from planner.cli.main import main
from planner.core.budget import Budget
from planner.model.grid import OccupancyGrid
from planner.model.path import Pose
from planner.model.vehicle import load_vehicle
from planner.pipeline import PlanRequest, PlanStatus, plan
from planner.sampling import tractor as planning
from planner.search import heuristics


def run_cli(capsys, *args):
    """Run the CLI in-process: (exit code, stderr lines)."""
    code = main([str(a) for a in args])
    err = capsys.readouterr().err
    return code, [line for line in err.splitlines() if line.strip()]


def assert_one_line(code, lines, *words, exit_code=2):
    assert code == exit_code, lines
    assert len(lines) == 1, lines
    assert "Traceback" not in lines[0]
    for w in words:
        assert w in lines[0], lines[0]


class FakeClock:
    """A monotonic clock that only the test moves (s)."""

    def __init__(self):
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def open_grid() -> OccupancyGrid:
    return OccupancyGrid(np.zeros((200, 300), np.int8), 0.1)


# ------------------------------------------------------------ 6. the budget before planning


def test_budget_check_names_the_step():
    from planner.errors import BudgetSpent

    clock = FakeClock()
    budget = Budget(1.0, clock)
    budget.check("the first step")
    clock.now = 1.0
    with pytest.raises(BudgetSpent) as info:
        budget.poll("the second step")()
    assert info.value.step == "the second step"
    assert str(info.value) == "the 1 s time budget ran out during the second step (1.00 s)"


def test_a_budget_spent_in_the_steering_analysis_stops_it_there(monkeypatch):
    vehicle = load_vehicle("auriga-alpha-like")  # off-axle hitch: the analysis bisects on step responses
    steering.clear_steering_cache()
    real = steering.step_response
    clock = FakeClock()
    calls = []

    def one_second_each(*args, **kwargs):
        calls.append(args[1])
        response = real(*args, **kwargs)
        clock.now += 1.0
        return response

    monkeypatch.setattr(steering, "step_response", one_second_each)
    result = plan(open_grid(), vehicle, PlanRequest(start=Pose(8, 10, 0), goal=Pose(20, 10, 0), time_limit=2.5),
                  clock=clock)
    assert result.status is PlanStatus.NO_PATH
    assert result.reason.startswith("the 2.5 s time budget ran out during the steering-limit analysis (3.00 s), "
                                    "before any planning"), result.reason
    assert result.steering is None and result.statistics.attempts == 0
    # the fourth step response polled at 3 s and stopped: three ran
    assert len(calls) == 4
    assert result.to_dict()["steering_limit"] is None
    # the interrupted analysis was not cached: a call without a budget computes it whole
    monkeypatch.setattr(steering, "step_response", real)
    assert steering.steering_limit(vehicle).gamma_max == pytest.approx(0.41, abs=0.01)


def test_a_budget_spent_in_the_goal_check_ends_the_plan_before_stage_1(monkeypatch):
    clock = FakeClock()
    # an open map: the goal check's cheap side (one labelling of the passable cells) vouches for the goal
    real = pipeline._goal_connected

    def slow_reachability(*args, **kwargs):
        clock.now += 10.0
        return real(*args, **kwargs)

    def no_planning(*args, **kwargs):
        raise AssertionError("stage 1 ran on a spent budget")

    monkeypatch.setattr(pipeline, "_goal_connected", slow_reachability)
    monkeypatch.setattr(planning, "plan_tractor", no_planning)
    result = plan(open_grid(), load_vehicle("agv-cart"), PlanRequest(start=Pose(8, 10, 0), goal=Pose(20, 10, 0),
                                                                      time_limit=0.5), clock=clock)
    assert result.status is PlanStatus.NO_PATH
    assert "the 0.5 s time budget ran out during the goal check" in result.reason, result.reason
    assert "before any planning" in result.reason and "the pre-checks used 10.00 s" in result.reason
    assert result.statistics.attempts == 0 and result.statistics.expansions == 0


def test_an_enclosed_goal_is_answered_even_when_its_check_took_the_budget(monkeypatch):
    cells = np.zeros((200, 300), np.int8)
    cells[60:140, 180:260] = 100
    cells[80:120, 200:240] = 0  # a 4 m pocket walled in
    clock = FakeClock()
    real = heuristics.goal_reachability

    def slow_reachability(*args, **kwargs):
        clock.now += 10.0
        return real(*args, **kwargs)

    monkeypatch.setattr(heuristics, "goal_reachability", slow_reachability)
    result = plan(OccupancyGrid(cells, 0.1), load_vehicle("agv-cart"),
                  PlanRequest(start=Pose(5, 10, 0), goal=Pose(22, 10, 0), time_limit=0.5), clock=clock)
    assert result.status is PlanStatus.SEARCH_EXHAUSTED, result.reason
    assert "obstacles cut them apart" in result.reason


def test_stage_1_out_of_time_says_what_the_pre_checks_used(monkeypatch):
    # the start check spends 1.9 s of 2: stage 1 gets the rest, and its no-path reason says where the time went
    clock = FakeClock()
    real = posecheck.verify  # the start check (planner.check.posecheck.end_relief) verifies the standing chain
    seen = []

    def slow_first_verify(*args, **kwargs):
        if not seen:
            clock.now += 1.9
        seen.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(posecheck, "verify", slow_first_verify)
    cells = np.zeros((200, 300), np.int8)
    cells[:, 140:160] = 100  # a wall across the map: no tractor path at all
    result = plan(OccupancyGrid(cells, 0.1), load_vehicle("agv-cart"),
                  PlanRequest(start=Pose(5, 10, 0), goal=Pose(25, 10, 0), time_limit=2.0, chain_search=False, sampling=SamplingOptions(max_attempts=1)), clock=clock)
    assert result.status is PlanStatus.NO_PATH
    assert "no tractor path before the 2 s time budget ran out" in result.reason, result.reason
    assert "the pre-checks used 1.90 s of the 2 s budget" in result.reason
    assert "the start check 1.90 s" in result.reason


# ------------------------------------------------------------ 13. special files as outputs


def enclosed_map(folder) -> str:
    """A map whose goal pocket is walled in: ``plan`` fails at once (search_exhausted)."""
    from planner.io.mapio import save_map

    cells = np.zeros((200, 300), np.int8)
    cells[60:140, 180:260] = 100
    cells[80:120, 200:240] = 0
    save_map(OccupancyGrid(cells, 0.1), folder / "m.yaml")
    return str(folder / "m.yaml")


PLAN_ENCLOSED = ("--vehicle", "agv-cart", "--start", "5,10,0", "--goal", "22,10,0", "--time", "2")


@pytest.mark.parametrize("flag", ["--out", "--csv", "--geojson"])
def test_a_fifo_named_as_an_output_is_refused_and_kept(tmp_path, capsys, flag):
    fifo = tmp_path / "out.fifo"
    os.mkfifo(fifo)
    code, lines = run_cli(capsys, "plan", "--map", enclosed_map(tmp_path), *PLAN_ENCLOSED, flag, fifo)
    assert_one_line(code, lines, flag, "is a FIFO, not a regular file")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_a_device_named_as_an_output_is_refused(tmp_path, capsys):
    from planner.core.files import OutputSet, check_output_path, write_atomic
    from planner.errors import ConfigError

    with pytest.raises(ConfigError, match="is a character device"):
        check_output_path("/dev/null", "--out")  # refused before anything is written or renamed
    # a link to the device is the device: the link is kept, and so is /dev/null
    link = tmp_path / "null.json"
    link.symlink_to("/dev/null")
    code, lines = run_cli(capsys, "plan", "--map", enclosed_map(tmp_path), *PLAN_ENCLOSED, "--out", link)
    assert_one_line(code, lines, "--out", "is a character device")
    assert link.is_symlink() and stat.S_ISCHR(os.stat("/dev/null").st_mode)
    # the writers of the API refuse it too
    fifo = tmp_path / "f.json"
    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match="FIFO"):
        write_atomic(fifo, "{}")
    with OutputSet("0123abcd0123abcd") as outputs, pytest.raises(ConfigError, match="FIFO"):
        outputs.add(fifo, "{}")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.json", "m.pgm", "m.yaml", "null.json"]


# ------------------------------------------------------------ 14. stale temporaries, stale siblings


STAGE = """
import os, sys
from planner.core.files import OutputSet
outputs = OutputSet("deadbeefdeadbeef")
outputs.add(sys.argv[1], "{}")
print("staged", flush=True)
if sys.argv[2] == "die":
    os.kill(os.getpid(), 9)  # killed between staging and publishing
sys.stdin.readline()  # a live run, still rendering its other outputs
"""


def stage_in_subprocess(target, how):
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (os.getcwd(), os.environ.get("PYTHONPATH"))
                                                       if p))
    proc = subprocess.Popen([sys.executable, "-c", STAGE, str(target), how], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, env=env)
    assert proc.stdout.readline().strip() == "staged"
    if how == "die":
        assert proc.wait(timeout=60) == -9
    return proc


def test_temporaries_of_a_killed_run_are_removed_by_the_next_and_a_live_runs_are_kept(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    map_yaml = enclosed_map(tmp_path)
    live = stage_in_subprocess(out / "other.json", "live")  # first: its own staging would tidy the killed one's
    stage_in_subprocess(out / "plan.json", "die")
    try:
        killed = [p.name for p in out.iterdir() if p.name.startswith(".plan.")]
        alive = [p.name for p in out.iterdir() if p.name.startswith(".other.")]
        assert len(killed) == 1 and len(alive) == 1
        # what today's code names its temporaries, left by a run killed two days ago, and one of a moment ago
        old = out / ".plan.0123abcd.k2j4h5g6.tmp.json"
        old.write_text("{}")
        os.utime(old, (1e9, 1e9))
        recent = out / ".plan.0123abcd.x9y8z7w6.tmp.csv"
        recent.write_text("")
        code = main(["plan", "--map", map_yaml, *PLAN_ENCLOSED, "--out", str(out / "plan.json")])
        capsys.readouterr()
        assert code == 1
        left = sorted(p.name for p in out.iterdir())
        assert left == sorted(["plan.json", alive[0], recent.name]), left
    finally:
        live.stdin.close()
        live.wait(timeout=60)


def test_a_failed_plan_leaves_no_earlier_runs_files_beside_its_json(tmp_path, capsys):
    import json

    map_yaml = enclosed_map(tmp_path)
    outs = {"csv": tmp_path / "p.csv", "geojson": tmp_path / "p.geojson", "nav_path": tmp_path / "p.nav.yaml",
            "dxf": tmp_path / "p.dxf"}
    for path in outs.values():
        path.write_text("an earlier run's output\n")
    code = main(["plan", "--map", map_yaml, *PLAN_ENCLOSED, "--out", str(tmp_path / "p.json"),
                 "--csv", str(outs["csv"]), "--geojson", str(outs["geojson"]), "--nav-path", str(outs["nav_path"]),
                 "--dxf", str(outs["dxf"])])
    capsys.readouterr()
    assert code == 1
    report = json.loads((tmp_path / "p.json").read_text())
    assert report["status"] == "search_exhausted"
    # no path: nothing to put in the CSV, GeoJSON, Path or DXF, and none of the earlier run's is left
    assert not any(p.exists() for p in outs.values())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.pgm", "m.yaml", "p.json"]


# ------------------------------------------------------------ 15. a recording on a full disk


FULL_DISK = """
import resource, signal, sys
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG, as on a full disk
resource.setrlimit(resource.RLIMIT_FSIZE, (64 * 1024, 64 * 1024))  # ulimit -f 64
sys.argv = ["trailer-planner"] + sys.argv[1:]
from planner.cli.main import main
sys.exit(main())
"""


def run_with_a_full_disk(cwd, *args):
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (os.getcwd(), os.environ.get("PYTHONPATH"))
                                                       if p))
    proc = subprocess.run([sys.executable, "-c", FULL_DISK, *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=300)
    return proc.returncode, [line for line in proc.stderr.splitlines() if line.strip()]


@pytest.mark.parametrize("command", [
    ("limits", "tugger-train"),
    ("verify", "--map", "maps/parking.yaml", "--vehicle", "tugger-train", "PATH"),
])
def test_a_recording_on_a_full_disk_is_one_line_naming_it_and_leaves_nothing(tmp_path, command):
    import json

    from planner.io.pathio import path_to_dict
    from planner.model.path import Segment, TractorPath

    repo = os.getcwd()
    out = tmp_path / "out"
    path_file = tmp_path / "p.json"
    path_file.write_text(json.dumps(path_to_dict(TractorPath(Pose(8, 7, 0), (Segment(0.0, 1, 30.0),)))))
    args = [str(path_file) if a == "PATH" else os.path.join(repo, a) if a.startswith("maps/") else a
            for a in command]
    code, lines = run_with_a_full_disk(tmp_path, *args, "--rrd", out / "rec.rrd")
    assert_one_line(code, lines, f"cannot write {out / 'rec.rrd'}", "File too large")
    assert not out.exists() or list(out.iterdir()) == []


def test_a_full_disk_names_the_output_not_its_temporary(tmp_path):
    import subprocess
    import sys

    script = FULL_DISK.split("sys.argv")[0] + (
        "from planner.core.files import write_atomic\n"
        "try:\n"
        "    write_atomic(sys.argv[1], 'x' * 200_000)\n"
        "except OSError as exc:\n"
        "    print(exc.filename)\n")
    env = dict(os.environ, PYTHONPATH=os.getcwd())
    proc = subprocess.run([sys.executable, "-c", script, str(tmp_path / "big.json")], capture_output=True,
                          text=True, env=env, timeout=120)
    assert proc.stdout.strip() == str(tmp_path / "big.json"), proc.stderr
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------ 16. typed errors from the API


def api_misuse():
    from planner.analysis.turntest import turn_test
    from planner.chain.kinematics import simulate
    from planner.check.posecheck import check_pose
    from planner.io.mapio import save_map

    vehicle, grid = load_vehicle("agv-cart"), open_grid()
    return [
        ("steering_limit(None)", lambda: steering.steering_limit(None), "vehicle"),
        ("steering_limit('tugger-train')", lambda: steering.steering_limit("tugger-train"), "vehicle"),
        ("steering_limit([])", lambda: steering.steering_limit([]), "vehicle"),  # unhashable: no TypeError
        ("simulate(vehicle, None)", lambda: simulate(vehicle, None), "path"),
        ("simulate(None, path)", lambda: simulate(None, None), "vehicle"),
        ("turn_test(None)", lambda: turn_test(None), "vehicle"),
        ("save_map(grid, None)", lambda: save_map(grid, None), "yaml_path"),
        ("save_map(None, path)", lambda: save_map(None, "m.yaml"), "grid"),
        ("check_pose(vehicle, grid, pose)", lambda: check_pose(vehicle, grid, Pose(5, 5, 0)), "grid"),
        ("check_pose(grid, vehicle, None)", lambda: check_pose(grid, vehicle, None), "pose"),
    ]


@pytest.mark.parametrize("index", range(len(api_misuse())))
def test_api_misuse_is_a_typed_error_naming_the_argument(index):
    from planner.errors import InputError

    label, call, field = api_misuse()[index]
    with pytest.raises(InputError) as info:
        call()
    assert info.value.field == field, label


def test_check_pose_with_grid_and_vehicle_swapped_says_so():
    from planner.check.posecheck import check_pose
    from planner.errors import ConfigError

    with pytest.raises(ConfigError, match="swapped"):
        check_pose(load_vehicle("agv-cart"), open_grid(), Pose(5, 5, 0))


def test_read_provenance_takes_a_path(tmp_path):
    pytest.importorskip("ezdxf")
    from planner.errors import PathError
    from planner.io.dxf import DxfLayer, read_provenance, write_dxf

    path = write_dxf(tmp_path / "d.dxf", [DxfLayer("TP_X", polylines=(np.array([[0.0, 0.0], [1.0, 1.0]]),))],
                     provenance={"seed": 3})
    assert read_provenance(path) == {"seed": 3}
    assert read_provenance(str(path)) == {"seed": 3}
    (tmp_path / "bad.dxf").write_text("not a drawing\n")
    for bad, field in ((tmp_path / "bad.dxf", "path"), (tmp_path / "missing.dxf", "path"), (None, "doc")):
        with pytest.raises(PathError) as info:
            read_provenance(bad)
        assert info.value.field == field


# ------------------------------------------------------------ 18. messages in the user's terms


@pytest.mark.parametrize("joints", ["1e9,0,0,0", "400,0,0,0", "-181,0,0,0", "1e300,0,0,0"])
def test_check_pose_joints_out_of_range_name_the_flag_in_degrees(capsys, joints):
    code, lines = run_cli(capsys, "check-pose", "maps/yard.yaml", "--vehicle", "tugger-train", "--pose", "30,12,0",
                          "--joints", joints)
    assert_one_line(code, lines, "--joints", "[-180, 180] deg")
    assert "initial_joint_angles" not in lines[0] and "rad" not in lines[0]


def test_plan_start_joints_out_of_range_name_the_flag_in_degrees(capsys):
    code, lines = run_cli(capsys, "plan", "--map", "maps/yard.yaml", "--vehicle", "semitrailer",
                          "--start", "30,12,0", "--goal", "29,33,90", "--start-joints=1e9")
    assert_one_line(code, lines, "--start-joints", "[-180, 180] deg")


@pytest.mark.parametrize("name", ["x.jpg", "x.JPEG", "x", "x.png.txt"])
def test_png_output_with_another_suffix_is_refused(tmp_path, capsys, name):
    code, lines = run_cli(capsys, "show", "maps/yard.yaml", "--png", tmp_path / name)
    assert_one_line(code, lines, "--png", "must name a .png file")
    assert list(tmp_path.iterdir()) == []


def test_png_suffix_in_capitals_is_a_png(tmp_path, capsys):
    code, lines = run_cli(capsys, "show", "maps/yard.yaml", "--png", tmp_path / "x.PNG")
    assert code == 0, lines
    assert (tmp_path / "x.PNG").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


VEHICLE = """name: tiny
tractor: {{front: 1.6, rear: 0.4, width: 1.0, hitch_offset: {hitch}, max_curvature: {lock}}}
trailers:
  - {{tongue: 1.9, hitch_offset: {trailer_hitch}, joint_limit_deg: 60, front: 0.3, rear: 0.9, width: 0.9}}
"""


@pytest.mark.parametrize("values, field, words", [
    ({"lock": "1.0e-300"}, "tractor.max_curvature", "[0.0001, 1000] 1/m"),
    ({"lock": "1.0e+300"}, "tractor.max_curvature", "[0.0001, 1000] 1/m"),
    ({"lock": "0.00001"}, "tractor.max_curvature", "[0.0001, 1000] 1/m"),
    ({"hitch": "1.0e-300"}, "tractor.hitch_offset", "0 (on the axle) or have a magnitude of at least 0.001 m"),
    ({"hitch": "-1.0e-300"}, "tractor.hitch_offset", "0 (on the axle) or have a magnitude of at least 0.001 m"),
    ({"hitch": "1.0e+300"}, "tractor.hitch_offset", "must be in [-100, 100] m"),
    ({"trailer_hitch": "5.0e-4"}, "trailers[0].hitch_offset", "magnitude of at least 0.001 m"),
])
def test_absurdly_small_locks_and_offsets_are_refused_like_large_ones(tmp_path, capsys, values, field, words):
    fields = {"hitch": "0.55", "lock": "0.8", "trailer_hitch": "0.0"} | values
    (tmp_path / "v.yaml").write_text(VEHICLE.format(**fields))
    code, lines = run_cli(capsys, "limits", tmp_path / "v.yaml")
    assert_one_line(code, lines, field, words)


def test_zero_and_millimetre_offsets_and_a_10_km_lock_are_valid(tmp_path, capsys):
    for hitch, lock in (("0.0", "0.8"), ("-0.0", "0.8"), ("0.001", "0.8"), ("-0.001", "1.0e-4")):
        (tmp_path / "v.yaml").write_text(VEHICLE.format(hitch=hitch, lock=lock, trailer_hitch="0"))
        code, lines = run_cli(capsys, "limits", tmp_path / "v.yaml")
        assert code == 0, (hitch, lock, lines)
        capsys.readouterr()


def test_tractor_built_in_code_is_bounded_alike():
    from planner.errors import VehicleError
    from planner.model.vehicle import Body, Tractor

    with pytest.raises(VehicleError, match="max_curvature"):
        Tractor(Body(1.0, 0.5, 1.0), max_curvature=1e-300)
    with pytest.raises(VehicleError, match="hitch_offset"):
        Tractor(Body(1.0, 0.5, 1.0), hitch_offset=1e-300)
    assert math.isinf(Tractor(Body(1.0, 0.5, 1.0)).max_curvature)  # no lock, in code


def test_a_budget_spent_by_the_start_check_names_it(monkeypatch):
    # on a large grid's first plan the start check builds the distance field: that alone may spend the budget
    clock = FakeClock()
    real = posecheck.verify  # the start check (planner.check.posecheck.end_relief) verifies the standing chain

    def slow_verify(*args, **kwargs):
        clock.now += 10.0
        return real(*args, **kwargs)

    monkeypatch.setattr(posecheck, "verify", slow_verify)
    monkeypatch.setattr(heuristics, "goal_reachability",
                        lambda *a, **k: pytest.fail("the goal check ran on a spent budget"))
    result = plan(open_grid(), load_vehicle("agv-cart"), PlanRequest(start=Pose(8, 10, 0), goal=Pose(20, 10, 0),
                                                                      time_limit=0.5), clock=clock)
    assert result.status is PlanStatus.NO_PATH
    assert result.reason.startswith("the 0.5 s time budget ran out during the start check (10.00 s), before any "
                                    "planning"), result.reason
    assert "builds its distance field" in result.reason


def test_one_cleanup_removes_the_temporary_and_names_the_output(tmp_path):
    """atomic_path, write_atomic and OutputSet share the cleanup: the temporary goes, the error names the file."""
    import errno

    from planner.core import files

    target = tmp_path / "out.json"
    for folder in (False, True):
        tmp = tmp_path / ("staged" if folder else "staged.json")
        (tmp.mkdir() if folder else tmp.write_text("half"))
        with pytest.raises(OSError) as caught, files._removed_on_failure(tmp, target, folder=folder):
            raise OSError(errno.ENOSPC, "No space left on device", str(tmp))
        assert not tmp.exists() and caught.value.filename == str(target)
    tmp = tmp_path / "interrupted.json"
    tmp.write_text("half")
    with pytest.raises(KeyboardInterrupt), files._removed_on_failure(tmp, target):
        raise KeyboardInterrupt
    assert not tmp.exists()

    def full_disk(path):
        Path(path).write_text("half")
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    with pytest.raises(OSError) as caught:
        files.atomic_path(target, full_disk)
    assert caught.value.filename == str(target)
    with files.OutputSet("test-run-0001") as outputs, pytest.raises(OSError) as caught:
        outputs.add_file(target, full_disk)
    assert caught.value.filename == str(target)
    assert sorted(p.name for p in tmp_path.iterdir()) == []
