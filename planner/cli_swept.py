"""``trailer-planner turn-test | template | follow``: the swept-path analyses on the command line.

Exit codes as elsewhere: 0 the vehicle passes / the template is feasible /
the line is followed and verified; 1 it does not (outputs are still
written); 2 bad input, one line on stderr.
"""

from __future__ import annotations

import json
import math

from .errors import InputError

__all__ = ["register"]


def _positive(value: float | None, name: str, unit: str = "m") -> None:
    if value is not None and not (value > 0 and math.isfinite(value)):
        raise InputError(name, value, f"must be a positive number ({unit})")


def _cmd_turn_test(args) -> int:
    from .outputs import provenance, to_jsonable, write_json
    from .turntest import turn_test
    from .vehicle import load_vehicle

    vehicle = load_vehicle(args.vehicle)
    result = turn_test(vehicle, args.standard)
    prov = provenance(command="turn-test", vehicle=args.vehicle, standard=args.standard)
    if args.geojson and result.runs:
        write_json(args.geojson, dict(_turn_geojson(result), provenance=prov))
    if args.png:
        from viz.swept_plots import plot_turn_test

        plot_turn_test(result, args.png)
    if args.json:
        out = result.to_dict()
        out["provenance"] = prov
        print(json.dumps(to_jsonable(out), indent=2))
    else:
        print(result.summary())
    return 0 if result.passed else 1


def _turn_geojson(result) -> dict:
    feats = []
    for run in result.runs:
        for f in run.report.to_geojson()["features"]:
            f["properties"]["direction"] = run.direction
            feats.append(f)
    return {"type": "FeatureCollection", "features": feats}


def _cmd_template(args) -> int:
    from .outputs import provenance, to_jsonable, write_json
    from .template import turning_template, write_template_dxf
    from .vehicle import load_vehicle

    _positive(args.radius, "--radius")
    if not (math.isfinite(args.angle) and 0 < args.angle <= 720):
        raise InputError("--angle", args.angle, "must be in (0, 720] degrees")
    vehicle = load_vehicle(args.vehicle)
    template = turning_template(vehicle, math.radians(args.angle), args.radius, direction=-1 if args.right else 1)
    prov = provenance(command="template", vehicle=args.vehicle, angle_deg=args.angle, radius=args.radius,
                      right=args.right)
    if args.geojson:
        write_json(args.geojson, dict(template.to_geojson(), provenance=prov))
    if args.dxf:
        write_template_dxf(template, args.dxf, prov)
    if args.png:
        from viz.swept_plots import plot_template

        plot_template(template, args.png)
    if args.json:
        out = template.to_dict()
        out["provenance"] = prov
        print(json.dumps(to_jsonable(out), indent=2))
    else:
        print(template.summary())
    return 0 if template.ok else 1


def _cmd_follow(args) -> int:
    from .cli import _load_map_arg
    from .follow import FollowOptions, follow_line
    from .lineio import load_line
    from .outputs import provenance, to_jsonable, write_atomic, write_json
    from .pathio import chain_to_dict, path_to_dict, samples_csv, write_path_json
    from .vehicle import load_vehicle, vehicle_to_dict
    from .verification import VerifyOptions

    _positive(args.lookahead, "--lookahead")
    _positive(args.tolerance, "--tolerance")
    _positive(args.corner_tolerance, "--corner-tolerance")
    for name in ("clearance", "unit_clearance"):
        value = getattr(args, name)
        if not (value >= 0 and math.isfinite(value)):
            raise InputError("--" + name.replace("_", "-"), value, "must be a number of metres >= 0")
    vehicle = load_vehicle(args.vehicle)
    grid = _load_map_arg(args)
    line = load_line(args.line)
    options = FollowOptions(lookahead=args.lookahead, tolerance=args.tolerance,
                            corner_tolerance=args.corner_tolerance,
                            verify=VerifyOptions(obstacle_clearance=args.clearance,
                                                 unit_clearance=args.unit_clearance))
    result = follow_line(vehicle, grid, line, options)
    report = result.report
    prov = provenance(command="follow", map=args.map, vehicle=args.vehicle, line=args.line,
                      lookahead=args.lookahead, tolerance=args.tolerance, corner_tolerance=args.corner_tolerance,
                      clearance=args.clearance, unit_clearance=args.unit_clearance)
    if args.geojson:
        gj = report.to_geojson()
        gj["features"].append({"type": "Feature", "properties": {"name": "drawn line"},
                               "geometry": {"type": "LineString", "coordinates": line.points.tolist()}})
        for c in result.corners:
            gj["features"].append({"type": "Feature",
                                   "properties": {"untrackable_corner": True, "radius": c.radius,
                                                  "lock_radius": c.lock_radius, "station": c.station},
                                   "geometry": {"type": "Point", "coordinates": [c.x, c.y]}})
        gj["provenance"] = prov  # a GeoJSON foreign member (RFC 7946, 6.1)
        write_json(args.geojson, gj)
    if args.out:
        payload = path_to_dict(result.path)
        payload.update(chain=chain_to_dict(report.trajectory), report=report.to_dict(), follow=result.to_dict(),
                       vehicle=vehicle_to_dict(vehicle), map=str(args.map), provenance=prov)
        payload["follow"].pop("report", None)
        write_path_json(args.out, payload)
    if args.csv:
        write_atomic(args.csv, samples_csv(report.trajectory))
    if args.rrd:
        from viz.recording import record_verification

        record_verification(report, grid, args.rrd)
    if args.png:
        from viz.swept_plots import plot_follow

        plot_follow(result, grid, args.png)
    if args.json:
        out = result.to_dict()
        out["provenance"] = prov
        print(json.dumps(to_jsonable(out), indent=2))
    else:
        print(result.summary())
    return 0 if result.ok else 1


def register(sub) -> None:
    """Add the turn-test, template and follow subcommands to the CLI's subparsers."""
    from .turntest import STANDARDS

    p = sub.add_parser("turn-test", help="the EU turning-circle test (12.50 m / 5.30 m annulus); exit 1 on fail")
    p.add_argument("vehicle", help="a preset name or a vehicle YAML file")
    p.add_argument("--standard", default="eu-annulus", choices=sorted(STANDARDS),
                   help="the test (default eu-annulus: Directive 96/53/EC)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--png", metavar="FILE", help="draw the annulus and every unit's envelope")
    p.add_argument("--geojson", metavar="FILE", help="write the envelopes of both turns as GeoJSON")
    p.set_defaults(func=_cmd_turn_test)

    p = sub.add_parser("template", help="a turning template: straight in, turn, straight out until settled")
    p.add_argument("vehicle", help="a preset name or a vehicle YAML file")
    p.add_argument("--angle", type=float, required=True, metavar="DEG", help="turn angle in degrees (0, 720]")
    p.add_argument("--radius", type=float, required=True, metavar="R",
                   help="radius of the tractor's axle reference point in the turn (m)")
    p.add_argument("--right", action="store_true", help="turn right (default left)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--png", metavar="FILE", help="draw the template")
    p.add_argument("--dxf", metavar="FILE", help="write the template as DXF (needs ezdxf: the dxf extra)")
    p.add_argument("--geojson", metavar="FILE", help="write envelopes, paths and annotations as GeoJSON")
    p.set_defaults(func=_cmd_template)

    from .cli import _add_map_args

    p = sub.add_parser("follow", help="follow a drawn line with pure pursuit and verify the chain (exit 1 if not)")
    _add_map_args(p)
    p.add_argument("--vehicle", required=True, help="a preset name or a vehicle YAML file")
    p.add_argument("line", help="the drawn line: GeoJSON LineString, DXF LWPOLYLINE or CSV x,y (map metres)")
    p.add_argument("--lookahead", type=float, metavar="M",
                   help="pure pursuit look-ahead (default half the tractor's body length)")
    p.add_argument("--tolerance", type=float, metavar="M", help="largest deviation from the line accepted")
    p.add_argument("--corner-tolerance", type=float, default=0.1, metavar="M",
                   help="how far a rounded corner may stay from a drawn vertex (default 0.1 m)")
    p.add_argument("--clearance", type=float, default=0.0, help="required obstacle clearance in m")
    p.add_argument("--unit-clearance", type=float, default=0.0, help="required clearance between units in m")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--geojson", metavar="OUT", help="write envelopes, the drawn line and its corners as GeoJSON")
    p.add_argument("--out", metavar="PATH.json", help="write the tractor path with the chain and the report")
    p.add_argument("--csv", metavar="FILE", help="write the sampled path and chain as CSV")
    p.add_argument("--rrd", metavar="FILE", help="write a rerun recording")
    p.add_argument("--png", metavar="FILE", help="draw the followed line on the map")
    p.set_defaults(func=_cmd_follow)
