"""Docking: the trailer-steering laws, the reverse shot that steers the last trailer onto its goal,
the steered reverse primitives, set-up poses in front of a dock, and the shunt that brings a docked
chain's tractor square to its bay.

A passive trailer is unstable in reverse, so everything here that reverses a chain steers its last
trailer and lets the tractor's curvature follow: a one-trailer chain by :class:`TrailerSteering`,
a chain of two trailers and more by :class:`planner.chain.reversing.ReverseSteering` (the LQR about
the chain's reverse equilibria, which covers one trailer too; the one-trailer law stays: with the
LQR in its place the one-trailer docking benchmark docked fewer semitrailer yard bays, measured twice
in issue 22).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from planner.chain.jackknife import reverse_limits
from planner.chain.kinematics import ChainTrajectory, simulate
from planner.chain.reversing import (
    SUBSTEP,
    ReverseLine,
    ReverseSteering,
    ReverseStepper,
    clothoid_pieces,
    first_joint_step,
    rate_limited,
    reverse_rollout,
    reverse_track,
    scalar_first_joint_step,
)
from planner.model.grid import OccupancyGrid
from planner.model.path import Pose, Segment, TractorPath
from planner.model.vehicle import Vehicle

from .options import SearchOptions, SearchResult, SearchStatus, _Query, _Tally
from .rollout import ChainModel, RolloutResult, _drives_clear, _judged, unit_poses

__all__ = [
    "TrailerSteering",
    "max_trailer_curvature",
    "replay_ends",
    "reverse_dock_shot",
    "setup_poses",
    "shot_replay",
    "shunt",
    "steered_rollout",
    "straight_chain_tractor_pose",
    "trailer_steering",
]


def straight_chain_tractor_pose(vehicle: Vehicle, unit: int, pose: Pose) -> Pose:
    """The tractor pose that puts ``unit``'s axle at ``pose`` with every joint straight."""
    ahead = float(np.sum(vehicle.hitch_offsets[:unit] + vehicle.tongues[:unit]))
    return Pose(pose.x + ahead * math.cos(pose.yaw), pose.y + ahead * math.sin(pose.yaw), pose.yaw)


def setup_poses(vehicle: Vehicle, unit: int, pose: Pose, fractions) -> list[Pose]:
    """Tractor poses from which a driver reverses a chain into a bay: pulled past it, straight, square to it.

    ``pose`` is unit ``unit``'s goal in the bay, heading out of it. For each
    ``(depth, offset)`` in ``fractions`` (fractions of the vehicle's length
    L), the tractor stands ``depth L`` further out than the straight chain's
    tractor at the goal and ``offset L`` to either side, heading away from
    the bay's axis: the two poses (m, rad) per pair, left side first.

    Examples
    --------
    >>> from planner.model.vehicle import load_vehicle
    >>> [(round(p.x, 2), round(p.y, 2)) for p in setup_poses(load_vehicle("semitrailer"), 1,
    ...                                                       Pose(41.0, 45.4, -math.pi / 2), [(0.25, 0.6)])]
    [(50.9, 33.88), (31.1, 33.88)]
    """
    L = vehicle.total_length
    at = straight_chain_tractor_pose(vehicle, unit, pose)
    ca, sa = math.cos(pose.yaw), math.sin(pose.yaw)
    out = []
    for depth, offset in fractions:
        for side in (1.0, -1.0):
            out.append(Pose(at.x + depth * L * ca - side * offset * L * sa,
                            at.y + depth * L * sa + side * offset * L * ca,
                            float(_wrap(pose.yaw + side * math.pi / 2))))
    return out


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


# ------------------------------------------------------- trailer-steering law


@dataclass(frozen=True)
class TrailerSteering:
    """The trailer-steering law of a one-trailer chain in reverse (m, rad, 1/m).

    The reversing trailer behaves like a car driven backwards whose steering
    is the joint angle: its curvature is tan(theta) / L_1f, so a wanted
    trailer curvature kappa_t asks for ``theta_ref = atan(kappa_t L_1f)``,
    clipped to ``clip``. Martínez et al. (2008) eq. (3), as the absolute yaw
    rate, in reverse, ``dtheta/ds = (sin theta + gamma_0 L_0b cos theta) / L_1f + gamma_0``,
    is solved for the gamma_0 that gives ``dtheta/ds = -g (theta - theta_ref)``
    with g = ``gain``, then clipped to |gamma_0| <= ``gamma``. One law for
    :func:`reverse_dock_shot` and :func:`steered_rollout`, so that a dock
    shot and a steered primitive steer alike.
    """

    lb: float  # L_0b, the tractor's hitch offset (m)
    lf: float  # L_1f, the trailer's tongue (m)
    clip: float  # largest |theta_ref| (rad)
    gain: float  # g (1/m)
    gamma: float  # largest |gamma_0| (1/m)

    @classmethod
    def of(cls, vehicle: Vehicle, gamma: float, clip: float | None = None) -> TrailerSteering:
        """The law for ``vehicle``'s first trailer: ``clip`` by default 0.6 of its joint limit, at most 40°;
        the gain 4 / (0.75 max(L_1f, 3 m)), a critically damped joint over about a tongue length."""
        lf = float(vehicle.tongues[0])
        if clip is None:
            clip = _default_clip(vehicle)
        return cls(float(vehicle.hitch_offsets[0]), lf, clip, 4.0 / (0.75 * max(lf, 3.0)), gamma)

    def reference(self, kappa_t):
        """The joint angle (rad) that holds trailer curvature ``kappa_t`` (1/m), clipped."""
        return np.clip(np.arctan(np.asarray(kappa_t) * self.lf), -self.clip, self.clip)

    def curvature(self, theta, theta_ref):
        """The tractor curvature (1/m) that drives joint angle ``theta`` towards ``theta_ref`` (scalars or arrays)."""
        denom = 1.0 + self.lb * np.cos(theta) / self.lf
        k0 = (-self.gain * (theta - theta_ref) - np.sin(theta) / self.lf) / np.where(np.abs(denom) > 1e-9, denom,
                                                                                      1.0)
        return np.clip(k0, -self.gamma, self.gamma)

    def scalar_reference(self, kappa_t: float) -> float:
        """:meth:`reference` for one float, in ``math``: the dock shot's loop calls it every step."""
        return min(max(math.atan(kappa_t * self.lf), -self.clip), self.clip)

    def scalar_curvature(self, theta: float, theta_ref: float) -> float:
        """:meth:`curvature` for one float, in ``math``, with the same operations in the same order."""
        denom = 1.0 + self.lb * math.cos(theta) / self.lf
        k0 = (-self.gain * (theta - theta_ref) - math.sin(theta) / self.lf) / (denom if abs(denom) > 1e-9 else 1.0)
        return min(max(k0, -self.gamma), self.gamma)


def _default_clip(vehicle: Vehicle) -> float:
    return min(0.6 * float(vehicle.trailers[0].joint_limit), math.radians(40.0))


def trailer_steering(vehicle: Vehicle, theta, kappa_t, gamma: float, *, clip: float | None = None):
    """Tractor curvature (1/m) that steers a one-trailer chain's trailer at curvature ``kappa_t`` in reverse.

    :class:`TrailerSteering` for ``vehicle`` at joint angle ``theta`` (rad);
    ``clip`` (rad) defaults to 0.6 of the joint limit, at most 40°. Works on
    scalars and arrays alike.
    """
    law = TrailerSteering.of(vehicle, gamma, clip)
    return law.curvature(theta, law.reference(kappa_t))


def max_trailer_curvature(vehicle: Vehicle, gamma: float | None = None) -> float:
    """The largest |kappa_t| (1/m) the reverse law can hold: tan(clip) / L_1f for one trailer.

    For two trailers and more, :attr:`ReverseSteering.max_curvature` at
    tractor curvatures up to ``gamma`` (1/m; default the tractor's lock,
    at most 1 / the shortest tongue).
    """
    if vehicle.n_trailers == 1:
        return math.tan(_default_clip(vehicle)) / float(vehicle.tongues[0])
    return ReverseSteering.of(vehicle, _law_gamma(vehicle, gamma)).max_curvature


def _law_gamma(vehicle: Vehicle, gamma: float | None) -> float:
    if gamma is not None:
        return float(gamma)
    return min(float(vehicle.tractor.max_curvature), 1.0 / float(np.min(vehicle.tongues)))


# ------------------------------------------------------------- docking shot


def reverse_dock_shot(vehicle: Vehicle, state: np.ndarray, trailer_goal: Pose, *, gamma: float, step: float,
                      max_length: float, lookahead: float | None = None, stop_unit: int = 1,
                      sharpness: float | None = None, curvature0: float = 0.0) -> tuple[Segment, ...] | None:
    """Reverse a one-trailer chain onto the line of ``trailer_goal`` by steering the trailer.

    The passive trailer is unstable in reverse, so an open-loop tractor curve
    from a slightly bent chain misses a dock. Here the trailer is steered
    instead, as a car driven backwards. A critically damped line follower,
    ``kappa_t = -(w^2 e + 2 w sin psi)`` with the trailer's lateral error e
    and heading error psi to the goal line and w = 1 / ``lookahead``
    (default 0.75 max(L_1f, 3 m)), gives the trailer a curvature, and
    :class:`TrailerSteering` the tractor curvature that holds it (clipped to
    |gamma_0| <= ``gamma``). It stops when unit ``stop_unit`` (0 the tractor,
    1 the trailer) reaches its goal along the line.

    Each step is a constant-curvature tractor segment of length ``step``,
    integrated exactly (constant coefficients), so :func:`simulate` replays
    the returned segments as the controller saw them. Returns the segments,
    or None when it does not reach the goal within ``max_length`` m.

    A chain of two trailers and more steers its last trailer onto the line
    with :func:`planner.chain.reversing.reverse_track` (``trailer_goal`` the
    last trailer's pose, ``stop_unit`` any unit, ``lookahead`` the span of
    the line's curvature feedforward); it gives up where a joint passes its limit.

    With ``sharpness`` (sigma, 1/m^2) the law's command passes a rate
    limiter, ``|dk| <= sharpness * step`` per step from ``curvature0``
    (1/m), the chain is integrated along the curvature reached, and the
    segments are clothoids (``Segment.curvature_end``), continuous in
    curvature; None keeps the arcs above.
    """
    if vehicle.n_trailers == 0:
        return None
    if vehicle.n_trailers > 1:
        return _chain_dock_shot(vehicle, state, trailer_goal, gamma=gamma, step=step, max_length=max_length,
                                lookahead=lookahead, stop_unit=stop_unit, sharpness=sharpness,
                                curvature0=curvature0)
    lb, lf = float(vehicle.hitch_offsets[0]), float(vehicle.tongues[0])
    limit = float(vehicle.trailers[0].joint_limit)
    law = TrailerSteering.of(vehicle, gamma, min(0.6 * limit, math.radians(40.0)))
    if sharpness is not None:
        return _limited_dock_shot(vehicle, state, trailer_goal, law, step=step, max_length=max_length,
                                  lookahead=lookahead, stop_unit=stop_unit, sharpness=sharpness,
                                  curvature0=curvature0)
    line = _DockLine.of(trailer_goal, lb, lf, stop_unit, lookahead)
    x, y, phi, theta = (float(v) for v in state[:4])
    pieces: list[list[float]] = []  # [curvature, length]: Segments once, at the end (each one validates itself)
    h = float(step)
    for _ in range(int(max_length / h) + 1):
        kappa_t = line.command(x, y, phi, theta, h)
        if kappa_t is None:
            return tuple(Segment(k, -1, length) for k, length in pieces) if pieces else None
        k0 = law.scalar_curvature(theta, law.scalar_reference(kappa_t))
        theta = scalar_first_joint_step(theta, k0, h, lb, lf)
        if abs(theta) > limit:
            return None
        dth = -k0 * h
        half = 0.5 * dth
        chord = -h * (math.sin(half) / half if abs(half) > 1e-12 else 1.0)
        x += chord * math.cos(phi + half)
        y += chord * math.sin(phi + half)
        phi += dth
        if pieces and pieces[-1][0] == k0:
            pieces[-1][1] += h
        else:
            pieces.append([k0, h])
    return None


@dataclass(frozen=True)
class _DockLine:
    """The bay's axis a one-trailer dock shot backs the trailer along, and the trailer-curvature command there.

    The trailer is steered as a car driven backwards along the line (``e' = sin(psi)``, ``psi' = kappa_t``,
    critically damped at ``omega``); the shot ends where the stopping unit's axle reaches the point it has when the
    chain stands straight at the goal (``sx, sy``).
    """

    lb: float
    lf: float
    stop_unit: int
    omega: float
    ux: float
    uy: float
    gx: float
    gy: float
    sx: float
    sy: float

    @classmethod
    def of(cls, trailer_goal: Pose, lb: float, lf: float, stop_unit: int, lookahead: float | None) -> _DockLine:
        ux, uy = -math.cos(trailer_goal.yaw), -math.sin(trailer_goal.yaw)  # travel while reversing
        gx, gy = trailer_goal.x, trailer_goal.y
        # where the stopping unit's axle is on the line when the chain is straight at the goal
        ahead = lb + lf if stop_unit == 0 else 0.0
        return cls(lb, lf, stop_unit, 1.0 / (lookahead or 0.75 * max(lf, 3.0)), ux, uy, gx, gy,
                   gx - ahead * ux, gy - ahead * uy)

    def command(self, x: float, y: float, phi: float, theta: float, h: float) -> float | None:
        """The trailer curvature (1/m) to steer from tractor pose ``x, y, phi`` and joint ``theta``; None: arrived."""
        ux, uy, gx, gy, omega = self.ux, self.uy, self.gx, self.gy, self.omega
        phi1 = phi + theta
        hx, hy = x - self.lb * math.cos(phi), y - self.lb * math.sin(phi)
        px, py = hx - self.lf * math.cos(phi1), hy - self.lf * math.sin(phi1)
        qx, qy = (x, y) if self.stop_unit == 0 else (px, py)
        if (self.sx - qx) * ux + (self.sy - qy) * uy <= 0.5 * h:
            return None
        e = ux * (py - gy) - uy * (px - gx)
        psi = (phi1 + math.pi - math.atan2(uy, ux) + math.pi) % (2.0 * math.pi) - math.pi
        return -(omega * omega * e + 2.0 * omega * math.sin(psi))


def _limited_dock_shot(vehicle: Vehicle, state: np.ndarray, trailer_goal: Pose, law: TrailerSteering, *,
                       step: float, max_length: float, lookahead: float | None, stop_unit: int, sharpness: float,
                       curvature0: float) -> tuple[Segment, ...] | None:
    """:func:`reverse_dock_shot` of a one-trailer chain under a steering-rate limit: clothoid steps."""
    lb, lf = law.lb, law.lf
    limit = float(vehicle.trailers[0].joint_limit)
    line = _DockLine.of(trailer_goal, lb, lf, stop_unit, lookahead)
    stepper = ReverseStepper(vehicle, 1, float(step))
    x, y, phi, theta = (float(v) for v in state[:4])
    nodes = [float(curvature0)]
    h = float(step)
    for _ in range(int(max_length / h) + 1):
        kappa_t = line.command(x, y, phi, theta, h)
        if kappa_t is None:
            return tuple(clothoid_pieces(nodes, h)) if len(nodes) > 1 else None
        k1 = float(rate_limited(float(law.curvature(theta, law.reference(kappa_t))), nodes[-1], sharpness, h))
        k_start = np.array([nodes[-1]])
        theta = float(stepper.joints(np.array([[theta]]), k_start, np.array([k1]))[0, 0])
        if abs(theta) > limit:
            return None
        xs, ys, ps = stepper.tractor(np.array([x]), np.array([y]), np.array([phi]), k_start, np.array([k1]))
        x, y, phi = float(xs[0]), float(ys[0]), float(ps[0])
        nodes.append(k1)
    return None


def _chain_dock_shot(vehicle: Vehicle, state: np.ndarray, last_goal: Pose, *, gamma: float, step: float,
                     max_length: float, lookahead: float | None, stop_unit: int, sharpness: float | None = None,
                     curvature0: float = 0.0) -> tuple[Segment, ...] | None:
    """:func:`reverse_dock_shot` for two trailers and more: the last trailer tracks the bay's axis in reverse."""
    travel = last_goal.yaw + math.pi
    line = ReverseLine.through(last_goal.x, last_goal.y, travel, max(max_length, step))
    track = reverse_track(vehicle, state, line, gamma=gamma, step=step, max_length=max_length,
                          lookahead=lookahead, stop_unit=stop_unit, law=ReverseSteering.of(vehicle, gamma, sharpness),
                          limits=reverse_limits(vehicle, gamma).limits, sharpness=sharpness, curvature0=curvature0)
    if not track.reached or not track.curvature.size:
        return None
    return tuple(track.segments())


# ---------------------------------------------------- steered reverse primitives


def steered_rollout(model: ChainModel, grid: OccupancyGrid, states: np.ndarray, kappa_t: np.ndarray,
                    length: float, step: float, gamma: float, *, world=None, obstacle_margin=0.0,
                    joint_margin: float = 0.0, unit_clearance: float = 0.0,
                    check_every: int = 1, required_clearance=None,
                    recheck: Callable[[np.ndarray], np.ndarray] | None = None, sharpness: float | None = None,
                    curvature0=0.0) -> tuple[RolloutResult, np.ndarray]:
    """Reverse primitives that steer the last trailer at curvatures ``kappa_t`` (P,) (1/m).

    One trailer: :class:`TrailerSteering`; two and more:
    :func:`planner.chain.reversing.reverse_rollout` (:class:`ReverseSteering`),
    integrated alike, joint by joint as :func:`simulate` does.

    Each of the ``K = ceil(length / step)`` steps drives the tractor at the
    constant curvature the feedback law gives at the step's start, so the
    primitive is K constant-curvature segments. For one trailer the joint
    angle over a step is the exact solution for constant coefficients (the
    Magnus step of :func:`planner.chain.kinematics.magnus_steps` with a = -1,
    b = -gamma_0), so :func:`planner.chain.kinematics.simulate` replays the
    segments to rounding; behind a second trailer the coefficients vary over
    the step and it is integrated in sub-steps of
    :data:`planner.chain.reversing.SUBSTEP`, where ``simulate`` at that node
    spacing agrees to rounding (and a coarser replay does not, by the
    reverse chain's amplification). Sequential over steps, vectorised over the ``P`` primitives. The
    parameters after ``gamma`` are those of :func:`planner.search.rollout.rollout`.

    With ``sharpness`` (sigma, 1/m^2) the law's command passes a rate
    limiter, ``|dk| <= sharpness * h`` per step starting from ``curvature0``
    (float or (P,), 1/m); each step is then a clothoid from the curvature
    reached to the next, integrated in sub-steps
    (:func:`planner.chain.reversing.reverse_chain_step`), and the curvatures
    returned are those at the K + 1 nodes
    (:func:`planner.chain.reversing.clothoid_pieces` makes the segments).

    Returns the :class:`~planner.search.rollout.RolloutResult` and the tractor
    curvatures (P, K), or (P, K + 1) at the nodes with ``sharpness``.
    """
    vehicle = model.vehicle
    if vehicle.n_trailers == 0:
        raise ValueError("steered_rollout needs a chain with trailers")
    if vehicle.n_trailers > 1:
        tractor_n, joints_n, curv_n = reverse_rollout(vehicle, states, kappa_t, length, step, gamma,
                                                      sharpness=sharpness, curvature0=curvature0)
        judged = _judged(model, grid, world, vehicle, tractor_n, joints_n, obstacle_margin=obstacle_margin,
                         joint_margin=joint_margin, unit_clearance=unit_clearance, check_every=check_every,
                         required_clearance=required_clearance, recheck=recheck)
        return _within_reverse_limits(judged, joints_n, reverse_limits(vehicle, gamma).limits), curv_n
    states = np.asarray(states, float)
    P = states.shape[0]
    K = max(1, math.ceil(length / step - 1e-9))
    h = length / K
    lb, lf = float(vehicle.hitch_offsets[0]), float(vehicle.tongues[0])
    tractor = np.empty((P, K + 1, 3))
    joints = np.empty((P, K + 1, 1))
    tractor[:, 0] = states[:, :3]
    theta = states[:, 3].copy()
    joints[:, 0, 0] = theta
    law = TrailerSteering.of(vehicle, gamma)
    theta_ref = law.reference(np.asarray(kappa_t, float))
    if sharpness is not None:
        stepper = ReverseStepper(vehicle, P, h)
        curv = np.empty((P, K + 1))
        curv[:, 0] = np.broadcast_to(np.asarray(curvature0, float), (P,))
        x, y, phi = (tractor[:, 0, i].copy() for i in range(3))
        for k in range(K):
            k1 = rate_limited(law.curvature(theta, theta_ref), curv[:, k], sharpness, h)
            curv[:, k + 1] = k1
            theta = stepper.joints(theta[:, None], curv[:, k], k1)[:, 0]
            joints[:, k + 1, 0] = theta
            x, y, phi = stepper.tractor(x, y, phi, curv[:, k], k1)
            tractor[:, k + 1, 0], tractor[:, k + 1, 1], tractor[:, k + 1, 2] = x, y, phi
        return _judged(model, grid, world, vehicle, tractor, joints, obstacle_margin=obstacle_margin,
                       joint_margin=joint_margin, unit_clearance=unit_clearance, check_every=check_every,
                       required_clearance=required_clearance, recheck=recheck), curv
    curv = np.empty((P, K))
    a2 = np.full((P, 2), -1.0)
    b2 = np.empty((P, 2))
    x, y, phi = (tractor[:, 0, i].copy() for i in range(3))
    for k in range(K):
        k0 = law.curvature(theta, theta_ref)
        curv[:, k] = k0
        theta = first_joint_step(theta, k0, h, lb, lf, a2, b2)
        joints[:, k + 1, 0] = theta
        # the arc of arc_points: chord h sinc(dphi / 2) along the mean heading, backwards
        half = -0.5 * h * k0
        chord = -h * np.sinc(half / np.pi)
        x = x + chord * np.cos(phi + half)
        y = y + chord * np.sin(phi + half)
        phi = phi + 2.0 * half
        tractor[:, k + 1, 0], tractor[:, k + 1, 1], tractor[:, k + 1, 2] = x, y, phi
    return _judged(model, grid, world, vehicle, tractor, joints, obstacle_margin=obstacle_margin,
                   joint_margin=joint_margin, unit_clearance=unit_clearance, check_every=check_every,
                   required_clearance=required_clearance, recheck=recheck), curv


def _within_reverse_limits(result: RolloutResult, joints: np.ndarray, limits: np.ndarray) -> RolloutResult:
    """``result`` with the primitives whose joints pass their reverse limits (rad) at a node marked failed there.

    Past its jack-knife angle a joint cannot be brought back
    (:mod:`planner.chain.jackknife`): a node there is no start for anything.
    """
    past = np.any(np.abs(joints) > limits, axis=2)  # (P, K + 1)
    hit = past.any(axis=1)
    if not hit.any():
        return result
    first = np.where(hit, np.argmax(past, axis=1), joints.shape[1])
    return replace(result, ok=result.ok & ~hit, fail_node=np.minimum(result.fail_node, first))


def shot_replay(q: _Query, state: np.ndarray, segs) -> ChainTrajectory:
    """The chain along a shot's ``segs`` from ``state`` (x, y, phi_0, joints), at nodes about ``q.step`` apart.

    Reversing two trailers and more, each trailer amplifies an error by about
    ``exp(s / L_f)``, and ``simulate`` at the search's step places the
    chain behind the first trailer off where the shot's own integration (and
    verification's converged replay) puts it; such a shot is replayed at
    :data:`planner.chain.reversing.SUBSTEP` and thinned to the search's node
    spacing for its checks. Other chains and forward shots replay at ``q.step``.
    """
    vehicle = q.vehicle
    path = TractorPath(Pose(float(state[0]), float(state[1]), float(state[2])), tuple(segs))
    if vehicle.n_trailers < 2 or all(sg.direction > 0 for sg in path.segments):
        return simulate(vehicle, path, step=q.step, initial_joint_angles=state[3:])
    fine = simulate(vehicle, path, step=min(q.step, SUBSTEP), initial_joint_angles=state[3:])
    keep = np.unique(np.concatenate([np.searchsorted(fine.s, np.arange(0.0, fine.s[-1], q.step)),
                                     [len(fine.s) - 1]]))
    return ChainTrajectory(fine.s[keep], fine.poses[keep], fine.joint_angles[keep], fine.hitches[keep],
                           fine.curvature[keep], fine.direction[keep], fine.speed_ratio[keep])


# The converged replay of planner.check.verification.verify, mirrored (its constants are private to it):
# halve the step from the search's (verification's own) until no unit moves by more than this between two
# replays, or the step is this fine (tests/test_reversing.py checks the two agree).
REPLAY_TOLERANCE = 0.005  # m
FINEST_REPLAY_STEP = 0.0025  # m


def replay_ends(q: _Query, path: TractorPath) -> tuple[np.ndarray, np.ndarray] | None:
    """Where the chain ends on the replays that will judge ``path``: unit poses (3, units, 3), joints (3, n).

    Reversing two trailers and more, a path's end depends on the replay's
    step (each trailer amplifies an error by about ``exp(s / L_f)``), and a
    search that judges its goal on its own integration (at
    :data:`planner.chain.reversing.SUBSTEP`) can end on the tolerance's edge
    that verification's replay, at another step, puts just outside it (issue
    22: a robot's last trailer at 2.97° of a 3° tolerance on the search's
    replay, 3.02° on verification's, 3.15° on a 1 cm re-check's 5 mm replay).
    So the end is taken from the whole path replayed from the query's start
    joints as :func:`planner.check.verification.verify` replays it (from
    ``q.step``, its step, halved until converged: step ``h``), at ``2 h``
    (the replay before it: a converged re-check from a coarser start, such
    as the 1 cm one, lands between the two), and at their Richardson limit
    ``f(h) + (f(h) - f(2 h)) / 3`` (the replay's error is second order in
    the step, so finer replays lie between ``f(h)`` and it). A path is at its
    goal when all three ends are. None for chains of fewer than two trailers
    and for paths without reverse segments: their replays agree to rounding.
    """
    vehicle = q.vehicle
    if vehicle.n_trailers < 2 or all(sg.direction > 0 for sg in path.segments):
        return None
    step = float(q.step)
    traj = simulate(vehicle, path, step=step, initial_joint_angles=q.start_joints)
    coarse = traj
    while step / 2.0 >= FINEST_REPLAY_STEP:
        finer = simulate(vehicle, path, step=step / 2.0, initial_joint_angles=q.start_joints)
        moved = max(float(np.max(np.abs(np.interp(traj.s, finer.s, finer.poses[:, u, c]) - traj.poses[:, u, c])))
                    for u in range(vehicle.n_units) for c in (0, 1))
        coarse, traj, step = traj, finer, step / 2.0
        if moved <= REPLAY_TOLERANCE:
            break
    poses = np.stack([traj.poses[-1], coarse.poses[-1], traj.poses[-1]])
    joints = np.stack([traj.joint_angles[-1], coarse.joint_angles[-1], traj.joint_angles[-1]])
    poses[2, :, :2] += (poses[0, :, :2] - poses[1, :, :2]) / 3.0
    poses[2, :, 2] += _wrap(poses[0, :, 2] - poses[1, :, 2]) / 3.0
    joints[2] += (joints[0] - joints[1]) / 3.0
    return poses, joints


# -------------------------------------------------------------------- shunt


def shunt(q: _Query, o: SearchOptions, docked: SearchResult, dock: Pose) -> SearchResult:
    """From a chain whose trailer ``docked`` brought to ``dock``: the tractor to its goal, as a driver shunts.

    The tractor drives a forward Dubins curve to the bay's axis ``d``
    vehicle lengths out (``d`` in ``o.shunts``, in turn; the trailer
    straightens behind it), then reverses along the axis with the dock
    controller (:func:`reverse_dock_shot`) until the tractor is at its goal
    ``q.goal``. Returns ``docked`` with the whole path for the first shunt
    that ends within the goal's tolerances (for two trailers and more also
    where verification's replays end the chain: :func:`replay_ends`) and
    drives clear, else ``EXPANSION_LIMIT`` with no path and why.
    """
    from planner.model.omplcurves import CurveMetric

    vehicle, goal, step = q.vehicle, q.goal, q.step
    tg = goal.pose
    assert docked.path is not None
    tally = _Tally()
    q.tallies.append(tally)
    metric = CurveMetric(q.shot_radius or 1.0 / q.gamma, False)
    traj_docked = simulate(vehicle, docked.path, step=step, initial_joint_angles=q.start_joints)
    here = Pose(*(float(v) for v in traj_docked.poses[-1, 0]))
    length = vehicle.total_length
    # the reverse leg steers the last trailer onto the bay's axis: its axle with the chain straight at the goal
    # (``dock`` is the first trailer's, which is the last only for one trailer)
    axle = unit_poses(vehicle, tg.as_array(), np.zeros(vehicle.n_trailers))[-1]
    last = Pose(float(axle[0]), float(axle[1]), float(axle[2]))
    for d in o.shunts:
        out = Pose(tg.x + d * length * math.cos(tg.yaw), tg.y + d * length * math.sin(tg.yaw), tg.yaw)
        forward = metric.segments(here, out)
        if not forward:
            continue
        pulled = simulate(vehicle, TractorPath(here, forward), step=step,
                          initial_joint_angles=traj_docked.joint_angles[-1])
        back = reverse_dock_shot(vehicle, np.concatenate([pulled.poses[-1, 0], pulled.joint_angles[-1]]), last,
                                 gamma=q.gamma, step=step, max_length=2.0 * (d + 1.0) * length, stop_unit=0)
        if back is None:
            continue
        traj = shot_replay(q, np.concatenate([[here.x, here.y, here.yaw], traj_docked.joint_angles[-1]]),
                           tuple(forward) + back)
        if not _tractor_at_goal(q, traj.poses[-1, 0], traj.joint_angles[-1]):
            continue
        clear, ex = _drives_clear(q, traj)
        tally.exact_checks += ex
        tally.analytic_shots += 1
        if clear:
            path = TractorPath.from_pieces(q.start, [(s.curvature, s.direction, s.length) for s in
                                                     docked.path.segments + tuple(forward) + back])
            ends = replay_ends(q, path)  # the tractor at its goal where verification's replays end the chain too
            if ends is not None and not all(_tractor_at_goal(q, p[0], j) for p, j in zip(*ends)):
                continue
            return replace(docked, path=path, reason=f"{docked.reason}: the trailer docked, then a shunt {d:g} "
                                                     "vehicle lengths forward onto the bay's axis and straight back")
    return replace(docked, status=SearchStatus.EXPANSION_LIMIT, path=None,
                   reason=f"{docked.reason}, but no shunt brought the tractor to its goal")


def _tractor_at_goal(q: _Query, end: np.ndarray, joints: np.ndarray) -> bool:
    """Whether the tractor's pose ``end`` (3,), with the chain's ``joints`` (n,), is within ``q.goal``'s
    tolerances (and alignment, if asked)."""
    goal, tg = q.goal, q.goal.pose
    return not (math.hypot(end[0] - tg.x, end[1] - tg.y) > goal.position_tolerance
                or abs(float(_wrap(end[2] - tg.yaw))) > goal.heading_tolerance
                or (goal.align_tolerance is not None and float(np.max(np.abs(joints))) > goal.align_tolerance))
