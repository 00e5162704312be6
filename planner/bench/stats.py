"""Aggregation of benchmark runs: success rates, time percentiles, path and chain figures."""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence

from .scenario import Scenario

__all__ = ["overall", "percentile", "summarise", "summarise_scaling", "time_stats"]


def percentile(values: Sequence[float], q: float) -> float | None:
    """Linear-interpolation percentile; ``inf`` entries (not reached) sort last and propagate."""
    xs = sorted(values)
    if not xs:
        return None
    pos = (len(xs) - 1) * q / 100.0
    lo, hi = math.floor(pos), math.ceil(pos)
    if lo == hi or pos == lo:
        return xs[lo]
    if math.isinf(xs[lo]) or math.isinf(xs[hi]):
        return math.inf
    return xs[lo] + (xs[hi] - xs[lo]) * (pos - lo)


def time_stats(values: Sequence[float | None]) -> dict:
    """Median and p95 over all runs, ``None`` (never reached) counting as slower than any time."""
    xs = [math.inf if v is None else float(v) for v in values]
    return {"median": percentile(xs, 50), "p95": percentile(xs, 95), "reached": sum(map(math.isfinite, xs)),
            "runs": len(xs)}


def _mean(xs):
    xs = [x for x in xs if x is not None]
    return sum(xs) / len(xs) if xs else None


def _rate(pairs) -> float | None:
    """Median of count / seconds over the runs that report a count (expansions per second of plan time)."""
    rates = [n / t for n, t in pairs if n is not None and t]
    return percentile(rates, 50)


def _best_lengths(runs: Sequence[dict]) -> dict:
    best: dict = {}
    for r in runs:
        if r.get("ok") and r.get("length") is not None:
            key = (r["scenario"], r["query"])
            best[key] = min(best.get(key, math.inf), r["length"])
    return best


def summarise(runs: Sequence[dict], scenarios: Sequence[Scenario]) -> tuple[list[dict], list[dict]]:
    """Per scenario x planner rows, and the baseline per scenario.

    Returns
    -------
    rows : list of dict
        One per scenario and planner, in scenario-file order.
    baseline : list of dict
        One per scenario (pooled over planners and seeds), each with a
        ``by_planner`` breakdown.
    """
    best = _best_lengths(runs)
    rows, base_rows = [], []
    for sc in scenarios:
        mine = [r for r in runs if r.get("kind") == "plan" and r.get("scenario") == sc.name]
        for planner in sc.planners:
            rs = [r for r in mine if r.get("planner") == planner]
            ran = [r for r in rs if r.get("error") is None]
            ok = [r for r in ran if r.get("ok")]
            ratios = [r["length"] / best[(r["scenario"], r["query"])] for r in ok
                      if best.get((r["scenario"], r["query"]), 0) > 0]
            units = max((len(r["min_clearance_per_unit"]) for r in ok), default=0)
            clear = [min(r["min_clearance_per_unit"][u] for r in ok) for u in range(units)]
            peaks = [r["peak_theta_ratio"] for r in ok if r.get("peak_theta_ratio") is not None]
            offs = [r["max_off_tracking"] for r in ok if r.get("max_off_tracking") is not None]
            rows.append({
                "scenario": sc.name, "planner": planner, "time_limit": sc.time_limit,
                "runs": len(rs), "errors": len(rs) - len(ran), "successes": len(ok),
                "success_rate": len(ok) / len(rs) if rs else None,
                "statuses": dict(Counter(r["status"] for r in ran)),
                "failed_checks": dict(Counter(k for r in ran for k in r.get("violations", []))),
                # error runs are left out of the times: they say nothing about the planner
                "time_to_first_solution": time_stats([r.get("time_to_first_solution") for r in ran]),
                "time_to_first_verified": time_stats([r.get("time_to_first_verified") for r in ran]),
                "total_time_median": percentile([r["total_time"] for r in ran], 50),
                "length_ratio": {"median": percentile(ratios, 50), "max": max(ratios, default=None)},
                "repairs": {"mean": _mean([r.get("repairs") for r in ran if r.get("attempts")]),
                            "max": max((r["repairs"] for r in ran if r.get("attempts")), default=None)},
                "peak_theta_ratio": {"median": percentile(peaks, 50), "max": max(peaks, default=None)},
                "min_clearance_per_unit": clear,
                "min_clearance": min(clear, default=None),
                "max_off_tracking": max(offs, default=None),
                "cusps": {"mean": _mean([r["cusps"] for r in ok]), "max": max((r["cusps"] for r in ok), default=None)},
                # which planning stage delivered each verified path (None: the planner does not say)
                "stages": dict(Counter(r.get("stage") or "unknown" for r in ok)),
                "expansions_per_second": _rate([(r.get("expansions"), r.get("total_time")) for r in ran]),
                "analytic_shots": {"mean": _mean([r.get("analytic_shots") for r in ran])},
            })

        def pool(rs):
            # a run the planner could not be asked for (e.g. no goal_unit yet) may still have its baseline
            bs = [r["baseline"] for r in rs if r.get("baseline")]
            found = [b for b in bs if b["found"]]
            failed = [b for b in found if not b["chain_passed"]]
            kinds = Counter(k for b in failed for k in b["violations"])
            return {"runs": len(bs), "found": len(found), "chain_failed": len(failed),
                    "chain_fail_rate": len(failed) / len(found) if found else None,
                    "violations": dict(kinds), "verify_time_median": percentile(
                        [b["verify_time"] for b in found], 50),
                    "example": next((b["first_violation"] for b in failed), None)}

        entry = {"scenario": sc.name, **pool(mine)}
        entry["by_planner"] = {p: pool([r for r in mine if r.get("planner") == p]) for p in sc.planners}
        base_rows.append(entry)
    return rows, base_rows


def overall(runs: Sequence[dict]) -> dict:
    """The whole suite pooled: verified share and time to the first verified path over every plan run.

    The figure to hold against an earlier run of the same suite (runs that
    errored are left out, as in the rows).
    """
    ran = [r for r in runs if r.get("kind") == "plan" and r.get("error") is None]
    ok = [r for r in ran if r.get("ok")]
    return {"runs": len(ran), "errors": sum(1 for r in runs if r.get("kind") == "plan") - len(ran),
            "successes": len(ok), "success_rate": len(ok) / len(ran) if ran else None,
            "time_to_first_verified": time_stats([r.get("time_to_first_verified") for r in ran])}


def summarise_scaling(runs: Sequence[dict]) -> list[dict]:
    """Medians over seeds per scaling case and planner."""
    out = []
    planners = list(dict.fromkeys(r.get("planner") for r in runs))
    for planner in planners:
        for axis in ("map_side", "trailers"):
            mine = [r for r in runs if r.get("axis") == axis and r.get("planner") == planner]
            for value in sorted({r["value"] for r in mine}):
                rs = [r for r in mine if r["value"] == value]
                ran = [r for r in rs if r.get("error") is None]

                def med(key, ran=ran):
                    return percentile([r[key] for r in ran if r.get(key) is not None], 50)

                out.append({
                    "planner": planner, "axis": axis, "value": value, "side": rs[0].get("side"),
                    "trailers": rs[0].get("trailers"), "runs": len(rs), "errors": len(rs) - len(ran),
                    "successes": sum(1 for r in ran if r.get("ok")),
                    "statuses": dict(Counter(r["status"] for r in ran)),
                    "cells": med("cells"), "map_time": med("map_time"), "field_time": med("field_time"),
                    "plan_time": med("plan_time"), "time_to_first_solution": med("time_to_first_solution"),
                    "world_time": med("world_time"), "verify_time": med("verify_time"),
                    "verify_nodes": med("verify_nodes"), "length": med("length"),
                    "turning_radius": med("turning_radius"), "peak_rss_mib": med("peak_rss_mib"),
                    "rss_growth_mib": med("rss_growth_mib"),
                })
    return out

