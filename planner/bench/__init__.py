"""The benchmark suite: how fast and how reliably :func:`planner.plan` finds a path the whole chain can drive.

One concept per module, in the order a run flows through them:

- :mod:`~planner.bench.scenario`: scenario files (map, vehicle, queries, suites);
- :mod:`~planner.bench.checks`: every query's start and goal chain checked with the verifier;
- :mod:`~planner.bench.tasks`: one plan task per query x planner x seed, and what a worker does with it;
- :mod:`~planner.bench.scaling`: synthetic maps and the size/trailer-count cases;
- :mod:`~planner.bench.pool`: worker processes that lose no result, and the progress bar;
- :mod:`~planner.bench.stats`: success rates, time percentiles, path figures;
- :mod:`~planner.bench.tables`: the printed tables;
- :mod:`~planner.bench.suite`: the whole run and its JSON document;
- :mod:`~planner.bench.command`: ``trailer-planner bench`` / ``python -m planner.bench``.

The scenario files, the real maps and the vehicles they use are package
data (``scenarios/``, ``maps/`` with its provenance README, ``vehicles/``),
so an installed package runs the suite too.
Nothing here is imported by ``import planner``.
"""
