"""Continuous curvature within the steering rate (issue 21): the check, the fit, stage 1 and smoothing deliver it."""

import math

import numpy as np
import pytest

import planner
from planner.check.collision import ObstacleWorld
from planner.check.verification import VerifyOptions, verify
from planner.errors import ConfigError
from planner.model.clothoids import (
    FIT_TOLERANCE,
    ClothoidPiece,
    cc_dubins,
    continuous_path,
    profile_fit,
    rate_limited,
)
from planner.model.grid import OccupancyGrid
from planner.model.path import Pose, Segment, TractorPath
from planner.model.vehicle import load_vehicle
from planner.pipeline import PlanRequest, plan
from planner.sampling.continuous import Continuous
from planner.smoothing import shortcut
from planner.smoothing.metrics import continuity, weave
from planner.smoothing.shortcut import smooth_verified

SIGMA = 0.1  # 1/m^2
KAPPA = 0.3  # 1/m


def path_of(start, pieces):
    return TractorPath(Pose(*start), tuple(Segment(k, d, u) for k, d, u in pieces))


def open_grid(size_m: float = 60.0, res: float = 0.1) -> OccupancyGrid:
    n = int(round(size_m / res))
    return OccupancyGrid(np.zeros((n, n), dtype=np.int8), res)


def assert_rate_kept(path, sigma, across_cusps=False):
    """The promise of issue 21 for a path planned with a steering rate."""
    found = continuity(path, sigma, across_cusps)
    assert found.continuous, f"curvature jumps by {found.max_jump:.3g} 1/m"
    assert found.within_rate, f"|dk/ds| {found.max_sharpness:.4g} > sigma {sigma:.4g}"


# ------------------------------------------------------------------ the check


def test_continuity_finds_jumps_between_cusps_and_at_cusps_only_when_asked():
    steps = path_of((0, 0, 0), [(0.0, 1, 2.0), (0.2, 1, 1.0)])
    assert continuity(steps, SIGMA).max_jump == pytest.approx(0.2) and not continuity(steps, SIGMA).ok
    cusp = path_of((0, 0, 0), [(0.2, 1, 2.0), (-0.2, -1, 1.0)])
    assert continuity(cusp, SIGMA).continuous  # the vehicle stands at the cusp: a jump is allowed there
    assert not continuity(cusp, SIGMA, across_cusps=True).continuous
    assert continuity(cusp, SIGMA, across_cusps=True).max_jump == pytest.approx(0.4)
    ramp = TractorPath(Pose(0, 0, 0), (Segment(0.0, 1, 2.0, curvature_end=0.3), Segment(0.3, 1, 1.0)))
    assert continuity(ramp, 0.1).continuous and not continuity(ramp, 0.1).within_rate
    assert continuity(ramp, 0.2).max_sharpness == pytest.approx(0.15)
    assert continuity(ramp, None).within_rate is None and continuity(ramp, None).ok
    assert continuity(ramp, 0.15).ok


# ------------------------------------------------------------------ the fit

# arcs and lines as the planners make them: Dubins words, an S without a straight, short arcs (a ramp overlapping
# the next), a line into a long arc, a lattice weave
FIT_CASES = [
    [(0.0, 1, 10.0), (0.25, 1, 6.0), (0.0, 1, 8.0)],
    [(0.25, 1, 5.0), (-0.25, 1, 5.0), (0.25, 1, 3.0)],
    [(0.0, 1, 4.0), (0.2, 1, 0.6), (0.0, 1, 5.0), (-0.2, 1, 0.8), (0.0, 1, 3.0)],
    [(0.1, 1, 2.9), (0.2, 1, 2.9), (0.1, 1, 2.9), (-0.2, 1, 2.9), (0.0, 1, 6.0), (0.25, 1, 4.0)],
    [(0.0, -1, 6.0), (-0.25, -1, 5.0), (0.0, -1, 4.0)],
]


@pytest.mark.parametrize("pieces", FIT_CASES)
def test_the_fit_is_continuous_within_the_rate_and_ends_where_the_path_ended(pieces):
    path = path_of((3.0, -2.0, 0.4), pieces)
    fitted = continuous_path(path, SIGMA, KAPPA)
    assert fitted is not None and fitted.has_clothoids
    assert_rate_kept(fitted, SIGMA)
    assert fitted.max_abs_curvature <= KAPPA + 1e-12
    end, target = fitted.end_pose().as_array(), path.end_pose().as_array()
    assert np.hypot(*(end[:2] - target[:2])) <= 10 * FIT_TOLERANCE
    assert abs(math.remainder(end[2] - target[2], 2 * math.pi)) <= 10 * FIT_TOLERANCE
    # near the path it replaces: the same length within a few per cent, the same start
    assert abs(fitted.length - path.length) <= 0.05 * path.length
    assert fitted.start == path.start and all(s.direction == pieces[0][1] for s in fitted.segments)


def test_the_fit_stays_close_to_the_arcs_it_replaces():
    # a centred clothoid moves a line-arc join inwards by about J w^2 / 24 (w = J / sigma): 2.6 cm here
    path = path_of((0, 0, 0), [(0.0, 1, 12.0), (0.25, 1, 2 * math.pi), (0.0, 1, 12.0)])
    fitted = continuous_path(path, 0.5, KAPPA)
    a, b = _points(path), _points(fitted)
    gap = max(float(np.min(np.hypot(*(b - p).T))) for p in a[::4])
    assert 0.005 < gap < 0.06


def _points(path, step=0.05):
    out, pose = [], path.start.as_array()
    for seg in path.segments:
        piece = ClothoidPiece(seg.curvature, seg.end_curvature, seg.direction, seg.length)
        s = np.linspace(0.0, seg.length, max(2, int(seg.length / step) + 1))
        out.append(piece.poses(pose, s)[:, :2])
        pose = piece.end_pose(pose)
    return np.concatenate(out)


def test_at_cusps_the_fit_keeps_the_jump_unless_asked_then_passes_them_straight():
    path = path_of((0, 0, 0), [(0.0, 1, 6.0), (0.25, 1, 4.0), (0.0, 1, 5.0), (-0.2, 1, 3.0),
                               (0.2, -1, 3.0), (0.0, -1, 6.0), (0.25, -1, 4.0)])
    free = continuous_path(path, SIGMA, KAPPA)
    assert_rate_kept(free, SIGMA)
    assert not continuity(free, SIGMA, across_cusps=True).continuous  # the jump at the cusp stays
    through = continuous_path(path, SIGMA, KAPPA, across_cusps=True)
    assert_rate_kept(through, SIGMA, across_cusps=True)
    cusp = next(k for k, (a, b) in enumerate(zip(through.segments, through.segments[1:])) if a.direction != b.direction)
    assert abs(through.segments[cusp].end_curvature) <= 1e-9 and abs(through.segments[cusp + 1].curvature) <= 1e-9
    # each stretch still ends at the cusp: the same pose as before the fit
    for fitted in (free, through):
        before = TractorPath(path.start, path.segments[:4]).end_pose().as_array()
        k = next(k for k, s in enumerate(fitted.segments) if s.direction == -1)
        assert np.allclose(TractorPath(path.start, fitted.segments[:k]).end_pose().as_array(), before, atol=1e-6)


def test_the_fit_leaves_a_continuous_path_alone_and_refuses_what_cannot_fit():
    cc = cc_dubins((0, 0, 0), (20, 8, 1.0), KAPPA, SIGMA)
    pieces = cc.pieces
    assert rate_limited(cc.start, pieces, SIGMA, KAPPA) == tuple(pieces)
    # a jump whose clothoid would be longer than the stretch itself
    assert rate_limited((0, 0, 0), [ClothoidPiece(0.0, 0.0, 1, 0.5), ClothoidPiece(0.25, 0.25, 1, 0.5)],
                        SIGMA, KAPPA) is None
    with pytest.raises(ConfigError, match="pieces"):
        rate_limited((0, 0, 0), [ClothoidPiece(0.0, 0.0, 1, 2.0), ClothoidPiece(0.2, 0.2, -1, 2.0)], SIGMA, KAPPA)
    with pytest.raises(ConfigError, match="sigma_max"):
        rate_limited((0, 0, 0), [ClothoidPiece(0.0, 0.0, 1, 2.0)], 0.0, KAPPA)


# ------------------------------------------------------------------ smoothing


@pytest.fixture(scope="module")
def tugger():
    return load_vehicle("tugger-train")


def test_smoothing_with_a_rate_fits_a_stepped_path_and_shortcuts_with_cc_curves(tugger):
    grid = open_grid()
    world = ObstacleWorld.of(grid)
    k1, k2 = 0.0843, 0.1686
    path = path_of((25.0, 8.0, 0.0), [(0.0, 1, 2.9), (k2, 1, 2.9), (-k2, 1, 2.9), (k2, 1, 2.9), (k1, 1, 2.9),
                                      (0.0, 1, 6.0), (-k2, 1, 4.0), (0.0, 1, 4.0)])
    report = verify(tugger, grid, path, VerifyOptions(), world=world)
    assert report.passed
    sigma = PlanRequest(start=path.start, goal=path.end_pose()).sharpness(tugger)
    smoothed, checked, summary = smooth_verified(tugger, grid, path, report, radius=1.0 / 0.2529, world=world,
                                                 sharpness=sigma)
    assert summary.kept and summary.fitted and checked.passed and checked.trajectory.s[-1] == pytest.approx(
        smoothed.length)
    assert_rate_kept(smoothed, sigma)
    assert summary.after == weave(smoothed) and summary.after.flips < summary.before.flips
    assert np.allclose(smoothed.end_pose().as_array(), path.end_pose().as_array(), atol=1e-6)
    # without a rate: arcs and lines, as before
    plain, _, plain_summary = smooth_verified(tugger, grid, path, report, radius=1.0 / 0.2529, world=world)
    assert not plain.has_clothoids and not plain_summary.fitted


def test_cc_shortcuts_are_cc_dubins_and_start_only_where_the_curvature_is_zero_or_jumps():
    a, b = np.array([0.0, 0.0, 0.0]), np.array([15.0, 6.0, 0.5])
    for direction in (1, -1):
        segs = shortcut._curve(4.0, a, b, direction, SIGMA)
        assert segs and all(s.direction == direction for s in segs)
        end = TractorPath(Pose(*a), tuple(segs)).end_pose().as_array()
        assert np.allclose(end[:2], b[:2], atol=1e-7) and abs(math.remainder(end[2] - b[2], 2 * math.pi)) < 1e-7
        assert_rate_kept(segs, SIGMA)
        assert segs[0].curvature == 0.0 and segs[-1].end_curvature == 0.0
    cc = list(cc_dubins((0, 0, 0), (20, 8, 1.0), 0.25, SIGMA).pieces)
    segs = [Segment(p.curvature, 1, p.length, curvature_end=p.curvature_end) for p in cc]
    s = np.concatenate([[0.0], np.cumsum([g.length for g in segs])])
    stops = shortcut._stops(segs, s, 0.5, continuous=True)
    for k in stops[1:-1]:
        assert abs(segs[k - 1].end_curvature) <= 1e-9 and abs(segs[k].curvature) <= 1e-9
    assert len(stops) < len(shortcut._stops(segs, s, 0.5))


# ------------------------------------------------------------------ in plan()


@pytest.mark.parametrize("reverse", [False, True])
def test_stage1_returns_continuous_paths_within_the_rate(tugger, reverse):
    grid = planner.load_map("maps/warehouse.yaml")
    request = PlanRequest.from_flat(start=Pose(18.0, 5.3, 0.0), goal=Pose(33.0, 16.0, math.pi / 2),
                                    chain_search=False, allow_reverse=reverse, max_iterations=300, seed=3,
                                    time_limit=120.0, continuous_at_cusps=reverse)
    result = plan(grid, tugger, request)
    assert result.ok and result.statistics.stage == "tractor"
    sigma = request.sharpness(tugger)
    assert_rate_kept(result.path, sigma, across_cusps=reverse)
    assert result.path.has_clothoids
    rate = result.steering_rate()
    assert rate["continuous_curvature"] is True and rate["within_rate"] is True
    assert rate["max_sharpness"] <= sigma * (1 + 1e-6) and rate["continuous_at_cusps"] is reverse
    # the verified path is the converted one
    assert result.report.passed and result.report.trajectory.s[-1] == pytest.approx(result.path.length)


def test_a_vehicle_without_a_steering_rate_gets_arcs_and_lines_and_is_told_so(capsys):
    from planner.cli.main import main

    grid = planner.load_map("maps/parking.yaml")
    cart = load_vehicle("agv-cart")
    request = PlanRequest.from_flat(start=Pose(3.5, 8.5, 0.0), goal=Pose(19.0, 6.5, 0.0), chain_search=False,
                                    max_iterations=300, seed=1, time_limit=120.0)
    assert request.sharpness(cart) is None
    result = plan(grid, cart, request)
    assert result.ok and not result.path.has_clothoids
    rate = result.steering_rate()
    assert rate["assumed_instant"] is True and rate["within_rate"] is None
    assert main(["plan", "--map", "maps/parking.yaml", "--vehicle", "agv-cart", "--start", "3.5,8.5,0",
                 "--goal", "19,6.5,0", "--iterations", "300", "--time", "120"]) == 0
    assert "steering: assumed instant" in capsys.readouterr().out


def test_the_plan_summary_says_the_path_is_continuous(capsys):
    from planner.cli.main import main

    assert main(["plan", "--map", "maps/warehouse.yaml", "--vehicle", "tugger-train", "--start", "18,5.3,0",
                 "--goal", "33,16,90", "--iterations", "300", "--seed", "3", "--time", "120"]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if "steering:" in x)
    assert "curvature is continuous between cusps" in line and "max |dk/ds|" in line


def test_with_reversing_a_cc_reeds_shepp_shortcut_may_take_a_needless_cusp_out(tugger):
    grid = open_grid()
    world = ObstacleWorld.of(grid)
    # forward, back a little, forward again, with a turn: a three-point move where one forward curve does
    path = path_of((15.0, 20.0, 0.0), [(0.0, 1, 8.0), (0.0, -1, 3.0), (0.0, 1, 6.0), (0.1, 1, 5.0), (0.0, 1, 6.0)])
    report = verify(tugger, grid, path, VerifyOptions(), world=world)
    assert report.passed and path.cusps == 2
    sigma = PlanRequest(start=path.start, goal=path.end_pose()).sharpness(tugger)
    kept, _, _ = smooth_verified(tugger, grid, path, report, radius=1.0 / 0.2529, world=world, sharpness=sigma)
    assert kept.cusps == 2  # without reversing allowed the cusps stay where they are
    smoothed, checked, summary = smooth_verified(tugger, grid, path, report, radius=1.0 / 0.2529, world=world,
                                                 sharpness=sigma, reverse=True, across_cusps=True)
    assert summary.kept and checked.passed and smoothed.cusps < path.cusps and summary.after.cusps == smoothed.cusps
    assert_rate_kept(smoothed, sigma, across_cusps=True)
    end, target = smoothed.end_pose().as_array(), path.end_pose().as_array()
    assert np.allclose(end[:2], target[:2], atol=1e-6) and abs(math.remainder(end[2] - target[2], 2 * math.pi)) < 1e-6


@pytest.mark.parametrize("pieces", FIT_CASES[:2] + [[(0.1, 1, 2.9), (0.25, 1, 2.9), (0.1, 1, 2.9), (-0.25, 1, 2.9),
                                                      (0.0, 1, 6.0), (0.25, 1, 4.0)]])
def test_the_closure_bends_no_arc_past_the_limit_even_when_the_arcs_are_at_it(pieces):
    # arcs at the curvature limit itself: the closure keeps their curvature and closes with lengths (and the
    # arcs it may still bend)
    path = path_of((3.0, -2.0, 0.4), pieces)
    fitted = continuous_path(path, SIGMA, 0.25)
    assert fitted is not None and fitted.max_abs_curvature <= 0.25 + 1e-12
    assert_rate_kept(fitted, SIGMA)


def test_a_line_the_fit_leaves_is_a_line():
    # the sums of ramps round a zero to ~1e-16: the straight after the last clothoid must stay an exact line
    path = path_of((0, 0, 0), [(0.0, 1, 6.0), (0.25, 1, 4.0), (0.0, 1, 6.0)])
    fitted = continuous_path(path, SIGMA, KAPPA)
    assert fitted.segments[-1].curvature == 0.0 and fitted.segments[-1].curvature_end is None
    assert fitted.segments[0].curvature == 0.0 and fitted.segments[0].curvature_end is None


# ------------------------------------------------------------------ the profile fit (where the clothoids do not fit)


def test_a_profile_fits_where_a_centred_clothoid_has_no_room():
    # a line and a last arc shorter than half the clothoid its jump needs (a chain-search path's end):
    # the centred clothoid would be cut at the end and the closure cannot take the heading back
    pieces = [ClothoidPiece(0.0, 0.0, 1, 10.0), ClothoidPiece(-0.25, -0.25, 1, 0.02)]
    sigma, kappa = 0.178, 0.253
    assert rate_limited((0, 0, 0), pieces, sigma, kappa) is None
    fitted = profile_fit((0, 0, 0), pieces, sigma, kappa)
    assert fitted is not None
    path = TractorPath(Pose(0, 0, 0), tuple(Segment(p.curvature, p.direction, p.length, curvature_end=p.curvature_end)
                                            for p in fitted))
    assert_rate_kept(path, sigma)
    assert max(abs(s.curvature) for s in path.segments) <= kappa
    end = TractorPath(Pose(0, 0, 0), (Segment(0.0, 1, 10.0), Segment(-0.25, 1, 0.02))).end_pose().as_array()
    miss = path.end_pose().as_array() - end
    assert math.hypot(miss[0], miss[1]) <= FIT_TOLERANCE and abs(miss[2]) <= FIT_TOLERANCE
    assert path.length == pytest.approx(10.02, rel=0.05)


def test_a_steered_staircase_faster_than_the_rate_becomes_one_profile_within_it():
    # a steered reverse primitive: dozens of 5 cm arcs, the curvature stepping at 0.15 1/m^2 against a
    # rate of 0.04; the profile follows it within the rate and ends where it ended
    sigma, kappa = 0.04, 0.16
    stairs = ([ClothoidPiece(0.0, 0.0, -1, 5.0)] + [ClothoidPiece(k, k, -1, 0.05) for k in np.linspace(-0.15, 0.15, 41)]
              + [ClothoidPiece(0.15, 0.15, -1, 3.0), ClothoidPiece(0.0, 0.0, -1, 6.0)])
    fitted = profile_fit((3.0, 4.0, 0.5), stairs, sigma, kappa)
    assert fitted is not None and all(p.direction == -1 for p in fitted)
    assert all(abs(p.curvature_end - p.curvature) <= sigma * p.length * (1 + 1e-9) for p in fitted)
    assert all(abs(b.curvature - a.curvature_end) <= 1e-12 for a, b in zip(fitted, fitted[1:]))
    old = TractorPath(Pose(3.0, 4.0, 0.5), tuple(Segment(p.curvature, -1, p.length) for p in stairs))
    new = TractorPath(Pose(3.0, 4.0, 0.5), tuple(Segment(p.curvature, -1, p.length, curvature_end=p.curvature_end)
                                                 for p in fitted))
    assert np.allclose(new.end_pose().as_array(), old.end_pose().as_array(), atol=1e-6)


def test_a_stretch_too_short_to_turn_within_the_rate_is_fitted_with_its_neighbour_and_the_cusp_moves():
    # reverse 12 m, then forward an S at the curvature limit in 10.3 m: at this rate no profile of that
    # stretch alone ends on its pose, with the reverse stretch before it one does
    sigma, kappa = 0.0373, 0.16
    path = path_of((0, 0, 0), [(0.0, -1, 12.0), (-0.16, 1, 6.23), (0.16, 1, 4.06)])
    cusp = TractorPath(path.start, path.segments[:1]).end_pose()
    alone = [ClothoidPiece(s.curvature, s.curvature, 1, s.length) for s in path.segments[1:]]
    assert profile_fit(cusp, alone, sigma, kappa) is None
    fitted = continuous_path(path, sigma, kappa)
    assert fitted is not None
    assert_rate_kept(fitted, sigma)
    assert np.allclose(fitted.end_pose().as_array(), path.end_pose().as_array(), atol=1e-6)
    assert [s.direction for s in fitted.segments][0] == -1 and fitted.segments[-1].direction == 1
    assert fitted.length == pytest.approx(path.length, rel=0.1)


def test_a_chain_search_path_the_clothoids_left_stepped_comes_back_continuous(tugger, monkeypatch):
    # the bundled sbend query through stage 2 alone (counts as benchmarks/record_plans has them): the centred
    # clothoids' fit of the search's path fails verification; a profile's passes and is returned
    given = []
    real = shortcut.smooth_verified

    def spy(vehicle, grid, path, report, **kw):
        given.append((path, report, kw))
        return real(vehicle, grid, path, report, **kw)

    monkeypatch.setattr(shortcut, "smooth_verified", spy)
    grid = planner.load_map("maps/sbend.yaml")
    request = PlanRequest.from_flat(start=Pose(15.5, 5.0, 0.0), goal=Pose(47.0, 23.5, 0.0), allow_reverse=True,
                                    max_iterations=1, max_attempts=1, stage1_attempts=1, probe_expansions=0,
                                    max_expansions=1500, seed=7, time_limit=3600.0)
    result = plan(grid, tugger, request)
    assert result.ok and result.statistics.stage == "chain"
    sigma = request.sharpness(tugger)
    (stage_path, stage_report, kw), = given
    assert not continuity(stage_path, sigma).continuous
    ramps = continuous_path(stage_path, sigma, 1.0 / kw["radius"])
    assert ramps is not None and not verify(tugger, grid, ramps, stage_report.options, world=kw["world"]).passed
    assert_rate_kept(result.path, sigma)
    assert result.statistics.smoothing.fitted and result.report.passed
    assert result.report.trajectory.s[-1] == pytest.approx(result.path.length)
    assert result.steering_rate()["continuous_curvature"] is True
    assert result.statistics.smoothing.after.flips <= result.statistics.smoothing.before.flips
    assert result.path.length == pytest.approx(stage_path.length, rel=0.02)


def test_stage1s_conversions_begin_with_its_conversion_and_are_all_continuous_and_distinct():
    sigma, kappa = 0.0889, 0.38
    path = path_of((0, 0, 0), [(0.0, 1, 6.0), (kappa, 1, 3.0), (0.0, 1, 2.0), (-kappa, 1, 2.5), (0.0, 1, 8.0)])
    continuous = Continuous(sigma, kappa)
    made = list(continuous.conversions(path))
    assert made and made[0] == continuous.convert(path)
    assert len(made) >= 2 and all(a != b for k, a in enumerate(made) for b in made[k + 1:])
    for converted in made:
        assert_rate_kept(converted, sigma)
        assert np.allclose(converted.end_pose().as_array(), path.end_pose().as_array(), atol=1e-6)
