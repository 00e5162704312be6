"""The align shot: the chain search's analytic expansion for a goal that must be reached aligned.

With ``PlanRequest.align`` the search's goal test asks every ``|theta_i|`` to
be within the align tolerance (:meth:`planner.search.expand.Pass.at_goal`).
The ordinary analytic shot, a Dubins or Reeds-Shepp curve to the goal, ends
with the chain bent behind the last turn, and primitives on a 15° joint grid
hit a 2° window only by chance, so such a search mostly runs out of budget.
The align shot arrives the way a driver does:

1. a forward Dubins curve from the node to a *pre-goal* on the goal's axis,
   :func:`planner.chain.aligning.align_length` ahead of the tractor's goal
   (how far the chain needs to be steered straight after a typical turn);
   a node already on the approach (ahead of the pre-goal, near the axis,
   heading along it) skips the curve;
2. then :func:`planner.chain.aligning.align_run`: the forward law steers the
   last trailer onto the axis until the tractor is level with its goal; where
   the law ends less aligned than a straight run-in of the same length would,
   the straight run-in is tried.

The shot is accepted as every shot is (:meth:`Pass.accept`): simulated,
tested against the goal (aligned), and driven clear.

The shot can only fire from where an aligned arrival still fits: a chain
needs about ``align_length`` of road along the goal's axis (13.5 m for the
4-cart tugger train at 2 deg). A search guided to the goal pose itself heads
for the nearest way in, often a turn that ends a few metres short of the
goal, and spends its budget there. :class:`ApproachHeuristic` (which
:meth:`Pass.__init__` puts in place of the pass's heuristic for an aligned
goal) guides it to the pre-goal instead: off the approach, the heuristic is
the larger of the pass's own and the same estimates to the pre-goal plus
the run-in left from there.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from planner.chain.aligning import AlignSteering, align_length, align_run
from planner.chain.kinematics import simulate
from planner.model.path import Pose, Segment, TractorPath

from .dock import _wrap
from .heuristics import (
    CurveDistance,
    GoalHeuristic,
    HeadingLattice,
    ObstacleDistance,
    _goal_distance,
    goal_heading_distance,
)
from .options import GoalSpec, SearchOptions
from .rollout import _drives_clear

if TYPE_CHECKING:
    from .options import SearchResult, _Query


class AlignHost(Protocol):
    """What the align shot uses of the search pass that tries it (:class:`planner.search.expand.Pass`).

    Named here rather than imported, so that this module does not import the
    pass that calls it.
    """

    q: _Query
    n: int
    batches: int
    shot_range: Any
    shot_target: Any
    setup_metric: Any
    store: Any
    tally: Any

    def charge(self, segs, metric=None) -> None: ...

    def accept(self, st: np.ndarray, segs) -> bool: ...

    def found(self, how: str, path: TractorPath) -> SearchResult | None: ...

__all__ = ["ApproachHeuristic", "align_shot", "approach_heuristic", "approach_segments"]

_LAW_STEP = 0.25  # m: the law's constant-curvature steps (the shot is simulated at the search's own step)
_ON_APPROACH_LATERAL = 1.0  # m: a node this close to the axis, ahead of the pre-goal, is steered from where it is
_ON_APPROACH_HEADING = math.radians(30.0)
# the law is run from the node itself, off the axis, within this cone behind the goal: at least _LAW_ROOM pre-goal
# distances ahead, its lateral offset at most _LAW_CONE of the distance ahead, heading within _LAW_HEADING
_LAW_ROOM = 0.5
_LAW_CONE = 0.35
_LAW_HEADING = math.radians(45.0)


def approach_segments(vehicle, state: np.ndarray, goal: Pose, *, gamma: float, tolerance: float,
                      position: float, heading: float, step: float, metric=None,
                      distance: float | None = None, clear=None) -> tuple[Segment, ...] | None:
    """Tractor segments from chain ``state`` (``x, y, phi_0, theta...``) to ``goal`` arriving aligned, or None.

    A Dubins curve (``metric``, forward) to the pre-goal ``distance`` m
    (default :func:`align_length`) back along the goal's axis, unless the
    tractor is already on the approach, then the aligning law's run (or a
    straight run-in, where the law's does not end aligned) to the goal; a
    chain that the curve leaves more bent than a typical turn does gets a
    pre-goal :data:`_FARTHER` times as far as well. None when no approach
    ends, by the law's own integration, with every joint within
    ``tolerance`` (rad) and the tractor within ``position`` (m) and
    ``heading`` (rad) of its goal (less :data:`_SAFETY`, for the final
    simulation's rounding). ``clear(trajectory) -> bool``, when given, judges
    the curve before the law is run from its end (a curve that collides
    needs no run-in).
    """
    d = align_length(vehicle, gamma, tolerance) if distance is None else distance
    if not math.isfinite(d):
        return None
    ux, uy = math.cos(goal.yaw), math.sin(goal.yaw)
    x, y, phi = (float(v) for v in state[:3])
    ahead = (goal.x - x) * ux + (goal.y - y) * uy
    lateral = -(x - goal.x) * uy + (y - goal.y) * ux
    turned = abs(float(_wrap(phi - goal.yaw)))
    if ahead >= d and abs(lateral) <= _ON_APPROACH_LATERAL and turned <= _ON_APPROACH_HEADING:
        return _steered(vehicle, np.asarray(state, float), goal, gamma, tolerance, position, heading)
    if ahead >= _LAW_ROOM * d and abs(lateral) <= _LAW_CONE * ahead and turned <= _LAW_HEADING:
        # off the axis but facing the goal from far enough: the law steers onto the axis itself (where the
        # pre-goal is blocked, a pond on the axis, this is the only arrival the shot has)
        run = _steered(vehicle, np.asarray(state, float), goal, gamma, tolerance, position, heading)
        if run is not None:
            return run
    if metric is None:
        return None
    for pre_goal in (d, _FARTHER * d):
        pre = Pose(goal.x - pre_goal * ux, goal.y - pre_goal * uy, goal.yaw)
        lead = tuple(metric.segments(Pose(x, y, phi), pre) or ())
        if not lead:
            continue
        traj = simulate(vehicle, TractorPath(Pose(x, y, phi), lead), step=step, initial_joint_angles=state[3:])
        if clear is not None and not clear(traj):
            continue
        here = np.concatenate([traj.poses[-1, 0], traj.joint_angles[-1]])
        run = _steered(vehicle, here, goal, gamma, tolerance, position, heading)
        if run is not None:
            return lead + run
        straight = (Segment(0.0, 1, float(pre_goal)),)
        if _ends_aligned(vehicle, here, straight, tolerance):
            return lead + straight
    return None


_FARTHER = 1.3  # the second pre-goal's distance, in first ones
_SAFETY = 0.9  # of each tolerance: what the law's integration must end within


def _steered(vehicle, state: np.ndarray, goal: Pose, gamma: float, tolerance: float, position: float,
             heading: float) -> tuple[Segment, ...] | None:
    """The aligning law's run from ``state`` to ``goal`` when it ends within the tolerances, else None."""
    remaining = (goal.x - state[0]) * math.cos(goal.yaw) + (goal.y - state[1]) * math.sin(goal.yaw)
    run = align_run(vehicle, state, goal, gamma=gamma, step=_LAW_STEP, max_length=2.0 * remaining + 10.0,
                    law=AlignSteering.of(vehicle, gamma))
    if run is None or run.worst_joint > _SAFETY * tolerance or abs(run.lateral) > _SAFETY * position \
            or abs(run.heading) > _SAFETY * heading:
        return None
    return run.segments


def _ends_aligned(vehicle, state: np.ndarray, segs: tuple[Segment, ...], tolerance: float) -> bool:
    """Whether the chain in ``state`` ends ``segs`` with every joint within ``tolerance`` (rad)."""
    traj = simulate(vehicle, TractorPath(Pose(*(float(v) for v in state[:3])), segs), step=_LAW_STEP,
                    initial_joint_angles=state[3:])
    return bool(np.max(np.abs(traj.joint_angles[-1])) <= _SAFETY * tolerance)


def align_shot(p: AlignHost, node: int) -> SearchResult | None:
    """Step 2b of :meth:`Pass.steps` for an aligned goal: an align shot from ``node``; the answer if it passes.

    Tried where the analytic shot is (near the goal, thinned alike), for
    forward arrivals (``at_goal`` with ``align_tolerance``); nothing
    otherwise.
    """
    q = p.q
    tolerance = q.goal.align_tolerance
    if tolerance is None or not p.n:
        return None
    st = p.store.states[node]
    to_goal = p.setup_metric.distances(st[None, :3], p.shot_target)[0]
    if not (to_goal <= p.shot_range + align_length(q.vehicle, q.gamma, tolerance)
            and p.batches % (1 + int(4.0 * to_goal / p.shot_range)) == 0):
        return None
    p.tally.analytic_shots += 1
    goal = p.shot_target
    ahead = (goal.x - st[0]) * math.cos(goal.yaw) + (goal.y - st[1]) * math.sin(goal.yaw)
    if ahead <= 0.0:
        return None  # behind the goal: a loop back past it, which the search makes better

    def clear(traj) -> bool:
        ok, exact = _drives_clear(q, traj)
        p.tally.exact_checks += exact
        return ok

    segs = approach_segments(q.vehicle, st, goal, gamma=q.gamma, tolerance=tolerance,
                             position=q.goal.position_tolerance, heading=q.goal.heading_tolerance, step=q.step,
                             metric=p.setup_metric, clear=clear)
    p.charge(segs)
    if not segs or not p.accept(st, segs):
        return None
    return p.found(" (align shot)", p.store.path_to(q.start, node, segs))


def _on_approach(goal: Pose, poses: np.ndarray, run_in: float) -> np.ndarray:
    """Whether axle poses (N, 3) are on the goal's approach: near its axis, along it, ``run_in`` (m) before it or less.

    Not closer than half of ``run_in`` (:data:`_LAW_ROOM`): a chain that turns onto the axis that close to the goal
    arrives bent, and the search should not be drawn there.
    """
    ux, uy = math.cos(goal.yaw), math.sin(goal.yaw)
    dx, dy = goal.x - poses[:, 0], goal.y - poses[:, 1]
    ahead = dx * ux + dy * uy
    lateral = dx * uy - dy * ux
    return (ahead >= _LAW_ROOM * run_in) & (ahead <= run_in) & (np.abs(lateral) <= _ON_APPROACH_LATERAL) & (
        np.abs(_wrap(poses[:, 2] - goal.yaw)) <= _ON_APPROACH_HEADING)


@dataclass(frozen=True, eq=False)
class ApproachHeuristic:
    """A pass's heuristic for a goal reached aligned: via the pre-goal, unless already on the approach (m).

    ``own`` is the pass's heuristic to the goal (weighted, infinite where
    the goal is out of reach); ``via`` the same estimates (weighted) to the
    pre-goal ``run_in`` m back along the goal's axis, to which the run-in
    itself is added. On the approach (:func:`_on_approach`: between the
    pre-goal and half-way to the goal, within :data:`_ON_APPROACH_LATERAL` of the axis
    and :data:`_ON_APPROACH_HEADING` of its heading) the pass's own value
    stands; elsewhere the larger of the two, so that a node that would have
    to turn onto the axis closer to the goal than ``run_in`` is not taken
    for one that arrives. Where the pre-goal's estimate is infinite (a
    pre-goal in an obstacle) the pass's own value stands too: this guides,
    it never cuts a node off.
    """

    own: Callable[[np.ndarray], np.ndarray]
    via: Callable[[np.ndarray], np.ndarray]
    goal: Pose
    run_in: float
    weight: float

    def __call__(self, poses: np.ndarray) -> np.ndarray:
        """Heuristic values (N,) of the goal unit's axle poses (N, 3)."""
        poses = np.asarray(poses, float).reshape(-1, 3)
        own = self.own(poses)
        via = self.via(poses) + self.weight * self.run_in
        keep = _on_approach(self.goal, poses, self.run_in) | ~np.isfinite(via)
        return np.where(keep, own, np.maximum(own, via))


def approach_heuristic(q: _Query, o: SearchOptions, own: Callable[[np.ndarray], np.ndarray]):
    """The heuristic of a pass for ``q``: ``own`` (the pass's), or for an aligned goal an :class:`ApproachHeuristic`.

    The pre-goal is :func:`align_length` back from the goal unit's goal
    along its axis (where the align shot's law starts); its 2-D distance
    and heading lattice are built as the pass's own are (and kept with the
    grid for the query's other passes and later plans).
    """
    goal = q.goal
    if goal.align_tolerance is None or not q.vehicle.n_trailers:
        return own
    run_in = align_length(q.vehicle, q.gamma, goal.align_tolerance)
    if not math.isfinite(run_in) or run_in <= 0.0:
        return own
    gp = goal.pose
    pre = Pose(gp.x - run_in * math.cos(gp.yaw), gp.y - run_in * math.sin(gp.yaw), gp.yaw)
    gu = int(goal.unit)
    steered = q.allow_reverse and q.vehicle.n_trailers >= 1 and o.steer_reverse
    guides = q.grid.__dict__.setdefault("_align_guides", {})
    key = (q.vehicle, gu, pre, q.gamma, q.allow_reverse, o.xy_resolution, o.yaw_resolution, o.reverse_cost)
    lookups = guides.get(key)
    if lookups is None:
        lattice = goal_heading_distance(q.grid, q.vehicle, GoalSpec(gu, pre, goal.position_tolerance,
                                                                    goal.heading_tolerance),
                                        gamma=q.gamma, allow_reverse=q.allow_reverse, options=o) \
            if q.heading_to_goal is not None else None
        lookups = guides[key] = (_goal_distance(q.grid, q.vehicle, gu, pre, o.xy_resolution), lattice)
    distance, lattice = lookups
    via = GoalHeuristic(CurveDistance.for_goal(q.vehicle, gu, pre, q.gamma, q.allow_reverse, steered),
                        ObstacleDistance(distance, q.vehicle.bodies[gu]),
                        None if lattice is None else HeadingLattice(lattice), o.heuristic_weight)
    return ApproachHeuristic(own, via, gp, run_in, o.heuristic_weight)
