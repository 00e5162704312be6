"""Tractor paths by sampling-based planning (OMPL) on Dubins / Reeds-Shepp spaces.

This is the only module that imports ``ompl``. :func:`plan_tractor` plans the
tractor alone, as a car of minimum turning radius ``r``: forward-only Dubins
curves (``DubinsStateSpace(r, isSymmetric=False)``; the symmetric variant
would drive half of its motions backwards) or, with ``allow_reverse``,
Reeds-Shepp curves. The result is a :class:`~planner.model.path.TractorPath`
whose constant-curvature segments are recovered exactly from OMPL.

Validity model
--------------
The tractor's body rectangle (:class:`~planner.model.vehicle.Body`) is covered by
``n = ceil(1.5 * length / width)`` equal circles centred on its long axis
(:func:`planner.check.footprint.covering_circles`). A pose is valid iff every
circle centre lies in the map and, for every circle,
``distance_field(centre) - cell_diagonal - radius - clearance > 0``. The
grid's distance field is centre-to-centre and counts the world outside the
map as an obstacle, so the map edge is an obstacle like any other; taking one
cell diagonal off makes it a lower bound on the true distance (this is
:func:`planner.check.footprint.clearance_lower_bound`, evaluated scalar-wise on the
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
OMPL does not expose Dubins / Reeds-Shepp segment types and lengths; they are
recovered exactly from ``space.interpolate`` and ``space.distance`` by
:mod:`planner.model.curves` (to ~1e-12 m; see there).
"""

from __future__ import annotations

import enum
import math
import numbers
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from planner.check.footprint import clearance_lower_bound, covering_circles, field_buffer, scalar_validity
from planner.core import validate as v
from planner.core.budget import Budget
from planner.core.validate import is_finite_real
from planner.errors import ConfigError
from planner.model.curves import path_from_states
from planner.model.grid import OccupancyGrid
from planner.model.omplcurves import segment_recovery
from planner.model.path import Pose, TractorPath, wrap_angle
from planner.model.vehicle import Body

__all__ = [
    "PlannerName",
    "TractorPlan",
    "TractorQuery",
    "TractorStatus",
    "plan_tractor",
    "tractor_path_valid",
    "tractor_validity_checker",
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
    INVALID_START = "invalid_start"
    INVALID_GOAL = "invalid_goal"
    START_OUTSIDE_MAP = "start_outside_map"
    GOAL_OUTSIDE_MAP = "goal_outside_map"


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
        err, fix = ConfigError, partial(object.__setattr__, self)
        if self.improve_time is not None:
            fix("improve_time", v.seconds(self.improve_time, "improve_time", err, zero=True))
        object.__setattr__(self, "planner", _planner_name(self.planner))
        for name in ("start", "goal"):
            pose = getattr(self, name)
            if not isinstance(pose, Pose):
                raise ConfigError(name, pose, "must be a Pose of finite numbers (m, m, rad)")
        fix("turning_radius", v.real(self.turning_radius, "turning_radius", err, low=1.0 / v.LIMITS.max_curvature,
                                     high=1e4, unit="m"))
        fix("time_limit", v.seconds(self.time_limit, "time_limit", err))
        fix("seed", v.integer(self.seed, "seed", err, low=0, high=2**32 - 2))
        fix("clearance", v.length(self.clearance, "clearance", err, zero=True))
        fix("allow_reverse", v.boolean(self.allow_reverse, "allow_reverse", err))
        fix("simplify", v.boolean(self.simplify, "simplify", err))
        if self.check_resolution is not None:
            fix("check_resolution", v.real(self.check_resolution, "check_resolution", err, low=v.LIMITS.min_step,
                                           high=10.0, unit="m"))
        if self.max_iterations is not None:
            fix("max_iterations", v.integer(self.max_iterations, "max_iterations", err, low=1,
                                            high=v.LIMITS.max_iterations))
        body = self.footprint
        if not isinstance(body, Body) or not (
            is_finite_real(body.front) and is_finite_real(body.rear) and is_finite_real(body.width)
            and body.length > 0 and body.width > 0
        ):
            raise ConfigError("footprint", body, "must be a Body with front + rear > 0 and width > 0 (m)")
        discs = tuple(tuple(d) for d in self.forbidden)
        for k, disc in enumerate(discs):
            if len(disc) != 3 or not all(is_finite_real(v) for v in disc) or not disc[2] > 0:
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
    first_path : TractorPath or None
        With ``improve_after``: the first solution's path, the one handed to it.
    improved : bool
        Whether ``path`` is an improvement on ``first_path`` (made after
        ``improve_after`` allowed it), rather than ``first_path`` itself.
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
    first_path: TractorPath | None = None
    improved: bool = False

    @property
    def ok(self) -> bool:
        return self.status is TractorStatus.EXACT


# ------------------------------------------------------------- the footprint


def _circle_count(body: Body) -> int:
    """Covering circles for a body: ``ceil(1.5 * length / width)``, at most 16.

    That keeps the covering slack ``radius - width / 2`` near 20 % of the half
    width (the default of :func:`planner.check.footprint.covering_circles`, one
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


def tractor_validity_checker(grid: OccupancyGrid, footprint: Body, clearance: float, *,
                             forbidden: Sequence[tuple[float, float, float]] = (),
                             exact_valid: Callable[[float, float, float], bool] | None = None,
                             ) -> Callable[[float, float, float], bool]:
    """The planner's pose validity rule as a scalar ``valid(x, y, yaw) -> bool``.

    This is the check OMPL calls for every state (module docstring,
    *Validity model*): the tractor's covering circles against the grid's
    distance field, the exact check where that cannot decide, the forbidden
    discs. It captures plain numbers and ``exact_valid`` only.

    Parameters
    ----------
    grid : OccupancyGrid
        Obstacles, and outside the map.
    footprint : Body
        The tractor's body rectangle relative to its axle reference point.
    clearance : float
        Margin (m) the covering circles keep beyond the cell-diagonal bound.
    forbidden : sequence of (x, y, radius), optional
        Discs (m) the axle reference point must stay out of.
    exact_valid : callable, optional
        ``exact_valid(x, y, yaw) -> bool`` for poses the circles reject by less
        than the covering slack plus the cell diagonal.

    Returns
    -------
    callable
        ``valid(x, y, yaw) -> bool`` with x, y in m and yaw in rad.

    Examples
    --------
    >>> from planner.model.vehicle import Body
    >>> grid = OccupancyGrid(np.zeros((100, 100), dtype=np.int8), 0.1)
    >>> valid = tractor_validity_checker(grid, Body(2.0, 0.5, 1.4), 0.1)
    >>> valid(5.0, 5.0, 0.0), valid(9.5, 5.0, 0.0)
    (True, False)
    """
    offsets, radius, _ = _axle_circles(footprint)
    return scalar_validity(field_buffer(grid), offsets, radius, clearance, tuple(forbidden), exact_valid,
                           _covering_slack(grid, footprint))


def _pose_margins(grid: OccupancyGrid, poses: np.ndarray, body: Body, clearance: float) -> np.ndarray:
    """Margin (m) of each pose over ``clearance``, by :func:`planner.check.footprint.clearance_lower_bound`.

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
    if not (is_finite_real(step) and step > 0):
        raise ConfigError("step", step, "must be a positive number of metres")
    poses = path.nodes(step).poses
    return bool(np.all(_poses_valid(grid, poses, footprint, clearance, tuple(forbidden), exact_valid)))


def _inner_path_valid(grid, path, footprint, clearance, step, forbidden, exact_valid) -> bool:
    """:func:`tractor_path_valid` without its two end poses (checked on their own)."""
    poses = path.nodes(step).poses[1:-1]
    return len(poses) == 0 or bool(
        np.all(_poses_valid(grid, poses, footprint, clearance, tuple(forbidden), exact_valid)))


# ------------------------------------------------------------------ planning


class _Stop:
    """Termination condition: time, iteration count, and first-solution time.

    Optimising planners (BIT*, RRT*) hand their solution to the problem
    definition only when ``solve`` returns, so their ``bestCost()`` is polled
    instead; RRT-Connect returns at its first solution. The planner is held
    only for the duration of ``solve`` (no cycle: OMPL does not keep the
    condition).
    """

    __slots__ = ("count", "first", "improve", "limit", "max_iterations", "planner", "should_stop", "t0")

    def __init__(self, planner, limit: float, max_iterations: int | None, improve: float | None = None,
                 should_stop: Callable[[], bool] | None = None, *, at_first: bool = False):
        self.should_stop = should_stop
        self.planner = planner if hasattr(planner, "bestCost") else None
        self.limit = limit
        self.max_iterations = max_iterations
        # at_first: stop at the first solution whatever the count (it is verified before any improvement)
        self.improve = 0.0 if at_first else improve if max_iterations is None else None
        self.count = 0
        self.first: float | None = None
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
        if self.should_stop is not None and self.should_stop():
            return True
        return now - self.t0 >= self.limit


def _resume(stop: _Stop, planner, query: TractorQuery, allowance: float,
            should_stop: Callable[[], bool] | None) -> _Stop | None:
    """The termination condition that lets the search go on after its first solution, or None if it may not.

    With ``max_iterations``: the iterations the first stop left (a count, so
    the run stays bit-exact); otherwise ``allowance`` s, within what is left
    of the query's time limit.
    """
    left = float(query.time_limit) - (time.perf_counter() - stop.t0)
    if query.max_iterations is not None:
        iterations = query.max_iterations - stop.count
        if iterations <= 0 or left <= 0:
            return None
        return _Stop(planner, left, iterations, None, should_stop)
    seconds = min(float(allowance), left)
    if seconds <= 0:
        return None
    return _Stop(planner, seconds, None, None, should_stop)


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
                 verbose: bool = False, should_stop: Callable[[], bool] | None = None,
                 improve_after: Callable[[TractorPath], float | None] | None = None) -> TractorPlan:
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
    should_stop : callable, optional
        Polled with OMPL's termination condition: true ends the solve as the
        time limit would (a cancelled plan).
    improve_after : callable, optional
        ``improve_after(first_path) -> seconds or None``: the solve stops at
        its first solution (``improve_time`` and, for the first stop,
        ``max_iterations`` notwithstanding), and the caller judges that path
        (verifies the chain behind it) before any time goes into improving
        it. ``None`` returns it as it is; a number lets an optimising planner
        (BIT*, RRT*, Informed RRT*) go on improving the same search for that
        many seconds (with ``max_iterations``: for the iterations left, which
        keeps the run bit-exact). A shorter path found then is returned with
        ``improved`` set, for the caller to verify in its turn.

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
    :meth:`Budget.simplify_allowance` of simplification (unbounded but
    deterministic with ``max_iterations``) and segment recovery (linear in
    the path's states).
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
    offsets, _, _ = _axle_circles(query.footprint)
    nominal = tractor_validity_checker(grid, query.footprint, query.clearance, exact_valid=exact_valid)
    for pose, name, status in ((start, "start", TractorStatus.INVALID_START),
                               (goal, "goal", TractorStatus.INVALID_GOAL)):
        if not nominal(pose.x, pose.y, wrap_angle(pose.yaw)):
            why = _describe_invalid(grid, pose, query.footprint, query.clearance)
            # short of the margin by less than the margin itself: the body is clear, only too close for stage 1
            margin = float(_pose_margins(grid, pose.as_array(), query.footprint, query.clearance)[0])
            what = "is in collision" if margin < -query.clearance else "stands inside the tractor's planning margin"
            return result(status, f"{name} ({pose.x:.2f}, {pose.y:.2f}, {pose.yaw:.2f} rad) {what}: {why}")

    # margins so that nothing between two checked poses touches (module docstring)
    margin = _sampling_margin(offsets, r, step)
    planning_discs = tuple((x, y, rad + 0.5 * step) for x, y, rad in discs)
    core = tractor_validity_checker(grid, query.footprint, query.clearance + margin,
                                    forbidden=planning_discs, exact_valid=exact_valid)
    a_pose = (float(start.x), float(start.y), wrap_angle(float(start.yaw)))
    b_pose = (float(goal.x), float(goal.y), wrap_angle(float(goal.yaw)))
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
        stop = _Stop(planner, float(query.time_limit), query.max_iterations, query.improve_time, should_stop,
                     at_first=improve_after is not None)
        ptc = ob.PlannerTerminationCondition(stop)
        stop.t0 = time.perf_counter()
        solved = ss.solve(ptc)
        solve_time = time.perf_counter() - stop.t0
        kind = solved.getStatus()
        iterations = int(planner.numIterations()) if hasattr(planner, "numIterations") else stop.count
        common = {"iterations": iterations}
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
        recovery = segment_recovery(space, r)

        def solution(setup) -> tuple[TractorPath, bool]:
            """The planner's current solution as a path, simplified where that keeps it valid."""
            raw = _states(setup.getSolutionPath())
            # the raw path's length is OMPL's (the sum of its curves' lengths): its segments, whose recovery
            # costs as much as the rest of the solution, are recovered only when the raw path is the one returned
            raw_length = float(setup.getSolutionPath().length())
            if query.simplify and len(raw) > 2:
                if query.max_iterations is not None:
                    setup.simplifySolution(0.0)  # to completion: no clock in the result
                else:
                    setup.simplifySolution(Budget.simplify_allowance(query.time_limit))
                shorter = _states(setup.getSolutionPath())
                if shorter != raw:
                    candidate = path_from_states(recovery, start, shorter)
                    # the simplifier cuts corners: keep its path only if it passes the
                    # planner's own rule at the planner's resolution
                    # (but the end poses, which need only the nominal clearance)
                    if candidate.length < raw_length and _inner_path_valid(
                            grid, candidate, query.footprint, query.clearance + margin, step,
                            planning_discs, exact_valid):
                        return candidate, True
            return path_from_states(recovery, start, raw), False

        path, simplified = solution(ss)
        first_path, improved = path, False
        if improve_after is not None:
            allowance = improve_after(first_path)
            if allowance is not None and stop.planner is not None:  # an optimising planner: improve its search
                more = _resume(stop, planner, query, allowance, should_stop)
                if more is not None:
                    ss.solve(ob.PlannerTerminationCondition(more))
                    more.planner = None
                    candidate, candidate_simplified = solution(ss)
                    if candidate.length < first_path.length * (1.0 - 1e-9):
                        path, simplified, improved = candidate, candidate_simplified, True
            common["iterations"] = int(planner.numIterations()) if hasattr(planner, "numIterations") else stop.count
        return result(TractorStatus.EXACT,
                      f"{query.planner.value} found a {path.length:.2f} m path "
                      f"(first solution after {first:.3f} s)",
                      path=path, length=path.length, first=first, simplified=simplified,
                      first_path=first_path if improve_after is not None else None, improved=improved, **common)
    finally:
        if stop is not None:
            stop.planner = None
        del ptc, planner
        if ss is not None:
            ss.clear()
        del ss
        ou.setLogLevel(previous_level)
