"""The ``trailer-planner`` command line.

Errors in input print one line on stderr and exit with code 2; no traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from .bench.command import register as register_bench
from .cli_swept import register as register_swept
from .errors import ConfigError, InputError, OptionalDependencyError, TrailerPlannerError
from .matrix_cli import register as register_matrix

__all__ = ["main"]


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, as for every other bad input
        raise _UsageError(f"{self.prog}: {message}")


def _cmd_vehicles(args) -> int:
    from .vehicle import load_vehicle, preset_names

    for name in preset_names():
        v = load_vehicle(name)
        print(f"{name:<20} {v.n_trailers} trailer(s)  {v.total_length:6.2f} m  {v.description}")
    return 0


def _cmd_limits(args) -> int:
    from .files import atomic_path
    from .outputs import provenance, to_jsonable
    from .steering import steering_limit
    from .validate import real
    from .vehicle import load_vehicle

    _check_outputs(args, ("rrd",))
    real(args.tolerance, "--tolerance", ConfigError, low=0.0, low_open=True, high=1.0, unit="1/m")
    vehicle = load_vehicle(args.vehicle)
    limit = steering_limit(vehicle, args.tolerance)
    if args.rrd is not None:
        from viz.recording import record_limits

        atomic_path(args.rrd, lambda tmp: record_limits(limit, vehicle, tmp))
    if args.json:
        payload = limit.to_dict()
        payload.update(provenance(vehicle=args.vehicle, tolerance=args.tolerance))
        print(json.dumps(to_jsonable(payload), indent=2))
    else:
        print(limit.summary())
    return 0


def _load_map_arg(args):
    from .maps import load_any

    return load_any(args.map, resolution=getattr(args, "resolution", None),
                    unknown_is_occupied=not getattr(args, "unknown_free", False))


def _cmd_verify(args) -> int:
    from dataclasses import replace

    from .files import OutputSet, new_run_id
    from .outputs import provenance, to_jsonable
    from .pathio import chain_to_dict, load_path, path_to_dict, samples_csv
    from .steering import steering_limit
    from .vehicle import load_vehicle, vehicle_to_dict
    from .verification import VerifyOptions, verify

    _check_outputs(args, _OUTPUTS)
    with _cli_names(_VERIFY_FLAGS):
        options = VerifyOptions(step=args.step, obstacle_clearance=args.clearance,
                                unit_clearance=args.unit_clearance)
    vehicle = load_vehicle(args.vehicle)
    grid = _load_map_arg(args)
    path = load_path(args.path)
    # gamma_0m lets the report warn where the path steers tighter than the chain can hold (issue 10)
    options = replace(options, steering_limit=steering_limit(vehicle).gamma_max)
    report = verify(vehicle, grid, path, options)
    run_id = new_run_id()
    prov = provenance(command="verify", map=args.map, vehicle=args.vehicle, path=args.path,
                      step=args.step, clearance=args.clearance, unit_clearance=args.unit_clearance)
    prov["run_id"] = run_id
    with OutputSet(run_id) as outputs:  # every file rendered first, then all renamed together
        if args.geojson is not None:
            outputs.add(args.geojson, _json_text(dict(report.to_geojson(), run_id=run_id)))
        if args.out is not None:
            payload = path_to_dict(path)
            payload.update(chain=chain_to_dict(report.trajectory), report=report.to_dict(),
                           vehicle=vehicle_to_dict(vehicle), map=str(args.map), provenance=prov)
            outputs.add(args.out, _json_text(payload, indent=1))
        if args.csv is not None:
            outputs.add(args.csv, samples_csv(report.trajectory))
        if args.rrd is not None:
            from viz.recording import record_verification

            outputs.add_file(args.rrd, lambda tmp: record_verification(report, grid, tmp))
        if args.png is not None:
            from viz.plots import plot_verification

            outputs.add_file(args.png, lambda tmp: plot_verification(report, grid, tmp))
        outputs.publish()
    if args.json:
        out = report.to_dict()
        out["provenance"] = prov
        print(json.dumps(to_jsonable(out), indent=2))
    else:
        print(report.summary())
    return 0 if report.passed else 1


def _pose_arg(text: str, name: str):
    from .path import Pose

    parts = text.split(",")
    if len(parts) != 3:
        raise InputError(name, text, "must be X,Y,YAW_DEG (metres, metres, degrees)")
    try:
        x, y, yaw_deg = (float(p) for p in parts)
    except ValueError:
        raise InputError(name, text, "must be three numbers X,Y,YAW_DEG") from None
    import math

    if not all(math.isfinite(v) for v in (x, y, yaw_deg)):
        raise InputError(name, text, "must be finite numbers")
    try:
        return Pose(x, y, math.radians(yaw_deg))
    except InputError as exc:
        raise InputError(name, text, f"{exc.field.replace('pose.', '')} {exc.reason}") from None


def _write_plan_outputs(result, grid, args, prov) -> list[str]:
    """Render every requested output, then publish them together (see :class:`planner.files.OutputSet`)."""
    from .files import OutputSet
    from .pathio import samples_csv

    run_id = prov["run_id"]
    written = []
    with OutputSet(run_id) as outputs:
        if args.out is not None:
            outputs.add(args.out, _json_text(plan_payload(result, prov, map_name=str(args.map)), indent=1))
            written.append(args.out)
        if args.csv is not None and result.report is not None and result.trajectory is not None:
            t = result.trajectory
            outputs.add(args.csv, samples_csv(result.report.trajectory, speed=t.speed, time=t.time))
            written.append(args.csv)
        if args.geojson is not None and result.report is not None:
            outputs.add(args.geojson, _json_text(dict(result.report.to_geojson(), run_id=run_id)))
            written.append(args.geojson)
        if args.rrd is not None:
            from viz.recording import record_plan

            outputs.add_file(args.rrd, lambda tmp: record_plan(result, grid, tmp))
            written.append(args.rrd)
        if args.png is not None:
            from viz.plots import plot_plan

            outputs.add_file(args.png, lambda tmp: plot_plan(result, grid, tmp))
            written.append(args.png)
        outputs.publish()
    return written


_OUTPUTS = ("out", "csv", "geojson", "rrd", "png")
# PlanRequest / VerifyOptions fields as the command line names them
_PLAN_FLAGS = {"time_limit": "--time", "seed": "--seed", "max_iterations": "--iterations",
               "tractor_clearance": "--tractor-clearance", "obstacle_clearance": "--clearance",
               "planner": "--planner", "goal_unit": "--goal-unit", "max_expansions": "--max-expansions",
               "initial_joint_angles": "--start-joints"}
_VERIFY_FLAGS = {"step": "--step", "obstacle_clearance": "--clearance", "unit_clearance": "--unit-clearance"}


def _check_outputs(args, names) -> None:
    """Refuse every unwritable output location before any work (exit 2, one line)."""
    from .files import check_output_path

    needs = {"rrd": ("rerun", "rerun-sdk", "--rrd recordings"), "png": ("matplotlib", "matplotlib", "--png pictures")}
    for name in names:
        value = getattr(args, name, None)
        if value is not None:
            check_output_path(value, f"--{name}")
            if name in needs and not _have(needs[name][0]):
                raise OptionalDependencyError(*needs[name][1:])


class _cli_names:
    """Re-raise a library ConfigError under the command-line option's name (``time_limit`` -> ``--time``)."""

    def __init__(self, flags: dict):
        self.flags = flags

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        name = exc.field.split("[")[0] if exc_type is not None and issubclass(exc_type, InputError) else None
        if name in self.flags:  # initial_joint_angles[1] -> --start-joints
            raise type(exc)(self.flags[name], exc.value, exc.reason, exc.source) from None
        return False


def _json_text(payload, indent: int = 2) -> str:
    from .outputs import to_jsonable

    return json.dumps(to_jsonable(payload), indent=indent, allow_nan=False) + "\n"


def plan_payload(result, prov: dict, map_name: str) -> dict:
    """The JSON written by ``plan --out``: :meth:`PlanResult.to_dict` plus the map and provenance."""
    payload = result.to_dict()
    payload["map"] = map_name
    payload["provenance"] = prov
    return payload


def _format_plan(result) -> str:
    import math

    s = result.statistics
    lines = [f"plan: {result.status.value.upper()}  {result.reason}"]
    lines.append(f"  planner {s.planner}, seed {s.seed}, turning radius {result.turning_radius:.3f} m "
                 f"(gamma_0m {result.steering.gamma_max:.4f} 1/m), {s.attempts} attempt(s), {s.total_time:.2f} s")
    if s.time_to_first_solution is not None:
        lines.append(f"  first tractor path after {s.time_to_first_solution:.3f} s"
                     + (f", first verified after {s.time_to_first_verified:.3f} s" if s.time_to_first_verified else ""))
    if s.search_time is not None:
        lines.append(f"  chain search: {s.expansions} expansions, {s.analytic_shots} analytic shot(s), "
                     f"{s.rollouts} rollouts in {s.search_time:.2f} s"
                     + (f"; path from stage {s.stage}" if s.stage else ""))
    for a in result.attempts:
        verdict = "no path" if a.report is None else ("pass" if a.report.passed else "fail")
        lines.append(f"  attempt {a.index + 1}: {verdict}" + (f" -> {a.repair}" if a.repair else ""))
    if result.path is not None:
        lines.append(f"  path {result.path.length:.2f} m, {len(result.path.segments)} segments, "
                     f"{result.path.cusps} cusp(s), {result.trajectory.duration:.1f} s at the speed profile")
        lines.append("  joint angles at the goal: "
                     + ", ".join(f"{math.degrees(t):.2f} deg" for t in result.joint_angles_at_goal))
    if result.report is not None:
        lines.append(result.report.summary())
    return "\n".join(lines)


def _goal_unit_arg(text: str | None):
    if text is None or text in ("tractor", "last"):
        return text or "tractor"
    try:
        unit = int(text)
    except ValueError:
        raise InputError("--goal-unit", text, "must be tractor, last or a unit index N (0 = tractor)") from None
    if unit < 0:
        raise InputError("--goal-unit", text, "must be tractor, last or a unit index N >= 0")
    return unit


def _joints_arg(text: str | None, vehicle):
    import math

    if text is None:
        return None
    try:
        degrees = [float(p) for p in text.split(",")]
    except ValueError:
        raise InputError("--start-joints", text, "must be DEG,DEG,... (one angle per trailer, degrees)") from None
    if len(degrees) != vehicle.n_trailers or not all(math.isfinite(d) for d in degrees):
        raise InputError("--start-joints", text, f"needs {vehicle.n_trailers} finite angle(s) in degrees, "
                         "one per trailer")
    return tuple(math.radians(d) for d in degrees)


def _request_from_args(args, start, goal, vehicle=None):
    from .pipeline import PlanRequest

    extra = {}
    if vehicle is not None:
        unit = _goal_unit_arg(getattr(args, "goal_unit", None))
        if isinstance(unit, int) and unit > vehicle.n_trailers:
            raise InputError("--goal-unit", unit, f"the vehicle has units 0..{vehicle.n_trailers}")
        if getattr(args, "max_expansions", None) is not None and args.max_expansions < 1:
            raise InputError("--max-expansions", args.max_expansions, "must be a positive integer")
        extra = {"goal_unit": unit,
                 "initial_joint_angles": _joints_arg(getattr(args, "start_joints", None), vehicle),
                 "max_expansions": getattr(args, "max_expansions", None)}
    with _cli_names(_PLAN_FLAGS):
        return PlanRequest(start=start, goal=goal, planner=args.planner, time_limit=args.time, seed=args.seed,
                           allow_reverse=args.allow_reverse, align=args.align,
                           tractor_clearance=args.tractor_clearance, obstacle_clearance=args.clearance,
                           max_iterations=args.iterations, **extra)


def _cmd_plan(args) -> int:
    from .files import new_run_id
    from .outputs import provenance
    from .pipeline import plan
    from .vehicle import load_vehicle

    _check_outputs(args, _OUTPUTS)
    start = _pose_arg(args.start, "--start")
    goal = _pose_arg(args.goal, "--goal")
    request = _request_from_args(args, start, goal)  # the request's own checks, before any loading
    vehicle = load_vehicle(args.vehicle)
    request = _request_from_args(args, start, goal, vehicle)
    grid = _load_map_arg(args)
    result = plan(grid, vehicle, request)
    prov = provenance(command="plan", map=args.map, vehicle=args.vehicle, request=request.to_dict())
    prov["run_id"] = new_run_id()
    written = _write_plan_outputs(result, grid, args, prov)
    print(_format_plan(result))
    for w in written:
        print(f"wrote {w}")
    return 0 if result.ok else 1


def _cmd_demo(args) -> int:
    import tempfile
    from pathlib import Path

    from .files import check_output_path, new_run_id
    from .maps import load_map
    from .outputs import provenance
    from .path import Pose
    from .pipeline import PlanRequest, plan
    from .scenarios import DEMO, write_map
    from .vehicle import load_vehicle

    if args.out is not None:
        check_output_path(args.out, "--out", directory=True)
    with _cli_names(_PLAN_FLAGS):
        PlanRequest(start=Pose(0.0, 0.0, 0.0), goal=Pose(0.0, 0.0, 0.0), seed=args.seed, time_limit=args.time)
    out = Path(args.out if args.out is not None else tempfile.mkdtemp(prefix="trailer-planner-demo-"))
    out.mkdir(parents=True, exist_ok=True)
    map_yaml = write_map(DEMO["map"], out)
    grid = load_map(map_yaml)
    from .scenarios import QUERIES

    vehicle = load_vehicle(DEMO["vehicle"])
    start, goal = (Pose(*p) for p in QUERIES[DEMO["map"]][DEMO["query"]])
    request = PlanRequest(start=start, goal=goal, seed=args.seed, time_limit=args.time)
    result = plan(grid, vehicle, request)
    prov = provenance(command="demo", map=str(map_yaml), vehicle=DEMO["vehicle"], request=request.to_dict())
    prov["run_id"] = new_run_id()
    args.map = str(map_yaml)
    args.out = str(out / "plan.json")
    args.csv = str(out / "plan.csv")
    args.geojson = str(out / "envelopes.geojson")
    args.rrd = str(out / "plan.rrd") if _have("rerun") else None
    args.png = str(out / "plan.png") if _have("matplotlib") else None
    written = _write_plan_outputs(result, grid, args, prov)
    print(f"demo: {DEMO['vehicle']} on the {DEMO['map']} map ({DEMO['what']})")
    print(_format_plan(result))
    for w in written:
        print(f"wrote {w}")
    if not _have("rerun"):
        print("no recording written: pip install rerun-sdk (or '.[viz]') for plan.rrd")
    print(f"outputs in {out}")
    return 0 if result.ok else 1


def _have(module: str) -> bool:
    import importlib.util

    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # a module blocked with sys.modules[name] = None
        return False


def _add_plan_outputs(p):
    p.add_argument("--out", metavar="PATH.json", help="write the path, chain, trajectory and report as JSON")
    p.add_argument("--csv", metavar="FILE", help="write the trajectory samples as CSV")
    p.add_argument("--geojson", metavar="FILE", help="write the swept envelopes as GeoJSON")
    p.add_argument("--rrd", metavar="FILE", help="write a rerun recording")
    p.add_argument("--png", metavar="FILE", help="write a swept-path picture")


def _add_map_args(p):
    p.add_argument("--map", required=True, help="map_server YAML, or an image with --resolution")
    p.add_argument("--resolution", type=float, help="m/pixel when --map is a plain image")
    p.add_argument("--unknown-free", action="store_true", help="treat unknown cells as free (default: occupied)")


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="trailer-planner",
        description="Steering-feasible path planning for a tractor pulling passive trailers.",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("vehicles", help="list the bundled vehicle presets")
    p.set_defaults(func=_cmd_vehicles)

    p = sub.add_parser("limits", help="the tractor's steering limit gamma_0m for a vehicle")
    p.add_argument("vehicle", help="a preset name (see 'vehicles') or a vehicle YAML file")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--tolerance", type=float, default=1e-4, help="bisection tolerance in 1/m (default 1e-4)")
    p.add_argument("--rrd", metavar="FILE", help="write a rerun recording of the step response")
    p.set_defaults(func=_cmd_limits)

    p = sub.add_parser("verify", help="verify a tractor path for the whole chain (exit 1 if it fails)")
    _add_map_args(p)
    p.add_argument("--vehicle", required=True, help="a preset name or a vehicle YAML file")
    p.add_argument("path", help="path JSON (segments from a start pose, or samples)")
    p.add_argument("--step", type=float, help="simulation step in m (default: half a cell, 0.5-5 cm)")
    p.add_argument("--clearance", type=float, default=0.0, help="required obstacle clearance in m")
    p.add_argument("--unit-clearance", type=float, default=0.0, help="required clearance between units in m")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--geojson", metavar="OUT", help="write the swept envelopes as GeoJSON")
    p.add_argument("--out", metavar="PATH.json", help="write the path with the chain's poses and the report")
    p.add_argument("--csv", metavar="FILE", help="write the sampled path and chain as CSV")
    p.add_argument("--rrd", metavar="FILE", help="write a rerun recording")
    p.add_argument("--png", metavar="FILE", help="write a swept-path picture")
    p.set_defaults(func=_cmd_verify)

    p = sub.add_parser("plan", help="plan a path the whole chain can drive (exit 1 if none)")
    _add_map_args(p)
    p.add_argument("--vehicle", required=True, help="a preset name or a vehicle YAML file")
    p.add_argument("--start", required=True, metavar="X,Y,YAW_DEG", help="tractor start pose (m, m, deg)")
    p.add_argument("--goal", required=True, metavar="X,Y,YAW_DEG", help="goal pose of the --goal-unit (m, m, deg)")
    p.add_argument("--planner", default="bitstar", help="bitstar (default), rrtconnect, rrtstar, informedrrtstar")
    p.add_argument("--time", type=float, default=5.0, help="time budget in s, repairs included (default 5)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--iterations", type=int, help="stop each OMPL run after this many iterations (bit-exact runs)")
    p.add_argument("--allow-reverse", action="store_true", help="Reeds-Shepp: allow reversing")
    p.add_argument("--align", action="store_true", help="arrive with every joint straight (a run-in)")
    p.add_argument("--clearance", type=float, default=0.0, help="obstacle clearance every unit must keep (m)")
    p.add_argument("--tractor-clearance", type=float, default=0.1, help="planning margin of the tractor (m)")
    p.add_argument("--goal-unit", metavar="tractor|last|N", default="tractor",
                   help="the unit whose axle pose --goal is (default tractor; last: the last trailer)")
    p.add_argument("--start-joints", metavar="DEG,DEG,...", help="joint angles at the start, one per trailer (deg)")
    p.add_argument("--max-expansions", type=int, help="stop the chain search after N expansions (deterministic)")
    _add_plan_outputs(p)
    p.set_defaults(func=_cmd_plan)

    p = sub.add_parser("demo", help="plan the bundled default scenario and write every output")
    p.add_argument("--out", metavar="DIR", help="output folder (default: a new temporary folder)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--time", type=float, default=10.0, help="time budget in s (default 10)")
    p.set_defaults(func=_cmd_demo)

    register_bench(sub)  # the suite, in planner/bench/ with its scenarios, is imported only when it runs
    register_swept(sub)  # turn-test, template, follow
    register_matrix(sub)
    return parser




def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``trailer-planner`` command.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after the program name; default ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status: 0 success, 1 a plan or verification that failed, 2 bad
        input (one line on stderr), 130 interrupted.
    """
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
        return int(args.func(args) or 0)
    except _UsageError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    except TrailerPlannerError as exc:  # bad input, a missing optional dependency, ...
        print(f"trailer-planner: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # the reader (e.g. `| head`) went away: stop quietly, as Unix tools do
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as exc:  # e.g. the disk filled up while writing an output checked before
        where = f" {exc.filename}" if getattr(exc, "filename", None) else ""
        print(f"trailer-planner: cannot write{where}: {exc.strerror or type(exc).__name__}", file=sys.stderr)
        return 2
    except MemoryError:
        print("trailer-planner: out of memory (the inputs are within the supported ranges, but this machine "
              "has too little memory for them)", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("trailer-planner: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
