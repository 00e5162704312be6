"""The chain search's distances to go, and the reachability pre-check.

Three estimates of the travel left, each an object that maps the goal unit's
axle poses (N, 3) to metres (N,): the curve distance (:class:`CurveDistance`,
Dubins or Reeds-Shepp at the unit's steady radius), the obstacle-aware 2-D
distance (:class:`ObstacleDistance` over :func:`passable_distance`) and the
heading lattice (:class:`HeadingLattice` over :func:`heading_distance`).
:class:`GoalHeuristic` combines them by one rule, the larger times a
weight, and is all a search pass asks (:func:`goal_heuristic` builds it for
a query). A new estimate is one more such object and one more line there.

Besides the estimates, a necessary condition prunes: :class:`PoseReachability`
(over :class:`PoseLattice`) says which tractor poses cannot reach the goal
at all, so that the search never expands them and a query without an
answer is exhausted, or answered at its root, much sooner.
"""


from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from planner.chain.kinematics import steady_curvatures
from planner.model.grid import OccupancyGrid
from planner.model.path import Pose
from planner.model.vehicle import Vehicle

from .dock import max_trailer_curvature
from .options import GoalSpec, SearchOptions, _Query
from .rollout import unit_poses

__all__ = [
    "CurveDistance",
    "GoalHeuristic",
    "GoalPrune",
    "HeadingLattice",
    "ObstacleDistance",
    "PoseLattice",
    "PoseReachability",
    "Reachability",
    "ReachabilitySearch",
    "SearchCache",
    "ShotScreen",
    "goal_heading_distance",
    "goal_heuristic",
    "goal_reachability",
    "heading_distance",
    "passable_distance",
    "pose_lattice",
    "search_slack",
    "tractor_reachability",
]


# ---------------------------------------------------------------- what plans on one map can share


class SearchCache:
    """The search's tables that several plans on one map with one vehicle can share, built once each.

    An explicit object: a caller that plans many queries on one map (a
    feasibility matrix's worker) makes one and passes it to every plan
    (:func:`planner.pipeline.plan`'s ``cache``); nothing is kept between
    plans without it. Tables are keyed by everything they depend on (the
    grid by identity, the vehicle, the goal, the resolutions), so a plan
    with a cache finds exactly the tables it would have built itself, and
    the same path. Pickling drops the tables (they hold closures and
    belong to one process): a cache travels empty.
    """

    def __init__(self) -> None:
        self._tables: dict = {}
        self.hits = 0

    def get(self, key: tuple, build: Callable[[], object]):
        """The table for ``key``, built by ``build()`` on first use."""
        if key in self._tables:
            self.hits += 1
            return self._tables[key]
        table = self._tables[key] = build()
        return table

    def __len__(self) -> int:
        return len(self._tables)

    def __getstate__(self) -> dict:
        return {"_tables": {}, "hits": 0}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)


def cached(cache: SearchCache | None, key: tuple, build: Callable[[], object]):
    """``build()``, or the table ``cache`` holds for ``key``."""
    return build() if cache is None else cache.get(key, build)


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
    >>> from planner.model.vehicle import load_vehicle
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
    # large maps get larger cells: the lattice's size (and its time, linear in it) stays bounded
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
    rows, cols, weights = _lattice_edges(grid, clear, xy, yaw, node_ok, (f, R, C, H), radius, allow_reverse,
                                         reverse_cost)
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


def _lattice_edges(grid: OccupancyGrid, clear, xy: np.ndarray, yaw: np.ndarray, node_ok: np.ndarray, shape,
                   radius: float, allow_reverse: bool, reverse_cost: float):
    """The edges (from, to, length in m) of :func:`heading_distance`'s lattice between passable nodes.

    Primitives: a straight run of ~3 cells, one of a cell, and arcs of
    ``radius`` turning by the whole number of heading bins closest to the
    run's length, forward (and reverse at ``reverse_cost`` per m). ``shape``
    is (cells per lattice cell, rows, columns, heading bins); ``clear`` tells
    passable poses (x, y, yaw arrays).
    """
    f, R, C, H = shape
    size = f * grid.resolution
    bin_w = 2.0 * math.pi / H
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
    return rows, cols, weights


def _speed_ratio_bound(vehicle: Vehicle, unit: int, gamma: float) -> float:
    """Largest steady |v_unit / v_0| under |gamma_0| <= gamma (eqs. (2) and (5) of the paper)."""
    g = steady_curvatures(vehicle, gamma)
    ratio = 1.0
    for i in range(unit):
        gi = g[i] if math.isfinite(g[i]) else 1e6
        ratio *= math.sqrt(1.0 + (gi * vehicle.hitch_offsets[i]) ** 2)
    return ratio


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
                      cell: float, cache: SearchCache | None = None) -> Reachability:
    """The 2-D necessary condition of :func:`search_chain`, computed once per query (or per goal, with ``cache``).

    Every collision-free placement of a unit keeps its body centre at least
    its inscribed radius (half its width) from every obstacle, so the centre
    moves within :func:`passable_distance`'s free cells; if those cut the
    start off from the goal no resolution can find a path.

    Examples
    --------
    >>> from planner.model.vehicle import load_vehicle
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
    lookup = cached(cache, ("goal distance", grid, vehicle, unit, goal, cell),
                    lambda: _goal_distance(grid, vehicle, unit, goal, cell))
    now = unit_poses(vehicle, np.array([start.x, start.y, start.yaw]), theta0)[unit]
    if math.isfinite(float(lookup(_centres(body, now[None]))[0])):
        return Reachability(True, "", lookup)
    return Reachability(False, f"no path: the {_unit_name(unit)}'s body ({2 * inscribed:.2f} m wide) cannot get "
                        f"from its start to its goal at any resolution: obstacles cut them apart (2-D distance "
                        f"field at {cell:g} m cells)", lookup)


def goal_heading_distance(grid: OccupancyGrid, vehicle: Vehicle, goal: GoalSpec, *, gamma: float,
                          allow_reverse: bool, options: SearchOptions = SearchOptions()):
    """:func:`heading_distance` as :func:`search_chain` uses it for this goal, or None where it does not.

    For a caller that searches one query more than once (a probe, then the
    full search) and passes it as ``heading_to_goal``.
    """
    if not _heading_pays(goal.unit, gamma, options):
        return None
    # twice the closed set's cells and bins: a guide, 8 times cheaper than at the search's resolution
    return heading_distance(grid, vehicle, goal.pose, 1.0 / gamma, 2.0 * options.xy_resolution,
                            max(4, round(math.pi / options.yaw_resolution)), allow_reverse, options.reverse_cost)


def _heading_pays(unit: int, gamma: float, o: SearchOptions) -> bool:
    """Whether :func:`heading_distance` orders this search: a tractor goal, and a turning radius of 4 cells or more.

    With a tighter radius a U-turn fits in a few cells and the lattice's
    rounding dominates its distances, so that it misleads more than it
    guides. Cells are the closed set's ``xy_resolution``.
    """
    return unit == 0 and 1.0 / gamma >= 4.0 * o.xy_resolution


def _goal_distance(grid: OccupancyGrid, vehicle: Vehicle, unit: int, goal: Pose, cell: float):
    """:func:`passable_distance` to the goal of ``unit``'s body centre, for a body that fits its inscribed disc."""
    body = vehicle.bodies[unit]
    return passable_distance(grid, _centres(body, goal.as_array()[None])[0], min(body.half_width, body.half_length),
                             cell)


def _centres(body, poses: np.ndarray) -> np.ndarray:
    """Body centres (N, 2) of one unit at its axle poses (N, 3) (m)."""
    return poses[:, :2] + body.center_offset * np.stack([np.cos(poses[:, 2]), np.sin(poses[:, 2])], -1)


# ---------------------------------------------------------------- the necessary condition on the tractor's pose


# the lattice's 26 moves (rows, columns, heading bins): to a neighbouring cell or none, a neighbouring bin or none
_MOVES = np.array([(dr, dc, db) for dr in (-1, 0, 1) for dc in (-1, 0, 1) for db in (-1, 0, 1)
                   if (dr, dc, db) != (0, 0, 0)], np.int64)


@dataclass(frozen=True, eq=False)
class PoseLattice:
    """Where the tractor's body may be (cell, heading bin) and how it may move between: no goal in it.

    Built by :func:`pose_lattice` once per (map, body, radius, direction
    rule, slack, cells, bins) and reused for any goal
    (:func:`tractor_reachability`). A node is a square cell of side
    ``size`` (m, in the map's own frame, see :meth:`OccupancyGrid.world_to_local`)
    holding the tractor's axle, and a heading bin ``[b w - w/2, b w + w/2]``
    of the map-frame heading, ``w = 2 pi / bins``.

    Attributes
    ----------
    grid : OccupancyGrid
    size : float
        Lattice cell side (m).
    shape : (rows, cols, bins)
    ok : numpy.ndarray
        ``(rows * cols * bins,)`` bool: the node may hold a clear pose.
    allowed : numpy.ndarray
        ``(bins, 26)`` bool: the moves a body heading in a bin can make (:func:`_move_allowed`).
    progress : numpy.ndarray
        ``(bins, 26)`` int: how far a move takes the cell along the bin's axis (-1, 0 or 1 cells).
    need : numpy.ndarray
        ``(bins,)`` int: cells of progress along the bin's axis a heading
        needs to cross the whole bin (0 where nothing is known).
    sideways : numpy.ndarray
        ``(bins,)`` int: how many moves across the bin's axis in a row the
        headings of the bins with that axis allow between two moves along
        it (0: no limit is known).
    axis : numpy.ndarray
        ``(bins,)`` int: the bin's axis (0 +x, 1 +y, 2 -x, 3 -y).
    """

    grid: OccupancyGrid
    size: float
    shape: tuple[int, int, int]
    ok: np.ndarray
    allowed: np.ndarray
    progress: np.ndarray
    need: np.ndarray
    sideways: np.ndarray
    axis: np.ndarray

    def nodes(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Node indices of tractor axle poses (N, 3), and whether each lies in the lattice."""
        R, C, H = self.shape
        p = np.asarray(poses, float).reshape(-1, 3)
        uv = self.grid.world_to_local(p[:, :2])
        col = np.floor(uv[:, 0] / self.size).astype(np.int64)
        row = np.floor(uv[:, 1] / self.size).astype(np.int64)
        hb = np.round((p[:, 2] - self.grid.origin[2]) / (2.0 * math.pi / H)).astype(np.int64) % H
        inside = (row >= 0) & (row < R) & (col >= 0) & (col < C)
        return np.where(inside, (row * C + col) * H + hb, 0), inside


def _move_allowed(H: int, forward_only: bool) -> np.ndarray:
    """(bins, 26) bool: whether an axle heading in a bin can cross into a move's cell.

    The axle moves along its heading (forwards; either way when it may
    reverse). Crossing into the cell to the right (a larger column) needs
    its x velocity, in the map frame, ``>= 0`` at that moment, and so on:
    some heading of the bin (closed, widened a little for rounding) must
    have ``dc cos >= 0`` and ``dr sin >= 0`` (negated in reverse). The
    heading bin's own change is bounded by :func:`_crossing_need`, not here.
    """
    w = 2.0 * math.pi / H
    widen = 0.5 + 0.01
    theta = (np.arange(H)[:, None] + np.linspace(-widen, widen, 65)[None, :]) * w  # (H, samples)
    out = np.zeros((H, len(_MOVES)), bool)
    for sgn in (1.0,) if forward_only else (1.0, -1.0):
        vx, vy = sgn * np.cos(theta), sgn * np.sin(theta)
        for k, (dr, dc, _db) in enumerate(_MOVES):
            out[:, k] |= np.any((dc * vx >= -1e-12) & (dr * vy >= -1e-12), axis=1)
    return out


def _crossing_need(H: int, radius: float, size: float) -> tuple[np.ndarray, ...]:
    """Each bin's axis move (bins, 26), the cells (bins,) of progress along it a forward crossing of the bin
    needs, the moves across the axis (bins,) allowed in a row, and the axis (bins,).

    Driving forwards at curvature at most ``1 / radius``, a heading that
    crosses a whole bin (in at one edge, out at the other, within it in
    between) moves the axle along any direction ``n`` with ``n . u >= 0``
    over the bin by at least ``radius`` times the integral of ``n . u`` over
    the bin's headings (each heading is passed at least once, at
    ``ds >= radius |dtheta|``). For ``n`` the map axis nearest the bin's
    middle heading ``phi`` (at ``delta`` from it) that is
    ``2 radius cos(delta) sin(w / 2)``. Cells are entered and left anywhere
    in them, so the cells' own progress must be at least that over ``size``
    less one. Along that axis no move of the bin goes back (the bin is
    within 45 degrees and half a bin of it), so the count only rises.

    Across the axis: with the heading at most ``a`` from the axis, the axle
    crosses the cell lines along the axis one cell apart, and between two
    of them (or before the first) it moves at most ``size tan(a)`` across,
    so at most ``floor(tan(a)) + 1`` moves across the axis come in a row,
    ``a`` the largest of the bins with that axis, so that the count holds
    while the heading moves among them.
    """
    w = 2.0 * math.pi / H
    phi = np.arange(H) * w
    quarter = np.round(phi / (0.5 * math.pi) - 1e-9).astype(np.int64) % 4  # the nearest axis: +x, +y, -x, -y
    delta = np.mod(phi - quarter * 0.5 * math.pi + math.pi, 2.0 * math.pi) - math.pi
    along = 2.0 * math.sin(0.5 * w) * radius * np.cos(delta)
    need = np.maximum(0, np.ceil(along / size - 1.0 - 1e-9)).astype(np.int64)
    dr, dc = _MOVES[:, 0][None, :], _MOVES[:, 1][None, :]
    q = quarter[:, None]
    progress = np.where(q == 0, dc, np.where(q == 1, dr, np.where(q == 2, -dc, -dr)))
    per_bin = np.floor(np.tan(np.abs(delta) + 0.51 * w) + 1e-9).astype(np.int64) + 1
    per_axis = np.array([per_bin[quarter == a].max(initial=0) for a in range(4)])
    return progress.astype(np.int64), need, per_axis[quarter], quarter


def pose_lattice(grid: OccupancyGrid, body, *, radius: float | None, slack: float, cell: float, bins: int,
                 max_states: int = 6_000_000) -> PoseLattice:
    """The lattice of :class:`PoseLattice` for the tractor's body.

    ``radius`` (m): the tractor drives forwards only, turning no tighter;
    None: it may also reverse, and nothing bounds its turning.

    A node may hold a clear pose only if every disc of the body's inscribed
    radius ``r`` centred on its axis (its two ends and its middle, at
    offsets ``e`` from the axle) can be clear. For any pose of the
    node the disc's centre lies within ``rho = size / sqrt(2) + |e| 2 sin(w / 4)``
    of its place ``q0`` at the node's centre and middle heading; the distance
    from a point to the obstacles is 1-Lipschitz and at most
    ``field(q0) + res (sqrt(2) - 1) / 2`` at ``q0`` (see
    :func:`passable_distance`). So a node where
    ``field(q0) + res (sqrt(2) - 1) / 2 + rho + slack < r`` for some disc
    holds no pose whose body keeps ``-slack`` from obstacles: ``slack`` (m)
    covers how far a body point moves between the poses the search and
    verification check (one step apart), so that a path they pass clears it.

    Moves: a continuous motion passes from node to node only into the 26
    neighbours (a neighbouring cell or none, a neighbouring bin or none);
    driving forwards only, only into cells its heading points towards
    (:func:`_move_allowed`), and across a whole heading bin only after
    the progress :func:`_crossing_need` proves (:func:`tractor_reachability`
    keeps count). Cells grow beyond ``cell`` (m) while the lattice's states
    (nodes times counts) exceed ``max_states``.
    """
    r = min(body.half_width, body.half_length)
    res = grid.resolution
    H = int(bins)
    w = 2.0 * math.pi / H
    size = max(cell, math.sqrt(grid.width_m * grid.height_m * H / max_states))
    while True:
        progress, need, sideways, axis = (_crossing_need(H, radius, size) if radius is not None else (
            np.zeros((H, len(_MOVES)), np.int64), np.zeros(H, np.int64), np.zeros(H, np.int64), np.zeros(H, np.int64)))
        R, C = max(1, math.ceil(grid.height_m / size - 1e-9)), max(1, math.ceil(grid.width_m / size - 1e-9))
        if R * C * H * 2 * (int(sideways.max()) + 1) * (int(need.max()) + 1) <= max_states:
            break
        size *= 1.15
    rr, cc = np.meshgrid(np.arange(R), np.arange(C), indexing="ij")
    centre = grid.local_to_world(np.stack([(cc.ravel() + 0.5) * size, (rr.ravel() + 0.5) * size], -1))  # (R*C, 2)
    heading = np.arange(H) * w + grid.origin[2]
    u = np.stack([np.cos(heading), np.sin(heading)], -1)  # (H, 2)
    ok = np.ones((R * C, H), bool)
    co = body.center_offset
    for e in sorted({co - (body.half_length - r), co, co + (body.half_length - r)}):
        rho = size / math.sqrt(2.0) + abs(e) * 2.0 * math.sin(w / 4.0)
        q0 = centre[:, None, :] + e * u[None, :, :]
        field = grid.distance_at(q0.reshape(-1, 2)).reshape(R * C, H)
        ok &= field + res * (math.sqrt(2.0) - 1.0) / 2.0 + rho + slack >= r
    return PoseLattice(grid, size, (R, C, H), ok.ravel(), _move_allowed(H, radius is not None), progress, need,
                       sideways, axis)


@dataclass(frozen=True, eq=False)
class PoseReachability:
    """Which tractor poses may still reach the goal: False proves that none of their paths does.

    ``may_reach`` (N,) bool over the nodes of ``lattice``: the nodes from
    which a lattice path, entered knowing nothing of how the heading got
    there, reaches a node that meets the goal region (see
    :func:`tractor_reachability`). A pose outside the lattice is never ruled out.
    """

    lattice: PoseLattice
    may_reach: np.ndarray

    def __call__(self, poses: np.ndarray) -> np.ndarray:
        """(N,) bool for tractor axle poses (N, 3): False where the goal is out of reach."""
        idx, inside = self.lattice.nodes(poses)
        return ~inside | self.may_reach[idx]


def _goal_seeds(lattice: PoseLattice, goal: Pose, position_tolerance: float, heading_tolerance: float) -> np.ndarray:
    """The ``ok`` nodes that meet the goal region: every pose the goal test accepts lies in one."""
    grid, size = lattice.grid, lattice.size
    R, C, H = lattice.shape
    w = 2.0 * math.pi / H
    tol = position_tolerance
    gu, gv = grid.world_to_local(np.array([[goal.x, goal.y]]))[0]
    reach = int(math.ceil(tol / size)) + 1
    gc, gr = int(math.floor(gu / size)), int(math.floor(gv / size))
    rows = np.arange(max(0, gr - reach), min(R, gr + reach + 1))
    cols = np.arange(max(0, gc - reach), min(C, gc + reach + 1))
    if not (len(rows) and len(cols)):
        return np.zeros(0, np.int64)
    rr, cc = np.meshgrid(rows, cols, indexing="ij")
    du = np.maximum(np.maximum(cc * size - gu, gu - (cc + 1) * size), 0.0)  # from the goal to each cell's square
    dv = np.maximum(np.maximum(rr * size - gv, gv - (rr + 1) * size), 0.0)
    near = np.hypot(du, dv) <= tol + 1e-9
    gap = np.abs(np.mod(np.arange(H) * w - (goal.yaw - grid.origin[2]) + math.pi, 2.0 * math.pi) - math.pi)
    bins = np.flatnonzero(gap <= 0.5 * w + heading_tolerance + 1e-9)
    seeds = ((rr[near] * C + cc[near]).astype(np.int64)[:, None] * H + bins[None, :]).ravel()
    return seeds[lattice.ok[seeds]]


def _predecessors(lattice: PoseLattice, frontier: np.ndarray, lab: np.ndarray, S: int) -> tuple[np.ndarray, ...]:
    """The states (and their least counts) one move before the ``frontier`` states of :func:`tractor_reachability`.

    ``lab``: the frontier's labels; ``S``: the values of ``m``. Candidates
    may repeat and need not improve on a label.
    """
    R, C, H = lattice.shape
    need, sideways = lattice.need, lattice.sideways
    ok, allowed, progress, moves = lattice.ok, lattice.allowed, lattice.progress, _MOVES
    groups = [(np.flatnonzero(moves[:, 2] == d), d) for d in (0, 1, -1)]
    every_m = np.arange(S)[None, None, :]

    def least(pneed, dp, lab):
        """The least count from which a move of ``dp`` cells along the axis reaches count ``lab`` (of ``pneed``)."""
        return np.where(lab <= 0, 0, np.minimum(pneed, np.maximum(0, lab - dp)))

    node, side, m_x = frontier // (2 * S), (frontier // S) % 2, frontier % S
    b = node % H
    cell = node // H
    r, c = cell // C, cell % C
    idx, new = [], []
    for mv, db in groups:
        if db == 0:
            sel = np.ones(len(frontier), bool)
        else:  # across the edge it came in by (side 0: from below, db = +1), at count 0
            sel = (side == (0 if db == 1 else 1)) & (lab == 0)
        if not sel.any():
            continue
        rs, cs, bs, ss, ls, ms = (a[sel, None, None] for a in (r, c, b, side, lab, m_x))
        mm = mv[None, :, None]
        pb = (bs - moves[mm, 2]) % H
        pr, pc = rs - moves[mm, 0], cs - moves[mm, 1]
        fit = (pr >= 0) & (pr < R) & (pc >= 0) & (pc < C)
        pnode = np.where(fit, (pr * C + pc) * H + pb, 0)
        fit &= ok[pnode] & allowed[pb, mm]
        dp, pneed, pside = progress[pb, mm], need[pb], sideways[pb]
        if db == 0:
            across = (dp == 0) & (pside > 0)  # a move across the axis: m rose by one
            pm = np.where(across, ms - 1, every_m)  # along it (or no limit): m was anything, and is now 0
            fit = fit & np.where(across, (ms >= 1) & (pm >= 0) & (pm < pside), ms == 0) & (pm <= pside)
            fit = np.broadcast_to(fit, np.broadcast_shapes(fit.shape, pm.shape))
            pm = np.broadcast_to(pm, fit.shape)
            state = ((2 * pnode + ss) * S + pm)
            idx.append(np.broadcast_to(state, fit.shape)[fit])
            new.append(np.broadcast_to(least(pneed, dp, ls), fit.shape)[fit])
        else:
            # the cell part counts as a move within the predecessor's bin; then the same axis keeps m,
            # another starts it at 0
            same = lattice.axis[pb] == lattice.axis[bs]
            cellpart = (moves[mm, 0] != 0) | (moves[mm, 1] != 0)
            across = cellpart & (dp == 0) & (pside > 0)
            after = np.where(across, every_m + 1, np.where(cellpart, 0, every_m))  # m after the cell part
            fit = (fit & (every_m <= pside) & np.where(across, every_m < pside, True)
                   & np.where(same, after == ms, ms == 0))
            came = 1 - ss  # the predecessor left by the edge it had come in by: any count
            idx.append(((2 * pnode + came) * S + every_m)[fit])
            new.append(np.zeros(fit.shape, np.int64)[fit])
            idx.append(((2 * pnode + ss) * S + every_m)[fit])  # or by the other edge: only at the full count
            new.append(np.broadcast_to(least(pneed, dp, pneed), fit.shape)[fit])
    if not idx:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(idx), np.concatenate(new)


def tractor_reachability(lattice: PoseLattice, goal: Pose, position_tolerance: float,
                         heading_tolerance: float) -> PoseReachability:
    """The necessary condition of a tractor goal over ``lattice`` (:func:`pose_lattice`), one per goal.

    The states are the lattice's nodes with what the motion since the
    heading entered its bin allows: whether it entered from below (``L``)
    or above (``H``); ``k``, the cells of progress along the bin's axis
    since then (a bound from above, stopping at the bin's ``need``, where
    it no longer matters); ``m``, the moves across the axis since the last
    move along it (up to the bin's ``sideways``). A move along the axis
    raises ``k`` and clears ``m``, one across it raises ``m``; a heading
    leaves its bin by the edge it came in by at once, by the other only at
    the full count, and enters the next bin with ``k = 0``, keeping ``m``
    when the next bin has the same axis (else ``m = 0``; a move of cell and
    bin at once moves the cell first). A pose of
    which nothing is known has the full count and ``m = 0``. Seeds
    (:func:`_goal_seeds`) are the ``ok`` nodes that meet the goal region:
    ``position_tolerance`` (m) of the goal's position and
    ``heading_tolerance`` (rad) of its heading. Every path the search or
    verification would pass runs through ``ok`` nodes by such moves
    (:func:`pose_lattice`, :func:`_crossing_need`), so a pose from whose
    state no lattice path reaches a seed has no path to the goal.

    A state with a larger count can do all that one with a smaller can, so
    the search back from the seeds keeps, for each (node, side, ``m``), the
    least count from which a seed is reached (label-correcting: a label
    only falls, and at most ``need + 1`` times).

    Examples
    --------
    >>> from planner.model.vehicle import load_vehicle
    >>> cells = np.full((60, 200), 100, dtype=np.int8); cells[10:50, :190] = 0   # a 4 m wide dead end, 19 m long
    >>> grid = OccupancyGrid(cells, 0.1)
    >>> tractor = load_vehicle("tugger-train").bodies[0]
    >>> lattice = pose_lattice(grid, tractor, radius=4.0, slack=0.05, cell=0.25, bins=16)
    >>> into = tractor_reachability(lattice, Pose(17.0, 3.0, 0.0), 0.15, math.radians(3.0))
    >>> out = tractor_reachability(lattice, Pose(17.0, 3.0, math.pi), 0.15, math.radians(3.0))
    >>> start = np.array([[3.0, 3.0, 0.0]])
    >>> bool(into(start)[0]), bool(out(start)[0])   # forwards only it cannot turn round in 4 m at a 4 m radius
    (True, False)
    """
    answer = ReachabilitySearch(lattice, goal, position_tolerance, heading_tolerance).advance(None)
    assert answer is not None  # without a budget the search runs to its end
    return answer


class ReachabilitySearch:
    """:func:`tractor_reachability`'s search back from the goal, run in pieces bounded by its work.

    So that a search can try it before its first expansion within a small
    budget (``SearchOptions.prune_probe``): a goal that little of the map
    can reach (a dead end facing out) is answered at once, and one that much
    of it can is left to go on later (``SearchOptions.prune_after``) where
    it stopped. The work is a count, the frontier states expanded, so the
    piece a budget buys is the same on any machine; the result does not
    depend on how the search is cut into pieces.
    """

    def __init__(self, lattice: PoseLattice, goal: Pose, position_tolerance: float, heading_tolerance: float):
        R, C, H = lattice.shape
        self.lattice = lattice
        self._S = int(lattice.sideways.max()) + 1  # values of m
        never = int(lattice.need.max()) + 1  # the label of a state from which no seed is reached
        # state ((node * 2 + side) * S + m) -> least count; side 0 entered from below, 1 from above
        self._label = np.full(2 * R * C * H * self._S, never, np.int64)
        seeds = _goal_seeds(lattice, goal, position_tolerance, heading_tolerance)
        self._frontier = (seeds[:, None] * 2 * self._S + np.arange(2 * self._S)[None, :]).ravel()
        self._label[self._frontier] = 0
        self.work = 0  # frontier states expanded so far
        self._ended_after = 0  # the work before the last (empty) wave, once ended
        self._result: PoseReachability | None = None

    @property
    def done(self) -> bool:
        """Whether the search has ended (:meth:`advance` returns its result)."""
        return self._result is not None

    def advance(self, budget: int | None) -> PoseReachability | None:
        """Go on until the search ends (returns its :class:`PoseReachability`) or ``work`` reaches ``budget``.

        ``budget`` counts all the work so far, not this call's: a second
        call with the same budget does nothing more, and a search that
        ended beyond it (advanced further by another caller) still answers
        None, as it would have. None: to the end. Returns None while the
        search has not ended within the budget.
        """
        lattice, S, label = self.lattice, self._S, self._label
        need = lattice.need
        while self._result is None and (budget is None or self.work < budget):
            frontier = self._frontier
            self.work += len(frontier)
            cand, value = _predecessors(lattice, frontier, label[frontier], S) if len(frontier) else ((), ())
            if not len(cand):
                self._ended_after = self.work - len(frontier)
                self._result = self._finish()
                break
            better = value < label[cand]
            cand, value = cand[better], value[better]
            order = np.lexsort((value, cand))
            cand, value = cand[order], value[order]
            first = np.ones(len(cand), bool)
            first[1:] = cand[1:] != cand[:-1]
            cand, value = cand[first], value[first]
            label[cand] = value
            # a full count is the same state whichever edge the heading came in by
            twin = cand + np.where((cand // S) % 2 == 0, S, -S)
            tneed = need[(cand // (2 * S)) % lattice.shape[2]]
            lift = label[twin] > tneed
            label[twin[lift]] = tneed[lift]
            self._frontier = np.unique(np.concatenate([cand, twin[lift]]))
        if budget is not None and self._ended_after >= budget:
            return None
        return self._result

    def _finish(self) -> PoseReachability:
        R, C, H = self.lattice.shape
        N = R * C * H
        may = self._label[np.arange(N) * 2 * self._S] <= self.lattice.need[np.arange(N) % H]
        self._label = np.zeros(0, np.int64)  # the labels are no longer needed
        return PoseReachability(self.lattice, may)


def search_slack(step: float, body, curvature: float) -> float:
    """How far (m) a point of ``body`` moves between two checked poses one ``step`` apart, turning at ``curvature``.

    With a margin: the poses in between are within half a step of one, so
    this covers them twice.
    """
    reach = max(abs(body.center_offset) + body.half_length, math.hypot(body.half_length, body.half_width))
    return step * (1.0 + reach * curvature) + 0.01


class GoalPrune:
    """The search's hold on a :class:`PoseReachability` that it builds once its work shows it may pay.

    Until ``reach`` is set every pose may reach the goal (nothing is
    pruned); :class:`planner.search.passes.ChainSearch` sets it (once, for
    every pass of the query), after which :class:`GoalHeuristic` gives the
    poses it rules out an infinite value, so that they are never expanded.
    """

    def __init__(self) -> None:
        self.reach: PoseReachability | None = None

    def __call__(self, poses: np.ndarray) -> np.ndarray:
        """(N,) bool for tractor axle poses (N, 3): False where the goal is proved out of reach."""
        if self.reach is None:
            return np.ones(len(poses), bool)
        return self.reach(poses)


@dataclass(frozen=True, eq=False)
class ShotScreen:
    """A cheap necessary condition on a shot's curve, checked before its segments are recovered.

    A shot (an analytic curve to the goal, a set-up curve) passes only if
    the chain clears at every node its check reads (:func:`planner.search.rollout._drives_clear`,
    nodes at most ``step`` apart, the start excluded), and at each of them the tractor's body
    must keep ``clearance`` (m) from obstacles. The screen reads the distance
    field at the centres of the discs of the body's inscribed radius ``r`` on
    its axis (offsets ``offsets`` from the axle), at poses of the curve
    ``spacing`` apart: a pose where ``field + res (sqrt(2) - 1) / 2`` (a bound
    on the true distance, see :func:`passable_distance`) falls short of
    ``r + clearance`` by more than the node's own motion (half a step, at
    most ``1 + |e| curvature`` per metre at offset ``e``) cannot have a node
    near it that clears, so the shot fails whatever its segments. So the
    screen rejects only shots the check would reject, and those at the cost
    of a few field look-ups instead of the segment recovery.
    """

    grid: OccupancyGrid
    offsets: np.ndarray  # (E,) m, disc centres ahead of the axle
    least: np.ndarray  # (E,) m: a field value below this at a disc's centre proves the body too close
    spacing: float

    @classmethod
    def for_query(cls, q: _Query, radius: float) -> ShotScreen:
        """The screen of query ``q``'s tractor for shots turning at ``radius`` (m) at the tightest."""
        body = q.vehicle.bodies[0]
        r = min(body.half_width, body.half_length)
        co = body.center_offset
        offsets = np.array(sorted({co - (body.half_length - r), co, co + (body.half_length - r)}))
        rounding = q.grid.resolution * (math.sqrt(2.0) - 1.0) / 2.0
        motion = 0.5 * q.step * (1.0 + np.abs(offsets) / radius)
        # 1 mm for the recovered segments' distance from the curve sampled (1e-9 m, 1e-5 m at worst) and the
        # field's float32 rounding
        least = r + float(q.obstacle_clearance[0]) - rounding - motion - 1e-3
        return cls(q.grid, offsets, least, max(q.grid.resolution, r))

    def __call__(self, poses: np.ndarray) -> bool:
        """False when some tractor axle pose of ``poses`` (M, 3) proves the shot fails; else True (it may pass)."""
        p = np.asarray(poses, float).reshape(-1, 3)
        c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
        centres = p[None, :, :2] + self.offsets[:, None, None] * np.stack([c, s], -1)[None]
        field = self.grid.distance_at(centres.reshape(-1, 2)).reshape(len(self.offsets), len(p))
        return bool(np.all(field >= self.least[:, None]))


# ---------------------------------------------------------------- the heuristic a pass asks


@dataclass(frozen=True, eq=False)
class CurveDistance:
    """The goal unit's Dubins or Reeds-Shepp distance to its goal, in tractor metres (m).

    At the unit's steady radius under gamma_0m (eq. (5) of Martínez et al.,
    IEEE TCST 16(4), 2008), divided by the largest ratio of the unit's speed
    to the tractor's in steady turns (``scale``; 1 for on-axle hitches,
    off-axle hitches can exceed 1; transients are not bounded, so this part
    is approximately admissible). ``metric`` is a
    :class:`planner.model.omplcurves.CurveMetric`.
    """

    metric: object
    goal: Pose
    scale: float

    @classmethod
    def for_goal(cls, vehicle: Vehicle, unit: int, goal: Pose, gamma: float, allow_reverse: bool,
                 steered_reverse: bool) -> CurveDistance:
        """The distance for ``unit``'s goal; ``steered_reverse``: its reverse primitives steer the last trailer.

        For a trailer goal with steered reverse primitives the radius is the
        steered trailer's smallest, 1 / kappa_t,max: a trailer that may turn
        tighter forwards (a semitrailer at gamma_0m turns on the spot) makes
        this inadmissible, but a zero radius would ignore the goal heading
        altogether, and the search docks only with it.
        """
        from planner.model.omplcurves import CurveMetric

        g_unit = steady_curvatures(vehicle, gamma)[unit]
        unit_radius = 1.0 / g_unit if (math.isfinite(g_unit) and g_unit > 0) else 0.05
        if unit > 0 and steered_reverse:
            # a reversing trailer is steered at |kappa_t| <= kt_max: arriving reversed needs that radius
            unit_radius = max(unit_radius, 1.0 / max_trailer_curvature(vehicle, gamma))
        return cls(CurveMetric(max(unit_radius, 0.05), allow_reverse), goal, _speed_ratio_bound(vehicle, unit, gamma))

    def __call__(self, poses: np.ndarray) -> np.ndarray:
        return self.metric.distances(poses, self.goal) / self.scale  # type: ignore[attr-defined]


@dataclass(frozen=True, eq=False)
class ObstacleDistance:
    """The obstacle-aware 2-D distance (m) of the goal unit's body centre to its goal (a lower bound).

    ``lookup`` maps body centres (N, 2) to distances, ``inf`` where cut off
    (:func:`passable_distance`, computed once per query); ``body`` is the
    unit's body, whose centre sits ahead of its axle.
    """

    lookup: Callable[[np.ndarray], np.ndarray]
    body: object

    def __call__(self, poses: np.ndarray) -> np.ndarray:
        return self.lookup(_centres(self.body, poses))


@dataclass(frozen=True, eq=False)
class HeadingLattice:
    """The heading-aware lattice distance (m) of the tractor's pose to its goal (:func:`heading_distance`).

    Not a bound: it orders the search, and in aisles a tractor cannot turn
    round in it sees what the curve and 2-D distances each miss.
    """

    lookup: Callable[[np.ndarray], np.ndarray]

    def __call__(self, poses: np.ndarray) -> np.ndarray:
        return self.lookup(poses)


@dataclass(frozen=True, eq=False)
class GoalHeuristic:
    """The pass's heuristic: ``weight`` times the largest of its estimates (m).

    The lattice (``guide``, optional) takes part only where the others are
    finite: it never turns a state the 2-D distance proves cut off into a
    reachable one. ``prune`` (optional, a tractor goal's) makes the value
    infinite where the pose lattice proves the goal out of reach. With ``weight`` > 1 the search is not optimal (bounded
    suboptimality); it stays complete.
    """

    curve: CurveDistance
    obstacle: ObstacleDistance
    guide: HeadingLattice | None
    weight: float
    prune: GoalPrune | None = None

    def __call__(self, poses: np.ndarray) -> np.ndarray:
        """Heuristic values (N,) of the goal unit's axle poses (N, 3); ``inf`` where the goal is out of reach."""
        h = np.maximum(self.curve(poses), self.obstacle(poses))
        if self.guide is not None:
            h = np.where(np.isfinite(h), np.maximum(h, self.guide(poses)), h)
        if self.prune is not None:
            h = np.where(self.prune(poses), h, np.inf)
        return self.weight * h


def goal_heuristic(q: _Query, o: SearchOptions) -> GoalHeuristic:
    """The heuristic of one search pass for query ``q``: its goal unit, radius, reversing and lookups."""
    gu = int(q.goal.unit)
    steered = q.allow_reverse and q.vehicle.n_trailers >= 1 and o.steer_reverse
    lattice = q.heading_to_goal if gu == 0 else None
    return GoalHeuristic(
        CurveDistance.for_goal(q.vehicle, gu, q.goal.pose, q.gamma, q.allow_reverse, steered),
        ObstacleDistance(q.distance_to_goal, q.vehicle.bodies[gu]),
        None if lattice is None else HeadingLattice(lattice),
        o.heuristic_weight, q.prune if gu == 0 else None)
