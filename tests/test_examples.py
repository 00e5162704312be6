"""The README's first command and the examples run, headless, as a user would run them."""

import json
import subprocess
import sys
from pathlib import Path


from planner.cli import main

ROOT = Path(__file__).resolve().parents[1]
# counts decide the plans, so a loaded machine gives the same outcome; the time limit is only a cap
COUNTED = ["--iterations", "1000", "--max-expansions", "20000"]


def test_demo_writes_every_output(tmp_path, capsys):
    code = main(["demo", "--out", str(tmp_path), *COUNTED, "--time", "300"])
    out = capsys.readouterr().out
    assert code == 0, out
    for name in ("plan.json", "plan.csv", "envelopes.geojson", "plan.rrd", "plan.png", "warehouse.yaml"):
        assert (tmp_path / name).stat().st_size > 0, name
    data = json.loads((tmp_path / "plan.json").read_text())
    assert data["status"] == "success" and data["report"]["passed"]
    assert data["provenance"]["versions"]["ompl"]
    assert str(tmp_path) in out


def test_api_example_runs(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / "plan_api.py"), str(tmp_path),
                           *COUNTED, "--time-limit", "300"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.startswith("success")
    rows = (tmp_path / "trajectory.csv").read_text().splitlines()
    assert rows[0].startswith("s,x,y,yaw") and len(rows) > 10


def test_cli_verify_writes_recording_and_picture(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path / "demo"), *COUNTED, "--time", "300"]) == 0
    capsys.readouterr()
    args = ["verify", "--map", str(tmp_path / "demo" / "warehouse.yaml"), "--vehicle", "tugger-train",
            str(tmp_path / "demo" / "plan.json"), "--rrd", str(tmp_path / "v.rrd"), "--png", str(tmp_path / "v.png"),
            "--json"]
    assert main(args) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["passed"] and report["provenance"]["config"]["vehicle"] == "tugger-train"
    assert (tmp_path / "v.rrd").stat().st_size > 10_000
    assert (tmp_path / "v.png").stat().st_size > 10_000
