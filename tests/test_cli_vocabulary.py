"""One vocabulary across the commands (issue 24 item 4): the same option means the same thing everywhere,
old spellings still work for a release with a note, and the help says each default once."""

import argparse
import json

import numpy as np
import pytest

from planner.bench.command import main as bench_main
from planner.cli import matrix as matrix_cli
from planner.cli.main import _build_parser, _request_from_args, main
from planner.cli.outputs import CHAIN_OUTPUTS
from planner.io.mapio import save_map
from planner.model.grid import OccupancyGrid
from planner.model.path import Pose

PLAN = ["plan", "--map", "m.yaml", "--vehicle", "semitrailer", "--start", "0,0,0", "--goal", "9,0,0"]
MATRIX = ["matrix", "--map", "m.yaml", "--vehicle", "semitrailer", "--stations", "s.yaml", "--out", "m.csv"]


def _parse(argv):
    return _build_parser().parse_args(argv)


def _subparsers():
    parser = _build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices


def test_tractor_margin_is_the_planning_margin_on_plan_and_matrix_and_the_old_spelling_says_so(capsys):
    request = _request_from_args(_parse(PLAN + ["--tractor-margin", "0.3"]), Pose(0, 0, 0), Pose(9, 0, 0))
    assert request.sampling.tractor_clearance == 0.3
    assert capsys.readouterr().err == ""
    old = _request_from_args(_parse(PLAN + ["--tractor-clearance", "0.4"]), Pose(0, 0, 0), Pose(9, 0, 0))
    assert old.sampling.tractor_clearance == 0.4
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "--tractor-clearance is deprecated" in err[0] and "--tractor-margin" in err[0]
    # a misspelling is pointed to the new spelling, not the old one
    assert main(PLAN + ["--tractor-clearence", "0.4"]) == 2
    assert "did you mean --tractor-margin?" in capsys.readouterr().err
    assert matrix_cli._request(_parse(MATRIX + ["--tractor-margin", "0.2"]))["tractor_clearance"] == 0.2
    assert matrix_cli._request(_parse(MATRIX + ["--tractor-clearance", "0.25"]))["tractor_clearance"] == 0.25
    # the margin is not the clearance the tractor must keep, and the help says which is which
    margin = _subparsers()["plan"]._option_string_actions["--tractor-margin"]
    assert "--clearance-tractor" in margin.help


def test_unit_and_per_unit_clearances_reach_plan_and_matrix():
    request = _request_from_args(_parse(PLAN + ["--unit-clearance", "0.05"]), Pose(0, 0, 0), Pose(9, 0, 0))
    assert request.verify.unit_clearance == 0.05
    fields = matrix_cli._request(_parse(MATRIX + ["--unit-clearance", "0.04", "--clearance-tractor", "0.2",
                                                  "--clearance-trailers", "0.3"]))
    assert (fields["unit_clearance"], fields["tractor_obstacle_clearance"],
            fields["trailer_obstacle_clearance"]) == (0.04, 0.2, 0.3)


@pytest.mark.parametrize("argv", [["show", "{map}", "--png", "x.png"], ["check-pose", "{map}", "--vehicle", "v",
                                                                         "--pose", "1,2,0"]])
def test_the_map_is_positional_or_an_option_wherever_it_was_positional(argv, capsys):
    from planner.cli.args import resolve_positional_or_option

    positional = _parse([a.format(map="w.yaml") for a in argv])
    option = _parse([a.format(map="--map=w.yaml") for a in argv])
    for args in (positional, option):
        assert resolve_positional_or_option(args) is None and args.map == "w.yaml"
    both = _parse([a.format(map="w.yaml") for a in argv] + ["--map", "other.yaml"])
    assert "given twice" in resolve_positional_or_option(both)
    assert main([a for a in argv if a != "{map}"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "--map MAP" in err[0]


@pytest.mark.parametrize("command", ["limits", "turn-test", "template"])
def test_the_vehicle_is_positional_or_an_option_wherever_it_was_positional(command):
    from planner.cli.args import resolve_positional_or_option

    extra = ["--angle", "90", "--radius", "7"] if command == "template" else []
    for argv in ([command, "semitrailer", *extra], [command, "--vehicle", "semitrailer", *extra]):
        args = _parse(argv)
        assert resolve_positional_or_option(args) is None and args.vehicle == "semitrailer"


def test_a_positional_map_on_a_command_that_takes_options_is_pointed_to_the_option(capsys):
    assert main(["plan", "maps/w.yaml", "--vehicle", "semitrailer", "--start", "0,0,0", "--goal", "9,0,0"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "--map MAP" in err[0] and "as options" in err[0]


def test_limits_curvature_tolerance_and_its_old_spelling(capsys):
    assert main(["limits", "auriga-alpha-like", "--curvature-tolerance", "1e-3", "--json"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["config"]["tolerance"] == 1e-3 and captured.err == ""
    assert main(["limits", "auriga-alpha-like", "--tolerance", "1e-3"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "--curvature-tolerance" in err[0]
    assert main(["limits", "auriga-alpha-like", "--curvature-tolerance", "5"]) == 2
    assert "--curvature-tolerance" in capsys.readouterr().err


def test_follow_writes_nav_path_and_dxf_like_plan_and_verify(tmp_path, capsys):
    grid = OccupancyGrid(np.zeros((150, 300), np.int8), 0.2, (-30.0, -15.0, 0.0))
    map_yaml = save_map(grid, tmp_path / "open.yaml")
    line = tmp_path / "line.csv"
    line.write_text("x,y\n0,0\n20,0\n")
    nav, dxf = tmp_path / "f.nav_path.yaml", tmp_path / "f.dxf"
    assert main(["follow", "--map", str(map_yaml), "--vehicle", "semitrailer", str(line), "--nav-path", str(nav),
                 "--frame-id", "site", "--dxf", str(dxf)]) == 0, capsys.readouterr()
    assert "frame_id: site" in nav.read_text()
    import ezdxf

    assert len(ezdxf.readfile(dxf).modelspace()) > 0


def test_bench_refuses_abbreviated_options_like_trailer_planner(capsys):
    """``python -m planner.bench --jo 1`` and ``trailer-planner bench --jo 1``: the same words, the same hint."""
    with pytest.raises(SystemExit) as stop:
        bench_main(["--jo", "1"])
    alone = capsys.readouterr().err
    assert stop.value.code == 2
    assert main(["bench", "--jo", "1"]) == 2
    inside = capsys.readouterr().err
    assert alone == "python -m planner.bench: unknown option --jo (did you mean --jobs?)\n"
    assert inside == "trailer-planner bench: unknown option --jo (did you mean --jobs?)\n"
    with pytest.raises(SystemExit):
        bench_main(["--scen", "x.yaml"])
    assert capsys.readouterr().err.endswith("unknown option --scen (did you mean --scenario?)\n")


# the options whose value differs in kind from one command to another, and why: any other option that two
# commands share is spelt with one metavar on both
_METAVAR_DIFFERS = {
    "--out": "the command's own output: a JSON file, the demo's folder, the matrix's CSV",
    "--json": "matrix --json takes its old FILE form for a release (--json-file); elsewhere a plain switch",
}


def test_an_option_two_commands_share_has_one_metavar():
    """``--start-joints DEG,DEG,...`` on plan and verify was ``DEG,...`` on show and check-pose: one spelling."""
    seen: dict[str, dict[str, list[str]]] = {}
    for name, parser in _subparsers().items():
        for action in parser._actions:
            if action.help == argparse.SUPPRESS:
                continue
            for option in action.option_strings:
                seen.setdefault(option, {}).setdefault(str(action.metavar), []).append(name)
    assert set(seen["--start-joints"]) == {"DEG,DEG,..."}, seen["--start-joints"]
    assert set(seen["--joints"]) == {"DEG,DEG,..."} and set(seen["--start"]) == {"X,Y,YAW_DEG"}
    assert {"plan", "verify", "show", "check-pose"} <= set(seen["--start-joints"]["DEG,DEG,..."])
    differing = {option: forms for option, forms in seen.items() if len(forms) > 1}
    assert set(differing) <= set(_METAVAR_DIFFERS), differing


@pytest.mark.parametrize("command, spelt, meant", [("plan", "--pose", "--start"),
                                                   ("plan", "--joints", "--start-joints"),
                                                   ("verify", "--joints", "--start-joints")])
def test_show_and_check_pose_spellings_point_to_plans(command, spelt, meant, capsys):
    """show and check-pose accept plan's --start/--start-joints; plan and verify point theirs back."""
    argv = (PLAN if command == "plan" else ["verify", "--map", "m.yaml", "--vehicle", "semitrailer", "p.json"])
    assert main(argv + [spelt, "-1,2,0" if spelt == "--pose" else "5"]) == 2
    err = capsys.readouterr().err
    assert err == f"trailer-planner {command}: unknown option {spelt} ({command} calls it {meant})\n"


def test_follow_tolerance_says_its_unit_and_default(capsys):
    action = _subparsers()["follow"]._option_string_actions["--tolerance"]
    assert action.default is None and action.metavar == "M"
    assert ", m " in action.help and "default: none" in action.help  # metres, and no tolerance unless given
    with pytest.raises(SystemExit):
        main(["follow", "--help"])
    helptext = " ".join(capsys.readouterr().out.split())
    assert "--tolerance M largest deviation from the line accepted, m" in helptext


def test_every_default_is_said_once_and_every_value_has_a_metavar():
    from planner.cli.main import _HelpFormatter

    for name, parser in _subparsers().items():
        formatter = _HelpFormatter(prog=name)
        for action in parser._actions:
            if action.help in (None, argparse.SUPPRESS):
                continue
            text = formatter._get_help_string(action).replace("%(default)s", str(action.default))
            assert text.count("default") <= 1, (name, action.option_strings, text)
            takes_value = action.nargs != 0 and not isinstance(action, argparse._HelpAction)
            if takes_value and action.option_strings and action.choices is None:
                # argparse's own metavar is the upper-cased dest (TRACTOR_CLEARANCE): one command said M, another that
                assert action.metavar is not None, (name, action.option_strings)


def test_the_output_table_names_the_options_the_chain_commands_take():
    commands = _subparsers()
    for row in CHAIN_OUTPUTS:
        flag = "--" + row.option.replace("_", "-")
        for command in ("plan", "verify", "follow"):
            assert flag in commands[command]._option_string_actions, (command, flag)


def test_bench_usage_errors_are_one_line_like_trailer_planners(capsys):
    # argparse's own error() prints the usage block first: several lines for one mistake
    with pytest.raises(SystemExit) as stop:
        bench_main(["--no-such-option"])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err == "python -m planner.bench: unknown option --no-such-option\n"
    with pytest.raises(SystemExit) as stop:
        bench_main(["--jobs"])  # argparse's own errors are one line too
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--jobs: expected one argument" in err


@pytest.mark.parametrize("command", ["show", "check-pose"])
def test_the_pose_commands_take_plans_start_spellings_too(command):
    tail = ["--png", "x.png"] if command == "show" else []
    plain = _parse([command, "--map", "m.yaml", "--vehicle", "semitrailer", "--pose", "1,2,30",
                    "--joints", "5"] + tail)
    as_plan = _parse([command, "--map", "m.yaml", "--vehicle", "semitrailer", "--start", "1,2,30",
                      "--start-joints", "5"] + tail)
    assert (as_plan.pose, as_plan.joints) == (plain.pose, plain.joints) == ("1,2,30", "5")


def test_check_pose_reads_joints_with_plans_rules(tmp_path, capsys):
    grid = OccupancyGrid(np.zeros((60, 80), dtype=np.int8), resolution=0.5, origin=(0.0, 0.0, 0.0))
    save_map(grid, tmp_path / "m.yaml")
    base = ["check-pose", "--map", str(tmp_path / "m.yaml"), "--vehicle", "semitrailer", "--start", "30,15,0"]
    assert main(base + ["--start-joints", "5"]) == 0
    capsys.readouterr()
    # an empty entry is a mistake on plan, so it is one here too (it used to be dropped silently)
    assert main(base + ["--joints", "5,"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--joints" in err and "'5,'" in err
