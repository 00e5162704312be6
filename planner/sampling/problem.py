"""The chain's planning problem posed to the tractor planner (stage 1 of :func:`planner.pipeline.plan`).

OMPL plans the tractor alone; two things make that tractor problem stand in
for the whole chain's:

* where the tractor must arrive: a chain that has to end aligned drives a
  straight run-in (:func:`run_in_length`) after the pre-goal
  (:func:`pre_goal`) OMPL is asked to reach;
* what counts as valid: the exact footprint check (:func:`exact_tractor_check`)
  the planner's cheap circle bound falls back on near obstacles;
* an end that stands clear of obstacles but inside the tractor's planning
  margin, which OMPL refuses as a start (goal): a short lead out of (into) it
  (:func:`end_lead`) along which the tractor keeps the clearance it has there,
  so that OMPL plans from (to) where the margin holds (issue 24 item 6).

Example
-------
>>> from planner import load_vehicle
>>> from planner.model.path import Pose
>>> length = run_in_length(load_vehicle("tugger-train"), 0.02)
>>> goal = pre_goal(Pose(10.0, 0.0, 0.0), length)
>>> round(goal.x + length, 9)
10.0
"""

from __future__ import annotations

import math

import numpy as np

from planner.chain.kinematics import simulate, steady_joint_angles
from planner.chain.steering import steering_limit
from planner.errors import ConfigError
from planner.model.path import Pose, Segment, TractorPath, arc_points
from planner.model.vehicle import Vehicle


def run_in_length(vehicle: Vehicle, tolerance: float, joint_angles=None) -> float:
    """Straight run-in (m) after which every |theta_i| <= ``tolerance``.

    Simulates the chain straight ahead from ``joint_angles`` (rad; default the
    steady state of a turn at half the curvature limit, a typical arrival) and
    returns the arc length where it settles, plus 10 %.

    Parameters
    ----------
    vehicle : Vehicle
    tolerance : float
        Largest |theta_i| (rad) that counts as aligned.
    joint_angles : array_like, optional
        theta_i (rad) at the start of the run-in.

    Raises
    ------
    ConfigError
        ``align_tolerance`` when the chain does not settle that closely.
    """

    if vehicle.n_trailers == 0:
        return 0.0
    if joint_angles is None:
        joint_angles = steady_joint_angles(vehicle, 0.5 * steering_limit(vehicle).gamma_max)
    start = np.asarray(joint_angles, float)
    length = 10.0 * float(np.sum(vehicle.tongues + np.abs(vehicle.hitch_offsets)))
    for _ in range(6):
        traj = simulate(vehicle, TractorPath(Pose(0, 0, 0), (Segment(0.0, 1, length),)), step=0.02,
                        initial_joint_angles=start)
        settled = np.all(np.abs(traj.joint_angles) <= tolerance, axis=1)
        if settled[-1]:
            # the first node after which the chain stays settled
            unsettled = np.flatnonzero(~settled)
            k = unsettled[-1] + 1 if unsettled.size else 0
            return 1.1 * float(traj.s[k])
        length *= 2.0
    raise ConfigError("align_tolerance", tolerance, "the chain does not settle that closely")


def pre_goal(goal: Pose, length: float) -> Pose:
    """The tractor pose ``length`` (m) straight back from ``goal``, where a run-in of that length starts."""
    return Pose(goal.x - length * math.cos(goal.yaw), goal.y - length * math.sin(goal.yaw), goal.yaw)


def exact_tractor_check(world, vehicle: Vehicle, clearance: float):
    """The exact footprint check OMPL's validity falls back on near obstacles.

    The planner consults it only where the cheap circle bound fails by less
    than its own looseness, so narrow passages are judged exactly. It decides
    "closer than the clearance" with the numpy box distances stage 2 uses
    (:meth:`~planner.check.collision.ObstacleWorld.clear_of`), not fcl's
    nearest points, which cost a query each; it accepts no pose fcl would
    reject (verification, with fcl, stays the independent check). It captures
    the collision world and plain numbers only (no OMPL objects, so no
    reference cycles). A motion that grazes an obstacle between two checked
    poses is still caught: the tractor is unit 0 of every verification.

    Parameters
    ----------
    world : planner.check.collision.ObstacleWorld
        The map's collision world.
    vehicle : Vehicle
    clearance : float
        Distance (m) the tractor's body must keep from obstacles.

    Returns
    -------
    callable
        ``exact(x, y, yaw) -> bool`` (m, m, rad of the tractor's rear axle),
        True where the body is clear by more than ``clearance``.
    """
    body = vehicle.tractor.body
    offset, hl, hw = body.center_offset, body.half_length, body.half_width
    need = float(clearance)

    def exact(x: float, y: float, yaw: float) -> bool:
        return world.clear_of(x + offset * math.cos(yaw), y + offset * math.sin(yaw), yaw, hl, hw, need)

    return exact


# in units of the turning curvature: straight first, then gentle (a body's overhang swings out in a tight turn)
_LEAD_CURVATURES = (0.0, 0.125, -0.125, 0.25, -0.25, 0.5, -0.5, 1.0, -1.0)


def end_lead(world, vehicle: Vehicle, end: Pose, valid, *, keep: float, curvature: float, step: float,
             into: bool = False, max_length: float | None = None) -> tuple[Segment, Pose] | None:
    """A short forward arc out of a tractor start (``into``: into a goal) that stands inside the planning margin.

    OMPL takes a start or goal only where the tractor keeps its planning
    margin (``valid(x, y, yaw) -> bool``, the planner's own pose rule at that
    margin); a tractor parked closer, though clear of obstacles, would make
    the query invalid. Near such an end the margin gives way to what
    verification requires: ``keep`` (m), the tractor's required clearance,
    and where the pose has less (an end :class:`planner.check.relief.EndRelief`
    relieves) the pose's own, never less. The lead is the shortest arc, at
    curvatures :data:`_LEAD_CURVATURES` times ``curvature`` (1/m), driven
    forward away from the start (towards the goal), along which the body's
    exact clearance never falls below that, up to the first pose ``valid``
    accepts. Poses are checked every ``step`` m, up to ``max_length`` m
    (default three tractor body lengths).

    Returns
    -------
    (Segment, Pose) or None
        The lead, driven forward (from ``end`` for a start; ending at
        ``end`` for a goal), and the pose where OMPL takes over; None when
        no arc leads out (in), or the end is in collision.
    """
    body = vehicle.tractor.body
    limit = float(max_length) if max_length is not None else 6.0 * body.half_length
    step = float(step)
    u = np.arange(0.0, limit + 0.5 * step, step)
    here = end.as_array()

    def clearance(poses: np.ndarray) -> np.ndarray:
        centres = poses[:, :2] + body.center_offset * np.column_stack([np.cos(poses[:, 2]), np.sin(poses[:, 2])])
        return world.distance(centres, poses[:, 2], body.half_length, body.half_width, signed=True).distance

    own = float(clearance(here[None])[0])
    if own <= 0.0:
        return None
    best: tuple[Segment, Pose] | None = None
    for factor in _LEAD_CURVATURES:
        k = factor * float(curvature)
        # a goal's lead is the arc driven backwards from it: the same curve, driven forward towards the goal
        poses = arc_points(np.broadcast_to(here, (len(u), 3)), k, -1.0 if into else 1.0, u)
        clear = clearance(poses)
        # never closer than verification requires, nor than it stands at the end where that is less (a micrometre
        # for the rounding of fcl)
        short = np.flatnonzero(clear < min(own, float(keep)) - 1e-6)
        stop = int(short[0]) if short.size else len(u)
        for i in range(1, stop):
            if best is not None and u[i] >= best[0].length:
                break
            if valid(float(poses[i, 0]), float(poses[i, 1]), float(poses[i, 2])):
                best = (Segment(k, 1, float(u[i])), Pose(*(float(v) for v in poses[i])))
                break
    return best
