"""One pass of the chain search: Hybrid A* at one primitive length (the passes and their
interleaving are in :mod:`planner.search.passes`).

A :class:`Pass` holds a node store, the open heap, the closed set and the
heuristic (:class:`planner.search.heuristics.GoalHeuristic`), and runs a
loop of numbered steps, one batch of nodes at a time: pop a batch, try an
analytic shot, try the set-up shots, expand the batch by primitives, test
the goal, try a reversing dock shot, push the children. Each step is a
method, so a new kind of shot or expansion is one method and one line in
:meth:`Pass.steps`.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

import numpy as np

from planner.chain.kinematics import simulate
from planner.core.budget import checkpoint
from planner.model.path import Pose, Segment, TractorPath

from .align import align_shot, approach_heuristic
from .continuous import clothoid_length, curvature_defects, dock_start, path_of_pieces, ramped, steered_start
from .dock import (
    _wrap,
    max_trailer_curvature,
    replay_ends,
    reverse_dock_shot,
    setup_poses,
    shot_replay,
    steered_rollout,
    straight_chain_tractor_pose,
)
from .heuristics import ShotScreen, _unit_name, goal_heuristic
from .options import _ROLLOUT_OVERHEAD, SearchOptions, SearchResult, SearchStatus, Steps, _Query, _Tally
from .rollout import (
    _JOINT_MARGIN,
    _check_spacing,
    _drives_clear,
    check_chain,
    clothoid_rollout,
    rollout,
    step_pieces,
    unit_poses,
)

__all__ = ["Pass"]


def _fine_primitive_length(o: SearchOptions, gamma: float) -> float:
    """The default primitive length (m): 1.1 cell diagonals or one heading bin at gamma, the larger."""
    return o.primitive_length or max(1.1 * math.sqrt(2.0) * o.xy_resolution, o.yaw_resolution / gamma)


@dataclass
class NodeStore:
    """Every node a pass has made: chain state, parent, the tractor segments that led to it, direction, cost.

    Node 0 is the root. Parallel lists, indexed by node.
    """

    states: list = field(default_factory=list)  # (3 + n,) chain states
    parent: list = field(default_factory=list)
    # tuples of tractor pieces (curvature, direction, length[, curvature_end]), see planner.search.continuous
    motion: list = field(default_factory=list)
    direction: list = field(default_factory=list)  # +1, -1, 0 for the root
    cost: list = field(default_factory=list)  # g (m)
    level: list = field(default_factory=list)  # with a steering rate: the arrival curvature's level, -1 free

    def arrival_curvature(self, node: int) -> float:
        """The curvature (1/m) the tractor drives as it reaches ``node``; NaN at the root (any start is free)."""
        segs = self.motion[node]
        if not segs:
            return math.nan
        last = segs[-1]
        return float(last[3] if len(last) > 3 else last[0])

    def add(self, state: np.ndarray, from_node: int, segs: tuple, direction: float, g: float, level: int = -1) -> int:
        """Store a node; returns its index."""
        self.states.append(state)
        self.parent.append(from_node)
        self.motion.append(segs)
        self.direction.append(direction)
        self.cost.append(g)
        self.level.append(level)
        return len(self.states) - 1

    def path_to(self, start: Pose, node: int, extra=()) -> TractorPath:
        """The tractor path from the root to ``node``, then the segments ``extra`` (a shot's)."""
        segs = []
        while node > 0:
            segs.extend(reversed(self.motion[node]))
            node = self.parent[node]
        segs.reverse()
        if any(len(p) > 3 for p in segs) or any(s.curvature_end is not None for s in extra):
            segs.extend((s.curvature, s.direction, s.length, s.end_curvature) for s in extra)
            return path_of_pieces(start, segs)
        segs.extend((s.curvature, s.direction, s.length) for s in extra)
        return TractorPath.from_pieces(start, segs)


@dataclass(frozen=True)
class Primitives:
    """A pass's motion primitives: constant-curvature arcs, and steered reverse primitives (chains that reverse).

    ``curvature``, ``direction``, ``cost`` (P,) of the arcs; ``steer_kt``,
    ``steer_cost`` (S,) the steered ones' trailer curvatures and costs.
    """

    length: float
    curvature: np.ndarray
    direction: np.ndarray
    cost: np.ndarray
    steer_kt: np.ndarray
    steer_cost: np.ndarray

    @classmethod
    def of(cls, q: _Query, o: SearchOptions) -> Primitives:
        gamma = q.gamma
        K = max(1, math.ceil(_fine_primitive_length(o, gamma) / q.step - 1e-9))
        length = K * q.step
        kappas = np.linspace(-gamma, gamma, o.curvatures)
        # reversing a chain: primitives steer the last trailer (stable), not the tractor (it jack-knifes)
        steered = q.allow_reverse and q.vehicle.n_trailers >= 1 and o.steer_reverse
        dirs = (1.0, -1.0) if q.allow_reverse and not steered else (1.0,)
        prim_k = np.concatenate([kappas for _ in dirs])
        prim_d = np.repeat(np.array(dirs), len(kappas))
        prim_cost = length * np.where(prim_d < 0, o.reverse_cost, 1.0) * (1.0 + o.steer_cost * np.abs(prim_k) / gamma)
        if steered:
            kt_max = max_trailer_curvature(q.vehicle, gamma)
            steer_kt = np.linspace(-kt_max, kt_max, o.curvatures)
            steer_cost = length * o.reverse_cost * (1.0 + o.steer_cost * np.abs(steer_kt) / kt_max)
        else:
            steer_kt = np.zeros(0)
            steer_cost = np.zeros(0)
        return cls(length, prim_k, prim_d, prim_cost, steer_kt, steer_cost)


@dataclass(frozen=True)
class Moves:
    """With a steering rate: the primitives from one arrival curvature in one direction (arrays (M,)).

    Each goes from ``k0`` to ``k1`` (1/m) over a clothoid of ``clothoid``
    metres at most at the rate limit, then holds ``k1`` to ``total`` metres;
    ``cost`` (m) includes the steering-change cost of the clothoid,
    ``level`` is ``k1``'s level.
    """

    k0: np.ndarray
    k1: np.ndarray
    clothoid: np.ndarray
    total: np.ndarray
    cost: np.ndarray
    level: np.ndarray


def _moves(q: _Query, o: SearchOptions, levels: np.ndarray, length: float, start: float | None,
           direction: float) -> Moves:
    """The continuous-curvature primitives from curvature ``start`` (1/m) in ``direction``; None: any curvature.

    From a curvature, the targets are the levels the rate limit reaches
    within ``length`` and at least the nearest level on either side (their
    primitives are then as long as the clothoid: the shortest continuous
    way to change level), the clothoid rounded up to whole steps. ``start``
    None (a cusp or the start, where the vehicle stands and may steer): arcs
    at every level, as without a steering rate. A ``start`` between levels
    (where a steered reverse primitive ended) reaches levels only.
    """
    sigma, gamma = float(q.sharpness or 0.0), q.gamma
    if start is None:
        targets = np.arange(len(levels))
        k0 = levels.copy()
    else:
        near = np.abs(levels - start) <= sigma * length + 1e-9
        below, above = np.flatnonzero(levels < start - 1e-12), np.flatnonzero(levels > start + 1e-12)
        if below.size:
            near[below[-1]] = True
        if above.size:
            near[above[0]] = True
        targets = np.flatnonzero(near)
        k0 = np.full(len(targets), float(start))
    k1 = levels[targets]
    clothoid = np.array([clothoid_length(float(b - a), sigma, q.step) if start is not None else 0.0
                         for a, b in zip(k0, k1)])
    total = np.maximum(length, clothoid)
    # |kappa| integrated along the piece (exact unless the clothoid crosses zero), over its length
    mean_abs = (0.5 * clothoid * (np.abs(k0) + np.abs(k1)) + (total - clothoid) * np.abs(k1)) / total
    factor = o.reverse_cost if direction < 0 else 1.0
    cost = total * factor * (1.0 + o.steer_cost * mean_abs / gamma) + o.change_cost * np.abs(k1 - k0) / gamma
    return Moves(k0, k1, clothoid, total, cost, targets)


def _node_pieces(curvature: np.ndarray, h: float) -> tuple:
    """Reverse search pieces of ``h`` m from the curvatures at a steered primitive's nodes (K + 1,).

    A clothoid per step where the curvature moves, steps of one curvature
    joined: the pieces of :func:`planner.chain.reversing.clothoid_pieces`,
    as tuples (the search makes many and keeps few).
    """
    out: list[list] = []
    ks = curvature.tolist()
    for a, b in zip(ks[:-1], ks[1:]):
        if a == b and out and out[-1][0] == out[-1][3] == a:
            out[-1][2] += h
        else:
            out.append([a, -1, h, b])
    return tuple((a, d, u) if a == b else (a, d, u, b) for a, d, u, b in out)


@dataclass
class Children:
    """The primitives of one batch that passed, with their owners, ends, costs and segments."""

    owner: np.ndarray  # (C,) parent node
    direction: np.ndarray  # (C,)
    g: np.ndarray  # (C,) cost (m)
    ends: np.ndarray  # (C, 3 + n) chain states
    end_poses: np.ndarray  # (C, units, 3) every unit's axle pose
    segs: list  # (C,) tuples of tractor segments
    levels: np.ndarray | None = None  # (C,) with a steering rate: the end curvature's level


class Pass:
    """One search at one primitive length (see :class:`planner.search.passes.ChainSearch`), cut into batches.

    Parameters
    ----------
    q : _Query
        The query; the pass appends its own tally to ``q.tallies`` and adds to it as it goes.
    o : SearchOptions
    """

    def __init__(self, q: _Query, o: SearchOptions):
        self.q, self.o = q, o
        self.tally = _Tally()
        q.tallies.append(self.tally)
        vehicle, goal = q.vehicle, q.goal
        self.n = vehicle.n_trailers
        self.gu = int(goal.unit)
        self.prims = Primitives.of(q, o)
        self._continuous_setup()
        # obstacles are checked every ~cell; the margin covers a body point's motion in between
        self.every, self.margin = _check_spacing(q)
        # an aligned goal: via its pre-goal, when asked (SearchOptions.align_via_pregoal)
        self.heuristic = approach_heuristic(q, o, goal_heuristic(q, o)) if o.align_via_pregoal else \
            goal_heuristic(q, o)
        self.yaw_bins = max(1, round(2 * math.pi / o.yaw_resolution))
        self._shot_setup()
        self.setups = self._clear_setups()
        self.setup_tries = [0] * len(self.setups)
        self.store = NodeStore()
        self.best_g: dict = {}
        self.closed: set = set()
        self.heap: list = []
        self.seq = 0
        self.batches = 0

    # ------------------------------------------------------------ set-up

    def _shot_setup(self) -> None:
        """The analytic shot's curves and target, and for a chain that may reverse, the dock."""
        from planner.model.omplcurves import CurveMetric

        q, o, vehicle, gpose = self.q, self.o, self.q.vehicle, self.q.goal.pose
        screen = ShotScreen.for_query(q, q.shot_radius or 1.0 / q.gamma)  # issue 23: refuse on the field first
        self.shot_metric = CurveMetric(q.shot_radius or 1.0 / q.gamma, q.allow_reverse, screen)
        self.setup_metric = CurveMetric(q.shot_radius or 1.0 / q.gamma, False, screen)
        self.shot_target = straight_chain_tractor_pose(vehicle, self.gu, gpose)
        self.shot_range = o.shot_range if o.shot_range is not None else 3.0 * vehicle.total_length + 10.0
        # the last trailer's pose with the chain straight at the goal: what a reversing dock steers for
        self.dock: Pose | None = None
        if q.allow_reverse and self.n >= 1:
            ahead = float(np.sum(vehicle.hitch_offsets[:self.gu] + vehicle.tongues[:self.gu]))
            tractor_goal = Pose(gpose.x + ahead * math.cos(gpose.yaw), gpose.y + ahead * math.sin(gpose.yaw),
                                gpose.yaw)
            behind = float(np.sum(vehicle.hitch_offsets + vehicle.tongues))
            self.dock = Pose(tractor_goal.x - behind * math.cos(gpose.yaw),
                             tractor_goal.y - behind * math.sin(gpose.yaw), gpose.yaw)

    def _clear_setups(self) -> list[Pose]:
        """Set-up poses (:func:`setup_poses`) whose straight chain is clear at the clearance verification requires.

        Where a driver would start reversing into the bay; forward curves to
        them are tried from the search (:meth:`try_setups`).
        """
        q, o = self.q, self.o
        if self.dock is None or not o.setups:
            return []
        cands = setup_poses(q.vehicle, self.gu, q.goal.pose, o.setups)
        st = np.array([[c.x, c.y, c.yaw] + [0.0] * self.n for c in cands])
        fail, _ = check_chain(q.model, q.grid, q.world, unit_poses(q.vehicle, st[:, :3], st[:, 3:])[:, None],
                              st[:, None, 3:], obstacle_margin=q.obstacle_clearance, joint_margin=_JOINT_MARGIN,
                              unit_clearance=q.unit_clearance)
        return [c for c, f in zip(cands, fail) if f == 1]

    def _continuous_setup(self) -> None:
        """With a steering rate: the curvature levels and the primitives from each (:func:`_moves`)."""
        q, o = self.q, self.o
        self.sigma = q.sharpness
        if self.sigma is None:
            return
        self.levels = np.linspace(-q.gamma, q.gamma, o.curvatures)
        self.zero_level = len(self.levels) // 2
        # the tractor's own clothoid primitives: forward, and in reverse unless the last trailer is steered
        self.dirs = tuple(sorted({float(d) for d in self.prims.direction}, reverse=True))
        self.moves: dict[tuple[float | None, float], Moves] = {}
        self.ramp_metrics: dict = {}
        self.rejected = 0  # paths the continuity check turned away (it never should)

    def level_of(self, kappa: float) -> int:
        """The curvature level (index) nearest ``kappa`` (1/m); -1 for NaN (the root's free curvature)."""
        return -1 if not math.isfinite(kappa) else int(np.argmin(np.abs(self.levels - kappa)))

    # ------------------------------------------------------------ helpers

    def key_of(self, st: np.ndarray, levels: np.ndarray | None = None) -> list[tuple]:
        """Closed-set bins of chain states (N, 3 + n): tractor position and heading, every joint.

        With a steering rate also the tractor's curvature level (``levels`` (N,)).
        """
        o, yaw_bins = self.o, self.yaw_bins
        xb = np.floor(st[:, 0] / o.xy_resolution).astype(np.int64)
        yb = np.floor(st[:, 1] / o.xy_resolution).astype(np.int64)
        hb = np.floor(np.mod(st[:, 2], 2 * math.pi) / (2 * math.pi) * yaw_bins).astype(np.int64) % yaw_bins
        jb = np.floor(st[:, 3:] / o.joint_resolution).astype(np.int64)
        cols = [xb, yb, hb, jb] if levels is None else [xb, yb, hb, jb, np.asarray(levels, np.int64)]
        return [tuple(row) for row in np.column_stack(cols).tolist()]

    def at_goal(self, poses_u: np.ndarray, joints: np.ndarray) -> np.ndarray:
        """Whether the goal unit's axle poses (N, 3), with joint angles (N, n), are within the goal's tolerances."""
        goal, gpose = self.q.goal, self.q.goal.pose
        ok = (np.hypot(poses_u[:, 0] - gpose.x, poses_u[:, 1] - gpose.y) <= goal.position_tolerance) \
            & (np.abs(_wrap(poses_u[:, 2] - gpose.yaw)) <= goal.heading_tolerance)
        if goal.align_tolerance is not None and self.n:
            ok &= np.all(np.abs(joints) <= goal.align_tolerance, axis=1)
        return ok

    def done(self, status: SearchStatus, reason: str, path: TractorPath | None = None) -> SearchResult:
        t = self.tally
        return SearchResult(status, path, reason, t.expansions, t.rollouts, t.analytic_shots, t.exact_checks, 0.0,
                            self.o.resolution_text(), t.closest, t.closest_distance)

    def found(self, how: str, path: TractorPath) -> SearchResult | None:
        """The answer with ``path``; None when a reversed chain's replays end it off the goal, or, with a
        steering rate, when it is not continuous within it.

        A chain of two trailers and more ends where the replay's step puts it
        (:func:`planner.search.dock.replay_ends`): judged where verification's
        replays end it, a path on the tolerance's edge is not returned to fail
        there. The search builds its paths continuous; the second guard makes
        sure a path that is not is never returned as one (it would be a defect
        of the search). Either way the search goes on instead.
        """
        ends = replay_ends(self.q, path)  # a reversed chain: judged where verification's replays will end it
        if ends is not None and not self.at_goal(ends[0][:, self.gu], ends[1]).all():
            return None
        if self.sigma is not None:
            defects = curvature_defects(path, self.sigma, at_cusps=self.q.continuous_at_cusps)
            if defects.where is not None:
                self.rejected += 1
                return None
            how += ", continuous curvature"
        return self.done(SearchStatus.FOUND, f"found after {self.tally.expansions} expansions of "
                         f"{self.prims.length:.2f} m primitives{how}", path)

    def charge(self, segs, metric=None) -> None:
        """A shot's work: the curve it simulates (m), and the overhead of one primitive.

        A curve ``metric``'s screen refused counts its length as though simulated, so that screening
        leaves the passes' interleaving as it was.
        """
        self.tally.work += _ROLLOUT_OVERHEAD + (sum(sg.length for sg in segs) if segs else
                                                (metric.refused_length if metric is not None else 0.0))

    def accept(self, st: np.ndarray, segs) -> bool:
        """Whether a shot's ``segs`` from chain state ``st`` end at the goal and drive clear."""
        q = self.q
        checkpoint()  # a shot's replay and checks: a batch may try several
        traj = shot_replay(q, st, segs)
        if not self.at_goal(traj.poses[-1:, self.gu], traj.joint_angles[-1:])[0]:
            return False
        clear, ex = _drives_clear(q, traj)
        self.tally.exact_checks += ex
        return clear

    def push(self, g: float, hv: float, node: int, key: tuple) -> None:
        heapq.heappush(self.heap, (g + hv, self.seq, node, key))
        self.seq += 1

    def worth(self, ends: np.ndarray) -> np.ndarray:
        """Primitives failed only on the sub-sampling margin worth the exact check: open children, or at the goal.

        With a steering rate all are (the ends' curvature levels are not at hand here).
        """
        if self.sigma is not None:
            return np.ones(len(ends), bool)
        open_ = np.array([k not in self.closed for k in self.key_of(ends)], bool)
        return open_ | self.at_goal(unit_poses(self.q.vehicle, ends[:, :3], ends[:, 3:])[:, self.gu], ends[:, 3:])

    # ------------------------------------------------------------ the loop

    def start(self) -> SearchResult | None:
        """Step 0: the root. An answer when the start is cut off from the goal or already at it."""
        q, o = self.q, self.o
        root_state = np.concatenate([[q.start.x, q.start.y, q.start.yaw], q.start_joints])
        root_poses = unit_poses(q.vehicle, root_state[None, :3], root_state[None, 3:])[0]
        h0 = self.heuristic(root_poses[None, self.gu])[0]
        if not math.isfinite(h0):
            body = q.vehicle.bodies[self.gu]
            inscribed = min(body.half_width, body.half_length)
            return self.done(SearchStatus.UNREACHABLE,
                             f"no path: the {_unit_name(self.gu)} cannot reach its goal even as a "
                             f"{2 * inscribed:.2f} m disc (obstacle-aware 2-D distance at {o.xy_resolution:g} m cells)")
        if self.at_goal(root_poses[None, self.gu], q.start_joints[None])[0]:
            return self.done(SearchStatus.FOUND, "the start is already at the goal",
                             TractorPath(q.start, (Segment(0.0, 1, 0.0),)))
        root_level = -1
        if self.sigma is not None and q.continuous_at_cusps:
            root_level = self.zero_level  # the vehicle may not steer standing: it starts straight
        self.store.add(root_state, -1, (), 0.0, 0.0, root_level)
        root_key = self.key_of(root_state[None], None if self.sigma is None else np.array([root_level]))[0]
        self.best_g[root_key] = 0.0
        self.heap.append((h0, 0, 0, root_key))
        self.seq = 1
        return None

    def steps(self) -> Steps:
        """The search, batch by batch: it yields before each batch (where it may be stopped) and returns its answer."""
        answer = self.start()  # 0. the root
        if answer is not None:
            return answer
        while self.heap:
            yield  # the caller may stop here (ChainSearch.run)
            batch = self.pop_batch()  # 1. the best open nodes
            if not batch:
                break
            answer = self.try_analytic(batch[0])  # 2. a curve from the best one to the goal
            if answer is None:  # 2b. to a goal reached aligned: a curve to its axis, steered straight along it
                answer = align_shot(self, batch[0])
            if answer is not None:
                return answer
            checkpoint()
            if self.setups and self.batches % 2 == 0:  # 3. every second batch, curves to the set-up poses
                self.try_setups(batch[0])
            checkpoint()  # a batch's shots and its rollouts each take tens of ms: a cancel need not wait for both
            children = self.expand(batch)  # 4. primitives, simulated and checked
            if children is None:
                continue
            answer = self.goal_test(children)  # 5. a child at the goal
            if answer is not None:
                return answer
            fresh, h = self.fresh(children)  # 6. children not dominated in their bins, and their heuristic
            if not fresh:
                continue
            answer = self.try_dock(children, fresh, h)  # 7. a reversing dock from the best lined-up child
            if answer is not None:
                return answer
            self.push_children(children, fresh, h)  # 8. the rest into the open set
        return self.done(SearchStatus.EXHAUSTED, f"no path at {self.o.resolution_text()}: the search exhausted "
                         f"every reachable state after {self.tally.expansions} expansions")

    def pop_batch(self) -> list[int]:
        """Up to ``batch`` open nodes, best first, closed as they are taken."""
        batch: list[int] = []
        while self.heap and len(batch) < self.o.batch:
            _f, _, node, key = heapq.heappop(self.heap)
            if key in self.closed:
                continue
            self.closed.add(key)
            batch.append(node)
        if batch:
            self.tally.expansions += len(batch)
            self.batches += 1
        return batch

    def straightened(self, node: int) -> tuple[list[Segment], Pose]:
        """With a steering rate: a clothoid from ``node``'s arrival curvature back to straight, and where it ends.

        Continuous-curvature shots (:mod:`planner.model.clothoids`) start
        straight; from a node arriving on a curve they start after this
        (nothing from a straight node or the root, whose curvature is free
        or zero).
        """
        from planner.model.fresnel import clothoid_poses

        st, store = self.store.states[node], self.store
        here = Pose(float(st[0]), float(st[1]), float(st[2]))
        kappa = store.arrival_curvature(node)
        if not math.isfinite(kappa) or kappa == 0.0:
            return [], here
        assert self.sigma is not None
        d = int(store.direction[node])
        length = abs(kappa) / self.sigma
        end = clothoid_poses(here.as_array(), kappa, 0.0, d, length, length)
        return [Segment(kappa, d, length, curvature_end=0.0)], Pose(float(end[0]), float(end[1]), float(end[2]))

    def cc_curves(self, node: int, target: Pose, reverse: bool) -> list[tuple[Segment, ...]]:
        """Continuous-curvature curves from ``node`` to ``target``: straight, then exact or ramped, shortest first.

        At the shots' radius (``shot_radius``) and the steering rate: the
        CC-Reeds-Shepp (``reverse``) or CC-Dubins path
        (:mod:`planner.model.clothoids`), exact; and a forward Dubins curve
        whose curvature steps are ramped (:meth:`ramped_dubins`), which ends
        within millimetres to centimetres of ``target`` and fills the cases
        where the CC-Dubins words detour (a U-turn whose turning circles
        nearly meet gets a loop). The caller simulates the curve and checks
        where it ends; [] when none has a path.
        """
        from planner.model.clothoids import cc_dubins, cc_reeds_shepp

        assert self.sigma is not None
        lead, here = self.straightened(node)
        radius = self.q.shot_radius or 1.0 / self.q.gamma
        cc = cc_reeds_shepp(here, target, 1.0 / radius, self.sigma) if reverse else \
            cc_dubins(here, target, 1.0 / radius, self.sigma)
        exact = None if cc is None else tuple(Segment(p.curvature, p.direction, p.length, curvature_end=p.curvature_end)
                                              for p in cc.pieces if p.length > 0.0)
        near = self.ramped_dubins(here, target, radius)
        found = sorted((c for c in (exact, *near) if c), key=lambda c: sum(sg.length for sg in c))
        return [tuple(lead) + c for c in found]

    def ramped_dubins(self, here: Pose, target: Pose, radius: float) -> list[tuple[Segment, ...]]:
        """Forward Dubins curves from ``here`` (curvature 0) to ``target`` with their steps ramped (:func:`ramped`).

        The first step's clothoid needs a straight of half its length before
        it, so the Dubins curve starts that far ahead of ``here``; it ends
        at ``target`` on its last piece's curvature, or that far before
        ``target`` to arrive straight (where the last piece is too short to
        hold its clothoid, or the other curve does not drive clear): both
        where they hold their clothoids. Tried at ``radius`` and two larger
        ones (shorter clothoids, longer pieces to hold them); the curves of
        the first that has any.
        """
        from planner.model.omplcurves import CurveMetric

        assert self.sigma is not None
        for factor in (1.0, 1.2, 1.5):
            r = radius * factor
            metric = self.ramp_metrics.get(factor)
            if metric is None:
                metric = self.ramp_metrics[factor] = CurveMetric(r, False)
            half = 0.5 / (r * self.sigma)
            ahead = Pose(here.x + half * math.cos(here.yaw), here.y + half * math.sin(here.yaw), here.yaw)
            short = Pose(target.x - half * math.cos(target.yaw), target.y - half * math.sin(target.yaw), target.yaw)
            found = []
            for end, tail in ((target, ()), (short, (Segment(0.0, 1, half),))):
                segs = metric.segments(ahead, end)
                out = ramped((Segment(0.0, 1, half),) + tuple(segs) + tail, self.sigma) if segs else None
                if out is not None:
                    found.append(out)
            if found:
                return found
        return []

    def try_analytic(self, best: int) -> SearchResult | None:
        """An analytic shot from the batch's best node when it is near the goal: the answer if it passes.

        Every batch near the goal, every fifth at the edge of the range. A
        trailer goal that a reversing dock shot serves is rarely reached by
        an open-loop curve (it arrives reversing and jack-knifes), so there
        only every eighth batch tries one, for goals a forward arrival can reach.
        """
        sb = self.store.states[best]
        to_goal = self.shot_metric.distances(sb[None, :3], self.shot_target)[0]
        thin = 8 if (self.dock is not None and self.gu > 0) else 1
        batches, shot_range = self.batches, self.shot_range
        if not (to_goal <= shot_range and batches % (1 + int(4.0 * to_goal / shot_range)) == 0
                and batches % thin == 0):
            return None
        self.tally.analytic_shots += 1
        if self.sigma is None:
            tries = [self.shot_metric.segments(Pose(float(sb[0]), float(sb[1]), float(sb[2])), self.shot_target)]
        else:
            tries = self.cc_curves(best, self.shot_target, self.q.allow_reverse) or [()]
        for segs in tries:
            self.charge(segs, self.shot_metric if self.sigma is None else None)
            if not segs or not self.accept(sb, segs):
                continue
            answer = self.found(" (analytic shot)", self.store.path_to(self.q.start, best, segs))
            if answer is not None:
                return answer
        return None

    def try_setups(self, node: int) -> None:
        """Forward Dubins curves from ``node`` to every set-up pose not yet reached; those that pass are nodes."""
        q, o, store = self.q, self.o, self.store
        st = store.states[node]
        here = Pose(float(st[0]), float(st[1]), float(st[2]))
        for j in [j for j, t in enumerate(self.setup_tries) if 0 <= t < o.setup_tries]:
            self.setup_tries[j] += 1
            self.tally.analytic_shots += 1
            tries = [self.setup_metric.segments(here, self.setups[j])] if self.sigma is None else \
                self.cc_curves(node, self.setups[j], False)
            for segs in tries:
                self.charge(segs, self.setup_metric if self.sigma is None else None)
                if not segs:
                    continue
                traj = simulate(q.vehicle, TractorPath(here, segs), step=q.step, initial_joint_angles=st[3:])
                clear, ex = _drives_clear(q, traj)
                self.tally.exact_checks += ex
                if clear:
                    break
            else:
                continue
            self.setup_tries[j] = -1  # reached: the search goes on from there
            end = np.concatenate([traj.poses[-1, 0], traj.joint_angles[-1]])
            if self.sigma is None:
                k = self.key_of(end[None])[0]
                g = store.cost[node] + sum(sg.length * (1.0 + o.steer_cost * abs(sg.curvature) / q.gamma)
                                           for sg in segs) \
                    + (o.switch_cost if store.direction[node] < 0 else 0.0) \
                    + float(self.change_costs(np.array([node]), np.array([segs[0].curvature]), np.ones(1))[0])
                motion: tuple = tuple((sg.curvature, sg.direction, sg.length) for sg in segs)
            else:
                # CC curves end straight; their clothoids are priced as the primitives' are
                k = self.key_of(end[None], np.array([self.zero_level]))[0]
                g = store.cost[node] + sum(
                    sg.length * (o.reverse_cost if sg.direction < 0 else 1.0)
                    * (1.0 + o.steer_cost * 0.5 * (abs(sg.curvature) + abs(sg.end_curvature)) / q.gamma)
                    + o.change_cost * abs(sg.end_curvature - sg.curvature) / q.gamma for sg in segs) \
                    + o.switch_cost * sum(1 for a, b in zip([store.direction[node]] + [sg.direction for sg in segs],
                                                             [sg.direction for sg in segs]) if a and a != b)
                motion = tuple((sg.curvature, sg.direction, sg.length, sg.end_curvature) for sg in segs)
            hv = float(self.heuristic(traj.poses[-1:, self.gu])[0])
            if k in self.closed or self.best_g.get(k, math.inf) <= g or not math.isfinite(hv):
                continue
            self.best_g[k] = g
            child = store.add(end, node, motion, 1.0, g, -1 if self.sigma is None else self.zero_level)
            self.push(g, hv, child, k)

    def expand(self, batch: list[int]) -> Children | None:
        """Every primitive from every node of ``batch``, simulated and checked together; those that pass.

        None when none passes.
        """
        q, o, pr = self.q, self.o, self.prims
        n_prim, n_steer, length = len(pr.curvature), len(pr.steer_kt), pr.length
        checks = dict(world=q.world, obstacle_margin=self.margin, joint_margin=_JOINT_MARGIN,
                      unit_clearance=q.unit_clearance, check_every=self.every,
                      required_clearance=q.obstacle_clearance, recheck=self.worth)
        if self.sigma is not None:
            return self.expand_continuous(batch, checks)
        src = np.array([self.store.states[b] for b in batch])
        B = len(batch)
        self.tally.work += B * (n_prim + n_steer) * (length + _ROLLOUT_OVERHEAD)
        out = rollout(q.model, q.grid, np.repeat(src, n_prim, axis=0), np.tile(pr.curvature, B),
                      np.tile(pr.direction, B), length, q.step, **checks)
        self.tally.rollouts += B * n_prim
        self.tally.exact_checks += out.exact_checks
        ok_all, end_all, poses_all = out.ok, out.end, out.end_poses
        owner_all = np.repeat(np.arange(B), n_prim)
        dir_all = np.tile(pr.direction, B)
        cost_all = np.tile(pr.cost, B)
        segs_all: list = [((float(k), int(d), length),) for k, d in zip(np.tile(pr.curvature, B), dir_all)]
        if n_steer:
            sout, curv = steered_rollout(q.model, q.grid, np.repeat(src, n_steer, axis=0), np.tile(pr.steer_kt, B),
                                         length, q.step, q.gamma, **checks)
            self.tally.rollouts += B * n_steer
            self.tally.exact_checks += sout.exact_checks
            ok_all = np.concatenate([ok_all, sout.ok])
            end_all = np.concatenate([end_all, sout.end])
            poses_all = np.concatenate([poses_all, sout.end_poses])
            owner_all = np.concatenate([owner_all, np.repeat(np.arange(B), n_steer)])
            dir_all = np.concatenate([dir_all, np.full(B * n_steer, -1.0)])
            cost_all = np.concatenate([cost_all, np.tile(pr.steer_cost, B)])
        good = np.flatnonzero(ok_all)
        if not good.size:
            return None
        if n_steer:  # the steered primitives' pieces, for those that passed only
            steered = good[good >= B * n_prim]
            segs_all.extend([None] * (B * n_steer))
            for i, pieces in zip(steered.tolist(), step_pieces(curv[steered - B * n_prim], length / curv.shape[1])):
                segs_all[i] = pieces
        owner = np.array(batch)[owner_all[good]]
        dirs_good = dir_all[good]
        parent_dir = np.array([self.store.direction[b] for b in owner])
        # the change cost prices the search's choice of curvature: not the steered primitives, whose
        # curvature the trailer-steering law sets
        chosen = good < B * n_prim
        first_k = np.array([segs_all[i][0][0] for i in good], dtype=float)
        g_new = np.array([self.store.cost[b] for b in owner]) + cost_all[good] + \
            np.where((parent_dir != 0) & (parent_dir != dirs_good), o.switch_cost, 0.0) + \
            np.where(chosen, self.change_costs(owner, first_k, dirs_good), 0.0)
        return Children(owner, dirs_good, g_new, end_all[good], poses_all[good], [segs_all[i] for i in good])

    def moves_from(self, start: float | None, direction: float) -> Moves:
        """:func:`_moves` from curvature ``start`` in ``direction``, kept for the next node that arrives so."""
        key = (start, direction)
        found = self.moves.get(key)
        if found is None:
            found = self.moves[key] = _moves(self.q, self.o, self.levels, self.prims.length, start, direction)
        return found

    def expand_continuous(self, batch: list[int], checks: dict) -> Children | None:
        """:meth:`expand` with a steering rate: from each node, primitives that start at its curvature.

        A node arriving at curvature ``k`` in direction ``d`` goes on in
        ``d`` by :func:`_moves` from ``k``; the other way (a cusp) and from
        the root, where the vehicle stands, by arcs at every level, or with
        ``continuous_at_cusps`` by the moves from ``k`` (from straight at
        the root). A chain that reverses by steering its last trailer does
        so with the law's command rate-limited from ``k``
        (:func:`planner.search.dock.steered_rollout` with ``sharpness``).
        The tractor's primitives are simulated together, one rollout per
        primitive length.
        """
        q, o, store, pr = self.q, self.o, self.store, self.prims
        rows: list[tuple[int, float, Moves]] = []
        arrival = [store.arrival_curvature(b) for b in batch]
        for j, b in enumerate(batch):
            kappa, arrived = arrival[j], store.direction[b]
            for d in self.dirs:
                stands = arrived == 0 or arrived != d
                start: float | None = kappa if math.isfinite(kappa) and (not stands or q.continuous_at_cusps) \
                    else None
                if start is None and q.continuous_at_cusps:
                    start = 0.0
                rows.append((j, d, self.moves_from(start, d)))
        owner = np.concatenate([np.full(len(m.k0), j) for j, _, m in rows])
        dirs = np.concatenate([np.full(len(m.k0), d) for _, d, m in rows])
        k0, k1, clothoid, total, cost, level = (np.concatenate([getattr(m, f) for _, _, m in rows])
                                                for f in ("k0", "k1", "clothoid", "total", "cost", "level"))
        src = np.array([store.states[b] for b in batch])
        self.tally.work += float(np.sum(total)) + len(total) * _ROLLOUT_OVERHEAD
        self.tally.rollouts += len(total)
        ok = np.zeros(len(total), bool)
        ends = np.empty((len(total), src.shape[1]))
        poses = np.empty((len(total), q.vehicle.n_units, 3))
        for span in np.unique(total):  # one rollout per primitive length (a few: the arcs and each level change)
            sel = np.flatnonzero(total == span)
            out = clothoid_rollout(q.model, q.grid, src[owner[sel]], k0[sel], k1[sel], dirs[sel], clothoid[sel],
                                   float(span), q.step, **checks)
            self.tally.exact_checks += out.exact_checks
            ok[sel], ends[sel], poses[sel] = out.ok, out.end, out.end_poses
        n_own = len(total)
        chosen_cost = cost
        curv = np.zeros((0, 2))
        n_steer = len(pr.steer_kt)
        if n_steer:
            B = len(batch)
            steer_src, steer_kt = np.repeat(src, n_steer, axis=0), np.tile(pr.steer_kt, B)
            stands = np.repeat([store.direction[b] >= 0 for b in batch], n_steer)  # the root, or a cusp
            curvature0 = steered_start(q.vehicle, q.gamma, steer_src, steer_kt, np.repeat(arrival, n_steer), stands,
                                       q.continuous_at_cusps)
            sout, curv = steered_rollout(q.model, q.grid, steer_src, steer_kt, pr.length, q.step, q.gamma,
                                         sharpness=self.sigma, curvature0=curvature0, **checks)
            self.tally.work += B * n_steer * (pr.length + _ROLLOUT_OVERHEAD)
            self.tally.rollouts += B * n_steer
            self.tally.exact_checks += sout.exact_checks
            ok = np.concatenate([ok, sout.ok])
            ends = np.concatenate([ends, sout.end])
            poses = np.concatenate([poses, sout.end_poses])
            owner = np.concatenate([owner, np.repeat(np.arange(B), n_steer)])
            dirs = np.concatenate([dirs, np.full(B * n_steer, -1.0)])
            chosen_cost = np.concatenate([cost, np.tile(pr.steer_cost, B)])
            level = np.concatenate([level, [self.level_of(float(k)) for k in curv[:, -1]]])
        good = np.flatnonzero(ok)
        if not good.size:
            return None
        segs: list = []
        for i in good.tolist():  # the pieces of the primitives that passed only
            if i < n_own:
                a, b_, d, lc, span = float(k0[i]), float(k1[i]), int(dirs[i]), float(clothoid[i]), float(total[i])
                piece = ((a, d, lc, b_),) if lc > 0.0 else ()
                segs.append(piece + (((b_, d, span - lc),) if span - lc > 0.0 else ()))
            else:
                segs.append(_node_pieces(curv[i - n_own], pr.length / (curv.shape[1] - 1)))
        parents = np.array(batch)[owner[good]]
        parent_dir = np.array([store.direction[b] for b in parents])
        g_new = np.array([store.cost[b] for b in parents]) + chosen_cost[good] + \
            np.where((parent_dir != 0) & (parent_dir != dirs[good]), o.switch_cost, 0.0)
        return Children(parents, dirs[good], g_new, ends[good], poses[good], segs, level[good])

    def change_costs(self, owner: np.ndarray, curvature: np.ndarray, direction: np.ndarray) -> np.ndarray:
        """The steering-change cost (m) of motions starting at curvature ``curvature`` from nodes ``owner``.

        ``change_cost |kappa - kappa_parent| / gamma`` (:class:`SearchOptions`);
        nothing from the root or across a cusp (``direction`` differs from the node's).
        """
        if self.o.change_cost == 0.0 or not len(owner):
            return np.zeros(len(owner))
        store = self.store
        arrived = np.array([store.arrival_curvature(int(b)) for b in owner])
        same_way = np.array([store.direction[int(b)] for b in owner]) == direction
        change = np.where(np.isfinite(arrived) & same_way, np.abs(curvature - np.nan_to_num(arrived)), 0.0)
        return self.o.change_cost * change / self.q.gamma

    def add_child(self, c: Children, i: int) -> int:
        level = -1 if c.levels is None else int(c.levels[i])
        return self.store.add(c.ends[i], int(c.owner[i]), c.segs[i], float(c.direction[i]), float(c.g[i]), level)

    def goal_test(self, c: Children) -> SearchResult | None:
        """The cheapest child at the goal, if any: the answer."""
        goal_hit = self.at_goal(c.end_poses[:, self.gu], c.ends[:, 3:])
        if not goal_hit.any():
            return None
        hits = np.flatnonzero(goal_hit)
        for first in hits[np.argsort(c.g[hits], kind="stable")].tolist():  # the cheapest whose path passes
            answer = self.found("", self.store.path_to(self.q.start, self.add_child(c, first)))
            if answer is not None:
                return answer
        return None

    def fresh(self, c: Children) -> tuple[list[int], np.ndarray]:
        """Children whose bin is open and not reached more cheaply, and their heuristic; notes the closest."""
        self.keys = self.key_of(c.ends, c.levels)
        fresh = [i for i, k in enumerate(self.keys) if k not in self.closed and self.best_g.get(k, math.inf) > c.g[i]]
        if not fresh:
            return fresh, np.zeros(0)
        fresh_arr = np.array(fresh)
        unit_end = c.end_poses[fresh_arr, self.gu]
        h = self.heuristic(unit_end)
        kbest = int(np.argmin(h))
        if h[kbest] < self.tally.closest_distance:
            best = unit_end[kbest]
            self.tally.closest = (float(best[0]), float(best[1]), float(best[2]))
            self.tally.closest_distance = float(h[kbest])
        return fresh, h

    def try_dock(self, c: Children, fresh: list[int], h: np.ndarray) -> SearchResult | None:
        """A reversing dock shot (:func:`reverse_dock_shot`) from the best fresh child lined up in front of the dock.

        Lined up: the last trailer ahead of the dock within ``shot_range``,
        inside a cone widening by half the distance, within 45° of the dock's
        heading, its joints within 30°: where a reversing chain can steer from.
        """
        dock = self.dock
        if dock is None:
            return None
        last, joints = c.end_poses[fresh, -1], c.ends[fresh, 3:]
        ux, uy = -math.cos(dock.yaw), -math.sin(dock.yaw)
        along = (dock.x - last[:, 0]) * ux + (dock.y - last[:, 1]) * uy
        across = np.abs(-(dock.x - last[:, 0]) * uy + (dock.y - last[:, 1]) * ux)
        lined_up = ((along > 0.0) & (along <= self.shot_range) & (across <= 0.5 * along + 0.5)
                    & (np.abs(_wrap(last[:, 2] - dock.yaw)) <= math.radians(45.0))
                    & np.all(np.abs(joints) <= math.radians(30.0), axis=1))
        cand = np.flatnonzero(lined_up & np.isfinite(h))
        if not cand.size:
            return None
        i = fresh[int(cand[np.argmin(h[cand])])]  # the candidate the heuristic likes best
        self.tally.analytic_shots += 1
        rate: dict = {}
        if self.sigma is not None:  # the law's command rate-limited from the child's curvature, free at a cusp
            last, stands = c.segs[i][-1], bool(c.direction[i] > 0) and not self.q.continuous_at_cusps
            free = None
            if stands:
                free = reverse_dock_shot(self.q.vehicle, c.ends[i], dock, gamma=self.q.gamma, step=self.q.step,
                                         max_length=2.0 * self.shot_range, stop_unit=self.gu)
                self.charge(free)
            rate = dict(sharpness=self.sigma, curvature0=dock_start(free, float(last[3] if len(last) > 3 else last[0])))
        segs = reverse_dock_shot(self.q.vehicle, c.ends[i], dock, gamma=self.q.gamma, step=self.q.step,
                                 max_length=2.0 * self.shot_range, stop_unit=self.gu, **rate)
        self.charge(segs)
        if segs is None or not self.accept(c.ends[i], segs):
            return None
        return self.found(" (reversing dock shot)", self.store.path_to(self.q.start, self.add_child(c, i), segs))

    def push_children(self, c: Children, fresh: list[int], h: np.ndarray) -> None:
        """The fresh children with a finite heuristic into the open set, the best cost of their bins noted."""
        for i, hv in zip(fresh, h.tolist()):
            if not math.isfinite(hv):
                continue
            k = self.keys[i]
            self.best_g[k] = float(c.g[i])
            self.push(float(c.g[i]), hv, self.add_child(c, i), k)


def _search_once(q: _Query, o: SearchOptions) -> Steps:
    """One search at one primitive length (see :class:`Pass`), cut into batches.

    A generator, so that the pass is set up (its tally joins ``q.tallies``)
    when it first runs, not when it is made.
    """
    return (yield from Pass(q, o).steps())
