"""The tractor alone: what a planner that ignores the trailers returns, checked for the whole chain.

Mainstream planners (Nav2's Smac, OMPL alone) plan the tractor's footprint at
its turning radius and know nothing of what it pulls. :func:`tractor_only`
plans exactly that (the same OMPL planner, radius, footprint, clearance and
seed as a plan's stage 1, without the chain's run-in, pre-goal or margins),
then verifies the whole chain along it. The benchmark suite's baseline column
and the demo's picture of the trailer that clips the rack both come from it.
"""

from __future__ import annotations

from dataclasses import dataclass

from planner.chain.steering import steering_limit
from planner.check.verification import VerificationReport, VerifyOptions, verify
from planner.core.choices import planner_name
from planner.model.grid import OccupancyGrid
from planner.model.path import TractorPath
from planner.model.vehicle import Vehicle
from planner.pipeline import PlanRequest
from planner.sampling.tractor import PlannerName, TractorPlan, TractorQuery, plan_tractor

__all__ = ["TractorOnly", "tractor_only"]


@dataclass(frozen=True)
class TractorOnly:
    """A tractor-only plan and the whole chain's verification along it.

    Attributes
    ----------
    tractor : TractorPlan
        OMPL's answer for the tractor alone (status, path, times).
    report : VerificationReport or None
        The chain along ``tractor.path`` (None when no path was found).
    turning_radius : float
        The radius the tractor was planned at (m): the plan's, ``radius_margin / gamma_0m``.
    max_iterations : int or None
        The OMPL iterations it was given (None: it ran on time).
    """

    tractor: TractorPlan
    report: VerificationReport | None
    turning_radius: float
    max_iterations: int | None

    @property
    def path(self) -> TractorPath | None:
        """The tractor's path, or None."""
        return self.tractor.path

    @property
    def chain_passed(self) -> bool | None:
        """Whether the whole chain passes along it (None without a path)."""
        return None if self.report is None else bool(self.report.passed)

    def describe(self) -> str:
        """One line: what the chain makes of the tractor-only path (its first violation, or that it passes)."""
        if self.report is None:
            return f"the tractor alone found no path ({self.tractor.status.value})"
        budget = "on time" if self.max_iterations is None else f"{self.max_iterations} iterations"
        head = (f"the tractor alone ({self.tractor.planner.value}, {budget}, "
                f"{self.path.length:.1f} m)" if self.path is not None else "the tractor alone")
        worst = self.report.first_violation()
        if worst is None:
            return f"{head}: the whole chain happens to pass along it"
        return f"{head}: {worst.describe(self.report.unit_names)}"


def tractor_only(grid: OccupancyGrid, vehicle: Vehicle, request: PlanRequest, *,
                 max_iterations: int | None = None) -> TractorOnly:
    """Plan ``request`` for the tractor alone, as a chain-unaware planner would, and verify the chain along it.

    Parameters
    ----------
    grid : OccupancyGrid
        The map.
    vehicle : Vehicle
        The chain; only its tractor's footprint and ``gamma_0m`` shape the plan.
    request : PlanRequest
        The plan's request: start, goal, reversing, planner, seed, tractor
        clearance, time limit and the verification options are used.
    max_iterations : int, optional
        OMPL iterations (default the request's ``sampling.max_iterations``);
        more let an optimising planner approach the tractor's shortest path,
        which is what a chain-unaware planner is asked for.

    Returns
    -------
    TractorOnly
        The tractor's plan and the chain's report along it.
    """
    radius = request.planning_radius(steering_limit(vehicle))  # the one derivation, as plan() makes it
    sampling = request.sampling
    iterations = sampling.max_iterations if max_iterations is None else int(max_iterations)
    query = TractorQuery(start=request.start, goal=request.goal, turning_radius=radius,
                         footprint=vehicle.tractor.body, allow_reverse=request.allow_reverse,
                         planner=PlannerName(planner_name(sampling.planner)), time_limit=request.time_limit,
                         seed=request.seed,
                         clearance=sampling.tractor_clearance, max_iterations=iterations,
                         improve_time=sampling.improve_time)
    tractor = plan_tractor(grid, query)
    report = None
    if tractor.path is not None:
        verify_options = request.verify
        options = VerifyOptions(step=verify_options.step, obstacle_clearance=verify_options.obstacle_clearance,
                                unit_clearance=verify_options.unit_clearance,
                                initial_joint_angles=verify_options.initial_joint_angles)
        report = verify(vehicle, grid, tractor.path, options)
    return TractorOnly(tractor, report, radius, iterations)
