"""Stage 2's fast paths (issue 23 item 3) give what the general code gives, and refuse only what it refuses.

- :class:`planner.model.path.Segment` skips its general checks for exact floats and ints in range, and still
  refuses everything it refused;
- :meth:`TractorPath.segment_starts` drives arcs all at once, to the bit of driving them one by one;
- :func:`merge_pieces` and :func:`wrap_angle` as before;
- :class:`planner.search.heuristics.ShotScreen` refuses a shot's curve before its segments are recovered only
  when the tractor's body is within the required clearance at one of the nodes the shot's check reads;
- the rollout's checks: the exact box distances of every unit in one call (a size and a reach per box) are
  those of one size at a time and fcl's below the reach; the steered primitives' pieces built from runs are
  merge_pieces' to the bit; covering circles skipped where the body centre clears them leave every decision
  as a lookup of every circle.

Seeded generators, counts only: no clock.
"""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from planner.check.collision import ObstacleWorld
from planner.errors import PathError
from planner.model.grid import OccupancyGrid
from planner.model.omplcurves import CurveMetric
from planner.model.path import Pose, Segment, TractorPath, _segment_end, merge_pieces, wrap_angle
from planner.model.vehicle import Body, Tractor, Trailer, Vehicle, load_vehicle
from planner.search.heuristics import ShotScreen
from planner.search.rollout import _circle_bounds, chain_model, step_pieces, unit_poses


def _one_by_one(path: TractorPath) -> np.ndarray:
    starts = np.empty((len(path.segments), 3))
    pose = path.start.as_array()
    for k, seg in enumerate(path.segments):
        starts[k] = pose
        pose = _segment_end(pose, seg)
    return starts


def test_segment_starts_are_those_of_driving_the_arcs_one_by_one_to_the_bit():
    rng = np.random.default_rng(3)
    for _ in range(120):
        n = int(rng.integers(1, 30))
        segs = tuple(Segment(float(rng.choice([0.0, rng.uniform(-2.0, 2.0)])), int(rng.choice([1, -1])),
                             float(rng.uniform(0.0, 5.0) * rng.choice([0.0, 1.0, 1.0]))) for _ in range(n))
        path = TractorPath(Pose(float(rng.uniform(-50, 50)), float(rng.uniform(-50, 50)),
                                float(rng.uniform(-3, 3))), segs)
        assert np.array_equal(path.segment_starts(), _one_by_one(path))


def test_a_path_with_a_clothoid_still_drives_it_by_its_closed_form():
    path = TractorPath(Pose(1.0, 2.0, 0.3), (Segment(0.0, 1, 2.0), Segment(0.1, 1, 3.0, curvature_end=0.4),
                                            Segment(0.4, -1, 1.0)))
    assert np.array_equal(path.segment_starts(), _one_by_one(path))


def test_merge_pieces_joins_runs_of_one_curvature_and_direction_only():
    def reference(pieces):
        merged = []
        for k, d, u in pieces:
            if merged and merged[-1][0] == k and merged[-1][1] == d:
                merged[-1][2] += u
            else:
                merged.append([k, d, u])
        return merged

    rng = np.random.default_rng(5)
    for _ in range(300):
        pieces = [(float(rng.choice([0.0, 0.5, -0.5])), int(rng.choice([1, -1])), float(rng.uniform(0, 1)))
                  for _ in range(int(rng.integers(0, 25)))]
        assert merge_pieces(pieces) == reference(pieces)
    assert len(merge_pieces([(math.nan, 1, 1.0), (math.nan, 1, 1.0)])) == 2  # NaN equals nothing, as before


@pytest.mark.parametrize("args, field", [
    ((math.nan, 1, 1.0), "segment.curvature"), ((1e9, 1, 1.0), "segment.curvature"),
    ((0.0, True, 1.0), "segment.direction"), ((0.0, 0, 1.0), "segment.direction"),
    ((0.0, 2, 1.0), "segment.direction"), ((0.0, 1, -1.0), "segment.length"),
    ((0.0, 1, math.inf), "segment.length"), ((0.0, 1.0, 1.0), "segment.direction"),
])
def test_the_segment_fast_path_refuses_what_the_general_checks_refuse(args, field):
    with pytest.raises(PathError) as info:
        Segment(*args)
    assert info.value.field == field


def test_the_segment_fast_path_keeps_values_as_given_and_converts_the_rest_as_before():
    seg = Segment(-0.25, -1, 2.5)
    assert (seg.curvature, seg.direction, seg.length) == (-0.25, -1, 2.5)
    other = Segment(np.float64(0.5), np.int64(1), 3)
    assert (type(other.curvature), type(other.direction), type(other.length)) == (float, int, float)


def test_wrap_angle_of_a_float_is_the_general_formula():
    for a in np.linspace(-20.0, 20.0, 401).tolist() + [math.pi, -math.pi, 0.0]:
        assert wrap_angle(a) == (float(a) + math.pi) % (2.0 * math.pi) - math.pi
        assert wrap_angle(np.float64(a)) == wrap_angle(a)


# ------------------------------------------------------------------ the shot screen


RES = 0.1
STEP = 0.05
CLEARANCE = 0.1


def _hall() -> OccupancyGrid:
    """A 16 m x 10 m walled hall with three blocks in it."""
    v = np.zeros((100, 160), np.int8)
    v[:3, :] = v[-3:, :] = 100
    v[:, :3] = v[:, -3:] = 100
    v[20:60, 40:50] = 100
    v[50:80, 90:96] = 100
    v[30:38, 120:150] = 100
    return OccupancyGrid(v, RES)


def _vehicle() -> Vehicle:
    return Vehicle("tug", Tractor(Body(0.8, 0.3, 0.7), 0.3, 1.0), (Trailer(1.0, math.radians(80),
                                                                            Body(0.3, 0.6, 0.7), 0.0),))


def _screen(grid, radius):
    q = SimpleNamespace(vehicle=_vehicle(), grid=grid, step=STEP, obstacle_clearance=np.array([CLEARANCE, 0.1]))
    return ShotScreen.for_query(q, radius)


def _closest_node(grid, path: TractorPath) -> float:
    """The tractor body's least exact distance to the obstacles at the nodes a shot's check reads (m)."""
    body = _vehicle().bodies[0]
    p = path.nodes(STEP).poses[1:]
    centres = p[:, :2] + body.center_offset * np.stack([np.cos(p[:, 2]), np.sin(p[:, 2])], -1)
    return float(ObstacleWorld.of(grid).distance_within(centres, p[:, 2], body.half_length, body.half_width,
                                                        1.0).min())


@pytest.mark.parametrize("reverse", [False, True])
def test_the_shot_screen_refuses_only_curves_whose_body_comes_within_the_clearance(reverse):
    grid, radius = _hall(), 1.5
    screen = _screen(grid, radius)
    metric, plain = CurveMetric(radius, reverse, screen), CurveMetric(radius, reverse)
    rng = np.random.default_rng(11 + reverse)
    refused = passed = 0
    while refused < 12 or passed < 6:
        a, b = (Pose(float(rng.uniform(1.0, 15.0)), float(rng.uniform(1.0, 9.0)), float(rng.uniform(-3, 3)))
                for _ in range(2))
        segs = plain.segments(a, b)
        if not segs:
            continue
        screened = metric.segments(a, b)
        if screened:
            assert screened == segs  # a curve the screen lets through is recovered as without it
            passed += 1
        else:
            assert _closest_node(grid, TractorPath(a, segs)) < CLEARANCE
            refused += 1


def test_the_screen_lets_a_clear_curve_through_and_stops_one_through_a_block():
    grid = _hall()
    metric = CurveMetric(1.5, False, _screen(grid, 1.5))
    assert metric.segments(Pose(2.0, 8.85, 0.0), Pose(14.0, 8.85, 0.0))  # between a block and the wall
    assert metric.segments(Pose(2.0, 4.0, 0.0), Pose(7.0, 4.0, 0.0)) == ()  # through the first block


# ------------------------------------------------------------------ the rollout's checks (this round)


def _boxes_near_the_blocks(rng, n):
    """``n`` box poses around the hall's blocks and walls, some overlapping them, some outside the map."""
    centres = np.column_stack([rng.uniform(-0.5, 16.5, n), rng.uniform(-0.5, 10.5, n)])
    return centres, rng.uniform(-math.pi, math.pi, n)


def test_box_distances_with_a_size_and_reach_per_box_are_those_of_one_size_at_a_time_and_fcl_below_the_reach():
    """distance_within with per-box sizes (every unit of a chain in one call) gives each box what a call for its
    size alone gives, and fcl's distance wherever that is below the box's reach, for one box as for many."""
    world = ObstacleWorld.of(_hall())
    rng = np.random.default_rng(23)
    sizes = np.array([[0.8, 0.3], [0.3, 0.6], [2.5, 1.25]])
    reaches = np.array([0.15, 0.4, 1.0])
    checked = 0
    for n in (1, 2, 5, 40, 300):
        centres, yaws = _boxes_near_the_blocks(rng, n)
        unit = rng.integers(0, len(sizes), n)
        got = world.distance_within(centres, yaws, sizes[unit, 0], sizes[unit, 1], reaches[unit])
        for u, (hl, hw) in enumerate(sizes):
            rows = np.flatnonzero(unit == u)
            if not rows.size:
                continue
            alone = world.distance_within(centres[rows], yaws[rows], hl, hw, reaches[u])
            assert np.array_equal(np.minimum(got[rows], reaches[u]), np.minimum(alone, reaches[u]))
            exact = world.distance(centres[rows], yaws[rows], hl, hw, signed=False).distance
            below = exact < reaches[u] - 1e-9
            assert np.allclose(got[rows][below], exact[below], rtol=0.0, atol=1e-9)
            assert np.all(got[rows][~below] >= reaches[u] - 1e-9)
            checked += int(below.sum())
    assert checked > 100  # the comparison saw boxes near obstacles, overlapping ones (0) among them


def test_step_pieces_are_merge_pieces_to_the_bit():
    """The steered primitives' pieces, built row by row from runs, are merge_pieces' of the steps one by one."""
    rng = np.random.default_rng(5)
    for trial in range(400):
        K = int(rng.integers(1, 90))
        if trial % 3 == 0:
            row = rng.normal(size=K)  # the law moves the curvature at every step
        else:
            row = rng.choice([0.25, -0.25, 0.1, math.nan, 0.1 + 1e-12], K)  # clipped runs, and a NaN
        h = float(rng.uniform(0.005, 0.2))
        expected = tuple(tuple(p) for p in merge_pieces((k, -1, h) for k in row.tolist()))
        assert repr(step_pieces(row[None], h)[0]) == repr(expected)
    assert step_pieces(np.zeros((0, 5)), 0.1) == []


def _yard() -> OccupancyGrid:
    """A 60 m x 40 m walled yard with blocks, for a long chain."""
    v = np.zeros((400, 600), np.int8)
    v[:3, :] = v[-3:, :] = 100
    v[:, :3] = v[:, -3:] = 100
    v[100:260, 150:170] = 100
    v[250:330, 380:460] = 100
    return OccupancyGrid(v, RES)


@pytest.mark.parametrize("where", ["hall", "yard"])
def test_the_circle_bounds_decide_as_a_lookup_of_every_circle_would(where):
    """Skipping the circles the body centre's value clears leaves every unit's decision as looking them all up
    gives: the bound's sign (clear or not) and certain contact, node by node, on poses near obstacles."""
    grid, vehicle = (_hall(), _vehicle()) if where == "hall" else (_yard(), load_vehicle("semitrailer"))
    model = chain_model(vehicle, grid.resolution)
    rng = np.random.default_rng(7)
    n = 4000
    w, h = grid.width_m, grid.height_m
    tractor = np.column_stack([rng.uniform(0.5, w - 0.5, n), rng.uniform(0.5, h - 0.5, n), rng.uniform(-3.2, 3.2, n)])
    poses = unit_poses(vehicle, tractor, rng.uniform(-1.2, 1.2, (n, vehicle.n_trailers))).reshape(
        40, 100, vehicle.n_units, 3)
    margin = np.linspace(0.12, 0.2, vehicle.n_units)
    centres = poses[..., :2] + model.centre_offset[:, None] * np.stack([np.cos(poses[..., 2]),
                                                                         np.sin(poses[..., 2])], -1)
    bound, certain = _circle_bounds(model, grid, poses, centres, margin)
    diag = grid.resolution * math.sqrt(2.0)
    centre_field = grid.distance_at(centres)
    skipped = 0
    for u in range(vehicle.n_units):
        lo, hi = model.unit_slices[u], model.unit_slices[u + 1] if u + 1 < vehicle.n_units else len(model.circle_unit)
        off = model.circle_offset[lo:hi]
        p = poses[..., u, :]
        points = np.stack([p[..., 0, None] + off * np.cos(p[..., 2, None]),
                           p[..., 1, None] + off * np.sin(p[..., 2, None])], -1)
        field = grid.distance_at(points.reshape(-1, 2)).reshape(points.shape[:-1])
        full = (field - (model.circle_radius[lo:hi] + diag + margin[u] + 1e-9)).min(axis=-1)
        touching = (field - 0.5 * grid.resolution + 0.5 * diag < model.circle_inscribed[lo:hi]).any(axis=-1)
        assert np.array_equal(bound[..., u] > 0.0, full > 0.0)
        assert np.array_equal(certain[..., u], touching)
        assert 0 < int((full <= 0.0).sum()) < full.size  # some nodes near the blocks, some clear
        # circles of units the centre leaves open that it clears alone: those the bounds did not look up
        cleared = centre_field[..., u, None] > model.circle_reach[lo:hi] + 2.0 * diag + margin[u] + 2e-9
        skipped += int((cleared & ~cleared.all(axis=-1, keepdims=True)).sum())
    assert skipped > 0
