"""Exact 2-D collision and distance queries for rectangular vehicle units.

This is the only module that imports python-fcl.  An occupancy grid becomes a
few hundred to a few thousand boxes: occupied cells are merged into
rectangles, which are exactly the union of the occupied cells, and four thick
walls just outside the map stand for the world outside, which is an obstacle.
Every box is an ``fcl.Box`` of the same z thickness centred at z = 0, so 3-D
distances equal the 2-D ones.

Penetration depth
-----------------
With ``signed=True`` a colliding box gets a negative distance whose magnitude
is fcl's penetration depth against *one* overlapping obstacle box: fcl's
manager stops at the first overlap it meets.  Since separating a box from a
union means separating it from each member, that magnitude never exceeds the
true penetration depth into the obstacles; it is also capped at
:data:`PENETRATION_CAP` (the boxes' z thickness, beyond which moving along z
separates them).  Treat it as "colliding, at least this deep (up to the cap)".
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import fcl
import numpy as np

from planner.check.footprint import clearance_lower_bound
from planner.core.validate import real
from planner.errors import ConfigError, VehicleError
from planner.model.grid import OccupancyGrid

__all__ = [
    "PENETRATION_CAP",
    "DistanceResult",
    "ObstacleWorld",
    "merge_rectangles",
    "box_distance",
]

# z thickness [m] of every obstacle box and query box.  Thicker boxes would
# report deeper penetrations, but fcl's AABB tree splits along the longest
# axis, and once z outgrows the obstacles' footprint queries get 5-10x slower.
PENETRATION_CAP = 1.0

# below this many boxes :meth:`ObstacleWorld.distance` asks fcl alone
_FEW_BOXES = 12
# ObstacleWorld.distance takes the numpy box distances of a batch where they are below this (m): a verification
# asks about boxes near obstacles; farther ones cost numpy more rectangles a box than one fcl query does
_NUMPY_REACH = 1.0
# ObstacleWorld.clear_of accepts only distances above the clearance by this much (m): far more than its exact
# numpy distance and fcl's differ by, far less than any clearance a plan asks for
CLEAR_SLACK = 1e-7


class DistanceResult:
    """Distances between oriented boxes and obstacles, one row per pose (read-only).

    Attributes
    ----------
    distance : numpy.ndarray
        ``(N,)`` [m].  Separation when free; when colliding, minus a penetration
        depth (signed queries, see the module notes) or 0 (unsigned queries).
    point_on_body : numpy.ndarray
        ``(N, 2)`` [m] the body's nearest point (witness point when colliding;
        NaN for unsigned queries that collide).
    point_on_obstacle : numpy.ndarray
        ``(N, 2)`` [m] the obstacle's nearest point, likewise.
    colliding : numpy.ndarray
        ``(N,)`` bool, the body touches or overlaps an obstacle.

    Notes
    -----
    :meth:`ObstacleWorld.distance` may leave the points of some rows to be
    found when they are first read (``missing`` rows, found by ``fill(rows)
    -> (point_on_body, point_on_obstacle)``): most callers of a batch want
    the distances alone, and the points are what costs an fcl query a box.
    """

    __slots__ = ("_body", "_colliding", "_distance", "_fill", "_missing", "_obstacle")

    def __init__(self, distance: np.ndarray, point_on_body: np.ndarray, point_on_obstacle: np.ndarray,
                 colliding: np.ndarray, *, missing: np.ndarray | None = None,
                 fill: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None):
        self._distance, self._body, self._obstacle, self._colliding = distance, point_on_body, point_on_obstacle, \
            colliding
        self._missing = missing if missing is not None and missing.any() and fill is not None else None
        self._fill = fill if self._missing is not None else None

    def __repr__(self) -> str:
        return f"DistanceResult(distance={self._distance!r}, colliding={self._colliding!r})"

    @property
    def distance(self) -> np.ndarray:
        return self._distance

    @property
    def colliding(self) -> np.ndarray:
        return self._colliding

    @property
    def point_on_body(self) -> np.ndarray:
        self._complete()
        return self._body

    @property
    def point_on_obstacle(self) -> np.ndarray:
        self._complete()
        return self._obstacle

    def _complete(self) -> None:
        if self._missing is not None and self._fill is not None:
            rows = np.flatnonzero(self._missing)
            self._body[rows], self._obstacle[rows] = self._fill(rows)
            self._missing = self._fill = None


def merge_rectangles(mask: np.ndarray) -> np.ndarray:
    """Cover the True cells of a 2-D mask exactly with disjoint rectangles.

    Runs of True cells in each row are found in one pass; runs with the
    same column span in consecutive rows are chained into one rectangle
    (greedy row runs merged downward).  Not a minimum cover, but walls, racks
    and buildings collapse to a handful of rectangles each.

    Parameters
    ----------
    mask : array_like of bool, shape (rows, cols)

    Returns
    -------
    numpy.ndarray
        ``(M, 4)`` int64 ``[row0, col0, row1, col1]``, half-open cell ranges.
    """
    m = np.asarray(mask, dtype=bool)
    if m.ndim != 2:
        raise ValueError(f"mask must be 2-D, got shape {m.shape}")
    rows, cols = m.shape
    # One flat pass: every row followed by a False separator, plus a leading
    # False, so transitions alternate start, stop and never span two rows.
    width = cols + 1
    flat = np.zeros(rows * width + 1, dtype=bool)
    flat[1:].reshape(rows, width)[:, :cols] = m
    edges = np.flatnonzero(flat[1:] != flat[:-1])
    if edges.size == 0:
        return np.zeros((0, 4), dtype=np.int64)
    start, stop = edges[0::2], edges[1::2]
    run_row = start // width
    run_c0 = start - run_row * width
    run_c1 = stop - run_row * width
    order = np.lexsort((run_row, run_c1, run_c0))
    r, c0, c1 = run_row[order], run_c0[order], run_c1[order]
    continues = np.zeros(r.size, dtype=bool)
    continues[1:] = (c0[1:] == c0[:-1]) & (c1[1:] == c1[:-1]) & (r[1:] == r[:-1] + 1)
    first = np.flatnonzero(~continues)
    last = np.append(first[1:], r.size) - 1
    return np.stack([r[first], c0[first], r[last] + 1, c1[first]], axis=1).astype(np.int64)


class ObstacleWorld:
    """The obstacles of an occupancy grid as fcl boxes, for exact box queries.

    Parameters
    ----------
    grid : OccupancyGrid
        Obstacles are ``grid.occupied`` (so unknown cells count as the grid says).
    wall_thickness : float, optional
        Thickness [m] of the four walls just outside the map; default the map's
        larger side, so a box whose centre lies within the walls' reach always
        gets a meaningful distance.

    Attributes
    ----------
    grid : OccupancyGrid
    rectangles : numpy.ndarray
        ``(M, 4)`` ``[x_min, y_min, x_max, y_max]`` [m] of the merged obstacle
        rectangles in the map's own axes, placed at the world origin point: this
        is the world frame when the origin yaw is 0; otherwise rotate by
        ``grid.origin[2]`` about ``(grid.origin[0], grid.origin[1])``
        (:attr:`corners` has that done).
    cells : numpy.ndarray
        ``(M, 4)`` int ``[row0, col0, row1, col1]`` the same rectangles in cells.
    walls : numpy.ndarray
        ``(4, 4)`` the outside walls, in the frame of :attr:`rectangles`.
    """

    @classmethod
    def of(cls, grid: OccupancyGrid) -> ObstacleWorld:
        """The grid's world with the default walls, built once per grid object and kept with it.

        Stored on the grid itself, so it lives exactly as long as the grid
        (grids compare by identity, and a weak-keyed cache would be kept alive
        by the world's own reference to its grid); a pickled grid leaves it
        behind (:meth:`OccupancyGrid.__getstate__`). Building one costs
        20-70 ms on 200-400 m maps, so every plan on a grid shares it.
        """
        world = grid.__dict__.get("_obstacle_world")
        if world is None:
            world = cls(grid)
            grid.__dict__["_obstacle_world"] = world
        return world

    def __init__(self, grid: OccupancyGrid, *, wall_thickness: float | None = None):
        if not isinstance(grid, OccupancyGrid):
            raise TypeError(f"grid must be an OccupancyGrid, got {type(grid).__name__}")
        self.grid = grid
        res = grid.resolution
        ox, oy, yaw = grid.origin
        width, height = grid.width_m, grid.height_m
        thick = max(width, height) if wall_thickness is None else float(wall_thickness)
        if not math.isfinite(thick) or thick <= 0:
            raise ConfigError("wall_thickness", wall_thickness, "must be a finite length > 0 [m]")

        self.cells = merge_rectangles(grid.occupied)
        local = self.cells[:, [1, 0, 3, 2]].astype(float) * res
        walls = np.array(
            [
                [-thick, -thick, 0.0, height + thick],
                [width, -thick, width + thick, height + thick],
                [0.0, -thick, width, 0.0],
                [0.0, height, width, height + thick],
            ]
        )
        shift = np.array([ox, oy, ox, oy])
        self.rectangles = local + shift
        self.walls = walls + shift
        for array in (self.cells, self.rectangles, self.walls):
            array.setflags(write=False)

        boxes = np.vstack([local, walls])
        mid_u = 0.5 * (boxes[:, 0] + boxes[:, 2])
        mid_v = 0.5 * (boxes[:, 1] + boxes[:, 3])
        centre_x, centre_y = grid.local_to_world(np.stack([mid_u, mid_v], axis=-1)).T
        quat = _yaw_quaternion(yaw)
        # The manager stores raw pointers: the Python objects must outlive it.
        self._objects = [
            fcl.CollisionObject(
                fcl.Box(float(b[2] - b[0]), float(b[3] - b[1]), PENETRATION_CAP),
                fcl.Transform(quat, np.array([x, y, 0.0])),
            )
            for b, x, y in zip(boxes.tolist(), centre_x.tolist(), centre_y.tolist())
        ]
        self._manager = fcl.DynamicAABBTreeCollisionManager()
        self._manager.registerObjects(self._objects)
        self._manager.setup()

    def __len__(self) -> int:
        """Number of obstacle rectangles (walls not counted)."""
        return int(self.cells.shape[0])

    @property
    def corners(self) -> np.ndarray:
        """``(M, 4, 2)`` world corners [m] of the obstacle rectangles, counter-clockwise."""
        return self._world_corners(self.rectangles)

    @property
    def wall_corners(self) -> np.ndarray:
        """``(4, 4, 2)`` world corners [m] of the outside walls, counter-clockwise."""
        return self._world_corners(self.walls)

    def _world_corners(self, rects: np.ndarray) -> np.ndarray:
        ox, oy, _ = self.grid.origin
        u = rects[:, [0, 2, 2, 0]] - ox
        v = rects[:, [1, 1, 3, 3]] - oy
        return self.grid.local_to_world(np.stack([u, v], axis=-1))

    # ---------------------------------------------------------------- queries
    def distance(
        self,
        centers: np.ndarray,
        yaws: np.ndarray,
        half_length: float,
        half_width: float,
        *,
        signed: bool = True,
    ) -> DistanceResult:
        """Distance from each oriented box to the nearest obstacle.

        Parameters
        ----------
        centers : array_like, shape (N, 2)
            Box centres [m].
        yaws : array_like, shape (N,)
            Box headings [rad].
        half_length, half_width : float
            Box half sizes [m] along and across the heading.
        signed : bool, default True
            Report a (capped, lower-bound) penetration depth as a negative
            distance for colliding boxes; otherwise colliding boxes get 0 and NaN
            points.

        Returns
        -------
        DistanceResult

        Notes
        -----
        A box whose centre is beyond the outside walls gets ``-PENETRATION_CAP``
        and both points at its centre.

        A batch of :data:`_FEW_BOXES` or more takes the distance of each box
        that is clear and nearer than :data:`_NUMPY_REACH` from the numpy box
        distances of :meth:`distance_within` (the same to ~1e-14 m), and asks
        fcl for the others (penetration depths, far boxes) and, when they are
        first read, for the nearest points of the rest: a verification reads
        the distances of hundreds of boxes near obstacles, and an fcl query
        each (with its nearest points) cost several times the numpy one.
        """
        centers, yaws = _poses(centers, yaws)
        n = centers.shape[0]
        dist = np.empty(n)
        known = np.zeros(n, bool)  # rows whose distance the numpy box distances gave (points found on demand)
        if n >= _FEW_BOXES:
            for name, value in (("half_length", half_length), ("half_width", half_width)):
                real(value, name, VehicleError, low=0.0, low_open=True, unit="m")
            # the boxes the distance field cannot place beyond the reach: exact where clear and nearer than the
            # reach; touching, overlapping, outside the map or farther go to fcl (penetration depths, far distances)
            near = np.flatnonzero(clearance_lower_bound(self.grid, centers, yaws, half_length, half_width)
                                  < _NUMPY_REACH)
            if len(near) >= _FEW_BOXES:
                quick = self.distance_within(centers[near], yaws[near], half_length, half_width, _NUMPY_REACH)
                known[near] = (quick > 0.0) & (quick < _NUMPY_REACH)
                dist[known] = quick[(quick > 0.0) & (quick < _NUMPY_REACH)]
        rows = np.flatnonzero(~known)
        dist[rows], p_body, p_obst = self._fcl_distance(centers, yaws, half_length, half_width, signed, rows)
        colliding = dist <= 0.0
        if not signed:
            # fcl reports -1 and zero points for overlaps it did not measure.
            dist[colliding] = 0.0
            p_body[colliding] = np.nan
            p_obst[colliding] = np.nan
        beyond = ~colliding & ~self.grid.contains(centers)
        if beyond.any():
            colliding |= beyond
            dist[beyond] = -PENETRATION_CAP if signed else 0.0
            p_body[beyond] = centers[beyond]
            p_obst[beyond] = centers[beyond]

        def fill(missing: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            _, body, obstacle = self._fcl_distance(centers, yaws, half_length, half_width, signed, missing)
            return body[missing], obstacle[missing]

        return DistanceResult(dist, p_body, p_obst, colliding, missing=known, fill=fill)

    def _fcl_distance(self, centers: np.ndarray, yaws: np.ndarray, half_length: float, half_width: float,
                      signed: bool, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """fcl's distances of boxes ``rows`` and the nearest points of all boxes (NaN outside ``rows``), in 2-D."""
        n = centers.shape[0]
        p_body = np.full((n, 3), np.nan)
        p_obst = np.full((n, 3), np.nan)
        dist = np.empty(len(rows))
        if not len(rows):
            return dist, p_body[:, :2].copy(), p_obst[:, :2].copy()
        request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=bool(signed))
        manager = self._manager
        callback = fcl.defaultDistanceCallback
        for j, box in _placed_box(centers[rows], yaws[rows], half_length, half_width):
            data = fcl.DistanceData(request, fcl.DistanceResult())
            manager.distance(box, data, callback)
            result = data.result
            dist[j] = result.min_distance
            # The manager calls back with (tree object, query): point 0 is the obstacle's.
            obstacle_point, body_point = result.nearest_points
            p_obst[rows[j]] = obstacle_point
            p_body[rows[j]] = body_point
        return dist, p_body[:, :2].copy(), p_obst[:, :2].copy()

    def distance_within(self, centers: np.ndarray, yaws: np.ndarray, half_length, half_width,
                        reach) -> np.ndarray:
        """Exact distance [m] from each oriented box to the obstacles and the outside, where below ``reach``.

        The unsigned distance of :meth:`distance` (0 when touching or
        overlapping, 0 for a box not wholly inside the map), computed in numpy
        without fcl: the box against the obstacle rectangles near it (a bucket
        index of the rectangles, buckets of the largest ``reach`` + the largest
        box's circumradius; the separating-axis test, then vertex distances), and
        against the map's edges by its corners. For the many boxes a search
        asks about at once: fcl's manager calls back into Python for every
        candidate pair (measured on the Nav2 warehouse, boxes 0-0.3 m from the
        racks: 31 us a box with fcl, 5 us here, the same distances to 1e-14 m).
        Even one box costs numpy less than fcl's query here (the nine buckets'
        candidates are gathered at once, and the box's extent stands for its
        corners). Verification keeps fcl, as the independent check. Where the
        distance is ``reach`` or more the value is only known to be at least ``reach``.

        Parameters
        ----------
        centers, yaws
            The boxes' centres (N, 2) and headings (N,), as for :meth:`distance` (m, rad).
        half_length, half_width : float or array_like (N,)
            The boxes' half sizes (m): one size for all, or one per box (the
            units of a chain asked about in one call, so that the fixed cost
            is paid once).
        reach : float or array_like (N,)
            Distances of interest lie below this (m, > 0), for all boxes or per box.

        Returns
        -------
        numpy.ndarray
            ``(N,)`` [m], exact below ``reach``, else ``>= reach``.
        """
        centers, yaws = _poses(centers, yaws)
        n = centers.shape[0]
        hl, hw, limit = (_per_box(v, n) for v in (half_length, half_width, reach))
        ox, oy, oyaw = self.grid.origin
        # into the map's own axes, where the rectangles are axis-aligned
        if oyaw == 0.0:
            px, py, heading = centers[:, 0], centers[:, 1], yaws
        else:
            c, s = math.cos(oyaw), math.sin(oyaw)
            rx, ry = centers[:, 0] - ox, centers[:, 1] - oy
            px, py, heading = c * rx + s * ry + ox, -s * rx + c * ry + oy, yaws - oyaw
        cos_h, sin_h = np.cos(heading), np.sin(heading)
        # the box's axis-aligned extent: its corners are the centre +- (ex, ey) at the extremes
        ex = hl * np.abs(cos_h) + hw * np.abs(sin_h)
        ey = hl * np.abs(sin_h) + hw * np.abs(cos_h)
        # the outside: a convex box inside the map is nearest the map's edge at a corner, i.e. at its extent
        x0, y0 = ox, oy
        x1, y1 = ox + self.grid.width_m, oy + self.grid.height_m
        edge = np.minimum(np.minimum(px - ex - x0, x1 - px - ex), np.minimum(py - ey - y0, y1 - py - ey))
        out = np.minimum(limit, np.maximum(edge, 0.0))
        ids = np.flatnonzero(out > 0.0)
        if not ids.size or not len(self.rectangles):
            return out
        size, first, members, shape = self._buckets(float(limit.max()) + float(np.hypot(hl, hw).max()))
        span_x, span_y = ex[ids] + limit[ids], ey[ids] + limit[ids]
        # bucket ranges clamped onto the index (np.clip's wrapper costs more than the two ufuncs)
        bx0 = np.minimum(np.maximum(np.floor((px[ids] - span_x - x0) / size), 0), shape[0] - 1).astype(np.int64)
        by0 = np.minimum(np.maximum(np.floor((py[ids] - span_y - y0) / size), 0), shape[1] - 1).astype(np.int64)
        bx1 = np.minimum(np.maximum(np.floor((px[ids] + span_x - x0) / size), 0), shape[0] - 1).astype(np.int64)
        by1 = np.minimum(np.maximum(np.floor((py[ids] + span_y - y0) / size), 0), shape[1] - 1).astype(np.int64)
        # buckets are at least as large as a box's circumradius and the reach: three at most per axis, all
        # nine offsets at once
        three = np.arange(3)
        bx = bx0[:, None, None] + three[None, :, None]
        by = by0[:, None, None] + three[None, None, :]
        ok = (bx <= bx1[:, None, None]) & (by <= by1[:, None, None])  # (M, 3, 3)
        b = (bx * shape[1] + by)[ok]
        counts = first[b + 1] - first[b]
        total = int(counts.sum())
        if not total:
            return out
        # each bucket's members first[b] .. first[b + 1] - 1, one row per (box, member)
        ends = np.cumsum(counts)
        within = np.arange(total) - np.repeat(ends - counts, counts)
        rect = members[np.repeat(first[b], counts) + within]
        boxes = np.repeat(np.broadcast_to(ids[:, None, None], ok.shape)[ok], counts)
        # the gap between the box's extent and a rectangle bounds the distance from below: most pairs stop here
        r = self.rectangles
        qx, qy, sx, sy = px[boxes], py[boxes], ex[boxes], ey[boxes]
        gx = np.maximum(np.maximum(r[rect, 0] - (qx + sx), (qx - sx) - r[rect, 2]), 0.0)
        gy = np.maximum(np.maximum(r[rect, 1] - (qy + sy), (qy - sy) - r[rect, 3]), 0.0)
        close = np.flatnonzero(gx * gx + gy * gy < np.square(out[boxes]))
        if not close.size:
            return out
        boxes, rect = boxes[close], rect[close]
        d = _box_rectangle_distance(px[boxes], py[boxes], cos_h[boxes], sin_h[boxes], hl[boxes], hw[boxes],
                                    r[rect])
        np.minimum.at(out, boxes, d)
        return out

    def clear_of(self, x: float, y: float, yaw: float, half_length: float, half_width: float,
                 clearance: float) -> bool:
        """Whether one oriented box keeps more than ``clearance`` (m) from every obstacle and from the outside.

        The decision :meth:`distance_within` would give for one box, without
        fcl and without computing more than it must: the map's edges by the
        box's extent, then the obstacle rectangles of the buckets around the
        box (buckets of ``clearance`` + the box's circumradius), each first by
        its gap to the box's extent, then exactly (the separating-axis test
        and vertex distances of stage 2's box distances, in plain floats: for
        one box numpy's cost per call exceeds fcl's). For callers that ask
        about one pose at a time (OMPL's validity callback). Conservative against
        fcl: a box is clear only when its exact distance exceeds
        ``clearance`` by :data:`CLEAR_SLACK`, more than the two computations
        differ by.

        Parameters
        ----------
        x, y, yaw : float
            The box's centre (m) and heading (rad), in the map's world frame.
        half_length, half_width : float
            The box (m).
        clearance : float
            Required distance (m, >= 0).
        """
        need = float(clearance) + CLEAR_SLACK
        ox, oy, oyaw = self.grid.origin
        c0, s0 = math.cos(oyaw), math.sin(oyaw)
        # into the map's own axes, where the rectangles are axis-aligned and the map is [0, w] x [0, h]
        lx, ly = c0 * (x - ox) + s0 * (y - oy), -s0 * (x - ox) + c0 * (y - oy)
        heading = yaw - oyaw
        c, s = math.cos(heading), math.sin(heading)
        ex, ey = abs(c) * half_length + abs(s) * half_width, abs(s) * half_length + abs(c) * half_width
        # the outside: a convex box is nearest the map's edge at a corner, i.e. at its axis-aligned extent
        if min(lx - ex, self.grid.width_m - lx - ex, ly - ey, self.grid.height_m - ly - ey) <= need:
            return False
        if not len(self.rectangles):
            return True
        size, first, members, shape = self._buckets(need + math.hypot(half_length, half_width))
        # every rectangle within `need` of the box lies within `size` of its centre: in the 3 x 3 buckets around it
        bx, by = int(lx // size), int(ly // size)
        columns, rows = range(max(bx - 1, 0), min(bx + 2, shape[0])), range(max(by - 1, 0), min(by + 2, shape[1]))
        picks = [members[first[i * shape[1] + j]:first[i * shape[1] + j + 1]] for i in columns for j in rows]
        ids = np.concatenate(picks) if picks else np.empty(0, np.int64)
        if not ids.size:
            return True
        px, py = lx + ox, ly + oy  # the rectangles are in the map's axes about its origin
        corners = [(px + sx * half_length * c - sy * half_width * s, py + sx * half_length * s + sy * half_width * c)
                   for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
        need2 = need * need
        for r0, r1, r2, r3 in self.rectangles[ids].tolist():
            # the gap between the box's extent and the rectangle bounds their distance from below: most stop here
            gx, gy = max(r0 - (px + ex), (px - ex) - r2, 0.0), max(r1 - (py + ey), (py - ey) - r3, 0.0)
            if gx * gx + gy * gy > need2:
                continue
            if _one_box_rectangle_distance(px, py, c, s, half_length, half_width, corners, r0, r1, r2, r3) <= need:
                return False
        return True

    def _buckets(self, least: float):
        """A bucket index of the obstacle rectangles in the map's axes: buckets of side >= ``least`` (m), kept."""
        cache = self.__dict__.setdefault("_bucket_cache", {})
        size = max(0.25, math.ceil(least / 0.25) * 0.25)
        if size not in cache:
            ox, oy, _ = self.grid.origin
            shape = (max(1, math.ceil(self.grid.width_m / size)), max(1, math.ceil(self.grid.height_m / size)))
            r = self.rectangles
            lo = np.clip(np.floor((r[:, :2] - np.array([ox, oy])) / size).astype(np.int64), 0, np.array(shape) - 1)
            hi = np.clip(np.floor((r[:, 2:] - np.array([ox, oy])) / size).astype(np.int64), 0, np.array(shape) - 1)
            pairs = [(bx * shape[1] + by, i) for i, (a, b) in enumerate(zip(lo.tolist(), hi.tolist()))
                     for bx in range(a[0], b[0] + 1) for by in range(a[1], b[1] + 1)]
            bucket = np.array([p[0] for p in pairs], np.int64)
            rect = np.array([p[1] for p in pairs], np.int64)
            order = np.argsort(bucket, kind="stable")
            first = np.searchsorted(bucket[order], np.arange(shape[0] * shape[1] + 1))
            cache[size] = (size, first, rect[order], shape)
        return cache[size]

    def collides(self, centers: np.ndarray, yaws: np.ndarray, half_length: float, half_width: float) -> np.ndarray:
        """Whether each oriented box touches or overlaps an obstacle or leaves the map.

        Parameters
        ----------
        centers, yaws, half_length, half_width
            The boxes, as for :meth:`distance` (m, rad).

        Returns
        -------
        numpy.ndarray
            ``(N,)`` bool.
        """
        centers, yaws = _poses(centers, yaws)
        out = np.empty(centers.shape[0], dtype=bool)
        request = fcl.CollisionRequest()
        manager = self._manager
        callback = fcl.defaultCollisionCallback
        for i, box in _placed_box(centers, yaws, half_length, half_width):
            data = fcl.CollisionData(request, fcl.CollisionResult())
            manager.collide(box, data, callback)
            out[i] = data.result.is_collision
        # A centre outside the map means the box overlaps the outside even when
        # it is beyond the walls' reach.
        out |= ~self.grid.contains(centers)
        return out



def _per_box(value, n: int) -> np.ndarray:
    """A float or an (n,) array of floats as an (n,) array."""
    out = np.asarray(value, float)
    if out.ndim == 0:
        return np.full(n, float(out))
    if out.shape != (n,):
        raise ValueError(f"a size or reach per box must have shape ({n},), got {out.shape}")
    return out


def _one_box_rectangle_distance(px: float, py: float, c: float, s: float, half_length: float, half_width: float,
                                corners, x0: float, y0: float, x1: float, y1: float) -> float:
    """:func:`_box_rectangle_distance` for one box and one rectangle, in plain floats (no numpy per-call cost).

    ``(px, py)`` the box's centre, ``c, s`` the cosine and sine of its
    heading, ``corners`` its four corners; the rectangle ``[x0, x1] x [y0, y1]``.
    """
    mx, my, hx, hy = 0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * (x1 - x0), 0.5 * (y1 - y0)
    rx, ry = px - mx, py - my
    ac, as_ = abs(c), abs(s)
    apart = (abs(rx) > hx + half_length * ac + half_width * as_ or abs(ry) > hy + half_length * as_ + half_width * ac
             or abs(rx * c + ry * s) > half_length + hx * ac + hy * as_
             or abs(-rx * s + ry * c) > half_width + hx * as_ + hy * ac)
    if not apart:
        return 0.0
    # disjoint convex polygons: a vertex of one attains the distance to the other
    best = min(math.hypot(max(abs(qx - mx) - hx, 0.0), max(abs(qy - my) - hy, 0.0)) for qx, qy in corners)
    for qx, qy in ((x0, y0), (x1, y0), (x1, y1), (x0, y1)):
        dx, dy = qx - px, qy - py
        best = min(best, math.hypot(max(abs(dx * c + dy * s) - half_length, 0.0),
                                    max(abs(-dx * s + dy * c) - half_width, 0.0)))
    return best


def _box_rectangle_distance(px: np.ndarray, py: np.ndarray, c: np.ndarray, s: np.ndarray, half_length: np.ndarray,
                            half_width: np.ndarray, rects: np.ndarray) -> np.ndarray:
    """Exact distance [m] between oriented boxes and axis-aligned rectangles, pairwise; 0 where they overlap.

    Overlap by the separating-axis test on the four axes of the pair;
    otherwise the distance of two disjoint convex polygons, which a vertex of
    one of them attains: the least of every vertex's distance to the other.
    The boxes (P,): centres ``px, py``, the cosine ``c`` and sine ``s`` of
    their headings, half sizes (m); ``rects`` (P, 4) ``[x_min, y_min, x_max, y_max]``.
    """
    ac, as_ = np.abs(c), np.abs(s)
    hx, hy = 0.5 * (rects[:, 2] - rects[:, 0]), 0.5 * (rects[:, 3] - rects[:, 1])
    rx, ry = px - 0.5 * (rects[:, 0] + rects[:, 2]), py - 0.5 * (rects[:, 1] + rects[:, 3])
    along = rx * c + ry * s
    across = -rx * s + ry * c
    apart = ((np.abs(rx) > hx + half_length * ac + half_width * as_)
             | (np.abs(ry) > hy + half_length * as_ + half_width * ac)
             | (np.abs(along) > half_length + hx * ac + hy * as_)
             | (np.abs(across) > half_width + hx * as_ + hy * ac))
    sign_a = np.array([1.0, -1.0, -1.0, 1.0])
    sign_b = np.array([1.0, 1.0, -1.0, -1.0])
    # the box's corners against the rectangle (relative to its middle)
    la, lb = (half_length * c)[:, None], (half_width * s)[:, None]
    ma, mb = (half_length * s)[:, None], (half_width * c)[:, None]
    qx = rx[:, None] + sign_a * la - sign_b * lb
    qy = ry[:, None] + sign_a * ma + sign_b * mb
    to_rect = np.hypot(np.maximum(np.abs(qx) - hx[:, None], 0.0), np.maximum(np.abs(qy) - hy[:, None], 0.0)).min(axis=1)
    # the rectangle's corners against the box, in the box's frame
    u = -along[:, None] + sign_a * (hx * c)[:, None] + sign_b * (hy * s)[:, None]
    v = -across[:, None] - sign_a * (hx * s)[:, None] + sign_b * (hy * c)[:, None]
    to_box = np.hypot(np.maximum(np.abs(u) - half_length[:, None], 0.0),
                      np.maximum(np.abs(v) - half_width[:, None], 0.0)).min(axis=1)
    return np.where(apart, np.minimum(to_rect, to_box), 0.0)


def _placed_box(centers: np.ndarray, yaws: np.ndarray, half_length: float, half_width: float):
    """One fcl query box, placed at every pose in turn: yields ``(i, box)``."""
    box = _box_object(half_length, half_width, PENETRATION_CAP)
    quats, trans = _transforms(centers, yaws)
    set_rotation, set_translation = box.setQuatRotation, box.setTranslation
    for i in range(centers.shape[0]):
        set_rotation(quats[i])
        set_translation(trans[i])
        yield i, box


def box_distance(
    c1: np.ndarray,
    yaw1: np.ndarray,
    hl1: float | np.ndarray,
    hw1: float | np.ndarray,
    c2: np.ndarray,
    yaw2: np.ndarray,
    hl2: float | np.ndarray,
    hw2: float | np.ndarray,
    *,
    signed: bool = True,
) -> DistanceResult:
    """Distance between pairs of oriented boxes (e.g. two units of one vehicle).

    Parameters
    ----------
    c1, c2 : array_like, shape (N, 2)
        Box centres [m].
    yaw1, yaw2 : array_like, shape (N,)
        Headings [rad].
    hl1, hw1, hl2, hw2 : float or array_like of shape (N,)
        Half sizes [m].
    signed : bool, default True
        Report the exact penetration depth (negative) for overlapping pairs;
        otherwise overlapping pairs get 0 and NaN points.

    Returns
    -------
    DistanceResult
        ``point_on_body`` lies on box 1, ``point_on_obstacle`` on box 2.

    Notes
    -----
    Unlike :meth:`ObstacleWorld.distance`, the penetration depth here is exact:
    the boxes are made thicker in z than any 2-D overlap between them can be
    deep (a depth never exceeds twice the largest half size).
    """
    c1, yaw1 = _poses(c1, yaw1)
    c2, yaw2 = _poses(c2, yaw2)
    n = c1.shape[0]
    if c2.shape[0] != n:
        raise ValueError(f"c1 and c2 must hold the same number of boxes, got {n} and {c2.shape[0]}")
    sizes = [np.broadcast_to(np.asarray(v, dtype=float), (n,)) for v in (hl1, hw1, hl2, hw2)]
    for name, values in zip(("hl1", "hw1", "hl2", "hw2"), sizes):
        bad = ~(np.isfinite(values) & (values > 0))
        if bad.any():
            raise VehicleError(name, float(values[bad][0]), "must be a finite length > 0 [m]")
    thickness = 4.0 * max(float(v.max()) for v in sizes) + 1.0 if n else 1.0
    q1, t1 = _transforms(c1, yaw1)
    q2, t2 = _transforms(c2, yaw2)
    dist = np.empty(n)
    p1 = np.full((n, 3), np.nan)
    p2 = np.full((n, 3), np.nan)
    request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=bool(signed))
    key1 = key2 = None
    o1: Any = None
    o2: Any = None
    for i in range(n):
        size1 = (sizes[0][i], sizes[1][i])
        size2 = (sizes[2][i], sizes[3][i])
        if size1 != key1:
            o1, key1 = fcl.CollisionObject(fcl.Box(2 * size1[0], 2 * size1[1], thickness)), size1
        if size2 != key2:
            o2, key2 = fcl.CollisionObject(fcl.Box(2 * size2[0], 2 * size2[1], thickness)), size2
        o1.setQuatRotation(q1[i])
        o1.setTranslation(t1[i])
        o2.setQuatRotation(q2[i])
        o2.setTranslation(t2[i])
        result = fcl.DistanceResult()
        dist[i] = fcl.distance(o1, o2, request, result)
        p1[i], p2[i] = result.nearest_points
    colliding = dist <= 0.0
    if not signed:
        dist[colliding] = 0.0
        p1[colliding] = np.nan
        p2[colliding] = np.nan
    return DistanceResult(dist, p1[:, :2].copy(), p2[:, :2].copy(), colliding)


# ---------------------------------------------------------------------- helpers
def _yaw_quaternion(yaw: float) -> np.ndarray:
    return np.array([math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)])


def _poses(centers, yaws) -> tuple[np.ndarray, np.ndarray]:
    centers = np.asarray(centers, dtype=float)
    if centers.ndim == 1:
        centers = centers.reshape(1, -1)
    if centers.ndim != 2 or centers.shape[1] != 2:
        raise ValueError(f"centers must have shape (N, 2), got {np.shape(centers)}")
    yaws = np.broadcast_to(np.asarray(yaws, dtype=float), (centers.shape[0],))
    return centers, yaws


def _transforms(centers: np.ndarray, yaws: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit quaternions (w, x, y, z) about z and 3-D translations, one row per pose."""
    n = centers.shape[0]
    quats = np.zeros((n, 4))
    quats[:, 0] = np.cos(0.5 * yaws)
    quats[:, 3] = np.sin(0.5 * yaws)
    trans = np.zeros((n, 3))
    trans[:, :2] = centers
    return quats, trans


def _box_object(half_length: float, half_width: float, thickness: float) -> fcl.CollisionObject:
    sizes = []
    for name, value in (("half_length", half_length), ("half_width", half_width)):
        sizes.append(real(value, name, VehicleError, low=0.0, low_open=True, unit="m"))
    return fcl.CollisionObject(fcl.Box(2.0 * sizes[0], 2.0 * sizes[1], thickness))
