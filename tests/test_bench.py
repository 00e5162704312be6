"""The benchmark runner: its JSON, its tables, and that no result is lost when a worker fails.

These test the code, not the speed: nothing here asserts a time.
"""

import argparse
import json
import os

import numpy as np
import pytest

from planner.bench import command, pool, scaling, scenario, stats, suite, tables, tasks
from planner.errors import ConfigError
from planner.io.mapio import save_map
from planner.model.grid import OccupancyGrid
from planner.pipeline import PlanStatus

ROW_FIELDS = {
    "scenario", "planner", "time_limit", "runs", "errors", "successes", "success_rate", "statuses", "failed_checks",
    "time_to_first_solution", "time_to_first_verified", "total_time_median", "length_ratio", "repairs",
    "peak_theta_ratio", "min_clearance_per_unit", "min_clearance", "max_off_tracking", "cusps",
}
RUN_FIELDS = {
    "kind", "scenario", "query", "planner", "seed", "time_limit", "status", "ok", "error", "reason",
    "time_to_first_solution", "time_to_first_verified", "total_time", "attempts", "repairs", "turning_radius",
    "violations", "baseline",
}
PATH_FIELDS = {"length", "cusps", "peak_theta_ratio", "peak_theta_deg", "joint_limits_deg", "min_clearance_per_unit",
               "max_off_tracking"}
BASELINE_FIELDS = {"status", "found", "turning_radius", "planning_time", "time_to_first_solution", "length",
                   "chain_passed", "violations", "first_violation", "verify_time"}


@pytest.fixture
def tiny_scenario(tmp_path):
    """A 30 m x 20 m room with one block, one query for the Auriga-alpha-like robot, 2 seeds, 1 planner."""
    values = np.zeros((200, 300), np.int8)
    values[:3] = values[-3:] = 100
    values[:, :3] = values[:, -3:] = 100
    values[60:140, 120:160] = 100
    save_map(OccupancyGrid(values=values, resolution=0.1), tmp_path / "tiny.yaml")
    path = tmp_path / "tiny-scenario.yaml"
    path.write_text(
        "name: tiny\n"
        "map: tiny.yaml\n"
        "vehicle: auriga-alpha-like\n"
        "queries:\n"
        "  - {start: {x: 8.0, y: 4.0, yaw_deg: 0}, goal: {x: 24.0, y: 15.0, yaw_deg: 90}, label: round the block}\n"
        # an iteration count ends each run, the same on a loaded machine; the time limit is only a cap
        "request: {max_iterations: 500}\n"
        "quick: {planners: [rrtconnect], seeds: 2, time_limit: 300.0}\n",
        encoding="utf-8",
    )
    return path


def _check_document(doc, jobs):
    assert doc["schema"] == suite.SCHEMA
    assert doc["suite"] == "quick"
    assert {"platform", "cpu_count", "python"} <= set(doc["machine"])
    assert doc["versions"]["ompl"] and doc["versions"]["numpy"]
    assert doc["config"]["jobs"] == jobs
    [scenario] = doc["scenarios"]
    assert scenario["seeds"] == [0, 1] and scenario["planners"] == ["rrtconnect"]
    assert scenario["map"].endswith("tiny.yaml")

    [row] = doc["rows"]
    assert ROW_FIELDS <= set(row), ROW_FIELDS - set(row)
    assert row["runs"] == 2 and row["errors"] == 0
    for key in ("time_to_first_solution", "time_to_first_verified"):
        assert set(row[key]) == {"median", "p95", "reached", "runs"}

    assert len(doc["runs"]) == 2
    assert sorted(r["seed"] for r in doc["runs"]) == [0, 1]
    for run in doc["runs"]:
        assert RUN_FIELDS <= set(run), RUN_FIELDS - set(run)
        assert run["error"] is None
        assert run["status"] in {s.value for s in PlanStatus}
        if run["ok"]:
            assert PATH_FIELDS <= set(run)
            assert len(run["min_clearance_per_unit"]) == 3  # tractor and two carts
        assert BASELINE_FIELDS <= set(run["baseline"])

    [base] = doc["baseline"]
    assert base["scenario"] == "tiny" and base["runs"] == 2
    assert set(base["by_planner"]) == {"rrtconnect"}
    assert doc["failures"] == [] and doc["scaling"] is None


@pytest.mark.parametrize("jobs", [1, 2])
def test_runner_writes_complete_json(tiny_scenario, tmp_path, jobs, capsys):
    out = tmp_path / "out" / "bench.json"
    code = command.main(["--scenario", str(tiny_scenario), "--jobs", str(jobs), "--out", str(out), "--no-progress"])
    assert code == 0
    _check_document(json.loads(out.read_text()), jobs)
    # written through a temporary file: nothing else is left in the folder
    assert os.listdir(out.parent) == ["bench.json"]
    printed = capsys.readouterr().out
    assert "tiny" in printed and "rrtconnect" in printed and "baseline" in printed and "all runs" in printed


def test_bench_command_glue(tiny_scenario, tmp_path):
    parser = argparse.ArgumentParser(prog="trailer-planner")
    command.register(parser.add_subparsers(dest="command"))
    out = tmp_path / "cli.json"
    args = parser.parse_args(["bench", "--scenario", str(tiny_scenario), "--jobs", "1", "--out", str(out),
                              "--no-progress", "--no-baseline"])
    assert args.func(args) == 0
    doc = json.loads(out.read_text())
    assert all(r["baseline"] is None for r in doc["runs"])
    assert doc["config"]["baseline"] is False


def test_bad_scenario_is_one_line_and_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("map: warehouse\nvehicle: tugger-train\nquick: {planners: [prm]}\n", encoding="utf-8")
    assert command.main(["--scenario", str(bad), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "planners" in err and "prm" in err


@pytest.mark.parametrize("text,field", [
    ("vehicle: tugger-train\nquick: {}\n", "map"),
    ("map: nowhere.yaml\nvehicle: tugger-train\nquick: {}\n", "map"),
    ("map: warehouse\nvehicle: tugger-train\nquick: {seeds: 0}\n", "quick.seeds"),
    ("map: warehouse\nvehicle: tugger-train\nquick: {queries: [7]}\n", "quick.queries"),
    ("map: warehouse\nvehicle: tugger-train\nrequest: {radius_margin: 0.5}\nquick: {}\n", "request.radius_margin"),
    ("map: warehouse\nvehicle: tugger-train\nrequest: {start: 1}\nquick: {}\n", "request.start"),
    ("map: warehouse\nvehicle: tugger-train\nspeed: 3\n", "speed"),
    ("map: warehouse\nvehicle: tugger-train\nquick: {time_limit: true}\n", "quick.time_limit"),
    ("map: warehouse\nvehicle: tugger-train\nrequest: {max_expansions: 0}\nquick: {}\n", "request.max_expansions"),
    ("map: warehouse\nvehicle: tugger-train\nrequest: {max_iterations: 1.5}\nquick: {}\n", "request.max_iterations"),
    ("map: warehouse\nvehicle: tugger-train\nrequest: {max_expansion: 9}\nquick: {}\n", "request.max_expansion"),
    ("map: warehouse\nvehicle: tugger-train\nquick: {max_expansions: -1}\n", "quick.max_expansions"),
    ("map: warehouse\nvehicle: tugger-train\nquick: {max_iterations: 10000000000}\n", "quick.max_iterations"),
    ("map: warehouse\nvehicle: tugger-train\nquick: {max_expansion: 9}\n", "quick.max_expansion"),
    ("map: warehouse\nvehicle: tugger-train\nquick: {chain_search: false}\n", "quick.chain_search"),
    ("map: warehouse\nvehicle: tugger-train\nqueries:\n"
     "  - {start: {x: 1, y: 2, yaw_deg: .nan}, goal: {x: 1, y: 2, yaw_deg: 0}}\nquick: {}\n",
     "queries[0].start.yaw_deg"),
])
def test_scenario_errors_name_the_field(tmp_path, text, field):
    path = tmp_path / "s.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        scenario.load_scenario(path, "quick")
    assert info.value.field == field


def test_counts_come_from_the_request_and_each_suite(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("map: warehouse\nvehicle: tugger-train\n"
                    "request: {max_iterations: 500, max_expansions: 3000, allow_reverse: true}\n"
                    "quick: {seeds: 1, max_expansions: 20000}\nfull: {seeds: 1}\n", encoding="utf-8")
    quick, full = scenario.load_scenario(path, "quick"), scenario.load_scenario(path, "full")
    assert quick.request == {"max_iterations": 500, "max_expansions": 20000, "allow_reverse": True}
    assert full.request == {"max_iterations": 500, "max_expansions": 3000, "allow_reverse": True}
    # each plan task carries them to the PlanRequest it builds
    request = tasks.plan_request(tasks.plan_tasks([quick])[0])
    assert (request.sampling.max_iterations, request.search.max_expansions, request.allow_reverse) == (500, 20000, True)


def test_bundled_scenarios_load_for_both_suites():
    files = scenario.scenario_files()
    assert files
    for name in scenario.SUITES:
        loaded = [scenario.load_scenario(p, name) for p in files]
        assert any(loaded)
        for sc in filter(None, loaded):
            assert sc.queries and sc.planners and sc.seeds


# ------------------------------------------------------------ failing workers
# Module-level, so that worker processes can unpickle them by name.


def _flaky_worker(task):
    if task["mode"] == "raise":
        raise RuntimeError(f"boom on seed {task['seed']}")
    if task["mode"] == "die":
        os._exit(3)  # the process vanishes, as on a crash in OMPL
    return {"kind": "plan", "seed": task["seed"], "ok": True, "error": None}


def _fails_on_seed_1(task):
    if task["seed"] == 1:
        raise RuntimeError("injected failure")
    return tasks.run_plan_task(task)


def test_a_failing_or_dying_worker_is_recorded_not_lost():
    modes = ["ok", "raise", "ok", "die", "ok", "ok"]
    tasks = [{"kind": "plan", "scenario": "s", "query": 0, "planner": "bitstar", "seed": k, "time_limit": 1.0,
              "mode": m} for k, m in enumerate(modes)]
    results = pool.run_tasks(tasks, _flaky_worker, jobs=2)
    assert [r["seed"] for r in results] == list(range(len(tasks)))
    for r, mode in zip(results, modes):
        if mode == "ok":
            assert r["ok"] and r["error"] is None
        else:
            assert not r["ok"] and r["error"]
    assert "boom on seed 1" in results[1]["error"]
    assert "died" in results[3]["error"]


def test_suite_keeps_the_other_runs_when_one_fails(tiny_scenario):
    doc = suite.run_suite([tiny_scenario], jobs=2, progress=False, plan_worker=_fails_on_seed_1)
    assert len(doc["runs"]) == 2
    [failure] = doc["failures"]
    assert failure["seed"] == 1 and "injected failure" in failure["error"]
    [row] = doc["rows"]
    assert row["runs"] == 2 and row["errors"] == 1
    assert "tiny" in tables.format_table(doc["rows"], doc["baseline"])


def test_run_plan_task_returns_the_error_instead_of_raising(tmp_path):
    task = tasks.plan_tasks([scenario.Scenario(
        name="gone", description="", map=str(tmp_path / "missing.yaml"), vehicle="tugger-train",
        queries=(scenario.QuerySpec((0.0, 0.0, 0.0), (1.0, 0.0, 0.0)),), query_indices=(0,), planners=("bitstar",),
        seeds=(0,), time_limit=1.0)])[0]
    record = tasks.run_plan_task(task)
    assert record["error"] and "missing.yaml" in record["error"]
    assert record["ok"] is False and record["seed"] == 0


# ---------------------------------------------------------------- aggregation


def test_percentiles_count_runs_that_never_got_there_as_slowest():
    st = stats.time_stats([0.1, 0.2, None, None])
    assert st["reached"] == 2 and st["runs"] == 4
    assert st["median"] == float("inf") and st["p95"] == float("inf")
    st = stats.time_stats([0.1, 0.3, 0.2])
    assert st["median"] == pytest.approx(0.2)
    assert stats.time_stats([])["median"] is None


def test_synthetic_maps_leave_the_scaling_query_free():
    grid = scaling.synthetic_map(25.0)
    assert grid.rows == grid.cols == 500
    start, goal = scaling._scaling_query(25.0, scaling.tugger_chain(4).total_length)
    assert grid.free_at([[start.x, start.y], [goal.x, goal.y]]).all()
    assert grid.occupied.any()
    assert [scaling.tugger_chain(n).n_trailers for n in (0, 1, 3)] == [0, 1, 3]
    assert scaling.tugger_chain(3).trailers[-1].hitch_offset == 0.0


def test_the_suite_ships_with_the_package():
    """``trailer-planner bench`` needs no source tree: its scenarios and maps are package data."""
    import tomllib
    from pathlib import Path

    import planner

    package = Path(planner.__file__).resolve().parent
    assert scenario.SCENARIO_DIR.is_relative_to(package)
    globs = tomllib.loads((package.parent / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"][
        "planner"]
    # setuptools reads the globs as pathlib does ("**" is any depth, the folder itself included)
    shipped = {p for g in globs for p in package.glob(g) if p.is_file()}
    data = [p for p in (package / "bench").rglob("*")
            if p.is_file() and p.suffix not in {".py", ".pyc"} and "__pycache__" not in p.parts]
    assert any(p.suffix == ".yaml" for p in data) and any(p.suffix == ".pgm" for p in data)
    for p in data:
        assert p in shipped, f"{p.relative_to(package)} is not shipped as package data"


def test_a_query_the_chain_cannot_stand_in_is_refused_before_planning(tmp_path, capsys):
    bad = tmp_path / "bad-pose.yaml"
    # the tugger at this start noses into rack 0 (x 14.3-16.7)
    bad.write_text("map: warehouse\nvehicle: tugger-train\nqueries:\n"
                   "  - {label: into the rack, start: {x: 14.0, y: 14.0, yaw_deg: 0},"
                   " goal: {x: 42, y: 5.3, yaw_deg: 0}}\n"
                   "quick: {planners: [rrtconnect], seeds: 1, time_limit: 1.0}\n", encoding="utf-8")
    assert command.main(["--scenario", str(bad), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "queries[0]" in err and "start" in err and "not the planner" in err


def test_the_suite_loads_from_a_copy_of_what_an_install_ships(tmp_path):
    """The package as setuptools would install it (its modules and package data, no source tree)."""
    import shutil
    import subprocess
    import sys
    import tomllib
    from pathlib import Path

    import planner

    package = Path(planner.__file__).resolve().parent
    globs = tomllib.loads((package.parent / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"][
        "planner"]
    shipped = {p for p in package.rglob("*.py") if "__pycache__" not in p.parts}
    shipped |= {p for g in globs for p in package.glob(g) if p.is_file()}
    for p in shipped:
        target = tmp_path / "site" / "planner" / p.relative_to(package)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(p, target)
    site = str(tmp_path / "site")
    code = ("import planner, planner.bench.scenario as s\n"
            f"assert planner.__file__.startswith({site!r}), planner.__file__\n"
            "files = s.scenario_files()\n"
            "loaded = [s.load_scenario(f, suite) for f in files for suite in s.SUITES]\n"
            "print(len(files), sum(x is not None for x in loaded))\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env={"PYTHONPATH": str(tmp_path / "site")},
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    n_files, n_loaded = map(int, out.stdout.split())
    assert n_files == len(scenario.scenario_files()) and n_loaded >= n_files


def test_ompl_logs_load_into_the_planner_arena_database(tiny_scenario, tmp_path, capsys):
    """``--ompl-log`` writes logs that OMPL's own ``ompl_benchmark_statistics`` turns into its database."""
    import sqlite3
    import subprocess
    import sys
    from pathlib import Path

    logs = tmp_path / "logs"
    code = command.main(["--scenario", str(tiny_scenario), "--jobs", "1", "--ompl-log", str(logs), "--no-progress",
                         "--out", str(tmp_path / "bench.json")])
    assert code == 0
    assert sorted(os.listdir(logs)) == ["tiny-q0.log"]
    db = tmp_path / "bench.db"
    # the console script the ompl wheel installs beside this interpreter, run as a user runs it
    script = Path(sys.executable).parent / "ompl_benchmark_statistics"
    assert script.is_file(), f"the ompl wheel's ompl_benchmark_statistics is not installed beside {sys.executable}"
    proc = subprocess.run([str(script), str(logs / "tiny-q0.log"), "-d", str(db)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / "bench.json").read_text())
    con = sqlite3.connect(db)
    try:
        [(name, runcount, version, timelimit, query_index)] = con.execute(
            "SELECT name, runcount, version, timelimit, query_index FROM experiments").fetchall()
        assert (name, runcount, query_index) == ("tiny-q0", 2, 0)
        assert version.startswith("trailer-planner ") and timelimit == pytest.approx(300.0, abs=1e-12)
        planners = dict(con.execute("SELECT id, name FROM plannerConfigs").fetchall())
        assert sorted(planners.values()) == ["tractor_only_rrtconnect", "trailer_planner_rrtconnect"]
        rows = con.execute("SELECT plannerid, seed, solved, time, status, peak_joint_ratio, expansions "
                           "FROM runs ORDER BY plannerid, seed").fetchall()
        statuses = [v for (v,) in con.execute("SELECT description FROM enums WHERE name='status' ORDER BY value")]
        stages = [v for (v,) in con.execute("SELECT description FROM enums WHERE name='stage' ORDER BY value")]
        stage_rows = con.execute("SELECT seed, stage FROM runs WHERE plannerid = (SELECT id FROM plannerConfigs "
                                 "WHERE name = 'trailer_planner_rrtconnect') ORDER BY seed").fetchall()
    finally:
        con.close()
    plan_rows = [r for r in rows if planners[r[0]] == "trailer_planner_rrtconnect"]
    base_rows = [r for r in rows if planners[r[0]] == "tractor_only_rrtconnect"]
    assert [r[1] for r in plan_rows] == [0, 1] and [r[1] for r in base_rows] == [0, 1]
    by_seed = {r["seed"]: r for r in doc["runs"]}
    for _, seed, solved, time, status, ratio, _expansions in plan_rows:
        run = by_seed[seed]
        assert bool(solved) == run["ok"]
        assert time == pytest.approx(run["total_time"], rel=1e-12)
        assert statuses[status] == run["status"]
        if run["ok"]:
            assert ratio == pytest.approx(run["peak_theta_ratio"], rel=1e-12)
        else:
            assert ratio is None
    # the stage that delivered, by the name the run reports ("tractor": stage 1, "chain": stage 2); a run
    # without a stage (none delivered) is NULL
    assert stages[:2] == ["tractor", "chain"]
    assert any(by_seed[seed]["stage"] is not None for seed, _ in stage_rows)
    for seed, stage in stage_rows:
        assert (None if stage is None else stages[stage]) == by_seed[seed]["stage"]
    for _, seed, solved, time, _status, _ratio, _expansions in base_rows:
        assert bool(solved) == by_seed[seed]["baseline"]["chain_passed"]
        assert time == pytest.approx(by_seed[seed]["baseline"]["planning_time"], rel=1e-12)
    assert "OMPL benchmark log" in capsys.readouterr().out


def test_ompl_log_folder_is_checked_before_the_runs(tmp_path, tiny_scenario, capsys):
    (tmp_path / "file").write_text("x")
    code = command.main(["--scenario", str(tiny_scenario), "--ompl-log", str(tmp_path / "file"), "--no-progress"])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""  # refused before any plan ran
    assert err.strip() == f"python -m planner.bench: --ompl-log = '{tmp_path / 'file'}': exists and is not a folder"
