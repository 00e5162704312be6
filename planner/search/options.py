"""What the chain search is asked and what it answers: options, goal, status, result, and the
query and tallies its passes share.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Generator
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from planner.core import validate as val
from planner.errors import ConfigError
from planner.model.grid import OccupancyGrid
from planner.model.path import Pose, TractorPath
from planner.model.vehicle import Vehicle

from .rollout import ChainModel

__all__ = [
    "GoalSpec",
    "SearchOptions",
    "SearchResult",
    "SearchStatus",
]


# What a primitive (or a shot) costs beyond its simulated length, in metres of simulation: the
# per-batch cost of the heap, the bins and the heuristic. Measured on the Nav2 warehouse's queries 3
# and 4 (25 ms a batch of 2.89 m primitives, 8.8 ms of 0.78 m ones), so that the interleaving of two
# passes shares time as it shares this work.
_ROLLOUT_OVERHEAD = 1.0


def _ranged(default, low=None, high=None, *, low_open: bool = False, high_open: bool = False, whole: bool = False,
            optional: bool = False):
    """A field whose range :class:`SearchOptions` checks with :mod:`planner.core.validate` (None too, if the
    default or ``optional``)."""
    return field(default=default, metadata={"range": (low, high, low_open, high_open, whole), "optional": optional})


@dataclass(frozen=True)
class SearchOptions:
    """Resolution and costs of the chain search (m, rad).

    Attributes
    ----------
    xy_resolution, yaw_resolution, joint_resolution : float
        Bins of the closed set: tractor position (m), heading (rad), every joint (rad).
    curvatures : int
        Number of primitive curvatures (odd, >= 3), evenly spaced in [-gamma_0m, gamma_0m].
        With a steering rate they are the curvature levels of the search's
        state, which its clothoid primitives end at (:mod:`planner.search`).
    primitive_length : float or None
        Arc length of a primitive (m); default the larger of 1.1 cell
        diagonals and one heading bin at gamma_0m, rounded up to whole steps.
    reverse_cost, steer_cost, switch_cost : float
        Cost factors (see the module docstring); ``switch_cost`` in m.
        ``steer_cost`` is the non-straight penalty of Nav2 Smac's Hybrid A*:
        a primitive of curvature kappa costs ``1 + steer_cost |kappa| / gamma_0m``
        times its length.
    change_cost : float
        The steering-change penalty (m), as Nav2 Smac's change penalty: a
        primitive (or a set-up curve) whose curvature differs from the one
        its node arrived on costs ``change_cost |kappa - kappa_parent| / gamma_0m``
        more, so a change from full left to full right lock costs twice
        ``change_cost``. A change at a cusp is free (the vehicle stands;
        ``switch_cost`` prices the cusp), as are the first primitive from the
        start and the steered reverse primitives (the trailer-steering law
        sets their curvature, see ``steer_reverse``). It keeps the search from weaving left and right up an aisle
        where a straight costs the same.
    heuristic_weight : float
        >= 1; 1 keeps the search optimal for its resolution.
    batch : int
        Nodes expanded together (one rollout call).
    shot_range : float or None
        Analytic shots are tried within this curve distance of the goal (m);
        default three vehicle lengths + 10 m.
    max_expansions : int or None
        Stop after this many expansions (a deterministic budget, for tests).
    coarse_fraction : float
        With ``primitive_length`` None, a coarse pass alongside the default
        one uses primitives of this fraction of the vehicle's length when
        that is at least 1.25 times the default length (:class:`ChainSearch`);
        0 turns the pass off.
    coarse_share : float
        Share of the work (simulated primitive length, plus an overhead per
        primitive) the coarse pass gets while both passes run, interleaved
        (:class:`ChainSearch`); the fine pass gets the rest, and all of it
        once the coarse pass exhausts.
    coarse_curvatures : int
        Number of primitive curvatures of the coarse pass (odd, >= 3).
    steer_reverse : bool
        For a chain with trailers, reverse primitives steer the last trailer at
        ``curvatures`` evenly spaced trailer curvatures
        (:func:`planner.search.dock.steered_rollout`) instead of holding a tractor curvature.
    curvature_state : bool
        With a steering rate (``PlanRequest.sharpness``), carry the tractor's
        curvature in the search state, with clothoid primitives at the rate
        limit, so that the search's own paths are continuous by construction.
        Off by default: it takes several times the expansions of the arc
        lattice and loses docking queries within their budgets (docs/benchmarks.md);
        the arc search's paths go through the smoothing pass's
        continuous-curvature fit instead, and ``continuous_retry`` takes
        those it cannot make continuous.
    continuous_retry : int
        With a steering rate and ``curvature_state`` off: where the smoothing
        pass cannot make stage 2's verified arc path continuous, the chain
        search runs again with the curvature in its state, for at most this
        many expansions within what is left of the time budget
        (:func:`planner.pipeline.plan`); its path is returned if it passes
        verification, else the arc path. 0 turns the retry off.
    align_via_pregoal : bool
        For a goal reached aligned (``PlanRequest.align``): guide the search
        to the pre-goal, the run-in's length back along the goal's axis,
        rather than to the goal itself (:class:`planner.search.align.ApproachHeuristic`).
        Off by default: it solves aligned queries the plain heuristic does
        not within their budgets, but it changes which path the coarse pass
        finds, and on the README's aligned query the smoothing pass then
        keeps a path with more curvature sign flips (docs/benchmarks.md).
    setups : tuple of (depth, offset)
        Set-up poses for a reversing dock (:func:`setup_poses`), as fractions
        of the vehicle's length; () turns set-up shots off.
    setup_tries : int
        Forward shots to each set-up pose at most (>= 1).
    shunts : tuple of float
        For a tractor goal of a one-trailer chain that may reverse: depths
        (vehicle lengths) of the shunt after docking the trailer first
        (:func:`search_chain`); () searches the tractor's goal directly.
    shunt_share : float
        Share of the work docking the trailer first gets while it runs alongside the direct search.
    prune_after : int or None
        For a tractor goal: once the search has made this many expansions
        (all passes together), it builds the tractor's pose lattice
        (:func:`planner.search.heuristics.tractor_reachability`, of
        ``prune_cell`` m cells and ``prune_bins`` heading bins) and from then
        on expands no pose from which the lattice proves the goal out of
        reach; a start so proved ends the search at once (``UNREACHABLE``).
        The lattice is a necessary condition, so it never prunes a pose the
        goal can be reached from, and a search that ends within the count
        never pays for it. The default leaves the searches that answer (the
        bundled and real-map queries need at most a few thousand expansions)
        without the lattice, whose build costs more than it saves on them
        (docs/benchmarks.md), and prunes the long ones that end without an
        answer. None: never (nor the probe).
    prune_probe, prune_probe_after : int or None, int
        For a tractor goal with ``prune_after`` set: once the search has
        made ``prune_probe_after`` expansions (fewer than ``prune_after``),
        the lattice's search back from the goal is tried within
        ``prune_probe`` work (frontier states expanded, a count); where it
        ends within it, the prune starts then (a dead end facing out is
        ``UNREACHABLE`` at once), else the search back goes on where it
        stopped at ``prune_after``. The searches that answer within
        ``prune_probe_after`` expansions never pay for the probe. None: no probe.
    """

    # bounded as PlanRequest bounded them when they were its flat fields: a length, an angle below pi
    xy_resolution: float = _ranged(0.5, 0.0, val.LIMITS.max_length, low_open=True)
    yaw_resolution: float = _ranged(math.radians(7.5), 0.0, math.pi, low_open=True, high_open=True)
    joint_resolution: float = _ranged(math.radians(15.0), 0.0, math.pi, low_open=True, high_open=True)
    curvatures: int = _ranged(5, 3, whole=True)  # and odd: one straight primitive
    primitive_length: float | None = _ranged(None, 0.0, low_open=True)
    reverse_cost: float = _ranged(1.5, 1.0)
    steer_cost: float = _ranged(0.05, 0.0)
    switch_cost: float = _ranged(2.0, 0.0)
    change_cost: float = _ranged(0.25, 0.0)
    heuristic_weight: float = _ranged(2.0, 1.0)
    batch: int = _ranged(8, 1, whole=True)
    shot_range: float | None = _ranged(None, 0.0, low_open=True)
    max_expansions: int | None = _ranged(None, 1, val.LIMITS.max_iterations, whole=True)
    steer_reverse: bool = True
    curvature_state: bool = False
    continuous_retry: int = _ranged(600, 0, val.LIMITS.max_iterations, whole=True)
    align_via_pregoal: bool = False
    coarse_fraction: float = _ranged(0.25, 0.0)
    coarse_share: float = _ranged(0.9, 0.0, 1.0, low_open=True, high_open=True)
    coarse_curvatures: int = _ranged(7, 3, whole=True)  # and odd
    setups: tuple[tuple[float, float], ...] = ((0.0, 0.45), (0.0, 0.75), (0.0, 1.05),
                                               (0.25, 0.45), (0.25, 0.75), (0.25, 1.05))
    setup_tries: int = _ranged(10, 1, whole=True)
    shunts: tuple[float, ...] = (1.5, 2.0, 1.25, 1.0)
    shunt_share: float = _ranged(0.5, 0.0, 1.0, low_open=True, high_open=True)
    prune_after: int | None = _ranged(3000, 0, whole=True, optional=True)
    prune_cell: float = _ranged(0.25, 0.0, low_open=True)
    prune_bins: int = _ranged(16, 4, whole=True)
    prune_probe: int | None = _ranged(20000, 0, whole=True, optional=True)
    prune_probe_after: int = _ranged(100, 0, whole=True)

    def __post_init__(self):

        for f in fields(self):
            value, rule = getattr(self, f.name), f.metadata.get("range")
            if rule is None or (value is None and (f.default is None or f.metadata.get("optional"))):
                continue
            low, high, low_open, high_open, whole = rule
            if whole:
                val.integer(value, f.name, ConfigError, low=low, high=high)
            else:
                val.real(value, f.name, ConfigError, low=low, high=high, low_open=low_open, high_open=high_open)
        for name in ("curvatures", "coarse_curvatures"):
            if getattr(self, name) % 2 == 0:
                raise ConfigError(name, getattr(self, name), "must be odd (one straight primitive)")
        val.boolean(self.steer_reverse, "steer_reverse", ConfigError)
        val.boolean(self.curvature_state, "curvature_state", ConfigError)
        val.boolean(self.align_via_pregoal, "align_via_pregoal", ConfigError)
        for i, depth in enumerate(self.shunts):
            val.real(depth, f"shunts[{i}]", ConfigError, low=0.0, low_open=True)
        for i, pair in enumerate(self.setups):
            if len(pair) != 2:
                raise ConfigError(f"setups[{i}]", pair, "must be a (depth, offset) pair")
            for name, v in zip(("depth", "offset"), pair):
                val.real(v, f"setups[{i}].{name}", ConfigError, low=0.0)

    def resolution_text(self) -> str:
        return (f"{self.xy_resolution:g} m / {math.degrees(self.yaw_resolution):g}° resolution "
                f"(joints {math.degrees(self.joint_resolution):g}°)")


class SearchStatus(str, enum.Enum):
    FOUND = "found"
    EXHAUSTED = "exhausted"  # the open set emptied: no path at this resolution
    UNREACHABLE = "unreachable"  # the goal unit cannot reach its goal even as a disc
    TIME = "time"  # the budget ran out
    EXPANSION_LIMIT = "expansion_limit"


@dataclass(frozen=True)
class GoalSpec:
    """Where the search must bring which unit (m, rad).

    ``unit`` 0 is the tractor; ``pose`` is that unit's axle reference pose;
    ``align_tolerance`` (rad) or None requires every |theta_i| within it.
    """

    unit: int
    pose: Pose
    position_tolerance: float
    heading_tolerance: float
    align_tolerance: float | None = None


@dataclass(frozen=True)
class SearchResult:
    """Outcome of :func:`search_chain`. Times in s."""

    status: SearchStatus
    path: TractorPath | None
    reason: str
    expansions: int
    rollouts: int
    analytic_shots: int
    exact_checks: int
    elapsed: float
    resolution: str
    closest: tuple[float, float, float] | None = None
    closest_distance: float = math.inf


@dataclass
class _Tally:
    """What one pass has done so far (it adds as it goes); ``work`` its primitives' length and overhead (m)."""

    expansions: int = 0
    rollouts: int = 0
    analytic_shots: int = 0
    exact_checks: int = 0
    work: float = 0.0
    closest: tuple[float, float, float] | None = None
    closest_distance: float = math.inf


def _total(tallies: list) -> _Tally:
    """The sum of a tree of tallies (lists of :class:`_Tally` and of such lists); the closest of all."""
    out = _Tally()
    for t in tallies:
        t = _total(t) if isinstance(t, list) else t
        out.expansions += t.expansions
        out.rollouts += t.rollouts
        out.analytic_shots += t.analytic_shots
        out.exact_checks += t.exact_checks
        out.work += t.work
        if t.closest_distance < out.closest_distance:
            out.closest, out.closest_distance = t.closest, t.closest_distance
    return out


Steps = Generator[None, None, SearchResult]


"""A search cut into batches: it yields before each one (where it may be stopped) and returns its answer."""


@dataclass(frozen=True)
class _Query:
    """What one query gives both passes of :func:`search_chain` (its parameters, resolved)."""

    grid: OccupancyGrid
    vehicle: Vehicle
    start: Pose
    start_joints: np.ndarray  # (n,) rad
    goal: GoalSpec
    gamma: float
    allow_reverse: bool
    step: float
    world: Any
    shot_radius: float | None
    obstacle_clearance: np.ndarray  # (units,) m
    unit_clearance: float
    model: ChainModel
    distance_to_goal: Callable[[np.ndarray], np.ndarray]
    heading_to_goal: Callable[[np.ndarray], np.ndarray] | None  # tractor goals only
    tallies: list  # every pass's _Tally, in a tree of parts (_part)
    prune: Any = None  # tractor goals only: the GoalPrune every pass of the query shares
    # the steering rate: sigma (1/m^2) bounds |dkappa/ds| and makes the curvature part of the state; None: arcs
    sharpness: float | None = None
    continuous_at_cusps: bool = False  # with sharpness: no curvature jump at cusps (nor at the start) either
