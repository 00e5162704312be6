"""The benchmark's runs as OMPL benchmark logs, for ``ompl_benchmark_statistics`` and Planner Arena.

OMPL's ``Benchmark`` class writes one plain-text log per experiment; the
``ompl_benchmark_statistics`` script (installed with the ``ompl`` wheel) turns
logs into the SQLite database that Planner Arena plots. This module writes the
same format from the suite's JSON document, one experiment per scenario and
query, so a trailer plan can be compared with OMPL's own planners in the tools
OMPL users already have::

    trailer-planner bench --ompl-log logs/
    ompl_benchmark_statistics logs/*.log -d bench.db    # then open bench.db in Planner Arena

Each experiment has one "planner" per stage-1 planner the scenario ran (the
whole pipeline, repairs and stage 2 included, named ``trailer_planner_<planner>``)
and, when the suite ran it, one for the tractor-only baseline
(``tractor_only_<planner>``: what a chain-unaware planner hands over, judged by
whether the whole chain passes verification). A seed is a run. Besides OMPL's
usual ``time``, ``solved``, ``status``, ``solution length`` and
``solution clearance``, every run carries the trailer figures as extra run
properties: the time to the first tractor solution and to the first verified
path, the peak joint angle as a ratio to its limit, the largest off-tracking,
cusps, repair attempts, the stage that delivered and the chain search's
expansions. Times are in s, lengths in m; a figure that does not exist for a
run (no verified path) is left empty, which the script stores as NULL.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from planner.core.files import write_atomic

__all__ = ["PROPERTIES", "BASELINE_PROPERTIES", "experiment_logs", "write_ompl_logs"]

# (name as OMPL spells run properties, SQL type, key of the run record). The script turns the name's spaces
# into underscores for the database column; ENUM values are indices into the enum declared in the header.
PROPERTIES: tuple[tuple[str, str, str], ...] = (
    ("time", "REAL", "total_time"),
    ("solved", "BOOLEAN", "ok"),
    ("status", "ENUM", "status"),
    ("solution length", "REAL", "length"),
    ("solution clearance", "REAL", "min_clearance"),
    ("time to first solution", "REAL", "time_to_first_solution"),
    ("time to first verified", "REAL", "time_to_first_verified"),
    ("peak joint ratio", "REAL", "peak_theta_ratio"),
    ("max off tracking", "REAL", "max_off_tracking"),
    ("cusps", "INTEGER", "cusps"),
    ("attempts", "INTEGER", "attempts"),
    ("stage", "ENUM", "stage"),
    ("expansions", "INTEGER", "expansions"),
    ("seed", "INTEGER", "seed"),
)

# The baseline's record (planner.bench.tasks._baseline) under the same names where they mean the same.
BASELINE_PROPERTIES: tuple[tuple[str, str, str], ...] = (
    ("time", "REAL", "planning_time"),
    ("solved", "BOOLEAN", "chain_passed"),
    ("tractor path found", "BOOLEAN", "found"),
    ("solution length", "REAL", "length"),
    ("time to first solution", "REAL", "time_to_first_solution"),
    ("verify time", "REAL", "verify_time"),
    ("seed", "INTEGER", "seed"),
)

# The stages PlanStatistics.stage names (planner.pipeline: "tractor" for stage 1's sampled path, "chain" for the
# chain search's); a run whose stage is not among them would be logged empty (NULL), so _stages adds it.
_STAGES = ("tractor", "chain")
_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]+")


def _statuses(runs: Sequence[dict]) -> list[str]:
    """The ``status`` enum: every plan status the pipeline knows, then any other a run reports."""
    from planner.pipeline import PlanStatus

    names = [s.value for s in PlanStatus]
    for r in runs:
        s = r.get("status") or "error"
        if s not in names:
            names.append(s)
    if "error" not in names:
        names.append("error")  # a run whose worker raised has no status of its own
    return names


def _stages(runs: Sequence[dict]) -> list[str]:
    """The ``stage`` enum: the pipeline's stages, then any other stage a run reports."""
    names = list(_STAGES)
    for r in runs:
        s = r.get("stage")
        if s is not None and s not in names:
            names.append(str(s))
    return names


def _value(kind: str, value: Any, enum: Sequence[str] | None = None) -> str:
    """One run value as the log writes it; empty for a figure the run does not have."""
    if value is None:
        return ""
    if kind == "BOOLEAN":
        return "1" if value else "0"
    if kind == "ENUM":
        assert enum is not None
        return str(enum.index(value)) if value in enum else ""
    if kind == "INTEGER":
        return str(int(value))
    return repr(float(value))


def _plan_figures(run: dict) -> dict:
    figures = dict(run)
    clearances = run.get("min_clearance_per_unit")
    figures["min_clearance"] = min(clearances) if clearances else None
    figures["status"] = run.get("status") or "error"
    return figures


def _planner_block(name: str, properties: Sequence[tuple[str, str, str]], records: Sequence[dict],
                   enums: dict[str, Sequence[str]], common: dict[str, Any]) -> list[str]:
    lines = [name, f"{len(common)} common properties"]
    lines += [f"{key} = {value}" for key, value in sorted(common.items())]
    lines.append(f"{len(properties)} properties for each run")
    lines += [f"{prop} {kind}" for prop, kind, _ in properties]
    lines.append(f"{len(records)} runs")
    for rec in records:
        lines.append("".join(_value(kind, rec.get(key), enums.get(prop)) + "; " for prop, kind, key in properties))
    lines.append(".")
    return lines


def experiment_logs(doc: dict) -> dict[str, str]:
    """The suite document's plan runs as OMPL benchmark logs, one per (scenario, query).

    Parameters
    ----------
    doc : dict
        The document :func:`planner.bench.suite.run_suite` returns (or its JSON read back).

    Returns
    -------
    dict
        File name (``<scenario>-q<query>.log``) to the log's text, in the order the queries come.
    """
    runs = [r for r in doc.get("runs", []) if r.get("kind", "plan") == "plan"]
    enums: dict[str, Sequence[str]] = {"status": _statuses(runs), "stage": _stages(runs)}
    scenarios = {sc["name"]: sc for sc in doc.get("scenarios", [])}
    groups: dict[tuple[str, int], list[dict]] = {}
    for r in runs:
        groups.setdefault((r["scenario"], int(r["query"])), []).append(r)
    versions = doc.get("versions", {})
    machine = doc.get("machine", {})
    logs: dict[str, str] = {}
    for (name, query), members in groups.items():
        sc = scenarios.get(name, {})
        spec = next((q for q in sc.get("queries", []) if q.get("index") == query), None)
        setup = {"scenario": name, "query": query, "map": sc.get("map"), "vehicle": sc.get("vehicle"),
                 "query_spec": spec, "request": sc.get("request"), "suite": doc.get("suite"),
                 "versions": versions, "config": doc.get("config")}
        planners = sorted({r["planner"] for r in members})
        seeds = sorted({int(r["seed"]) for r in members})
        time_limit = max(float(r["time_limit"]) for r in members)
        total = sum(float(r.get("total_time") or 0.0) + float((r.get("baseline") or {}).get("planning_time") or 0.0)
                    for r in members)
        lines = [
            f"trailer-planner version {versions.get('trailer-planner') or '0.0.0'}",
            f"Experiment {_UNSAFE.sub('_', name)}-q{query}",
            "3 experiment properties",
            # columns of the experiments table: names that are no SQL keyword
            f"scenario_map VARCHAR(1024) = {sc.get('map')}",
            f"scenario_vehicle VARCHAR(1024) = {sc.get('vehicle')}",
            f"query_index INTEGER = {query}",
            "Running on " + (machine.get("platform") or "unknown").replace(" ", "_"),
            f"Starting at {doc.get('created', '')}",
            "<<<|", json.dumps(setup, sort_keys=True, default=str), "|>>>",
            "<<<|", f"{machine.get('cpu_model') or machine.get('processor') or ''}, "
                    f"{machine.get('cpu_count')} cpu(s)", "|>>>",
            f"{seeds[0]} is the random seed",
            f"{time_limit!r} seconds per run",
            "0 MB per run",
            f"{len(seeds)} runs per planner",
            f"{total!r} seconds spent to collect the data",
            f"{len(enums)} enum types",
        ]
        lines += ["|".join([key, *values]) for key, values in enums.items()]
        blocks = []
        for planner in planners:
            mine = sorted((r for r in members if r["planner"] == planner), key=lambda r: int(r["seed"]))
            common = {"planner": planner, "time_limit": time_limit}
            blocks.append(_planner_block(f"trailer_planner_{planner}", PROPERTIES, [_plan_figures(r) for r in mine],
                                         enums, common))
            baselines = [dict(r["baseline"], seed=r["seed"]) for r in mine if r.get("baseline")]
            if baselines:
                blocks.append(_planner_block(f"tractor_only_{planner}", BASELINE_PROPERTIES, baselines, enums,
                                             common))
        lines.append(f"{len(blocks)} planners")
        for block in blocks:
            lines += block
        logs[_UNSAFE.sub("_", f"{name}-q{query}") + ".log"] = "\n".join(lines) + "\n"
    return logs


def write_ompl_logs(doc: dict, directory: str | Path) -> list[Path]:
    """Write :func:`experiment_logs` into ``directory`` (created if missing), each file atomically.

    Returns
    -------
    list of Path
        The files written.
    """
    folder = Path(directory)
    folder.mkdir(parents=True, exist_ok=True)
    return [write_atomic(folder / name, text) for name, text in experiment_logs(doc).items()]
