"""``python -m planner.bench``: run the benchmark suite (see :mod:`planner.bench.command`)."""

import sys

from planner.bench.command import main

if __name__ == "__main__":
    sys.exit(main())
