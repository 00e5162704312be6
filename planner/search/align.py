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
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from planner.chain.aligning import AlignSteering, align_length, align_run
from planner.chain.kinematics import simulate
from planner.model.path import Pose, Segment, TractorPath

from .dock import _wrap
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

__all__ = ["align_shot", "approach_segments"]

_LAW_STEP = 0.1  # m: the law's constant-curvature steps (the shot is simulated at the search's own step)
_ON_APPROACH_LATERAL = 1.0  # m: a node this close to the axis, ahead of the pre-goal, is steered from where it is
_ON_APPROACH_HEADING = math.radians(30.0)
_LINED_UP = math.radians(100.0)  # a node heading further from the goal's axis gets no shot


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
    if ahead >= d and abs(lateral) <= _ON_APPROACH_LATERAL and abs(float(_wrap(phi - goal.yaw))) <= \
            _ON_APPROACH_HEADING:
        return _steered(vehicle, np.asarray(state, float), goal, gamma, tolerance, position, heading)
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
    if ahead <= 0.0 or abs(float(_wrap(st[2] - goal.yaw))) > _LINED_UP:
        return None  # behind the goal, or heading away from it: a loop, which the search makes better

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
