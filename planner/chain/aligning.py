"""Arriving aligned: a forward law that steers a chain's last trailer onto the goal's axis.

A chain asked to arrive with every joint straight (``PlanRequest.align``) used
to get a straight run-in: the tractor drives straight along the goal's axis and
the trailers settle behind it by themselves, each joint relaxing over about
its tongue length, one after the other. A driver does better: he steers the
*last* trailer onto the axis, turning the tractor past the axis first so that
the carts behind it swing in, then counter-steering so that it comes back onto
the axis as the last cart does. :class:`AlignSteering` is that law, the
forward counterpart of the reverse dock law
(:class:`planner.chain.reversing.ReverseSteering`): forward, the chain is
stable, so the law needs no gain scheduling and no equilibria besides the
straight one.

The law (LQR about the straight chain)
--------------------------------------
The state is the last unit's lateral error ``e`` to the goal's axis (m, left
of the direction of travel positive), its heading error ``psi`` (rad), and the
joint angles ``theta_1..theta_n``; the input is the tractor's curvature
``k0``. Martínez et al. (2008) eqs. (2) and (3, as the absolute yaw rate),
per metre of forward tractor travel, are linearised about the straight chain
on the axis and an LQR gain with Bryson's weights (:class:`AlignWeights`)
feeds the state back, ``k0 = -K x``, clipped at the curvature bound. With the
last trailer on the axis, its heading along it and every joint straight, every
unit is on the axis: the aligned arrival.

:func:`align_run` drives a chain under the law until the tractor reaches the
goal along the axis, as constant-curvature steps that
:func:`planner.chain.kinematics.simulate` replays; :func:`align_length` is how
far ahead of the goal a chain leaving a turn must start for the law to align
it (the steered counterpart of
:func:`planner.sampling.problem.run_in_length`).

Conventions: SI and radians; joint angles ``theta_i = phi_i - phi_(i-1)``,
counter-clockwise positive, as :func:`planner.chain.kinematics.simulate`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from planner.chain.kinematics import joint_rates, simulate
from planner.errors import ConfigError
from planner.model.path import Pose, Segment, TractorPath
from planner.model.vehicle import Vehicle

__all__ = ["AlignRun", "AlignSteering", "AlignWeights", "align_length", "align_run", "aligned_run_in",
           "forward_rates", "settling_distance"]


def forward_rates(vehicle: Vehicle, joints, k0):
    """Joint rates and the last unit's speed and yaw rate per metre of forward tractor travel.

    ``joints`` (..., n) (rad), ``k0`` (...) the tractor's curvature (1/m).
    Martínez et al. (2008) eqs. (2) and (3, as the absolute yaw rate) with
    ``v_0 = +1``. Returns ``(dtheta/ds (..., n), a_n, b_n)``: ``a_n = v_n / v_0``
    and ``b_n = dphi_n / ds``.
    """
    return joint_rates(vehicle, joints, k0, 1.0)


@dataclass(frozen=True)
class AlignWeights:
    """Bryson's weights of the law: the error of each state that costs as much as a full lock.

    ``lateral`` (m) of the last unit to the axis, ``heading`` (rad) of the
    last unit, ``joint`` (rad) of every joint. The defaults settle a chain of
    carts leaving a turn in a shorter distance than a straight run-in, without
    driving the tractor far off the axis.
    """

    lateral: float = 0.2
    heading: float = math.radians(2.0)
    joint: float = math.radians(4.0)

    def __post_init__(self):
        for name in ("lateral", "heading", "joint"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    math.isfinite(value) and value > 0):
                raise ConfigError(f"weights.{name}", value, "must be a number > 0")


@dataclass(frozen=True, eq=False)
class AlignSteering:
    """The forward aligning law of a chain of ``n >= 1`` trailers (m, rad, 1/m); see the module docstring.

    Attributes
    ----------
    gamma : float
        Largest |tractor curvature| (1/m) the law commands.
    gain : ndarray (n + 2,)
        The LQR gain on ``(e, psi, theta_1..theta_n)``.
    """

    gamma: float
    gain: np.ndarray

    @classmethod
    def of(cls, vehicle: Vehicle, gamma: float, weights: AlignWeights | None = None) -> AlignSteering:
        """The law for ``vehicle`` at tractor curvatures up to ``gamma`` (1/m), cached per vehicle and ``gamma``."""
        return _law(vehicle, float(gamma), weights or AlignWeights())

    def curvature(self, lateral: float, heading: float, joints) -> float:
        """The tractor curvature (1/m) that steers the last unit onto the axis.

        ``lateral`` (m) and ``heading`` (rad) are the last unit's errors to the axis, ``joints`` (n,) rad.
        """
        err = np.concatenate([[lateral, heading], np.asarray(joints, float)])
        return float(np.clip(-float(self.gain @ err), -self.gamma, self.gamma))


@functools.lru_cache(maxsize=64)
def _law(vehicle: Vehicle, gamma: float, weights: AlignWeights) -> AlignSteering:
    from scipy.linalg import solve_continuous_are

    n = vehicle.n_trailers
    if n == 0:
        raise ValueError("an aligning law needs a chain with trailers")
    if not (math.isfinite(gamma) and gamma > 0):
        raise ConfigError("gamma", gamma, "must be a curvature > 0 (1/m)")

    def rates(x: np.ndarray, k0: float) -> np.ndarray:
        joint_rates, a_n, b_n = forward_rates(vehicle, x[2:], k0)
        return np.concatenate([[a_n * math.sin(x[1]), b_n], joint_rates])

    eps = 1e-6
    x0 = np.zeros(n + 2)
    A = np.column_stack([(rates(x0 + eps * e, 0.0) - rates(x0 - eps * e, 0.0)) / (2 * eps) for e in np.eye(n + 2)])
    B = ((rates(x0, eps) - rates(x0, -eps)) / (2 * eps))[:, None]
    Q = np.diag(1.0 / np.array([weights.lateral, weights.heading] + [weights.joint] * n) ** 2)
    R = np.array([[1.0 / gamma ** 2]])
    P = solve_continuous_are(A, B, Q, R)
    return AlignSteering(gamma, np.linalg.solve(R, B.T @ P)[0])


def _last_unit(vehicle: Vehicle, x: float, y: float, phi: float, joints: np.ndarray) -> tuple[float, float, float]:
    """The last unit's axle pose behind the tractor pose ``(x, y, phi)`` with ``joints``."""
    for lb, lf, th in zip(vehicle.hitch_offsets, vehicle.tongues, joints):
        hx, hy = x - lb * math.cos(phi), y - lb * math.sin(phi)
        phi = phi + th
        x, y = hx - lf * math.cos(phi), hy - lf * math.sin(phi)
    return x, y, phi


@dataclass(frozen=True)
class AlignRun:
    """What :func:`align_run` drove: the tractor's segments and the chain's end (m, rad).

    ``lateral`` and ``heading`` are the tractor's errors to the goal at the
    end; ``joints`` the joint angles there, as the law's own integration has them.
    """

    segments: tuple[Segment, ...]
    lateral: float
    heading: float
    joints: np.ndarray

    @property
    def worst_joint(self) -> float:
        """The largest |theta_i| at the end (rad)."""
        return float(np.max(np.abs(self.joints))) if self.joints.size else 0.0


def align_run(vehicle: Vehicle, state, goal: Pose, *, gamma: float, step: float, max_length: float,
              law: AlignSteering | None = None) -> AlignRun | None:
    """Drive the chain forward under :class:`AlignSteering` onto the axis of the tractor's ``goal``.

    Parameters
    ----------
    vehicle : Vehicle
    state : array_like (3 + n,)
        ``x, y, phi_0, theta_1..theta_n`` at the start (m, rad).
    goal : Pose
        The tractor's goal; its heading is the axis's direction.
    gamma : float
        Largest |tractor curvature| (1/m).
    step : float
        Length (m) of each constant-curvature step (the last one is shortened
        so that the tractor ends level with the goal along the axis).
    max_length : float
        Give up after this much tractor travel (m).
    law : AlignSteering, optional
        Default ``AlignSteering.of(vehicle, gamma)``.

    Returns
    -------
    AlignRun or None
        None when the tractor does not reach the goal's level within
        ``max_length``, turns away from the goal, or a joint passes its
        limit. Whether the run ends aligned and on the goal is the caller's
        test (``AlignRun`` says how far off it is by the law's integration;
        :func:`simulate` replays the segments to rounding).
    """
    segs: list[Segment] = []
    for k0, length, end in _drive(vehicle, state, goal, gamma, step, max_length, law, stop_at_goal=True):
        if k0 is None:
            return None
        if segs and segs[-1].curvature == k0:
            segs[-1] = Segment(k0, 1, segs[-1].length + length)
        else:
            segs.append(Segment(k0, 1, length))
        if end is not None:
            lateral, heading, _ahead, joints = end
            return AlignRun(tuple(segs), lateral, heading, joints)
    return None


def _drive(vehicle: Vehicle, state, goal: Pose, gamma: float, step: float, max_length: float,
           law: AlignSteering | None, *, stop_at_goal: bool):
    """The law's steps: ``(k0, length, end)``; ``end`` is the tractor's ``(lateral, heading, ahead, joints)``
    after the step where it reached the goal's level (``stop_at_goal``) or after every step (otherwise).
    ``k0`` None: the run failed (a joint past its limit, or the tractor turned away from the goal)."""
    state = np.asarray(state, float)
    law = law or AlignSteering.of(vehicle, gamma)
    limits = np.array([float(t.joint_limit) for t in vehicle.trailers])
    ux, uy = math.cos(goal.yaw), math.sin(goal.yaw)
    x, y, phi = (float(v) for v in state[:3])
    theta = state[3:].copy()
    h = float(step)
    travelled = 0.0
    while travelled <= max_length:
        ahead = (goal.x - x) * ux + (goal.y - y) * uy
        if stop_at_goal and ahead <= 1e-9:
            return
        lx, ly, lphi = _last_unit(vehicle, x, y, phi, theta)
        lateral = -(lx - goal.x) * uy + (ly - goal.y) * ux
        heading = (lphi - goal.yaw + math.pi) % (2.0 * math.pi) - math.pi
        k0 = law.curvature(lateral, heading, theta)
        along = math.cos((phi - goal.yaw + math.pi) % (2.0 * math.pi) - math.pi)
        if along <= 0.1:
            yield None, 0.0, None  # the tractor turned away from the goal: the law cannot bring it level
            return
        length = ahead / along if stop_at_goal and ahead < h * along else h
        theta = _joint_step(vehicle, theta, k0, length)
        if np.any(np.abs(theta) > limits):
            yield None, 0.0, None
            return
        half = 0.5 * length * k0
        chord = length * (math.sin(half) / half if abs(half) > 1e-12 else 1.0)
        x += chord * math.cos(phi + half)
        y += chord * math.sin(phi + half)
        phi += 2.0 * half
        travelled += length
        reached = length < h or not stop_at_goal
        end = None
        if reached:
            end = (-(x - goal.x) * uy + (y - goal.y) * ux, (phi - goal.yaw + math.pi) % (2.0 * math.pi) - math.pi,
                   (goal.x - x) * ux + (goal.y - y) * uy, theta.copy())
        yield k0, length, end
        if reached and stop_at_goal:
            return


def _joint_step(vehicle: Vehicle, theta: np.ndarray, k0: float, h: float) -> np.ndarray:
    """Joint angles after ``h`` m of forward travel at tractor curvature ``k0`` (classical Runge-Kutta)."""
    def f(t):
        return forward_rates(vehicle, t, k0)[0]

    k1 = f(theta)
    k2 = f(theta + 0.5 * h * k1)
    k3 = f(theta + 0.5 * h * k2)
    k4 = f(theta + h * k3)
    return theta + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@functools.lru_cache(maxsize=64)
def align_length(vehicle: Vehicle, gamma: float, tolerance: float, position: float = 0.15,
                 heading: float = math.radians(3.0), turn: float = math.pi / 2) -> float:
    """How far (m) ahead of the goal a chain leaving a turn must start for :func:`align_run` to arrive aligned.

    The chain drives a straight line, then a turn of ``turn`` rad at
    curvature ``gamma`` onto the goal's axis (a typical arrival); the law
    then steers it to goals ever further along the axis. Returns the first
    distance from which every further one ends with every ``|theta_i| <=
    tolerance`` and the tractor within ``position`` (m) and ``heading`` (rad)
    of its goal, or ``inf`` when none within 60 chain lengths does.
    """
    if vehicle.n_trailers == 0:
        return 0.0
    before = TractorPath(Pose(0.0, 0.0, -turn), (Segment(0.0, 1, 2.0 * vehicle.total_length),
                                                  Segment(gamma, 1, turn / gamma)))
    arrival = simulate(vehicle, before, step=0.02)
    state = np.concatenate([arrival.poses[-1, 0], arrival.joint_angles[-1]])
    return settling_distance(vehicle, state, gamma=gamma, tolerance=tolerance, position=position, heading=heading)


def settling_distance(vehicle: Vehicle, state, *, gamma: float, tolerance: float, position: float = 0.15,
                      heading: float = math.radians(3.0), step: float = 0.05,
                      law: AlignSteering | None = None) -> float:
    """How far (m) along its heading the goal of a chain in ``state`` must be for :func:`align_run` to arrive aligned.

    The goal's axis is the tractor's heading line in ``state`` (``x, y,
    phi_0, theta_1..theta_n``); the law drives the chain along it, and a goal
    at distance ``d`` is reached when the tractor comes level with it. Returns
    the first ``d`` from which every further one (for two chain lengths) ends
    with every ``|theta_i| <= tolerance`` and the tractor within ``position``
    (m) and ``heading`` (rad) of its goal, or ``inf`` when none within 60
    chain lengths does.
    """
    state = np.asarray(state, float)
    axis = Pose(float(state[0]) + 1e4 * math.cos(state[2]), float(state[1]) + 1e4 * math.sin(state[2]),
                float(state[2]))
    span = 60.0 * vehicle.total_length
    good_from = math.inf
    for k0, _length, end in _drive(vehicle, state, axis, gamma, step, span, law, stop_at_goal=False):
        if k0 is None or end is None:
            return math.inf
        lateral, err, ahead, joints = end
        distance = 1e4 - ahead
        ok = bool(np.max(np.abs(joints)) <= tolerance) and abs(lateral) <= position and abs(err) <= heading
        if ok and not math.isfinite(good_from):
            good_from = distance
        elif not ok:
            good_from = math.inf
        if math.isfinite(good_from) and distance >= good_from + 2.0 * vehicle.total_length:
            return good_from
    return good_from


def aligned_run_in(vehicle: Vehicle, path: TractorPath, length: float, *, gamma: float, tolerance: float,
                   position: float, heading: float, initial_joint_angles=None, step: float = 0.05) -> TractorPath:
    """``path`` (ending at a pre-goal) with the run-in of ``length`` m that arrives the straighter.

    Stage 1's aligned arrival: the straight run-in along the pre-goal's
    heading, or, where that leaves a joint beyond ``tolerance`` (rad) and the
    law's run (:func:`align_run`, to the same goal ``length`` m ahead) ends
    within it with the tractor within ``position`` (m) and ``heading`` (rad)
    of the goal, the law's run. Only the straight one ends exactly on the goal.
    """
    straight = path.then(Segment(0.0, 1, float(length)))
    if vehicle.n_trailers == 0 or length <= 0:
        return straight
    step = float(step)
    traj = simulate(vehicle, straight, step=step, initial_joint_angles=initial_joint_angles)
    if float(np.max(np.abs(traj.joint_angles[-1]))) <= tolerance:
        return straight
    k_pre = min(int(np.searchsorted(traj.s, path.length - 1e-9)), len(traj.s) - 1)
    state = np.concatenate([traj.poses[k_pre, 0], traj.joint_angles[k_pre]])
    end = path.end_pose()
    goal = Pose(end.x + length * math.cos(end.yaw), end.y + length * math.sin(end.yaw), end.yaw)
    run = align_run(vehicle, state, goal, gamma=gamma, step=step, max_length=2.0 * length + 10.0)
    if run is None or run.worst_joint > 0.9 * tolerance or abs(run.lateral) > 0.9 * position \
            or abs(run.heading) > 0.9 * heading:
        return straight
    return path.then(*run.segments)
