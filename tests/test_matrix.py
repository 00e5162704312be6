"""Feasibility matrices on a real dask.distributed LocalCluster (2 worker processes started here).

Every plan is bounded by ``max_iterations`` (stage 2: ``max_expansions``; two pairs
need the chain search) with a time limit that is only a
safety cap, and each pair's seed comes from the pair, so every outcome
compared here is deterministic; nothing is decided by a clock.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import signal
from pathlib import Path

import pytest

import planner
from planner.cli.main import main
from planner.errors import ConfigError
from planner.matrices.journal import Journal
from planner.matrices.stations import load_stations, stations_from_dict, tractor_pose_for
from planner.matrices.table import ERROR, chunk_sizes, matrix, pair_seed
from planner.pipeline import PlanRequest, PlanStatus

distributed = pytest.importorskip("distributed")

ROOT = Path(__file__).resolve().parents[1]
MAP = ROOT / "maps" / "warehouse.yaml"
VEHICLE = "auriga-alpha-like"
REQUEST = {"max_iterations": 400, "max_expansions": 20000, "time_limit": 300.0, "seed": 0}
STATIONS = {"stations": [
    {"name": "west", "x": 8.0, "y": 5.0, "yaw_deg": 0},
    {"name": "middle", "x": 26.0, "y": 6.0, "yaw_deg": 0, "tags": ["staging"]},
    {"name": "east", "x": 46.0, "y": 5.0, "yaw_deg": 180, "tags": ["staging"]},
    {"name": "aisle", "x": 25.7, "y": 18.0, "yaw_deg": 90, "tags": ["aisle"]},
]}
STATUSES = {s.value for s in PlanStatus}


@pytest.fixture(scope="module")
def grid():
    return planner.load_map(MAP)


@pytest.fixture(scope="module")
def stations():
    return stations_from_dict(STATIONS)


@pytest.fixture(scope="module")
def cluster():
    from planner.matrices.cluster import local_cluster

    lc, client = local_cluster(2)
    try:
        client.wait_for_workers(2, timeout=60)
        yield client
    finally:
        client.close()
        lc.close()


@pytest.fixture(scope="module")
def reference(grid, stations):
    """The matrix planned serially in this process: what every distributed run must reproduce."""
    return matrix(grid, [VEHICLE], stations, request=REQUEST, backend="inline")


def _write_stations(path: Path, data: dict) -> Path:
    import yaml

    path.write_text(yaml.safe_dump(data))
    return path


# ------------------------------------------------------------------ the matrix itself

def test_small_matrix_on_a_local_cluster(grid, stations, cluster, reference, tmp_path):
    table = matrix(grid, [VEHICLE], stations, request=REQUEST, client=cluster, journal=tmp_path / "j.jsonl")
    assert table.backend == "dask" and table.workers == 2
    assert len(table) == 12 and table.planned == 12 and table.resumed == 0
    assert [r.key[1:] for r in table] == list(stations.ordered_pairs())
    for r in table:
        assert r.status in STATUSES, r
        assert r.seed == pair_seed(0, VEHICLE, r.from_station, r.to_station)
        if r.ok:
            assert r.length > 0 and r.travel_time > 0 and r.cusps == 0
            assert r.min_clearance >= 0.0 and r.clearance_unit in ("tractor", "trailer 1", "trailer 2")
            assert 0.0 < r.peak_joint_ratio <= 1.0 + 1e-9
        else:
            assert r.length is None and r.reason
    # these four stations in the open staging area and an aisle are all mutually reachable
    assert sum(r.ok for r in table) == 12
    # the CSV is the long form, one line per row, and the JSON carries every row
    lines = list(csv.DictReader(io.StringIO(table.to_csv())))
    assert len(lines) == 12 and lines[0]["vehicle"] == VEHICLE
    assert abs(float(lines[0]["travel_time_s"]) - table.rows[0].travel_time) < 1e-5
    assert json.loads(json.dumps(table.to_dict()))["run"]["planned"] == 12
    # every row is in the journal, after its header
    assert len((tmp_path / "j.jsonl").read_text().splitlines()) == 13
    assert [r.outcome() for r in table] == [r.outcome() for r in reference]
    # one worker (the serial reference, planned in this process) and two give the same matrix
    assert reference.workers == 1 and len({r.worker for r in reference}) == 1


# The cluster with one pair per task (max_chunk=1), both workers taking pairs in whatever order they come
# free, is compared with the serial reference in the default run by the killed-worker test below (whose
# other worker plans the same tasks), and with the default chunks by the test above: this third plan of the
# whole matrix on the cluster repeats them without a kill.
@pytest.mark.slow
def test_same_matrix_with_one_worker_and_two(grid, stations, cluster, reference):
    # one worker: the serial reference, planned in this process; two: the cluster, one pair per task so that
    # both workers take pairs in whatever order they come free
    two = matrix(grid, [VEHICLE], stations, request=REQUEST, client=cluster, max_chunk=1)
    assert reference.workers == 1 and len({r.worker for r in reference}) == 1 and two.workers == 2
    assert two.chunks == 12
    assert [r.outcome() for r in reference] == [r.outcome() for r in two]


@pytest.mark.slow  # its own worker process starts (imports): long on a loaded machine
def test_same_matrix_in_one_worker_process_without_dask(grid, stations, reference):
    one = matrix(grid, [VEHICLE], stations, request=REQUEST, backend="processes", workers=1)
    assert one.backend == "processes" and one.workers == 1 and len({r.worker for r in one}) == 1
    assert [r.outcome() for r in one] == [r.outcome() for r in reference]


def test_a_worker_killed_mid_run_leaves_a_complete_matrix(grid, stations, cluster, reference):
    seen = {}

    def kill_one(rows):
        if seen:
            return
        busy = {addr: keys for addr, keys in cluster.processing().items() if keys}
        assert busy, "no worker is planning after the first rows came back"
        addr = sorted(busy)[0]
        pid = cluster.run(os.getpid, workers=[addr])[addr]
        name = next(r.worker for r in rows).split(":")[0] + f":{pid}"
        seen.update(pid=pid, name=name, before=sum(r.worker == name for r in rows))
        os.kill(pid, signal.SIGKILL)

    events: list[str] = []
    table = matrix(grid, [VEHICLE], stations, request=REQUEST, client=cluster, max_chunk=1, on_rows=kill_one,
                   on_event=events.append)
    assert seen, "the worker was never killed"
    assert table.complete and len(table) == 12
    assert table.workers == 2 and table.chunks == 12  # one pair per task, as submitted (the killed one once)
    # the replaced worker is one line (Dask's own logs of it stay off stderr)
    assert len(events) == 1 and "a worker process died" in events[0] and "run again" in events[0], events
    # the killed worker produced nothing after it died: its task ran again elsewhere
    assert sum(r.worker == seen["name"] for r in table) == seen["before"]
    assert [r.outcome() for r in table] == [r.outcome() for r in reference]
    cluster.wait_for_workers(2, timeout=60)  # the nanny has replaced it


@pytest.mark.slow  # its own worker processes start (imports): long on a loaded machine
def test_without_dask_a_dead_worker_process_is_replaced_and_its_plans_run_again(grid, stations, reference):
    import multiprocessing

    killed = []

    def kill_one(rows):
        if killed:
            return
        children = multiprocessing.active_children()
        assert children, "the pool has no worker process to kill"
        killed.append(children[0].pid)
        os.kill(children[0].pid, signal.SIGKILL)

    events: list[str] = []
    table = matrix(grid, [VEHICLE], stations, request=REQUEST, backend="processes", workers=2, max_chunk=1,
                   on_rows=kill_one, on_event=events.append)
    assert killed and table.complete and len(table) == 12
    assert len(events) == 1 and "a worker process died while planning" in events[0], events
    assert [r.outcome() for r in table] == [r.outcome() for r in reference]


class _Interrupt(Exception):
    pass


def test_resume_after_an_interrupted_run_plans_only_what_is_missing(grid, stations, cluster, reference, tmp_path):
    journal = tmp_path / "m.journal.jsonl"
    first: list = []

    def stop(rows):
        first.extend(rows)
        if len(first) >= 3:
            raise _Interrupt

    with pytest.raises(_Interrupt):
        matrix(grid, [VEHICLE], stations, request=REQUEST, client=cluster, journal=journal, max_chunk=1,
               on_rows=stop)
    kept = {r.key: r for r in first}
    assert 3 <= len(kept) < 12
    # a crash in the middle of writing leaves a torn last line: it is dropped, not an error
    with open(journal, "a") as fh:
        fh.write('{"vehicle": "auriga-al')
    again: list = []
    table = matrix(grid, [VEHICLE], stations, request=REQUEST, client=cluster, journal=journal, resume=True,
                   on_rows=again.extend)
    assert table.resumed == len(kept) and table.planned == 12 - len(kept)
    assert {r.key for r in again} == {r.key for r in reference} - set(kept)
    for key, row in kept.items():  # read back, not planned again: same worker, same timing
        got = table.row(*key)
        assert (got.worker, got.plan_time) == (row.worker, row.plan_time)
    assert [r.outcome() for r in table] == [r.outcome() for r in reference]
    # the journal is whole again: header + 12 rows
    assert len(journal.read_text().splitlines()) == 13
    with pytest.raises(ConfigError, match="other inputs"):
        matrix(grid, [VEHICLE], stations, request=dict(REQUEST, seed=1), client=cluster, journal=journal,
               resume=True)


def test_cli_matrix_writes_every_output_and_resumes_a_finished_run(cluster, tmp_path, capsys):
    st = _write_stations(tmp_path / "st.yaml", {"stations": STATIONS["stations"][1:],
                                                "pairs": {"from_tags": ["staging"], "to_tags": ["aisle"]}})
    out = tmp_path / "m.csv"
    args = ["matrix", "--map", str(MAP), "--vehicle", VEHICLE, "--stations", str(st), "--iterations", "400",
            "--max-expansions", "20000", "--time", "60", "--scheduler", cluster.scheduler.address, "--out", str(out),
            "--json-file", str(tmp_path / "m.json"), "--png", str(tmp_path / "m.png"), "--no-progress"]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "2 planned, 0 from the journal" in printed
    rows = list(csv.DictReader(out.open()))
    assert [(r["from"], r["to"]) for r in rows] == [("middle", "aisle"), ("east", "aisle")]
    payload = json.loads((tmp_path / "m.json").read_text())
    assert payload["provenance"]["config"]["command"] == "matrix" and len(payload["rows"]) == 2
    assert payload["provenance"]["config"]["dask_distributed"] == distributed.__version__
    # both counts are the request's, recorded with the outputs
    for request in (payload["request"], payload["provenance"]["config"]["request"]):
        assert (request["max_iterations"], request["max_expansions"]) == (400, 20000)
    from PIL import Image

    from planner.core.outputs import PNG_RUN_ID

    for name in ("m-auriga-alpha-like.png", "m-map.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert Image.open(tmp_path / name).text[PNG_RUN_ID] == payload["provenance"]["run_id"]
    # the journal exists: running again needs --resume, which then plans nothing
    assert main(args) == 2
    assert "--resume" in capsys.readouterr().err
    assert main(args + ["--resume"]) == 0
    assert "0 planned, 2 from the journal" in capsys.readouterr().out
    # --json prints the matrix on stdout as every other command's --json does; the summary goes to stderr
    assert main(args + ["--resume", "--json"]) == 0
    captured = capsys.readouterr()
    printed = json.loads(captured.out)
    assert len(printed["rows"]) == 2 and printed["provenance"]["config"]["command"] == "matrix"
    assert "0 planned, 2 from the journal" in captured.err
    # the old --json FILE still writes the file, with a one-line note
    old = [a if a != "--json-file" else "--json" for a in args]
    assert main(old + ["--resume"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "--json-file" in err[0] and (tmp_path / "m.json").is_file()


@pytest.mark.slow  # its own worker processes start (imports): long on a loaded machine
def test_cli_stopped_by_sigterm_keeps_its_rows_and_resumes(cluster, tmp_path, capsys, reference):
    import subprocess
    import sys
    import time

    st = _write_stations(tmp_path / "st.yaml", STATIONS)
    out = tmp_path / "m.csv"
    journal = Path(f"{out}.journal.jsonl")
    args = ["matrix", "--map", str(MAP), "--vehicle", VEHICLE, "--stations", str(st), "--iterations", "400",
            "--time", "60", "--out", str(out), "--no-progress"]
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-m", "planner.cli", *args, "--workers", "1"], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # stop it as soon as the first row is in the journal (header + 1 line), whatever the clock says
        while proc.poll() is None and not (journal.exists() and len(journal.read_text().splitlines()) >= 2):
            time.sleep(0.02)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "--resume" in err.strip().splitlines()[-1]
    kept = len(journal.read_text().splitlines()) - 1
    assert 1 <= kept < 12 and not out.exists()
    # resumed on the test's cluster: the journal does not depend on where it runs
    assert main([*args, "--resume", "--scheduler", cluster.scheduler.address]) == 0
    assert f"{12 - kept} planned, {kept} from the journal" in capsys.readouterr().out
    rows = list(csv.DictReader(out.open()))
    assert [(r["from"], r["to"], r["status"]) for r in rows] == [
        (r.from_station, r.to_station, r.status) for r in reference]


# ------------------------------------------------------------------ bad input: exit 2, one line

def _bad(tmp_path, capsys, stations: dict, *extra: str) -> str:
    st = _write_stations(tmp_path / "bad.yaml", stations)
    rc = main(["matrix", "--map", str(MAP), "--vehicle", VEHICLE, "--stations", str(st),
               "--out", str(tmp_path / "m.csv"), "--no-progress", *extra])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert not (tmp_path / "m.csv").exists()
    return err


def test_duplicate_station_names_are_bad_input(tmp_path, capsys):
    data = {"stations": STATIONS["stations"][:2] + [dict(STATIONS["stations"][2], name="west")]}
    err = _bad(tmp_path, capsys, data)
    assert "stations[2].name" in err and "'west'" in err and "duplicate" in err


def test_unknown_goal_unit_is_bad_input(tmp_path, capsys):
    data = {"stations": [STATIONS["stations"][0], dict(STATIONS["stations"][1], goal_unit="caboose")]}
    err = _bad(tmp_path, capsys, data)
    assert "stations[middle].goal_unit" in err and "'caboose'" in err


def test_a_goal_unit_the_vehicle_lacks_is_bad_input(tmp_path, capsys):
    data = {"stations": [STATIONS["stations"][0], dict(STATIONS["stations"][1], goal_unit=5)]}
    err = _bad(tmp_path, capsys, data)
    assert "stations[middle].goal_unit" in err


@pytest.mark.stepped_path("a trailer goal unit docked by stage 2: the fits do not make this dock continuous")
def test_a_trailer_goal_unit_reaches_the_planner_or_is_refused_by_name(tmp_path, capsys, grid):
    data = {"stations": [STATIONS["stations"][0], dict(STATIONS["stations"][1], goal_unit="last")]}
    if "goal_unit" in PlanRequest.__dataclass_fields__:
        stations = stations_from_dict(data)
        table = matrix(grid, [VEHICLE], stations, request=REQUEST, backend="inline")
        assert all(r.status in STATUSES for r in table)
    else:
        err = _bad(tmp_path, capsys, data)
        assert "stations[middle].goal_unit" in err and "not support" in err


def test_a_station_outside_the_map_is_bad_input(tmp_path, capsys):
    data = {"stations": [STATIONS["stations"][0], dict(STATIONS["stations"][1], x=75.0)]}
    err = _bad(tmp_path, capsys, data)
    assert "stations[middle]" in err and "outside the map" in err


def test_an_unreachable_scheduler_is_bad_input(tmp_path, capsys):
    err = _bad(tmp_path, capsys, STATIONS, "--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", "1")
    assert "--scheduler" in err and "tcp://127.0.0.1:9" in err


def test_without_dask_scheduler_says_how_to_install_the_extra(tmp_path, capsys, monkeypatch):
    import planner.matrices.table as m

    monkeypatch.setattr(m, "_have_dask", lambda: False)
    err = _bad(tmp_path, capsys, STATIONS, "--scheduler", "tcp://127.0.0.1:8786")
    assert "trailer-planner[cluster]" in err and "--scheduler" in err


@pytest.mark.parametrize("option,value,says", [
    ("--max-expansions", "0", "must be a positive integer"),
    ("--max-expansions", "-5", "must be a positive integer"),
    ("--max-expansions", "10000000000", "[1, 1000000000]"),
    ("--iterations", "10000000000", "[1, 1000000000]"),
])
def test_counts_out_of_range_are_bad_input_named_as_options(tmp_path, capsys, option, value, says):
    # the same checks and words as `plan` gives for the same options
    err = _bad(tmp_path, capsys, STATIONS, option, value)
    assert f"{option} = {value}" in err and says in err, err
    rc = main(["plan", "--map", str(MAP), "--vehicle", VEHICLE, "--start", "8,5,0", "--goal", "26,6,0", option, value])
    assert rc == 2 and capsys.readouterr().err.strip() == err


def test_pairs_naming_unknown_stations_are_bad_input(tmp_path, capsys):
    err = _bad(tmp_path, capsys, dict(STATIONS, pairs=[["west", "nowhere"]]))
    assert "pairs[0].to" in err and "nowhere" in err


# ------------------------------------------------------------------ the pieces

def test_stations_pairs_all_listed_and_by_tags():
    assert len(stations_from_dict(STATIONS).ordered_pairs()) == 12
    listed = stations_from_dict(dict(STATIONS, pairs=[["west", "east"], {"from": "east", "to": "aisle"}]))
    assert listed.ordered_pairs() == (("west", "east"), ("east", "aisle"))
    tagged = stations_from_dict(dict(STATIONS, pairs={"from_tags": ["staging"]}))
    assert tagged.ordered_pairs() == tuple((a, b) for a in ("middle", "east")
                                           for b in ("west", "middle", "east", "aisle") if a != b)
    with pytest.raises(ConfigError, match="speed"):
        stations_from_dict({"stations": [dict(STATIONS["stations"][0], speed=1)]})


def test_a_trailer_station_puts_the_straight_chain_with_that_unit_on_the_pose():
    vehicle = planner.load_vehicle("tugger-train")
    st = stations_from_dict({"stations": [{"name": "dock", "x": 10, "y": 5, "yaw_deg": 90, "goal_unit": "last"}]})
    pose = tractor_pose_for(vehicle, st.stations[0])
    ahead = float(sum(vehicle.hitch_offsets) + sum(vehicle.tongues))
    assert abs(pose.x - 10.0) < 1e-9 and abs(pose.y - (5.0 + ahead)) < 1e-9 and abs(pose.yaw - math.pi / 2) < 1e-12
    # simulate the chain standing there: its last axle is on the station
    from planner.chain.kinematics import simulate
    from planner.model.path import Segment, TractorPath

    traj = simulate(vehicle, TractorPath(pose, (Segment(0.0, 1, 0.0),)))
    assert abs(traj.poses[0, -1, 0] - 10.0) < 1e-9 and abs(traj.poses[0, -1, 1] - 5.0) < 1e-9


def test_chunks_shrink_towards_the_end_and_cover_every_task():
    sizes = chunk_sizes(264, 2)
    assert sum(sizes) == 264 and max(sizes) == 8 and sizes[-1] == 1
    assert all(a >= b for a, b in zip(sizes, sizes[1:]))
    assert chunk_sizes(0, 2) == []


def test_pair_seeds_depend_on_the_pair_only():
    seeds = {pair_seed(0, VEHICLE, a, b) for a in "abcd" for b in "abcd" if a != b}
    assert len(seeds) == 12 and all(0 <= s < 2**31 for s in seeds)
    assert pair_seed(0, VEHICLE, "a", "b") != pair_seed(1, VEHICLE, "a", "b")


def test_a_failed_task_is_an_error_row_not_a_lost_matrix(grid, stations, monkeypatch):
    import planner.matrices.tasks as m  # where a worker calls plan()

    real = m.plan

    def fragile(grid_, vehicle, request, **keywords):  # plan()'s keywords: the worker's cache
        if abs(request.goal.x - 46.0) < 1e-9:  # every plan to "east" breaks
            raise RuntimeError("simulated failure inside the planner")
        return real(grid_, vehicle, request, **keywords)

    monkeypatch.setattr(m, "plan", fragile)
    table = matrix(grid, [VEHICLE], stations, request=REQUEST, backend="inline",
                   pairs=[("west", "east"), ("west", "middle")])
    bad, good = table.rows
    assert bad.status == ERROR and bad.reason == "RuntimeError: simulated failure inside the planner"
    assert good.status == "success" and not table.complete and table.errors == (bad,)


def test_an_unknown_planner_is_refused_before_anything_runs(grid, stations):
    with pytest.raises(ConfigError, match="nonesuch"):
        matrix(grid, [VEHICLE], stations, request=dict(REQUEST, planner="nonesuch"), backend="inline")


def test_kept_paths_come_back_from_the_journal(grid, stations, tmp_path):
    pairs = [("west", "east"), ("east", "aisle")]
    journal = tmp_path / "p.jsonl"
    table = matrix(grid, [VEHICLE], stations, request=REQUEST, backend="inline", pairs=pairs, keep_paths=True,
                   journal=journal)
    again = matrix(grid, [VEHICLE], stations, request=REQUEST, backend="inline", pairs=pairs, keep_paths=True,
                   journal=journal, resume=True)
    assert again.planned == 0 and again.resumed == 2
    for a, b in zip(table, again):
        assert a.ok and abs(a.path.length - a.length) < 1e-9
        assert a.path.segments == b.path.segments and a.path.start == b.path.start


def test_journal_refuses_to_overwrite_and_reads_back(tmp_path):
    path = tmp_path / "j.jsonl"
    with Journal(path, "f1") as j:
        j.append([{"a": 1}, {"a": 2}])
    with pytest.raises(ConfigError, match="exists"):
        Journal(path, "f1")
    assert Journal(path, "f1", resume=True).records == [{"a": 1}, {"a": 2}]


def test_stations_file_round_trip(tmp_path):
    st = load_stations(_write_stations(tmp_path / "s.yaml", STATIONS))
    assert st.names == ("west", "middle", "east", "aisle")
    assert abs(st.by_name("east").pose.yaw - math.pi) < 1e-12


def test_the_example_stations_file_matches_the_benchmark():
    from benchmarks.bench_matrix import STATIONS as BENCH

    st = load_stations(ROOT / "examples" / "warehouse.stations.yaml")
    assert len(st.ordered_pairs()) == 132
    assert [(s.name, s.pose.x, s.pose.y) for s in st] == [(n, x, y) for n, x, y, _ in BENCH]
    assert all(abs(s.pose.yaw - math.atan2(math.sin(math.radians(a)), math.cos(math.radians(a)))) < 1e-12
               for s, (_, _, _, a) in zip(st, BENCH))
