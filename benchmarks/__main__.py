"""``python -m benchmarks``: the benchmark suite, which lives in :mod:`planner.bench` (so it ships with the package)."""

import sys

from planner.bench.command import main

if __name__ == "__main__":
    sys.exit(main(prog="python -m benchmarks"))
