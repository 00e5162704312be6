"""plan(..., cancel=...): a planner server's cancel checker stops a plan at its next poll, as Nav2's cancel_checker.

Decided by counts: the checker says "cancel" on its N-th call, and what the plan did after that is counted
(OMPL attempts, stage-2 expansions), never timed.
"""

import math
from pathlib import Path

import pytest

from planner import SamplingOptions, SearchOptions
from planner.errors import ConfigError
from planner.io.mapio import load_map
from planner.model.path import Pose
from planner.model.vehicle import load_vehicle
from planner.pipeline import PlanRequest, PlanStatus, plan

ROOT = Path(__file__).resolve().parent.parent


class CancelAfter:
    """A cancel checker that says true from its ``n``-th call on, and counts its calls."""

    def __init__(self, n: int):
        self.n, self.calls = n, 0

    def __call__(self) -> bool:
        self.calls += 1
        return self.calls >= self.n


@pytest.fixture(scope="module")
def yard():
    return load_map(ROOT / "maps" / "yard.yaml")


def _dock(**kw) -> PlanRequest:
    # issue 9's yard manoeuvre: stage 1 has no room, stage 2 docks the trailer in about a hundred expansions
    return PlanRequest.from_flat(start=Pose(39.0, 34.0, 0.0), goal=Pose(29.0, 45.4, -math.pi / 2), goal_unit="last", allow_reverse=True, time_limit=300.0, **kw, sampling=SamplingOptions(max_iterations=2000, max_attempts=2), search=SearchOptions(max_expansions=600))


def test_a_plan_cancelled_before_it_starts_plans_nothing(yard):
    checker = CancelAfter(1)
    result = plan(yard, load_vehicle("semitrailer"), _dock(), cancel=checker)
    assert result.status is PlanStatus.CANCELLED and result.path is None
    assert result.reason.startswith("cancelled after ") and "during the steering-limit analysis" in result.reason
    assert result.attempts == () and not result.statistics.expansions
    assert checker.calls == 1  # remembered once true: never asked again


def test_cancel_during_the_chain_search_stops_it_at_the_next_batch(yard):
    from dataclasses import replace

    # steering taken as instant: the docking search of arcs, within _dock's count (the rate-limited one needs more)
    semitrailer = load_vehicle("semitrailer")
    vehicle = replace(semitrailer, tractor=replace(semitrailer.tractor, lock_to_lock_time=None))
    whole = plan(yard, vehicle, _dock())
    assert whole.status is PlanStatus.SUCCESS and whole.statistics.stage == "chain"
    log = PollLog()
    assert plan(yard, vehicle, _dock(), cancel=log).status is PlanStatus.SUCCESS  # never true: no change
    # a checker that turns true half way through the chain search's polls (between batches, in its steps and shots)
    search_polls = [k for k, who in enumerate(log.callers, start=1) if who in ("run", "steps", "accept")]
    checker = CancelAfter(search_polls[len(search_polls) // 2])
    result = plan(yard, vehicle, _dock(), cancel=checker)
    assert result.status is PlanStatus.CANCELLED and result.path is None
    assert (result.statistics.expansions or 0) < whole.statistics.expansions
    assert checker.calls == checker.n


def test_cancel_stops_an_ompl_solve_that_would_run_its_iterations(yard):
    """RRT* on a count of 200,000 iterations takes minutes; a cancel on its 50th poll ends the plan at once."""
    request = PlanRequest(start=Pose(30.0, 12.0, 0.0), goal=Pose(50.0, 12.0, math.pi), time_limit=3600.0, chain_search=False, sampling=SamplingOptions(planner="rrtstar", max_iterations=200_000))
    checker = CancelAfter(50)
    result = plan(yard, load_vehicle("semitrailer"), request, cancel=checker)
    assert result.status is PlanStatus.CANCELLED
    assert len(result.attempts) <= 1 and checker.calls == 50


def test_a_cancel_that_is_no_function_is_refused():
    with pytest.raises(ConfigError, match="cancel"):
        plan(load_map(ROOT / "maps" / "sbend.yaml"), load_vehicle("agv-cart"),
             PlanRequest(start=Pose(2.0, 2.0, 0.0), goal=Pose(3.0, 2.0, 0.0)), cancel=True)


class PollLog:
    """A cancel checker that never cancels and records which function asked it (by the caller's frame)."""

    def __init__(self):
        self.callers: list[str] = []

    def __call__(self) -> bool:
        import sys

        frame = sys._getframe(1)
        while frame is not None and frame.f_code.co_name in ("cancelled", "remaining", "expired", "checkpoint"):
            frame = frame.f_back
        self.callers.append(frame.f_code.co_name if frame is not None else "?")
        return False


def test_a_cancel_is_seen_inside_verification_the_fit_and_smoothing_not_only_between_stages(yard):
    """The docking plan (semitrailer with its 6 s steering) smooths and fits its path after the search: a cancel
    at any of its last polls, or at any poll inside a verification or the fit, ends it ``cancelled`` with no path.
    Before the checkpoints, a cancel seen by the smoothing pass still returned ``success`` about 0.4 s later."""
    log = PollLog()
    whole = plan(yard, load_vehicle("semitrailer"), _dock(), cancel=log)
    assert whole.status is PlanStatus.SUCCESS and whole.statistics.smoothing is not None
    n = len(log.callers)
    inside = [k for k, who in enumerate(log.callers, start=1) if who in ("verify", "_converged_replay",
                                                                        "_continuous_path", "_close", "_check")]
    assert {"verify", "_continuous_path"} <= set(log.callers)  # the checkpoints are polled where the work is
    picks = sorted(set(inside[::max(1, len(inside) // 6)] + [n - 2, n - 1, n]))
    for k in picks:
        checker = CancelAfter(k)
        result = plan(yard, load_vehicle("semitrailer"), _dock(), cancel=checker)
        assert result.status is PlanStatus.CANCELLED and result.path is None, (k, log.callers[k - 1], result.reason)
        assert result.reason.startswith("cancelled after ") and checker.calls == k  # stopped at that very poll


def test_checkpoints_do_nothing_outside_a_plan_and_raise_only_for_a_cancel():
    from planner.core.budget import Budget, PlanCancelled, checkpoint

    checkpoint()  # no plan: no budget watched
    with Budget(1e-9).watched():  # a spent time limit is the stages' to act on, never an exception here
        checkpoint()
    calls = []
    with Budget(10.0, cancel=lambda: calls.append(1) or len(calls) >= 2).watched():
        checkpoint()
        with pytest.raises(PlanCancelled):
            checkpoint()
    checkpoint()  # the block's end restores "no plan"
    assert len(calls) == 2
