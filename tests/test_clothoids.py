"""Clothoid pieces, CC turns and CC-Dubins (planner.model.clothoids) against independent integrations.

The reference for every pose is a composite Gauss-Legendre quadrature of the heading
theta(t) = theta0 + d (k0 t + sigma t^2 / 2), which shares nothing with the module's
Fresnel and series forms; plain Dubins lengths come from OMPL's DubinsStateSpace.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.polynomial.legendre import leggauss
from scipy.special import fresnel

from planner.errors import ConfigError, PathError
from planner.model.clothoids import (
    CLOSURE_TOLERANCE,
    CCPath,
    ClothoidPiece,
    cc_circle,
    cc_dubins,
    cc_reeds_shepp,
    cc_turn,
    clothoid_poses,
)
from planner.model.omplcurves import CurveMetric
from planner.model.path import Pose, arc_points, wrap_angle

_NODES, _WEIGHTS = leggauss(24)


def reference_pose(start, k0, k1, direction, length, s, panel_angle=0.5):
    """Pose after ``s`` metres of the piece, by quadrature in panels turning at most ``panel_angle`` rad."""
    rise = k1 - k0 if length > 0 else 0.0  # kappa(t) = k0 + rise t / length, kept finite for tiny lengths

    def heading(t):
        return start[2] + direction * t * (k0 + 0.5 * rise * (t / length if length > 0 else 0.0))

    turned = abs(k0) * s + 0.5 * abs(rise) * (s / length if length > 0 else 0.0) * s
    panels = max(16, math.ceil(turned / panel_angle), math.ceil(s / 5.0))
    edges = np.linspace(0.0, s, panels + 1)
    lo, hi = edges[:-1, None], edges[1:, None]
    t = 0.5 * (lo + hi) + 0.5 * (hi - lo) * _NODES[None, :]
    w = 0.5 * (hi - lo) * _WEIGHTS[None, :]
    theta = heading(t)
    return np.array([start[0] + direction * np.sum(w * np.cos(theta)),
                     start[1] + direction * np.sum(w * np.sin(theta)), heading(s)])


def reference_end(start, pieces):
    pose = np.asarray(start, float)
    for p in pieces:
        pose = reference_pose(pose, p.curvature, p.curvature_end, p.direction, p.length, p.length)
    return pose


def pose_error(a, b):
    return max(math.hypot(a[0] - b[0], a[1] - b[1]), abs(wrap_angle(float(a[2] - b[2]))))


curvatures = st.floats(-2.0, 2.0)
starts = st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-math.pi, math.pi))


# ------------------------------------------------------------------ clothoid geometry


@given(start=starts, k0=curvatures, k1=curvatures, direction=st.sampled_from([1, -1]),
       length=st.floats(0.0, 40.0), fraction=st.floats(0.0, 1.0))
@settings(max_examples=300)
def test_clothoid_matches_fine_integration(start, k0, k1, direction, length, fraction):
    s = fraction * length
    got = clothoid_poses(start, k0, k1, direction, length, s)
    assert pose_error(got, reference_pose(start, k0, k1, direction, length, s)) <= 1e-9


@given(start=starts, k0=curvatures, exponent=st.floats(-16.0, -1.0), sign=st.sampled_from([1, -1]),
       direction=st.sampled_from([1, -1]), length=st.floats(0.1, 60.0))
@settings(max_examples=200)
def test_clothoid_of_small_sharpness_has_no_cancellation(start, k0, exponent, sign, direction, length):
    """A sharpness tiny against the start curvature: the Fresnel difference would cancel."""
    k1 = k0 + sign * 10.0 ** exponent * length
    got = clothoid_poses(start, k0, k1, direction, length, length)
    assert pose_error(got, reference_pose(start, k0, k1, direction, length, length)) <= 1e-9


@pytest.mark.parametrize("k0, length, phase", [
    (1.0, 10.0, 0.99e4), (1.0, 10.0, 1.01e4), (0.1, 100.0, 0.99e4), (0.1, 100.0, 1.01e4),
    (5.0, 1000.0, 1e6), (5.0, 5000.0, 1e6), (-3.0, 200.0, 1e8), (0.5, 5.0, 1e12),
])
@pytest.mark.parametrize("sign", [1, -1])
def test_clothoid_across_the_forms_boundaries(k0, length, phase, sign):
    """Around the turned angle b^2/4|a| where the series takes over, and long low-sharpness pieces (chunks)."""
    sigma = sign * k0 * k0 / (2.0 * phase)
    start = (1.0, -2.0, 0.3)
    for direction in (1, -1):
        for s in (0.37 * length, length):
            got = clothoid_poses(start, k0, k0 + sigma * length, direction, length, s)
            want = reference_pose(start, k0, k0 + sigma * length, direction, length, s)
            assert pose_error(got, want) <= 1e-9


@pytest.mark.parametrize("small_a", [0.99e-3, 1.01e-3, 0.99, 1.01, 30.0])
def test_clothoid_across_the_series_size_boundary(small_a):
    """|A| = |a| s^2 around the series' limits (1e-3 for the Fresnel form, 1 for one chunk)."""
    length, k0 = 50.0, 0.8
    sigma = 2.0 * small_a / length ** 2
    got = clothoid_poses((0, 0, 0), k0, k0 + sigma * length, 1, length, length)
    assert pose_error(got, reference_pose((0, 0, 0), k0, k0 + sigma * length, 1, length, length)) <= 1e-9


@pytest.mark.parametrize("sigma", [1e-4, 0.09, 1.0, 25.0])
def test_clothoid_from_straight_is_the_notes_fresnel_form(sigma):
    """kappa(s) = sigma s: x = sqrt(pi/sigma) C(z), y = sqrt(pi/sigma) S(z), z = s sqrt(sigma/pi)."""
    s = np.linspace(0.0, 3.0 / math.sqrt(sigma), 41)
    got = clothoid_poses([0.0, 0.0, 0.0], 0.0, sigma * s[-1], 1, s[-1], s)
    f_s, f_c = fresnel(s * math.sqrt(sigma / math.pi))
    scale = math.sqrt(math.pi / sigma)
    assert np.max(np.abs(got[:, 0] - scale * f_c)) <= 1e-12 * max(1.0, scale)
    assert np.max(np.abs(got[:, 1] - scale * f_s)) <= 1e-12 * max(1.0, scale)
    np.testing.assert_allclose(got[:, 2], 0.5 * sigma * s * s, rtol=0, atol=1e-12)


def test_clothoid_of_constant_curvature_is_the_arc():
    rng = np.random.default_rng(3)
    start = rng.uniform(-5, 5, (200, 3))
    k = rng.uniform(-1.5, 1.5, 200)
    k[:20] = 0.0
    d = rng.choice([-1.0, 1.0], 200)
    u = rng.uniform(0, 30, 200)
    got = clothoid_poses(start, k, k, d, u, u)
    np.testing.assert_allclose(got, arc_points(start, k, d, u), rtol=0, atol=1e-12)


@given(start=starts, k0=curvatures, k1=curvatures, direction=st.sampled_from([1, -1]),
       length=st.floats(0.5, 30.0), fraction=st.floats(0.05, 0.95))
@settings(max_examples=100)
def test_clothoid_split_and_reversed_is_the_same_curve(start, k0, k1, direction, length, fraction):
    """A piece cut at s1 and continued from kappa(s1) ends where the whole one does; driven back, it returns."""
    whole = ClothoidPiece(k0, k1, direction, length)
    s1 = fraction * length
    k_mid = k0 + (k1 - k0) * fraction
    middle = ClothoidPiece(k0, k_mid, direction, s1).end_pose(start)
    end = ClothoidPiece(k_mid, k1, direction, length - s1).end_pose(middle)
    assert pose_error(end, whole.end_pose(start)) <= 1e-10
    back = ClothoidPiece(k1, k0, -direction, length).end_pose(whole.end_pose(start))
    assert pose_error(back, start) <= 1e-10


def test_clothoid_samples_are_the_pointwise_poses():
    piece = ClothoidPiece(0.3, -0.6, -1, 12.0)
    s = np.linspace(0.0, 12.0, 25)
    many = piece.poses((2.0, 1.0, 0.4), s)
    one_by_one = np.array([piece.poses((2.0, 1.0, 0.4), [v])[0] for v in s])
    np.testing.assert_allclose(many, one_by_one, rtol=0, atol=1e-13)
    assert piece.sharpness == pytest.approx(-0.075)


@pytest.mark.parametrize("fields, name", [
    (dict(curvature=math.nan, curvature_end=0.0, direction=1, length=1.0), "piece.curvature"),
    (dict(curvature=0.0, curvature_end=2e3, direction=1, length=1.0), "piece.curvature_end"),
    (dict(curvature=0.0, curvature_end=0.0, direction=0, length=1.0), "piece.direction"),
    (dict(curvature=0.0, curvature_end=0.0, direction=True, length=1.0), "piece.direction"),
    (dict(curvature=0.0, curvature_end=0.0, direction=1, length=-1.0), "piece.length"),
])
def test_piece_rejects_bad_fields(fields, name):
    with pytest.raises(PathError) as err:
        ClothoidPiece(**fields)
    assert err.value.field == name


# ------------------------------------------------------------------------- CC turns

LIMITS = [(0.4, 0.09), (0.5, 1.0), (0.2, 0.01), (1.0, 0.3), (0.73, 5.0)]


@pytest.mark.parametrize("kappa, sigma", LIMITS)
def test_cc_circle_from_the_integrated_clothoid(kappa, sigma):
    """Omega is the centre of the arc at kappa_max after the clothoid; r = |Omega|, mu = atan(x/y)."""
    circle = cc_circle(kappa, sigma)
    x, y, yaw = reference_pose((0, 0, 0), 0.0, kappa, 1, kappa / sigma, kappa / sigma)
    centre = (x - math.sin(yaw) / kappa, y + math.cos(yaw) / kappa)
    assert circle.center_x == pytest.approx(centre[0], abs=1e-12)
    assert circle.center_y == pytest.approx(centre[1], abs=1e-12)
    assert circle.radius == pytest.approx(math.hypot(*centre), abs=1e-12)
    assert circle.mu == pytest.approx(math.atan(centre[0] / centre[1]), abs=1e-12)
    assert circle.deflection_min == pytest.approx(kappa * kappa / sigma)
    # the clothoid bends less than the arc would: the CC circle is wider than the turning circle
    assert circle.radius > 1.0 / kappa and 0.0 < circle.mu < math.pi / 2


def test_cc_circle_tends_to_the_turning_circle_for_an_instant_steering():
    circle = cc_circle(0.5, 1e9)
    assert circle.radius == pytest.approx(2.0, abs=1e-6) and circle.mu == pytest.approx(0.0, abs=1e-4)


def _turn_deflections(circle):
    dmin = circle.deflection_min
    values = [0.0, 1e-13, 1e-6, 0.3 * dmin, 0.999 * dmin, dmin, 1.001 * dmin, 2 * math.pi - 1e-9, 2 * math.pi]
    values += list(np.linspace(0.0, 2 * math.pi, 23))
    return [v for v in values if v <= 2 * math.pi]


@pytest.mark.parametrize("kappa, sigma", LIMITS)
def test_cc_turns_of_every_deflection_end_on_one_cc_circle(kappa, sigma):
    """Fraichard & Scheuer's CC-circle property: every turn ends on C_Omega, heading mu outward of its tangent."""
    circle = cc_circle(kappa, sigma)
    for delta in _turn_deflections(circle):
        for turn in (1, -1):
            pieces = cc_turn(circle, delta, turn)
            end = reference_end((0.0, 0.0, 0.0), pieces)
            centre = np.array([circle.center_x, turn * circle.center_y])
            offset = end[:2] - centre
            assert math.hypot(*offset) == pytest.approx(circle.radius, abs=1e-9)
            tangent = math.atan2(offset[1], offset[0]) + turn * math.pi / 2
            assert wrap_angle(end[2] - tangent) == pytest.approx(-turn * circle.mu, abs=1e-9)
            assert abs(wrap_angle(end[2] - turn * delta)) <= 1e-9
            # the start is on the same circle, heading mu inward
            assert math.hypot(*centre) == pytest.approx(circle.radius, abs=1e-12)
            _assert_continuous(pieces, kappa, sigma)


def _assert_continuous(pieces, kappa, sigma, direction=1):
    """Zero curvature at both ends, continuous at every join, within kappa_max and sigma_max."""
    if pieces:
        assert pieces[0].curvature == 0.0 and pieces[-1].curvature_end == 0.0
    for a, b in zip(pieces, pieces[1:]):
        assert a.curvature_end == b.curvature
    for p in pieces:
        assert max(abs(p.curvature), abs(p.curvature_end)) <= kappa * (1 + 1e-12)
        assert abs(p.sharpness) <= sigma * (1 + 1e-12)
        assert p.direction == direction and p.length > 0


@pytest.mark.parametrize("kappa, sigma", LIMITS)
def test_cc_turn_shapes(kappa, sigma):
    circle = cc_circle(kappa, sigma)
    dmin = circle.deflection_min
    (straight,) = cc_turn(circle, 0.0)
    assert straight.curvature == straight.curvature_end == 0.0
    assert straight.length == pytest.approx(2 * circle.radius * math.sin(circle.mu))
    if dmin < 2 * math.pi:
        regular = cc_turn(circle, min(2 * math.pi, dmin + 0.5), -1)
        assert [p.sharpness for p in regular] == pytest.approx([-sigma, 0.0, sigma])
        assert sum(p.length for p in regular) == pytest.approx(2 * kappa / sigma + min(2 * math.pi - dmin, 0.5) / kappa)
        assert len(cc_turn(circle, dmin)) == 2  # no arc left
    up, down = cc_turn(circle, 0.5 * min(dmin, 4.0))
    assert 0.0 < up.sharpness < sigma and down.sharpness == pytest.approx(-up.sharpness)
    assert up.curvature_end == pytest.approx(math.sqrt(0.5 * min(dmin, 4.0) * up.sharpness))


def test_cc_turn_goes_round_when_the_elementary_path_cannot_reach():
    """kappa^2/sigma = 40 rad: a deflection of 6 rad has no elementary path; the regular turn loops."""
    circle = cc_circle(0.2, 0.001)
    pieces = cc_turn(circle, 6.0)
    assert len(pieces) == 3 and sum(p.length for p in pieces) > 2 * 0.2 / 0.001
    assert abs(wrap_angle(reference_end((0, 0, 0), pieces)[2] - 6.0)) <= 1e-9


@pytest.mark.parametrize("bad, field", [(-0.1, "deflection"), (7.0, "deflection"), (math.nan, "deflection")])
def test_cc_turn_rejects_bad_deflection(bad, field):
    with pytest.raises(ConfigError) as err:
        cc_turn(cc_circle(0.4, 0.1), bad)
    assert err.value.field == field


def test_cc_turn_rejects_bad_hand():
    with pytest.raises(ConfigError) as err:
        cc_turn(cc_circle(0.4, 0.1), 1.0, 0)
    assert err.value.field == "turn"


# ------------------------------------------------------------------------ CC-Dubins

_METRICS: dict[float, CurveMetric] = {}


def dubins_length(start, goal, kappa):
    metric = _METRICS.setdefault(kappa, CurveMetric(1.0 / kappa, allow_reverse=False))
    return float(metric.distances(np.array([start], float), Pose(*goal))[0])


def assert_cc_path(path, start, goal, kappa, sigma):
    assert isinstance(path, CCPath)
    assert pose_error(reference_end(start, path.pieces), goal) <= CLOSURE_TOLERANCE
    assert pose_error(path.end_pose(), goal) <= CLOSURE_TOLERANCE
    _assert_continuous(path.pieces, kappa, sigma)
    assert path.length == pytest.approx(sum(p.length for p in path.pieces))
    assert path.length >= dubins_length(start, goal, kappa) - 1e-9


poses = st.tuples(st.floats(-25, 25), st.floats(-25, 25), st.floats(-math.pi, math.pi))


@given(start=poses, goal=poses, limits=st.sampled_from(LIMITS))
@settings(max_examples=250)
def test_cc_dubins_reaches_the_goal_with_continuous_bounded_curvature(start, goal, limits):
    kappa, sigma = limits
    path = cc_dubins(start, goal, kappa, sigma)
    assert path is not None
    assert_cc_path(path, start, goal, kappa, sigma)


@given(start=poses, goal=poses, limits=st.sampled_from(LIMITS))
@settings(max_examples=60)
def test_cc_dubins_in_reverse_reaches_the_goal_backwards(start, goal, limits):
    kappa, sigma = limits
    path = cc_dubins(start, goal, kappa, sigma, direction=-1)
    assert pose_error(reference_end(start, path.pieces), goal) <= CLOSURE_TOLERANCE
    _assert_continuous(path.pieces, kappa, sigma, direction=-1)
    # the reverse path is the forward one from the goal, so it is as long and no shorter than Dubins that way
    assert path.length == pytest.approx(cc_dubins(goal, start, kappa, sigma).length, abs=1e-9)
    assert path.length >= dubins_length(goal, start, kappa) - 1e-9


def test_cc_dubins_rejects_a_bad_direction():
    with pytest.raises(ConfigError) as err:
        cc_dubins((0, 0, 0), (5, 5, 0), 0.4, 0.1, direction=0)
    assert err.value.field == "direction"


@pytest.mark.parametrize("kappa, sigma", LIMITS)
def test_cc_dubins_on_a_start_cc_circle_is_one_turn(kappa, sigma):
    circle = cc_circle(kappa, sigma)
    start = (3.0, -1.0, 0.7)
    for delta, turn in ((0.4, 1), (1.3, -1), (2.0, 1)):
        pieces = cc_turn(circle, delta, turn)
        goal = tuple(reference_end(start, pieces))
        path = cc_dubins(start, goal, kappa, sigma)
        assert_cc_path(path, start, goal, kappa, sigma)
        assert path.length <= sum(p.length for p in pieces) + 1e-9


def test_cc_dubins_degenerate_words():
    empty = cc_dubins((1.0, 2.0, 0.5), Pose(1.0, 2.0, 0.5 + 2 * math.pi), 0.4, 0.1)
    assert empty.pieces == () and empty.length == 0.0 and empty.word == ""
    poses_, curvature = empty.sample([0.0])
    assert poses_.tolist() == [[1.0, 2.0, 0.5]] and curvature.tolist() == [0.0]
    ahead = cc_dubins((0.0, 0.0, math.pi / 4), (10.0, 10.0, math.pi / 4), 0.4, 0.1)
    assert len(ahead.pieces) == 1 and ahead.pieces[0].curvature == 0.0
    assert ahead.length == pytest.approx(math.hypot(10.0, 10.0), abs=1e-9)


@pytest.mark.parametrize("kappa, sigma", LIMITS)
def test_cc_dubins_drives_straight_to_a_goal_just_ahead(kappa, sigma):
    """Closer than 4 r sin(mu) ahead no TST word exists (the circles overlap); the S word does."""
    circle = cc_circle(kappa, sigma)
    start = (2.0, 3.0, -0.6)
    for ahead in (0.5 * circle.radius * math.sin(circle.mu), 3.9 * circle.radius * math.sin(circle.mu)):
        goal = (2.0 + ahead * math.cos(-0.6), 3.0 + ahead * math.sin(-0.6), -0.6 + 2 * math.pi)
        path = cc_dubins(start, goal, kappa, sigma)
        assert path.word == "S" and path.length == pytest.approx(ahead, abs=1e-12)
        assert_cc_path(path, start, goal, kappa, sigma)


def test_cc_dubins_samples_are_continuous_and_end_at_the_goal():
    start, goal = (0.0, 0.0, 0.0), (4.0, 9.0, 2.5)
    path = cc_dubins(start, goal, 0.4, 0.09)
    joins = np.cumsum([p.length for p in path.pieces])
    s = np.concatenate([np.linspace(0.0, path.length, 301), joins, np.nextafter(joins, 0.0)])
    poses_, curvature = path.sample(np.sort(s))
    assert np.max(np.abs(curvature)) <= 0.4 * (1 + 1e-12)
    ds, dk = np.diff(np.sort(s)), np.diff(curvature)
    assert np.all(np.abs(dk) <= 0.09 * ds * (1 + 1e-9) + 1e-12)
    step = np.hypot(*np.diff(poses_[:, :2], axis=0).T)
    assert np.all(step <= ds + 1e-12)  # no jump in position along the samples
    assert pose_error(path.sample([path.length])[0][0], goal) <= CLOSURE_TOLERANCE
    np.testing.assert_allclose(path.sample(np.concatenate([[0.0], joins]))[0], path.piece_starts(),
                               rtol=0, atol=1e-12)
    with pytest.raises(PathError):
        path.sample([path.length + 1.0])


def test_cc_dubins_lengths_are_near_dubins():
    """Loose: CC paths are typically some 10 % longer than Dubins (benchmarks/bench_clothoids.py measures it)."""
    rng = np.random.default_rng(21)
    ratios = []
    for _ in range(150):
        start, goal = rng.uniform([-20, -20, -math.pi], [20, 20, math.pi], (2, 3))
        path = cc_dubins(start, goal, 0.4, 0.09)
        ratios.append(path.length / dubins_length(start, goal, 0.4))
    assert min(ratios) >= 1.0 - 1e-12
    assert float(np.median(ratios)) <= 1.3


@pytest.mark.parametrize("kappa, sigma, field", [
    (0.0, 0.1, "kappa_max"), (-1.0, 0.1, "kappa_max"), (math.inf, 0.1, "kappa_max"),
    (0.4, 0.0, "sigma_max"), (0.4, math.nan, "sigma_max"),
])
def test_cc_dubins_rejects_bad_limits(kappa, sigma, field):
    with pytest.raises(ConfigError) as err:
        cc_dubins((0, 0, 0), (5, 5, 0), kappa, sigma)
    assert err.value.field == field


def test_cc_dubins_rejects_bad_poses():
    with pytest.raises(PathError) as err:
        cc_dubins((0, 0), (5, 5, 0), 0.4, 0.1)
    assert err.value.field == "start"
    with pytest.raises(PathError):
        cc_dubins((0, 0, 0), (5, math.nan, 0), 0.4, 0.1)


# ------------------------------------------------------------- CC-Reeds-Shepp (subset)

_RS_METRICS: dict[float, CurveMetric] = {}


def reeds_shepp_length(start, goal, kappa):
    metric = _RS_METRICS.setdefault(kappa, CurveMetric(1.0 / kappa, allow_reverse=True))
    return float(metric.distances(np.array([start], float), Pose(*goal))[0])


def assert_cc_rs_path(path, start, goal, kappa, sigma):
    assert pose_error(reference_end(start, path.pieces), goal) <= CLOSURE_TOLERANCE
    pieces = path.pieces
    if pieces:
        assert pieces[0].curvature == 0.0 and pieces[-1].curvature_end == 0.0
    for a, b in zip(pieces, pieces[1:]):
        assert a.curvature_end == b.curvature  # continuous, and so zero at every cusp too (CC, not HC)
        if a.direction != b.direction:
            assert a.curvature_end == 0.0
    for p in pieces:
        assert max(abs(p.curvature), abs(p.curvature_end)) <= kappa * (1 + 1e-12)
        assert abs(p.sharpness) <= sigma * (1 + 1e-12) and p.length > 0
    if not pieces:  # the goal is the start: OMPL's Reeds-Shepp distance there is rounding (4.5e-6 m at 1e-12 m)
        assert pose_error(start, goal) <= CLOSURE_TOLERANCE
        return
    assert path.length >= reeds_shepp_length(start, goal, kappa) - 1e-9


@given(start=poses, goal=poses, limits=st.sampled_from(LIMITS), near=st.booleans())
@settings(max_examples=120)
def test_cc_reeds_shepp_reaches_the_goal_with_zero_curvature_at_cusps(start, goal, limits, near):
    kappa, sigma = limits
    if near:  # a goal within a few metres, where the cusp words matter
        goal = (start[0] + goal[0] / 8, start[1] + goal[1] / 8, goal[2])
    path = cc_reeds_shepp(start, goal, kappa, sigma)
    assert_cc_rs_path(path, start, goal, kappa, sigma)
    # the forward and the reverse CC-Dubins words are among its words
    forward = cc_dubins(start, goal, kappa, sigma).length
    backward = cc_dubins(start, goal, kappa, sigma, direction=-1).length
    assert path.length <= min(forward, backward) + 1e-9


@pytest.mark.parametrize("goal, kappa, sigma", [((19.901, -3.847, 2.693), 0.4, 0.0889),
                                                ((-11.248, 6.851, 2.129), 1.0, 0.3)])
def test_cc_reeds_shepp_turns_round_with_two_middle_circles(goal, kappa, sigma):
    """Turning round with two cusps (CC|CC, C|CC|C): a T T T T word, shorter than either CC-Dubins."""
    start = (0.0, 0.0, 0.0)
    path = cc_reeds_shepp(start, goal, kappa, sigma)
    assert len(path.word) == 8 and path.word.count("+") == 2
    assert_cc_rs_path(path, start, goal, kappa, sigma)
    assert path.length < min(cc_dubins(start, goal, kappa, sigma).length,
                             cc_dubins(start, goal, kappa, sigma, direction=-1).length)


def test_cc_reeds_shepp_shifts_sideways_with_cusps():
    for kappa, sigma in LIMITS:
        start, goal = (1.0, 1.0, 0.3), (1.0 - 2.0 * math.sin(0.3), 1.0 + 2.0 * math.cos(0.3), 0.3)
        path = cc_reeds_shepp(start, goal, kappa, sigma)
        assert_cc_rs_path(path, start, goal, kappa, sigma)
        assert len({p.direction for p in path.pieces}) == 2
        assert path.length < cc_dubins(start, goal, kappa, sigma).length


def test_cc_reeds_shepp_degenerate_words():
    assert cc_reeds_shepp((1.0, 2.0, 0.5), (1.0, 2.0, 0.5), 0.4, 0.1).pieces == ()
    behind = cc_reeds_shepp((0.0, 0.0, 0.0), (-3.0, 0.0, 0.0), 0.4, 0.1)
    assert behind.word == "S-" and [(p.direction, p.length) for p in behind.pieces] == [(-1, 3.0)]


def test_cc_reeds_shepp_rejects_bad_limits():
    with pytest.raises(ConfigError) as err:
        cc_reeds_shepp((0, 0, 0), (5, 5, 0), 0.4, -1.0)
    assert err.value.field == "sigma_max"


@pytest.mark.slow
@pytest.mark.parametrize("kappa, sigma", LIMITS)
def test_many_random_cc_paths_close_within_their_limits(kappa, sigma):
    """1000 seeded pairs per limits, far and near, through both steering functions."""
    rng = np.random.default_rng(1000)
    for k in range(1000):
        start = rng.uniform([-25, -25, -math.pi], [25, 25, math.pi])
        goal = rng.uniform([-25, -25, -math.pi], [25, 25, math.pi]) if k % 2 else start + rng.normal(0, 2, 3)
        forward = cc_dubins(start, goal, kappa, sigma)
        assert_cc_path(forward, start, goal, kappa, sigma)
        with_cusps = cc_reeds_shepp(start, goal, kappa, sigma)
        assert_cc_rs_path(with_cusps, start, goal, kappa, sigma)
        assert with_cusps.length <= forward.length + 1e-9
