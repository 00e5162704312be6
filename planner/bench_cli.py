"""``trailer-planner bench``: the command-line face of the benchmark suite.

The suite itself lives in ``benchmarks/`` of the source tree, which is not
part of the installed package (``planner`` never imports it at import time).
This module only declares the command; ``benchmarks.runner`` is imported when
the command runs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import InputError

__all__ = ["register", "add_arguments"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the bench options on ``parser`` (also used by ``python -m benchmarks``).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The parser (or sub-parser) to add the options to.
    """
    suite = parser.add_mutually_exclusive_group()
    suite.add_argument("--quick", action="store_true",
                       help="the quick suite (default): a few seeds and planners, about a minute on 2 cores")
    suite.add_argument("--full", action="store_true",
                       help="the full suite: more seeds, every planner, and the scaling runs")
    parser.add_argument("--jobs", type=int, default=2, metavar="N", help="worker processes (default 2)")
    parser.add_argument("--out", metavar="FILE.json", help="write every figure, the versions and the machine as JSON")
    parser.add_argument("--scenario", nargs="+", action="extend", metavar="FILE",
                        help="scenario YAML files to run instead of benchmarks/scenarios/*.yaml")
    parser.add_argument("--scaling", action="store_true",
                        help="also run the map-size and trailer-count scaling cases (always on with --full)")
    parser.add_argument("--no-baseline", action="store_true", help="skip the tractor-only baseline")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def _import_runner():
    try:
        from benchmarks import runner
    except ModuleNotFoundError as exc:
        if not (exc.name or "").startswith("benchmarks"):
            raise
        # an editable install from a checkout has the suite next to the package
        tree = Path(__file__).resolve().parent.parent
        if not (tree / "benchmarks" / "runner.py").is_file():
            raise InputError("bench", None, "needs the benchmarks/ folder of the trailer-planner source tree: "
                             "run it from a checkout (python -m benchmarks, or pip install -e .)") from None
        sys.path.insert(0, str(tree))
        from benchmarks import runner
    return runner


def _cmd_bench(args: argparse.Namespace) -> int:
    return _import_runner().run_from_args(args)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``bench`` command to the CLI's subparsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        From ``parser.add_subparsers`` in :func:`planner.cli._build_parser`.
    """
    p = sub.add_parser("bench", help="benchmark planning speed and reliability (tables, JSON)")
    add_arguments(p)
    p.set_defaults(func=_cmd_bench)
