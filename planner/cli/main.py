"""The ``trailer-planner`` command line.

Errors in input print one line on stderr and exit with code 2; no traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence

from planner.bench.command import register as register_bench
from planner.bench.command import unknown_option
from planner.check.relief import EndRelief
from planner.errors import ConfigError, InputError, TrailerPlannerError, exit_status
from planner.model.goalunit import goal_unit_index, parse_goal_unit
from planner.smoothing.options import SmoothingOptions

from .args import PLAN_FLAGS as _PLAN_FLAGS
from .args import VERIFY_FLAGS as _VERIFY_FLAGS
from .args import add_chain_outputs as _add_chain_outputs
from .args import add_clearance_args as _add_clearance_args
from .args import add_deprecated as _add_deprecated
from .args import add_exchange_outputs as _add_exchange_outputs
from .args import add_map_args as _add_map_args
from .args import add_max_expansions_arg as _add_max_expansions_arg
from .args import add_positional_or_option as _add_positional_or_option
from .args import add_tractor_margin as _add_tractor_margin
from .args import add_unit_clearance as _add_unit_clearance
from .args import check_counts as _check_counts
from .args import check_outputs as _check_outputs
from .args import cli_names as _cli_names
from .args import geo_origin as _geo_origin
from .args import have as _have
from .args import load_map_arg as _load_map_arg
from .args import resolve_positional_or_option as _resolve_positional_or_option
from .matrix import register as register_matrix
from .outputs import OPTIONS as CHAIN_OPTIONS
from .outputs import ChainRun, targets_from_args, write_chain_outputs
from .swept import register as register_swept

__all__ = ["main"]


class _UsageError(Exception):
    pass


# one spelling of a joint-angle list on every command (plan, verify, show, check-pose)
_JOINTS_METAVAR = "DEG,DEG,..."
# an option one command spells one way and another command the other way: on a command that has only the
# other spelling, the unknown option is pointed to it ("plan calls it --start") rather than to a near miss
_SYNONYMS = {"--pose": "--start", "--joints": "--start-joints"}


class _HelpFormatter(argparse.HelpFormatter):
    """Says each option's default in --help, except where there is none to say."""

    def _get_help_string(self, action):
        text = action.help or ""
        default = action.default
        if "default" in text or default is None or default is False or default is argparse.SUPPRESS:
            return text
        if action.option_strings or action.nargs in (argparse.OPTIONAL, argparse.ZERO_OR_MORE):
            return text + " (default: %(default)s)"
        return text


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        # a prefix such as --go must not quietly mean --goal
        kwargs.setdefault("allow_abbrev", False)
        kwargs.setdefault("formatter_class", _HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message):  # one line, exit 2, as for every other bad input
        raise _UsageError(f"{self.prog}: {message}{self._form_hint(message)}")

    def _form_hint(self, message: str) -> str:
        """Where a map or a vehicle given as a positional belongs on a command that takes them as options."""
        options = [o for o in ("--map", "--vehicle") if o in self._option_string_actions
                   and not any(a.dest == o[2:] and not a.option_strings for a in self._actions)]
        if "unrecognized arguments" not in message:
            options = [o for o in options if "required" in message and o in message]
        if options:
            forms = " and ".join(f"{o} {o[2:].upper()}" for o in options)
            return f" ({self.prog.split()[-1]} takes {forms} as options)"
        return ""


def _cmd_vehicles(args) -> int:
    from planner.model.vehicle import load_vehicle, preset_names

    for name in preset_names():
        v = load_vehicle(name)
        print(f"{name:<20} {v.n_trailers} trailer(s)  {v.total_length:6.2f} m  {v.description}")
    return 0


def _cmd_limits(args) -> int:
    from planner.chain.jackknife import reverse_limits
    from planner.chain.steering import steering_limit
    from planner.core.files import atomic_path
    from planner.core.outputs import provenance, to_jsonable
    from planner.core.validate import real
    from planner.model.vehicle import load_vehicle

    _check_outputs(args, ("rrd",))
    real(args.curvature_tolerance, "--curvature-tolerance", ConfigError, low=0.0, low_open=True, high=1.0,
         unit="1/m")
    vehicle = load_vehicle(args.vehicle)
    limit = steering_limit(vehicle, args.curvature_tolerance)
    reverse = reverse_limits(vehicle)  # the jack-knife margins a reversing chain keeps (issue 22)
    if args.rrd is not None:
        from viz.recording import record_limits

        atomic_path(args.rrd, lambda tmp: record_limits(limit, vehicle, tmp))
    rate = _steering_rate(vehicle, _speed_limits(args).max_speed)
    if args.json:
        payload = limit.to_dict()
        payload["steering_rate"] = rate
        payload["reverse"] = reverse.to_dict()
        payload.update(provenance(vehicle=args.vehicle, tolerance=args.curvature_tolerance))
        print(json.dumps(to_jsonable(payload), indent=2))
    else:
        lines = limit.summary().splitlines()
        sigma = rate["sharpness_limit"]
        lines.insert(2, f"curvature rate     {sigma:.4f} 1/m^2 (sigma at {rate['max_speed']:g} m/s, lock to lock "
                        f"{rate['lock_to_lock_time']:g} s)" if sigma is not None
                     else "curvature rate     unbounded (no lock_to_lock_time: the steering is taken as instant)")
        print("\n".join(lines))
        print()
        print(reverse.summary())
    return 0


def _add_max_speed(p, what: str) -> None:
    """``--max-speed M/S``: :class:`~planner.chain.trajectory.SpeedLimits`' ``max_speed`` (default its 1.5 m/s)."""
    from planner.chain.trajectory import SpeedLimits

    p.add_argument("--max-speed", type=float, default=SpeedLimits().max_speed, metavar="M/S",
                   help=f"{what}, m/s")


def _speed_limits(args):
    """The speed limits the command line asks for (``--max-speed``), its error naming the flag."""
    from planner.chain.trajectory import SpeedLimits

    try:
        return SpeedLimits(max_speed=args.max_speed)
    except ConfigError as exc:
        raise InputError("--max-speed", args.max_speed, "must be a speed in (0, 100] m/s") from exc


def _check_clothoid_ends(path, vehicle) -> None:
    """A clothoid segment may not ramp past the tractor's steering lock: ``segments[i].curvature_end`` names it.

    Issue 21's bad input: an arc's curvature above the chain's limit is the
    verification's to report (a warning where it steers tighter than
    gamma_0m, a failure where the chain cannot follow), but a ramp to a
    curvature the tractor cannot steer at all is a file that describes no
    motion of this vehicle.
    """
    lock = vehicle.tractor.max_curvature
    if not math.isfinite(lock):
        return
    for i, seg in enumerate(getattr(path, "segments", ())):
        end = seg.curvature_end
        if end is not None and abs(end) > lock * (1.0 + 1e-9):
            raise InputError(f"segments[{i}].curvature_end", end,
                             f"is beyond the tractor's steering lock, max_curvature {lock:g} 1/m of {vehicle.name}")


def _steering_rate(vehicle, max_speed: float) -> dict:
    """sigma of the vehicle at the speed profile's maximum speed ``max_speed`` (m/s), for `limits` (issue 21)."""
    return {"lock_to_lock_time": vehicle.tractor.lock_to_lock_time, "max_speed": max_speed,
            "sharpness_limit": vehicle.tractor.sharpness_limit(max_speed)}


def _recorded_relief(path_file, vehicle) -> tuple[int, set[int], set[int]] | None:
    """The ends a plan's JSON says were relieved: (goal unit, units relieved at the start, at the goal).

    None when the file is not a plan's JSON or records no relief: verify then
    holds every end to the full clearance, as for any path drawn by hand.
    """
    if path_file is None or not str(path_file).lower().endswith(".json"):
        return None
    try:
        with open(path_file, encoding="utf-8") as f:
            data = json.load(f)
        relief = ((data.get("report") or {}).get("options") or {}).get("relief")
        if not relief:
            return None
        unit = goal_unit_index(parse_goal_unit((data.get("request") or {}).get("goal_unit", "tractor")),
                               vehicle.n_trailers)
        return (unit, {int(e["unit"]) for e in relief.get("start", ())},
                {int(e["unit"]) for e in relief.get("goal", ())})
    except (OSError, ValueError, AttributeError, KeyError, TypeError, TrailerPlannerError):
        return None  # the path reader has already said what is wrong with the file, or the plan is not ours


def _relieved_ends(vehicle, grid, path, options, recorded):
    """The relief a plan recorded for its ends (:mod:`planner.check.relief`), measured again on the map.

    A plan that starts (or ends) clear of obstacles but inside the margin
    keeps the unit's own clearance near that end; verify applies the same rule
    to the units the plan's JSON names, with the clearances measured here (a
    file cannot relax them), so a plan's own path passes its re-check and the
    report's warnings say which unit was relieved. An end in collision is
    never relieved (verify then reports it).
    """
    from dataclasses import replace

    from planner.check.posecheck import end_relief
    from planner.check.verification import verify
    from planner.model.path import Pose

    if recorded is None:
        return options
    goal_unit, start_units, goal_units = recorded
    as_given = verify(vehicle, grid, path, options)
    if as_given.trajectory is None or not len(as_given.trajectory.poses):
        return options
    start = Pose(*(float(v) for v in as_given.trajectory.poses[0, 0]))
    end = Pose(*(float(v) for v in as_given.trajectory.poses[-1, goal_unit]))
    measured = end_relief(grid, vehicle, start, end, goal_unit, options).options.relief
    if measured is None:
        return options
    relief = EndRelief(tuple((u, c) for u, c in measured.start if u in start_units),
                       tuple((u, c) for u, c in measured.goal if u in goal_units))
    return replace(options, relief=relief) if relief else options


def _cmd_verify(args) -> int:
    from dataclasses import replace

    from planner.chain.steering import steering_limit
    from planner.check.verification import VerifyOptions, verify
    from planner.core.files import new_run_id
    from planner.core.outputs import provenance, to_jsonable
    from planner.io.navpath import load_path_noted
    from planner.io.pathio import chain_to_dict, path_to_dict
    from planner.model.path import SampledPath, TractorPath
    from planner.model.vehicle import load_vehicle, vehicle_to_dict

    _check_outputs(args, _OUTPUTS)
    with _cli_names(_VERIFY_FLAGS):
        options = VerifyOptions(step=args.step, obstacle_clearance=args.clearance,
                                unit_clearance=args.unit_clearance,
                                tractor_obstacle_clearance=args.clearance_tractor,
                                trailer_obstacle_clearance=args.clearance_trailers)
    vehicle = load_vehicle(args.vehicle)
    grid = _load_map_arg(args)
    if (args.path is None) == (args.bag is None):
        raise ConfigError("path", args.path, "give a path file or --bag (a recorded ROS 2 bag), one of them")
    path: TractorPath | SampledPath
    notes: list[str] = []  # what the file lacked that its reading assumed (a heading-less reverse)
    bag_message = None
    if args.bag is not None:
        from planner.io.bagio import read_bag_message

        # a nav_msgs/Path recorded on --topic (Nav2's planner output is /plan), in the map's frame; a bag
        # recorded while Nav2 replans holds many, so the output names the one verified
        with _cli_names({"index": "--bag-message"}):
            bag_message = read_bag_message(args.bag, args.topic, args.bag_message, frame_id=args.frame_id)
        path = bag_message.path
    elif args.bag_message != 0:
        raise ConfigError("--bag-message", args.bag_message, "picks a message of --bag; give --bag too")
    else:
        # .json, nav_msgs/Path .yaml (in the map's frame, --frame-id), or x,y[,yaw] .csv
        path, notes = load_path_noted(args.path, frame_id=args.frame_id)
    _check_clothoid_ends(path, vehicle)
    given = _joints_arg(args.start_joints, vehicle)
    _check_start_joints(args, path, given, vehicle)
    # gamma_0m lets the report warn where the path steers tighter than the chain can hold (issue 10)
    options = replace(options, steering_limit=steering_limit(vehicle).gamma_max, initial_joint_angles=given)
    options = _relieved_ends(vehicle, grid, path, options, _recorded_relief(args.path, vehicle))
    report = verify(vehicle, grid, path, options)
    run_id = new_run_id()
    prov = provenance(run_id=run_id, command="verify", map=args.map, vehicle=args.vehicle, path=args.path,
                      bag=args.bag, topic=args.topic if args.bag is not None else None,
                      bag_message=None if bag_message is None else bag_message.index,
                      start_joints=args.start_joints,
                      step=args.step, clearance=args.clearance, unit_clearance=args.unit_clearance,
                      clearance_tractor=args.clearance_tractor, clearance_trailers=args.clearance_trailers)

    def payload() -> dict:
        out = path_to_dict(path)
        out.update(chain=chain_to_dict(report.trajectory), report=report.to_dict(),
                   vehicle=vehicle_to_dict(vehicle), map=str(args.map), provenance=prov)
        return out

    def recording(tmp) -> None:
        from viz.recording import record_verification

        record_verification(report, grid, tmp)

    def picture(tmp) -> None:
        from viz.plots import plot_verification

        plot_verification(report, grid, tmp, provenance=prov)

    write_chain_outputs(ChainRun(targets_from_args(args), run_id, prov, vehicle, grid, path, report,
                                 payload=payload, recording=recording, picture=picture, frame_id=args.frame_id,
                                 nav_path_step=args.nav_path_step, geo_origin=_geo_origin(args)))
    if args.json:
        out = report.to_dict()
        if notes:
            out["input_notes"] = notes
        if bag_message is not None:
            out["bag_message"] = {"topic": bag_message.topic, "index": bag_message.index,
                                  "count": bag_message.count, "log_time_ns": bag_message.log_time_ns}
        out["provenance"] = prov
        print(json.dumps(to_jsonable(out), indent=2))
    else:
        if bag_message is not None:
            print(f"bag: verifying {bag_message.describe()} of {args.bag}")
        print(report.summary())
        for note in notes:
            print(f"note: {note}")
    return 0 if report.passed else 1


def _check_start_joints(args, path, given, vehicle) -> None:
    """``--start-joints`` against the joints the path file records, in the command line's terms (degrees).

    A plan from a bent chain records it; ``verify`` starts from it unless told
    otherwise, and a file that says one chain and an option that says another is
    a mistake to name, not to settle silently.
    """
    import math

    from planner.model.path import joints_agree

    recorded = getattr(path, "start_joint_angles", None)
    if recorded is None or (len(recorded) != vehicle.n_trailers and not any(recorded)):
        return  # nothing recorded, or a straight start, which any vehicle may be checked from
    degrees = ",".join(f"{math.degrees(a):.6g}" for a in recorded)
    if len(recorded) != vehicle.n_trailers:
        raise InputError("--vehicle", args.vehicle, f"has {vehicle.n_trailers} trailer(s), but {args.path} records "
                         f"start joints for {len(recorded)} ({degrees} deg): it was made for another vehicle")
    if given is not None and not joints_agree(given, recorded):
        raise InputError("--start-joints", args.start_joints, f"disagrees with the start joints {args.path} records "
                         f"({degrees} deg); leave --start-joints out to start from them")


def _pose_arg(text: str, name: str):
    from planner.model.path import Pose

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


def _plan_run(result, grid, vehicle, prov, targets, *, frame_id: str, nav_path_step: float, geo_origin,
              map_name: str, baseline=None) -> ChainRun:
    """A plan's result as the table of outputs renders it (:mod:`planner.cli.outputs`).

    ``baseline`` (a :class:`planner.analysis.baseline.TractorOnly`) is drawn beside the plan in the recording
    and the picture: the tractor planned alone, and what its path does to the trailers.
    """
    report = result.report

    def recording(tmp) -> None:
        from viz.recording import record_plan

        record_plan(result, grid, tmp, baseline=baseline)

    def picture(tmp) -> None:
        from planner.check.posecheck import plan_end_checks
        from viz.plots import plot_plan

        ends = plan_end_checks(grid, result) if result.path is None else None
        plot_plan(result, grid, tmp, provenance=prov, ends=ends, baseline=baseline)

    t = result.trajectory
    return ChainRun(targets, prov["run_id"], prov, vehicle, grid, result.path, report,
                    payload=lambda: plan_payload(result, prov, map_name=map_name),
                    recording=recording, picture=picture,
                    geojson=lambda: report.to_geojson(start=result.request.start, goal=result.request.goal,
                                                      provenance=prov),
                    speed=None if t is None else t.speed, time=None if t is None else t.time,
                    frame_id=frame_id, nav_path_step=nav_path_step, geo_origin=geo_origin)


_OUTPUTS = CHAIN_OPTIONS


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
    req = result.request
    if result.status.value in ("no_path", "verification_failed") and s.total_time >= 0.9 * req.time_limit:
        lines.append(f"  the {req.time_limit:g} s budget ran out: try a larger --time "
                     f"(e.g. --time {max(10.0, 4.0 * req.time_limit):g})")
    lines.append(f"  planner {s.planner}, seed {s.seed}, {s.attempts} attempt(s), {s.total_time:.2f} s")
    if result.steering is not None:  # None: the budget ran out during the steering analysis
        lines.append("  " + _radius_line(result))
    rate = result.steering_rate()
    if rate["assumed_instant"]:
        lines.append("  steering: assumed instant (the vehicle has no lock_to_lock_time)")
    else:
        head = (f"  steering: {rate['lock_to_lock_time']:g} s lock to lock, sigma {rate['sharpness_limit']:.4f} "
                f"1/m^2 at {rate['max_speed']:g} m/s")
        if rate["continuous_curvature"] is None:
            lines.append(head)
        elif rate["continuous_curvature"] and rate["within_rate"]:
            cusps = " and through cusps" if rate["continuous_at_cusps"] else ""
            lines.append(f"{head}; the path's curvature is continuous between cusps{cusps}, max |dk/ds| "
                         f"{rate['max_sharpness']:.4f} 1/m^2")
        else:
            lines.append(f"{head}; the path has curvature steps (largest {rate['max_curvature_jump']:.3f} 1/m, max "
                         f"|dk/ds| {rate['max_sharpness']:.4f} 1/m^2): the trajectory stops to re-steer at each")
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
        smoothing = s.smoothing
        if smoothing is not None:  # issue 21: the weave, as found and as returned
            b, a = smoothing.before, smoothing.after
            if smoothing.kept:
                how = f"{smoothing.shortcuts} shortcut(s)" + (", fitted continuous" if smoothing.fitted else "")
            elif smoothing.shortcuts:
                how = "the smoothed path failed verification: returned as found"
            else:
                how = f"no shortcut passed in {smoothing.checks} chain check(s): returned as found"
            lines.append(f"  weave: {b.flips} -> {a.flips} curvature sign flip(s), steering effort {b.effort:.3f} -> "
                         f"{a.effort:.3f} 1/m per 10 m ({how})")
    if result.report is not None:
        lines.append(result.report.summary())
    return "\n".join(lines)


def _radius_line(result) -> str:
    """Which turning radius the plan used, and why it is not the 1/gamma_0m that `limits` prints."""
    gamma = result.steering.gamma_max
    margin = result.request.radius_margin
    first = result.request.planning_radius(result.steering)  # the one derivation, as plan() made it
    text = (f"turning radius {first:.3f} m = radius margin {margin:g} x 1/gamma_0m "
            f"({1.0 / gamma:.3f} m, the tightest steady turn at which no joint reaches its limit, as `limits` "
            f"prints)")
    used = [a.turning_radius for a in result.attempts]
    if used and max(used) > first * (1 + 1e-9):
        text += f"; repairs widened it to {max(used):.3f} m"
    return text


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


def _joints_arg(text: str | None, vehicle, flag: str = "--start-joints"):
    """Joint angles given in degrees on the command line, as radians; ``flag`` names the option in messages."""
    import math

    if text is None:
        return None
    try:
        degrees = [float(p) for p in text.split(",")]
    except ValueError:
        raise InputError(flag, text, f"must be {_JOINTS_METAVAR} (one angle per trailer, degrees)") from None
    if len(degrees) != vehicle.n_trailers:
        raise InputError(flag, text, f"needs {vehicle.n_trailers} angle(s) for {vehicle.name}, one per trailer (deg)")
    if not all(math.isfinite(d) for d in degrees):
        raise InputError(flag, text, "must be finite numbers")
    if not all(abs(d) <= 180.0 for d in degrees):  # in the flag's degrees, not the library's radians
        raise InputError(flag, text, "each angle must be in [-180, 180] deg")
    return tuple(math.radians(d) for d in degrees)


def _request_from_args(args, start, goal, vehicle=None):
    import math

    from planner.pipeline import PlanRequest

    extra = {}
    if vehicle is not None:
        unit = _goal_unit_arg(getattr(args, "goal_unit", None))
        if isinstance(unit, int) and unit > vehicle.n_trailers:
            raise InputError("--goal-unit", unit, f"the vehicle has units 0..{vehicle.n_trailers}")
        _check_counts(args)
        extra = {"goal_unit": unit,
                 "initial_joint_angles": _joints_arg(getattr(args, "start_joints", None), vehicle),
                 "max_expansions": getattr(args, "max_expansions", None)}
    tolerance = getattr(args, "align_tolerance", None)
    if tolerance is not None:
        if not 0.0 < tolerance < 180.0:  # in the flag's degrees, not the library's radians
            raise InputError("--align-tolerance", tolerance, "must be in (0, 180) deg")
        extra["align_tolerance"] = math.radians(tolerance)
    if getattr(args, "no_smoothing", False):
        extra["smoothing"] = SmoothingOptions(enabled=False)
    if getattr(args, "continuous_at_cusps", False):
        extra["continuous_at_cusps"] = True
    if getattr(args, "max_speed", None) is not None:
        extra["speed"] = _speed_limits(args)
    with _cli_names(_PLAN_FLAGS):
        return PlanRequest.from_flat(start=start, goal=goal, planner=args.planner, time_limit=args.time, seed=args.seed,
                                     allow_reverse=args.allow_reverse, align=args.align,
                                     radius_margin=args.radius_margin, tractor_clearance=args.tractor_margin,
                                     obstacle_clearance=args.clearance, unit_clearance=args.unit_clearance,
                                     tractor_obstacle_clearance=args.clearance_tractor,
                                     trailer_obstacle_clearance=args.clearance_trailers,
                                     max_iterations=args.iterations, **extra)


def _cmd_plan(args) -> int:
    from planner.core.files import new_run_id
    from planner.core.outputs import provenance
    from planner.model.vehicle import load_vehicle
    from planner.pipeline import plan

    _check_outputs(args, _OUTPUTS)
    start = _pose_arg(args.start, "--start")
    goal = _pose_arg(args.goal, "--goal")
    request = _request_from_args(args, start, goal)  # the request's own checks, before any loading
    vehicle = load_vehicle(args.vehicle)
    request = _request_from_args(args, start, goal, vehicle)
    grid = _load_map_arg(args)
    progress = None
    if sys.stderr.isatty():
        from planner.core.progress import TerminalProgress

        progress = TerminalProgress(sys.stderr)
    try:
        result = plan(grid, vehicle, request, progress=progress)
    finally:
        if progress is not None:
            progress.close()
    prov = provenance(run_id=new_run_id(), command="plan", map=args.map, vehicle=args.vehicle,
                      request=request.to_dict())
    written = write_chain_outputs(_plan_run(result, grid, vehicle, prov, targets_from_args(args),
                                            frame_id=args.frame_id, nav_path_step=args.nav_path_step,
                                            geo_origin=_geo_origin(args), map_name=str(args.map)))
    print(_format_plan(result))
    for w in written:
        print(f"wrote {w}")
    return 0 if result.ok else 1


def _cmd_demo(args) -> int:
    import tempfile
    from pathlib import Path

    from planner.analysis.baseline import tractor_only
    from planner.core.files import check_output_path, new_run_id
    from planner.core.outputs import provenance
    from planner.io.mapio import load_map
    from planner.io.scenarios import DEMO, write_map
    from planner.model.path import Pose
    from planner.model.vehicle import load_vehicle
    from planner.pipeline import PlanRequest, plan

    if args.out is not None:
        check_output_path(args.out, "--out", directory=True)
    with _cli_names(_PLAN_FLAGS):
        PlanRequest.from_flat(start=Pose(0.0, 0.0, 0.0), goal=Pose(0.0, 0.0, 0.0), seed=args.seed,
                              time_limit=args.time, max_iterations=args.iterations,
                              max_expansions=args.max_expansions)
    out = Path(args.out if args.out is not None else tempfile.mkdtemp(prefix="trailer-planner-demo-"))
    out.mkdir(parents=True, exist_ok=True)
    map_yaml = write_map(DEMO["map"], out)
    grid = load_map(map_yaml)
    from planner.io.scenarios import QUERIES

    vehicle = load_vehicle(DEMO["vehicle"])
    start, goal = (Pose(*p) for p in QUERIES[DEMO["map"]][DEMO["query"]])
    request = PlanRequest.from_flat(start=start, goal=goal, seed=args.seed, time_limit=args.time,
                                    max_iterations=args.iterations, max_expansions=args.max_expansions)
    result = plan(grid, vehicle, request)
    # the story the picture tells: what the same OMPL planner returns for the tractor alone, run towards its
    # shortest path as a chain-unaware planner is asked to, and what that path does to the carts
    baseline = tractor_only(grid, vehicle, request, max_iterations=DEMO["baseline_iterations"])
    prov = provenance(run_id=new_run_id(), command="demo", map=str(map_yaml), vehicle=DEMO["vehicle"],
                      request=request.to_dict())
    # the demo's outputs are its folder's files, each written where its optional package is installed
    targets = {"out": out / "plan.json", "csv": out / "plan.csv", "geojson": out / "envelopes.geojson",
               "rrd": out / "plan.rrd" if _have("rerun") else None,
               "png": out / "plan.png" if _have("matplotlib") else None,
               "nav_path": out / "plan.nav_path.yaml",
               "dxf": out / "plan.dxf" if _have("ezdxf") else None,
               "rosbag": out / "plan_bag" if _have("rosbags") else None}
    written = write_chain_outputs(_plan_run(result, grid, vehicle, prov,
                                            {k: None if v is None else str(v) for k, v in targets.items()},
                                            frame_id="map", nav_path_step=0.05, geo_origin=None,
                                            map_name=str(map_yaml), baseline=baseline))
    print(f"demo: {DEMO['vehicle']} on the {DEMO['map']} map ({DEMO['what']})")
    print(_format_plan(result))
    print(f"for comparison, {baseline.describe()} (drawn in the picture and the recording)")
    for w in written:
        print(f"wrote {w}")
    if not _have("rerun"):
        print("no recording written: pip install rerun-sdk (or '.[viz]') for plan.rrd")
    for line in _demo_absences(targets, written):
        print(line)
    print(f"outputs in {out}")
    return 0 if result.ok else 1


def _demo_absences(targets: dict, written: list[str]) -> list[str]:
    """One line for each drawing the demo did not write, saying why (the package to install, or no path)."""
    lines = []
    if targets.get("png") is None:
        lines.append("no picture written: pip install matplotlib (or '.[png]') for plan.png")
    if targets.get("dxf") is None:
        lines.append("no DXF written: pip install ezdxf (or '.[dxf]') for plan.dxf")
    elif str(targets["dxf"]) not in written:  # a plan without a verified path has no envelopes to draw
        lines.append("no DXF written: the plan has no path checked for the whole chain to draw")
    return lines


def _pose_check_from_args(args, grid):
    from planner.check.posecheck import check_pose
    from planner.check.verification import VerifyOptions
    from planner.model.vehicle import load_vehicle

    vehicle = load_vehicle(args.vehicle)
    pose = _pose_arg(args.pose, "--pose")
    options = VerifyOptions(obstacle_clearance=args.clearance, tractor_obstacle_clearance=args.clearance_tractor,
                            trailer_obstacle_clearance=args.clearance_trailers)
    return check_pose(grid, vehicle, pose, _joints_arg(args.joints, vehicle, "--joints"), options)


def _cmd_show(args) -> int:
    from planner.core.files import new_run_id
    from planner.core.outputs import provenance

    if args.pose is not None and args.vehicle is None:
        raise InputError("--vehicle", None, "is required with --pose (the chain to draw)")
    if args.vehicle is not None and args.pose is None:
        raise InputError("--pose", None, "is required with --vehicle (where to draw the chain)")
    if args.joints is not None and args.pose is None:
        raise InputError("--joints", args.joints, "needs --vehicle and --pose")
    _check_outputs(args, ("png",))
    window = _window_arg(args.window)
    grid = _load_map_arg(args)
    check = _pose_check_from_args(args, grid) if args.pose is not None else None
    from viz.plots import plot_pose

    prov = provenance(run_id=new_run_id(), command="show", map=args.map, vehicle=args.vehicle, pose=args.pose,
                      joints=args.joints, window=args.window,
                      clearance=args.clearance, clearance_tractor=args.clearance_tractor,
                      clearance_trailers=args.clearance_trailers)
    plot_pose(grid, check, args.png, provenance=prov, window=window)
    x0, y0, x1, y1 = grid.bounds()
    print(f"map {args.map}: {grid.cols} x {grid.rows} cells at {grid.resolution:g} m, "
          f"x {x0:.2f} .. {x1:.2f} m, y {y0:.2f} .. {y1:.2f} m")
    if check is not None:
        print(check.summary())
    print(f"wrote {args.png}")
    return 0 if check is None or check.passed else 1


def _window_arg(text: str | None):
    import math

    if text is None:
        return None
    try:
        x0, y0, x1, y1 = (float(p) for p in text.split(","))
    except ValueError:
        raise InputError("--window", text, "must be X0,Y0,X1,Y1 (m, map frame)") from None
    if not all(math.isfinite(v) for v in (x0, y0, x1, y1)) or not (x1 > x0 and y1 > y0):
        raise InputError("--window", text, "must be finite with X1 > X0 and Y1 > Y0")
    return (x0, y0, x1, y1)


def _cmd_check_pose(args) -> int:
    from planner.core.outputs import provenance, to_jsonable

    grid = _load_map_arg(args)
    check = _pose_check_from_args(args, grid)
    if args.json:
        out = check.to_dict()
        out["provenance"] = provenance(command="check-pose", map=args.map, vehicle=args.vehicle, pose=args.pose,
                                       joints=args.joints)
        print(json.dumps(to_jsonable(out), indent=2))
    else:
        print(check.summary())
    return 0 if check.passed else 1


def _planner_arg(text: str) -> str:
    from planner.core.choices import planner_name

    try:
        return planner_name(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(exc.reason) from None


def _build_parser() -> argparse.ArgumentParser:
    from planner import __version__

    parser = _Parser(
        prog="trailer-planner",
        description="Steering-feasible path planning for a tractor pulling passive trailers. "
                    "Poses are X,Y,YAW_DEG in the map frame (m, m, degrees); negative values may be given "
                    "plainly, e.g. --start -13,-12,90.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("vehicles", help="list the bundled vehicle presets")
    p.set_defaults(func=_cmd_vehicles)

    p = sub.add_parser("limits", help="the tractor's steering limit gamma_0m for a vehicle")
    _add_positional_or_option(p, "vehicle", "VEHICLE", "a preset name (see 'vehicles') or a vehicle YAML file")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--curvature-tolerance", type=float, default=1e-4, metavar="PER_M",
                   help="bisection tolerance of gamma_0m in 1/m")
    _add_deprecated(p, "--tolerance", "--curvature-tolerance", type=float, metavar="PER_M")
    _add_max_speed(p, "the speed the curvature rate sigma is printed for")
    p.add_argument("--rrd", metavar="FILE.rrd", help="write a rerun recording of the step response")
    p.set_defaults(func=_cmd_limits)

    p = sub.add_parser("verify", help="verify a tractor path for the whole chain (exit 1 if it fails)")
    _add_map_args(p)
    p.add_argument("--vehicle", required=True, metavar="VEHICLE", help="a preset name or a vehicle YAML file")
    p.add_argument("path", nargs="?", metavar="PATH",
                   help="path file: trailer-planner JSON, nav_msgs/Path YAML (.yaml) "
                        "or x,y[,yaw] CSV (.csv); curvature and direction derived where missing")
    p.add_argument("--bag", metavar="BAG",
                   help="instead of a path file, a recorded ROS 2 bag: a rosbag2 folder, or one .mcap or .db3 "
                        "file; the nav_msgs/Path on --topic (needs the [ros] extra)")
    p.add_argument("--topic", default="/plan", metavar="TOPIC",
                   help="the bag's nav_msgs/Path topic to verify (Nav2's planner output is /plan)")
    p.add_argument("--bag-message", type=int, default=0, metavar="K",
                   help="which of the topic's messages to verify, 0-based in log order; negative counts from "
                        "the end (-1: the last, Nav2's latest plan); the output says which of how many")
    p.add_argument("--step", type=float, metavar="M", help="simulation step in m (default: half a cell, 0.5-5 cm)")
    p.add_argument("--start-joints", metavar=_JOINTS_METAVAR,
                   help="joint angles at the start, one per trailer (deg); default: those the path file "
                        "records (a plan's output), else a straight chain")
    _add_clearance_args(p)
    _add_unit_clearance(p)
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    _add_chain_outputs(p, out="write the path with the chain's poses and the report",
                       geojson="write envelopes, tracks and violations as RFC 7946 GeoJSON")
    _add_exchange_outputs(p)
    p.set_defaults(func=_cmd_verify)

    p = sub.add_parser("plan", help="plan a path the whole chain can drive (exit 1 if none)")
    _add_map_args(p)
    p.add_argument("--vehicle", required=True, metavar="VEHICLE", help="a preset name or a vehicle YAML file")
    p.add_argument("--start", required=True, metavar="X,Y,YAW_DEG", help="tractor start pose (m, m, deg)")
    p.add_argument("--goal", required=True, metavar="X,Y,YAW_DEG", help="goal pose of the --goal-unit (m, m, deg)")
    p.add_argument("--planner", type=_planner_arg, default="bitstar", metavar="NAME",
                   help="bitstar, rrtconnect, rrtstar or informedrrtstar (OMPL spellings such as BITstar too)")
    p.add_argument("--time", type=float, default=5.0, metavar="S", help="time budget in s, repairs included")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="random seed")
    p.add_argument("--iterations", type=int, metavar="N",
                   help="stop each OMPL run after this many iterations (bit-exact runs)")
    p.add_argument("--allow-reverse", action="store_true", help="Reeds-Shepp: allow reversing")
    p.add_argument("--align", action="store_true", help="arrive with every joint straight (a run-in)")
    p.add_argument("--align-tolerance", type=float, default=2.0, metavar="DEG",
                   help="with --align: the largest absolute joint angle at the goal that counts as straight (degrees) "
                        "(a larger one needs a shorter run-in)")
    p.add_argument("--no-smoothing", action="store_true",
                   help="return the path as the stage found it, without the smoothing pass (its weave is still "
                        "reported)")
    p.add_argument("--continuous-at-cusps", action="store_true",
                   help="with a steering rate: keep the curvature continuous through cusps too (for vehicles that "
                        "must not steer standing still)")
    _add_max_speed(p, "the speed profile's maximum speed, which sets the path's curvature rate sigma")
    p.add_argument("--radius-margin", type=float, default=1.05, metavar="X",
                   help="plan at this multiple (>= 1) of the minimum turning radius 1/gamma_0m")
    _add_clearance_args(p)
    _add_unit_clearance(p)
    _add_tractor_margin(p)
    p.add_argument("--goal-unit", metavar="tractor|last|N", default="tractor",
                   help="the unit whose axle pose --goal is (last: the last trailer)")
    p.add_argument("--start-joints", metavar=_JOINTS_METAVAR, help="joint angles at the start, one per trailer (deg)")
    _add_max_expansions_arg(p)
    _add_chain_outputs(p, out="write the path, chain, trajectory and report as JSON",
                       csv="write the trajectory samples as CSV (# provenance header)",
                       geojson="write envelopes, tracks, start and goal as RFC 7946 GeoJSON")
    _add_exchange_outputs(p)
    p.set_defaults(func=_cmd_plan)

    p = sub.add_parser("show", help="draw a map with a metric grid, and the chain at a pose (exit 1 if not free)")
    _add_positional_or_option(p, "map", "MAP", "map_server YAML, or an image with --resolution")
    _add_map_args(p, required=False)
    p.add_argument("--vehicle", metavar="VEHICLE", help="a preset name or a vehicle YAML file (with --pose)")
    p.add_argument("--pose", "--start", dest="pose", metavar="X,Y,YAW_DEG",
                   help="tractor pose (m, m, deg); --start as on plan")
    p.add_argument("--joints", "--start-joints", dest="joints", metavar=_JOINTS_METAVAR,
                   help="joint angles theta_1..theta_n in deg (default straight); --start-joints as on plan")
    _add_clearance_args(p)
    p.add_argument("--window", metavar="X0,Y0,X1,Y1", help="draw only this part of the map (m, map frame)")
    p.add_argument("--png", required=True, metavar="FILE.png", help="the picture to write")
    p.set_defaults(func=_cmd_show)

    p = sub.add_parser("check-pose", help="is the chain free at a pose? (exit 0 free, 1 not free)")
    _add_positional_or_option(p, "map", "MAP", "map_server YAML, or an image with --resolution")
    _add_map_args(p, required=False)
    p.add_argument("--vehicle", required=True, metavar="VEHICLE", help="a preset name or a vehicle YAML file")
    p.add_argument("--pose", "--start", dest="pose", required=True, metavar="X,Y,YAW_DEG",
                   help="tractor pose (m, m, deg); --start as on plan")
    p.add_argument("--joints", "--start-joints", dest="joints", metavar=_JOINTS_METAVAR,
                   help="joint angles theta_1..theta_n in deg (default straight); --start-joints as on plan")
    _add_clearance_args(p)
    p.add_argument("--json", action="store_true", help="print the verdict as JSON")
    p.set_defaults(func=_cmd_check_pose)

    p = sub.add_parser("demo", help="plan the bundled default scenario and write every output")
    p.add_argument("--out", metavar="DIR", help="output folder (default: a new temporary folder)")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="random seed")
    p.add_argument("--time", type=float, default=120.0, metavar="S",
                   help="time budget in s (a cap: the counts below end the run)")
    # counts, not the clock, end the default demo, so it gives the same path on a loaded machine
    p.add_argument("--iterations", type=int, default=1000, metavar="N",
                   help="stop each OMPL run after this many iterations (bit-exact runs)")
    _add_max_expansions_arg(p, default=20000)
    p.set_defaults(func=_cmd_demo)

    register_bench(sub)  # the suite, in planner/bench/ with its scenarios, is imported only when it runs
    register_swept(sub)  # turn-test, template, follow
    register_matrix(sub)
    return parser


# options whose value is a list of numbers that may begin with a minus sign
_NUMBER_LIST_OPTIONS = ("--start", "--goal", "--pose", "--joints", "--window", "--start-joints")


def _join_number_lists(argv: Sequence[str]) -> list[str]:
    """``--start -13,-12,90`` -> ``--start=-13,-12,90``.

    argparse takes a value that starts with ``-`` (and is not a plain negative
    number) for an option; a pose in a map with a negative origin is one.
    """
    out: list[str] = []
    k = 0
    argv = list(argv)
    while k < len(argv):
        token = argv[k]
        if token in _NUMBER_LIST_OPTIONS and k + 1 < len(argv) and _looks_numeric(argv[k + 1]):
            out.append(f"{token}={argv[k + 1]}")
            k += 2
            continue
        out.append(token)
        k += 1
    return out


def _looks_numeric(text: str) -> bool:
    parts = text.split(",")
    try:
        [float(p) for p in parts]
    except ValueError:
        return False
    return text.startswith("-")


def _unknown_option(parser: argparse.ArgumentParser, argv: Sequence[str]) -> str | None:
    """A message for the first option the chosen command does not have, with the nearest one.

    The same words as ``python -m planner.bench`` says them (:func:`planner.bench.command.unknown_option`), and
    an option another command spells differently (:data:`_SYNONYMS`) is pointed to this command's spelling.
    """
    sub_action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    command = next((t for t in argv if t in sub_action.choices), None)
    target = sub_action.choices[command] if command else parser
    after = list(argv)[list(argv).index(command) + 1:] if command else list(argv)
    return unknown_option(target, after, synonyms=_SYNONYMS)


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
    argv = _join_number_lists(sys.argv[1:] if argv is None else argv)

    def run() -> int:
        try:
            unknown = _unknown_option(parser, argv)
            if unknown:
                raise _UsageError(unknown)
            args = parser.parse_args(argv)
            clash = _resolve_positional_or_option(args)
            if clash:
                raise _UsageError(f"trailer-planner {clash}")
        except _UsageError as exc:
            print(str(exc), file=sys.stderr)
            return 2
        return int(args.func(args) or 0)

    return exit_status("trailer-planner", run)


if __name__ == "__main__":
    sys.exit(main())
