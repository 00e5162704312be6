"""The chain search as a whole: :class:`ChainSearch`, which can stop and go on, and the passes it
interleaves (the coarse and the fine primitive length; docking the trailer first, then a shunt).

The algorithm is in the package's docstring (:mod:`planner.search`); one pass is
:class:`planner.search.expand.Pass`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from planner.model.grid import OccupancyGrid
from planner.model.path import Pose, TractorPath
from planner.model.vehicle import Vehicle

from .dock import shunt
from .expand import _fine_primitive_length, _search_once
from .heuristics import (
    GoalPrune,
    PoseLattice,
    ReachabilitySearch,
    SearchCache,
    _goal_distance,
    _heading_pays,
    cached,
    goal_heading_distance,
    pose_lattice,
    search_slack,
)
from .options import GoalSpec, SearchOptions, SearchResult, SearchStatus, Steps, _Query, _total
from .rollout import ChainModel, chain_model, unit_poses

__all__ = [
    "ChainSearch",
    "prune_lattice",
    "search_chain",
]


# -------------------------------------------------------------------- search


def search_chain(grid: OccupancyGrid, vehicle: Vehicle, start: Pose, start_joints, goal: GoalSpec, *,
                 gamma: float, allow_reverse: bool, step: float, options: SearchOptions = SearchOptions(),
                 remaining: Callable[[], float] | None = None, **context) -> SearchResult:
    """Search a tractor path in the chain's state, in one go (:mod:`planner.search`).

    ``ChainSearch(...).run(options.max_expansions, remaining)``: the
    parameters are those of :class:`ChainSearch`, and ``remaining`` those of
    :meth:`ChainSearch.run`.
    """
    return ChainSearch(grid, vehicle, start, start_joints, goal, gamma=gamma, allow_reverse=allow_reverse,
                       step=step, options=options, **context).run(options.max_expansions, remaining)


class ChainSearch:
    """A search in the chain's state that can stop and go on where it stopped (:mod:`planner.search`).

    Deterministic: the expansions it makes do not depend on how its work is
    cut into :meth:`run` calls, so a run bound by a count (a probe) and a
    later run with more give the same path as one long run.

    With ``options.primitive_length`` None, a long vehicle is searched at
    two primitive lengths at once: primitives of a quarter of its length
    (``SearchOptions.coarse_fraction``), since a chain that docks in a few
    vehicle lengths of travel needs several times the levels of short
    primitives that it needs of long ones, and the default length, since
    which length fits a narrow place is a matter of discretisation (a
    coarse pass can miss a gap the fine one threads). The two passes run
    interleaved, batch by batch, the coarse one given ``coarse_share`` of
    the work while both run: simulated metres of primitives and shots, plus
    an overhead per primitive and shot for the rest of an expansion, chosen
    so that the passes share the time roughly as they share the work. Work
    is a count, not the clock, so the interleaving is the same on any
    machine. The queries the fine pass alone solves get their share from
    the start, rather than what a coarse pass run first would leave of the
    budget. The first path found is the answer; the coarse pass exhausting
    leaves the fine one alone, and the fine one exhausting ends the search:
    ``EXHAUSTED`` always speaks of the fine resolution. The coarse pass
    expands ``coarse_curvatures`` curvatures (more than the fine pass: its
    heading steps are larger, and too few miss U-turns round rack ends).
    The counters add both passes.

    Parameters
    ----------
    grid : OccupancyGrid
    vehicle : Vehicle
    start : Pose
        Tractor axle pose at the start.
    start_joints : sequence of float
        theta_1..theta_n at the start (rad).
    goal : GoalSpec
    gamma : float
        The curvature bound (1/m): primitives keep |kappa| <= gamma. Not
        gamma_0m itself: :func:`planner.pipeline.plan` passes the inverse of the
        planning radius, gamma_0m / ``radius_margin``.
    allow_reverse : bool
    step : float
        Node spacing (m) of the rollouts; use verification's step, so the
        search simulates the chain exactly as verification will.
    options : SearchOptions
        (``max_expansions`` is for :func:`search_chain`; :meth:`run` takes its own.)
    world : ObstacleWorld, optional
        Exact distances where the distance-field bound is undecided (built
        for ``grid`` when not given).
    shot_radius : float, optional
        Turning radius of analytic shots (m); default 1 / gamma.
    obstacle_clearance : float or sequence of float
        The obstacle clearance verification will require of every unit, or
        of each unit (m). The search checks every ~cell with a margin that
        covers the motion in between; a primitive that only this margin
        rejects is checked again at every node against exactly this clearance.
    unit_clearance : float
        Clearance between units verification will require (m).
    clock : callable, optional
        For ``elapsed``; default :func:`time.perf_counter`.
    model : ChainModel, optional
        Reuse the rollout's precomputed arrays.
    distance_to_goal : callable, optional
        The goal unit's 2-D distance lookup, if already computed
        (:func:`goal_reachability` with the same cell size).
    heading_to_goal : callable, optional
        For a tractor goal, :func:`heading_distance` with this query's
        radius (1 / ``gamma``), cells, heading bins, reversing and reverse
        cost, if already computed.
    lattice : PoseLattice, optional
        For a tractor goal, the :func:`prune_lattice` of this query's map,
        vehicle, reversing, step, radius and options, if already built
        (it depends on no pose); else it is built when the prune starts
        (``options.prune_after``).
    cache : SearchCache, optional
        Where the goal's tables (2-D distance, heading lattice, prune) and
        the map's prune lattice are kept for later searches on the same map
        (a matrix); a search with it makes the same expansions as one without.
    """

    def __init__(self, grid: OccupancyGrid, vehicle: Vehicle, start: Pose, start_joints, goal: GoalSpec, *,
                 gamma: float, allow_reverse: bool, step: float, options: SearchOptions = SearchOptions(),
                 world=None, shot_radius: float | None = None, obstacle_clearance: float | Sequence[float] = 0.0,
                 unit_clearance: float = 0.0, clock: Callable[[], float] | None = None,
                 model: ChainModel | None = None, distance_to_goal: Callable[[np.ndarray], np.ndarray] | None = None,
                 heading_to_goal: Callable[[np.ndarray], np.ndarray] | None = None,
                 lattice: PoseLattice | None = None, cache: SearchCache | None = None,
                 sharpness: float | None = None, continuous_at_cusps: bool = False):
        import time

        if world is None:  # undecided bounds would fail: a "no" must not come from the cheap bound alone
            from planner.check.collision import ObstacleWorld

            world = ObstacleWorld.of(grid)
        n = vehicle.n_trailers
        self._query = _Query(
            grid, vehicle, start,
            np.zeros(n) if start_joints is None else np.asarray(start_joints, float).reshape(n), goal,
            gamma=gamma, allow_reverse=allow_reverse, step=step, world=world, shot_radius=shot_radius,
            obstacle_clearance=np.broadcast_to(np.asarray(obstacle_clearance, float), (vehicle.n_units,)),
            unit_clearance=unit_clearance, model=model or chain_model(vehicle, grid.resolution),
            distance_to_goal=distance_to_goal or cached(
                cache, ("goal distance", grid, vehicle, goal.unit, goal.pose, options.xy_resolution),
                lambda: _goal_distance(grid, vehicle, goal.unit, goal.pose, options.xy_resolution)),
            heading_to_goal=None if not _heading_pays(goal.unit, gamma, options) else (
                heading_to_goal or cached(
                    cache, ("heading", grid, vehicle, goal, gamma, allow_reverse, options),
                    lambda: goal_heading_distance(grid, vehicle, goal, gamma=gamma, allow_reverse=allow_reverse,
                                                  options=options))),
            tallies=[], prune=GoalPrune() if goal.unit == 0 and options.prune_after is not None else None,
            sharpness=sharpness, continuous_at_cusps=continuous_at_cusps)
        self._clock = clock or time.perf_counter
        self._resolution = options.resolution_text()
        q = self._query
        self._steps = _pruned(q, options, _all_steps(q, options), lambda: lattice or cached(
            cache, ("lattice", grid, vehicle, q.gamma, q.allow_reverse, q.step, options.prune_cell,
                    options.prune_bins, q.shot_radius),
            lambda: prune_lattice(grid, vehicle, gamma=q.gamma, allow_reverse=q.allow_reverse, step=q.step,
                                  options=options, shot_radius=q.shot_radius)),
            lambda built: cached(cache, ("reach", built, goal.pose, goal.position_tolerance, goal.heading_tolerance),
                                 lambda: ReachabilitySearch(built, goal.pose, goal.position_tolerance,
                                                            goal.heading_tolerance)))
        self._final: SearchResult | None = None

    @property
    def finished(self) -> bool:
        """Whether the search has its answer (found, exhausted or unreachable): :meth:`run` only repeats it."""
        return self._final is not None

    def run(self, max_expansions: int | None = None, remaining: Callable[[], float] | None = None) -> SearchResult:
        """Go on until the search ends, has made ``max_expansions`` in all runs, or ``remaining()`` <= 0 (s).

        The limits are checked once per batch. Returns the search's answer
        once it has one (every later call returns it again), else a result
        with status ``EXPANSION_LIMIT`` or ``TIME`` and no path. Counters
        count every run so far; ``elapsed`` is this call's time (s).
        """
        if self._final is not None:
            return replace(self._final, elapsed=0.0)
        t0 = self._clock()
        while True:
            total = _total(self._query.tallies)
            if max_expansions is not None and total.expansions >= max_expansions:
                return self._result(SearchStatus.EXPANSION_LIMIT, None, f"no path within {max_expansions} "
                                    f"expansions at {self._resolution}", t0)
            if remaining is not None and remaining() <= 0:
                return self._result(SearchStatus.TIME, None, f"the budget ran out after {total.expansions} "
                                    f"expansions at {self._resolution}", t0)
            try:
                next(self._steps)
            except StopIteration as stop:
                answer: SearchResult = stop.value
                self._final = self._result(answer.status, answer.path, answer.reason, t0)
                return self._final

    def _result(self, status: SearchStatus, path: TractorPath | None, reason: str, t0: float) -> SearchResult:
        total = _total(self._query.tallies)
        return SearchResult(status, path, reason, total.expansions, total.rollouts, total.analytic_shots,
                            total.exact_checks, self._clock() - t0, self._resolution, total.closest,
                            total.closest_distance)


def prune_lattice(grid: OccupancyGrid, vehicle: Vehicle, *, gamma: float, allow_reverse: bool, step: float,
                  options: SearchOptions = SearchOptions(), shot_radius: float | None = None) -> PoseLattice:
    """The tractor's :func:`pose_lattice` as :class:`ChainSearch` builds it for its prune (no pose in it).

    For a caller that searches many tractor goals on one map with one
    vehicle and the same parameters (a matrix), and passes it as ``lattice``.
    The tractor's curvature is at most ``gamma`` in primitives and steered
    reverse, ``1 / shot_radius`` in shots (1/m); the slack covers a step
    between checked poses at the larger.
    """
    curvature = max(gamma, 1.0 / shot_radius if shot_radius else gamma)
    body = vehicle.bodies[0]
    return pose_lattice(grid, body, radius=None if allow_reverse else 1.0 / curvature,
                        slack=search_slack(step, body, curvature), cell=min(options.prune_cell, 0.1 / curvature),
                        bins=options.prune_bins)


def _pruned(q: _Query, o: SearchOptions, steps: Steps, lattice: Callable[[], PoseLattice],
            reach: Callable[[PoseLattice], ReachabilitySearch]) -> Steps:
    """``steps``, with the prune of a tractor goal: tried early within a budget, else started later.

    Once the search has made ``o.prune_probe_after`` expansions the
    lattice's search back from the goal runs within ``o.prune_probe`` of
    work: a goal little of the map can reach (a dead end) is settled then,
    at little cost. Else the search back goes on where it stopped once the
    search has made ``o.prune_after`` expansions. From then on every pass's
    heuristic rules out the poses the lattice proves cut off from the goal
    (:class:`GoalPrune`); when the start is one of them, no path exists and
    the search ends at once (``UNREACHABLE``).
    """
    prune = q.prune
    back: ReachabilitySearch | None = None
    probed = o.prune_probe is None
    while True:
        if prune is not None and prune.reach is None:
            expansions = _total(q.tallies).expansions
            late = expansions >= (o.prune_after or 0)
            if late or (not probed and expansions >= o.prune_probe_after):
                probed = True
                back = back or reach(lattice())
                prune.reach = back.advance(None if late else o.prune_probe)
            if prune.reach is not None:
                built = prune.reach.lattice
                root = np.array([[q.start.x, q.start.y, q.start.yaw]])
                if not prune.reach(root)[0]:
                    t = _total(q.tallies)
                    how = "forwards only, " if not q.allow_reverse else ""
                    return SearchResult(
                        SearchStatus.UNREACHABLE, None,
                        f"no path: the tractor's body cannot get from its start to its goal pose ({how}its pose "
                        f"lattice of {built.size:g} m cells and {built.shape[2]} heading bins cuts them apart, after "
                        f"{t.expansions} expansions)", t.expansions, t.rollouts, t.analytic_shots, t.exact_checks,
                        0.0, o.resolution_text(), t.closest, t.closest_distance)
        try:
            next(steps)
        except StopIteration as stop:
            return stop.value
        yield


def _part(q: _Query) -> _Query:
    """A copy of the query whose passes tally apart (for :func:`_interleave`), within the query's own tree."""
    sub = replace(q, tallies=[])
    q.tallies.append(sub.tallies)
    return sub


def _interleave(helpers: list[tuple[float, _Query, Steps, str]], authority: tuple[float, _Query, Steps]) -> Steps:
    """Run searches batch by batch, each next step going to the one with the least work per weight.

    ``helpers`` (weight, query, steps, name) may find a path; one that ends
    without is dropped and its name and reason noted. The ``authority``'s
    answer is the answer unless a helper finds a path first. Deterministic:
    work is a count (simulated metres), and ties go to the earlier search.
    """
    runs = [(w, sq, st, name) for w, sq, st, name in helpers] + [(authority[0], authority[1], authority[2], "")]
    live = list(range(len(runs)))
    notes: list[str] = []
    while True:
        i = min(live, key=lambda j: (_total(runs[j][1].tallies).work / runs[j][0], j))
        try:
            next(runs[i][2])
        except StopIteration as stop:
            answer: SearchResult = stop.value
            if answer.status is SearchStatus.FOUND or i == len(runs) - 1:
                note = "".join(f"; alongside, {n}" for n in notes)
                return replace(answer, reason=answer.reason + note)
            notes.append(f"{runs[i][3]} exhausted after {answer.expansions} expansions"
                         if answer.status is SearchStatus.EXHAUSTED else f"{runs[i][3]}: {answer.reason}")
            live.remove(i)
            continue
        yield


def _all_steps(query: _Query, options: SearchOptions) -> Steps:
    """The whole search: for a tractor goal in front of a bay, docking first alongside the direct search."""
    n = query.vehicle.n_trailers
    # the shunt's forward leg is a Dubins curve (dock.shunt): not with a steering rate
    if query.goal.unit == 0 and n >= 1 and query.allow_reverse and options.steer_reverse and options.shunts \
            and query.sharpness is None \
            and _trailer_backs_onto_something(query.grid, query.vehicle, query.goal.pose):
        docking, direct = _part(query), _part(query)
        return (yield from _interleave(
            [(options.shunt_share, docking, _dock_then_shunt(docking, options), "docking the trailer first")],
            (1.0 - options.shunt_share, direct, _two_passes(direct, options))))
    return (yield from _two_passes(query, options))


def _two_passes(query: _Query, options: SearchOptions) -> Steps:
    """The coarse pass when the vehicle is long enough, alongside the fine one (see :class:`ChainSearch`)."""
    fine = _fine_primitive_length(options, query.gamma)
    coarse = options.coarse_fraction * query.vehicle.total_length
    if options.primitive_length is not None or coarse < 1.25 * fine:
        return (yield from _search_once(query, options))
    rough, exact = _part(query), _part(query)
    return (yield from _interleave(
        [(options.coarse_share, rough,
          _search_once(rough, replace(options, primitive_length=coarse, curvatures=options.coarse_curvatures)),
          f"{coarse:.2f} m primitives")],
        (1.0 - options.coarse_share, exact, _search_once(exact, options))))


def _trailer_backs_onto_something(grid: OccupancyGrid, vehicle: Vehicle, tractor: Pose) -> bool:
    """Whether the last trailer's rear, the chain straight behind ``tractor``, is within its width of an obstacle.

    That is a tractor goal in front of a bay or a dock, where the trailer must reverse in.
    """
    axle = unit_poses(vehicle, tractor.as_array(), np.zeros(vehicle.n_trailers))[-1]
    body = vehicle.bodies[-1]
    back = body.center_offset - body.half_length
    rear = axle[:2] + back * np.array([math.cos(axle[2]), math.sin(axle[2])])
    return bool(grid.distance_at(rear[None])[0] < 2.0 * body.half_width)


def _dock_then_shunt(q: _Query, o: SearchOptions) -> Steps:
    """A tractor goal in front of a bay: dock the trailer, pull forward onto the bay's axis, reverse straight back.

    A reversing dock ends with the chain bent (the trailer is steered by the
    joint), so a tractor goal, which wants the tractor square to the bay,
    is first searched as the trailer's goal with the chain straight,
    alongside the direct search (``shunt_share`` of the work); from the
    docked chain :func:`planner.search.dock.shunt` brings the tractor to its
    goal. Returns FOUND with the whole path, or why not.
    """
    vehicle, goal = q.vehicle, q.goal
    trailer = unit_poses(vehicle, goal.pose.as_array(), np.zeros(1))[1]
    dock = Pose(float(trailer[0]), float(trailer[1]), float(trailer[2]))
    sub_q = replace(q, goal=GoalSpec(1, dock, goal.position_tolerance, goal.heading_tolerance),
                    distance_to_goal=_goal_distance(q.grid, vehicle, 1, dock, o.xy_resolution), heading_to_goal=None,
                    prune=None)
    sub = yield from _two_passes(sub_q, o)
    if sub.status is not SearchStatus.FOUND or sub.path is None:
        return replace(sub, path=None)
    return shunt(q, o, sub, dock)
