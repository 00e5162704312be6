"""The ``trailer-planner`` command line.

Errors in input print one line on stderr and exit with code 2; no traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Callable, Sequence

from .errors import InputError, OptionalDependencyError, TrailerPlannerError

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
    from .report import format_limits, provenance, to_jsonable
    from .steering import steering_limit
    from .vehicle import load_vehicle

    vehicle = load_vehicle(args.vehicle)
    if not args.tolerance > 0:
        raise InputError("--tolerance", args.tolerance, "must be > 0 (1/m)")
    limit = steering_limit(vehicle, args.tolerance)
    if args.rrd:
        from viz.recording import record_limits

        record_limits(limit, vehicle, args.rrd)
    if args.json:
        payload = limit.to_dict()
        payload.update(provenance(vehicle=args.vehicle, tolerance=args.tolerance))
        print(json.dumps(to_jsonable(payload), indent=2))
    else:
        print(format_limits(limit))
    return 0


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

    for register in _EXTRA_COMMANDS:
        register(sub)
    return parser


_EXTRA_COMMANDS: list[Callable] = []


def main(argv: Sequence[str] | None = None) -> int:
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
        return int(args.func(args) or 0)
    except _UsageError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    except OptionalDependencyError as exc:
        print(f"trailer-planner: {exc}", file=sys.stderr)
        return 2
    except InputError as exc:
        print(f"trailer-planner: {exc}", file=sys.stderr)
        return 2
    except TrailerPlannerError as exc:
        print(f"trailer-planner: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("trailer-planner: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
