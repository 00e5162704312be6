"""Reversing plans driven in closed loop (issue 21 item 5 for issue 22's docks): the reverse law holds the planned
last trailer's track, the chain is integrated in the loop, and the driven chain's obstacle clearance is measured."""

import math

import numpy as np
import pytest

from benchmarks import reversing_world as world
from planner.analysis.tracking import TrackingOptions, driven_clearance, track_path
from planner.chain.kinematics import simulate
from planner.chain.trajectory import SpeedLimits, speed_profile
from planner.model.grid import OccupancyGrid
from planner.model.path import Pose, Segment, TractorPath
from planner.model.vehicle import load_vehicle

TOLERANCE = 0.05  # m: every unit within 5 cm of its planned track


def _dock(stem: str, index: int):
    """A query of the reversing world and its known answer (the pull-out driven backwards from its start joints)."""
    for name, _, map_name, vehicle, pullouts in world.query_sets():
        if name == stem:
            return vehicle, world.MAPS[map_name](), world.make_query(vehicle, pullouts[index])
    raise KeyError(stem)


@pytest.mark.parametrize("stem,index", [("docking-yard-2trailer", 0), ("docking-hall-agv-2-carts", 0),
                                        ("docking-hall-2trailer-robot", 2), ("parking-yard-de-agt", 0)])
def test_a_reversing_dock_is_driven_within_5_cm_and_clear(stem, index):
    vehicle, grid, query = _dock(stem, index)
    planned = simulate(vehicle, query.reverse_path, step=0.02, initial_joint_angles=query.start_joints)
    profile = speed_profile(planned, SpeedLimits(), curvature_rate=vehicle.tractor.curvature_rate)
    driven = track_path(vehicle, query.reverse_path, profile, initial_joint_angles=query.start_joints, grid=grid)
    assert driven.closed_loop_reverse
    assert driven.max_deviation <= TOLERANCE, driven.deviation
    assert driven.end_error <= TOLERANCE
    assert not driven.jackknifed
    # each unit's clearance is measured on the driven chain: positive, and what the plan's own chain keeps
    assert driven.clearance is not None and driven.clearance.shape == (vehicle.n_units,)
    assert driven.min_clearance > 0.0
    assert np.all(np.abs(driven.clearance - _clearance(vehicle, grid, planned)) <= TOLERANCE)
    # the driven last unit ends in the bay
    end = driven.chain.poses[-1, -1]
    assert math.hypot(end[0] - query.goal.x, end[1] - query.goal.y) <= TOLERANCE


def _clearance(vehicle, grid, chain):
    return driven_clearance(vehicle, grid, chain)[0]


def test_a_long_reverse_is_held_where_the_passive_chain_jackknifes():
    """60 m of straight reverse behind two 1.1 m carts, the drive starting a degree off the plan's straight chain:
    passive (the tractor on its own path, the carts behind it) the degree grows as exp(s / L) into a jack-knife;
    the law holding the last cart's planned track brings every unit back onto its track."""
    vehicle = load_vehicle("agv-2-carts")
    path = TractorPath(Pose(0.0, 0.0, 0.0), (Segment(0.0, -1, 60.0),))
    straight = simulate(vehicle, path, step=0.02)
    bent = (math.radians(1.0), 0.0)
    held = track_path(vehicle, path, initial_joint_angles=bent, planned=straight)
    assert held.closed_loop_reverse and not held.jackknifed
    # the start is off the plan: the recovery strays a few centimetres (1 deg at the first joint puts the last
    # cart 3.5 cm aside within a tongue), then every unit is back on its track and the chain straight
    assert held.max_deviation <= 2 * TOLERANCE, held.deviation
    end = held.chain.poses[-1, -1, :2]
    assert np.hypot(*(end - straight.poses[-1, -1, :2])) <= 0.01
    assert np.max(np.abs(held.chain.joint_angles[-1])) <= math.radians(0.1)
    passive = simulate(vehicle, path, step=0.02, initial_joint_angles=bent)
    assert np.max(np.abs(passive.joint_angles)) > vehicle.joint_limits[0]


def test_without_a_map_there_is_no_clearance_and_forward_drives_are_passive():
    vehicle = load_vehicle("agv-2-carts")
    path = TractorPath(Pose(0.0, 0.0, 0.0), (Segment(0.0, 1, 5.0), Segment(0.3, 1, 3.0)))
    driven = track_path(vehicle, path, options=TrackingOptions())
    assert not driven.closed_loop_reverse and driven.clearance is None and driven.min_clearance == math.inf
    grid = OccupancyGrid(np.zeros((100, 200), np.int8), 0.1, (-5.0, -5.0, 0.0))
    with_map = track_path(vehicle, path, options=TrackingOptions(), grid=grid)
    np.testing.assert_array_equal(with_map.deviation, driven.deviation)
    assert with_map.clearance is not None and np.all(with_map.clearance > 0)
