"""Tractor paths by sampling-based planning (OMPL) on Dubins / Reeds-Shepp spaces.

This is the only module that imports ``ompl``. :func:`plan_tractor` plans the
tractor alone, as a car of minimum turning radius ``r``: forward-only Dubins
curves (``DubinsStateSpace(r, isSymmetric=False)``; the symmetric variant
would drive half of its motions backwards) or, with ``allow_reverse``,
Reeds-Shepp curves. The result is a :class:`~planner.kinematics.TractorPath`
whose constant-curvature segments are recovered exactly from OMPL.

Validity model
--------------
The tractor's body rectangle (:class:`~planner.vehicle.Body`) is covered by
``n = ceil(1.5 * length / width)`` equal circles centred on its long axis
(:func:`planner.footprint.covering_circles`). A pose is valid iff every
circle centre lies in the map and, for every circle,
``distance_field(centre) - cell_diagonal - radius - clearance > 0``. The
grid's distance field is centre-to-centre and counts the world outside the
map as an obstacle, so the map edge is an obstacle like any other; taking one
cell diagonal off makes it a lower bound on the true distance (this is
:func:`planner.footprint.clearance_lower_bound`, evaluated scalar-wise on the
field's buffer). Circles over-cover the rectangle by ``radius - width / 2``
(the *covering slack*, about 20 % of the half width here), so the check is
conservative and cheap: a few array look-ups per pose, ~1.5-3 us.

OMPL checks a motion at poses at most ``check_resolution`` metres apart along
the path. So that nothing between two checked poses can touch, the planner
demands a *sampling margin* on top of ``clearance``: half a step times the
fastest a circle centre moves per metre of the axle's arc
(``sqrt(1 + (offset / r)**2)``). Hence any returned path passes
:func:`tractor_path_valid` at every finer step, except within one step of a
start or goal that is itself closer than ``clearance + margin`` (those two
poses are only required to meet the nominal clearance).

``forbidden`` discs (x, y, radius) apply to the tractor's **axle reference
point**: it must stay outside each disc (radius grown by half a step, for the
same reason). A disc that already contains the start or goal reference point
is ignored: the tractor has to be there anyway.

Seeding and reproducibility (measured, ompl 2.0.1)
--------------------------------------------------
``ompl.util.RNG.setSeed(s)`` re-seeds OMPL's global *seed generator*: every
RNG constructed afterwards (state samplers, planners, path simplifier) draws
its seed from it. OMPL logs "Random number generation already started" when
it is called a second time in a process, but that message is about RNGs that
already exist, not about new ones. Because :func:`plan_tractor` builds a fresh
state space, setup and planner after calling ``setSeed``, planning the same
query twice in one process gives the identical path, even after unseeded
planning or other RNG use in between, and so does planning it in two separate
processes (``tests/test_planning.py`` checks both). OMPL ignores seed 0, so
``query.seed`` ``s >= 0`` is passed as ``s + 1``.

Time-limited runs stop after a varying number of iterations, so their paths
vary with machine load. With ``max_iterations`` set the run stops on a count of
termination-condition evaluations (about one per planner iteration) and the
simplifier runs to completion instead of against a
clock: the path is then bit-identical for the same seed and inputs, as long
as the generous ``time_limit`` safety cap does not fire first.

Segment recovery
----------------
OMPL does not expose Dubins / Reeds-Shepp segment types and lengths, but
``space.interpolate(a, b, t, out)`` is exact and proportional to arc length.
Each edge is bisected until every piece is reproduced (to 1e-11 m, 1e-12 rad)
by one of the six motions {left, straight, right} x {forward, reverse}; that
gives the word and approximate lengths, which Gauss-Newton on the edge's end
pose then makes exact. Recovered paths end at the goal to ~1e-12 m and follow
``interpolate`` to ~1e-12 m. Where OMPL's own Dubins curve misses its end
state (nearly empty turns, up to ~1e-5 m measured), the recovered path still
ends at the state and stays within twice that miss of OMPL's curve.
"""

from __future__ import annotations

import enum
import math
import numbers
import time
import weakref
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from .errors import ConfigError
from .footprint import clearance_lower_bound, covering_circles
from .kinematics import Pose, Segment, TractorPath
from .maps import OccupancyGrid
from .vehicle import Body

__all__ = [
    "PlannerName",
    "TractorQuery",
    "TractorStatus",
    "TractorPlan",
    "plan_tractor",
    "tractor_path_valid",
    "CurveMetric",
]


class PlannerName(str, enum.Enum):
    """OMPL geometric planners that behave on (asymmetric) Dubins spaces."""

    BITSTAR = "bitstar"
    RRTCONNECT = "rrtconnect"
    RRTSTAR = "rrtstar"
    INFORMED_RRTSTAR = "informedrrtstar"


_PLANNER_CLASSES = {
    PlannerName.BITSTAR: og.BITstar,
    PlannerName.RRTCONNECT: og.RRTConnect,
    PlannerName.RRTSTAR: og.RRTstar,
    PlannerName.INFORMED_RRTSTAR: og.InformedRRTstar,
}

# Planners OMPL has that were tried on Dubins spaces and must not be offered:
# PRM/PRM* build an undirected roadmap (invalid paths on Dubins, deadlock with a
# Python termination condition), AORRTC segfaults on Dubins, FMT/BFMT are slow.
_REJECTED = {
    "prm": "returns invalid paths on Dubins (undirected roadmap)",
    "prmstar": "returns invalid paths on Dubins (undirected roadmap)",
    "aorrtc": "crashes on Dubins state spaces",
    "fmt": "too slow on Dubins state spaces",
    "bfmt": "too slow on Dubins state spaces",
}


def _planner_name(value) -> PlannerName:
    if isinstance(value, PlannerName):
        return value
    key = str(value).strip().lower().replace("-", "").replace("_", "").replace("*", "star")
    try:
        return PlannerName(key)
    except ValueError:
        choices = ", ".join(p.value for p in PlannerName)
        why = _REJECTED.get(key)
        reason = f"not supported: {why}" if why else "unknown planner"
        raise ConfigError("planner", value, f"{reason} (choose from {choices})") from None


class TractorStatus(str, enum.Enum):
    """Outcome of :func:`plan_tractor`. Only ``EXACT`` comes with a path."""

    EXACT = "exact"
    APPROXIMATE = "approximate"  # OMPL got close to the goal only: not a success
    NO_SOLUTION = "no_solution"
    TIMEOUT = "no_solution"  # alias: the budget ran out without a solution
    INVALID_START = "invalid_start"
    INVALID_GOAL = "invalid_goal"
    START_OUTSIDE_MAP = "start_outside_map"
    GOAL_OUTSIDE_MAP = "goal_outside_map"


def _finite(x) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_)) and math.isfinite(x)


def _whole(x) -> bool:
    return isinstance(x, numbers.Integral) and not isinstance(x, (bool, np.bool_))


@dataclass(frozen=True, kw_only=True)
class TractorQuery:
    """One tractor planning problem (lengths in m, angles in rad, times in s).

    Attributes
    ----------
    start, goal : Pose
        Poses of the tractor's axle reference point; reached exactly.
    turning_radius : float
        Minimum turning radius r (m); every segment has curvature 0 or +-1/r.
    footprint : Body
        The tractor's body rectangle relative to its axle reference point.
    allow_reverse : bool
        Reeds-Shepp curves (with reverse segments) instead of forward Dubins.
    planner : PlannerName or str
        ``bitstar`` (default), ``rrtconnect``, ``rrtstar``, ``informedrrtstar``.
    time_limit : float
        Budget of the OMPL solve (s, > 0); also the safety cap when
        ``max_iterations`` is set.
    seed : int
        OMPL seed, an integer in [0, 2**32 - 2].
    clearance : float
        Extra margin (m, >= 0) between the body and obstacles or the map edge.
    check_resolution : float or None
        Spacing (m) of the poses checked along each motion; default the map's
        cell size.
    max_iterations : int or None
        Stop after this many termination-condition evaluations (about one per
        planner iteration) instead of on time, for bit-exact reproducibility.
    simplify : bool
        Shorten the solution with OMPL's simplifier (kept only if it re-checks
        valid).
    forbidden : tuple of (x, y, radius)
        Discs (m) the axle reference point must not enter.
    improve_time : float or None
        Stop this long (s) after the first solution instead of using the whole
        ``time_limit`` to optimise it (ignored with ``max_iterations``).
    """

    start: Pose
    goal: Pose
    turning_radius: float
    footprint: Body
    allow_reverse: bool = False
    planner: PlannerName = PlannerName.BITSTAR
    time_limit: float = 1.0
    seed: int = 0
    clearance: float = 0.0
    check_resolution: float | None = None
    max_iterations: int | None = None
    simplify: bool = True
    forbidden: tuple[tuple[float, float, float], ...] = ()
    improve_time: float | None = None

    def __post_init__(self):
        if self.improve_time is not None and not (_finite(self.improve_time) and self.improve_time >= 0):
            raise ConfigError("improve_time", self.improve_time, "must be a number of seconds >= 0")
        object.__setattr__(self, "planner", _planner_name(self.planner))
        for name in ("start", "goal"):
            pose = getattr(self, name)
            if not isinstance(pose, Pose) or not all(_finite(v) for v in (pose.x, pose.y, pose.yaw)):
                raise ConfigError(name, pose, "must be a Pose of finite numbers (m, m, rad)")
        if not (_finite(self.turning_radius) and self.turning_radius > 0):
            raise ConfigError("turning_radius", self.turning_radius, "must be a positive number of metres")
        if not (_finite(self.time_limit) and self.time_limit > 0):
            raise ConfigError("time_limit", self.time_limit, "must be a positive number of seconds")
        if not (_whole(self.seed) and 0 <= self.seed < 2**32 - 1):
            raise ConfigError("seed", self.seed, "must be an integer in [0, 2**32 - 2]")
        object.__setattr__(self, "seed", int(self.seed))
        if not (_finite(self.clearance) and self.clearance >= 0):
            raise ConfigError("clearance", self.clearance, "must be a number of metres >= 0")
        if self.check_resolution is not None and not (_finite(self.check_resolution) and self.check_resolution > 0):
            raise ConfigError("check_resolution", self.check_resolution, "must be a positive number of metres")
        if self.max_iterations is not None:
            if not (_whole(self.max_iterations) and self.max_iterations > 0):
                raise ConfigError("max_iterations", self.max_iterations, "must be a positive integer")
            object.__setattr__(self, "max_iterations", int(self.max_iterations))
        body = self.footprint
        if not isinstance(body, Body) or not (
            _finite(body.front) and _finite(body.rear) and _finite(body.width)
            and body.length > 0 and body.width > 0
        ):
            raise ConfigError("footprint", body, "must be a Body with front + rear > 0 and width > 0 (m)")
        discs = tuple(tuple(d) for d in self.forbidden)
        for k, disc in enumerate(discs):
            if len(disc) != 3 or not all(_finite(v) for v in disc) or not disc[2] > 0:
                raise ConfigError(f"forbidden[{k}]", disc, "must be (x, y, radius) in metres with radius > 0")
        object.__setattr__(self, "forbidden", tuple(tuple(float(v) for v in d) for d in discs))


@dataclass(frozen=True)
class TractorPlan:
    """What :func:`plan_tractor` found.

    Attributes
    ----------
    status : TractorStatus
    path : TractorPath or None
        Only for ``EXACT``; it starts at ``query.start`` and ends at
        ``query.goal`` (to ~1e-12 m).
    length : float or None
        Path length (m).
    time_to_first_solution : float or None
        Seconds from the start of the OMPL solve to its first exact solution.
    planning_time : float
        Wall time of the whole call (s): set-up, solve, simplify, recovery.
    planner : PlannerName
    seed : int
    iterations : int or None
        The planner's own iteration count where it reports one (BIT*, RRT*),
        otherwise the number of termination-condition evaluations.
    simplified : bool
        Whether the returned path is the simplified one.
    reason : str
        One line for people.
    """

    status: TractorStatus
    path: TractorPath | None
    length: float | None
    time_to_first_solution: float | None
    planning_time: float
    planner: PlannerName
    seed: int
    iterations: int | None = None
    simplified: bool = False
    reason: str = ""

    @property
    def ok(self) -> bool:
        return self.status is TractorStatus.EXACT


# ------------------------------------------------------------- the footprint


def _circle_count(body: Body) -> int:
    """Covering circles for a body: ``ceil(1.5 * length / width)``, at most 16.

    That keeps the covering slack ``radius - width / 2`` near 20 % of the half
    width (the default of :func:`planner.footprint.covering_circles`, one
    circle per width of length, leaves up to 41 %): a tighter check for about
    one more array look-up per pose.
    """
    return int(min(16, max(1, math.ceil(1.5 * body.length / body.width - 1e-9))))


def _axle_circles(body: Body) -> tuple[np.ndarray, float, int]:
    """Covering circles of ``body``: centres ahead of the axle point (m), radius (m), count."""
    n = _circle_count(body)
    offsets, radius = covering_circles(body.half_length, body.half_width, n)
    return offsets + body.center_offset, float(radius), n


def _sampling_margin(offsets: np.ndarray, turning_radius: float, step: float) -> float:
    """Largest distance (m) a circle centre can be from the nearest checked pose.

    Checked poses are at most ``step`` apart along the axle's path; a point
    ``o`` ahead of the axle moves ``sqrt(1 + (o * kappa)**2)`` metres per metre
    of axle arc at curvature ``kappa <= 1 / r``.
    """
    speed = float(np.max(np.sqrt(1.0 + (np.asarray(offsets) / turning_radius) ** 2)))
    return 0.5 * step * speed


# ----------------------------------------------------------- the distance field


class _Field:
    """The grid's distance field as plain numbers and a flat buffer.

    OMPL callbacks must capture no OMPL object nor anything that refers back
    to one (reference cycles, nanobind leak warnings at exit), and a scalar
    ``grid.distance_at`` call costs more than a whole pose check; this holds
    what the scalar check reads directly.

    ``distance_field()`` is a centre-to-centre distance that already counts
    the world outside the map as an obstacle; the distance from a point to
    the obstacle *area* is at least the value of its cell minus one cell
    diagonal (``cell_margin``), see :meth:`OccupancyGrid.distance_field`.
    """

    def __init__(self, grid: OccupancyGrid):
        dist = np.ascontiguousarray(grid.distance_field(), dtype=np.float64)
        self.rows, self.cols = dist.shape
        self.res = float(grid.resolution)
        ox, oy, oyaw = grid.origin
        self.ox, self.oy = float(ox), float(oy)
        self.cos0, self.sin0 = math.cos(oyaw), math.sin(oyaw)
        self.array = dist
        self.flat = memoryview(dist.reshape(-1))
        self.cell_margin = math.sqrt(2.0) * self.res


# as in planner.footprint: absorbs rounding in the field and transforms
_ROUNDING_SLACK = 1e-9

_FIELDS: "weakref.WeakKeyDictionary[OccupancyGrid, _Field]" = weakref.WeakKeyDictionary()


def _field(grid: OccupancyGrid) -> _Field:
    # grids compare by identity (eq=False), so they key a cache; the repair loop
    # plans on the same grid several times
    fld = _FIELDS.get(grid)
    if fld is None:
        fld = _FIELDS[grid] = _Field(grid)
    return fld


def _make_core(fld: _Field, offsets: np.ndarray, radius: float, clearance: float,
               forbidden: Sequence[tuple[float, float, float]],
               exact_valid: Callable[[float, float, float], bool] | None, slack: float):
    """A scalar ``valid(x, y, yaw) -> bool`` that closes over plain numbers only.

    Valid iff the axle point is outside every forbidden disc and, for every
    covering circle, ``field(centre) - cell_margin - radius - clearance > 0``.
    When that fails by less than ``slack`` and ``exact_valid`` is given, the
    exact check decides.
    """
    offs = tuple(float(o) for o in offsets)
    need = float(radius + clearance + fld.cell_margin + _ROUNDING_SLACK)
    ox, oy, c0, s0 = fld.ox, fld.oy, fld.cos0, fld.sin0
    inv = 1.0 / fld.res
    rows, cols = fld.rows, fld.cols
    flat = fld.flat
    discs = tuple((float(x), float(y), float(r) * float(r)) for x, y, r in forbidden)
    exact = exact_valid
    floor = -float(slack) if exact is not None else 0.0
    cos, sin = math.cos, math.sin

    def valid(x: float, y: float, yaw: float) -> bool:
        for fx, fy, fr2 in discs:
            dx, dy = x - fx, y - fy
            if dx * dx + dy * dy < fr2:
                return False
        # axle point and heading in the map's frame, in cells
        rx, ry = x - ox, y - oy
        u0, v0 = (c0 * rx + s0 * ry) * inv, (c0 * ry - s0 * rx) * inv
        c, s = cos(yaw), sin(yaw)
        du, dv = (c0 * c + s0 * s) * inv, (c0 * s - s0 * c) * inv
        worst = math.inf
        for o in offs:
            u, v = u0 + o * du, v0 + o * dv
            if u < 0.0 or v < 0.0 or u >= cols or v >= rows:
                return False  # a circle centre off the map: outside is a collision
            m = flat[int(v) * cols + int(u)] - need
            if m < worst:
                if m <= floor:
                    return False
                worst = m
        if worst > 0.0:
            return True
        return bool(exact(x, y, yaw))

    return valid


def _pose_margins(grid: OccupancyGrid, poses: np.ndarray, body: Body, clearance: float) -> np.ndarray:
    """Margin (m) of each pose over ``clearance``, by :func:`planner.footprint.clearance_lower_bound`.

    That is the grid module's own vectorised bound (``distance_at``), not the
    flat buffer of the planner's callback, so that it re-checks independently.
    """
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    centres = poses[:, :2] + body.center_offset * np.stack([np.cos(poses[:, 2]), np.sin(poses[:, 2])], axis=-1)
    bound = clearance_lower_bound(grid, centres, poses[:, 2], body.half_length, body.half_width,
                                  _circle_count(body))
    return bound - clearance


def _disc_margins(poses: np.ndarray, forbidden) -> np.ndarray:
    """Distance (m) of each axle point outside the nearest forbidden disc."""
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    if not forbidden:
        return np.full(len(poses), math.inf)
    discs = np.asarray(forbidden, dtype=float).reshape(-1, 3)
    d = np.hypot(poses[:, None, 0] - discs[None, :, 0], poses[:, None, 1] - discs[None, :, 1])
    return (d - discs[None, :, 2]).min(axis=1)


def _covering_slack(grid: OccupancyGrid, body: Body) -> float:
    """How much the circle check may under-report clearance (m): covering slack plus cell diagonal."""
    _, radius, _ = _axle_circles(body)
    return radius - body.half_width + math.sqrt(2.0) * float(grid.resolution)


def _poses_valid(grid, poses, footprint, clearance, forbidden, exact_valid) -> np.ndarray:
    margin = _pose_margins(grid, poses, footprint, clearance)
    ok = margin > 0
    if exact_valid is not None and not ok.all():
        # the same "exact when close" rule as the planner's callback
        close = ~ok & (margin > -_covering_slack(grid, footprint))
        for k in np.flatnonzero(close):
            ok[k] = bool(exact_valid(*map(float, poses[k])))
    return ok & (_disc_margins(poses, forbidden) >= 0)


def tractor_path_valid(grid: OccupancyGrid, path: TractorPath, footprint: Body, clearance: float,
                       step: float, *, forbidden: Sequence[tuple[float, float, float]] = (),
                       exact_valid: Callable[[float, float, float], bool] | None = None) -> bool:
    """Re-check a tractor path with the planner's validity rule.

    Parameters
    ----------
    grid : OccupancyGrid
    path : TractorPath
    footprint : Body
        The tractor's body rectangle.
    clearance : float
        Margin (m) the covering circles keep beyond the cell-diagonal bound.
    step : float
        Largest spacing (m) of the checked poses along the path.
    forbidden : sequence of (x, y, radius), optional
        Discs (m) the axle reference point must stay out of.
    exact_valid : callable, optional
        ``exact_valid(x, y, yaw) -> bool`` consulted for poses that fail the
        circle check by less than the covering slack.

    Returns
    -------
    bool
        True iff every pose sampled at ``step`` (segment ends included) is valid.
    """
    if not (_finite(step) and step > 0):
        raise ConfigError("step", step, "must be a positive number of metres")
    poses = path.nodes(step).poses
    return bool(np.all(_poses_valid(grid, poses, footprint, clearance, tuple(forbidden), exact_valid)))


def _inner_path_valid(grid, path, footprint, clearance, step, forbidden, exact_valid) -> bool:
    """:func:`tractor_path_valid` without its two end poses (checked on their own)."""
    poses = path.nodes(step).poses[1:-1]
    return len(poses) == 0 or bool(
        np.all(_poses_valid(grid, poses, footprint, clearance, tuple(forbidden), exact_valid)))


# ---------------------------------------------------------- segment recovery


def _arc(x: float, y: float, th: float, k: float, d: int, u: float):
    """Pose after ``u`` metres of curvature ``k`` driven in direction ``d``."""
    dth = d * k * u
    half = 0.5 * dth
    sinc = math.sin(half) / half if abs(half) > 1e-8 else 1.0 - half * half / 6.0
    chord = d * u * sinc
    mid = th + half
    return x + chord * math.cos(mid), y + chord * math.sin(mid), th + dth


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _normal(th: float):
    """Unit vector to the left of heading ``th``: a left turn's centre is this way."""
    return -math.sin(th), math.cos(th)


_POS_TOL = 1e-11  # m: a piece "is" one motion if it reproduces it this well
_YAW_TOL = 1e-12  # rad
_COARSE_SLIVER = 1e-6  # m: first pass, stop bisecting shorter pieces
_FINE_SLIVER = 1e-11  # m: second pass, for segments shorter than the first pass sees
_END_TOL = 1e-10  # m and rad: a recovered edge must end this close to its end state
_REPLAY_TOL = 1e-9  # m and rad: ... and follow interpolate this closely


def _end_poses(pa, word, lengths):
    """Pose at the end of every segment."""
    x, y, th = pa
    out = []
    for (k, d), u in zip(word, lengths):
        x, y, th = _arc(x, y, th, k, d, u)
        out.append((x, y, th))
    return out


def _fit_lengths(pa, pb, word, lengths):
    """Lengths near ``lengths`` for which ``word`` from ``pa`` ends exactly at ``pb``.

    Gauss-Newton on the end pose: lengthening segment i by du moves it du along
    its heading and turns the rest of the path rigidly by ``d * k * du`` about
    its end. Returns None unless it converges with every length >= 0.
    """
    u = np.array(lengths, dtype=float)
    for _ in range(12):
        ends = _end_poses(pa, word, u)
        ex, ey, eth = ends[-1]
        res = np.array([pb[0] - ex, pb[1] - ey, _wrap(pb[2] - eth)])
        if np.max(np.abs(res)) <= 1e-14 * (1.0 + abs(pb[0]) + abs(pb[1])):
            break
        jac = np.empty((3, len(word)))
        for i, ((k, d), (xi, yi, thi)) in enumerate(zip(word, ends)):
            w = d * k
            jac[:, i] = (d * math.cos(thi) - w * (ey - yi), d * math.sin(thi) + w * (ex - xi), w)
        u = u + np.linalg.lstsq(jac, res, rcond=None)[0]
    ex, ey, eth = _end_poses(pa, word, u)[-1]
    if max(abs(pb[0] - ex), abs(pb[1] - ey), abs(_wrap(pb[2] - eth))) > _END_TOL or np.any(u < -1e-13):
        return None
    return [[k, d, max(float(v), 0.0)] for (k, d), v in zip(word, u)]


class _EdgeRecovery:
    """Segments of the OMPL curve between two states, from ``interpolate`` alone.

    Bisection finds the word (the sequence of motions) and approximate lengths;
    Gauss-Newton then makes the edge end exactly at its end state, and a replay
    against ``interpolate`` decides whether the result stands (see
    :meth:`segments`).
    """

    def __init__(self, space, turning_radius: float):
        self.space = space
        self.k = 1.0 / turning_radius
        self.a = space.allocState()
        self.b = space.allocState()
        self.out = space.allocState()

    def _pose(self, t: float):
        self.space.interpolate(self.a, self.b, t, self.out)
        o = self.out
        return o.getX(), o.getY(), o.getYaw()

    def _motion(self, p0, p1, ds):
        """The one motion that can take ``p0`` to ``p1`` in ``ds`` metres, if any."""
        th = p0[2]
        along = (p1[0] - p0[0]) * math.cos(th) + (p1[1] - p0[1]) * math.sin(th)
        d = 1 if along >= 0.0 else -1
        turn = _wrap(p1[2] - th) * d / ds  # curvature estimate
        k = self.k if turn > 0.5 * self.k else (-self.k if turn < -0.5 * self.k else 0.0)
        x, y, yaw = _arc(p0[0], p0[1], th, k, d, ds)
        if abs(x - p1[0]) < _POS_TOL and abs(y - p1[1]) < _POS_TOL and abs(_wrap(yaw - p1[2])) < _YAW_TOL:
            return k, d
        return None

    def _bisect(self, pa, pb, total, sliver) -> list[list]:
        pieces: list[list] = []

        def split(t0, p0, t1, p1):
            ds = (t1 - t0) * total
            tm = 0.5 * (t0 + t1)
            pm = self._pose(tm)
            half = 0.5 * ds
            motion = self._motion(p0, pm, half)
            if motion is not None and self._motion(pm, p1, ds - half) == motion:
                pieces.append([motion[0], motion[1], ds])
            elif ds < sliver:
                pieces.append([None, None, ds])  # straddles a boundary
            else:
                split(t0, p0, tm, pm)
                split(tm, pm, t1, p1)

        # start from pieces shorter than a quarter turn, so that no composite
        # curve can pass for a single motion; interpolate(t=1) returns the end
        # state itself, so the last piece is measured against the curve just
        # before it
        n = max(4, int(math.ceil(total * self.k / (0.5 * math.pi))))
        ts = [i / n for i in range(n + 1)]
        ps = [tuple(pa)] + [self._pose(t) for t in ts[1:-1]] + [self._pose(1.0 - 1e-15)]
        for i in range(n):
            split(ts[i], ps[i], ts[i + 1], ps[i + 1])
        return pieces

    def _deviation(self, segs, total) -> float:
        """Largest difference from ``interpolate`` at mid-segment points."""
        x, y, th = self._pose(0.0)
        s = 0.0
        worst = 0.0
        for k, d, u in segs:
            mx, my, mth = _arc(x, y, th, k, d, 0.5 * u)
            q = self._pose(min(1.0 - 1e-15, (s + 0.5 * u) / total))
            worst = max(worst, abs(mx - q[0]), abs(my - q[1]), abs(_wrap(mth - q[2])))
            x, y, th = _arc(x, y, th, k, d, u)
            s += u
        return worst

    def segments(self, pa, pb) -> list[list]:
        """``[[curvature, direction, length], ...]`` from pose ``pa`` to ``pb``.

        1. Coarse bisection, then fitted lengths; kept if they follow
           ``interpolate`` to 1e-9. 2. The same with bisection down to 1e-11 m,
        for segments shorter than the coarse pass resolves. 3. OMPL's Dubins
        curve can miss its own end state by up to ~1e-5 m when two of its
        segments are nearly empty (its formulas lose precision there); then
        the word is padded with a turn at either end and fitted, so the path
        still ends at ``pb`` exactly, and stays within twice that miss of
        OMPL's curve.
        """
        for st, p in ((self.a, pa), (self.b, pb)):
            st.setX(p[0])
            st.setY(p[1])
            st.setYaw(p[2])
        total = self.space.distance(self.a, self.b)
        if not total > 0:
            return []
        word = pieces = None
        for sliver in (_COARSE_SLIVER, _FINE_SLIVER):
            pieces = self._bisect(pa, pb, total, sliver)
            rough = _merge([p for p in pieces if p[0] is not None])
            word = [(k, d) for k, d, _ in rough]
            fitted = _fit_lengths(pa, pb, word, [u for _, _, u in rough])
            if fitted is not None and self._deviation(fitted, total) <= _REPLAY_TOL:
                return fitted
        # how far OMPL's own curve ends from pb (interpolate(t=1) returns pb itself)
        q = self._pose(1.0 - 1e-15)
        miss = max(abs(q[0] - pb[0]), abs(q[1] - pb[1]), abs(_wrap(q[2] - pb[2])))
        allowed = _REPLAY_TOL + 2.0 * miss
        best = None
        k = self.k
        # nearly empty segments are where the word is unreliable: drop them, then
        # let a turn of either sense at either end take up the slack
        core = _merge([list(p) for p in rough if p[2] >= _COARSE_SLIVER]) or rough
        for head in ((), (k,), (-k,)):
            for tail in ((), (k,), (-k,)):
                w = ([(h, core[0][1]) for h in head] + [(kk, d) for kk, d, _ in core]
                     + [(t, core[-1][1]) for t in tail])
                lengths = [0.0] * len(head) + [u for _, _, u in core] + [0.0] * len(tail)
                fitted = _fit_lengths(pa, pb, _merge_word(w), _merge_lengths(w, lengths))
                if fitted is not None:
                    dev = self._deviation(fitted, total)
                    if dev <= allowed and (best is None or dev < best[0]):
                        best = (dev, fitted)
        if best is not None:
            return [s for s in best[1] if s[2] > 0.0] or best[1]
        # last resort, never seen in tests: lengths from the bisection alone
        fallback: list[list] = []
        for kk, d, u in pieces:
            if kk is None:
                if fallback:
                    fallback[-1][2] += u
                continue
            fallback = _merge(fallback + [[kk, d, u]])
        return fallback


def _merge_word(word):
    out = []
    for m in word:
        if not out or out[-1] != m:
            out.append(m)
    return out


def _merge_lengths(word, lengths):
    out = []
    prev = None
    for m, u in zip(word, lengths):
        if out and m == prev:
            out[-1] += u
        else:
            out.append(u)
        prev = m
    return out


def _merge(pieces) -> list[list]:
    merged: list[list] = []
    for k, d, u in pieces:
        if merged and merged[-1][0] == k and merged[-1][1] == d:
            merged[-1][2] += u
        else:
            merged.append([k, d, u])
    return merged


def _path_from_states(recovery: _EdgeRecovery, start: Pose, states) -> TractorPath:
    pieces = []
    for pa, pb in zip(states, states[1:]):
        pieces.extend(recovery.segments(pa, pb))
    merged = [s for s in _merge(pieces) if s[2] > 0.0]
    segments = tuple(Segment(float(k), int(d), float(u)) for k, d, u in merged)
    return TractorPath(start, segments or (Segment(0.0, 1, 0.0),))


# ------------------------------------------------------------------ planning


class _Stop:
    """Termination condition: time, iteration count, and first-solution time.

    Optimising planners (BIT*, RRT*) hand their solution to the problem
    definition only when ``solve`` returns, so their ``bestCost()`` is polled
    instead; RRT-Connect returns at its first solution. The planner is held
    only for the duration of ``solve`` (no cycle: OMPL does not keep the
    condition).
    """

    __slots__ = ("planner", "t0", "limit", "max_iterations", "count", "first", "improve")

    def __init__(self, planner, limit: float, max_iterations: int | None, improve: float | None = None):
        self.planner = planner if hasattr(planner, "bestCost") else None
        self.limit = limit
        self.max_iterations = max_iterations
        self.improve = improve if max_iterations is None else None
        self.count = 0
        self.first = None
        self.t0 = time.perf_counter()

    def __call__(self) -> bool:
        self.count += 1
        now = time.perf_counter()
        if self.first is None and self.planner is not None and math.isfinite(self.planner.bestCost().value()):
            self.first = now - self.t0
        if self.max_iterations is not None and self.count > self.max_iterations:
            return True
        if self.improve is not None and self.first is not None and now - self.t0 - self.first >= self.improve:
            return True
        return now - self.t0 >= self.limit


def _ompl_checker(core, special):
    """OMPL's validity callback; ``special`` poses (start, goal) are valid as given."""

    def is_valid(state) -> bool:
        x, y, yaw = state.getX(), state.getY(), state.getYaw()
        return core(x, y, yaw) or (x, y, yaw) in special

    return is_valid


def _states(path) -> list[tuple[float, float, float]]:
    return [(s.getX(), s.getY(), s.getYaw()) for s in path.getStates()]


def _describe_invalid(grid, pose: Pose, footprint: Body, clearance: float) -> str:
    _, radius, n = _axle_circles(footprint)
    m = float(_pose_margins(grid, pose.as_array(), footprint, clearance)[0])
    return (f"the tractor's body is {-m:.2f} m short of the required {clearance:.2f} m clearance "
            f"to obstacles and the map edge ({n} covering circles of radius {radius:.2f} m, "
            f"cell-diagonal bound)")


def plan_tractor(grid: OccupancyGrid, query: TractorQuery, *,
                 exact_valid: Callable[[float, float, float], bool] | None = None,
                 verbose: bool = False) -> TractorPlan:
    """Plan a tractor path from ``query.start`` to ``query.goal`` with OMPL.

    Parameters
    ----------
    grid : OccupancyGrid
        Obstacles: its occupied cells and everything outside the map.
    query : TractorQuery
    exact_valid : callable, optional
        ``exact_valid(x, y, yaw) -> bool``, an exact footprint check (with the
        caller's own clearance; outside the map must count as a collision). It
        is consulted only for poses the circle check rejects by less than the
        covering slack plus the cell-diagonal bound; forbidden discs still
        apply. Exceptions it raises propagate out of this call.
    verbose : bool
        Keep OMPL's log messages (silenced by default).

    Returns
    -------
    TractorPlan
        ``status`` EXACT with a path that starts and ends exactly at the query's
        poses, with segment curvatures 0 or +-1/r and (Dubins) only forward
        segments; any other status without a path.

    Notes
    -----
    Reproducibility: see the module docstring. The same seed and inputs give
    the same path within one process and across processes; bit-exactly with
    ``max_iterations``, otherwise as far as the iteration count reached in
    ``time_limit`` allows. Wall time is ``time_limit`` plus set-up, at most
    ``0.25 * time_limit + 0.02`` s of simplification (unbounded but
    deterministic with ``max_iterations``) and segment recovery (~1 ms per
    path state).
    """
    t_begin = time.perf_counter()
    if not isinstance(query, TractorQuery):
        raise ConfigError("query", type(query).__name__, "must be a TractorQuery")
    step = float(query.check_resolution) if query.check_resolution is not None else float(grid.resolution)
    start, goal, r = query.start, query.goal, float(query.turning_radius)

    def result(status, reason, **kw) -> TractorPlan:
        return TractorPlan(status=status, path=kw.pop("path", None), length=kw.pop("length", None),
                           time_to_first_solution=kw.pop("first", None),
                           planning_time=time.perf_counter() - t_begin, planner=query.planner,
                           seed=query.seed, reason=reason, **kw)

    for pose, name, status in ((start, "start", TractorStatus.START_OUTSIDE_MAP),
                               (goal, "goal", TractorStatus.GOAL_OUTSIDE_MAP)):
        if not bool(grid.contains([[pose.x, pose.y]])[0]):
            return result(status, f"{name} ({pose.x:.2f}, {pose.y:.2f}) is outside the map {grid.bounds()}")

    # discs around the start or goal would forbid the query itself
    discs = tuple(d for d in query.forbidden
                  if math.hypot(start.x - d[0], start.y - d[1]) >= d[2]
                  and math.hypot(goal.x - d[0], goal.y - d[1]) >= d[2])
    fld = _field(grid)
    offsets, radius, _ = _axle_circles(query.footprint)
    slack = _covering_slack(grid, query.footprint)
    nominal = _make_core(fld, offsets, radius, query.clearance, (), exact_valid, slack)
    for pose, name, status in ((start, "start", TractorStatus.INVALID_START),
                               (goal, "goal", TractorStatus.INVALID_GOAL)):
        if not nominal(pose.x, pose.y, _wrap(pose.yaw)):
            why = _describe_invalid(grid, pose, query.footprint, query.clearance)
            return result(status, f"{name} ({pose.x:.2f}, {pose.y:.2f}, {pose.yaw:.2f} rad) is in collision: {why}")

    # margins so that nothing between two checked poses touches (module docstring)
    margin = _sampling_margin(offsets, r, step)
    planning_discs = tuple((x, y, rad + 0.5 * step) for x, y, rad in discs)
    core = _make_core(fld, offsets, radius, query.clearance + margin, planning_discs, exact_valid, slack)
    a_pose = (float(start.x), float(start.y), _wrap(float(start.yaw)))
    b_pose = (float(goal.x), float(goal.y), _wrap(float(goal.yaw)))
    special = frozenset((a_pose, b_pose))

    previous_level = ou.getLogLevel()
    if not verbose:
        ou.setLogLevel(ou.LogLevel.LOG_NONE)
    ss = stop = ptc = planner = None
    try:
        # must precede every OMPL object of this query: they take their seeds
        # from the generator this resets
        ou.RNG.setSeed(query.seed + 1)
        space = ob.ReedsSheppStateSpace(r) if query.allow_reverse else ob.DubinsStateSpace(r, isSymmetric=False)
        x0, y0, x1, y1 = grid.bounds()
        bounds = ob.RealVectorBounds(2)
        bounds.setLow(0, x0)
        bounds.setLow(1, y0)
        bounds.setHigh(0, x1)
        bounds.setHigh(1, y1)
        space.setBounds(bounds)
        ss = og.SimpleSetup(space)
        ss.setStateValidityChecker(_ompl_checker(core, special))
        si = ss.getSpaceInformation()
        # a fraction of the space's extent, not metres
        si.setStateValidityCheckingResolution(min(1.0, step / space.getMaximumExtent()))
        sa, sb = space.allocState(), space.allocState()
        for st, p in ((sa, a_pose), (sb, b_pose)):
            st.setX(p[0])
            st.setY(p[1])
            st.setYaw(p[2])
        ss.setStartAndGoalStates(sa, sb)
        planner = _PLANNER_CLASSES[query.planner](si)
        ss.setPlanner(planner)
        ss.setup()
        stop = _Stop(planner, float(query.time_limit), query.max_iterations, query.improve_time)
        ptc = ob.PlannerTerminationCondition(stop)
        stop.t0 = time.perf_counter()
        solved = ss.solve(ptc)
        solve_time = time.perf_counter() - stop.t0
        kind = solved.getStatus()
        iterations = int(planner.numIterations()) if hasattr(planner, "numIterations") else stop.count
        common = dict(iterations=iterations)
        T = ob.PlannerStatus.PlannerStatusType
        if kind != T.EXACT_SOLUTION:
            if kind == T.APPROXIMATE_SOLUTION:
                gap = ss.getProblemDefinition().getSolutionDifference()
                return result(TractorStatus.APPROXIMATE,
                              f"{query.planner.value} got within {gap:.2f} (state-space distance) of the goal "
                              f"in {solve_time:.2f} s, no exact path", **common)
            if kind == T.INVALID_START:
                return result(TractorStatus.INVALID_START, "OMPL rejected the start state", **common)
            if kind == T.INVALID_GOAL:
                return result(TractorStatus.INVALID_GOAL, "OMPL rejected the goal state", **common)
            return result(TractorStatus.NO_SOLUTION,
                          f"{query.planner.value} found no path in {solve_time:.2f} s "
                          f"({iterations} iterations)", **common)
        first = stop.first if stop.first is not None else solve_time
        recovery = _EdgeRecovery(space, r)
        raw = _states(ss.getSolutionPath())
        path = _path_from_states(recovery, start, raw)
        simplified = False
        if query.simplify and len(raw) > 2:
            if query.max_iterations is not None:
                ss.simplifySolution(0.0)  # to completion: no clock in the result
            else:
                ss.simplifySolution(0.25 * float(query.time_limit) + 0.02)
            shorter = _states(ss.getSolutionPath())
            if shorter != raw:
                candidate = _path_from_states(recovery, start, shorter)
                # the simplifier cuts corners: keep its path only if it passes the
                # planner's own rule at the planner's resolution
                # (but the end poses, which need only the nominal clearance)
                if candidate.length < path.length and _inner_path_valid(
                        grid, candidate, query.footprint, query.clearance + margin, step,
                        planning_discs, exact_valid):
                    path, simplified = candidate, True
        return result(TractorStatus.EXACT,
                      f"{query.planner.value} found a {path.length:.2f} m path "
                      f"(first solution after {first:.3f} s)",
                      path=path, length=path.length, first=first, simplified=simplified, **common)
    finally:
        if stop is not None:
            stop.planner = None
        del ptc, planner
        if ss is not None:
            ss.clear()
        del ss
        ou.setLogLevel(previous_level)


# ------------------------------------------------------- curves between poses


class CurveMetric:
    """OMPL's Dubins (forward) or Reeds-Shepp curves of one radius, for the chain search.

    Parameters
    ----------
    turning_radius : float
        Radius r (m) of the curves' arcs.
    allow_reverse : bool
        Reeds-Shepp (shortest with reverse segments) instead of forward Dubins.

    Examples
    --------
    >>> m = CurveMetric(2.0, allow_reverse=False)
    >>> round(float(m.distances(np.array([[0.0, 0.0, 0.0]]), Pose(5.0, 0.0, 0.0))[0]), 9)
    5.0
    >>> [(s.curvature, s.direction, round(s.length, 6)) for s in m.segments(Pose(0, 0, 0), Pose(5, 0, 0))]
    [(0.0, 1, 5.0)]
    """

    def __init__(self, turning_radius: float, allow_reverse: bool):
        if not (_finite(turning_radius) and turning_radius > 0):
            raise ConfigError("turning_radius", turning_radius, "must be a positive number of metres")
        self.turning_radius = float(turning_radius)
        self.allow_reverse = bool(allow_reverse)
        r = self.turning_radius
        self._space = ob.ReedsSheppStateSpace(r) if allow_reverse else ob.DubinsStateSpace(r, isSymmetric=False)
        self._a, self._b = self._space.allocState(), self._space.allocState()

    def distances(self, starts: np.ndarray, goal: Pose) -> np.ndarray:
        """Length (m) of the shortest curve from each pose ``starts`` (N, 3) to ``goal``."""
        a, b, dist = self._a, self._b, self._space.distance
        b.setX(float(goal.x))
        b.setY(float(goal.y))
        b.setYaw(_wrap(float(goal.yaw)))
        starts = np.asarray(starts, float).reshape(-1, 3)
        out = np.empty(len(starts))
        for k, (x, y, yaw) in enumerate(starts.tolist()):
            a.setX(x)
            a.setY(y)
            a.setYaw(_wrap(yaw))
            out[k] = dist(a, b)
        return out

    def segments(self, start: Pose, goal: Pose) -> tuple[Segment, ...]:
        """The shortest curve from ``start`` to ``goal`` as exact constant-curvature segments."""
        recovery = _EdgeRecovery(self._space, self.turning_radius)
        pa = (float(start.x), float(start.y), _wrap(float(start.yaw)))
        pb = (float(goal.x), float(goal.y), _wrap(float(goal.yaw)))
        pieces = [p for p in _merge(recovery.segments(pa, pb)) if p[2] > 0.0]
        return tuple(Segment(float(k), int(d), float(u)) for k, d, u in pieces)
