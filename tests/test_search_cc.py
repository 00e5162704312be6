"""Stage 2 with a steering rate: the chain search's paths have continuous curvature within sigma (issue 21).

Every outcome here is decided by expansion counts (``max_expansions``), never
by the clock. The queries are bundled maps' (``maps/*.queries.yaml``) with the
presets that belong on them; the search is called as the pipeline calls it
(:meth:`planner.pipeline.PlanRequest.sharpness` gives sigma).
"""

import math
from pathlib import Path

import pytest

from planner import PlanRequest, SamplingOptions, SmoothingOptions, load_map, load_vehicle, plan, verify
from planner.chain.steering import steering_limit
from planner.check.verification import VerifyOptions
from planner.model.path import Pose, Segment, TractorPath
from planner.search.continuous import curvature_defects, is_continuous, path_of_pieces
from planner.search.expand import Pass
from planner.search.options import GoalSpec, SearchOptions, SearchStatus
from planner.search.passes import ChainSearch, search_chain

ROOT = Path(__file__).resolve().parents[1]
SLACK = 1e-9


def _search(map_name, vehicle_name, start, goal, *, reverse=False, sharpness="preset", at_cusps=False,
            cap=3000, unit=0):
    grid = load_map(ROOT / "maps" / f"{map_name}.yaml")
    vehicle = load_vehicle(vehicle_name)
    request = PlanRequest(start=start, goal=goal)
    sigma = request.sharpness(vehicle) if sharpness == "preset" else sharpness
    radius = request.radius_margin / steering_limit(vehicle).gamma_max
    extra = {} if sigma is None else {"sharpness": sigma, "continuous_at_cusps": at_cusps}
    result = search_chain(grid, vehicle, start, None, GoalSpec(unit, goal, 0.15, math.radians(3.0)),
                          gamma=1.0 / radius, allow_reverse=reverse, step=VerifyOptions().resolved_step(grid),
                          shot_radius=radius, obstacle_clearance=0.10, options=SearchOptions(max_expansions=cap),
                          **extra)
    return grid, vehicle, sigma, result


def _assert_continuous(path: TractorPath, sigma: float, at_cusps: bool) -> None:
    """Independently of the search's own guard: every join and every segment, straight from the segments."""
    live = [s for s in path.segments if s.length > 0]
    for s in live:
        assert abs(s.sharpness) <= sigma + SLACK, s
    for a, b in zip(live, live[1:]):
        if at_cusps or a.direction == b.direction:
            assert abs(b.curvature - a.end_curvature) <= SLACK, (a, b)


# a turn on the spot in the parking map's aisle, which takes a cusp; the agv-cart preset has no
# lock-to-lock time, so its sigma is given here
CUSP_QUERY = ("parking", "agv-cart", Pose(5.0, 9.0, 0.0), Pose(4.0, 9.0, math.pi))
# the parking map's second bundled query, reversing allowed
GOLDEN_QUERY = ("parking", "agv-cart", Pose(5.0, 9.0, 0.0), Pose(6.0, 5.8, math.pi))


@pytest.mark.parametrize("map_name, vehicle_name, start, goal, sharpness", [
    ("warehouse", "tugger-train", Pose(18.0, 5.3, 0.0), Pose(8.0, 28.25, math.pi), "preset"),
    ("yard", "semitrailer", Pose(30.0, 12.0, 0.0), Pose(29.0, 33.0, math.pi / 2), "preset"),
    ("parking", "agv-cart", Pose(3.5, 8.5, 0.0), Pose(19.0, 6.5, 0.0), 0.3),
])
def test_search_paths_are_continuous_within_the_steering_rate(map_name, vehicle_name, start, goal, sharpness):
    grid, vehicle, sigma, r = _search(map_name, vehicle_name, start, goal, sharpness=sharpness)
    assert sigma is not None and r.status is SearchStatus.FOUND, r.reason
    path = r.path
    assert path.has_clothoids  # the curvature moves along clothoids, not in steps
    _assert_continuous(path, sigma, at_cusps=False)
    assert path.max_abs_curvature <= vehicle.tractor.max_curvature
    assert curvature_defects(path, sigma).where is None
    assert "continuous curvature" in r.reason
    report = verify(vehicle, grid, path, VerifyOptions(obstacle_clearance=0.10))
    assert report.passed, report.summary()


@pytest.mark.parametrize("at_cusps", [False, True])
def test_paths_with_cusps_are_continuous_between_them_and_through_them_when_asked(at_cusps):
    grid, vehicle, sigma, r = _search(*CUSP_QUERY, reverse=True, sharpness=0.3, at_cusps=at_cusps)
    assert r.status is SearchStatus.FOUND, r.reason
    assert r.path.cusps >= 1
    _assert_continuous(r.path, sigma, at_cusps=at_cusps)
    report = verify(vehicle, grid, r.path, VerifyOptions(obstacle_clearance=0.10))
    assert report.passed, report.summary()
    if at_cusps:  # it starts straight too: the vehicle may not steer standing
        assert r.path.segments[0].curvature == 0.0


# GOLDEN_QUERY without a steering rate, as the search at main e49e4d7 (before issue 21's stage 2) found it
_TODAY = [("-0x1.34c001442f88cp-2", 1, "0x1.999999999999ap+0"), ("-0x1.34c001442f88cp-1", 1, "0x1.6666666666666p+2"),
          ("0x1.34c001442f88cp-1", 1, "0x1.b128fea2e337dp-3"), ("-0x1.34c001442f88cp-1", -1, "0x1.4365a87f965a5p+0"),
          ("0x1.34c001442f88cp-1", -1, "0x1.234d851f50cffp-2")]


def test_without_a_steering_rate_the_search_finds_todays_path_to_the_bit():
    _, _, sigma, r = _search(*GOLDEN_QUERY, reverse=True)
    assert sigma is None and r.status is SearchStatus.FOUND
    assert (r.expansions, r.rollouts) == (225, 2170)
    assert [(s.curvature.hex(), s.direction, s.length.hex()) for s in r.path.segments] == _TODAY
    assert not r.path.has_clothoids


def test_a_path_that_is_not_continuous_is_turned_away():
    grid = load_map(ROOT / "maps" / "parking.yaml")
    vehicle = load_vehicle("agv-cart")
    search = ChainSearch(grid, vehicle, Pose(3.5, 8.5, 0.0), None, GoalSpec(0, Pose(19.0, 6.5, 0.0), 0.15, 0.05),
                         gamma=0.8, allow_reverse=False, step=0.05, sharpness=0.3)
    one = Pass(search._query, SearchOptions())
    stepped = TractorPath(Pose(3.5, 8.5, 0.0), (Segment(0.0, 1, 1.0), Segment(0.4, 1, 1.0)))
    too_sharp = TractorPath(Pose(3.5, 8.5, 0.0), (Segment(0.0, 1, 1.0, curvature_end=0.4),))
    smooth = TractorPath(Pose(3.5, 8.5, 0.0), (Segment(0.0, 1, 2.0, curvature_end=0.4), Segment(0.4, 1, 1.0)))
    assert one.found("", stepped) is None and one.found("", too_sharp) is None
    assert one.rejected == 2
    assert one.found("", smooth).status is SearchStatus.FOUND


def test_continuity_check_reads_joins_sharpness_and_cusps():
    start = Pose(0.0, 0.0, 0.0)
    cusp_jump = TractorPath(start, (Segment(0.3, 1, 1.0), Segment(-0.3, -1, 1.0)))
    assert is_continuous(cusp_jump, 0.1) and not is_continuous(cusp_jump, 0.1, at_cusps=True)
    d = curvature_defects(TractorPath(start, (Segment(0.0, 1, 1.0, curvature_end=0.2), Segment(0.25, 1, 1.0))), 0.2)
    assert d.where == 1 and math.isclose(d.largest_jump, 0.05) and math.isclose(d.largest_sharpness, 0.2)
    # a zero-length piece between two pieces is no join of its own
    assert is_continuous(path_of_pieces(start, [(0.0, 1, 1.0, 0.2), (0.9, 1, 0.0), (0.2, 1, 1.0)]), 0.2)


def test_a_ramped_dubins_curve_is_continuous_and_ends_where_the_dubins_curve_does():
    """The clothoid centred on each curvature step keeps the heading exactly and the end within a few cm."""
    from planner.model.omplcurves import CurveMetric
    from planner.search.continuous import ramped

    sigma, radius = 0.178, 3.95
    start, goal = Pose(0.0, 0.0, 0.0), Pose(14.0, 9.0, math.pi / 2)
    half = 0.5 / (radius * sigma)
    dubins = CurveMetric(radius, False).segments(Pose(half, 0.0, 0.0), goal)
    segs = ramped((Segment(0.0, 1, half),) + tuple(dubins), sigma)
    assert segs is not None
    path = TractorPath(start, segs)
    assert is_continuous(path, sigma) and path.has_clothoids
    end = path.end_pose()
    assert math.hypot(end.x - goal.x, end.y - goal.y) <= 0.05
    assert abs(math.remainder(end.yaw - goal.yaw, 2 * math.pi)) <= 1e-9
    # a piece too short to hold its clothoids is no ramped curve
    assert ramped((Segment(0.0, 1, 0.1), Segment(0.5, 1, 0.2), Segment(-0.5, 1, 3.0)), 0.1) is None


@pytest.mark.slow
def test_semitrailer_docks_into_a_yard_bay_with_continuous_curvature():
    """Issue 9's bay 5 from (20, 25, 0), the goal on the trailer: the steered reverse primitives and the dock
    shot rate-limit the trailer-steering law's command, so the docking path is continuous as well."""
    grid, vehicle, sigma, r = _search("yard", "semitrailer", Pose(20.0, 25.0, 0.0), Pose(41.0, 45.4, -math.pi / 2),
                                      reverse=True, cap=1000, unit=1)
    assert r.status is SearchStatus.FOUND, r.reason
    assert any(s.direction < 0 for s in r.path.segments)
    _assert_continuous(r.path, sigma, at_cusps=False)
    report = verify(vehicle, grid, r.path, VerifyOptions(obstacle_clearance=0.10))
    assert report.passed, report.summary()


def test_plan_runs_the_curvature_state_search_only_when_asked():
    """``SearchOptions.curvature_state`` opts plan()'s stage 2 into the continuous-curvature search; by default
    stage 2 plans arcs (the smoothing pass fits those), so the same query's stage-2 path has clothoids only then."""
    grid = load_map(ROOT / "maps" / "warehouse.yaml")
    vehicle = load_vehicle("tugger-train")
    paths = {}
    for state in (False, True):
        request = PlanRequest(start=Pose(18.0, 5.3, 0.0), goal=Pose(8.0, 28.25, math.pi), time_limit=300.0, seed=1,
                              sampling=SamplingOptions(max_iterations=1000, max_attempts=1),
                              smoothing=SmoothingOptions(enabled=False),
                              search=SearchOptions(max_expansions=3000, curvature_state=state))
        result = plan(grid, vehicle, request)
        assert result.ok, result.reason
        paths[state] = result.path
    sigma = PlanRequest(start=Pose(0, 0, 0), goal=Pose(1, 0, 0)).sharpness(vehicle)
    _assert_continuous(paths[True], sigma, at_cusps=False)
    assert any(s.curvature_end is not None for s in paths[True].segments)
    assert not any(s.curvature_end is not None for s in paths[False].segments)


def test_a_short_arc_between_straights_is_two_clothoids_of_its_deflection():
    """A Dubins curve's small correction (an arc shorter than its two clothoids) meets at a lower peak."""
    from planner.search.continuous import ramped

    sigma, k = 0.178, 0.253
    segs = ramped((Segment(0.0, 1, 1.0), Segment(k, 1, 0.09), Segment(0.0, 1, 1.2), Segment(-k, 1, 0.46),
                   Segment(0.0, 1, 1.0)), sigma)
    assert segs is not None
    path = TractorPath(Pose(0.0, 0.0, 0.0), segs)
    assert is_continuous(path, sigma) and path.max_abs_curvature < k
    # the heading turns as the arcs did, to rounding; the end moves by millimetres
    stepped = TractorPath(Pose(0.0, 0.0, 0.0), (Segment(0.0, 1, 1.0), Segment(k, 1, 0.09), Segment(0.0, 1, 1.2),
                                                 Segment(-k, 1, 0.46), Segment(0.0, 1, 1.0)))
    a, b = path.end_pose(), stepped.end_pose()
    assert abs(math.remainder(a.yaw - b.yaw, 2 * math.pi)) <= 1e-12
    assert math.hypot(a.x - b.x, a.y - b.y) <= 0.01
    assert math.isclose(path.length, stepped.length)
    # straights too short for what the two clothoids reach into them: no ramped curve
    assert ramped((Segment(0.0, 1, 0.1), Segment(k, 1, 0.09), Segment(0.0, 1, 0.1)), sigma) is None


@pytest.mark.parametrize("bay_x, start", [(29.0, Pose(39.0, 34.0, 0.0)), (53.0, Pose(43.0, 34.0, math.pi))])
def test_the_rate_limited_dock_steers_freely_at_its_cusp(bay_x, start):
    """The docking benchmark's bays 3 and 7 (docking-yard-semitrailer): where the dock shot and the steered
    reverse primitives follow a forward arrival (a cusp, where the vehicle stands) they start at the law's own
    command, not ramping from the forward curvature; the search docks in about the arcs' count (90 and 98
    expansions; 1,194 and 1,026 when they ramped from the forward curvature)."""
    grid, vehicle, sigma, r = _search("yard", "semitrailer", start, Pose(bay_x, 45.4, -math.pi / 2), reverse=True,
                                      cap=400, unit=1)
    assert r.status is SearchStatus.FOUND, r.reason
    assert r.expansions <= 200, r.expansions
    assert "dock shot" in r.reason and r.path.cusps >= 1
    _assert_continuous(r.path, sigma, at_cusps=False)
    report = verify(vehicle, grid, r.path, VerifyOptions(obstacle_clearance=0.10))
    assert report.passed, report.summary()


def test_steered_reverse_primitives_start_free_only_where_the_vehicle_stands():
    """At the root or a cusp the trailer-steering law's own command; after a reverse arrival, and through cusps
    with ``continuous_at_cusps``, the curvature the node arrived at (the root's NaN: straight)."""
    import numpy as np

    from planner.search.continuous import dock_start, steered_start
    from planner.search.dock import TrailerSteering

    vehicle = load_vehicle("semitrailer")
    gamma = 0.12
    states = np.array([[0.0, 0.0, 0.0, 0.2], [0.0, 0.0, 0.0, 0.2], [0.0, 0.0, 0.0, -0.1]])
    kappa_t = np.array([0.05, 0.05, -0.03])
    arrival = np.array([0.1, 0.1, math.nan])
    stands = np.array([True, False, True])
    law = TrailerSteering.of(vehicle, gamma)
    commanded = law.curvature(states[:, 3], law.reference(kappa_t))
    got = steered_start(vehicle, gamma, states, kappa_t, arrival, stands, at_cusps=False)
    assert got.tolist() == [commanded[0], 0.1, commanded[2]]
    assert commanded[0] != 0.1 and np.all(np.abs(got) <= gamma)
    assert steered_start(vehicle, gamma, states, kappa_t, arrival, stands, at_cusps=True).tolist() == [0.1, 0.1, 0.0]
    # the dock: the first curvature of the same shot without a rate limit, else the arrival's
    assert dock_start((Segment(-0.07, -1, 1.0),), 0.1) == -0.07 and dock_start(None, 0.1) == 0.1


def _bay5_request(retry: int) -> PlanRequest:
    return PlanRequest.from_flat(start=Pose(20.0, 25.0, 0.0), goal=Pose(41.0, 45.4, -math.pi / 2), goal_unit="last",
                                 allow_reverse=True, time_limit=300.0, seed=0, max_iterations=500, max_attempts=1,
                                 search=SearchOptions(continuous_retry=retry))


class _Polls:
    """A cancel checker that says true from its ``n``-th call on (never, by default) and notes who asked."""

    def __init__(self, n: int = 0):
        self.n, self.callers = n, []

    def __call__(self) -> bool:
        import sys

        frame = sys._getframe(1)
        while frame is not None and frame.f_code.co_name in ("cancelled", "remaining", "expired", "checkpoint"):
            frame = frame.f_back
        self.callers.append(frame.f_code.co_name if frame is not None else "?")
        return 0 < self.n <= len(self.callers)


@pytest.mark.stepped_path("with the retry off the arc path is returned stepped: what the test compares")
def test_an_arc_path_the_fit_cannot_make_continuous_is_searched_again_with_the_curvature_state(monkeypatch):
    """The docking benchmark's bay 5 (issue 9's start): where stage 2's arc path keeps a curvature jump after the
    smoothing pass, plan() runs the curvature-state search (``continuous_retry`` expansions at most) and returns
    its verified, continuous path; with the retry off, the arc path as smoothed. A cancel seen during the retry
    ends the plan ``cancelled``, with no path, at that very poll. The smoothing pass's fits now make this bay's
    arc path continuous themselves, so here they are switched off: the path is the one they could not fit
    before this round."""
    import planner.smoothing.shortcut as shortcut

    monkeypatch.setattr(shortcut, "continuous_path", lambda *args, **kwargs: None)
    monkeypatch.setattr(shortcut, "dock_candidate", lambda *args, **kwargs: None)
    grid = load_map(ROOT / "maps" / "yard.yaml")
    vehicle = load_vehicle("semitrailer")
    results = {}
    polls = _Polls()
    for retry in (600, 0):
        request = _bay5_request(retry)
        results[retry] = result = plan(grid, vehicle, request, cancel=polls if retry else None)
        assert result.ok and result.statistics.stage == "chain", result.reason
    sigma = request.sharpness(vehicle)
    retried, arcs = results[600], results[0]
    assert arcs.steering_rate()["continuous_curvature"] is False
    assert retried.steering_rate()["continuous_curvature"] is True
    assert "the smoothed arc path had a curvature jump" in retried.reason
    _assert_continuous(retried.path, sigma, at_cusps=False)
    assert retried.report.passed and any(s.direction < 0 for s in retried.path.segments)
    # the counts add up: the arc search's, then the retry's within its cap
    assert arcs.statistics.expansions < retried.statistics.expansions <= arcs.statistics.expansions + 600
    # the last poll of a search batch loop is the retry's (it runs after the arc search)
    k = max(i for i, who in enumerate(polls.callers, start=1) if who == "run")
    checker = _Polls(k)
    stopped = plan(grid, vehicle, _bay5_request(600), cancel=checker)
    assert stopped.status.value == "cancelled" and stopped.path is None, stopped.reason
    assert stopped.reason.startswith("cancelled after ") and len(checker.callers) == k
