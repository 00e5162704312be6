"""``trailer-planner turn-test | template | follow``: the swept-path analyses on the command line.

Exit codes as elsewhere: 0 the vehicle passes / the template is feasible /
the line is followed and verified; 1 it does not (outputs are still
written); 2 bad input, one line on stderr.
"""

from __future__ import annotations

import math

from planner.core.outputs import json_text as _json_text
from planner.errors import InputError

from .args import (
    VERIFY_FLAGS,
    add_chain_outputs,
    add_clearance_args,
    add_exchange_outputs,
    add_geo_origin,
    add_map_args,
    add_positional_or_option,
    add_unit_clearance,
    cli_names,
    geo_origin,
)
from .args import check_outputs as _check_outputs
from .args import geojson_text as _geojson_text
from .args import load_map_arg as _load_map_arg
from .outputs import FILE, OPTIONS, TEXT, ChainRun, publish, targets_from_args, write_chain_outputs

__all__ = ["register"]


def _positive(value: float | None, name: str) -> None:
    from planner.core.validate import length

    if value is not None:
        length(value, name, InputError)


def _prepare(args, names) -> str:
    """Refuse unwritable outputs before any work; a run id for the provenance and the staged files."""
    from planner.core.files import new_run_id

    _check_outputs(args, names)
    return new_run_id()


def _write_outputs(args, run_id: str, texts: dict, files: dict) -> None:
    """Render every output the options ask for, then rename them all together (:func:`planner.cli.outputs.publish`).

    ``texts`` maps an option (``"geojson"``) to a function returning the file's
    text, ``files`` one to a ``write(tmp)`` that renders the file itself; an
    option not given, or mapped to ``None`` (nothing to write), is skipped
    without rendering anything.
    """
    rendered = {name: (TEXT, text()) for name, text in texts.items()
                if getattr(args, name) is not None and text is not None}
    rendered.update((name, (FILE, write)) for name, write in files.items()
                    if getattr(args, name) is not None and write is not None)
    publish(run_id, {name: getattr(args, name) for name in rendered}, rendered)


def _print_result(result, prov: dict, as_json: bool) -> None:
    """A swept-path result on stdout: its JSON with the provenance, or its text summary."""
    if as_json:
        print(_json_text(dict(result.to_dict(), provenance=prov)), end="")
    else:
        print(result.summary())


def _cmd_turn_test(args) -> int:
    from planner.analysis.turntest import turn_test
    from planner.core.outputs import provenance
    from planner.model.vehicle import load_vehicle

    run_id = _prepare(args, ("geojson", "png"))
    vehicle = load_vehicle(args.vehicle)
    result = turn_test(vehicle, args.standard)
    prov = provenance(run_id=run_id, command="turn-test", vehicle=args.vehicle, standard=args.standard)
    _write_outputs(args, run_id,
                   texts={"geojson": (lambda: _geojson_text(_turn_geojson(result, prov), args, run_id))
                          if result.runs else None},
                   files={"png": lambda tmp: _swept_plots().plot_turn_test(result, tmp, provenance=prov)})
    _print_result(result, prov, args.json)
    return 0 if result.passed else 1


def _swept_plots():
    """:mod:`viz.swept_plots`, imported only when a picture is drawn (matplotlib is optional)."""
    from viz import swept_plots

    return swept_plots


def _turn_geojson(result, provenance: dict) -> dict:
    from planner.io.geojson import collection

    feats = []
    for run in result.runs:
        for f in run.report.to_geojson()["features"]:
            f["properties"]["direction"] = run.direction
            feats.append(f)
    return collection(feats, provenance=provenance)


def _cmd_template(args) -> int:
    from planner.analysis.template import turning_template, write_template_dxf
    from planner.core.outputs import provenance
    from planner.core.validate import real
    from planner.model.vehicle import load_vehicle

    run_id = _prepare(args, ("geojson", "png", "dxf"))
    real(args.angle, "--angle", InputError, low=0.0, low_open=True, high=720.0, unit="degrees")
    real(args.radius, "--radius", InputError, low=0.0, low_open=True, high=100.0, unit="m")
    vehicle = load_vehicle(args.vehicle)
    template = turning_template(vehicle, math.radians(args.angle), args.radius, direction=-1 if args.right else 1)
    prov = provenance(run_id=run_id, command="template", vehicle=args.vehicle, angle_deg=args.angle,
                      radius=args.radius, right=args.right)
    _write_outputs(args, run_id,
                   texts={"geojson": lambda: _geojson_text(template.to_geojson(provenance=prov), args, run_id)},
                   files={"dxf": lambda tmp: write_template_dxf(template, tmp, prov),
                          "png": lambda tmp: _swept_plots().plot_template(template, tmp, provenance=prov)})
    _print_result(template, prov, args.json)
    return 0 if template.ok else 1


def _cmd_follow(args) -> int:
    from dataclasses import replace

    from planner.analysis.follow import FollowOptions, follow_line
    from planner.chain.steering import steering_limit
    from planner.check.verification import VerifyOptions
    from planner.core.outputs import provenance
    from planner.io.lineio import load_line
    from planner.io.pathio import chain_to_dict, path_to_dict
    from planner.model.vehicle import load_vehicle, vehicle_to_dict

    run_id = _prepare(args, OPTIONS)
    _positive(args.lookahead, "--lookahead")
    _positive(args.tolerance, "--tolerance")
    _positive(args.corner_tolerance, "--corner-tolerance")
    with cli_names(VERIFY_FLAGS):
        verify_options = VerifyOptions(obstacle_clearance=args.clearance, unit_clearance=args.unit_clearance,
                                       tractor_obstacle_clearance=args.clearance_tractor,
                                       trailer_obstacle_clearance=args.clearance_trailers)
    vehicle = load_vehicle(args.vehicle)
    grid = _load_map_arg(args)
    line = load_line(args.line)
    # gamma_0m lets the report warn where the tractor steers tighter than the chain can hold, as verify does
    verify_options = replace(verify_options, steering_limit=steering_limit(vehicle).gamma_max)
    options = FollowOptions(lookahead=args.lookahead, tolerance=args.tolerance,
                            corner_tolerance=args.corner_tolerance, verify=verify_options, reverse=args.reverse,
                            track=True)
    result = follow_line(vehicle, grid, line, options)
    report = result.report
    prov = provenance(run_id=run_id, command="follow", map=args.map, vehicle=args.vehicle, line=args.line,
                      lookahead=args.lookahead, tolerance=args.tolerance, corner_tolerance=args.corner_tolerance,
                      clearance=args.clearance, clearance_tractor=args.clearance_tractor,
                      clearance_trailers=args.clearance_trailers, unit_clearance=args.unit_clearance,
                      reverse=args.reverse)

    def geojson() -> dict:
        from planner.io.geojson import feature, point
        from planner.io.geojson import line as line_geometry

        gj = report.to_geojson(provenance=prov)
        gj["features"].append(feature("drawn_line", line_geometry(line.points)))
        for c in result.corners:
            gj["features"].append(feature("untrackable_corner", point(c.x, c.y), radius=c.radius,
                                          lock_radius=c.lock_radius, station=c.station))
        return gj

    def payload() -> dict:
        out = path_to_dict(result.path)
        follow = result.to_dict()
        follow.pop("report", None)
        out.update(chain=chain_to_dict(report.trajectory), report=report.to_dict(), follow=follow,
                   vehicle=vehicle_to_dict(vehicle), map=str(args.map), provenance=prov)
        return out

    def recording(tmp) -> None:
        from viz.recording import record_verification

        record_verification(report, grid, tmp)

    write_chain_outputs(ChainRun(targets_from_args(args), run_id, prov, vehicle, grid, result.path, report,
                                 payload=payload, recording=recording,
                                 picture=lambda tmp: _swept_plots().plot_follow(result, grid, tmp, provenance=prov),
                                 geojson=geojson, frame_id=getattr(args, "frame_id", "map"),
                                 nav_path_step=getattr(args, "nav_path_step", 0.05), geo_origin=geo_origin(args)))
    _print_result(result, prov, args.json)
    return 0 if result.ok else 1


def register(sub) -> None:
    """Add the turn-test, template and follow subcommands to the CLI's subparsers."""
    from planner.analysis.turntest import STANDARDS

    p = sub.add_parser("turn-test", help="the EU turning-circle test (12.50 m / 5.30 m annulus); exit 1 on fail")
    add_positional_or_option(p, "vehicle", "VEHICLE", "a preset name or a vehicle YAML file")
    p.add_argument("--standard", default="eu-annulus", choices=sorted(STANDARDS),
                   help="the test (eu-annulus: Directive 96/53/EC)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--png", metavar="FILE.png", help="draw the annulus and every unit's envelope")
    p.add_argument("--geojson", metavar="FILE.geojson", help="write the envelopes of both turns as GeoJSON")
    add_geo_origin(p)
    p.set_defaults(func=_cmd_turn_test)

    p = sub.add_parser("template", help="a turning template: straight in, turn, straight out until settled")
    add_positional_or_option(p, "vehicle", "VEHICLE", "a preset name or a vehicle YAML file")
    p.add_argument("--angle", type=float, required=True, metavar="DEG", help="turn angle in degrees (0, 720]")
    p.add_argument("--radius", type=float, required=True, metavar="M",
                   help="radius of the tractor's axle reference point in the turn (m)")
    p.add_argument("--right", action="store_true", help="turn right (default left)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--png", metavar="FILE.png", help="draw the template")
    p.add_argument("--dxf", metavar="FILE.dxf", help="write the template as DXF (needs ezdxf: the [dxf] extra)")
    p.add_argument("--geojson", metavar="FILE.geojson", help="write envelopes, paths and annotations as GeoJSON")
    add_geo_origin(p)
    p.set_defaults(func=_cmd_template)

    p = sub.add_parser("follow", help="follow a drawn line with pure pursuit and verify the chain (exit 1 if not)")
    add_map_args(p)
    p.add_argument("--vehicle", required=True, metavar="VEHICLE", help="a preset name or a vehicle YAML file")
    p.add_argument("line", metavar="LINE",
                   help="the drawn line: GeoJSON LineString, DXF LWPOLYLINE or CSV x,y (map metres)")
    p.add_argument("--lookahead", type=float, metavar="M",
                   help="pure pursuit look-ahead (default half the tractor's body length)")
    p.add_argument("--tolerance", type=float, metavar="M",
                   help="largest deviation from the line accepted, m (the tractor's axle; the last trailer's with "
                        "--reverse); default: none, the deviation is reported but not judged")
    p.add_argument("--corner-tolerance", type=float, default=0.1, metavar="M",
                   help="how far a rounded corner may stay from a drawn vertex, m")
    p.add_argument("--reverse", action="store_true",
                   help="reverse the chain with its last trailer's axle on the line (from its first point to its "
                        "last), steered by the reverse law; reports the first place the chain cannot hold the line")
    add_clearance_args(p)
    add_unit_clearance(p)
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    add_chain_outputs(p, out="write the tractor path with the chain and the report",
                      geojson="write envelopes, the drawn line and its corners as GeoJSON",
                      png="draw the followed line on the map")
    add_exchange_outputs(p)
    p.set_defaults(func=_cmd_follow)
