"""Is the chain free at one pose? The verdict behind ``show`` and ``check-pose``.

A pose check is a verification of a path of length zero: the chain stands at
the tractor pose with the given joint angles, and every check of
:func:`planner.check.verification.verify` applies (obstacle clearance per unit,
outside the map, joint limits, contact between units). So a pose that passes
here is a start :func:`planner.pipeline.plan` accepts, with the same options;
so is one whose only failures are clearances short of the required ones but
positive (:attr:`PoseCheck.in_collision` False): the plan starts from it
keeping its own clearance near it (:func:`end_relief`, :mod:`planner.check.relief`).

Examples
--------
>>> from planner.io.scenarios import build
>>> from planner.model.vehicle import load_vehicle
>>> from planner.model.path import Pose
>>> check = check_pose(build("warehouse"), load_vehicle("tugger-train"), Pose(18.0, 5.3, 0.0))
>>> check.passed, len(check.units)
(True, 5)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from planner.chain.interunit import unit_corners
from planner.core.outputs import to_jsonable
from planner.core.validate import instance
from planner.errors import ConfigError, TrailerPlannerError
from planner.model.grid import OccupancyGrid
from planner.model.path import Pose, Segment, TractorPath
from planner.model.vehicle import Vehicle

from .collision import ObstacleWorld
from .relief import EndRelief, floor_clearance
from .verification import UnitClearance, VerificationReport, VerifyOptions, Violation, ViolationKind, verify

__all__ = ["EndCheck", "PoseCheck", "UnitVerdict", "check_pose", "end_relief", "plan_end_checks"]


@dataclass(frozen=True)
class UnitVerdict:
    """One unit at the pose: its footprint, its nearest obstacle and whether it is free.

    ``corners`` is ``(4, 2)`` (m, world frame); ``nearest`` the unit's
    clearance record from the verification (``nearest.clearance``: signed
    distance to the nearest obstacle, m, negative inside one; ``body_xy``,
    ``obstacle_xy``: the nearest points); ``required`` what this unit must
    keep; ``free`` False when any check fails for it.
    """

    unit: int
    name: str
    corners: np.ndarray = field(repr=False)
    nearest: UnitClearance
    required: float
    free: bool


@dataclass(frozen=True)
class PoseCheck:
    """The verdict of :func:`check_pose`."""

    passed: bool
    pose: Pose
    joint_angles: tuple[float, ...]
    units: tuple[UnitVerdict, ...]
    violations: tuple[Violation, ...]
    report: VerificationReport = field(repr=False)

    @property
    def in_collision(self) -> bool:
        """False when every failure is a clearance short of the required one but positive.

        Such a pose is inside the margin, not in collision: :func:`planner.pipeline.plan`
        starts from it (:mod:`planner.check.relief`).
        """
        return any(not _inside_margin(v) for v in self.violations)

    def summary(self) -> str:
        """One line for the verdict, one per unit and one per violation."""
        p = self.pose
        joints = ", ".join(f"{math.degrees(t):.1f}" for t in self.joint_angles)
        lines = [f"pose ({p.x:.3f}, {p.y:.3f}, {math.degrees(p.yaw):.1f} deg)"
                 + (f", joints [{joints}] deg" if self.joint_angles else "")
                 + f": {'FREE' if self.passed else 'NOT FREE'}"]
        for u in self.units:
            verdict = "free" if u.free else "NOT FREE"
            lines.append(f"  {u.name:<12} {verdict:<9} clearance {u.nearest.clearance:8.3f} m "
                         f"(needs {u.required:.3f} m)")
        for v in self.violations:
            lines.append("  violation  " + v.describe(self.report.unit_names))
        if not self.passed and not self.in_collision:
            lines.append("  inside the margin but clear of obstacles: a plan may start here (or end here, "
                         "for the goal unit), keeping this pose's own clearance near it")
        return "\n".join(lines)

    def to_dict(self) -> dict:

        return to_jsonable({
            "passed": self.passed,
            "pose": {"x": self.pose.x, "y": self.pose.y, "yaw": self.pose.yaw},
            "joint_angles_deg": [math.degrees(t) for t in self.joint_angles],
            "units": [{"unit": u.unit, "name": u.name, "free": u.free, "clearance": u.nearest.clearance,
                       "required": u.required, "corners": u.corners, "body_xy": u.nearest.body_xy,
                       "obstacle_xy": u.nearest.obstacle_xy} for u in self.units],
            "violations": [v.describe(self.report.unit_names) for v in self.violations],
            "in_collision": self.in_collision,
        })


def check_pose(grid: OccupancyGrid, vehicle: Vehicle, pose: Pose, joint_angles=None,
               options: VerifyOptions | None = None) -> PoseCheck:
    """Check the whole chain standing at ``pose``.

    Parameters
    ----------
    grid : OccupancyGrid
        The map; a unit off it is not free.
    vehicle : Vehicle
        The chain standing behind the tractor.
    pose : Pose
        The tractor's axle pose (m, m, rad).
    joint_angles : sequence of float, optional
        theta_1..theta_n (rad); default a straight chain.
    options : VerifyOptions, optional
        Clearances required (default those of :class:`VerifyOptions`); its
        ``initial_joint_angles`` is replaced by ``joint_angles``.

    Returns
    -------
    PoseCheck
        ``passed`` when every unit is free with its required clearance; per
        unit its corners, obstacle clearance (m) and verdict; the violations
        (``in_collision`` tells a collision from a pose inside the margin) and
        the verification report behind them.
    """

    if isinstance(grid, Vehicle) and isinstance(vehicle, OccupancyGrid):
        raise ConfigError("grid", grid, "must be an OccupancyGrid: the grid and the vehicle are swapped "
                                        "(check_pose(grid, vehicle, pose))")
    instance(grid, OccupancyGrid, "grid", ConfigError, what="an OccupancyGrid")
    instance(vehicle, Vehicle, "vehicle", ConfigError, what="a Vehicle (planner.model.vehicle.load_vehicle makes one)")
    instance(pose, Pose, "pose", ConfigError, what="a Pose")
    if not all(math.isfinite(v) for v in (pose.x, pose.y, pose.yaw)):
        raise ConfigError("pose", (pose.x, pose.y, pose.yaw), "must be finite numbers")
    angles = tuple(float(t) for t in (joint_angles if joint_angles is not None else [0.0] * vehicle.n_trailers))
    if len(angles) != vehicle.n_trailers:
        raise ConfigError("joint_angles", list(angles),
                          f"needs one angle per trailer ({vehicle.n_trailers} for {vehicle.name})")
    if not all(math.isfinite(t) for t in angles):
        raise ConfigError("joint_angles", list(angles), "must be finite numbers")
    base = options or VerifyOptions()
    opts = replace(base, initial_joint_angles=angles or None)
    report = verify(vehicle, grid, TractorPath(pose, (Segment(0.0, 1, 0.0),)), opts)
    poses = report.trajectory.poses[:1]
    corners = unit_corners(vehicle, poses)[0]
    bad = set()
    for v in report.violations:
        bad.add(v.unit)
        if v.other is not None and v.kind is ViolationKind.UNIT_UNIT:
            bad.add(v.other)
    units = [UnitVerdict(u, report.unit_names[u], corners[u].copy(), report.obstacle_clearance[u],
                         opts.required_clearance(u), u not in bad) for u in range(vehicle.n_units)]
    return PoseCheck(report.passed, pose, angles, tuple(units), report.violations, report)


def plan_end_checks(grid: OccupancyGrid, result) -> tuple[PoseCheck | None, PoseCheck | None]:
    """The chain checked at a plan's start (its initial joint angles) and at its goal (straight).

    What a ``no_path`` picture shows: which units stand free at either end.

    Parameters
    ----------
    grid : OccupancyGrid
    result : planner.pipeline.PlanResult

    Returns
    -------
    (PoseCheck or None, PoseCheck or None)
        ``None`` where the pose cannot be checked (e.g. it lies far outside the map's range).
    """
    req = result.request
    options = req.verify_options() if hasattr(req, "verify_options") else None
    checks: list[PoseCheck | None] = []
    start_angles = options.initial_joint_angles if options is not None else None
    for pose, angles in ((req.start, start_angles), (req.goal, None)):
        try:
            checks.append(check_pose(grid, result.vehicle, pose, angles, options))
        except TrailerPlannerError:
            checks.append(None)
    return checks[0], checks[1]


def _inside_margin(v: Violation) -> bool:
    """A violation that is only a clearance short of the required one, with the unit still clear (> 1 um)."""
    return v.kind is ViolationKind.UNIT_OBSTACLE and floor_clearance(v.value) > 0


@dataclass(frozen=True)
class EndCheck:
    """What the start and goal checks of a plan leave: the options to plan with, or why an end is invalid.

    ``options`` carries the :class:`~planner.check.relief.EndRelief` of the
    ends that are clear but inside their margin (``None`` when neither is);
    ``invalid`` is ``("start" or "goal", reason, report or None)`` for an end
    in collision (or off the map, or beyond a joint limit, or with touching units).
    """

    options: VerifyOptions
    invalid: tuple[str, str, VerificationReport | None] | None = None
    unit_names: tuple[str, ...] = ()

    @property
    def notes(self) -> tuple[str, ...]:
        """One line per relieved unit and end (as the verification report's warnings say it)."""
        relief = self.options.relief
        return relief.describe(self.unit_names, self.options.required_clearance) if relief else ()


def end_relief(grid: OccupancyGrid, vehicle: Vehicle, start: Pose, goal: Pose, goal_unit: int,
               options: VerifyOptions, *, world=None) -> EndCheck:
    """Check a plan's start (the whole chain) and goal (the goal unit's body), relieving ends inside the margin.

    A unit standing clear of obstacles but closer than its required clearance
    does not make its end invalid: the options returned require that unit's
    own clearance near the end instead (:mod:`planner.check.relief`). Only an
    end in collision, off the map, beyond a joint limit or with touching units
    is invalid.

    Parameters
    ----------
    grid : OccupancyGrid
    vehicle : Vehicle
    start : Pose
        The tractor's start pose; the chain stands behind it at ``options.initial_joint_angles``.
    goal : Pose
        The goal unit's axle pose.
    goal_unit : int
        The unit that ends at ``goal`` (0 = tractor).
    options : VerifyOptions
        The clearances required (its ``relief`` is replaced).
    world : ObstacleWorld, optional
        The grid's collision world, when already built.

    Returns
    -------
    EndCheck
    """
    options = replace(options, relief=None)
    standing = verify(vehicle, grid, TractorPath(start, (Segment(0.0, 1, 0.0),)), options, world=world)
    hard = [v for v in standing.violations if not _inside_margin(v)]
    if hard:
        return EndCheck(options, ("start", "at the start: " + hard[0].describe(standing.unit_names), standing),
                        vehicle.unit_names)
    relieved_start = tuple((v.unit, floor_clearance(standing.obstacle_clearance[v.unit].clearance))
                           for v in standing.violations)
    relieved_start = tuple(dict(relieved_start).items())  # one entry per unit

    body = vehicle.bodies[goal_unit]
    centre = np.array([[goal.x + body.center_offset * math.cos(goal.yaw),
                        goal.y + body.center_offset * math.sin(goal.yaw)]])
    world = world if world is not None else ObstacleWorld.of(grid)
    clear = float(world.distance(centre, np.array([goal.yaw]), body.half_length, body.half_width,
                                 signed=True).distance[0])
    need = options.required_clearance(goal_unit)
    name = vehicle.unit_names[goal_unit]
    if floor_clearance(clear) <= 0:
        return EndCheck(options, ("goal", f"the {name}'s body at the goal ({goal.x:.2f}, {goal.y:.2f}) "
                                  f"has clearance {clear:.3f} m to obstacles: it is in collision", None),
                        vehicle.unit_names)
    relieved_goal = ((goal_unit, floor_clearance(clear)),) if clear < need else ()
    if relieved_start or relieved_goal:
        options = replace(options, relief=EndRelief(relieved_start, relieved_goal))
    return EndCheck(options, None, vehicle.unit_names)

