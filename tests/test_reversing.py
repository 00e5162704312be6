"""The reverse steering law for chains of two trailers and more (issue 22, item 1), in the search (item 2, 3).

The law is checked in closed loop with the project's own kinematics as the
plant: every 5 cm the law reads the chain's state as
:func:`planner.chain.kinematics.simulate` left it and picks the tractor's
curvature for the next 5 cm, which ``simulate`` then drives at 1 cm nodes.
The vehicles are defined here (synthetic numbers in the style of the
published ones, not presets): a general 2-trailer (car-like truck with an
off-axle hitch, a dolly, a semitrailer, the LiU research vehicle's layout)
and a chain of three on-axle trailers (the DE-AGT layout: wheelbase 2.396 m,
trailers 2 m).

Stated errors (the acceptance of item 1):

* straight reverse line, starting 0.3 m off it with every joint bent 3°:
  after three chain lengths the last axle stays within 0.01 m of the line and
  every joint within 0.2° of straight;
* circular reverse path at half the law's largest curvature, starting at the
  equilibrium with every joint 2° off: over the second half of the arc the
  last axle stays within 0.02 m of the circle and every joint within 0.5° of
  its equilibrium.
"""

import math

import numpy as np
import pytest

from planner.chain.kinematics import simulate, steady_joint_angles
from planner.chain.reversing import (
    SUBSTEP,
    ReverseLine,
    ReverseSteering,
    clothoid_pieces,
    law_clips,
    reverse_equilibrium,
    reverse_rates,
    reverse_rollout,
)
from planner.check.verification import VerifyOptions, verify
from planner.model.grid import OccupancyGrid
from planner.model.path import Pose, Segment, TractorPath
from planner.model.vehicle import Body, Tractor, Trailer, Vehicle
from planner.pipeline import PlanRequest, PlanStatus, plan
from planner.search.dock import reverse_dock_shot, steered_rollout
from planner.search.rollout import chain_model

PERIOD = 0.05  # m of tractor travel per control period
NODE = 0.01  # simulate's node spacing


def general_two_trailer() -> Vehicle:
    """Car-like truck (lock 0.19 1/m), hitch 1.66 m behind its rear axle, a 3.75 m dolly, a 7.59 m semitrailer."""
    return Vehicle("general-2-trailer", Tractor(Body(5.5, 1.5, 2.5), 1.66, 0.19),
                   (Trailer(3.75, math.radians(80), Body(0.5, 1.0, 2.4), 0.0),
                    Trailer(7.59, math.radians(80), Body(3.0, 3.0, 2.5), 0.0)))


def three_on_axle() -> Vehicle:
    """A tractor (wheelbase 2.396 m, lock 0.3 1/m, hitch on its axle) with three on-axle 2 m trailers."""
    return Vehicle("three-on-axle", Tractor(Body(3.0, 0.6, 1.6), 0.0, 0.3),
                   tuple(Trailer(2.0, math.radians(80), Body(0.3, 0.6, 1.2), 0.0) for _ in range(3)))


VEHICLES = [general_two_trailer, three_on_axle]


def _closed_loop(vehicle, state, line, length):
    """Reverse ``length`` m with the law's line follower, ``simulate`` the plant; the nodes of every period."""
    law = ReverseSteering.of(vehicle, vehicle.tractor.max_curvature)
    pose = Pose(*(float(v) for v in state[:3]))
    joints = np.asarray(state[3:], float)
    span = 0.75 * max(float(vehicle.tongues[-1]), 3.0)
    station = 0.0
    last, angles = [], []
    for _ in range(int(length / PERIOD)):
        traj_last = simulate(vehicle, TractorPath(pose, (Segment(0.0, -1, 1e-9),)), step=NODE,
                             initial_joint_angles=joints).poses[0, -1]
        station, e, heading = line.locate(traj_last[:2], max(0.0, station - PERIOD), 2 * span + 0.2)
        psi = (traj_last[2] + math.pi - heading + math.pi) % (2 * math.pi) - math.pi
        k0 = float(law.track_curvature(joints[None], e, psi, line.curvature_ahead(station, span))[0])
        traj = simulate(vehicle, TractorPath(pose, (Segment(k0, -1, PERIOD),)), step=NODE,
                        initial_joint_angles=joints)
        pose = Pose(*(float(v) for v in traj.poses[-1, 0]))
        joints = traj.joint_angles[-1]
        last.append(traj.poses[-1, -1])
        angles.append(joints)
    return np.array(last), np.array(angles), law


def _chain_behind(vehicle, last_xy, last_yaw, joints):
    """The tractor's state that puts the last axle at ``last_xy`` heading ``last_yaw`` with ``joints``."""
    n = vehicle.n_trailers
    phi = np.empty(n + 1)
    phi[n] = last_yaw
    for i in range(n, 0, -1):
        phi[i - 1] = phi[i] - joints[i - 1]
    x, y = last_xy
    for i in range(n - 1, -1, -1):
        x += vehicle.tongues[i] * math.cos(phi[i + 1]) + vehicle.hitch_offsets[i] * math.cos(phi[i])
        y += vehicle.tongues[i] * math.sin(phi[i + 1]) + vehicle.hitch_offsets[i] * math.sin(phi[i])
    return np.concatenate([[x, y, phi[0]], joints])


@pytest.mark.parametrize("make", VEHICLES)
def test_the_law_holds_a_chain_on_a_straight_reverse_line(make):
    vehicle = make()
    L = vehicle.total_length
    n = vehicle.n_trailers
    bent = np.full(n, math.radians(3.0))
    state = _chain_behind(vehicle, (0.0, 0.3), 0.0, bent)
    line = ReverseLine(np.array([[0.0, 0.0], [-20.0 * L, 0.0]]))  # the last axle travels towards -x
    last, angles, law = _closed_loop(vehicle, state, line, 5.0 * L)
    settled = np.arange(len(last)) * PERIOD >= 3.0 * L
    assert np.abs(last[settled, 1]).max() <= 0.01
    assert np.degrees(np.abs(angles[settled])).max() <= 0.2
    assert np.abs(angles).max() <= vehicle.joint_limits.min()


@pytest.mark.parametrize("make", VEHICLES)
def test_the_law_holds_a_chain_on_a_circular_reverse_path(make):
    vehicle = make()
    law = ReverseSteering.of(vehicle, vehicle.tractor.max_curvature)
    kappa = 0.5 * law.max_curvature
    R = 1.0 / kappa
    eq = reverse_equilibrium(vehicle, kappa)
    assert eq is not None
    joints_eq, _ = eq
    arc = 1.5 * math.pi
    angle = np.linspace(0.0, arc, 800)
    line = ReverseLine(np.stack([R * np.cos(angle), R * np.sin(angle)], axis=1))  # counter-clockwise travel
    # the last axle on the circle travelling counter-clockwise: reversing, it faces clockwise
    state = _chain_behind(vehicle, (R, 0.0), -math.pi / 2, joints_eq + math.radians(2.0))
    last, angles, _ = _closed_loop(vehicle, state, line, 0.95 * arc * R)
    travelled = np.unwrap(np.arctan2(last[:, 1], last[:, 0]))
    second_half = (travelled >= 0.5 * arc) & (travelled <= 0.95 * arc)
    assert second_half.sum() > 20
    assert np.abs(np.hypot(last[second_half, 0], last[second_half, 1]) - R).max() <= 0.02
    assert np.degrees(np.abs(angles[second_half] - joints_eq)).max() <= 0.5


@pytest.mark.parametrize("make", VEHICLES)
def test_reverse_equilibria_are_the_steady_turns_and_stand_still(make):
    vehicle = make()
    for kappa in (-0.05, 0.0, 0.03, 0.08):
        joints, k0 = reverse_equilibrium(vehicle, kappa)
        # the forward-stable steady turn at the same tractor curvature, and no joint moves in reverse
        assert np.allclose(joints, steady_joint_angles(vehicle, k0), atol=1e-12)
        rates, a_n, b_n = reverse_rates(vehicle, joints, k0)
        assert np.abs(rates).max() <= 1e-12
        assert b_n / -a_n == pytest.approx(kappa, abs=1e-12)  # the last unit turns at kappa, travelling backwards


@pytest.mark.parametrize("make", VEHICLES)
def test_the_law_on_a_batch_is_the_law_state_by_state(make):
    vehicle = make()
    law = ReverseSteering.of(vehicle, vehicle.tractor.max_curvature)
    rng_free = np.linspace(-0.2, 0.2, 5 * vehicle.n_trailers).reshape(5, vehicle.n_trailers)
    kappas = np.linspace(-law.max_curvature, law.max_curvature, 5)
    both = law.curvature(rng_free, kappas)
    assert both.tolist() == [float(law.curvature(j, k)) for j, k in zip(rng_free, kappas)]
    assert np.all(np.abs(both) <= law.gamma)


@pytest.mark.parametrize("make", VEHICLES)
def test_steered_primitives_of_long_chains_replay_in_simulate(make):
    vehicle = make()
    gamma = vehicle.tractor.max_curvature
    law = ReverseSteering.of(vehicle, gamma)
    n = vehicle.n_trailers
    starts = np.array([[1.0, 2.0, 0.3] + [0.05 * (-1) ** i for i in range(n)],
                       [0.0, 0.0, -1.0] + [0.0] * n,
                       [5.0, -3.0, 2.0] + [-0.08] * n])
    kts = np.array([law.max_curvature, 0.0, -0.5 * law.max_curvature])
    step, length = 0.025, 2.0
    grid = OccupancyGrid(np.zeros((40, 40), np.int8), 1.0, origin=(-20.0, -20.0, 0.0))
    out, curv = steered_rollout(chain_model(vehicle, 1.0), grid, starts, kts, length, step, gamma)
    tractor, joints, curv_direct = reverse_rollout(vehicle, starts, kts, length, step, gamma)
    assert np.array_equal(curv, curv_direct)
    for p in range(len(starts)):
        path = TractorPath(Pose(*starts[p, :3]), tuple(Segment(float(k), -1, length / curv.shape[1]) for k in curv[p]))
        # the rollout integrates each step in sub-steps of SUBSTEP, as simulate at that node spacing does
        traj = simulate(vehicle, path, step=SUBSTEP, initial_joint_angles=starts[p, 3:])
        assert np.allclose(traj.joint_angles[-1], out.end[p, 3:], atol=1e-9)
        assert np.allclose(traj.poses[-1, 0], out.end[p, :3], atol=1e-9)


@pytest.mark.parametrize("make", VEHICLES)
def test_steered_primitives_end_where_a_fine_replay_puts_the_chain(make):
    """The search's chain (5 cm steps) ends where simulate at 1 mm puts it, not where one coarse step would."""
    vehicle = make()
    gamma = vehicle.tractor.max_curvature
    law = ReverseSteering.of(vehicle, gamma)
    n = vehicle.n_trailers
    starts = np.array([[0.0, 0.0, 0.0] + [0.04] * n, [0.0, 0.0, 0.0] + [-0.03 * (-1) ** i for i in range(n)]])
    kts = np.array([0.6 * law.max_curvature, -0.3 * law.max_curvature])
    step, length = 0.05, 12.0
    tractor, joints, curv = reverse_rollout(vehicle, starts, kts, length, step, gamma)
    for p in range(len(starts)):
        path = TractorPath(Pose(*starts[p, :3]), tuple(Segment(float(k), -1, step) for k in curv[p]))
        fine = simulate(vehicle, path, step=0.001, initial_joint_angles=starts[p, 3:])
        assert np.degrees(np.abs(joints[p, -1] - fine.joint_angles[-1])).max() <= 0.01


# ------------------------------------------------------------------ a steering-rate limit (issue 21's sigma)


def _rate_limited(vehicle: Vehicle, lock_to_lock: float) -> Vehicle:
    t = vehicle.tractor
    return Vehicle(vehicle.name, Tractor(t.body, t.hitch_offset, t.max_curvature, lock_to_lock_time=lock_to_lock),
                   vehicle.trailers)


@pytest.mark.parametrize("make", VEHICLES)
def test_rate_limited_rollouts_keep_the_rate_start_at_curvature0_and_replay_as_clothoids(make):
    vehicle = _rate_limited(make(), 6.0)
    sigma = vehicle.tractor.sharpness_limit(1.5)
    gamma = vehicle.tractor.max_curvature
    law = ReverseSteering.of(vehicle, gamma)
    n = vehicle.n_trailers
    starts = np.array([[0.0, 0.0, 0.0] + [0.05] * n, [1.0, 2.0, 0.5] + [-0.04] * n])
    kts = np.array([law.max_curvature, -law.max_curvature])
    k_start = np.array([-0.5 * gamma, 0.3 * gamma])
    step, length = 0.05, 3.0
    tractor, joints, curv = reverse_rollout(vehicle, starts, kts, length, step, gamma, sharpness=sigma,
                                            curvature0=k_start)
    K = round(length / step)
    assert curv.shape == (2, K + 1)
    assert np.array_equal(curv[:, 0], k_start)
    assert np.all(np.abs(np.diff(curv, axis=1)) <= sigma * step * (1 + 1e-12))
    assert np.any(np.abs(np.diff(curv, axis=1)) >= sigma * step * (1 - 1e-9))  # the limit did bind
    for p in range(2):
        segs = clothoid_pieces(curv[p], step)
        assert all(b.curvature == a.end_curvature for a, b in zip(segs, segs[1:]))  # continuous curvature
        assert any(sg.is_clothoid for sg in segs)
        traj = simulate(vehicle, TractorPath(Pose(*starts[p, :3]), tuple(segs)), step=0.001,
                        initial_joint_angles=starts[p, 3:])
        assert np.abs(traj.poses[-1, 0, :2] - tractor[p, -1, :2]).max() <= 1e-6
        assert np.degrees(np.abs(traj.joint_angles[-1] - joints[p, -1])).max() <= 1e-3
    # the one-trailer law, under the same limit, through steered_rollout
    one = _rate_limited(Vehicle("one", vehicle.tractor, vehicle.trailers[-1:]), 6.0)
    grid = OccupancyGrid(np.zeros((40, 40), np.int8), 1.0, origin=(-20.0, -20.0, 0.0))
    out, curv1 = steered_rollout(chain_model(one, 1.0), grid, starts[:, :4], kts, length, step, gamma,
                                 sharpness=sigma, curvature0=k_start)
    assert curv1.shape == (2, K + 1) and np.array_equal(curv1[:, 0], k_start)
    assert np.all(np.abs(np.diff(curv1, axis=1)) <= sigma * step * (1 + 1e-12))
    for p in range(2):
        traj = simulate(one, TractorPath(Pose(*starts[p, :3]), tuple(clothoid_pieces(curv1[p], step))), step=0.001,
                        initial_joint_angles=starts[p, 3:4])
        assert np.abs(traj.poses[-1, 0, :2] - out.end[p, :2]).max() <= 1e-6
        assert abs(math.degrees(traj.joint_angles[-1, 0] - out.end[p, 3])) <= 1e-3


def test_without_a_rate_limit_the_steering_is_unchanged():
    vehicle = general_two_trailer()
    gamma = vehicle.tractor.max_curvature
    starts = np.array([[0.0, 0.0, 0.0, 0.05, -0.02]])
    kts = np.array([0.01])
    plain = reverse_rollout(vehicle, starts, kts, 2.0, 0.05, gamma)
    named = reverse_rollout(vehicle, starts, kts, 2.0, 0.05, gamma, sharpness=None, curvature0=0.1)
    assert all(np.array_equal(a, b) for a, b in zip(plain, named))


def test_the_dock_shot_backs_a_two_trailer_chain_onto_its_bay_with_a_six_second_steering():
    vehicle = _rate_limited(general_two_trailer(), 6.0)
    sigma = vehicle.tractor.sharpness_limit(1.5)
    dock = Pose(0.0, 0.0, -math.pi / 2)
    state = _chain_behind(vehicle, (1.0, -40.0), -math.pi / 2 + 0.05, np.array([0.03, -0.02]))
    segs = reverse_dock_shot(vehicle, state, dock, gamma=0.19, step=0.05, max_length=80.0, stop_unit=2,
                             sharpness=sigma, curvature0=0.05)
    assert segs is not None and all(s.direction == -1 for s in segs)
    assert segs[0].curvature == 0.05
    assert all(b.curvature == a.end_curvature for a, b in zip(segs, segs[1:]))
    assert max(abs(s.sharpness) for s in segs) <= sigma * (1 + 1e-9)
    traj = simulate(vehicle, TractorPath(Pose(*state[:3]), segs), step=0.0025, initial_joint_angles=state[3:])
    last = traj.poses[-1, -1]
    assert math.hypot(last[0], last[1]) <= 0.10
    assert abs((last[2] - dock.yaw + math.pi) % (2 * math.pi) - math.pi) <= math.radians(2.0)
    assert np.degrees(np.abs(traj.joint_angles[-1])).max() <= 2.0


def test_the_dock_shot_backs_a_two_trailer_chain_onto_its_bay_axis():
    vehicle = general_two_trailer()
    dock = Pose(0.0, 0.0, -math.pi / 2)  # the semitrailer's axle in the bay, facing out (south)
    # the chain 40 m north of the bay, 1 m to the side, bent a little
    state = _chain_behind(vehicle, (1.0, -40.0), -math.pi / 2 + 0.05, np.array([0.03, -0.02]))
    segs = reverse_dock_shot(vehicle, state, dock, gamma=0.19, step=0.05, max_length=80.0, stop_unit=2)
    assert segs is not None and all(s.direction == -1 for s in segs)
    traj = simulate(vehicle, TractorPath(Pose(*state[:3]), segs), step=NODE, initial_joint_angles=state[3:])
    last = traj.poses[-1, -1]
    assert math.hypot(last[0], last[1]) <= 0.10
    assert abs((last[2] - dock.yaw + math.pi) % (2 * math.pi) - math.pi) <= math.radians(2.0)
    assert np.degrees(np.abs(traj.joint_angles[-1])).max() <= 2.0


# ------------------------------------------------------------------ a 2-trailer dock (item 3)

RES = 0.05


def agv_with_two_carts() -> Vehicle:
    """A small tug (0.7 m wide, lock 1/m, hitch 0.3 m behind its axle) towing two carts on 1 m drawbars."""
    return Vehicle("agv-2-carts", Tractor(Body(0.8, 0.3, 0.7), 0.3, 1.0),
                   tuple(Trailer(1.0, math.radians(80), Body(0.3, 0.6, 0.7), 0.0) for _ in range(2)))


def slot_map() -> OccupancyGrid:
    """20 m x 14 m hall, its north wall at y = 12.5 m with a dead-end slot 1.3 m wide and 2.4 m deep at x = 10 m.

    The slot holds the last cart and little more: a chain that drives in
    forwards cannot turn round inside, so a goal with the last cart facing
    out of the slot is reached only by reversing in.
    """
    def cells(m: float) -> int:
        return int(round(m / RES))

    v = np.zeros((280, 400), np.int8)
    v[:4, :] = v[-4:, :] = 100
    v[:, :4] = v[:, -4:] = 100
    v[cells(12.5):, :] = 100
    v[cells(12.5):cells(14.9), cells(9.35):cells(10.65)] = 0
    return OccupancyGrid(v, RES)


SLOT_GOAL = Pose(10.0, 12.9, -math.pi / 2)  # the last cart's axle 0.4 m into the slot, facing out
SLOT_START = Pose(13.0, 9.5, 0.0)
SLOT_JOINTS = (0.02, -0.03)


def _slot_plan():
    request = PlanRequest.from_flat(start=SLOT_START, goal=SLOT_GOAL, goal_unit="last", allow_reverse=True,
                          initial_joint_angles=SLOT_JOINTS, time_limit=300.0, max_iterations=300, max_attempts=1,
                          max_expansions=3000)
    return plan(slot_map(), agv_with_two_carts(), request)


def test_two_carts_reverse_into_a_slot_only_reversing_reaches_and_the_path_reverifies_at_1_cm():
    vehicle, grid = agv_with_two_carts(), slot_map()
    result = _slot_plan()
    assert result.status is PlanStatus.SUCCESS, result.reason
    assert result.statistics.stage == "chain"
    fine = verify(vehicle, grid, result.path, VerifyOptions(step=0.01, initial_joint_angles=SLOT_JOINTS))
    assert fine.passed, fine.summary()
    last = fine.trajectory.poses[-1, -1]
    assert math.hypot(last[0] - SLOT_GOAL.x, last[1] - SLOT_GOAL.y) <= 0.15 + 0.01
    assert abs((last[2] - SLOT_GOAL.yaw + math.pi) % (2 * math.pi) - math.pi) <= math.radians(3.0) + 0.005
    # the last cart first enters the slot (y > 12.5 m) reversing, and the chain ends reversing
    inside = np.flatnonzero(fine.trajectory.poses[:, -1, 1] > 12.5)
    assert inside.size and fine.trajectory.direction[inside[0]] < 0 and result.path.segments[-1].direction < 0


# The same query planned twice: a repetition of the test above (which stays in the default run), whose
# determinism the default run checks elsewhere: plan() in two processes (test_pipeline.py), the chain search
# docking a cart in reverse in two processes (test_chainsearch.py), a search resumed from its counts
# (test_chainsearch.py) and shared tables against fresh ones (test_matrix_cache.py).
@pytest.mark.slow
def test_two_carts_reverse_into_a_slot_the_same_path_twice():
    result = _slot_plan()
    assert result.status is PlanStatus.SUCCESS, result.reason
    # determinism: the same query again gives the same path, bit for bit
    again = _slot_plan()
    assert [(s.curvature, s.direction, s.length) for s in again.path.segments] == \
        [(s.curvature, s.direction, s.length) for s in result.path.segments]


# ------------------------------------------------------------------ the reverse limits in the law (item 2)


def test_the_law_asks_for_no_joint_angle_near_its_jackknife_angle():
    """DE-AGT's first joint jack-knifes at ~35°, inside 0.6 of its 80° stop: the law's clip follows the former."""
    from planner.chain.jackknife import reverse_limits

    vehicle = three_on_axle()
    gamma = vehicle.tractor.max_curvature
    law = ReverseSteering.of(vehicle, gamma)
    limits = reverse_limits(vehicle, gamma).limits
    assert limits[0] < 0.6 * vehicle.trailers[0].joint_limit  # the case: the stop's share would pass it
    assert law_clips(vehicle, gamma)[0] == pytest.approx(0.6 * limits[0])  # the weight of its LQR as well
    assert np.all(np.abs(law.theta_eq) <= 0.6 * limits + 1e-9)


def test_steered_primitives_that_pass_a_reverse_limit_fail():
    from planner.chain.jackknife import reverse_limits

    vehicle = three_on_axle()
    gamma = vehicle.tractor.max_curvature
    limits = reverse_limits(vehicle, gamma).limits
    grid = OccupancyGrid(np.zeros((40, 40), np.int8), 1.0, origin=(-20.0, -20.0, 0.0))
    # the first joint just past its jack-knife angle (inside its stop): nothing brings it back
    starts = np.array([[0.0, 0.0, 0.0, limits[0] + 0.02, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
    assert limits[0] + 0.02 < vehicle.trailers[0].joint_limit
    out, _ = steered_rollout(chain_model(vehicle, 1.0), grid, starts, np.zeros(2), 1.0, 0.05, gamma)
    assert out.ok.tolist() == [False, True]


def test_a_reversing_shot_of_two_trailers_is_judged_on_the_fine_replay():
    """The search accepts a dock shot by its replay: at the search's step that replay misplaces the chain."""
    from types import SimpleNamespace

    from planner.search.dock import shot_replay

    vehicle = three_on_axle()
    dock = Pose(0.0, 0.0, -math.pi / 2)
    state = _chain_behind(vehicle, (0.5, -15.0), -math.pi / 2 + 0.03, np.array([0.02, -0.02, 0.01]))
    segs = reverse_dock_shot(vehicle, state, dock, gamma=0.3, step=0.05, max_length=40.0, stop_unit=3)
    assert segs is not None
    path = TractorPath(Pose(*state[:3]), segs)
    fine = simulate(vehicle, path, step=0.001, initial_joint_angles=state[3:])
    judged = shot_replay(SimpleNamespace(vehicle=vehicle, step=0.05), state, segs)
    assert np.abs(judged.poses[-1] - fine.poses[-1]).max() <= 1e-3
    assert np.all(np.diff(judged.s) <= 0.05 + SUBSTEP + 1e-9) and len(judged.s) <= path.length / 0.05 + 3


def test_a_reversed_chain_is_judged_at_its_goal_where_verifications_replays_end_it():
    """replay_ends: verification's converged replay of the whole path, the one before it, and their limit.

    A search's path is at its goal only when all three ends are (issue 22: a robot's last trailer ended at
    2.97° of a 3° tolerance on the search's replay and 3.02° on verification's): the first is where verify()
    leaves the chain, bit for bit, and every finer replay (a 1 cm re-check halves to 5 mm or 2.5 mm) lies
    between the three.
    """
    from types import SimpleNamespace

    from planner.check import verification
    from planner.search import dock as dock_module
    from planner.search.dock import replay_ends

    assert (dock_module.REPLAY_TOLERANCE, dock_module.FINEST_REPLAY_STEP) == \
        (verification._REPLAY_TOLERANCE, verification._FINEST_REPLAY_STEP)  # the mirror of verify's replay
    vehicle = general_two_trailer()
    state = _chain_behind(vehicle, (3.0, -20.0), -math.pi / 2 + 0.15, np.array([0.1, -0.1]))
    segs = reverse_dock_shot(vehicle, state, Pose(0.0, 0.0, -math.pi / 2), gamma=0.19, step=0.025,
                             max_length=60.0, stop_unit=2)
    assert segs is not None
    path = TractorPath(Pose(*state[:3]), segs)
    q = SimpleNamespace(vehicle=vehicle, step=0.025, start_joints=state[3:])
    poses, joints = replay_ends(q, path)
    assert poses.shape == (3, 3, 3) and joints.shape == (3, 2)
    grid = OccupancyGrid(np.zeros((1200, 1200), np.int8), 0.05, origin=(-30.0, -40.0, 0.0))
    report = verify(vehicle, grid, path, VerifyOptions(initial_joint_angles=tuple(state[3:])))
    assert report.step < 0.025  # verify refined its replay, from the search's step (half a 5 cm cell)
    assert np.array_equal(report.trajectory.poses[-1], poses[0])
    assert np.array_equal(report.trajectory.joint_angles[-1], joints[0])
    lo, hi = poses.min(axis=0), poses.max(axis=0)
    for h in (0.005, 0.0025, 0.001):
        end = simulate(vehicle, path, step=h, initial_joint_angles=state[3:]).poses[-1]
        assert np.all(end >= lo - 1e-9) and np.all(end <= hi + 1e-9), h
    # forward paths and one-trailer chains replay alike at any step: nothing to judge
    assert replay_ends(q, TractorPath(Pose(*state[:3]), (Segment(0.0, 1, 5.0),))) is None
