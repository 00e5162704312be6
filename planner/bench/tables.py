"""The plain-text tables a benchmark run prints."""

from __future__ import annotations

import math
from collections.abc import Sequence

from .scaling import SCALING_TRAILER_MAP_SIDE

__all__ = ["format_table", "format_scaling"]


def _f(x, digits: int = 2, budget: float | None = None) -> str:
    if x is None:
        return "-"
    if math.isinf(x):
        return f">{budget:g}" if budget is not None else "inf"
    return f"{x:.{digits}f}"


def _pct(rate: float | None) -> str:
    return "-" if rate is None else f"{100 * rate:.0f}%"


def _stages(counts: dict) -> str:
    """``t3 c2``: verified paths per stage (``?`` where the planner does not say which)."""
    short = {"tractor": "t", "chain": "c", "unknown": "?"}
    return " ".join(f"{short.get(k, k)}{n}" for k, n in sorted(counts.items())) or "-"


def format_table(rows: Sequence[dict], baseline: Sequence[dict], total: dict | None = None) -> str:
    """The plain-text tables printed at the end of a run (``total``: :func:`planner.bench.stats.overall`)."""
    w = max([len("scenario")] + [len(r["scenario"]) for r in rows] + [len(b["scenario"]) for b in baseline])
    head = (f"{'scenario':<{w}} {'planner':<15} {'verified':>14} {'t_first med/p95 s':>18} "
            f"{'t_verif med/p95 s':>18} {'stage':<9} {'exp/s':>7} {'len/best':>8} {'repairs':>7} {'|th|/lim':>8} "
            f"{'clear m':>7} {'offtr m':>7} {'cusps':>5} {'exh':>3} {'err':>3}")
    lines = [head, "-" * len(head)]
    for r in rows:
        T = r["time_limit"]
        tf, tv = r["time_to_first_solution"], r["time_to_first_verified"]
        lines.append(
            f"{r['scenario']:<{w}} {r['planner']:<15} {r['successes']:>4}/{r['runs']:<4}{_pct(r['success_rate']):>5}"
            f" {_f(tf['median'], 2, T):>8}/{_f(tf['p95'], 2, T):<9}"
            f" {_f(tv['median'], 2, T):>8}/{_f(tv['p95'], 2, T):<9}"
            f" {_stages(r.get('stages') or {}):<9} {_f(r.get('expansions_per_second'), 0):>7}"
            f" {_f(r['length_ratio']['median'], 3):>8} {_f(r['repairs']['mean'], 1):>7}"
            f" {_f(r['peak_theta_ratio']['max'], 2):>8} {_f(r['min_clearance'], 2):>7}"
            f" {_f(r['max_off_tracking'], 2):>7} {_f(r['cusps']['max'], 0):>5}"
            f" {r['statuses'].get('search_exhausted', 0):>3} {r['errors']:>3}")
    if total is not None:
        tv = total["time_to_first_verified"]
        T = max((r["time_limit"] for r in rows), default=None)
        lines.append("-" * len(head))
        lines.append(f"{'all runs':<{w}} {'':<15} {total['successes']:>4}/{total['runs']:<4}"
                     f"{_pct(total['success_rate']):>5} {'':>18} {_f(tv['median'], 2, T):>8}/{_f(tv['p95'], 2, T):<9}"
                     f" ({total['errors']} run(s) with errors left out)")
    lines.append("verified: runs whose path passed verification, and their share; stage: which planning stage "
                 "delivered them (t tractor, c chain; ? not reported); exp/s: chain-search expansions per second "
                 "of plan time (median);")
    lines.append("times: median/95th percentile over all runs ('>T': that share of runs did not get there within "
                 "the budget T s);")
    lines.append("len/best: median path length over the shortest verified one for the query; repairs: mean attempts "
                 "after the first;")
    lines.append("|th|/lim: worst peak joint angle over its limit; clear: smallest obstacle clearance of any unit; "
                 "offtr: largest off-tracking; cusps: max (verified paths only);")
    lines.append("exh: runs whose chain-state search proved there is no path at its resolution (search_exhausted); "
                 "err: runs that could not be made (see FAILED lines).")
    lines.append("")
    head = (f"{'baseline (tractor only)':<{w}} {'runs':>5} {'path found':>10} {'chain fails':>12}  "
            f"{'failed checks (runs)':<40}")
    lines += [head, "-" * len(head)]
    for b in baseline:
        rate = f"{b['chain_failed']} ({100 * b['chain_fail_rate']:.0f} %)" if b["chain_fail_rate"] is not None else "-"
        kinds = ", ".join(f"{k} {n}" for k, n in sorted(b["violations"].items(), key=lambda kv: -kv[1])) or "-"
        lines.append(f"{b['scenario']:<{w}} {b['runs']:>5} {b['found']:>10} {rate:>12}  {kinds}")
    lines.append("baseline: plan_tractor with the same radius, footprint, clearance, planner, seed and budget, "
                 "no chain check; chain fails: its path fails verify().")
    return "\n".join(lines)


def format_scaling(rows: Sequence[dict]) -> str:
    """The scaling table: one line per case and planner."""
    head = (f"{'planner':<11} {'case':<11} {'cells':>11} {'ok':>5} {'field s':>7} {'plan s':>7} {'t_first s':>9} "
            f"{'world s':>7} {'verify s':>8} {'nodes':>6} {'path m':>6} {'radius m':>8} {'peak RSS MiB':>12} "
            f"{'growth MiB':>10}")
    lines = [head, "-" * len(head)]
    for r in rows:
        case = f"{r['value']:g} m" if r["axis"] == "map_side" else f"{r['value']} carts"
        cells = f"{r['cells']:,.0f}" if r["cells"] is not None else "-"
        lines.append(f"{r['planner']:<11} {case:<11} {cells:>11} {r['successes']:>2}/{r['runs']:<2}"
                     f" {_f(r['field_time']):>7} {_f(r['plan_time']):>7} {_f(r['time_to_first_solution'], 3):>9}"
                     f" {_f(r['world_time']):>7} {_f(r['verify_time'], 3):>8} {_f(r['verify_nodes'], 0):>6}"
                     f" {_f(r['length'], 1):>6} {_f(r['turning_radius'], 2):>8} {_f(r['peak_rss_mib'], 0):>12}"
                     f" {_f(r['rss_growth_mib'], 0):>10}")
    lines.append("medians over seeds. m cases: tugger train with 4 carts on a square map of that side; carts cases: "
                 f"{SCALING_TRAILER_MAP_SIDE:g} m map; 5 cm cells.")
    lines.append("field: distance transform; plan: plan() (its own collision world and verification included); "
                 "world, verify: one")
    lines.append("verification of the result (or last candidate) with a prebuilt fcl world; growth: peak RSS of the "
                 "case minus the worker's before it.")
    return "\n".join(lines)

