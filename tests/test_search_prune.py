"""Stage 2's prune (issue 23 item 4): the tractor's pose lattice rules out only poses the goal cannot be reached from.

The property: on random small maps, every tractor pose along every path the
unpruned search finds (sampled as verification samples it) is one the lattice
keeps, and the pruned search solves every query the unpruned one solves. Counts
decide everything (``max_expansions``); no clock.
"""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from planner.chain.kinematics import simulate
from planner.check.verification import VerifyOptions, verify
from planner.model.grid import OccupancyGrid
from planner.model.path import Pose, Segment, TractorPath
from planner.model.vehicle import Body, Tractor, Trailer, Vehicle
from planner.search.heuristics import ReachabilitySearch, pose_lattice, tractor_reachability
from planner.search.options import GoalSpec, SearchOptions, SearchStatus
from planner.search.passes import ChainSearch, prune_lattice, search_chain

RES = 0.1
STEP = 0.05


def cart() -> Vehicle:
    """A tug 0.7 m wide and 1.1 m long (steering lock 1/m) towing a 0.7 m wide cart on a 1 m drawbar."""
    return Vehicle("agv-cart", Tractor(Body(0.8, 0.3, 0.7), 0.3, 1.0),
                   (Trailer(1.0, math.radians(80), Body(0.3, 0.6, 0.7), 0.0),))


def dead_end(width: float = 1.2) -> OccupancyGrid:
    """A 16 m x 8 m hall whose east half is a dead-end corridor ``width`` wide along y = 4 m."""
    v = np.full((80, 160), 100, np.int8)
    v[5:75, 5:80] = 0  # the hall, x 0.5-8 m
    lo, hi = round((4.0 - width / 2) / RES), round((4.0 + width / 2) / RES)
    v[lo:hi, 80:155] = 0  # the corridor, x 8-15.5 m
    return OccupancyGrid(v, RES)


def _search(grid, vehicle, start, goal, *, reverse=False, prune_after=None, expansions=3000, **kw):
    options = SearchOptions(prune_after=prune_after, max_expansions=expansions, **kw)
    return search_chain(grid, vehicle, start, None, GoalSpec(0, goal, 0.15, math.radians(3.0)),
                        gamma=1.0, allow_reverse=reverse, step=STEP, options=options, shot_radius=1.0)


def test_a_goal_facing_out_of_a_dead_end_is_unreachable_once_the_prune_starts():
    """Forwards only, a tug cannot turn round in a corridor narrower than twice its radius: the unpruned
    search learns it by exhausting the hall; the pruned one is told at the root once the prune starts."""
    grid, vehicle = dead_end(), cart()
    start, goal = Pose(4.0, 4.0, 0.0), Pose(13.0, 4.0, math.pi)
    pruned = _search(grid, vehicle, start, goal, prune_after=40)
    assert pruned.status is SearchStatus.UNREACHABLE, pruned.reason
    assert "pose lattice" in pruned.reason and "forwards only" in pruned.reason
    assert 40 <= pruned.expansions < 60  # the batch that crossed the count, no more
    unpruned = _search(grid, vehicle, start, goal, expansions=600)
    assert unpruned.status is SearchStatus.EXPANSION_LIMIT  # still searching the hall, ten times as long


def test_the_probe_answers_a_dead_end_long_before_the_prune_would_start():
    """With the default options the search back from a goal facing out of a dead end ends within the probe's
    budget, so the search stops once it has made ``prune_probe_after`` expansions, not ``prune_after``."""
    grid, vehicle = dead_end(), cart()
    options = SearchOptions(max_expansions=1000)
    answer = search_chain(grid, vehicle, Pose(4.0, 4.0, 0.0), None, GoalSpec(0, Pose(13.0, 4.0, math.pi), 0.15,
                          math.radians(3.0)), gamma=1.0, allow_reverse=False, step=STEP, options=options,
                          shot_radius=1.0)
    assert options.prune_after > 1000 and options.prune_probe_after < 1000
    assert answer.status is SearchStatus.UNREACHABLE, answer.reason
    assert options.prune_probe_after <= answer.expansions < options.prune_probe_after + 20


def test_a_search_back_too_large_for_the_probe_goes_on_where_it_stopped():
    """The probe's budget decides by count: a goal facing into the hall is not settled within a small budget,
    the search back then finishes as one run does, and a budget the search ended beyond still says "not yet"."""
    grid = dead_end()
    lattice = pose_lattice(grid, cart().bodies[0], radius=1.0, slack=0.03, cell=0.25, bins=16)
    goal = Pose(6.0, 4.0, 0.0)
    whole = tractor_reachability(lattice, goal, 0.15, math.radians(3.0))
    back = ReachabilitySearch(lattice, goal, 0.15, math.radians(3.0))
    assert back.advance(200) is None and 200 <= back.work and not back.done
    assert back.advance(200) is None  # the same budget again: nothing more
    rest = back.advance(None)
    assert rest is not None and back.done and np.array_equal(rest.may_reach, whole.may_reach)
    assert back.advance(200) is None  # it ended beyond 200: a probe of 200 would not have had it
    assert back.advance(back.work + 1) is rest


def test_the_same_goal_facing_in_is_found_with_the_prune_on():
    grid, vehicle = dead_end(), cart()
    found = _search(grid, vehicle, Pose(4.0, 4.0, 0.0), Pose(13.0, 4.0, 0.0), prune_after=0)
    assert found.status is SearchStatus.FOUND, found.reason


def test_reversing_is_not_ruled_out_by_the_forward_rule():
    """With reverse allowed the lattice has no direction rule: the goal facing out is not proved unreachable."""
    grid, vehicle = dead_end(), cart()
    lattice = prune_lattice(grid, vehicle, gamma=1.0, allow_reverse=True, step=STEP, shot_radius=1.0)
    reach = tractor_reachability(lattice, Pose(13.0, 4.0, math.pi), 0.15, math.radians(3.0))
    assert reach(np.array([[4.0, 4.0, 0.0]]))[0]
    forward = prune_lattice(grid, vehicle, gamma=1.0, allow_reverse=False, step=STEP, shot_radius=1.0)
    assert not tractor_reachability(forward, Pose(13.0, 4.0, math.pi), 0.15,
                                    math.radians(3.0))(np.array([[4.0, 4.0, 0.0]]))[0]


def test_the_prune_is_the_same_however_the_search_is_cut_into_runs():
    grid, vehicle = dead_end(), cart()
    goal = GoalSpec(0, Pose(13.0, 4.0, math.pi), 0.15, math.radians(3.0))
    options = SearchOptions(prune_after=40)

    def make():
        return ChainSearch(grid, vehicle, Pose(4.0, 4.0, 0.0), None, goal, gamma=1.0, allow_reverse=False,
                           step=STEP, options=options, shot_radius=1.0)

    whole = make().run(3000)
    cut = make()
    for n in (10, 25, 39, 41, 3000):
        parts = cut.run(n)
    assert (parts.status, parts.expansions, parts.reason) == (whole.status, whole.expansions, whole.reason)


def test_a_given_lattice_is_used_as_built():
    grid, vehicle = dead_end(), cart()
    lattice = prune_lattice(grid, vehicle, gamma=1.0, allow_reverse=False, step=STEP, shot_radius=1.0)
    goal = GoalSpec(0, Pose(13.0, 4.0, math.pi), 0.15, math.radians(3.0))
    search = ChainSearch(grid, vehicle, Pose(4.0, 4.0, 0.0), None, goal, gamma=1.0, allow_reverse=False,
                         step=STEP, options=SearchOptions(prune_after=0), shot_radius=1.0, lattice=lattice)
    answer = search.run(100)
    assert answer.status is SearchStatus.UNREACHABLE and answer.expansions == 0
    assert f"{lattice.size:g} m cells" in answer.reason


def test_lattice_nodes_follow_the_body_centre_and_the_heading_bin():
    grid = dead_end()
    body = cart().bodies[0]
    lattice = pose_lattice(grid, body, radius=1.0, slack=0.03, cell=0.25, bins=32)
    R, C, H = lattice.shape
    idx, inside = lattice.nodes(np.array([[1.0, 1.0, 0.0], [1.0, 1.0, math.pi / 2], [-5.0, 1.0, 0.0]]))
    assert inside.tolist() == [True, True, False]
    assert idx[0] == (4 * C + 4) * H + 0
    assert idx[1] == (4 * C + 4) * H + 8


@st.composite
def small_maps(draw):
    """A 10 m x 7 m walled hall with two to four random blocks, and a start and a goal on it whose chain is clear."""
    v = np.zeros((70, 100), np.int8)
    v[:3, :] = v[-3:, :] = 100
    v[:, :3] = v[:, -3:] = 100
    for _ in range(draw(st.integers(2, 4))):
        r0, c0 = draw(st.integers(3, 60)), draw(st.integers(3, 90))
        v[r0:r0 + draw(st.integers(3, 25)), c0:c0 + draw(st.integers(3, 25))] = 100
    poses = []
    rr, cc = np.mgrid[0:70, 0:100]
    for _ in range(2):
        pose = Pose(draw(st.floats(2.2, 7.8)), draw(st.floats(2.2, 4.8)),
                    draw(st.sampled_from([0.0, 0.5, 1.0, 1.5])) * math.pi)
        # the chain's room: 1.5 m round a point 0.55 m behind the tug's axle (the cart reaches 1.9 m behind)
        mx, my = pose.x - 0.55 * math.cos(pose.yaw), pose.y - 0.55 * math.sin(pose.yaw)
        room = np.hypot((cc + 0.5) * RES - mx, (rr + 0.5) * RES - my) <= 1.5
        v[room & (rr >= 3) & (rr < 67) & (cc >= 3) & (cc < 97)] = 0
        poses.append(pose)
    return OccupancyGrid(v, RES), poses[0], poses[1], draw(st.booleans())


def _check_nothing_reachable_is_pruned(case):
    grid, start, goal, reverse = case
    vehicle = cart()
    for pose in (start, goal):  # the chain standing straight at the start and at the goal is clear
        assume(verify(vehicle, grid, TractorPath(pose, (Segment(0.0, 1, 0.0),)), VerifyOptions()).passed)
    unpruned = _search(grid, vehicle, start, goal, reverse=reverse, expansions=400)
    lattice = prune_lattice(grid, vehicle, gamma=1.0, allow_reverse=reverse, step=STEP, shot_radius=1.0)
    reach = tractor_reachability(lattice, goal, 0.15, math.radians(3.0))
    if unpruned.status is SearchStatus.FOUND:
        tractor = simulate(vehicle, unpruned.path, step=STEP).poses[:, 0]
        assert reach(tractor).all()  # every pose of the path reaches the goal: none may be ruled out
        pruned = _search(grid, vehicle, start, goal, reverse=reverse, prune_after=0, expansions=800)
        assert pruned.status is SearchStatus.FOUND, pruned.reason
        # the probe's prune, started early by a budget the search back may or may not end within, as well
        probed = _search(grid, vehicle, start, goal, reverse=reverse, prune_after=800, prune_probe_after=5,
                         prune_probe=4000, expansions=800)
        assert probed.status is SearchStatus.FOUND, probed.reason
    elif not reach(np.array([[start.x, start.y, start.yaw]]))[0]:
        pruned = _search(grid, vehicle, start, goal, reverse=reverse, prune_after=0, expansions=400)
        assert pruned.status is SearchStatus.UNREACHABLE and pruned.expansions == 0


@settings(max_examples=3)
@given(small_maps())
def test_no_pose_of_a_found_path_is_pruned_and_the_pruned_search_solves_it_too(case):
    _check_nothing_reachable_is_pruned(case)


@pytest.mark.slow
@settings(max_examples=40)
@given(small_maps())
def test_no_pose_of_a_found_path_is_pruned_on_many_maps(case):
    _check_nothing_reachable_is_pruned(case)


@pytest.mark.parametrize("field", ["prune_after", "prune_cell", "prune_bins", "prune_probe", "prune_probe_after"])
def test_prune_options_are_checked(field):
    with pytest.raises(Exception) as info:
        SearchOptions(**{field: -1})
    assert info.value.field == field
