"""Stage 1 as a sequence of attempts: plan the tractor, verify the whole chain, repair.

:class:`Stage1` yields one :class:`Attempt` after another; the caller (the
schedule of :func:`planner.pipeline.plan`) looks at each and decides whether
to run the stage-2 probe or to hand over, and simply stops iterating when it
does. What stage 1 ended with (a verified path, a definite "invalid", or a
note for the stage-2 hand-over) is on the object once the iteration ends.

Why attempts and not one loop with the probe inside: the probe and the
hand-over belong to the plan's policy across both stages, the attempts to
stage 1 alone; so the policy reads in one place and stage 1 knows nothing of
stage 2.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from planner.chain.aligning import aligned_run_in
from planner.check.verification import VerificationReport, VerifyOptions, verify
from planner.core.budget import Budget
from planner.model.grid import OccupancyGrid
from planner.model.path import Pose, Segment, TractorPath, wrap_angle
from planner.model.vehicle import Vehicle
from planner.sampling.continuous import Continuous
from planner.sampling.problem import end_lead, exact_tractor_check, pre_goal, run_in_length
from planner.sampling.repair import RepairPolicy, RepairState, repair

if TYPE_CHECKING:  # both load native libraries (fcl, OMPL): imported where stage 1 runs
    from planner.check.collision import ObstacleWorld
    from planner.sampling.tractor import PlannerName

__all__ = ["Attempt", "GoalCheck", "Stage1", "Stage1Settings", "outside"]


@dataclass(frozen=True)
class Attempt:
    """One planning attempt of the repair loop.

    ``tractor_status`` is the OMPL-level outcome; ``report`` is ``None`` when no
    tractor path came out; ``forbidden`` are the discs (x, y, radius) the
    tractor had to avoid; ``repair`` says what the next attempt changed.
    """

    index: int
    tractor_status: str
    path: TractorPath | None
    report: VerificationReport | None
    turning_radius: float
    tractor_clearance: float
    forbidden: tuple[tuple[float, float, float], ...]
    seed: int
    planning_time: float
    repair: str = ""


@dataclass(frozen=True)
class GoalCheck:
    """How close (m, rad) unit ``unit`` must end to ``goal``; ``align``: the joints' bound (rad), or None."""

    unit: int
    goal: Pose
    position: float
    heading: float
    align: float | None

    def miss(self, report: VerificationReport) -> str:
        """Why the goal unit did not end within the tolerances (empty when it did)."""
        pose = report.trajectory.poses[-1, self.unit]
        goal = self.goal
        off = math.hypot(pose[0] - goal.x, pose[1] - goal.y)
        turn = abs(float(wrap_angle(pose[2] - goal.yaw)))
        name = report.unit_names[self.unit]
        if off > self.position or turn > self.heading:
            return (f"{name} ends {off:.2f} m and {math.degrees(turn):.1f} deg from its goal "
                    f"(tolerance {self.position:.2f} m, {math.degrees(self.heading):.1f} deg)")
        if self.align is not None and report.trajectory.n_trailers:
            worst = float(np.max(np.abs(report.trajectory.joint_angles[-1])))
            if worst > self.align:
                return f"not aligned at the goal ({math.degrees(worst):.1f} deg)"
        return ""


@dataclass(frozen=True)
class Stage1Settings:
    """What stage 1 plans and how (m, rad, s), as :func:`planner.pipeline.plan` derives it from the request.

    ``tractor_goal`` is the tractor's goal (for a trailer goal: the tractor
    pose of the straight chain); ``align`` plans to a pre-goal with a
    straight run-in (``align_tolerance`` decides its length); ``check_align``
    checks the joints at the goal after verification (the request's own
    ``align``); ``stage_end`` is the elapsed time by which stage 1 ends
    (:meth:`Budget.stage_share`); ``stage2``: a chain search can follow.
    """

    start: Pose
    tractor_goal: Pose
    tolerance: GoalCheck
    planner: PlannerName
    seed: int
    radius: float
    clearance: float
    allow_reverse: bool
    align: bool
    check_align: bool
    align_tolerance: float
    max_iterations: int | None
    improve_time: float | None
    repair: RepairPolicy
    n_attempts: int
    stage_end: float
    stage2: bool
    sharpness: float | None = None
    continuous_at_cusps: bool = False


# the tractor query itself is invalid (TractorStatus values): no repair changes that
_INVALID = ("invalid_start", "invalid_goal", "start_outside_map", "goal_outside_map")


def outside(grid: OccupancyGrid, pose: Pose) -> bool:
    """Whether ``pose``'s position lies outside ``grid``."""
    return not bool(grid.contains(np.array([[pose.x, pose.y]]))[0])


class Stage1:
    """The attempts of stage 1, one at a time (iterate :meth:`attempts`).

    After the iteration (run out, or stopped by the caller) these say how it ended:

    * ``verified``: the attempt whose path passed (its ``path`` and ``report``), or None;
    * ``invalid``: ``(TractorStatus value, reason, report)`` when the query itself is
      invalid and no stage can change that (the caller maps it to its status);
    * ``note``: why stage 1 stopped short, for the hand-over to stage 2;
    * ``handed_over``: an attempt found no tractor path where no repair
      changes the problem (the first, or one after a repair), so stage 2 takes over;
    * ``found_any``, ``best_failed``, ``counted`` (per no-path attempt: did
      ``max_iterations`` rather than its time share stop it?), ``first_solution``
      (elapsed s at stage 1's first tractor path, or None), ``first_verified``
      (elapsed s when a path had first passed verification, or None);
    * ``stopped_by``: ``"clock"`` when its share of the budget ended stage 1
      (no room for another attempt, or the last OMPL run found no path in its
      time), ``"count"`` when it made all its attempts, None when it stopped
      on an answer or was stopped by the caller.

    Each yielded attempt comes with ``probe_point``: whether the schedule may
    run the stage-2 probe after it (after the first attempt found no tractor
    path; after a failed verification whose repair kept the direction of
    travel, before the last attempt) and ``failure``, the text for its reason.

    Each OMPL run stops at its first solution, which is verified at once; only
    a path that passed is improved, and only while the budget has time to
    spare for it (:meth:`Budget.improve_window`; with ``max_iterations``, the
    iterations left). An improvement that fails verification is dropped for
    the verified first path, so improving never costs the answer.
    """

    def __init__(self, grid: OccupancyGrid, vehicle: Vehicle, world: ObstacleWorld, options: VerifyOptions,
                 settings: Stage1Settings, budget: Budget, tell: Callable[[str, int, str], None]):
        self.grid, self.vehicle, self.world, self.options = grid, vehicle, world, options
        self.settings, self.budget, self.tell = settings, budget, tell
        self.attempts_made: list[Attempt] = []
        self.verified: Attempt | None = None
        self.invalid: tuple[str, str, VerificationReport | None] | None = None
        self.note = ""
        self.handed_over = False
        self.found_any = False
        self.best_failed: VerificationReport | None = None
        self.counted: list[bool] = []
        self.first_solution: float | None = None
        self.first_verified: float | None = None
        self.stopped_by: str | None = None
        self.radius = settings.radius  # what the repairs make of the turning radius
        # alone, stage 1 plans out of (into) an end inside the tractor's margin: the leads before and after OMPL's path
        self.leads: tuple[tuple[Segment, ...], tuple[Segment, ...]] = ((), ())
        self.relieved = ""  # what the leads did, for the plan's reason
        s = settings
        self.continuous = None if s.sharpness is None else Continuous(s.sharpness, 1.0 / s.radius,
                                                                      s.continuous_at_cusps)
        self.run_in = run_in_length(vehicle, s.align_tolerance) if s.align else 0.0
        self.target = pre_goal(s.tractor_goal, self.run_in) if self.run_in > 0 else s.tractor_goal
        self.skip = outside(grid, s.tractor_goal) or (self.run_in > 0 and outside(grid, self.target))
        if self.skip:
            self.note = (f"no room for the {self.run_in:.2f} m straight run-in that aligns the chain before the goal"
                         if self.run_in > 0 else "the straight chain's tractor pose is outside the map")

    def _record(self, attempt: Attempt) -> Attempt:
        self.attempts_made.append(attempt)
        return attempt

    def attempts(self) -> Iterator[tuple[Attempt, bool, str]]:
        """Yield ``(attempt, probe_point, failure)`` for each attempt made; see the class docstring."""
        from planner.sampling.tractor import TractorQuery, TractorStatus, plan_tractor

        s, budget = self.settings, self.budget
        clearance, reverse = s.clearance, s.allow_reverse
        forbidden: list[tuple[float, float, float]] = []
        for k in range(0 if self.skip else s.n_attempts):
            times = budget.attempt_times(s.stage_end, first=k == 0, last=k == s.n_attempts - 1,
                                         improve_time=s.improve_time)
            if times is None:
                self.stopped_by = "clock"
                return
            share, improve = times
            start, target = (s.start, self.target) if s.stage2 else self._lead(clearance)
            query = TractorQuery(
                start=start, goal=target, turning_radius=self.radius, allow_reverse=reverse,
                planner=s.planner, time_limit=share, seed=s.seed + k, footprint=self.vehicle.tractor.body,
                clearance=clearance, max_iterations=s.max_iterations, forbidden=tuple(forbidden),
                improve_time=improve,
            )
            self.tell("plan tractor", k + 1, "")
            judged: list[tuple[TractorPath, VerificationReport]] = []  # the first solution, as verified

            def improve_after(first: TractorPath, k: int = k, improve: float = improve,
                              judged: list = judged) -> float | None:
                path, report = self._verify(first, k)
                judged.append((path, report))
                if not self._acceptable(report):
                    return None  # repaired (or judged) as it is: no time goes into improving a failed path
                if self.first_verified is None:
                    self.first_verified = budget.elapsed()
                if s.max_iterations is not None:
                    return 0.0  # the iterations left improve it: a count keeps the run bit-exact
                return budget.improve_window(s.stage_end, improve)

            tractor = plan_tractor(self.grid, query, exact_valid=exact_tractor_check(self.world, self.vehicle,
                                                                                      clearance),
                                   should_stop=budget.cancelled, improve_after=improve_after)
            status = tractor.status
            if status.value in _INVALID:
                why = tractor.reason
                if status is TractorStatus.INVALID_GOAL and self.run_in > 0:
                    why = f"the pre-goal of the {self.run_in:.2f} m aligning run-in is blocked: {why}"
                if status is TractorStatus.INVALID_START:
                    # the start check passed, so the tractor is clear of obstacles, only inside its planning
                    # margin: the chain search (which has no such margin) plans out of it (issue 24 item 6)
                    why = (f"the tractor starts clear of obstacles but inside its {clearance:.2f} m planning margin "
                           f"({why.split(': ', 1)[-1]})" + (": the chain search plans out of it" if s.stage2 else
                                                             "; lower tractor_clearance or let the chain search run"))
                if status is TractorStatus.INVALID_START and s.stage2:
                    self.note = why
                elif status is TractorStatus.INVALID_GOAL and (s.tolerance.unit > 0 or self.run_in > 0) and s.stage2:
                    self.note = why  # a bent chain or another arrival may still fit: the chain search decides
                else:
                    self.invalid = (status.value, why, None)
                return
            attempt = _attempt(k, status.value, self.radius, clearance, forbidden, s.seed + k,
                                      tractor.planning_time)
            if tractor.path is None:
                self.counted.append(s.max_iterations is not None and tractor.planning_time < share)
                if s.stage2 and k > 0:
                    # the repairs closed the way (or a fresh seed found nothing either): shrinking the
                    # discs again rarely paid for its OMPL run; the chain search does
                    self._record(attempt(None, None, "no tractor path: hand over to the chain search"))
                    self.handed_over = True
                    return
                # the repairs may have closed the way: give some of it back
                state, note = repair(None, RepairState(self.radius, clearance, tuple(forbidden), reverse), s.repair)
                done = self._record(attempt(None, None, note))
                forbidden = list(state.forbidden)
                yield done, k == 0, f"attempt 1 found no tractor path: {tractor.reason}"
                if s.stage2 and not query.forbidden:
                    # no discs to give back: the next attempt would pose OMPL the same problem with a new
                    # seed, which rarely pays for its share; the chain search takes over at once
                    self.handed_over = True
                    return
                continue
            self.found_any = True
            if self.first_solution is None:
                attempt_began = budget.elapsed() - tractor.planning_time
                self.first_solution = attempt_began + (tractor.time_to_first_solution or tractor.planning_time)
            path, report = judged[0]
            if tractor.improved and tractor.path is not None:
                better, checked = self._verify(tractor.path, k)
                if self._acceptable(checked):  # else dropped: the verified first path stands
                    path, report = better, checked
            if report.passed and s.check_align and self._lengthen_run_in(report, path, attempt):
                if outside(self.grid, self.target):
                    self.note = (f"no room for the {self.run_in:.2f} m straight run-in that aligns the chain "
                                 "before the goal")
                    if not s.stage2:
                        self.invalid = ("invalid_goal", self.note, report)
                    return
                continue
            if report.passed and s.tolerance.unit > 0:
                miss = s.tolerance.miss(report)
                if miss:
                    self._record(attempt(path, replace(report, passed=False), miss))
                    self.note = miss
                    return
            if report.passed:
                self.verified = self._record(attempt(path, report, ""))
                return
            self.best_failed = report
            state, note = repair(report, RepairState(self.radius, clearance, tuple(forbidden), reverse), s.repair)
            self.radius, clearance, reverse = state.turning_radius, state.tractor_clearance, state.allow_reverse
            forbidden = list(state.forbidden)
            self.tell("repair", k + 1, note)
            done = self._record(attempt(path, report, note))
            # a chain that jack-knifed in reverse gets its forward-only attempt first: cheap, and it
            # mostly passes; after the last attempt the full search follows anyway
            yield (done, reverse == query.allow_reverse and k < s.n_attempts - 1,
                   f"attempt {k + 1} failed verification: {first_violation_text(report)}")
        if not self.skip:
            # every attempt made: the count stopped stage 1, unless its last OMPL run found no path in its time
            last = self.attempts_made[-1] if self.attempts_made else None
            self.stopped_by = "clock" if last is not None and last.path is None and not self.counted[-1] else "count"

    def _lead(self, clearance: float) -> tuple[Pose, Pose]:
        """Where OMPL plans from and to: the ends, or past the leads out of (into) an end inside the tractor's margin.

        An end the planner's rule at ``clearance`` refuses, though the start
        check found the tractor clear there, gets a lead
        (:func:`planner.sampling.problem.end_lead`) that keeps the
        tractor's own clearance near the end; the leads are driven before
        (after) OMPL's path (:meth:`_verify`), and ``relieved`` says so.
        """
        from planner.sampling.tractor import tractor_validity_checker

        s, body, step = self.settings, self.vehicle.tractor.body, self.grid.resolution
        exact = exact_tractor_check(self.world, self.vehicle, clearance)
        at_margin = tractor_validity_checker(self.grid, body, clearance, exact_valid=exact)
        # OMPL's motions keep a sampling margin beyond the clearance (part of a step): the lead goes a cell further
        beyond = tractor_validity_checker(self.grid, body, clearance + step,
                                          exact_valid=exact_tractor_check(self.world, self.vehicle, clearance + step))
        ends, notes = [s.start, self.target], []
        leads: list[tuple[Segment, ...]] = [(), ()]
        for i, (end, what) in enumerate(((s.start, "starts"), (self.target, "ends"))):
            if (i == 1 and self.run_in > 0) or at_margin(end.x, end.y, wrap_angle(end.yaw)):
                continue  # within the margin; a pre-goal is the aligning run-in's, not the tractor's goal
            lead = end_lead(self.world, self.vehicle, end, beyond, keep=self.options.least_clearance(0),
                            curvature=1.0 / self.radius, step=step, into=i == 1)
            if lead is None:
                continue  # no way out: plan_tractor says why the end is invalid
            segment, ends[i] = lead
            leads[i] = (segment,)
            notes.append(f"the tractor {what} clear of obstacles but inside its {clearance:.2f} m planning margin: "
                         f"stage 1 plans {'out of' if i == 0 else 'into'} it along a {segment.length:.2f} m lead "
                         f"that keeps the clearance verification requires ({self.options.least_clearance(0):.2f} m)")
        self.leads = (leads[0], leads[1])
        self.relieved = "; ".join(notes)
        return ends[0], ends[1]

    def _verify(self, tractor_path: TractorPath, k: int) -> tuple[TractorPath, VerificationReport]:
        """The whole chain's verification of a tractor path (with the leads and the aligning run-in, if any).

        With a steering rate the path verified (and returned) is the
        continuous-curvature conversion of the candidate; a candidate that
        does not convert is judged failed on the verification of its arcs
        (its violations, if any, guide the repair; without any, the repair
        widens the turns, which gives the clothoids room).
        """
        lead_out, lead_in = self.leads
        if lead_out or lead_in:  # OMPL planned between the leads' ends
            tractor_path = TractorPath(self.settings.start, lead_out + tractor_path.segments + lead_in)
        path = tractor_path.then(Segment(0.0, 1, self.run_in)) if self.run_in > 0 else tractor_path
        s = self.settings
        if self.run_in > 0 and s.check_align:  # steered where that arrives the straighter (issue 24 item 7)
            path = aligned_run_in(self.vehicle, tractor_path, self.run_in, gamma=1.0 / self.radius,
                                  tolerance=s.align_tolerance, position=s.tolerance.position,
                                  heading=s.tolerance.heading, initial_joint_angles=self.options.initial_joint_angles)
        self.tell("verify chain", k + 1, "")
        if self.continuous is not None:
            # no arc of the converted path bends tighter than the attempt's own turning radius
            converted = replace(self.continuous, kappa_max=1.0 / self.radius).convert(path)
            if converted is None:
                report = verify(self.vehicle, self.grid, path, self.options, world=self.world)
                return path, replace(report, passed=False)
            path = converted
        return path, verify(self.vehicle, self.grid, path, self.options, world=self.world)

    def _acceptable(self, report: VerificationReport) -> bool:
        """Whether a verified path would end stage 1 as it is: passed, aligned if asked, within the goal tolerance."""
        s = self.settings
        if not report.passed:
            return False
        if s.check_align and np.any(np.abs(report.trajectory.joint_angles[-1]) > s.align_tolerance):
            return False
        return not (s.tolerance.unit > 0 and s.tolerance.miss(report))

    def _lengthen_run_in(self, report: VerificationReport, path: TractorPath,
                         attempt: Callable[..., Attempt]) -> bool:
        """When the chain arrived more bent than the run-in assumed: lengthen it, retarget, and say so."""
        s = self.settings
        final = np.abs(report.trajectory.joint_angles[-1])
        if not np.any(final > s.align_tolerance):
            return False
        # plan to the pre-goal that gives the run-in this arrival needs
        k_pre = int(np.searchsorted(report.trajectory.s, path.length - self.run_in))
        needed = run_in_length(self.vehicle, s.align_tolerance, report.trajectory.joint_angles[k_pre])
        self.run_in = max(needed, self.run_in * 1.2)
        self.target = pre_goal(s.tractor_goal, self.run_in)
        note = f"not aligned at the goal ({np.degrees(final.max()):.1f} deg): run-in -> {self.run_in:.2f} m"
        self._record(attempt(path, replace(report, passed=False), note))
        return True


def _attempt(index: int, status: str, radius: float, clearance: float,
                    forbidden: list[tuple[float, float, float]], seed: int,
                    planning_time: float) -> Callable[..., Attempt]:
    """The attempt as planned (radius, clearance, discs as handed to OMPL), awaiting its outcome."""
    discs = tuple(forbidden)

    def made(path: TractorPath | None, report: VerificationReport | None, note: str) -> Attempt:
        return Attempt(index, status, path, report, radius, clearance, discs, seed, planning_time, note)
    return made


def first_violation_text(report: VerificationReport) -> str:
    """The report's first violation in words ("no verified path" when there is none)."""
    v = report.first_violation()
    return v.describe(report.unit_names) if v is not None else "no verified path"
