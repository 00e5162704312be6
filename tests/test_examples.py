"""The README's first command and the examples run, headless, as a user would run them."""

import contextlib
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from planner.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
# the examples import the checkout's package, as they do when run from it
ENV = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
# counts decide the plans, so a loaded machine gives the same outcome; the time limit is only a cap
COUNTED = ["--iterations", "1000", "--max-expansions", "20000"]


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """The README's demo, run once for the tests that read what it wrote: (exit code, stdout, its folder)."""
    folder = tmp_path_factory.mktemp("demo")
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main(["demo", "--out", str(folder), *COUNTED, "--time", "300"])
    return code, printed.getvalue(), folder


def test_demo_writes_every_output(demo):
    code, out, tmp_path = demo
    assert code == 0, out
    for name in ("plan.json", "plan.csv", "envelopes.geojson", "plan.rrd", "plan.png", "warehouse.yaml"):
        assert (tmp_path / name).stat().st_size > 0, name
    data = json.loads((tmp_path / "plan.json").read_text())
    assert data["status"] == "success" and data["report"]["passed"]
    assert data["provenance"]["versions"]["ompl"]
    assert str(tmp_path) in out


def test_demo_shows_what_the_tractor_planned_alone_does_to_the_carts(demo):
    """Issue 24 item 10: the demo's story. Its plan passes at once, so the comparison is the tractor planned
    alone (the same BIT*, run towards the tractor's shortest path): a cart of that path clips a rack."""
    code, out, _ = demo
    line = next(x for x in out.splitlines() if x.startswith("for comparison, the tractor alone"))
    assert "iterations" in line and "trailer" in line and "clearance" in line and "drawn in the picture" in line


def test_api_example_runs(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / "plan_api.py"), str(tmp_path),
                           *COUNTED, "--time-limit", "300"], capture_output=True, text=True, timeout=600, env=ENV)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.startswith("success")
    rows = (tmp_path / "trajectory.csv").read_text().splitlines()
    assert rows[0].startswith("s,x,y,yaw") and len(rows) > 10


def test_cli_verify_writes_recording_and_picture(tmp_path, capsys, demo):
    code, out, folder = demo
    assert code == 0, out
    args = ["verify", "--map", str(folder / "warehouse.yaml"), "--vehicle", "tugger-train",
            str(folder / "plan.json"), "--rrd", str(tmp_path / "v.rrd"), "--png", str(tmp_path / "v.png"),
            "--json"]
    assert main(args) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["passed"] and report["provenance"]["config"]["vehicle"] == "tugger-train"
    assert (tmp_path / "v.rrd").stat().st_size > 10_000
    assert (tmp_path / "v.png").stat().st_size > 10_000


def test_review_example_refuses_bad_counts_like_plan(tmp_path):
    # the same options, checks and words as `plan`: one line on stderr, exit 2, nothing written
    cases = (("--max-expansions", "0", "must be a positive integer"),
             ("--max-expansions", "10000000000", "must be an integer in [1, 1000000000]"),
             ("--iterations", "-2", "must be a positive integer"))
    # the three runs are independent (each only starts and refuses): side by side, not one after another
    procs = [subprocess.Popen([sys.executable, str(ROOT / "examples" / "review_recording.py"), str(tmp_path / "out"),
                               option, value], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
             for option, value, _ in cases]
    for proc, (option, value, says) in zip(procs, cases):
        _, err = proc.communicate(timeout=300)
        err = err.strip()
        assert proc.returncode == 2 and err == f"review_recording: {option} = {value}: {says}", err
        assert not (tmp_path / "out").exists()
