"""Deterministic search in the whole chain's state: Hybrid A* over (x, y, phi_0, theta_1..theta_n).

This is stage 2 of :func:`planner.pipeline.plan`, for what a tractor-only
planner cannot do: reversing a chain into a dock, passing rack ends that
trailers clip, and telling "no path at this resolution" from "not found".

Algorithm (Dolgov, Thrun, Montemerlo, Diebel, IJRR 29(5), 2010, extended to the chain)
--------------------------------------------------------------------------------------
* A node holds the continuous chain state. The closed set is keyed on the
  tractor pose binned at ``xy_resolution`` / ``yaw_resolution`` and on every
  joint angle binned at ``joint_resolution`` (coarse, so chains that differ
  only a little in their trailers do not prune each other).
* Expansions are constant-curvature tractor primitives of one length, at
  ``curvatures`` evenly spaced values in [-gamma_0m, gamma_0m], forward and
  (with ``allow_reverse``) reverse, simulated and checked together for a
  batch of nodes by :func:`planner.rollout.rollout`. In reverse the
  curvature limit guarantees nothing: the simulation decides. A passive
  trailer folds up in reverse within about a tongue length, so for one-
  trailer chains the reverse primitives instead steer the trailer at fixed
  trailer curvatures, the tractor's curvature coming from feedback on the
  joint angle (:func:`planner.rollout.steered_rollout`); longer chains keep
  constant-curvature reverse arcs.
* Two primitive lengths: a vehicle whose quarter length is at least 1.25
  times the default primitive is searched with primitives of that quarter
  (``coarse_fraction``, ``coarse_curvatures`` of them) and with the default
  length at once, the two passes interleaved batch by batch on a count of
  work (``coarse_share`` to the coarse pass; see :class:`ChainSearch`). The
  first path found is the answer; ``EXHAUSTED`` always comes from the fine pass.
* Cost: tractor arc length, times ``reverse_cost`` in reverse, times
  ``1 + steer_cost |kappa| / gamma_0m``, plus ``switch_cost`` per change of
  direction.
* Heuristic: ``heuristic_weight`` times the larger of (a) OMPL's Dubins or
  Reeds-Shepp distance of the goal unit to its goal at that unit's steady
  radius under gamma_0m (eq. (5) of Martínez et al., IEEE TCST 16(4), 2008), divided by the largest ratio of that
  unit's speed to the tractor's in steady turns (1 for on-axle hitches; off-
  axle hitches can exceed 1; transients are not bounded, so this part is
  approximately admissible). For a trailer goal with steered reverse
  primitives the radius is instead the steered trailer's smallest,
  1 / kappa_t,max: a trailer that may turn tighter forwards (a semitrailer
  at gamma_0m turns on the spot) makes this part inadmissible, but a zero
  radius would ignore the goal heading altogether, and the search found
  docks only with it. And (b) the obstacle-aware 2-D distance of the
  goal unit's body centre to its goal position, by Dijkstra over a grid of
  ``xy_resolution`` cells, computed once per query. For a tractor goal with
  a turning radius of at least 4 cells, also (c) a heading-aware distance of
  the tractor's pose on a lattice of arcs over cells and heading bins twice
  the closed set's (:func:`heading_distance`): in 5-6 m aisles a 4 m-radius tractor cannot
  turn round, which (a) and (b) each miss (issue 9's Nav2 warehouse: the
  search flooded an aisle's far end, 2-D-close to a goal it must enter from
  the other end). (c) orders the search only; it is not a bound. With a weight > 1 the
  search is not optimal (bounded suboptimality); it stays complete.
* Analytic expansion: from the best node of a batch within ``shot_range`` of
  the goal (every batch near the goal, every fifth at the edge of the range),
  OMPL's Dubins / Reeds-Shepp curve to the goal (for a trailer goal: to the
  tractor pose with the chain straight behind it) is simulated
  from that node's joint angles and accepted if the whole chain passes and
  the goal unit ends within the tolerances (for a dock, a trailer goal that
  the reversing dock shot serves, only every eighth such batch). For a
  one-trailer chain that may reverse, the best new child lined up in front of the goal (the trailer
  within 45° of the goal heading, inside a cone ahead of it) also tries a
  reversing dock shot (:func:`reverse_dock_shot`).
* Set-up shots (such a chain only): a dock shot works from a chain lined up
  in front of the bay, which a search from far away reaches late (issue 9's
  bay 5 from (20, 25): 1549 expansions). Every second batch, the best node
  tries a forward Dubins curve to each clear :func:`setup_poses` pose not
  yet reached (where a driver starts reversing in: pulled past the bay, the
  chain straight and square to it; ``SearchOptions.setups``), at most
  ``setup_tries`` times each; a curve the whole chain passes adds its end as
  an ordinary node, from which the search goes on (bay 5: 214 coarse
  expansions, 261 in all).
* A tractor goal in front of a bay (such a chain; the straight chain's
  trailer rear within a trailer width of an obstacle): a reversing dock ends
  with the chain bent, so the tractor cannot arrive square to the bay from a
  dock. The search docks the trailer (goal: the straight chain's trailer
  pose) alongside the direct search (``shunt_share`` of the work), then
  shunts: a forward Dubins curve onto the bay's axis ``shunts`` vehicle
  lengths out, and the dock controller straight back until the tractor is
  at its goal (:func:`_dock_then_shunt`; issue 9's ``--goal 41,38.1,-90``:
  570 expansions in all, 238 of them the docking's coarse ones). Without
  a shunt that passes, the direct search goes on alone, and it alone decides
  ``EXHAUSTED``.

Completeness for the resolution
-------------------------------
With finitely many primitives and bins the search terminates; an empty open
set means no path exists *at this resolution* (``EXHAUSTED``; a finer one may
still find a path). The 2-D Dijkstra only prunes what no unit placement can
reach: a cell is passable unless the distance field proves an obstacle
within the goal unit's inscribed radius of every point of the cell, so a
goal whose unit cannot get out (walled in) is answered at once.

What the claim rests on, check by check, against :func:`planner.verification.verify`
(which samples the path at the same node spacing, ``step``):

* obstacles: the rollout checks every ~cell with a margin that covers the
  motion between checked nodes (``obstacle_clearance + 0.75 spacing + 1 cm``).
  A primitive that only this margin rejects (no joint limit, no certain
  contact, no exact distance below the required clearance) is checked again
  at every node against each unit's own required clearance + 1e-9 m, where
  the child could still matter (not in the closed set, or at the goal), so
  the search never rejects a primitive that verification would pass;
* joint limits: 1e-3 rad inside each effective limit (against rounding
  differences from verification's own simulation);
* curvature: primitives keep |kappa| <= ``gamma``, which the pipeline sets to
  the stage-1 radius (``radius_margin`` / gamma_0m); part of the resolution;
* the closed set: a child is dropped when a cheaper node reached its bin
  (Hybrid A*), although its continuous state differs: part of the resolution;
* analytic and dock shots, the dock candidates' cone and the heuristic's
  weight only order the search or add paths; they never prune. The order
  still decides which continuous state stands for a bin, so ``EXHAUSTED`` is
  this search's answer at its resolution, not a proof: on the Nav2
  warehouse's query 4 the fine pass alone exhausts after 8,157 expansions
  with the heading-aware distance (23,342 without it found a path, and the
  coarse pass alongside finds one in 1,224).

Determinism: no randomness, ties broken by insertion order, passes
interleaved on counts; the same inputs give the same path in any process on
any machine, as long as neither the time budget nor ``max_expansions`` stops
the search first. A search stopped and resumed (:meth:`ChainSearch.run`)
makes the same expansions as one that ran through.
"""

from __future__ import annotations

import enum
import heapq
import math
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from .errors import ConfigError
from .kinematics import simulate, steady_curvatures
from .maps import OccupancyGrid
from .path import Pose, Segment, TractorPath, merge_pieces
from .rollout import (
    ChainModel,
    chain_model,
    check_chain,
    max_trailer_curvature,
    rollout,
    steered_rollout,
    trailer_steering,
    unit_poses,
)
from .vehicle import Vehicle

__all__ = [
    "ChainSearch",
    "GoalSpec",
    "Reachability",
    "SearchOptions",
    "SearchResult",
    "SearchStatus",
    "goal_heading_distance",
    "goal_reachability",
    "heading_distance",
    "passable_distance",
    "search_chain",
    "setup_poses",
    "straight_chain_tractor_pose",
]


# What a primitive (or a shot) costs beyond its simulated length, in metres of simulation: the
# per-batch cost of the heap, the bins and the heuristic. Measured on the Nav2 warehouse's queries 3
# and 4 (25 ms a batch of 2.89 m primitives, 8.8 ms of 0.78 m ones), so that the interleaving of two
# passes shares time as it shares this work.
_ROLLOUT_OVERHEAD = 1.0

_JOINT_MARGIN = 1e-3  # rad kept inside each effective joint limit, against rounding differences with verification


def _ranged(default, low=None, high=None, *, low_open: bool = False, high_open: bool = False, whole: bool = False):
    """A field whose range :class:`SearchOptions` checks with :mod:`planner.validate` (None too, if the default)."""
    return field(default=default, metadata={"range": (low, high, low_open, high_open, whole)})


@dataclass(frozen=True)
class SearchOptions:
    """Resolution and costs of the chain search (m, rad).

    Attributes
    ----------
    xy_resolution, yaw_resolution, joint_resolution : float
        Bins of the closed set: tractor position (m), heading (rad), every joint (rad).
    curvatures : int
        Number of primitive curvatures (odd, >= 3), evenly spaced in [-gamma_0m, gamma_0m].
    primitive_length : float or None
        Arc length of a primitive (m); default the larger of 1.1 cell
        diagonals and one heading bin at gamma_0m, rounded up to whole steps.
    reverse_cost, steer_cost, switch_cost : float
        Cost factors (see the module docstring); ``switch_cost`` in m.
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
        For a one-trailer chain, reverse primitives steer the trailer at
        ``curvatures`` evenly spaced trailer curvatures
        (:func:`planner.rollout.steered_rollout`) instead of holding a tractor curvature.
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
    """

    xy_resolution: float = _ranged(0.5, 0.0, low_open=True)
    yaw_resolution: float = _ranged(math.radians(7.5), 0.0, low_open=True)
    joint_resolution: float = _ranged(math.radians(15.0), 0.0, low_open=True)
    curvatures: int = _ranged(5, 3, whole=True)  # and odd: one straight primitive
    primitive_length: float | None = _ranged(None, 0.0, low_open=True)
    reverse_cost: float = _ranged(1.5, 1.0)
    steer_cost: float = _ranged(0.05, 0.0)
    switch_cost: float = _ranged(2.0, 0.0)
    heuristic_weight: float = _ranged(2.0, 1.0)
    batch: int = _ranged(8, 1, whole=True)
    shot_range: float | None = _ranged(None, 0.0, low_open=True)
    max_expansions: int | None = _ranged(None, 1, whole=True)
    steer_reverse: bool = True
    coarse_fraction: float = _ranged(0.25, 0.0)
    coarse_share: float = _ranged(0.9, 0.0, 1.0, low_open=True, high_open=True)
    coarse_curvatures: int = _ranged(7, 3, whole=True)  # and odd
    setups: tuple[tuple[float, float], ...] = ((0.0, 0.45), (0.0, 0.75), (0.0, 1.05),
                                               (0.25, 0.45), (0.25, 0.75), (0.25, 1.05))
    setup_tries: int = _ranged(10, 1, whole=True)
    shunts: tuple[float, ...] = (1.5, 2.0, 1.25, 1.0)
    shunt_share: float = _ranged(0.5, 0.0, 1.0, low_open=True, high_open=True)

    def __post_init__(self):
        from . import validate as val

        for f in fields(self):
            value, rule = getattr(self, f.name), f.metadata.get("range")
            if rule is None or (value is None and f.default is None):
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


def straight_chain_tractor_pose(vehicle: Vehicle, unit: int, pose: Pose) -> Pose:
    """The tractor pose that puts ``unit``'s axle at ``pose`` with every joint straight."""
    ahead = float(np.sum(vehicle.hitch_offsets[:unit] + vehicle.tongues[:unit]))
    return Pose(pose.x + ahead * math.cos(pose.yaw), pose.y + ahead * math.sin(pose.yaw), pose.yaw)


def setup_poses(vehicle: Vehicle, unit: int, pose: Pose, fractions) -> list[Pose]:
    """Tractor poses from which a driver reverses a chain into a bay: pulled past it, straight, square to it.

    ``pose`` is unit ``unit``'s goal in the bay, heading out of it. For each
    ``(depth, offset)`` in ``fractions`` (fractions of the vehicle's length
    L), the tractor stands ``depth L`` further out than the straight chain's
    tractor at the goal and ``offset L`` to either side, heading away from
    the bay's axis: the two poses (m, rad) per pair, left side first.

    Examples
    --------
    >>> from planner.vehicle import load_vehicle
    >>> [(round(p.x, 2), round(p.y, 2)) for p in setup_poses(load_vehicle("semitrailer"), 1,
    ...                                                       Pose(41.0, 45.4, -math.pi / 2), [(0.25, 0.6)])]
    [(50.9, 33.88), (31.1, 33.88)]
    """
    L = vehicle.total_length
    at = straight_chain_tractor_pose(vehicle, unit, pose)
    ca, sa = math.cos(pose.yaw), math.sin(pose.yaw)
    out = []
    for depth, offset in fractions:
        for side in (1.0, -1.0):
            out.append(Pose(at.x + depth * L * ca - side * offset * L * sa,
                            at.y + depth * L * sa + side * offset * L * ca,
                            float(_wrap(pose.yaw + side * math.pi / 2))))
    return out


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


# ---------------------------------------------------------------- heuristics


def _passable_cells(grid: OccupancyGrid, radius: float, f: int) -> np.ndarray:
    """Cells of ``f`` x ``f`` map cells (R, C) where some map cell may hold a point ``radius`` (m) from obstacles.

    The distance to the obstacle area of any point of a map cell is at most
    ``field - res / 2 + res * sqrt(2) / 2`` (a centre-to-centre field, see
    :meth:`OccupancyGrid.distance_field`), so a cell marked False is certainly blocked.
    """
    res = grid.resolution
    ok = grid.distance_field() - 0.5 * res + 0.5 * math.sqrt(2.0) * res >= radius
    R, C = -(-grid.rows // f), -(-grid.cols // f)
    pad = np.zeros((R * f, C * f), bool)
    pad[:grid.rows, :grid.cols] = ok
    return np.asarray(pad.reshape(R, f, C, f).any(axis=(1, 3)))


def passable_distance(grid: OccupancyGrid, goal_xy, radius: float, cell: float):
    """Obstacle-aware 2-D distance (m) to ``goal_xy`` of a point that keeps ``radius`` from obstacles.

    Dijkstra over 8-connected cells of side ``cell`` (a multiple of the map's
    cell). A coarse cell is passable when some map cell in it may hold a
    point at least ``radius`` from every obstacle: the distance to the
    obstacle area of any point of a map cell is at most
    ``field - res / 2 + res * sqrt(2) / 2`` (a centre-to-centre field, see
    :meth:`OccupancyGrid.distance_field`). So impassable cells are certainly
    blocked, and an infinite distance proves that no such point reaches the goal.

    Returns a function ``xy (N, 2) -> (N,)`` of lower bounds on the distance
    (m, the graph distance less one coarse diagonal; ``inf`` where unreachable).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    res = grid.resolution
    f = max(1, round(cell / res))
    coarse = _passable_cells(grid, radius, f)
    R, C = coarse.shape
    size = f * res
    ids = np.arange(R * C).reshape(R, C)
    rows, cols, weights = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        c0, c1 = max(0, -dc), C - max(0, dc)
        a = coarse[0:R - dr, c0:c1]
        b = coarse[dr:R, c0 + dc:c1 + dc]
        both = a & b
        rows.append(ids[0:R - dr, c0:c1][both])
        cols.append(ids[dr:R, c0 + dc:c1 + dc][both])
        weights.append(np.full(int(both.sum()), size * math.hypot(dr, dc)))
    graph = coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(R * C, R * C)).tocsr()
    rc = grid.world_to_cell(np.asarray(goal_xy, float).reshape(1, 2))[0] // f
    if not (0 <= rc[0] < R and 0 <= rc[1] < C) or not coarse[rc[0], rc[1]]:
        dist = np.full(R * C, np.inf)
    else:
        dist = dijkstra(graph, directed=False, indices=int(ids[rc[0], rc[1]]))
    dist = np.maximum(dist.reshape(R, C) - size * math.sqrt(2.0), 0.0)

    def lookup(xy: np.ndarray) -> np.ndarray:
        cells = grid.world_to_cell(np.asarray(xy, float).reshape(-1, 2)) // f
        inside = (cells[:, 0] >= 0) & (cells[:, 0] < R) & (cells[:, 1] >= 0) & (cells[:, 1] < C)
        out = np.full(len(cells), np.inf)
        out[inside] = dist[cells[inside, 0], cells[inside, 1]]
        return out

    return lookup


def heading_distance(grid: OccupancyGrid, vehicle: Vehicle, goal: Pose, radius: float, cell: float,
                     yaw_bins: int, allow_reverse: bool, reverse_cost: float = 1.0, max_nodes: int = 150_000):
    """Obstacle-aware distance (m) of the tractor's axle pose to ``goal``, heading included.

    The 2-D distance of :func:`passable_distance` ignores the heading: a
    tractor that must arrive heading down a 5 m aisle looks close to it from
    the aisle's far end, where it cannot turn round (a U-turn needs about
    ``2 radius`` plus its width). Here the tractor is a car on a lattice of
    ``cell`` squares and ``yaw_bins`` headings: arcs of radius ``radius`` (m)
    turning left or right by a whole number of bins, and a straight run, forward
    (and with ``allow_reverse``, reverse at ``reverse_cost`` per m). A node is
    passable when both end discs of the tractor's body (its inscribed radius,
    centred half a width in from either end) lie in cells that
    :func:`passable_distance`'s rule lets hold such a disc, so a node a clear
    pose rounds to is passable. Dijkstra runs back from the goal's node. On a
    map larger than ``max_nodes`` nodes the cells grow to fit.

    It is a lattice's distance, not a bound: rounding to cells can make it
    longer or shorter than the continuous one (less one coarse diagonal for the
    rounding of the end cells), and it only orders the search, never prunes.
    Returns a function ``poses (N, 3) -> (N,)`` (m); poses the lattice cannot
    link to the goal (its rounding, or truly cut off) get 0, so there the
    other parts of the heuristic decide alone.

    Examples
    --------
    >>> from planner.vehicle import load_vehicle
    >>> cells = np.full((60, 200), 100, dtype=np.int8); cells[10:50, :] = 0   # a 20 m x 4 m corridor
    >>> grid = OccupancyGrid(cells, 0.1)
    >>> d = heading_distance(grid, load_vehicle("tugger-train"), Pose(15.0, 3.0, 0.0), 4.0, 0.5, 48, False)
    >>> ahead, turned = d(np.array([[5.0, 3.0, 0.0], [5.0, 3.0, math.pi]]))
    >>> bool(8.0 < ahead <= 10.0), float(turned)   # 10 m less a cell diagonal; facing away, no U-turn fits
    (True, 0.0)
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    res = grid.resolution
    H = int(yaw_bins)
    # large maps get larger cells: the lattice's size (and time, ~1.6 us a node) stays bounded
    cell = max(cell, math.sqrt(grid.width_m * grid.height_m * H / max_nodes))
    f = max(1, round(cell / res))
    size = f * res
    body = vehicle.bodies[0]
    inscribed = min(body.half_width, body.half_length)
    coarse = _passable_cells(grid, inscribed, f)
    R, C = coarse.shape
    bin_w = 2.0 * math.pi / H
    # cell centres in the world and every node's heading
    rr, cc, hh = np.meshgrid(np.arange(R), np.arange(C), np.arange(H), indexing="ij")
    centre_rc = np.column_stack([rr.ravel() * f + 0.5 * (f - 1), cc.ravel() * f + 0.5 * (f - 1)])
    xy = grid.cell_to_world(centre_rc)
    yaw = hh.ravel() * bin_w
    N = R * C * H
    ends = (body.center_offset + (body.half_length - inscribed) * np.array([-1.0, 1.0])
            if body.half_length > inscribed else np.array([body.center_offset]))

    def clear(px, py, pyaw):
        good = np.ones(len(px), bool)
        for e in ends:
            rc = grid.world_to_cell(np.column_stack([px + e * np.cos(pyaw), py + e * np.sin(pyaw)])) // f
            inside = (rc[:, 0] >= 0) & (rc[:, 0] < R) & (rc[:, 1] >= 0) & (rc[:, 1] < C)
            hit = np.zeros(len(px), bool)
            hit[inside] = coarse[rc[inside, 0], rc[inside, 1]]
            good &= hit
        return good

    node_ok = clear(xy[:, 0], xy[:, 1], yaw)
    # primitives: a straight run of ~3 cells, and arcs turning by the bins closest to that length
    run = 3.0 * size
    turn_bins = max(1, round(run / radius / bin_w))
    arc = turn_bins * bin_w * radius
    prims = [(0.0, 0, run), (0.0, 0, size), (1.0 / radius, turn_bins, arc), (-1.0 / radius, -turn_bins, arc)]
    rows, cols, weights = [], [], []
    src = np.flatnonzero(node_ok)
    x0, y0, t0 = xy[src, 0], xy[src, 1], yaw[src]
    for direction, factor in ((1.0, 1.0), (-1.0, reverse_cost)) if allow_reverse else ((1.0, 1.0),):
        for k, db, length in prims:
            # the end node must be passable too; a primitive longer than a cell is checked at its middle
            ok_e = np.ones(len(src), bool)
            for frac in (0.5, 1.0) if length > size else (1.0,):
                s = direction * frac * length
                if k == 0.0:
                    px, py, pt = x0 + s * np.cos(t0), y0 + s * np.sin(t0), t0
                else:
                    pt = t0 + k * s
                    px = x0 + (np.sin(pt) - np.sin(t0)) / k
                    py = y0 - (np.cos(pt) - np.cos(t0)) / k
                if frac < 1.0:
                    ok_e &= clear(px, py, pt)
            rc = grid.world_to_cell(np.column_stack([px, py])) // f
            inside = (rc[:, 0] >= 0) & (rc[:, 0] < R) & (rc[:, 1] >= 0) & (rc[:, 1] < C)
            hb = (np.round(t0 / bin_w).astype(np.int64) + int(direction) * db) % H
            keep = ok_e & inside
            dst = (rc[keep, 0] * C + rc[keep, 1]) * H + hb[keep]
            keep_dst = node_ok[dst]
            rows.append(src[keep][keep_dst])
            cols.append(dst[keep_dst])
            weights.append(np.full(int(keep_dst.sum()), factor * length))
    # backwards from the goal: the graph transposed
    graph = coo_matrix((np.concatenate(weights), (np.concatenate(cols), np.concatenate(rows))),
                       shape=(N, N)).tocsr()
    # the goal's cell and its neighbours, within a heading bin: the lattice's steps cannot hit one node
    grc = grid.world_to_cell(np.array([[goal.x, goal.y]]))[0] // f
    gh = round(goal.yaw / bin_w)
    seeds = sorted({((int(grc[0]) + dr) * C + int(grc[1]) + dc) * H + (gh + dh) % H
                    for dr in (-1, 0, 1) for dc in (-1, 0, 1) for dh in (-1, 0, 1)
                    if 0 <= grc[0] + dr < R and 0 <= grc[1] + dc < C})
    seeds = [i for i in seeds if node_ok[i]]
    if not seeds:
        dist = np.full(N, np.inf)
    else:
        dist = dijkstra(graph, directed=True, indices=seeds, min_only=True)
    table = np.where(np.isfinite(dist), np.maximum(dist - size * math.sqrt(2.0), 0.0), 0.0).reshape(R, C, H)

    def lookup(poses: np.ndarray) -> np.ndarray:
        p = np.asarray(poses, float).reshape(-1, 3)
        cells = grid.world_to_cell(p[:, :2]) // f
        inside = (cells[:, 0] >= 0) & (cells[:, 0] < R) & (cells[:, 1] >= 0) & (cells[:, 1] < C)
        hb = np.round(p[:, 2] / bin_w).astype(np.int64) % H
        out = np.zeros(len(p))
        out[inside] = table[cells[inside, 0], cells[inside, 1], hb[inside]]
        return out

    return lookup


def _speed_ratio_bound(vehicle: Vehicle, unit: int, gamma: float) -> float:
    """Largest steady |v_unit / v_0| under |gamma_0| <= gamma (eqs. (2) and (5) of the paper)."""
    g = steady_curvatures(vehicle, gamma)
    ratio = 1.0
    for i in range(unit):
        gi = g[i] if math.isfinite(g[i]) else 1e6
        ratio *= math.sqrt(1.0 + (gi * vehicle.hitch_offsets[i]) ** 2)
    return ratio


# ------------------------------------------------------------- docking shot


def reverse_dock_shot(vehicle: Vehicle, state: np.ndarray, trailer_goal: Pose, *, gamma: float, step: float,
                      max_length: float, lookahead: float | None = None,
                      stop_unit: int = 1) -> tuple[Segment, ...] | None:
    """Reverse a one-trailer chain onto the line of ``trailer_goal`` by steering the trailer.

    The passive trailer is unstable in reverse, so an open-loop tractor curve
    from a slightly bent chain misses a dock. Here the trailer is steered
    instead, as a car driven backwards. A critically damped line follower,
    ``kappa_t = -(w^2 e + 2 w sin psi)`` with the trailer's lateral error e
    and heading error psi to the goal line and w = 1 / ``lookahead``
    (default 0.75 max(L_1f, 3 m)), gives the trailer a curvature, and
    :func:`planner.rollout.trailer_steering` the tractor curvature that
    holds it (clipped to |gamma_0| <= ``gamma``). It stops when unit
    ``stop_unit`` (0 the tractor, 1 the trailer) reaches its goal along the line.

    Each step is a constant-curvature tractor segment of length ``step``,
    integrated exactly (constant coefficients), so :func:`simulate` replays
    the returned segments as the controller saw them. Returns the segments,
    or None when it does not reach the goal within ``max_length`` m.
    """
    import cmath

    if vehicle.n_trailers != 1:
        return None
    lb, lf = float(vehicle.hitch_offsets[0]), float(vehicle.tongues[0])
    limit = float(vehicle.trailers[0].joint_limit)
    clip = min(0.6 * limit, math.radians(40.0))
    omega = 1.0 / (lookahead or 0.75 * max(lf, 3.0))
    x, y, phi, theta = (float(v) for v in state[:4])
    ux, uy = -math.cos(trailer_goal.yaw), -math.sin(trailer_goal.yaw)  # travel while reversing
    gx, gy = trailer_goal.x, trailer_goal.y
    # where the stopping unit's axle is on the line when the chain is straight at the goal
    ahead = lb + lf if stop_unit == 0 else 0.0
    sx, sy = gx - ahead * ux, gy - ahead * uy
    segs: list[Segment] = []
    h = float(step)
    for _ in range(int(max_length / h) + 1):
        phi1 = phi + theta
        hx, hy = x - lb * math.cos(phi), y - lb * math.sin(phi)
        px, py = hx - lf * math.cos(phi1), hy - lf * math.sin(phi1)
        qx, qy = (x, y) if stop_unit == 0 else (px, py)
        if (sx - qx) * ux + (sy - qy) * uy <= 0.5 * h:
            return tuple(segs) if segs else None
        # the trailer as a car driven backwards along the line: e' = sin(psi), psi' = kappa_t
        e = ux * (py - gy) - uy * (px - gx)
        psi = (phi1 + math.pi - math.atan2(uy, ux) + math.pi) % (2.0 * math.pi) - math.pi
        kappa_t = -(omega * omega * e + 2.0 * omega * math.sin(psi))
        k0 = float(trailer_steering(vehicle, theta, kappa_t, gamma, clip=clip))
        # one step of constant curvature, exact for constant coefficients (magnus_steps)
        a, b = -1.0, -k0
        alpha_s = h * (a - 1j * lb * b) / (2.0 * lf)
        beta_s = -0.5 * h * b
        mu2 = alpha_s.real ** 2 + alpha_s.imag ** 2 - beta_s * beta_s
        root = math.sqrt(abs(mu2))
        if root < 1e-6:
            cos_like, sin_over = (math.cosh(root) if mu2 >= 0 else math.cos(root)), 1.0 + mu2 / 6.0
        elif mu2 >= 0:
            cos_like, sin_over = math.cosh(root), math.sinh(root) / root
        else:
            cos_like, sin_over = math.cos(root), math.sin(root) / root
        pp = cos_like + 1j * beta_s * sin_over
        qq = alpha_s * sin_over
        z = cmath.exp(1j * theta)
        z = (pp * z + qq) / (qq.conjugate() * z + pp.conjugate())
        theta = math.atan2(z.imag, z.real)
        if abs(theta) > limit:
            return None
        dth = -k0 * h
        half = 0.5 * dth
        chord = -h * (math.sin(half) / half if abs(half) > 1e-12 else 1.0)
        x += chord * math.cos(phi + half)
        y += chord * math.sin(phi + half)
        phi += dth
        if segs and segs[-1].curvature == k0:
            segs[-1] = Segment(k0, -1, segs[-1].length + h)
        else:
            segs.append(Segment(k0, -1, h))
    return None


@dataclass(frozen=True)
class Reachability:
    """Whether the goal unit's body centre can reach its goal at all (a necessary condition).

    ``distance`` maps body-centre positions (N, 2) to lower bounds on the
    remaining travel (m, ``inf`` where cut off), for the search to reuse.
    """

    reachable: bool
    reason: str
    distance: Callable[[np.ndarray], np.ndarray]


def _unit_name(unit: int) -> str:
    return "tractor" if unit == 0 else f"trailer {unit}"


def goal_reachability(grid: OccupancyGrid, vehicle: Vehicle, start: Pose, start_joints, unit: int, goal: Pose,
                      cell: float) -> Reachability:
    """The 2-D necessary condition of :func:`search_chain`, computed once per query.

    Every collision-free placement of a unit keeps its body centre at least
    its inscribed radius (half its width) from every obstacle, so the centre
    moves within :func:`passable_distance`'s free cells; if those cut the
    start off from the goal no resolution can find a path.

    Examples
    --------
    >>> from planner.vehicle import load_vehicle
    >>> cells = np.zeros((100, 100), dtype=np.int8); cells[40:60, 40:60] = 100; cells[45:55, 45:55] = 0
    >>> grid = OccupancyGrid(cells, 0.1)
    >>> r = goal_reachability(grid, load_vehicle("auriga-alpha-like"), Pose(2, 2, 0), None, 0, Pose(5, 5, 0), 0.5)
    >>> r.reachable
    False
    """
    n = vehicle.n_trailers
    theta0 = np.zeros(n) if start_joints is None else np.asarray(start_joints, float).reshape(n)
    body = vehicle.bodies[unit]
    inscribed = min(body.half_width, body.half_length)
    lookup = _goal_distance(grid, vehicle, unit, goal, cell)
    now = unit_poses(vehicle, np.array([start.x, start.y, start.yaw]), theta0)[unit]
    if math.isfinite(float(lookup(_centres(body, now[None]))[0])):
        return Reachability(True, "", lookup)
    return Reachability(False, f"no path: the {_unit_name(unit)}'s body ({2 * inscribed:.2f} m wide) cannot get "
                        f"from its start to its goal at any resolution: obstacles cut them apart (2-D distance "
                        f"field at {cell:g} m cells)", lookup)


# -------------------------------------------------------------------- search


def search_chain(grid: OccupancyGrid, vehicle: Vehicle, start: Pose, start_joints, goal: GoalSpec, *,
                 gamma: float, allow_reverse: bool, step: float, options: SearchOptions = SearchOptions(),
                 remaining: Callable[[], float] | None = None, **context) -> SearchResult:
    """Search a tractor path in the chain's state, in one go (module docstring).

    ``ChainSearch(...).run(options.max_expansions, remaining)``: the
    parameters are those of :class:`ChainSearch`, and ``remaining`` those of
    :meth:`ChainSearch.run`.
    """
    return ChainSearch(grid, vehicle, start, start_joints, goal, gamma=gamma, allow_reverse=allow_reverse,
                       step=step, options=options, **context).run(options.max_expansions, remaining)


class ChainSearch:
    """A search in the chain's state that can stop and go on where it stopped (module docstring).

    Deterministic: the expansions it makes do not depend on how its work is
    cut into :meth:`run` calls, so a run bound by a count (a probe) and a
    later run with more give the same path as one long run.

    With ``options.primitive_length`` None, a long vehicle is searched at
    two primitive lengths at once: primitives of a quarter of its length
    (``SearchOptions.coarse_fraction``), since a 16.5 m semitrailer that
    docks in 30 m of travel needs some 30 levels of 1.06 m primitives but
    only 8 of 4.1 m ones, and the default length. Measured on the eight
    yard bays (search alone): 5 of 8 within 6000 expansions at 1.06 m, 7 of
    8 within 3000 at a sixth (2.75 m, ~190 expansions each but one) and at
    a quarter (~75 each but one); on the warehouse tugger's 4 queries, 2 of
    4 within 1500 at 0.78 m, 4 of 4 within 360 at a sixth and within 190 at
    a quarter. But which length fits a narrow place is a matter of
    discretisation (the Nav2 warehouse's query 0: 838 expansions at
    0.78 m, none found in 7,500 at 2.89 m), so the two passes run
    interleaved, batch by batch, the coarse one given ``coarse_share`` (0.9)
    of the work while both run: simulated metres of primitives and shots,
    plus about a metre per primitive and shot for the rest of an expansion
    (measured: the passes then share the time roughly as they share the
    work, 85-91 % to the coarse pass on the yard bays and the Nav2
    warehouse). Work is a count, not the clock, so the interleaving is the
    same on any machine. With 0.75 the fine pass cost the bays' docking
    twice the time for nothing; the queries it alone solves still get a
    tenth of the work from the start, where the passes one after the other
    left them what the coarse pass left of the budget. The first path found
    is the answer; the coarse pass exhausting leaves the fine one alone,
    and the fine one exhausting ends the search: ``EXHAUSTED`` always
    speaks of the fine resolution. The coarse pass expands ``coarse_curvatures``
    curvatures (7: with 5, its 21 and 42 degree heading steps missed the
    Nav2 warehouse's U-turns round rack ends). The counters add both passes.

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
        gamma_0m (1/m): primitives keep |kappa| <= gamma.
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
    """

    def __init__(self, grid: OccupancyGrid, vehicle: Vehicle, start: Pose, start_joints, goal: GoalSpec, *,
                 gamma: float, allow_reverse: bool, step: float, options: SearchOptions = SearchOptions(),
                 world=None, shot_radius: float | None = None, obstacle_clearance: float | Sequence[float] = 0.0,
                 unit_clearance: float = 0.0, clock: Callable[[], float] | None = None,
                 model: ChainModel | None = None, distance_to_goal: Callable[[np.ndarray], np.ndarray] | None = None,
                 heading_to_goal: Callable[[np.ndarray], np.ndarray] | None = None):
        import time

        if world is None:  # undecided bounds would fail: a "no" must not come from the cheap bound alone
            from .collision import ObstacleWorld

            world = ObstacleWorld.of(grid)
        n = vehicle.n_trailers
        self._query = _Query(
            grid, vehicle, start,
            np.zeros(n) if start_joints is None else np.asarray(start_joints, float).reshape(n), goal,
            gamma=gamma, allow_reverse=allow_reverse, step=step, world=world, shot_radius=shot_radius,
            obstacle_clearance=np.broadcast_to(np.asarray(obstacle_clearance, float), (vehicle.n_units,)),
            unit_clearance=unit_clearance, model=model or chain_model(vehicle, grid.resolution),
            distance_to_goal=distance_to_goal or _goal_distance(grid, vehicle, goal.unit, goal.pose,
                                                                options.xy_resolution),
            heading_to_goal=None if not _heading_pays(goal.unit, gamma, options) else (
                heading_to_goal or goal_heading_distance(grid, vehicle, goal, gamma=gamma,
                                                         allow_reverse=allow_reverse, options=options)),
            tallies=[])
        self._clock = clock or time.perf_counter
        self._resolution = options.resolution_text()
        self._steps = _all_steps(self._query, options)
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
    if query.goal.unit == 0 and n == 1 and query.allow_reverse and options.steer_reverse and options.shunts \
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


def goal_heading_distance(grid: OccupancyGrid, vehicle: Vehicle, goal: GoalSpec, *, gamma: float,
                          allow_reverse: bool, options: SearchOptions = SearchOptions()):
    """:func:`heading_distance` as :func:`search_chain` uses it for this goal, or None where it does not.

    For a caller that searches one query more than once (a probe, then the
    full search) and passes it as ``heading_to_goal``.
    """
    if not _heading_pays(goal.unit, gamma, options):
        return None
    # twice the closed set's cells and bins: a guide, 8 times cheaper than at the search's resolution
    # (~0.06 s on the Nav2 warehouse), and measured no worse in expansions on the tugger's queries
    return heading_distance(grid, vehicle, goal.pose, 1.0 / gamma, 2.0 * options.xy_resolution,
                            max(4, round(math.pi / options.yaw_resolution)), allow_reverse, options.reverse_cost)


def _heading_pays(unit: int, gamma: float, o: SearchOptions) -> bool:
    """Whether :func:`heading_distance` orders this search: a tractor goal, and a turning radius of 4 cells or more.

    With a tighter radius a U-turn fits in a few cells and the lattice's
    rounding dominates its distances (measured: on the AGV maps, r = 1.6 m at
    0.5 m cells, the depot's queries took 4-8 times the expansions with it).
    Cells are the closed set's ``xy_resolution``.
    """
    return unit == 0 and 1.0 / gamma >= 4.0 * o.xy_resolution


def _goal_distance(grid: OccupancyGrid, vehicle: Vehicle, unit: int, goal: Pose, cell: float):
    """:func:`passable_distance` to the goal of ``unit``'s body centre, for a body that fits its inscribed disc."""
    body = vehicle.bodies[unit]
    return passable_distance(grid, _centres(body, goal.as_array()[None])[0], min(body.half_width, body.half_length),
                             cell)


def _check_spacing(q: _Query) -> tuple[int, np.ndarray]:
    """Obstacles are checked every ~cell: that node stride, and the per-unit margin (m) covering the motion between."""
    every = max(1, math.floor(q.grid.resolution / q.step + 1e-9))
    return every, q.obstacle_clearance + 0.75 * every * q.step + 0.01


def _trailer_backs_onto_something(grid: OccupancyGrid, vehicle: Vehicle, tractor: Pose) -> bool:
    """Whether the trailer's rear, the chain straight behind ``tractor``, is within a trailer width of an obstacle.

    That is a tractor goal in front of a bay or a dock, where the trailer must reverse in.
    """
    axle = unit_poses(vehicle, tractor.as_array(), np.zeros(1))[1]
    body = vehicle.bodies[1]
    back = body.center_offset - body.half_length
    rear = axle[:2] + back * np.array([math.cos(axle[2]), math.sin(axle[2])])
    return bool(grid.distance_at(rear[None])[0] < 2.0 * body.half_width)


def _drives_clear(q: _Query, traj) -> tuple[bool, int]:
    """Whether the whole chain passes the search's checks along a simulated trajectory, and the exact-check count.

    The checks of a rollout (:func:`check_chain` at the search's sub-sampling
    margin, the exact second check at each unit's required clearance), for the
    curves the search adds whole: analytic and dock shots, set-ups, shunts.
    """
    every, margin = _check_spacing(q)
    fail, exact = check_chain(q.model, q.grid, q.world, traj.poses[None, 1:], traj.joint_angles[None, 1:],
                              obstacle_margin=margin, joint_margin=_JOINT_MARGIN, unit_clearance=q.unit_clearance,
                              every=every, required_clearance=q.obstacle_clearance)
    return bool(fail[0] == len(traj.s) - 1), exact


def _dock_then_shunt(q: _Query, o: SearchOptions) -> Steps:
    """A tractor goal in front of a bay: dock the trailer, pull forward onto the bay's axis, reverse straight back.

    A reversing dock ends with the chain bent (the trailer is steered by the
    joint), so a tractor goal, which wants the tractor square to the bay,
    is first searched as the trailer's goal with the chain straight,
    alongside the direct search (``shunt_share`` of the work). From the docked
    chain the tractor drives a forward Dubins curve to the bay's axis
    ``d`` vehicle lengths out (``d`` in ``shunts``; the trailer straightens
    behind it), then reverses along the axis with the dock controller until
    the tractor is at its goal, as a driver shunts. Returns FOUND with the
    whole path, or why not.
    """
    from .planning import CurveMetric

    vehicle, goal, step = q.vehicle, q.goal, q.step
    tg = goal.pose
    trailer = unit_poses(vehicle, tg.as_array(), np.zeros(1))[1]
    dock = Pose(float(trailer[0]), float(trailer[1]), float(trailer[2]))
    sub_q = replace(q, goal=GoalSpec(1, dock, goal.position_tolerance, goal.heading_tolerance),
                    distance_to_goal=_goal_distance(q.grid, vehicle, 1, dock, o.xy_resolution), heading_to_goal=None)
    sub = yield from _two_passes(sub_q, o)
    if sub.status is not SearchStatus.FOUND or sub.path is None:
        return replace(sub, path=None)
    tally = _Tally()
    q.tallies.append(tally)
    metric = CurveMetric(q.shot_radius or 1.0 / q.gamma, False)
    docked = simulate(vehicle, sub.path, step=step, initial_joint_angles=q.start_joints)
    here = Pose(*(float(v) for v in docked.poses[-1, 0]))
    length = vehicle.total_length
    for d in o.shunts:
        out = Pose(tg.x + d * length * math.cos(tg.yaw), tg.y + d * length * math.sin(tg.yaw), tg.yaw)
        forward = metric.segments(here, out)
        if not forward:
            continue
        pulled = simulate(vehicle, TractorPath(here, forward), step=step,
                          initial_joint_angles=docked.joint_angles[-1])
        back = reverse_dock_shot(vehicle, np.concatenate([pulled.poses[-1, 0], pulled.joint_angles[-1]]), dock,
                                 gamma=q.gamma, step=step, max_length=2.0 * (d + 1.0) * length, stop_unit=0)
        if back is None:
            continue
        traj = simulate(vehicle, TractorPath(here, tuple(forward) + back), step=step,
                        initial_joint_angles=docked.joint_angles[-1])
        end = traj.poses[-1, 0]
        if (math.hypot(end[0] - tg.x, end[1] - tg.y) > goal.position_tolerance
                or abs(float(_wrap(end[2] - tg.yaw))) > goal.heading_tolerance
                or (goal.align_tolerance is not None
                    and float(np.max(np.abs(traj.joint_angles[-1]))) > goal.align_tolerance)):
            continue
        clear, ex = _drives_clear(q, traj)
        tally.exact_checks += ex
        tally.analytic_shots += 1
        if clear:
            path = TractorPath.from_pieces(q.start, [(s.curvature, s.direction, s.length) for s in
                                                     sub.path.segments + tuple(forward) + back])
            return replace(sub, path=path, reason=f"{sub.reason}: the trailer docked, then a shunt {d:g} vehicle "
                                                  "lengths forward onto the bay's axis and straight back")
    return replace(sub, status=SearchStatus.EXPANSION_LIMIT, path=None,
                   reason=f"{sub.reason}, but no shunt brought the tractor to its goal")


def _centres(body, poses: np.ndarray) -> np.ndarray:
    """Body centres (N, 2) of one unit at its axle poses (N, 3) (m)."""
    return poses[:, :2] + body.center_offset * np.stack([np.cos(poses[:, 2]), np.sin(poses[:, 2])], -1)


def _fine_primitive_length(o: SearchOptions, gamma: float) -> float:
    """The default primitive length (m): 1.1 cell diagonals or one heading bin at gamma, the larger."""
    return o.primitive_length or max(1.1 * math.sqrt(2.0) * o.xy_resolution, o.yaw_resolution / gamma)


def _search_once(q: _Query, o: SearchOptions) -> Steps:
    """One search at one primitive length (see :class:`ChainSearch`), cut into batches."""
    from .planning import CurveMetric

    grid, vehicle, start, goal, model, world, step = q.grid, q.vehicle, q.start, q.goal, q.model, q.world, q.step
    gamma, allow_reverse, unit_clearance = q.gamma, q.allow_reverse, q.unit_clearance
    tally = _Tally()
    q.tallies.append(tally)
    n = vehicle.n_trailers
    res_text = o.resolution_text()
    theta0 = q.start_joints
    gu = int(goal.unit)
    gpose = goal.pose
    K = max(1, math.ceil(_fine_primitive_length(o, gamma) / step - 1e-9))
    length = K * step
    # obstacles are checked every ~cell; the margin covers a body point's motion in between
    every, margin = _check_spacing(q)
    required = q.obstacle_clearance
    joint_margin = _JOINT_MARGIN
    kappas = np.linspace(-gamma, gamma, o.curvatures)
    # reversing a single trailer: primitives steer the trailer (stable), not the tractor (it jack-knifes)
    steered = allow_reverse and n == 1 and o.steer_reverse
    dirs = (1.0, -1.0) if allow_reverse and not steered else (1.0,)
    prim_k = np.concatenate([kappas for _ in dirs])
    prim_d = np.repeat(np.array(dirs), len(kappas))
    n_prim = len(prim_k)
    prim_cost = length * np.where(prim_d < 0, o.reverse_cost, 1.0) * (1.0 + o.steer_cost * np.abs(prim_k) / gamma)
    if steered:
        kt_max = max_trailer_curvature(vehicle)
        steer_kt = np.linspace(-kt_max, kt_max, o.curvatures)
        steer_cost = length * o.reverse_cost * (1.0 + o.steer_cost * np.abs(steer_kt) / kt_max)
    else:
        steer_kt = np.zeros(0)
        steer_cost = np.zeros(0)
    n_steer = len(steer_kt)

    expansions = rollouts = shots = exact_checks = batches = 0
    work = 0.0  # simulated primitive length and overhead (m): what the interleaving of passes balances

    closest: list[Any] = [math.inf, None]  # the best heuristic so far and the goal unit's pose there

    def sync() -> None:
        tally.expansions, tally.rollouts, tally.analytic_shots, tally.exact_checks = \
            expansions, rollouts, shots, exact_checks
        tally.work = work
        if closest[1] is not None:
            c = closest[1]
            tally.closest, tally.closest_distance = (float(c[0]), float(c[1]), float(c[2])), float(closest[0])

    def done(status, reason, path=None):
        sync()
        return SearchResult(status, path, reason, expansions, rollouts, shots, exact_checks, 0.0, res_text,
                            tally.closest, tally.closest_distance)

    # --- heuristics, once per query
    body = vehicle.bodies[gu]
    inscribed = min(body.half_width, body.half_length)
    dijkstra = q.distance_to_goal

    g_unit = steady_curvatures(vehicle, gamma)[gu]
    unit_radius = 1.0 / g_unit if (math.isfinite(g_unit) and g_unit > 0) else 0.05
    if gu > 0 and allow_reverse and n == 1 and o.steer_reverse:
        # a reversing trailer is steered at |kappa_t| <= kt_max: arriving reversed needs that radius
        unit_radius = max(unit_radius, 1.0 / max_trailer_curvature(vehicle))
    metric = CurveMetric(max(unit_radius, 0.05), allow_reverse)
    scale = _speed_ratio_bound(vehicle, gu, gamma)
    shot_metric = CurveMetric(q.shot_radius or 1.0 / gamma, allow_reverse)
    shot_target = straight_chain_tractor_pose(vehicle, gu, gpose)
    shot_range = o.shot_range if o.shot_range is not None else 3.0 * vehicle.total_length + 10.0
    # the last trailer's pose with the chain straight at the goal: what a reversing dock steers for
    dock = None
    if allow_reverse and n == 1:
        ahead = float(np.sum(vehicle.hitch_offsets[:gu] + vehicle.tongues[:gu]))
        tractor_goal = Pose(gpose.x + ahead * math.cos(gpose.yaw), gpose.y + ahead * math.sin(gpose.yaw), gpose.yaw)
        behind = float(vehicle.hitch_offsets[0] + vehicle.tongues[0])
        dock = Pose(tractor_goal.x - behind * math.cos(gpose.yaw), tractor_goal.y - behind * math.sin(gpose.yaw),
                    gpose.yaw)

    def dock_candidates(last: np.ndarray, joints: np.ndarray) -> np.ndarray:
        """Chains roughly lined up in front of the dock, in the cone a reversing trailer steers from.

        ``last`` (N, 3) the last trailer's poses, ``joints`` (N, n).
        """
        assert dock is not None
        ux, uy = -math.cos(dock.yaw), -math.sin(dock.yaw)
        along = (dock.x - last[:, 0]) * ux + (dock.y - last[:, 1]) * uy
        across = np.abs(-(dock.x - last[:, 0]) * uy + (dock.y - last[:, 1]) * ux)
        return ((along > 0.0) & (along <= shot_range) & (across <= 0.5 * along + 0.5)
                & (np.abs(_wrap(last[:, 2] - dock.yaw)) <= math.radians(45.0))
                & (np.abs(joints[:, -1]) <= math.radians(30.0)))

    # set-up shots: forward curves to where a driver would start reversing into the bay; the
    # straight chain there must be clear (checked once, at the clearance verification requires)
    setups: list[Pose] = []
    if dock is not None and o.setups:
        cands = setup_poses(vehicle, gu, gpose, o.setups)
        st = np.array([[c.x, c.y, c.yaw] + [0.0] * n for c in cands])
        fail, _ = check_chain(model, grid, world, unit_poses(vehicle, st[:, :3], st[:, 3:])[:, None],
                              st[:, None, 3:], obstacle_margin=required, joint_margin=joint_margin,
                              unit_clearance=unit_clearance)
        setups = [c for c, f in zip(cands, fail) if f == 1]
    setup_tries = [0] * len(setups)
    setup_metric = CurveMetric(q.shot_radius or 1.0 / gamma, False)

    yaw_bins = max(1, round(2 * math.pi / o.yaw_resolution))
    lattice = q.heading_to_goal if gu == 0 else None

    def heuristic(poses_u: np.ndarray) -> np.ndarray:
        h = np.maximum(metric.distances(poses_u, gpose) / scale, dijkstra(_centres(body, poses_u)))
        if lattice is not None:
            h = np.where(np.isfinite(h), np.maximum(h, lattice(poses_u)), h)
        return o.heuristic_weight * h

    def at_goal(poses_u: np.ndarray, joints: np.ndarray) -> np.ndarray:
        ok = (np.hypot(poses_u[:, 0] - gpose.x, poses_u[:, 1] - gpose.y) <= goal.position_tolerance) \
            & (np.abs(_wrap(poses_u[:, 2] - gpose.yaw)) <= goal.heading_tolerance)
        if goal.align_tolerance is not None and n:
            ok &= np.all(np.abs(joints) <= goal.align_tolerance, axis=1)
        return ok

    root_state = np.concatenate([[start.x, start.y, start.yaw], theta0])
    root_poses = unit_poses(vehicle, root_state[None, :3], root_state[None, 3:])[0]
    h0 = heuristic(root_poses[None, gu])[0]
    if not math.isfinite(h0):
        return done(SearchStatus.UNREACHABLE,
                    f"no path: the {_unit_name(gu)} cannot reach its goal even as a "
                    f"{2 * inscribed:.2f} m disc (obstacle-aware 2-D distance at {o.xy_resolution:g} m cells)")
    if at_goal(root_poses[None, gu], theta0[None])[0]:
        return done(SearchStatus.FOUND, "the start is already at the goal",
                    TractorPath(start, (Segment(0.0, 1, 0.0),)))

    # node storage: parallel arrays grown in chunks would be faster; lists keep it simple
    states = [root_state]
    parent = [-1]
    motion: list[tuple] = [()]  # the tractor segments (curvature, direction, length) that led to each node
    node_dir = [0.0]
    g_cost = [0.0]

    def key_of(st: np.ndarray):
        xb = np.floor(st[:, 0] / o.xy_resolution).astype(np.int64)
        yb = np.floor(st[:, 1] / o.xy_resolution).astype(np.int64)
        hb = np.floor(np.mod(st[:, 2], 2 * math.pi) / (2 * math.pi) * yaw_bins).astype(np.int64) % yaw_bins
        jb = np.floor(st[:, 3:] / o.joint_resolution).astype(np.int64)
        return [tuple(row) for row in np.column_stack([xb, yb, hb, jb]).tolist()]

    root_key = key_of(root_state[None])[0]
    best_g = {root_key: 0.0}
    closed: set = set()
    heap = [(h0, 0, 0, root_key)]
    seq = 1

    def path_to(node: int, extra=()) -> TractorPath:
        segs = []
        while node > 0:
            segs.extend(reversed(motion[node]))
            node = parent[node]
        segs.reverse()
        segs.extend((s.curvature, s.direction, s.length) for s in extra)
        return TractorPath.from_pieces(start, segs)

    def charge(segs) -> None:
        """A shot's work: the curve it simulates (m), and the overhead of one primitive."""
        nonlocal work
        work += _ROLLOUT_OVERHEAD + (sum(sg.length for sg in segs) if segs else 0.0)

    def try_shot(node: int):
        st = states[node]
        segs = shot_metric.segments(Pose(float(st[0]), float(st[1]), float(st[2])), shot_target)
        charge(segs)
        if not segs:
            return None
        return _accept(st, segs)

    def _accept(st, segs):
        traj = simulate(vehicle, TractorPath(Pose(float(st[0]), float(st[1]), float(st[2])), segs), step=step,
                        initial_joint_angles=st[3:])
        if not at_goal(traj.poses[-1:, gu], traj.joint_angles[-1:])[0]:
            return None
        clear, ex = _drives_clear(q, traj)
        nonlocal exact_checks
        exact_checks += ex
        return segs if clear else None

    def add_node(state: np.ndarray, from_node: int, segs: tuple, direction: float, g: float) -> int:
        states.append(state)
        parent.append(from_node)
        motion.append(segs)
        node_dir.append(direction)
        g_cost.append(g)
        return len(states) - 1

    def worth(ends: np.ndarray) -> np.ndarray:
        # a primitive that failed only on the sub-sampling margin is checked again exactly
        # only where its child could matter: not in the closed set, or at the goal
        open_ = np.array([k not in closed for k in key_of(ends)], bool)
        return open_ | at_goal(unit_poses(vehicle, ends[:, :3], ends[:, 3:])[:, gu], ends[:, 3:])

    def setup_shots(node: int, seq: int) -> int:
        """Forward Dubins curves from ``node`` to every set-up pose not yet reached; those that pass are nodes."""
        nonlocal shots, exact_checks
        st = states[node]
        here = Pose(float(st[0]), float(st[1]), float(st[2]))
        for j in [j for j, t in enumerate(setup_tries) if 0 <= t < o.setup_tries]:
            setup_tries[j] += 1
            shots += 1
            segs = setup_metric.segments(here, setups[j])
            charge(segs)
            if not segs:
                continue
            traj = simulate(vehicle, TractorPath(here, segs), step=step, initial_joint_angles=st[3:])
            clear, ex = _drives_clear(q, traj)
            exact_checks += ex
            if not clear:
                continue
            setup_tries[j] = -1  # reached: the search goes on from there
            end = np.concatenate([traj.poses[-1, 0], traj.joint_angles[-1]])
            k = key_of(end[None])[0]
            g = g_cost[node] + sum(sg.length * (1.0 + o.steer_cost * abs(sg.curvature) / gamma) for sg in segs) \
                + (o.switch_cost if node_dir[node] < 0 else 0.0)
            hv = float(heuristic(traj.poses[-1:, gu])[0])
            if k in closed or best_g.get(k, math.inf) <= g or not math.isfinite(hv):
                continue
            best_g[k] = g
            child = add_node(end, node, tuple((sg.curvature, sg.direction, sg.length) for sg in segs), 1.0, g)
            heapq.heappush(heap, (g + hv, seq, child, k))
            seq += 1
        return seq

    while heap:
        sync()
        yield  # the caller may stop here (ChainSearch.run)
        batch: list[int] = []
        while heap and len(batch) < o.batch:
            _f, _, node, key = heapq.heappop(heap)
            if key in closed:
                continue
            closed.add(key)
            batch.append(node)
        if not batch:
            break
        expansions += len(batch)
        # analytic shot from the batch's best node when it is near
        best = batch[0]
        sb = states[best]
        batches += 1
        to_goal = shot_metric.distances(sb[None, :3], shot_target)[0]
        # shots cost ~4 ms each: every batch near the goal, every fifth at the edge of the range
        # a trailer goal that a reversing dock shot serves: an open-loop curve to it arrives
        # reversing and jack-knifes (in the yard bays not one of ~400 per query passed), so only
        # every eighth batch still tries one, for goals a forward arrival can reach
        thin = 8 if (dock is not None and gu > 0) else 1
        if (to_goal <= shot_range and batches % (1 + int(4.0 * to_goal / shot_range)) == 0
                and batches % thin == 0):
            shots += 1
            segs = try_shot(best)
            if segs is not None:
                return done(SearchStatus.FOUND, f"found after {expansions} expansions of {length:.2f} m "
                            "primitives (analytic shot)", path_to(best, segs))
        if setups and batches % 2 == 0:
            seq = setup_shots(best, seq)
        src = np.array([states[b] for b in batch])
        B = len(batch)
        work += B * (n_prim + n_steer) * (length + _ROLLOUT_OVERHEAD)
        out = rollout(model, grid, np.repeat(src, n_prim, axis=0), np.tile(prim_k, B), np.tile(prim_d, B),
                      length, step, world=world, obstacle_margin=margin, joint_margin=joint_margin,
                      unit_clearance=unit_clearance, check_every=every, required_clearance=required,
                      recheck=worth)
        rollouts += B * n_prim
        exact_checks += out.exact_checks
        ok_all, end_all, poses_all = out.ok, out.end, out.end_poses
        owner_all = np.repeat(np.arange(B), n_prim)
        dir_all = np.tile(prim_d, B)
        cost_all = np.tile(prim_cost, B)
        segs_all: list = [((float(k), int(d), length),) for k, d in zip(np.tile(prim_k, B), dir_all)]
        if n_steer:
            sout, curv = steered_rollout(model, grid, np.repeat(src, n_steer, axis=0), np.tile(steer_kt, B),
                                         length, step, gamma, world=world, obstacle_margin=margin,
                                         joint_margin=joint_margin, unit_clearance=unit_clearance,
                                         check_every=every, required_clearance=required, recheck=worth)
            rollouts += B * n_steer
            exact_checks += sout.exact_checks
            ok_all = np.concatenate([ok_all, sout.ok])
            end_all = np.concatenate([end_all, sout.end])
            poses_all = np.concatenate([poses_all, sout.end_poses])
            owner_all = np.concatenate([owner_all, np.repeat(np.arange(B), n_steer)])
            dir_all = np.concatenate([dir_all, np.full(B * n_steer, -1.0)])
            cost_all = np.concatenate([cost_all, np.tile(steer_cost, B)])
            hstep = length / curv.shape[1]
            for row in curv:
                segs_all.append(tuple(tuple(p) for p in merge_pieces((c, -1, hstep) for c in row.tolist())))
        good = np.flatnonzero(ok_all)
        if not good.size:
            continue
        owner = np.array(batch)[owner_all[good]]
        dirs_good = dir_all[good]
        parent_dir = np.array([node_dir[b] for b in owner])
        g_new = np.array([g_cost[b] for b in owner]) + cost_all[good] + \
            np.where((parent_dir != 0) & (parent_dir != dirs_good), o.switch_cost, 0.0)
        ends = end_all[good]
        unit_end = poses_all[good, gu]
        goal_hit = at_goal(unit_end, ends[:, 3:])
        if goal_hit.any():
            first = int(np.flatnonzero(goal_hit)[np.argmin(g_new[goal_hit])])
            child = add_node(ends[first], int(owner[first]), segs_all[good[first]], float(dirs_good[first]),
                             float(g_new[first]))
            return done(SearchStatus.FOUND, f"found after {expansions} expansions of {length:.2f} m primitives",
                        path_to(child))
        keys = key_of(ends)
        fresh = [i for i, k in enumerate(keys) if k not in closed and best_g.get(k, math.inf) > g_new[i]]
        if not fresh:
            continue
        fresh_arr = np.array(fresh)
        h = heuristic(unit_end[fresh_arr])
        kbest = int(np.argmin(h))
        if h[kbest] < closest[0]:
            closest[0], closest[1] = float(h[kbest]), unit_end[fresh_arr[kbest]]
        if dock is not None:
            cand = np.flatnonzero(dock_candidates(poses_all[good[fresh_arr], -1], ends[fresh_arr, 3:])
                                  & np.isfinite(h))
            if cand.size:
                # the candidate child the heuristic likes best
                c = int(cand[np.argmin(h[cand])])
                i = fresh[c]
                shots += 1
                segs = reverse_dock_shot(vehicle, ends[i], dock, gamma=gamma, step=step,
                                         max_length=2.0 * shot_range, stop_unit=gu)
                charge(segs)
                if segs is not None and _accept(ends[i], segs) is not None:
                    child = add_node(ends[i], int(owner[i]), segs_all[good[i]], float(dirs_good[i]), float(g_new[i]))
                    return done(SearchStatus.FOUND, f"found after {expansions} expansions of {length:.2f} m "
                                "primitives (reversing dock shot)",
                                path_to(child, segs))
        for i, hv in zip(fresh, h.tolist()):
            if not math.isfinite(hv):
                continue
            k = keys[i]
            best_g[k] = float(g_new[i])
            child = add_node(ends[i], int(owner[i]), segs_all[good[i]], float(dirs_good[i]), float(g_new[i]))
            heapq.heappush(heap, (float(g_new[i]) + hv, seq, child, k))
            seq += 1
    return done(SearchStatus.EXHAUSTED, f"no path at {res_text}: the search exhausted every reachable "
                f"state after {expansions} expansions")
