"""Plan a path the whole chain can drive: OMPL for the tractor, verification, repair.

:func:`plan` is the library's main entry point::

    from planner import load_map, load_vehicle, plan, Pose, PlanRequest
    result = plan(load_map("maps/warehouse.yaml"), load_vehicle("tugger-train"),
                  PlanRequest(start=Pose(5, 5, 0), goal=Pose(40, 30, 1.57)))
    if result.ok:
        result.path, result.report, result.trajectory

The plan runs in four steps:

1. pre-checks, each timed on the one :class:`~planner.core.budget.Budget`:
   the steering limit (and from it the planning radius, ``radius_margin /
   gamma_0m``), start and goal inside the map, the chain standing clear at
   its start, the goal unit's body clear at the goal, the goal reachable;
2. stage 1 (:class:`planner.sampling.attempts.Stage1`), one attempt after
   another: OMPL plans the tractor on a Dubins (forward) or Reeds-Shepp
   space up to its first solution, the whole chain is verified at once (a
   verified path is improved only with time to spare, and the improvement
   kept only if it verifies too), and a failure is repaired (trailer
   hits become forbidden discs for the tractor, its clearance grows, on joint
   or inter-unit violations the turning radius grows);
3. the schedule between the stages: after stage 1's first failed attempt
   stage 2 (:mod:`planner.search`, a deterministic Hybrid A* in the whole
   chain's state) runs as a probe bound by a count (``probe_expansions``);
   stage 1 hands over when its share of the budget (``stage1_share``) or its
   attempts (``stage1_attempts``) are spent or an attempt finds no tractor
   path that a repair could change, and stage 2 takes the rest of the same budget;
4. the final verification of a stage-2 path, and the result.

A path that has not passed verification is never returned as a success.
The search answers ``search_exhausted`` ("no path at this resolution") when
its open set empties, distinct from ``no_path`` (a budget or a count ran out;
``PlanStatistics.stopped_by`` says which). Goals may be set for any unit
(``goal_unit``): stage 1 then plans the tractor to the pose of a straight
chain, stage 2 searches for the unit itself.
"""

from __future__ import annotations

import enum
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from functools import partial, wraps
from typing import TYPE_CHECKING

import numpy as np

from planner.chain.jackknife import require_reversible
from planner.chain.steering import SteeringLimit, steering_limit
from planner.chain.trajectory import SpeedLimits, Trajectory, speed_profile
from planner.check.verification import VerificationReport, VerifyOptions, verify
from planner.core import validate as val
from planner.core.budget import Budget, PlanCancelled
from planner.core.choices import planner_name as canonical_planner
from planner.core.progress import Progress, ProgressCallback
from planner.io.pathio import chain_to_dict, path_to_dict
from planner.model.goalunit import GoalTolerance, GoalUnit, goal_unit_index, parse_goal_unit
from planner.model.grid import OccupancyGrid
from planner.model.path import Pose, TractorPath
from planner.model.vehicle import Vehicle, vehicle_to_dict
from planner.sampling.attempts import Attempt, GoalCheck, Stage1, Stage1Settings, outside
from planner.sampling.options import SamplingOptions
from planner.search.options import GoalSpec, SearchOptions, SearchResult
from planner.smoothing.metrics import SmoothingSummary, continuity
from planner.smoothing.options import SmoothingOptions

from .errors import BudgetSpent, ConfigError

if TYPE_CHECKING:  # fcl and OMPL load with these: plan() imports them when it runs
    from planner.check.collision import ObstacleWorld
    from planner.search.heuristics import Reachability, SearchCache
    from planner.search.passes import ChainSearch

__all__ = ["PlanStatus", "PlanRequest", "Attempt", "PlanStatistics", "PlanResult", "plan"]


class PlanStatus(str, enum.Enum):
    SUCCESS = "success"
    NO_PATH = "no_path"  # no tractor path before the time budget or the counts ran out
    INVALID_START = "invalid_start"
    INVALID_GOAL = "invalid_goal"
    START_OUTSIDE_MAP = "start_outside_map"
    GOAL_OUTSIDE_MAP = "goal_outside_map"
    VERIFICATION_FAILED = "verification_failed"  # candidates found, none passed after repair
    SEARCH_EXHAUSTED = "search_exhausted"  # the chain search emptied its open set: no path at its resolution
    CANCELLED = "cancelled"  # the caller's cancel() returned true (plan(..., cancel=...))


@dataclass(frozen=True)
class PlanRequest:
    """What to plan, and how (lengths in m, angles in rad, times in s).

    The knobs come in groups, each a frozen value that checks itself once:
    ``verify`` (how every candidate is verified), ``sampling`` (stage 1, the
    OMPL planner and its attempts), ``search`` (stage 2), ``goal_tolerance``
    (how close the goal unit must end) and ``speed`` (the trajectory)::

        PlanRequest(start=Pose(5, 5, 0), goal=Pose(40, 30, 1.57),
                    sampling=SamplingOptions(max_iterations=3000),
                    search=SearchOptions(max_expansions=2000))

    The flat spellings of the group fields (``max_iterations=``,
    ``obstacle_clearance=``, ``search_resolution=``, ...) still work for one
    release, given or read, with a :class:`DeprecationWarning` naming the
    grouped spelling; :meth:`from_flat` builds a request from the flat
    vocabulary of the scenario and matrix files without one.

    Attributes
    ----------
    start, goal : Pose
        Tractor axle pose at the start; the goal pose of the ``goal_unit``'s
        axle. The chain starts straight behind the start pose unless
        ``verify.initial_joint_angles`` says otherwise.
    goal_unit : "tractor", "last" or int
        Which unit's axle reference pose ``goal`` is (0 = tractor). For a
        trailer, stage 1 plans the tractor to the pose that puts it there with
        the chain straight (arriving aligned); stage 2 searches for the unit itself.
    time_limit : float
        Budget for the whole plan, repairs included.
    seed : int
        Makes a plan reproducible (with ``sampling.max_iterations`` bit-exactly).
    allow_reverse : bool
        Reeds-Shepp instead of forward-only Dubins (both stages); reverse
        stretches are verified by simulating the chain backwards.
    align : bool
        Require every ``|theta_i|`` <= ``goal_tolerance.align`` at the goal, by
        planning to a pre-goal and adding a straight run-in long enough to settle.
    radius_margin : float
        Turning radius used = radius_margin / gamma_0m (>= 1): the one
        derivation is :meth:`planning_radius`. Stage 2 keeps this radius
        whatever stage 1's repairs make of it.
    chain_search : bool
        Run stage 2 (the chain-state search) when stage 1 has not delivered.
    verify : VerifyOptions
        How every candidate path is verified
        (:class:`planner.check.verification.VerifyOptions`: step, clearances,
        initial joint angles). Its ``steering_limit`` must be None: plan()
        verifies against the vehicle's own gamma_0m.
    sampling : SamplingOptions
        Stage 1 (:class:`planner.sampling.options.SamplingOptions`: planner,
        improve time, iterations, attempts, the stage-2 probe, repair rules).
    search : SearchOptions
        Stage 2 (:class:`planner.search.options.SearchOptions`: resolutions,
        costs, primitives, the coarse pass, set-ups, shunts, max_expansions).
    goal_tolerance : GoalTolerance
        :class:`planner.model.goalunit.GoalTolerance`.
    speed : SpeedLimits
        For the trajectory handed to a path tracker.
    smoothing : SmoothingOptions
        The smoothing pass every returned path goes through before its final
        verification (:mod:`planner.smoothing.shortcut`); ``enabled=False``
        returns paths as the stages found them.
    continuous_at_cusps : bool
        With a steering rate (the tractor's ``lock_to_lock_time``), keep the
        curvature continuous through cusps too, for vehicles that must not
        steer standing still. By default it may jump at a cusp, where the
        vehicle stands and the trajectory gives the steering its time.
    """

    start: Pose
    goal: Pose
    goal_unit: GoalUnit = "tractor"
    time_limit: float = 5.0
    seed: int = 0
    allow_reverse: bool = False
    align: bool = False
    radius_margin: float = 1.05
    chain_search: bool = True
    verify: VerifyOptions = field(default_factory=VerifyOptions)
    sampling: SamplingOptions = field(default_factory=SamplingOptions)
    search: SearchOptions = field(default_factory=SearchOptions)
    smoothing: SmoothingOptions = field(default_factory=SmoothingOptions)
    goal_tolerance: GoalTolerance = field(default_factory=GoalTolerance)
    speed: SpeedLimits = field(default_factory=SpeedLimits)
    continuous_at_cusps: bool = False

    def __post_init__(self):
        _check_request(self)

    @classmethod
    def from_flat(cls, **given) -> PlanRequest:
        """A request from the flat vocabulary (``max_iterations=``, ``obstacle_clearance=``, ...), no warning.

        The scenario and matrix files keep the flat keys; this is where they
        become groups. Unknown names are a TypeError, as for the constructor.
        """
        flat = {name: given.pop(name) for name in list(given) if name in _FLAT}
        request = cls(**given)
        _fold_flat(request, flat)
        return request

    def verify_options(self) -> VerifyOptions:
        """The :class:`VerifyOptions` every candidate path is checked with (``verify``)."""
        return self.verify

    def search_options(self) -> SearchOptions:
        """The :class:`SearchOptions` stage 2 runs with (``search``)."""
        return self.search

    def to_dict(self) -> dict:
        """The request as JSON-ready values, angles in degrees (``_deg`` keys), derived from the groups.

        The keys are the flat ones the output files have always had (one per
        grouped field, :data:`_FLAT`), plus ``verify`` / ``search`` with the
        groups' other fields where they differ from the defaults.
        """
        out: dict = {"start": _pose_dict(self.start), "goal": _pose_dict(self.goal), "goal_unit": self.goal_unit,
                     "time_limit": self.time_limit, "seed": self.seed, "allow_reverse": self.allow_reverse,
                     "align": self.align, "radius_margin": self.radius_margin, "chain_search": self.chain_search,
               "continuous_at_cusps": self.continuous_at_cusps,
                     "speed": {f.name: getattr(self.speed, f.name) for f in fields(self.speed)}}
        for name, (group, option) in _FLAT.items():
            value = getattr(getattr(self, group), option)
            if name in _ANGLES:
                out[f"{name}_deg"] = math.degrees(value)
            else:
                out[name] = value.to_dict() if name == "repair" else _plain(value)
        for group in ("verify", "search"):
            options, flat = getattr(self, group), {opt for g, opt in _FLAT.values() if g == group}
            defaults = type(options)()
            extra = {f.name: _plain(getattr(options, f.name)) for f in fields(options)
                     if f.name not in flat and f.name != "steering_limit"
                     and getattr(options, f.name) != getattr(defaults, f.name)}
            if extra:
                out[group] = extra
        out["smoothing"] = self.smoothing.to_dict()
        return out

    def goal_unit_index(self, vehicle: Vehicle) -> int:
        """``goal_unit`` as a unit index of ``vehicle`` (0 = tractor); :func:`plan` resolves it once."""
        return goal_unit_index(self.goal_unit, vehicle.n_trailers)

    def sharpness(self, vehicle: Vehicle) -> float | None:
        """The largest ``|dkappa/ds|`` a returned path may have (1/m^2), None when the steering is taken as instant.

        :meth:`planner.model.vehicle.Tractor.sharpness_limit` at ``speed.max_speed``:
        sigma = 2 max_curvature / (max_speed lock_to_lock_time).
        """
        return vehicle.tractor.sharpness_limit(self.speed.max_speed)

    def planning_radius(self, limit: SteeringLimit) -> float:
        """The turning radius both stages plan with (m): :meth:`SteeringLimit.planning_radius` of ``radius_margin``."""
        return limit.planning_radius(self.radius_margin)


# the flat spellings of grouped fields (deprecated): flat name -> (group, the group's field)
_FLAT: dict[str, tuple[str, str]] = {
    "planner": ("sampling", "planner"), "improve_time": ("sampling", "improve_time"),
    "max_iterations": ("sampling", "max_iterations"), "max_attempts": ("sampling", "max_attempts"),
    "tractor_clearance": ("sampling", "tractor_clearance"), "stage1_share": ("sampling", "stage1_share"),
    "stage1_attempts": ("sampling", "stage1_attempts"), "probe_expansions": ("sampling", "probe_expansions"),
    "repair": ("sampling", "repair"),
    "verify_step": ("verify", "step"), "obstacle_clearance": ("verify", "obstacle_clearance"),
    "unit_clearance": ("verify", "unit_clearance"), "initial_joint_angles": ("verify", "initial_joint_angles"),
    "tractor_obstacle_clearance": ("verify", "tractor_obstacle_clearance"),
    "trailer_obstacle_clearance": ("verify", "trailer_obstacle_clearance"),
    "search_resolution": ("search", "xy_resolution"), "search_heading_resolution": ("search", "yaw_resolution"),
    "search_joint_resolution": ("search", "joint_resolution"), "max_expansions": ("search", "max_expansions"),
    "goal_position_tolerance": ("goal_tolerance", "position"),
    "goal_heading_tolerance": ("goal_tolerance", "heading"), "align_tolerance": ("goal_tolerance", "align"),
}
# the names PlanRequest.from_flat takes besides the fields: the request vocabulary of scenario and matrix files
FLAT_FIELDS = frozenset(_FLAT)
# flat names of angles: to_dict writes them in degrees, as <name>_deg
_ANGLES = ("search_heading_resolution", "search_joint_resolution", "goal_heading_tolerance", "align_tolerance")
_GROUPS = {"verify": VerifyOptions, "sampling": SamplingOptions, "search": SearchOptions,
           "goal_tolerance": GoalTolerance}


def _fold_flat(request: PlanRequest, flat: dict) -> None:
    """Put flat-spelled values into their groups (each group then checks them).

    A flat value that contradicts a group field given otherwise (not at its
    default) is an error naming both spellings: the request would be ambiguous.
    """
    changes: dict[str, dict] = {}
    for name, value in flat.items():
        group, option = _FLAT[name]
        options = getattr(request, group)
        current, default = getattr(options, option), getattr(type(options)(), option)
        if current != default and current != value:
            raise ConfigError(name, value, f"give it as {group}.{option} ({type(options).__name__}) when the "
                              f"request has {group} options, not both")
        changes.setdefault(group, {})[option] = value
    for group, values in changes.items():
        try:
            object.__setattr__(request, group, replace(getattr(request, group), **values))
        except ConfigError as exc:  # named as the caller spelled it
            raise ConfigError(_flat_name(group, exc.field), exc.value, exc.reason) from None


def _flat_name(group: str, option_field: str) -> str:
    """The flat spelling of ``group``'s ``option_field`` (``initial_joint_angles[1]`` keeps its index)."""
    for name, (g, option) in _FLAT.items():
        if g == group and (option_field == option or option_field.startswith(option + "[")):
            return name + option_field[len(option):]
    return option_field


def _deprecated_init(init):
    @wraps(init)
    def __init__(self, *args, **given):
        flat = {name: given.pop(name) for name in list(given) if name in _FLAT}
        init(self, *args, **given)
        if flat:
            warnings.warn("PlanRequest's flat fields are deprecated: give " + "; ".join(
                f"{_FLAT[n][0]}={_GROUPS[_FLAT[n][0]].__name__}({_FLAT[n][1]}=...) instead of {n}=" for n in flat),
                DeprecationWarning, stacklevel=2)
            _fold_flat(self, flat)
    return __init__


def _deprecated_read(name: str) -> property:
    group, option = _FLAT[name]

    def read(self):
        warnings.warn(f"PlanRequest.{name} is deprecated: read PlanRequest.{group}.{option}", DeprecationWarning,
                      stacklevel=2)
        return getattr(getattr(self, group), option)
    return property(read, doc=f"Deprecated: ``{group}.{option}``.")


PlanRequest.__init__ = _deprecated_init(PlanRequest.__init__)  # type: ignore[method-assign]
for _name in _FLAT:
    setattr(PlanRequest, _name, _deprecated_read(_name))


def _pose_dict(pose: Pose) -> dict:
    return {"x": pose.x, "y": pose.y, "yaw": pose.yaw}


def _plain(value):
    """A JSON-ready copy of an option's value (tuples of tuples as lists)."""
    return [_plain(v) for v in value] if isinstance(value, tuple) else value


def _check_arguments(**given) -> None:
    for name, (value, kind) in given.items():
        if not isinstance(value, kind):
            raise ConfigError(name, value, f"must be a {kind.__name__}")


def _check_request(request: PlanRequest) -> None:
    """The top-level fields' types and ranges (:mod:`planner.core.validate`); the groups check themselves."""
    err = ConfigError
    for name in ("start", "goal"):
        if not isinstance(getattr(request, name), Pose):
            raise err(name, getattr(request, name), "must be a Pose (x m, y m, yaw rad)")
    fix = partial(object.__setattr__, request)
    fix("goal_unit", parse_goal_unit(request.goal_unit))
    fix("time_limit", val.seconds(request.time_limit, "time_limit", err))
    fix("seed", val.integer(request.seed, "seed", err, low=0, high=2**31 - 1))
    for name in ("allow_reverse", "align", "chain_search", "continuous_at_cusps"):
        fix(name, val.boolean(getattr(request, name), name, err))
    fix("radius_margin", val.real(request.radius_margin, "radius_margin", err, low=1.0, high=100.0))
    for name, kind in (*_GROUPS.items(), ("smoothing", SmoothingOptions), ("speed", SpeedLimits)):
        options = getattr(request, name)
        if not isinstance(options, kind):
            raise err(name, options, f"must be a {kind.__name__} ({kind.__module__})")
    if request.verify.steering_limit is not None:
        raise err("verify.steering_limit", request.verify.steering_limit,
                  "must be None: plan() verifies against the vehicle's own steering limit")
    if request.verify.relief is not None:
        raise err("verify.relief", request.verify.relief,
                  "must be None: plan() measures the clearance of its start and goal itself")


@dataclass(frozen=True)
class PlanStatistics:
    """Times in s from the start of :func:`plan`.

    ``time_to_first_verified`` is when a path had first passed verification:
    stage 1 verifies its first OMPL solution at once and improves only a
    verified one, so with stage 1 this is before the improvement the returned
    path may have had (that improvement passed verification too, or it was
    dropped). ``stage`` says which stage produced the returned path: ``"tractor"``
    (stage 1, OMPL + repair), ``"chain"`` (stage 2, the chain-state search),
    or None. ``expansions``, ``analytic_shots``, ``rollouts`` (primitives
    simulated) and ``search_time`` describe stage 2 when it ran;
    ``budget_overrun`` is how far past ``time_limit`` the plan returned.
    ``stopped_by`` says what stopped a plan that ended without an answer
    (``no_path``, ``verification_failed``): ``"clock"`` (the time budget, or
    stage 1's share of it), ``"count"`` (``max_iterations``,
    ``max_expansions``, the number of attempts), or None (an answer, a
    failed verification of the last path, a cancel).
    ``smoothing`` says what the smoothing pass made of the returned path:
    its curvature sign flips and steering effort before and after
    (:class:`~planner.smoothing.metrics.SmoothingSummary`); None without a path.
    ``time_to_first_verified`` is when the returned path passed its final
    verification, the smoothing included.
    """

    time_to_first_solution: float | None
    time_to_first_verified: float | None
    total_time: float
    attempts: int
    planner: str
    seed: int
    stage: str | None = None
    expansions: int = 0
    analytic_shots: int = 0
    rollouts: int = 0
    search_time: float | None = None
    budget_overrun: float = 0.0
    stopped_by: str | None = None
    smoothing: SmoothingSummary | None = None

    @property
    def expansions_per_second(self) -> float | None:
        if not self.search_time:
            return None
        return self.expansions / self.search_time

    @property
    def rollouts_per_second(self) -> float | None:
        if not self.search_time:
            return None
        return self.rollouts / self.search_time


@dataclass(frozen=True)
class PlanResult:
    """The outcome of :func:`plan`: a status, the reason, and everything behind it."""

    status: PlanStatus
    reason: str
    path: TractorPath | None
    report: VerificationReport | None
    trajectory: Trajectory | None
    attempts: tuple[Attempt, ...]
    statistics: PlanStatistics
    request: PlanRequest
    steering: SteeringLimit | None  # None when the time budget ran out during the steering analysis
    turning_radius: float
    vehicle: Vehicle = field(repr=False)

    @property
    def ok(self) -> bool:
        return self.status is PlanStatus.SUCCESS

    def steering_rate(self) -> dict:
        """What the plan assumed of the steering's rate and what the returned path delivers (issue 21).

        ``lock_to_lock_time`` (s) and ``sharpness_limit`` sigma (1/m^2, at the
        speed profile's maximum speed) are the vehicle's, None without a
        lock-to-lock time, when the steering is taken as instant
        (``assumed_instant``). The rest is read from the returned path by
        :func:`planner.smoothing.metrics.continuity`:
        ``continuous_curvature`` (no curvature jump between cusps, nor at
        cusps with ``continuous_at_cusps``), ``max_curvature_jump`` (1/m),
        ``max_sharpness`` (the largest ``|dkappa/ds|``, 1/m^2) and
        ``within_rate`` (``max_sharpness <= sharpness_limit``; None without a
        rate); all None without a path.
        """
        tractor = self.vehicle.tractor
        sigma = tractor.sharpness_limit(self.request.speed.max_speed)
        out = {"lock_to_lock_time": tractor.lock_to_lock_time, "max_speed": self.request.speed.max_speed,
               "sharpness_limit": sigma, "assumed_instant": tractor.lock_to_lock_time is None,
               "continuous_at_cusps": self.request.continuous_at_cusps, "continuous_curvature": None,
               "max_curvature_jump": None, "max_sharpness": None, "within_rate": None}
        if self.path is not None:
            found = continuity(self.path, sigma, self.request.continuous_at_cusps)
            out.update(continuous_curvature=found.continuous, max_curvature_jump=found.max_jump,
                       max_sharpness=found.max_sharpness, within_rate=found.within_rate)
        return out

    def to_dict(self) -> dict:
        """Everything behind the result as JSON-ready values (the body of ``plan --out``).

        The path (:func:`planner.io.pathio.path_to_dict`, when there is one),
        status and reason, the goal, the statistics with every attempt, the
        steering limit, the joint angles at the goal (deg), the verification
        report, the chain and the trajectory, and the vehicle. The CLI adds the
        map and the provenance.
        """

        payload = path_to_dict(self.path) if self.path is not None else {}
        payload["status"] = self.status.value
        payload["reason"] = self.reason
        goal = self.request.goal
        payload["goal"] = {"x": goal.x, "y": goal.y, "yaw": goal.yaw}
        s = self.statistics
        payload["statistics"] = {
            "time_to_first_solution": s.time_to_first_solution, "time_to_first_verified": s.time_to_first_verified,
            "total_time": s.total_time, "attempts": s.attempts, "planner": s.planner, "seed": s.seed,
            "turning_radius": self.turning_radius,
            "stage": s.stage, "expansions": s.expansions, "analytic_shots": s.analytic_shots, "rollouts": s.rollouts,
            "search_time": s.search_time, "expansions_per_second": s.expansions_per_second,
            "budget_overrun": s.budget_overrun, "stopped_by": s.stopped_by,
            "smoothing": None if s.smoothing is None else s.smoothing.to_dict(),
            "attempt_log": [{"index": a.index, "tractor_status": a.tractor_status, "turning_radius": a.turning_radius,
                             "tractor_clearance": a.tractor_clearance, "forbidden": a.forbidden,
                             "passed": None if a.report is None else a.report.passed, "repair": a.repair,
                             "length": None if a.path is None else a.path.length}
                            for a in self.attempts],
        }
        payload["steering_limit"] = None if self.steering is None else self.steering.to_dict()
        payload["statistics"]["steering_rate"] = self.steering_rate()
        if self.joint_angles_at_goal is not None and self.path is not None:
            payload["joint_angles_at_goal_deg"] = [math.degrees(t) for t in self.joint_angles_at_goal]
        if self.report is not None:
            payload["report"] = self.report.to_dict()
            if self.path is not None:
                payload["chain"] = chain_to_dict(self.report.trajectory)
        if self.trajectory is not None and self.report is not None:
            payload["trajectory"] = {"s": self.report.trajectory.s, "speed": self.trajectory.speed,
                                     "time": self.trajectory.time,
                                     "curvature": self.report.trajectory.curvature,
                                     "direction": self.report.trajectory.direction}
        payload["vehicle"] = vehicle_to_dict(self.vehicle)
        return payload

    @property
    def joint_angles_at_goal(self) -> np.ndarray | None:
        """theta_i at the end of the returned (or last candidate) path (rad)."""
        report = self.report
        if report is None:
            return None
        return report.trajectory.joint_angles[-1].copy()



def plan(grid: OccupancyGrid, vehicle: Vehicle, request: PlanRequest,
         progress: ProgressCallback | None = None, *, clock: Callable[[], float] | None = None,
         cancel: Callable[[], bool] | None = None, cache: SearchCache | None = None) -> PlanResult:
    """Plan a tractor path that the whole chain can drive, or say why there is none.

    Parameters
    ----------
    grid : OccupancyGrid
        The map; unknown cells are occupied unless the grid says otherwise,
        and outside the map is a collision.
    vehicle : Vehicle
        The tractor and its trailers (:func:`~planner.model.vehicle.load_vehicle`
        makes one from a preset or a YAML file): their geometry, joint limits
        and steering lock decide what is feasible.
    request : PlanRequest
        What to plan: the start and goal poses (m, m, rad), the start's joint
        angles, the goal unit and tolerance, the seed, the time budget (s) and
        the option groups of the stages (``sampling``, ``search``, ``verify``,
        ``smoothing``).
    progress : callable, optional
        Called with a :class:`~planner.core.progress.Progress` at each stage of each
        attempt (for a progress line; it must be cheap and must not raise).
    clock : callable, optional
        The monotonic clock (s) the time budget runs on; default
        :func:`time.perf_counter`. A test's own clock decides by counts.
    cancel : callable, optional
        ``cancel() -> bool``, as a planner server's cancel checker (Nav2's
        ``cancel_checker``): polled wherever the budget is (OMPL's termination
        condition, between stage-2 batches, between the pre-checks) and at
        the checkpoints inside units of work (each verification, the
        continuous-curvature fit, the smoothing pass, a batch's steps and
        shots: :func:`planner.core.budget.checkpoint`); once it returns true
        the plan stops at that poll and returns ``cancelled``, with no path.
        It must be cheap and must not raise.
    cache : SearchCache, optional
        Stage 2's tables kept for later plans on the same grid object with
        the same vehicle (:class:`~planner.search.heuristics.SearchCache`,
        as a matrix's worker keeps one); the plan is the same with or without.

    Returns
    -------
    PlanResult
        ``status`` SUCCESS only with a path that passed :func:`verify`.
        Wall time stays within ``request.time_limit`` plus the overrun stated
        in :class:`~planner.core.budget.Budget`. The steering analysis (cached per
        vehicle) and the pre-checks count against the budget: a budget spent
        by them ends the plan as ``no_path`` before any planning, its reason
        naming the step, and a stage that later runs out says how much of the
        budget the pre-checks used.

    Notes
    -----
    The steps: the pre-checks (:func:`_pre_checks`); stage 1's attempts with
    the probe between them and the hand-over to stage 2 (:class:`_Schedule`);
    the full chain search in what is left of the budget, unless the probe
    already settled it; the final verification of a stage-2 path. The map's
    collision world, distance field and planning buffers are built once per
    grid object and reused by later calls with the same grid.
    """
    _check_arguments(grid=(grid, OccupancyGrid), vehicle=(vehicle, Vehicle), request=(request, PlanRequest))
    budget = Budget(request.time_limit, clock, cancel)
    out = _Outcome(request, vehicle, budget)
    unit = request.goal_unit_index(vehicle)

    def tell(stage: str, attempt: int, note: str = "") -> None:
        out.step = stage
        if progress is not None:
            elapsed = budget.elapsed()
            progress(Progress(stage, attempt, request.sampling.max_attempts, elapsed, request.time_limit - elapsed,
                              note))

    with budget.watched():
        try:
            return _planned(grid, vehicle, request, unit, out, tell, cache)
        except PlanCancelled:
            # a checkpoint inside a unit of work (a verification, the fit, a search batch) saw the cancel
            return out.finish(PlanStatus.CANCELLED, f"cancelled after {budget.elapsed():.3f} s, during {out.step}")


def _planned(grid: OccupancyGrid, vehicle: Vehicle, request: PlanRequest, unit: int, out: _Outcome,
             tell: Callable[..., None], cache: SearchCache | None) -> PlanResult:
    """The body of :func:`plan` (its Notes list the steps), within the budget ``out`` holds."""
    budget = out.budget
    ready = _pre_checks(grid, vehicle, request, unit, out, tell, cache)
    if isinstance(ready, PlanResult):
        return ready
    schedule = _Schedule(grid, vehicle, request, ready, out, tell)
    done = schedule.stage1()
    if done is not None:
        return done
    status1, reason1 = schedule.stage1_summary()
    stage1 = schedule.attempts
    attempts, first = stage1.attempts_made, stage1.first_solution
    if not request.chain_search or (budget.expired() and schedule.settled is None):
        if schedule.probe_reason:
            reason1 = f"{reason1}; {schedule.probe_reason}"
        # with stage 2 to follow, only the clock stops the plan here
        return out.finish(status1, reason1, report=stage1.best_failed, attempts=attempts, first=first,
                          stopped_by="clock" if request.chain_search else stage1.stopped_by)

    # stage 2: the chain-state search, in what is left of the same budget
    # (unless the probe already settled it: the search is deterministic, a rerun would repeat it)
    if schedule.settled is not None:
        search = schedule.settled
    else:
        tell("chain search", 0, reason1)
        search = schedule.chain_search(request.search.max_expansions)
    stage1_text = f"stage 1: {reason1}"
    if search.status in _SEARCH_SETTLED:
        return out.finish(PlanStatus.SEARCH_EXHAUSTED, f"{search.reason} ({stage1_text})", report=stage1.best_failed,
                          attempts=attempts, first=first)
    if search.path is None:
        return out.finish(status1, f"{stage1_text}; stage 2: {search.reason}", report=stage1.best_failed,
                          attempts=attempts, first=first, stopped_by=_SEARCH_STOPS.get(search.status))
    if first is None:
        first = budget.elapsed()
    # the final verification: a stage-2 path passes the same independent check as every other
    out.step = "the final verification"
    report = verify(vehicle, grid, search.path, ready.options, world=ready.world)
    miss = schedule.tolerance.miss(report) if report.passed else ""
    if report.passed and not miss:
        done = out.finish(PlanStatus.SUCCESS, f"stage 2 (chain search) {search.reason}; {stage1_text}", search.path,
                          report, attempts, first, budget.elapsed(), stage="chain")
        return schedule.continuous_retry(done, attempts, first, stage1_text) or done
    first_bad = report.first_violation()
    why = miss or (first_bad.describe(report.unit_names) if first_bad is not None else "failed")
    return out.finish(PlanStatus.VERIFICATION_FAILED, f"the chain search's path failed verification: {why} "
                      f"({stage1_text})", report=report, attempts=attempts, first=first)


# what an invalid tractor query makes of the plan: stage 1's ends that no repair and no stage 2 changes
_INVALID_TRACTOR = {
    "invalid_start": PlanStatus.INVALID_START,
    "invalid_goal": PlanStatus.INVALID_GOAL,
    "start_outside_map": PlanStatus.START_OUTSIDE_MAP,
    "goal_outside_map": PlanStatus.GOAL_OUTSIDE_MAP,
}
# chain-search answers that are definite: a rerun of the deterministic search would repeat them
_SEARCH_SETTLED = ("exhausted", "unreachable")
# what stopped a chain search that found no path, as PlanStatistics.stopped_by says it
_SEARCH_STOPS = {"time": "clock", "expansion_limit": "count"}
# the statuses of a plan that ended without an answer: only they say what stopped them
_UNANSWERED = (PlanStatus.NO_PATH, PlanStatus.VERIFICATION_FAILED)


class _Outcome:
    """Makes the :class:`PlanResult` of one plan, whichever step ends it.

    It gathers what the result reports besides the step's own answer: the
    steering limit and the turning radius once known, stage 2's counters,
    the pre-checks' times; and it turns any answer into ``cancelled`` once
    the caller's cancel checker has said so.
    """

    def __init__(self, request: PlanRequest, vehicle: Vehicle, budget: Budget):
        from planner.sampling.tractor import PlannerName

        self.request, self.vehicle, self.budget = request, vehicle, budget
        # OMPL spellings too: BITstar, RRTConnect
        self.planner = PlannerName(canonical_planner(request.sampling.planner))
        self.prechecks = _PreChecks(budget)
        self.limit: SteeringLimit | None = None
        self.radius = math.nan  # the turning radius as stage 1's repairs left it
        self.search_stats: dict = {}
        self.align_note = ""  # why an aligned arrival may not exist, added to a plan that found none
        self.step = "the pre-checks"  # what the plan is doing, as its progress line says it (a cancel names it)
        # smooths a verified path before it is returned (set once the map's world and the goal are known)
        self.smoother: Callable[..., tuple[TractorPath, VerificationReport, SmoothingSummary]] | None = None

    def finish(self, status: PlanStatus, reason: str, path: TractorPath | None = None,
               report: VerificationReport | None = None, attempts=(), first: float | None = None,
               first_verified: float | None = None, stage: str | None = None,
               stopped_by: str | None = None) -> PlanResult:
        budget, request = self.budget, self.request
        if status is not PlanStatus.CANCELLED and budget.cancelled():
            # whatever the stage made of a budget that stopped it: the caller asked to stop
            status, reason = PlanStatus.CANCELLED, f"cancelled after {budget.elapsed():.3f} s (then: {reason})"
        if self.align_note and status in _UNANSWERED + (PlanStatus.SEARCH_EXHAUSTED,):
            reason = f"{reason}; {self.align_note}"
        success = status is PlanStatus.SUCCESS
        smoothing = None
        if success and path is not None and report is not None and self.smoother is not None:
            self.step = "smoothing"
            path, report, smoothing = self.smoother(path, report, radius=self.radius, stop=budget.expired)
            first_verified = budget.elapsed()  # the returned path's final verification is the smoothed one's
            if budget.cancelled():  # the smoothing pass stops at a cancel with what it has: no path after all
                return self.finish(PlanStatus.CANCELLED, f"cancelled after {budget.elapsed():.3f} s, during "
                                   "smoothing")
        trajectory = speed_profile(report.trajectory, request.speed,
                                   curvature_rate=self.vehicle.tractor.curvature_rate) if (
            report is not None and path is not None and success) else None
        stats = PlanStatistics(first, first_verified, budget.elapsed(), len(attempts), self.planner.value,
                               request.seed, stage=stage if success else None, budget_overrun=budget.overrun(),
                               stopped_by=stopped_by if status in _UNANSWERED else None, smoothing=smoothing,
                               **self.search_stats)
        return PlanResult(status, reason, path if success else None, report, trajectory, tuple(attempts), stats,
                          request, self.limit, self.radius, self.vehicle)

    def out_of_time(self, spent: BudgetSpent) -> PlanResult:
        """The plan's end when the budget ran out during a pre-check (``spent`` names it)."""
        budget, prechecks = self.budget, self.prechecks
        if budget.cancelled():
            return self.finish(PlanStatus.CANCELLED, f"cancelled after {budget.elapsed():.3f} s, during "
                                                     f"{spent.step}, before any planning")
        prechecks.done(spent.step)
        steps = prechecks.used_text("; ") if len(prechecks.steps) > 1 else ""
        why = ("; a grid's first plan builds its distance field there (later plans with the same grid object "
               "do not)") if spent.step == _START_CHECK else ""
        return self.finish(PlanStatus.NO_PATH, f"{spent}, before any planning{steps}{why}", stopped_by="clock")


@dataclass(frozen=True)
class _Ready:
    """What the pre-checks leave for planning: the collision world, the verification options, reachability."""

    world: ObstacleWorld
    options: VerifyOptions
    unit: int
    reach: Reachability | None  # None until stage 2 needs it (or without stage 2)
    cache: SearchCache | None = None


def _pre_checks(grid: OccupancyGrid, vehicle: Vehicle, request: PlanRequest, unit: int, out: _Outcome,
                tell: Callable[..., None], cache: SearchCache | None = None) -> _Ready | PlanResult:
    """The steps before planning, each timed and polling the budget; a PlanResult when one ends the plan.

    The steering limit (and from it the turning radius), the start and the
    goal inside the map, the chain standing clear at its start, the goal
    unit's body clear at the goal, and the goal's reachability (the goal
    unit as a disc: a walled-in goal is a definite answer before any
    planning). Reachability is decided cheaply first (:func:`_goal_connected`);
    only a goal that test cannot vouch for pays for stage 2's distances here,
    otherwise stage 2 makes them if it runs.
    """
    from planner.check.collision import ObstacleWorld
    from planner.check.posecheck import end_relief
    from planner.search import heuristics

    prechecks = out.prechecks
    try:
        out.limit = limit = steering_limit(vehicle, budget=out.budget)
    except BudgetSpent as spent:
        return out.out_of_time(spent)
    if not (limit.gamma_max > 0 and math.isfinite(limit.gamma_max)):
        raise ConfigError("tractor.max_curvature", None,
                          "the vehicle has no curvature limit: give the tractor a steering lock")
    if request.allow_reverse:
        require_reversible(vehicle)  # a chain that cannot be steered backwards at all is refused before any search
    out.radius = request.planning_radius(limit)
    try:
        prechecks.check("the steering-limit analysis")
    except BudgetSpent as spent:
        return out.out_of_time(spent)
    for name, pose, status in (("start", request.start, PlanStatus.START_OUTSIDE_MAP),
                               ("goal", request.goal, PlanStatus.GOAL_OUTSIDE_MAP)):
        if outside(grid, pose):
            return out.finish(status, f"{name} ({pose.x:.2f}, {pose.y:.2f}) is outside the map {grid.bounds()}")
    world = ObstacleWorld.of(grid)
    options = replace(request.verify_options(), steering_limit=limit.gamma_max)

    # the chain as it stands at the start must be clear before anything is planned
    tell("check start", 0)
    # a unit clear of obstacles but inside its margin at either end is planned out of (into): relieved options
    ends = end_relief(grid, vehicle, request.start, request.goal, unit, options, world=world)
    if ends.invalid is not None and ends.invalid[0] == "start":
        return out.finish(PlanStatus.INVALID_START, ends.invalid[1], report=ends.invalid[2])
    try:  # on a grid's first plan this builds its distance field
        prechecks.check(_START_CHECK)
    except BudgetSpent as spent:
        return out.out_of_time(spent)
    if ends.invalid is not None:
        return out.finish(PlanStatus.INVALID_GOAL, ends.invalid[1])
    options, goal = ends.options, request.goal
    # a goal the goal unit cannot reach even as a disc (walled in) is answered before any planning; the distances
    # behind that answer (stage 2's guide) are computed here only when the cheap test cannot vouch for the goal
    reach = None
    if request.chain_search and not _goal_connected(grid, vehicle, request, unit):
        reach = heuristics.goal_reachability(grid, vehicle, request.start, request.verify.initial_joint_angles, unit,
                                             goal, request.search.xy_resolution, cache)
        if not reach.reachable:  # a definite answer, even when it took the whole budget
            return out.finish(PlanStatus.SEARCH_EXHAUSTED, reach.reason)
    try:
        prechecks.check("the goal check (clearance and reachability)")
    except BudgetSpent as spent:
        return out.out_of_time(spent)
    return _Ready(world, options, unit, reach, cache)


def _goal_connected(grid: OccupancyGrid, vehicle: Vehicle, request: PlanRequest, unit: int) -> bool:
    """Whether the goal unit's body centre certainly reaches its goal as a disc: the cheap side of the goal check.

    :func:`planner.search.heuristics.goal_reachability` answers with a
    Dijkstra over the coarse cells its inscribed disc may pass; that its
    start and goal cells lie in one 8-connected component of those cells is
    the same condition (finite distance), decided by two look-ups in a
    labelling kept with the grid per disc and cell size. False means "ask
    the full check", which also says why.
    """
    from scipy import ndimage

    from planner.search import heuristics
    from planner.search.rollout import unit_poses

    body = vehicle.bodies[unit]
    radius = min(body.half_width, body.half_length)
    f = max(1, round(request.search.xy_resolution / grid.resolution))
    labels_by_disc = grid.__dict__.setdefault("_passable_components", {})
    labels = labels_by_disc.get((radius, f))
    if labels is None:
        labels, _ = ndimage.label(heuristics._passable_cells(grid, radius, f), structure=np.ones((3, 3), bool))
        labels_by_disc[(radius, f)] = labels
    joints = request.verify.initial_joint_angles
    theta0 = np.zeros(vehicle.n_trailers) if joints is None else np.asarray(joints, float).reshape(-1)
    start = unit_poses(vehicle, request.start.as_array(), theta0)[unit]
    ends = np.array([start, request.goal.as_array()])
    centres = ends[:, :2] + body.center_offset * np.stack([np.cos(ends[:, 2]), np.sin(ends[:, 2])], -1)
    cells = grid.world_to_cell(centres) // f
    if not np.all((cells >= 0) & (cells < np.array(labels.shape))):
        return False
    a, b = labels[cells[0, 0], cells[0, 1]], labels[cells[1, 0], cells[1, 1]]
    return bool(a > 0 and a == b)


class _Schedule:
    """Stage 1's attempts, the stage-2 probe between them, and the hand-over to the full chain search.

    With stage 2 behind it, stage 1 is the fast path: a few attempts
    (``stage1_attempts``) within its share of the budget (``stage1_share``),
    then the chain search. After stage 1's first failed attempt (no tractor
    path, or a failed verification whose repair keeps the direction of
    travel) the search runs first as a probe bound by a count
    (``probe_expansions``): the probe is cheap next to a repair, which costs a
    whole OMPL run and often does not converge. The full search later goes on
    where the probe stopped (one :class:`~planner.search.passes.ChainSearch`),
    so the probe's work is never repeated; a probe that settled the question
    (exhausted, unreachable, or the whole expansion cap) is the answer.
    """

    def __init__(self, grid: OccupancyGrid, vehicle: Vehicle, request: PlanRequest, ready: _Ready,
                 out: _Outcome, tell: Callable[..., None]):
        from planner.search.dock import straight_chain_tractor_pose

        self.grid, self.vehicle, self.request, self.ready = grid, vehicle, request, ready
        self.out, self.budget, self.tell = out, out.budget, tell
        self.search: ChainSearch | None = None  # made by the probe or the full search, which goes on from it
        self.settled: SearchResult | None = None  # a stage-2 answer that the full search would only repeat
        self.probe_reason = ""
        self.probed = False
        self.search_radius = out.radius  # stage 2 keeps the mission's radius whatever stage 1's repairs made of it
        unit, stage2 = ready.unit, request.chain_search
        tolerance, sampling = request.goal_tolerance, request.sampling
        self.tolerance = GoalCheck(unit, request.goal, tolerance.position, tolerance.heading,
                                   tolerance.align if request.align else None)
        self.stage_end = self.budget.stage_share(sampling.stage1_share if stage2 else None)
        self.n_attempts = min(sampling.max_attempts, sampling.stage1_attempts) if stage2 else sampling.max_attempts
        self.probe_pays = stage2 and sampling.probe_expansions > 0 and self.n_attempts > 1
        # stage 1 plans the tractor; a trailer goal becomes the tractor pose of a straight chain, arriving aligned
        settings = Stage1Settings(
            start=request.start,
            tractor_goal=request.goal if unit == 0 else straight_chain_tractor_pose(vehicle, unit, request.goal),
            tolerance=self.tolerance, planner=out.planner, seed=request.seed, radius=out.radius,
            # the tractor's planning margin covers at least what verification will require of it
            clearance=max(sampling.tractor_clearance, ready.options.required_clearance(0)),
            allow_reverse=request.allow_reverse, align=request.align or unit > 0, check_align=request.align,
            align_tolerance=tolerance.align, max_iterations=sampling.max_iterations,
            improve_time=sampling.improve_time, repair=sampling.repair, n_attempts=self.n_attempts,
            stage_end=self.stage_end, stage2=stage2, sharpness=request.sharpness(vehicle),
            continuous_at_cusps=request.continuous_at_cusps)
        self.attempts = Stage1(grid, vehicle, ready.world, ready.options, settings, self.budget, tell)
        if request.align and vehicle.n_trailers:
            out.align_note = _align_note(vehicle, tolerance.align, self.attempts.run_in)
        # the smoothing pass (or, turned off, the weave figures alone) for whichever stage returns a path
        from planner.smoothing.shortcut import smooth_verified

        goal_check = self.tolerance
        out.smoother = partial(smooth_verified, vehicle, grid, world=ready.world, settings=request.smoothing,
                               ends_well=lambda report: not goal_check.miss(report),
                               sharpness=request.sharpness(vehicle), across_cusps=request.continuous_at_cusps,
                               reverse=request.allow_reverse)

    def stage1(self) -> PlanResult | None:
        """Run stage 1 with its probes: the plan when that ends it, else None (stage 2 may follow)."""
        stage1, out = self.attempts, self.out
        if stage1.skip and not self.request.chain_search:
            return out.finish(PlanStatus.INVALID_GOAL, stage1.note)
        for attempt, probe_point, failure in stage1.attempts():
            out.radius = stage1.radius
            if self.probe_pays and not self.probed and probe_point:
                done, hand_over = self.probe(attempt.index, failure, attempt.repair)
                if done is not None:
                    return done
                if hand_over:
                    break
        out.radius = stage1.radius
        if stage1.invalid is not None:
            status, why, report = stage1.invalid
            return out.finish(_INVALID_TRACTOR[status], why, report=report, attempts=stage1.attempts_made)
        if stage1.verified is not None:
            # the time to the first verified path: the first solution is verified before it is improved
            first_verified = stage1.first_verified if stage1.first_verified is not None else self.budget.elapsed()
            relieved = f"; {stage1.relieved}" if stage1.relieved else ""  # an end inside the tractor's margin
            return out.finish(PlanStatus.SUCCESS, f"verified on attempt {stage1.verified.index + 1}{relieved}",
                              stage1.verified.path, stage1.verified.report, stage1.attempts_made,
                              stage1.first_solution, first_verified, stage="tractor")
        return None

    def chain_search(self, max_expansions: int | None) -> SearchResult:
        """Run (or go on with) the one chain search, to ``max_expansions`` more or the budget."""
        from planner.search.passes import ChainSearch

        request, ready, vehicle = self.request, self.ready, self.vehicle
        if self.search is None and ready.reach is None:
            # the goal check vouched for the goal cheaply: the distances that guide the search are made now
            from planner.search import heuristics

            reach = heuristics.goal_reachability(self.grid, vehicle, request.start, request.verify.initial_joint_angles,
                                                 ready.unit, request.goal, request.search.xy_resolution, ready.cache)
            ready = self.ready = replace(ready, reach=reach)
        if self.search is None:
            # the planning radius of stage 1 (before its repairs): the search's gamma is gamma_0m / radius_margin,
            # so its curvature stays within gamma_0m with the margin
            self.search = ChainSearch(
                self.grid, vehicle, request.start, request.verify.initial_joint_angles,
                GoalSpec(ready.unit, request.goal, request.goal_tolerance.position, request.goal_tolerance.heading,
                         request.goal_tolerance.align if request.align else None),
                gamma=1.0 / self.search_radius, allow_reverse=request.allow_reverse,
                step=ready.options.resolved_step(self.grid),
                options=request.search_options(),
                # each unit's own clearance, as verification requires it (a larger one could make a false "no")
                world=ready.world, shot_radius=self.search_radius,
                obstacle_clearance=tuple(ready.options.least_clearance(u) for u in range(vehicle.n_units)),
                unit_clearance=request.verify.unit_clearance,
                distance_to_goal=ready.reach.distance if ready.reach is not None else None, cache=ready.cache,
                sharpness=request.sharpness(vehicle) if request.search.curvature_state else None,
                continuous_at_cusps=request.continuous_at_cusps)
        found = self.search.run(max_expansions, self.budget.remaining)
        # the counters count the probe's run and the full one's; the time adds up
        stats = self.out.search_stats
        stats.update(expansions=found.expansions, analytic_shots=found.analytic_shots, rollouts=found.rollouts,
                     search_time=stats.get("search_time", 0.0) + found.elapsed)
        return found

    def continuous_retry(self, done: PlanResult, attempts, first: float | None, stage1_text: str) -> PlanResult | None:
        """Stage 2 once more with the curvature in its state, where the arc path ``done`` is not continuous (issue 21).

        Only with a steering rate, ``curvature_state`` off,
        ``continuous_retry`` > 0 and the smoothing pass on (off, the path is
        returned as the stage found it), and when that pass left the
        verified arc path with a curvature jump: a curvature-state search
        (:class:`planner.search.passes.ChainSearch` with ``sharpness``) of at
        most ``continuous_retry`` expansions in what is left of the budget
        (and of ``max_expansions``, which counts both searches).
        Its path, if it passes the final verification, is the plan (smoothed
        as every path is); else ``done`` with the retry's counts and time and
        a reason that says the path keeps its jump. None when no retry runs
        (the caller returns ``done``), as for a path that reverses a chain of
        two trailers or more.
        """
        from planner.search.passes import ChainSearch

        request, ready, vehicle, budget = self.request, self.ready, self.vehicle, self.budget
        sigma = request.sharpness(vehicle)
        options = request.search_options()
        stats = self.out.search_stats
        cap = options.continuous_retry if options.max_expansions is None else \
            min(options.continuous_retry, options.max_expansions - stats.get("expansions", 0))
        if sigma is None or options.curvature_state or cap <= 0 or not request.smoothing.enabled \
                or done.steering_rate()["continuous_curvature"] is not False or ready.reach is None:
            return None
        if vehicle.n_trailers >= 2 and done.path is not None and any(s.direction < 0 for s in done.path.segments):
            # reversing two trailers and more within the rate: the rate-limited reverse law loses these chains,
            # and the retry spent its whole cap for no continuous path (docs/benchmarks.md): not tried
            return None
        if budget.expired():  # polled only where a retry would run; a cancel seen here ends the plan so
            return self._cancelled() if budget.cancelled() else None
        search = ChainSearch(
            self.grid, vehicle, request.start, request.verify.initial_joint_angles,
            GoalSpec(ready.unit, request.goal, request.goal_tolerance.position, request.goal_tolerance.heading,
                     request.goal_tolerance.align if request.align else None),
            gamma=1.0 / self.search_radius, allow_reverse=request.allow_reverse,
            step=ready.options.resolved_step(self.grid), options=options, world=ready.world,
            shot_radius=self.search_radius,
            obstacle_clearance=tuple(ready.options.least_clearance(u) for u in range(vehicle.n_units)),
            unit_clearance=request.verify.unit_clearance, distance_to_goal=ready.reach.distance, cache=ready.cache,
            sharpness=sigma, continuous_at_cusps=request.continuous_at_cusps)
        self.tell("chain search (continuous curvature)", 0, "the smoothed arc path has a curvature jump")
        found = search.run(cap, budget.remaining)
        if budget.cancelled():
            return self._cancelled()
        stats.update(expansions=stats.get("expansions", 0) + found.expansions,
                     analytic_shots=stats.get("analytic_shots", 0) + found.analytic_shots,
                     rollouts=stats.get("rollouts", 0) + found.rollouts,
                     search_time=stats.get("search_time", 0.0) + found.elapsed)
        report = None if found.status != "found" or found.path is None else \
            verify(vehicle, self.grid, found.path, ready.options, world=ready.world)
        if report is None or not report.passed or self.tolerance.miss(report):
            why = found.reason if report is None else "its path failed verification"
            return replace(done, reason=f"{done.reason}; the curvature-state retry found no continuous path ({why})",
                           statistics=replace(done.statistics, total_time=budget.elapsed(), **{
                               k: v for k, v in stats.items() if k in ("expansions", "analytic_shots", "rollouts",
                                                                       "search_time")}))
        return self.out.finish(PlanStatus.SUCCESS, f"stage 2 (chain search, continuous curvature: the smoothed arc "
                               f"path had a curvature jump) {found.reason}; {stage1_text}", found.path, report,
                               attempts, first, budget.elapsed(), stage="chain")

    def _cancelled(self) -> PlanResult:
        return self.out.finish(PlanStatus.CANCELLED, f"cancelled after {self.budget.elapsed():.3f} s, during the "
                               "continuous-curvature retry")

    def probe(self, k: int, failure: str, note: str) -> tuple[PlanResult | None, bool]:
        """After stage 1's attempt ``k`` failed: a chain search bound by a count, before the repairs.

        Returns the plan when the probe's path passed, and whether stage 1
        hands over now (also when its share has no room for a probe and a
        repair after it, :meth:`Budget.probe_room`).
        """
        request, budget = self.request, self.budget
        self.probed = True
        if not budget.probe_room(self.stage_end):
            return None, True
        cap = request.sampling.probe_expansions if request.search.max_expansions is None else min(
            request.sampling.probe_expansions, request.search.max_expansions)
        self.tell("chain search (probe)", k + 1, note)
        found = self.chain_search(cap)
        self.probe_reason = f"stage 2 (probe): {found.reason}"
        if found.status == "found" and found.path is not None:
            checked = verify(self.vehicle, self.grid, found.path, self.ready.options, world=self.ready.world)
            if checked.passed and not self.tolerance.miss(checked):
                first = self.attempts.first_solution
                if first is None:
                    first = budget.elapsed()
                done = self.out.finish(PlanStatus.SUCCESS, f"stage 2 (chain search, probe after attempt {k + 1}) "
                                       f"{found.reason}; stage 1: {failure}", found.path, checked,
                                       self.attempts.attempts_made, first, budget.elapsed(), stage="chain")
                return self.continuous_retry(done, self.attempts.attempts_made, first, f"stage 1: {failure}") \
                    or done, True
        elif found.status in _SEARCH_SETTLED or (found.status == "expansion_limit"
                                                 and cap == request.search.max_expansions):
            self.settled = found  # deterministic: the full search would end the same way
        return None, budget.expired()

    def stage1_summary(self) -> tuple[PlanStatus, str]:
        """Stage 1's answer had it been the only stage: the status and the reason."""
        stage1, budget = self.attempts, self.budget
        if stage1.note:
            return (PlanStatus.VERIFICATION_FAILED if stage1.found_any else PlanStatus.NO_PATH), stage1.note
        if not stage1.found_any and stage1.handed_over:
            return PlanStatus.NO_PATH, (f"no tractor path in {len(stage1.counted)} attempt(s) "
                                        f"({budget.elapsed():.2f} s), then handed over to the chain search")
        if not stage1.found_any:
            return PlanStatus.NO_PATH, _no_tractor_path(
                self.request, stage1.counted, self.n_attempts, self.stage_end, self.request.chain_search,
                budget.elapsed()) + self.out.prechecks.used_text("; ", significant=True)
        best = stage1.best_failed
        v = best.first_violation() if best is not None else None
        why = v.describe(best.unit_names) if v is not None and best is not None else "no verified path"
        return (PlanStatus.VERIFICATION_FAILED,
                f"{len(stage1.attempts_made)} attempt(s), none passed verification; last: {why}")


_START_CHECK = "the start check"


def _align_note(vehicle: Vehicle, tolerance: float, run_in: float) -> str:
    """Why ``align`` may have no answer: how long a straight run-in the chain needs to settle (m, rad)."""
    return (f"with align every joint must end within {math.degrees(tolerance):.1f} deg, which {vehicle.name} "
            f"reaches only after a straight run-in of about {run_in:.1f} m into the goal (from a turn at half "
            "its curvature limit): a goal without room for one may have no aligned arrival; a larger "
            "align_tolerance shortens it")


class _PreChecks:
    """The steps :func:`plan` takes before planning, timed on its budget and polling it.

    So that a budget spent before planning ends the plan naming the step
    that spent it, and a stage that later runs out of time says how much the
    pre-checks took of it.
    """

    def __init__(self, budget: Budget):
        self.budget = budget
        self.steps: list[tuple[str, float]] = []  # (step, seconds), in order
        self._mark = 0.0

    def done(self, step: str) -> None:
        """Record ``step`` as ended now (once)."""
        if not any(name == step for name, _ in self.steps):
            now = self.budget.elapsed()
            self.steps.append((step, now - self._mark))
            self._mark = now

    def check(self, step: str) -> None:
        """Record ``step`` and raise :class:`BudgetSpent` naming it if the budget is spent."""
        self.done(step)
        self.budget.check(step)

    def used_text(self, lead: str, *, significant: bool = False) -> str:
        """``lead`` + what the pre-checks used of the budget; empty when none (or, ``significant``, when that
        is less than :attr:`Budget.SIGNIFICANT_PRECHECKS` of it)."""
        total = sum(t for _, t in self.steps)
        if not self.steps or (significant and total < Budget.SIGNIFICANT_PRECHECKS * self.budget.time_limit):
            return ""
        parts = ", ".join(f"{name} {t:.2f} s" for name, t in self.steps)
        return f"{lead}the pre-checks used {total:.2f} s of the {self.budget.time_limit:g} s budget ({parts})"




def _no_tractor_path(request: PlanRequest, counted: list[bool], n_attempts: int, stage1_budget: float,
                     stage2: bool, elapsed: float) -> str:
    """Stage 1's no-path reason, naming what stopped it: the iteration count or the time budget.

    ``counted[k]`` says whether attempt ``k`` ended at ``max_iterations``
    rather than at its share of the budget. Fewer attempts than
    ``n_attempts``, or a last attempt (handed all that was left) stopped by
    the clock, means the budget ran out. Times in s.
    """
    n, k = len(counted), sum(counted)
    clock = (f"stage 1's {stage1_budget:.2f} s share of the {request.time_limit:g} s time budget" if stage2
             else f"the {request.time_limit:g} s time budget")
    counts = f"max_iterations {request.sampling.max_iterations}"
    if n < n_attempts or not n or not counted[-1]:
        return (f"no tractor path before {clock} ran out ({n} attempt(s), {elapsed:.2f} s"
                + (f"; {k} stopped at {counts})" if k else ")"))
    if k == n:
        return f"no tractor path in {n} attempt(s), each stopped at {counts} ({elapsed:.2f} s)"
    return (f"no tractor path in {n} attempt(s) ({elapsed:.2f} s): {k} stopped at {counts}, "
            f"{n - k} at their share of {clock}")




