"""The weave figures, the smoothing pass and its place in plan(), and the search's steering-change cost."""

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

import planner
from planner.chain.kinematics import simulate
from planner.check.collision import ObstacleWorld
from planner.check.verification import VerifyOptions, verify
from planner.errors import ConfigError
from planner.model.grid import OccupancyGrid
from planner.model.omplcurves import CurveMetric
from planner.model.path import Pose, Segment, TractorPath
from planner.model.vehicle import load_vehicle
from planner.pipeline import PlanRequest, plan
from planner.search.expand import NodeStore, Pass
from planner.search.options import SearchOptions
from planner.smoothing import shortcut
from planner.smoothing.dubins import dubins_segments
from planner.smoothing.metrics import continuity, curvature_flips, steering_effort, steering_total, weave
from planner.smoothing.options import SmoothingOptions
from planner.smoothing.shortcut import chain_clear, smooth_verified

# the chain search's path for the README's Python example with align, before the change cost and the smoothing
K1, K2, K3 = 0.0843, 0.1686, 0.2529
README_WEAVE = [(0.0, 1, 2.9), (K3, 1, 5.8), (K1, 1, 2.9), (-K2, 1, 2.9), (K2, 1, 2.9), (-K2, 1, 2.9),
                (K2, 1, 2.9), (K1, 1, 2.9), (K2, 1, 2.9), (K3, 1, 2.9), (K2, 1, 2.9), (-K3, 1, 2.9),
                (K1, 1, 2.9), (-K3, 1, 0.197), (0.0, 1, 4.159), (K3, 1, 0.053)]


def segments(pieces):
    return [Segment(k, d, u) for k, d, u in pieces]


def open_grid(size_m: float = 50.0, res: float = 0.1) -> OccupancyGrid:
    n = int(round(size_m / res))
    return OccupancyGrid(np.zeros((n, n), dtype=np.int8), res)


# ------------------------------------------------------------------ the figures


def test_flips_count_sign_changes_of_nonzero_curvature_between_cusps():
    assert curvature_flips(segments(README_WEAVE)) == 8  # the weave the README example had (8 flips)
    assert curvature_flips(segments([(0.2, 1, 1.0), (0.0, 1, 5.0), (0.2, 1, 1.0)])) == 0  # a straight between
    assert curvature_flips(segments([(0.2, 1, 1.0), (0.0, 1, 5.0), (-0.2, 1, 1.0)])) == 1  # an S with a straight
    assert curvature_flips(segments([(0.2, 1, 1.0), (-0.2, -1, 1.0), (0.2, -1, 1.0)])) == 1  # the cusp is free
    assert curvature_flips(segments([(0.2, 1, 1.0), (-0.2, 1, 0.0), (0.2, 1, 1.0)])) == 0  # no length, no part


def test_effort_is_the_curvature_change_per_10_m_clothoids_included():
    plain = segments([(0.2, 1, 4.0), (-0.2, 1, 4.0), (0.0, -1, 2.0)])
    assert steering_total(plain) == pytest.approx(0.4 + 0.2)
    assert steering_effort(plain) == pytest.approx(10.0 * 0.6 / 10.0)
    # a clothoid segment (curvature_end) changes its curvature linearly: that change counts, and so does its sign
    clothoid = [SimpleNamespace(curvature=0.0, curvature_end=0.3, direction=1, length=3.0),
                SimpleNamespace(curvature=0.3, curvature_end=-0.1, direction=1, length=2.0),
                Segment(-0.1, 1, 5.0)]
    assert steering_total(clothoid) == pytest.approx(0.3 + 0.4)
    assert steering_effort(clothoid) == pytest.approx(0.7)
    assert curvature_flips(clothoid) == 1
    assert weave(clothoid).length == pytest.approx(10.0)
    assert steering_effort([]) == 0.0


# ------------------------------------------------------------------ the pass


@pytest.fixture(scope="module")
def tugger():
    return load_vehicle("tugger-train")


@pytest.fixture(scope="module")
def weaving(tugger):
    """The README's weave, on open ground."""
    grid = open_grid()
    world = ObstacleWorld.of(grid)
    path = TractorPath.from_pieces(Pose(25.0, 8.0, 0.0), README_WEAVE)
    report = verify(tugger, grid, path, VerifyOptions(), world=world)
    assert report.passed
    return grid, world, path, report


def test_the_pass_takes_the_weave_out_and_the_path_still_ends_where_it_did(tugger, weaving):
    grid, world, path, report = weaving
    smoothed, checked, summary = smooth_verified(tugger, grid, path, report, radius=1.0 / K3, world=world)
    assert summary.kept and summary.shortcuts >= 1
    assert summary.before.flips == 8 and summary.after.flips <= 1
    assert summary.after == weave(smoothed) and summary.after.length < path.length
    assert checked.passed and checked.trajectory is not report.trajectory
    assert np.allclose(smoothed.end_pose().as_array(), path.end_pose().as_array(), atol=1e-9)
    assert smoothed.start == path.start
    assert max(abs(s.curvature) for s in smoothed.segments) <= K3 + 1e-9
    assert summary.checks <= SmoothingOptions().max_checks
    # deterministic: the same pass again makes the same path
    again, _, _ = smooth_verified(tugger, grid, path, report, radius=1.0 / K3, world=world)
    assert again == smoothed


def test_the_counts_bound_the_pass(tugger, weaving):
    grid, world, path, report = weaving
    _, _, summary = smooth_verified(tugger, grid, path, report, radius=1.0 / K3, world=world,
                                    settings=SmoothingOptions(max_checks=1))
    assert summary.checks == 1
    off, same, none = smooth_verified(tugger, grid, path, report, radius=1.0 / K3, world=world,
                                      settings=SmoothingOptions(enabled=False))
    assert off is path and same is report and none.after == none.before and not none.kept


def test_a_smoothed_path_that_fails_verification_is_never_returned(tugger, weaving, monkeypatch):
    grid, world, path, report = weaving
    real = shortcut.verify

    def failing(*args, **kwargs):
        return replace(real(*args, **kwargs), passed=False)

    monkeypatch.setattr(shortcut, "verify", failing)
    returned, returned_report, summary = smooth_verified(tugger, grid, path, report, radius=1.0 / K3, world=world)
    assert returned is path and returned_report is report
    assert summary.shortcuts >= 1 and not summary.kept and summary.after == summary.before


def test_a_shortcut_that_misses_the_goal_is_not_taken(tugger, weaving):
    grid, world, path, report = weaving
    # the plan's goal test says no to any other ending of the chain than the one verified
    end = report.trajectory.joint_angles[-1].copy()

    def same_ending(r):
        return bool(np.allclose(r.trajectory.joint_angles[-1], end, atol=1e-12))

    returned, _, summary = smooth_verified(tugger, grid, path, report, radius=1.0 / K3, world=world,
                                           ends_well=same_ending)
    assert returned is path and summary.shortcuts == 0 and summary.checks >= 1


def test_chain_clear_decides_as_verify_does(tugger):
    cells = np.zeros((300, 300), dtype=np.int8)
    cells[:, 250:255] = 100  # a wall across x = 25 m
    grid = OccupancyGrid(cells, 0.1)
    world = ObstacleWorld.of(grid)
    options = VerifyOptions()
    for pieces, expect in (([(0.0, 1, 8.0)], True),  # clear of the wall
                           ([(0.0, 1, 12.0)], False),  # into it
                           ([(0.0, 1, 2.0), (0.2529, 1, 3.0), (-0.2529, 1, 3.0)], True)):
        path = TractorPath.from_pieces(Pose(12.0, 15.0, 0.0), pieces)
        traj = simulate(tugger, path, step=options.resolved_step(grid, path.length))
        assert chain_clear(tugger, grid, world, traj, options) is expect
        assert verify(tugger, grid, path, options, world=world).passed is expect
    # a joint limit: a semitrailer reversing on full lock folds up
    semi = load_vehicle("semitrailer")
    path = TractorPath.from_pieces(Pose(15.0, 15.0, 0.0), [(0.12, -1, 12.0)])
    traj = simulate(semi, path, step=options.resolved_step(grid, path.length))
    assert not verify(semi, grid, path, options, world=world).passed
    assert not chain_clear(semi, grid, world, traj, options)


def test_the_closed_form_dubins_curves_are_ompls():
    rng = np.random.default_rng(21)
    for radius in (1.0, 4.0):
        metric = CurveMetric(radius, allow_reverse=False)
        for a, b in rng.uniform([-10, -10, -4], [10, 10, 4], size=(150, 2, 3)):
            start, goal = Pose(*a), Pose(*b)
            segs = dubins_segments(start, goal, radius)
            assert sum(s.length for s in segs) == pytest.approx(
                float(metric.distances(a[None], goal)[0]), abs=1e-9)
            assert np.allclose(TractorPath(start, segs).end_pose().as_array()[:2], b[:2], atol=1e-7)
            assert all(s.direction == 1 and abs(s.curvature) in (0.0, 1.0 / radius) for s in segs)
    assert dubins_segments(Pose(1, 2, 0.5), Pose(1, 2, 0.5), 3.0) == ()


def test_a_reverse_stretch_is_shortcut_in_reverse():
    a, b = np.array([10.0, 10.0, 0.3]), np.array([2.0, 7.0, -0.2])
    segs = shortcut._curve(4.0, a, b, -1)
    assert segs and all(s.direction == -1 for s in segs)
    end = TractorPath(Pose(*a), tuple(segs)).end_pose().as_array()
    assert np.allclose(end, b, atol=1e-9)


# ------------------------------------------------------------------ in plan()


README_QUERY = dict(start=Pose(18.0, 5.3, 0.0), goal=Pose(8.0, 28.25, math.pi), align=True,
                    max_iterations=1000, max_expansions=20000, time_limit=300.0, seed=1)


@pytest.fixture(scope="module")
def readme_plans(tugger):
    grid = planner.load_map("maps/warehouse.yaml")
    smoothed = plan(grid, tugger, PlanRequest.from_flat(**README_QUERY))
    as_found = plan(grid, tugger, PlanRequest.from_flat(**README_QUERY, smoothing=SmoothingOptions(enabled=False)))
    return smoothed, as_found


def test_the_readme_example_ends_with_at_most_two_flips(readme_plans):
    smoothed, as_found = readme_plans
    assert smoothed.ok and as_found.ok
    assert weave(smoothed.path).flips <= 2
    # the tugger has a steering rate: the returned path is continuous within it (issue 21's acceptance)
    sigma = PlanRequest.from_flat(**README_QUERY).sharpness(smoothed.vehicle)
    found = continuity(smoothed.path, sigma)
    assert found.continuous and found.within_rate and smoothed.steering_rate()["continuous_curvature"] is True
    s = smoothed.statistics.smoothing
    # the search makes the same path either way; the pass keeps a shortcut only where it takes weave out
    # (with the change cost and stage 1's first verified answer the path as found has 2 flips already)
    assert s.before == weave(as_found.path) and s.after == weave(smoothed.path)
    assert s.after.flips <= s.before.flips and s.after.length <= s.before.length + 1e-9
    assert s.kept or s.after == s.before
    # the returned path is the one verified last, and reaches the goal aligned
    assert smoothed.report.passed and smoothed.report.trajectory.s[-1] == pytest.approx(smoothed.path.length)
    assert np.max(np.abs(smoothed.joint_angles_at_goal)) <= PlanRequest.from_flat(**README_QUERY).goal_tolerance.align
    assert smoothed.statistics.time_to_first_verified >= s.time
    stats = smoothed.to_dict()["statistics"]["smoothing"]
    assert stats["before"]["curvature_sign_flips"] == s.before.flips and stats["after"]["curvature_sign_flips"] <= 2


def test_smoothing_off_returns_the_path_as_the_stage_found_it(readme_plans):
    smoothed, as_found = readme_plans
    s = as_found.statistics.smoothing
    assert s.before == s.after == weave(as_found.path) and not s.kept and s.checks == 0
    assert PlanRequest.from_flat(**README_QUERY, smoothing=SmoothingOptions(enabled=False)).to_dict()["smoothing"][
        "enabled"] is False


def test_smoothing_options_refuse_bad_values():
    with pytest.raises(ConfigError, match="smoothing"):
        PlanRequest(start=Pose(0, 0, 0), goal=Pose(1, 0, 0), smoothing="on")
    with pytest.raises(ConfigError, match="smoothing.max_checks"):
        SmoothingOptions(max_checks=0)
    with pytest.raises(ConfigError, match="smoothing.enabled"):
        SmoothingOptions(enabled=1)


# ------------------------------------------------------------------ the search's steering-change cost


def test_the_change_cost_prices_a_change_of_curvature_not_a_cusp_nor_the_start():
    store = NodeStore()
    store.add(np.zeros(3), -1, (), 0.0, 0.0)  # the root
    store.add(np.zeros(3), 0, ((0.25, 1, 2.0),), 1.0, 2.0)  # arrived turning left, forward
    fake = SimpleNamespace(o=SearchOptions(change_cost=1.5), store=store, q=SimpleNamespace(gamma=0.25))
    owner = np.array([1, 1, 1, 1, 0])
    curvature = np.array([0.25, -0.25, 0.0, -0.25, -0.25])
    direction = np.array([1.0, 1.0, 1.0, -1.0, 1.0])
    cost = Pass.change_costs(fake, owner, curvature, direction)
    # the same curvature: free; full left to full right: twice the cost; to straight: once; at a cusp or from the
    # root: free
    assert cost.tolist() == pytest.approx([0.0, 3.0, 1.5, 0.0, 0.0])
    off = SimpleNamespace(o=SearchOptions(change_cost=0.0), store=store, q=SimpleNamespace(gamma=0.25))
    assert Pass.change_costs(off, owner, curvature, direction).tolist() == [0.0] * 5
    with pytest.raises(ConfigError, match="change_cost"):
        SearchOptions(change_cost=-1.0)


def test_the_command_line_turns_smoothing_off(tmp_path):
    from planner.cli.main import _build_parser, _request_from_args

    argv = ["plan", "--map", "m.yaml", "--vehicle", "tugger-train", "--start", "0,0,0", "--goal", "9,0,0"]
    on = _request_from_args(_build_parser().parse_args(argv), Pose(0, 0, 0), Pose(9, 0, 0))
    off = _request_from_args(_build_parser().parse_args(argv + ["--no-smoothing"]), Pose(0, 0, 0), Pose(9, 0, 0))
    assert on.smoothing.enabled and not off.smoothing.enabled
    assert off.to_dict()["smoothing"]["enabled"] is False
    assert planner.SmoothingOptions is SmoothingOptions
