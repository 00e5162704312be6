"""``trailer-planner bench`` and ``python -m planner.bench``: the benchmark suite's command line.

Run it with::

    trailer-planner bench                      # the quick suite, 2 worker processes
    trailer-planner bench --full --jobs 2      # more seeds, every planner, scaling runs
    trailer-planner bench --scenario my.yaml --out bench.json

The suite's scenario files and real maps ship inside the package
(``planner/bench/scenarios``, ``planner/bench/maps``), so the command runs
the same from an installed package as from a checkout. ``python -m
benchmarks`` in a checkout is the same command.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from planner.core.choices import nearest
from planner.errors import ConfigError, exit_status

__all__ = ["add_arguments", "run_from_args", "register", "main", "unknown_option"]


def unknown_option(parser: argparse.ArgumentParser, tokens: Sequence[str],
                   synonyms: dict[str, str] | None = None) -> str | None:
    """``PROG: unknown option --jo (did you mean --jobs?)`` for the first option ``parser`` lacks, else ``None``.

    Both command lines say an unknown option in these words (``trailer-planner`` for each command, this
    module's :func:`main` for ``python -m planner.bench``), before argparse would, since argparse says
    "unrecognized arguments" without a suggestion.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The (sub)command's parser; its ``prog`` begins the message.
    tokens : sequence of str
        The command line after the command's name; reading stops at ``--``.
    synonyms : dict, optional
        Another command's spelling to this one's (``--pose`` to ``--start``): when the parser has the
        right-hand option, the message names it ("plan calls it --start") instead of a near miss.

    Returns
    -------
    str or None
        The one-line message, or ``None`` when every option is known.
    """
    known = {o for a in parser._actions for o in a.option_strings}
    for token in tokens:
        if token == "--":
            break
        if not token.startswith("--"):
            continue
        name = token.split("=", 1)[0]
        if name in known:
            continue
        other = (synonyms or {}).get(name)
        if other in known:
            return f"{parser.prog}: unknown option {name} ({parser.prog.split()[-1]} calls it {other})"
        # an old spelling still accepted (its help suppressed) is not one to suggest
        current = [o for a in parser._actions if a.help != argparse.SUPPRESS for o in a.option_strings]
        near = nearest(name.lstrip("-"), [o.lstrip("-") for o in current if o.startswith("--")])
        hint = f" (did you mean --{near}?)" if near else ""
        return f"{parser.prog}: unknown option {name}{hint}"
    return None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the bench options on ``parser``."""
    suite = parser.add_mutually_exclusive_group()
    suite.add_argument("--quick", action="store_true",
                       help="the quick suite (default): a few seeds and planners, about 2 minutes on 2 cores")
    suite.add_argument("--full", action="store_true",
                       help="the full suite: more seeds, every planner, and the scaling runs")
    parser.add_argument("--jobs", type=int, default=2, metavar="N", help="worker processes (default %(default)s)")
    parser.add_argument("--out", metavar="FILE.json", help="write every figure, the versions and the machine as JSON")
    parser.add_argument("--ompl-log", metavar="DIR",
                        help="also write OMPL benchmark logs, one per scenario and query, into DIR "
                             "(for ompl_benchmark_statistics and Planner Arena)")
    parser.add_argument("--scenario", nargs="+", action="extend", metavar="FILE",
                        help="scenario YAML files to run instead of the suite's own (planner/bench/scenarios)")
    parser.add_argument("--scaling", action="store_true",
                        help="also run the map-size and trailer-count scaling cases (always on with --full)")
    parser.add_argument("--no-baseline", action="store_true", help="skip the tractor-only baseline")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    parser.add_argument("--no-query-check", action="store_true",
                        help="plan queries whose start or goal chain fails the verifier instead of refusing them")


def run_from_args(args: argparse.Namespace) -> int:
    """Run the suite as the command line asked, print the tables, write the JSON.

    Returns
    -------
    int
        0 when every run completed (whatever the planners achieved), 1 when
        some run could not be made (its worker failed, or the planner lacks a
        field the scenario needs).
    """
    from planner.core.files import check_output_path
    from planner.core.outputs import write_json

    from .ompllog import write_ompl_logs
    from .suite import run_suite
    from .tables import format_scaling, format_table

    if args.jobs < 1:
        raise ConfigError("--jobs", args.jobs, "must be an integer >= 1")
    if args.ompl_log is not None:
        check_output_path(args.ompl_log, "--ompl-log", directory=True)
    suite = "full" if args.full else "quick"
    config = {"suite": suite, "jobs": args.jobs, "scenario": args.scenario, "out": args.out,
              "ompl_log": args.ompl_log,
              "scaling": args.scaling or suite == "full", "baseline": not args.no_baseline,
              "query_check": not args.no_query_check}
    doc = run_suite(args.scenario, suite=suite, jobs=args.jobs, scaling=config["scaling"],
                    baseline=config["baseline"], progress=not args.no_progress, config=config,
                    check_queries=config["query_check"])
    m = doc["machine"]
    print(f"{suite} suite on {m['platform']}, {m.get('cpu_model') or m['processor']}, {m['cpu_count']} cpu(s), "
          f"{args.jobs} job(s), python {m['python']}, ompl {doc['versions'].get('ompl')}; "
          f"{doc['wall_time']:.0f} s wall" + (f"; load average {m['load_average_at_start'][0]:.2f} at the start"
                                              if "load_average_at_start" in m else ""))
    print(format_table(doc["rows"], doc["baseline"], doc["overall"]))
    if doc["scaling"]:
        print()
        print(format_scaling(doc["scaling"]["rows"]))
    for r in doc["failures"]:
        where = (f"{r.get('scenario')} query {r.get('query')} {r.get('planner')} seed {r.get('seed')}"
                 if r.get("kind") == "plan"
                 else f"scaling {r.get('axis')}={r.get('value')} {r.get('planner')} seed {r.get('seed')}")
        print(f"FAILED {where}: {r['error']}", file=sys.stderr)
    if args.out:
        write_json(args.out, doc)
        print(f"wrote {args.out}")
    if args.ompl_log is not None:
        logs = write_ompl_logs(doc, args.ompl_log)
        print(f"wrote {len(logs)} OMPL benchmark log(s) into {args.ompl_log} "
              f"(ompl_benchmark_statistics {args.ompl_log}/*.log -d bench.db)")
    return 1 if doc["failures"] else 0


def _cmd_bench(args: argparse.Namespace) -> int:
    return run_from_args(args)


def register(sub) -> None:
    """Add the ``bench`` command to the CLI's subparsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        From ``parser.add_subparsers`` in :func:`planner.cli.main._build_parser`.
    """
    p = sub.add_parser("bench", help="benchmark planning speed and reliability (tables, JSON)")
    add_arguments(p)
    p.set_defaults(func=_cmd_bench)


class _OneLineParser(argparse.ArgumentParser):
    """argparse whose usage errors are one line on stderr and exit 2, as trailer-planner's are
    (argparse's own prints the whole usage block first)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: {message}\n")


def main(argv: Sequence[str] | None = None, prog: str = "python -m planner.bench") -> int:
    """The suite's own entry point: bad input prints one line on stderr and exits with 2."""
    # a prefix such as --sc must not quietly mean --scenario, as in trailer-planner
    parser = _OneLineParser(prog=prog, description="Benchmark planning speed and reliability.", allow_abbrev=False)
    add_arguments(parser)
    argv = list(sys.argv[1:] if argv is None else argv)
    unknown = unknown_option(parser, argv)
    if unknown:  # in trailer-planner bench's words: the option, and the nearest one
        parser.exit(2, unknown + "\n")
    args = parser.parse_args(argv)
    return exit_status(parser.prog, lambda: run_from_args(args))
