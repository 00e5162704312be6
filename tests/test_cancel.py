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
    counting = CancelAfter(10**9)
    assert plan(yard, vehicle, _dock(), cancel=counting).status is PlanStatus.SUCCESS  # never true: no change
    # a checker that turns true half way through the polls of the whole plan
    checker = CancelAfter(counting.calls // 2)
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
