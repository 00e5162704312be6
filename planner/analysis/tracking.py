"""Driving a returned path in closed loop: a path tracker, a lagged rate-limited steering, and the chain behind.

A plan is a path and a speed profile; a vehicle drives it through a
controller and a steering that answers neither at once nor at any speed.
:func:`track_path` closes that loop in time, as the Auriga-alpha system of
Martinez et al. is built (path tracker, kinematic model, an overdamped
curvature response): every ``time_step`` the tracker reads the tractor's
pose against the planned path and commands a curvature; the steering moves
the curvature towards it as a first-order lag of ``time_constant`` seconds
whose rate is bounded by the vehicle's steering rate
(:attr:`planner.model.vehicle.Tractor.curvature_rate`) and whose value by the
steering lock; the tractor drives the speed profile's speed in time. The
trailers then follow the tractor's driven path passively
(:func:`planner.chain.kinematics.simulate`), and every unit's axle is compared
with its planned track.

Trackers
--------
``"pure_pursuit"`` (Coulter, CMU-RI-TR-92-01, 1992): the arc through the
point ``lookahead`` metres further along the planned path, curvature
``2 y / D^2`` (``y`` the point's lateral offset in the tractor's frame, ``D``
its distance), the same geometry forward and in reverse; the look-ahead ends
at the next cusp.

``"preview"``: the planned curvature ``v time_constant`` metres ahead (what
the lagged steering must be asked for now to reach it in time) plus a
feedback that turns the tractor onto the heading that closes its lateral
error ``e`` over ``l = feedback_length`` metres (``asin(-e / l)`` off the path's
heading, at most a right angle, so a large error asks for no more than a
turn towards the path). Near the path it makes ``e'' + 2 e' / l + 2 e / l^2 = 0``
in arc length, damped at 0.71 of critical.

Reversing
---------
A chain with trailers is unstable in reverse: driven passively behind a
tractor that tracks its own path, the trailers amplify every error as about
``exp(s / L)`` and leave their tracks (a docked semitrailer 11.8 m off its
track on a 43 m yard dock). On reverse stretches the tractor is therefore
steered as a driver reverses, by the reverse law
(:class:`planner.chain.reversing.ReverseSteering`) holding the planned last
trailer's track, about the plan's own joint angles and curvature; the chain
is integrated in the loop (RK4 on the joint rates), not replayed afterwards.
Forward-only drives keep the passive replay.

What is measured
----------------
The deviation of a unit is the distance of its driven axle point from the
polyline of its planned axle track, searched within ``window`` metres of
planned arc length around the tractor's driven arc length (the tractor drives
the planned speed profile, so that is where it is meant to be), so that a path
which crosses itself is not measured against its other pass. A tractor that
lags or leads along the path is not off its track; a unit beside it is.
Given a map, each unit's least clearance from the obstacles and the map's
edge is measured on the driven chain (exact fcl distances, ordered by the
distance field's lower bound).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np

from planner.chain.interunit import effective_joint_limits, unit_centres
from planner.chain.kinematics import ChainTrajectory, simulate
from planner.chain.reversing import ReverseSteering
from planner.chain.trajectory import SpeedLimits, Trajectory, speed_profile
from planner.check.collision import ObstacleWorld
from planner.check.footprint import clearance_lower_bound
from planner.core.validate import real, text
from planner.errors import ConfigError
from planner.model.grid import OccupancyGrid
from planner.model.path import SampledPath, TractorPath, arc_pose
from planner.model.vehicle import Vehicle

__all__ = ["TrackingOptions", "TrackingResult", "driven_clearance", "steering_response", "track_deviation",
           "track_path"]

TRACKERS = ("pure_pursuit", "preview")
# the planned path as the tracker reads it: nodes 5 cm apart, linear between (a chord of a 1 m radius is 0.3 mm
# off its arc), searched within 0.5 m of the tractor's own arc length (its lag or lead along the path is centimetres)
REFERENCE_STEP = 0.05
PROJECTION_REACH = 0.5


@dataclass(frozen=True)
class TrackingOptions:
    """How :func:`track_path` drives (lengths in m, times in s).

    Attributes
    ----------
    tracker : str
        ``"pure_pursuit"`` or ``"preview"`` (see the module docstring).
    time_constant : float
        The steering's first-order lag (s): the curvature moves towards the
        command at ``(command - curvature) / time_constant`` per second, at
        most at the steering rate.
    curvature_rate : float or None
        The steering rate (1/(m s)); ``None``: the vehicle's
        :attr:`~planner.model.vehicle.Tractor.curvature_rate`, and for a
        vehicle without one the steering has only its lag.
    time_step : float
        The controller's period (s).
    lookahead : float or None
        Pure pursuit's look-ahead (m); ``None``: the tractor's body length over
        two (as :func:`planner.analysis.follow.lookahead_distance`).
    feedback_length : float or None
        The preview tracker's feedback length ``l`` (m); ``None``: the
        tractor's body length over two, at least 1 m, and at least the run in
        which the rate-limited steering at the profile's top speed can turn
        the heading by half a radian and back, ``2 sqrt(0.5 v_max / rate)``
        (a shorter loop asks the steering for more than it gives, and rings).
    window : float
        Half the span of planned arc length (m) the tractor's place on the
        path and each unit's deviation are searched in.
    """

    tracker: str = "preview"
    time_constant: float = 0.1
    curvature_rate: float | None = None
    time_step: float = 0.01
    lookahead: float | None = None
    feedback_length: float | None = None
    window: float = 1.0

    def __post_init__(self):
        text(self.tracker, "tracker", ConfigError)
        if self.tracker not in TRACKERS:
            raise ConfigError("tracker", self.tracker, f"must be one of {', '.join(TRACKERS)}")
        object.__setattr__(self, "time_constant", real(self.time_constant, "time_constant", ConfigError,
                                                       low=0.0, low_open=True, high=10.0, unit="s"))
        if self.curvature_rate is not None:
            object.__setattr__(self, "curvature_rate", real(self.curvature_rate, "curvature_rate", ConfigError,
                                                            low=0.0, low_open=True, unit="1/(m s)"))
        object.__setattr__(self, "time_step", real(self.time_step, "time_step", ConfigError, low=1e-4,
                                                   high=1.0, unit="s"))
        if self.lookahead is not None:
            object.__setattr__(self, "lookahead", real(self.lookahead, "lookahead", ConfigError, low=0.01,
                                                       high=100.0, unit="m"))
        if self.feedback_length is not None:
            object.__setattr__(self, "feedback_length", real(self.feedback_length, "feedback_length",
                                                             ConfigError, low=0.01, high=100.0, unit="m"))
        object.__setattr__(self, "window", real(self.window, "window", ConfigError, low=0.1, high=100.0,
                                                unit="m"))


@dataclass(frozen=True)
class TrackingResult:
    """A driven path and how far each unit strayed from its planned track.

    Attributes
    ----------
    driven : SampledPath
        The tractor's driven path, one sample per controller step that moved.
    chain : ChainTrajectory
        The chain along the driven path.
    planned : ChainTrajectory
        The chain along the planned path (the tracks compared against).
    deviation : ndarray, shape (n+1,)
        Each unit's largest distance from its planned track (m).
    deviation_s : ndarray, shape (n+1,)
        The planned arc length (m) where each unit's largest deviation is.
    end_error : float
        Distance of the tractor's last pose from the planned end (m).
    duration : float
        Seconds the drive took.
    peak_joint_angles : ndarray, shape (n,)
        Each joint's largest |angle| along the driven chain (rad).
    joint_limits : ndarray, shape (n,)
        The joints' effective limits (rad), as verification has them.
    clearance : ndarray (n+1,) or None
        Each unit's least distance from an obstacle or the map's edge along
        the driven chain (m, negative: overlapping); None when driven without a map.
    clearance_s : ndarray (n+1,) or None
        The driven arc length (m) where each unit's least clearance is.
    closed_loop_reverse : bool
        Whether reverse stretches were steered by the reverse law on the
        planned last trailer's track (a chain with trailers), not by the tractor's tracker.
    """

    driven: SampledPath = field(repr=False)
    chain: ChainTrajectory = field(repr=False)
    planned: ChainTrajectory = field(repr=False)
    deviation: np.ndarray
    deviation_s: np.ndarray
    end_error: float
    duration: float
    peak_joint_angles: np.ndarray = field(default_factory=lambda: np.zeros(0))
    joint_limits: np.ndarray = field(default_factory=lambda: np.zeros(0))
    clearance: np.ndarray | None = None
    clearance_s: np.ndarray | None = None
    closed_loop_reverse: bool = False

    @property
    def jackknifed(self) -> bool:
        """Whether a joint of the driven chain passed its limit."""
        return bool(np.any(self.peak_joint_angles > self.joint_limits))

    @property
    def min_clearance(self) -> float:
        """The least clearance of any unit (m); inf when driven without a map."""
        return math.inf if self.clearance is None else float(np.min(self.clearance))

    @property
    def max_deviation(self) -> float:
        """The largest deviation of any unit (m)."""
        return float(np.max(self.deviation))


class _Reference:
    """The planned tractor path as dense nodes, and the tractor's place on it."""

    def __init__(self, path: TractorPath | SampledPath, step: float):
        nodes = path.nodes(step)
        keep = np.concatenate([np.diff(nodes.s) > 1e-12, [True]])  # one node per arc length: the leaving one
        self.s = nodes.s[keep]
        self.poses = nodes.poses[keep]
        self.curvature = nodes.curvature[keep]
        self.direction = nodes.direction[keep]
        ends = np.flatnonzero(np.diff(self.direction) != 0)  # the last node before each cusp
        # the arc length where each node's stretch of one direction ends (the next cusp, or the end)
        self.stretch_end = np.append(self.s[ends + 1], self.s[-1])[np.searchsorted(ends, np.arange(len(self.s)))]
        # scalar look-ups in the control loop: Python lists and bisect cost a fraction of numpy's per-call overhead
        self._s = self.s.tolist()
        self._poses = self.poses.tolist()
        self._curvature = self.curvature.tolist()
        self._direction = self.direction.tolist()

    def project(self, x: float, y: float, direction: float, s_guess: float, reach: float
                ) -> tuple[float, float, float]:
        """The nearest point within ``reach`` m of arc length of ``s_guess``, on a stretch of ``direction``.

        Returns its arc length, the signed lateral offset of ``(x, y)`` from
        the path there (left positive, m) and the path's heading there (rad).
        """
        s_list = self._s
        lo = max(bisect.bisect_left(s_list, s_guess - reach) - 1, 0)
        hi = min(bisect.bisect_right(s_list, s_guess + reach), len(s_list) - 1)
        best = (math.inf, s_guess, 0.0, float(self._poses[min(lo, len(s_list) - 1)][2]))
        for j in range(lo, hi):
            if self._direction[j] != direction:
                continue
            ax, ay, yaw_a = self._poses[j]
            bx, by, yaw_b = self._poses[j + 1]
            ux, uy = bx - ax, by - ay
            length2 = ux * ux + uy * uy
            t = 0.0 if length2 <= 0 else min(max(((x - ax) * ux + (y - ay) * uy) / length2, 0.0), 1.0)
            fx, fy = ax + t * ux, ay + t * uy
            dist = math.hypot(x - fx, y - fy)
            if dist < best[0]:
                yaw = yaw_a + t * (yaw_b - yaw_a)  # the path's heading at the foot (node yaws are unwrapped)
                lateral = -math.sin(yaw) * (x - fx) + math.cos(yaw) * (y - fy)
                best = (dist, s_list[j] + t * (s_list[j + 1] - s_list[j]), lateral, yaw)
        return best[1], best[2], best[3]

    def at(self, s: float) -> tuple[float, float, float]:
        """Position and curvature of the planned path at arc length ``s`` (linear between nodes)."""
        s_list = self._s
        s = min(max(s, s_list[0]), s_list[-1])
        j = min(max(bisect.bisect_right(s_list, s) - 1, 0), len(s_list) - 2)
        span = s_list[j + 1] - s_list[j]
        w = (s - s_list[j]) / span if span > 0 else 0.0
        (ax, ay, _), (bx, by, _) = self._poses[j], self._poses[j + 1]
        k0, k1 = self._curvature[j], self._curvature[j + 1]
        return ax + w * (bx - ax), ay + w * (by - ay), k0 + w * (k1 - k0)

    def stretch_end_at(self, s: float) -> float:
        """The arc length (m) where the stretch of one direction that ``s`` lies on ends."""
        j = min(max(bisect.bisect_right(self._s, s) - 1, 0), len(self._s) - 1)
        return float(self.stretch_end[j])


def _profile_in_time(profile: Trajectory):
    """Speed (m/s) and direction at a time (s) of the speed profile, linear in time between its nodes."""
    times, speeds, direction = profile.time, profile.speed, profile.chain.direction

    def at(t: float) -> tuple[float, float]:
        k = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2))
        span = times[k + 1] - times[k]
        w = min(max((t - times[k]) / span, 0.0), 1.0) if span > 0 else 1.0
        return float(speeds[k] + w * (speeds[k + 1] - speeds[k])), float(direction[k + 1] if w >= 1.0 else
                                                                          direction[k])

    return at


def track_path(vehicle: Vehicle, path: TractorPath | SampledPath, profile: Trajectory | None = None,
               options: TrackingOptions | None = None, *, initial_joint_angles=None,
               step: float = 0.02, planned: ChainTrajectory | None = None,
               grid: OccupancyGrid | None = None) -> TrackingResult:
    """Drive ``path`` in closed loop through the lagged, rate-limited steering; measure every unit's deviation.

    Parameters
    ----------
    vehicle : Vehicle
    path : TractorPath or SampledPath
        The planned tractor path; the tractor starts on its start pose with
        its start curvature.
    profile : Trajectory, optional
        The speed profile to drive (:func:`planner.chain.trajectory.speed_profile`
        of the planned chain); default that of :class:`~planner.chain.trajectory.SpeedLimits`
        at the vehicle's steering rate.
    options : TrackingOptions, optional
    initial_joint_angles : sequence of float, optional
        The chain's joint angles at the start (rad); default the path's
        ``start_joint_angles``, else straight.
    step : float
        Node spacing (m) of the planned chain and of the driven chain.
    planned : ChainTrajectory, optional
        The planned chain (the tracks compared against); default the chain
        simulated along ``path`` at ``step``. A long reverse stretch is not
        reproducible open loop (a reversing chain amplifies an error by about
        ``exp(s / L)``), so a caller that steered it, as ``follow --reverse``
        does, passes the chain it verified.
    grid : OccupancyGrid, optional
        The map: each unit's least clearance along the driven chain is
        measured on it (:attr:`TrackingResult.clearance`).

    Returns
    -------
    TrackingResult
    """
    options = options or TrackingOptions()
    if initial_joint_angles is None:
        initial_joint_angles = path.start_joint_angles
    if planned is None:
        planned = simulate(vehicle, path, step=step, initial_joint_angles=initial_joint_angles)
    rate = options.curvature_rate if options.curvature_rate is not None else vehicle.tractor.curvature_rate
    if profile is None:
        profile = speed_profile(planned, SpeedLimits(), curvature_rate=vehicle.tractor.curvature_rate)
    reference = _Reference(path, REFERENCE_STEP)
    lookahead = options.lookahead if options.lookahead is not None else 0.5 * vehicle.tractor.body.length
    feedback = options.feedback_length
    if feedback is None:
        feedback = max(1.0, 0.5 * vehicle.tractor.body.length)
        if rate is not None and len(profile.speed) and float(np.max(profile.speed)) > 0:
            # the shortest run in which the steering, at its rate and the top speed, turns the heading by
            # half a radian and back (a triangle of curvature of sharpness rate / speed): a loop shorter than
            # that asks for more than the steering gives and rings
            feedback = max(feedback, 2.0 * math.sqrt(0.5 * float(np.max(profile.speed)) / rate))
    lock = vehicle.tractor.max_curvature
    dt, tau = options.time_step, options.time_constant
    speed_at = _profile_in_time(profile)

    # a chain reversing is unstable: its reverse stretches are steered by the reverse law on the planned last
    # trailer's track, so the chain is integrated in the loop (forward-only drives keep the passive replay)
    hold = None
    if vehicle.n_trailers and np.any(reference.direction < 0):
        top = float(np.max(profile.speed)) if len(profile.speed) else 0.0
        hold = _ReverseHold.of(vehicle, planned, rate / top if rate is not None and top > 0 else None)
    theta = [0.0] * vehicle.n_trailers if initial_joint_angles is None else [float(a) for a in initial_joint_angles]
    x, y, yaw = (float(v) for v in reference.poses[0])
    kappa = float(reference.curvature[0])
    samples = [(0.0, x, y, yaw, kappa, float(reference.direction[0]))]
    joint_samples = [theta]
    s_driven, s_ref, t = 0.0, float(reference.s[0]), 0.0
    ticks = int(math.ceil(profile.duration / dt)) + 1
    for _ in range(ticks):
        v, d = speed_at(t + 0.5 * dt)
        # the place on the path moves on by what the tractor drives: a search near it, not over the whole path
        s_ref, lateral, heading = reference.project(x, y, d, s_ref + v * dt, PROJECTION_REACH)
        held = hold.command(x, y, yaw, theta, s_ref) if hold is not None and d < 0 else None
        command = held if held is not None else _command(options.tracker, reference, x, y, yaw, d, v, s_ref,
                                                         lateral, heading, lookahead, tau, feedback)
        new = steering_response(kappa, command, dt, tau, rate, lock)
        driven_curvature = 0.5 * (kappa + new)  # the curvature moves over the tick: its middle value
        kappa = new
        u = v * dt
        if u > 0:
            if hold is not None:
                theta = _joint_step(vehicle, theta, driven_curvature, d, u)
                joint_samples.append(theta)
            x, y, yaw = arc_pose(x, y, yaw, driven_curvature, int(d), u)
            samples[-1] = samples[-1][:4] + (driven_curvature, d)
            s_driven += u
            samples.append((s_driven, x, y, yaw, kappa, d))
        t += dt
    data = np.array(samples)
    driven = SampledPath.from_arrays(data[:, 1], data[:, 2], data[:, 3], data[:, 4], data[:, 5], data[:, 0])
    if hold is None:
        chain = simulate(vehicle, driven, step=step, initial_joint_angles=initial_joint_angles)
    else:
        chain = _chain_at(vehicle, data, np.array(joint_samples))
    deviation, where = track_deviation(planned, chain, options.window)
    end = path.end_pose()
    clearance = where_clear = None
    if grid is not None:
        clearance, where_clear = driven_clearance(vehicle, grid, chain)
    peaks = np.max(np.abs(chain.joint_angles), axis=0) if len(chain.s) else np.zeros(vehicle.n_trailers)
    return TrackingResult(driven=driven, chain=chain, planned=planned, deviation=deviation, deviation_s=where,
                          end_error=float(math.hypot(x - end.x, y - end.y)), duration=t,
                          peak_joint_angles=peaks, joint_limits=effective_joint_limits(vehicle),
                          clearance=clearance, clearance_s=where_clear, closed_loop_reverse=hold is not None)


class _Stretch:
    """One reverse stretch of the plan as the hold reads it: the planned last axle's track (a polyline, in
    plain lists for scalar look-ups in the control loop) with the plan's joint angles and tractor curvature
    at each of its points."""

    def __init__(self, s_start: float, s_end: float, points: np.ndarray, joints: np.ndarray, curvature: np.ndarray):
        self.s_start, self.s_end = s_start, s_end
        d = np.diff(points, axis=0)
        self.stations = np.concatenate([[0.0], np.cumsum(np.hypot(d[:, 0], d[:, 1]))]).tolist()
        self.headings = np.unwrap(np.arctan2(d[:, 1], d[:, 0])).tolist()  # of travel along the track
        self.points = points.tolist()
        self.rows = np.column_stack([joints, curvature]).tolist()
        self.station = 0.0

    def locate(self, x: float, y: float, reach: float) -> tuple[float, float, float]:
        """The foot of ``(x, y)`` on the track within ``reach`` m on from the last one: station (m), lateral
        offset (m, left of travel positive) and the track's heading there (rad); beyond the ends it extends
        straight."""
        st, pts = self.stations, self.points
        last = len(pts) - 2
        j0 = min(max(0, bisect.bisect_right(st, self.station - 0.1) - 1), last)
        j1 = min(last, bisect.bisect_right(st, self.station + reach))
        best = (math.inf, self.station, 0.0, self.headings[j0])
        for j in range(j0, j1 + 1):
            (ax, ay), (bx, by) = pts[j], pts[j + 1]
            ux, uy = bx - ax, by - ay
            seg = st[j + 1] - st[j]
            t = ((x - ax) * ux + (y - ay) * uy) / (seg * seg)
            t = min(t, 1.0) if j == 0 else (max(t, 0.0) if j == last else min(max(t, 0.0), 1.0))
            if j == 0 and j == last:
                t = ((x - ax) * ux + (y - ay) * uy) / (seg * seg)
            fx, fy = ax + t * ux, ay + t * uy
            dist = math.hypot(x - fx, y - fy)
            if dist < best[0]:
                best = (dist, st[j] + t * seg, (ux * (y - fy) - uy * (x - fx)) / seg, self.headings[j])
        self.station = max(best[1], 0.0)
        return best[1], best[2], best[3]

    def heading_at(self, station: float) -> float:
        j = min(max(bisect.bisect_right(self.stations, station) - 1, 0), len(self.headings) - 1)
        return self.headings[j]

    def plan_at(self, station: float) -> list[float]:
        """The plan's joint angles and tractor curvature where the last axle is at ``station`` (linear)."""
        st = self.stations
        station = min(max(station, 0.0), st[-1])
        j = min(max(bisect.bisect_right(st, station) - 1, 0), len(st) - 2)
        w = (station - st[j]) / (st[j + 1] - st[j])
        r0, r1 = self.rows[j], self.rows[j + 1]
        return [a + w * (b - a) for a, b in zip(r0, r1)]


class _ReverseHold:
    """The reverse law holding the planned last trailer's track on each reverse stretch of a plan.

    On a reverse stretch the tractor is not steered onto its own planned path
    (a reversing chain behind it would drift off it) but as a driver reverses:
    the last trailer's axle is held on its planned track by
    :class:`planner.chain.reversing.ReverseSteering`'s tracking gain, about
    the plan itself (its joint angles and tractor curvature where the last
    axle is on its track) rather than about an equilibrium, so that every
    unit is brought back to its own planned track. With a steering rate the
    law is the one whose input is the curvature's rate (Bryson's weight the
    rate at the drive's top speed), and the steering is asked for the
    curvature that law steers towards.
    """

    def __init__(self, vehicle: Vehicle, law: ReverseSteering, stretches: list[_Stretch], span: float):
        self.vehicle, self.law, self.stretches, self.span = vehicle, law, stretches, span
        self._starts = [st.s_start for st in stretches]
        self._lbs = [float(v) for v in vehicle.hitch_offsets]
        self._lfs = [float(v) for v in vehicle.tongues]
        rate = law.gain_track_rate is not None
        table = law.gain_track_rate if law.gain_track_rate is not None else law.gain_track
        self._kappas = law.kappas.tolist()
        self._gains = table.tolist()
        self._rate = rate

    @classmethod
    def of(cls, vehicle: Vehicle, planned: ChainTrajectory, sharpness: float | None) -> _ReverseHold | None:
        """The hold of ``planned``'s reverse stretches (None: it has none), for a steering whose curvature
        changes by at most ``sharpness`` (1/m^2) per metre at the drive's top speed (None: instant)."""
        lock = float(vehicle.tractor.max_curvature)
        gamma = lock if math.isfinite(lock) else 1.0 / float(np.min(vehicle.tongues))
        law = ReverseSteering.of(vehicle, gamma, sharpness)
        stretches = []
        limits = effective_joint_limits(vehicle)
        back = planned.direction < 0
        k, N = 0, len(planned.s)
        while k < N - 1:
            if not back[k]:
                k += 1
                continue
            j = k
            while j + 1 < N - 1 and back[j + 1]:
                j += 1
            rows = np.arange(k, j + 2)
            pts = planned.poses[rows, -1, :2]
            # of the two nodes at a segment boundary keep the later, which carries the curvature leaving it
            distinct = np.concatenate([np.hypot(*np.diff(pts, axis=0).T) > 1e-9, [True]])
            rows = rows[distinct]
            # a stretch whose plan passes a joint limit is no steered reverse (the plan jack-knifes: the last axle
            # stands while the chain folds round it), and no law holds it: it is driven passively, as planned
            if len(rows) >= 2 and np.all(np.abs(planned.joint_angles[rows]) <= limits):
                stretches.append(_Stretch(float(planned.s[k]), float(planned.s[j + 1]), planned.poses[rows, -1, :2],
                                          planned.joint_angles[rows], planned.curvature[rows]))
            k = j + 1
        return cls(vehicle, law, stretches, 0.75 * max(float(vehicle.tongues[-1]), 3.0)) if stretches else None

    def command(self, x: float, y: float, yaw: float, theta, s_ref: float) -> float | None:
        """The tractor curvature (1/m) that holds the last trailer on its track; None off every reverse stretch."""
        k = bisect.bisect_right(self._starts, s_ref + 1e-9) - 1
        if k < 0 or s_ref > self.stretches[k].s_end + PROJECTION_REACH:
            return None
        stretch = self.stretches[k]
        px, py, phi = x, y, yaw
        for lb, lf, th in zip(self._lbs, self._lfs, theta):
            nxt = phi + th
            px, py = px - lb * math.cos(phi) - lf * math.cos(nxt), py - lb * math.sin(phi) - lf * math.sin(nxt)
            phi = nxt
        station, lateral, heading = stretch.locate(px, py, PROJECTION_REACH)
        psi = math.remainder(phi + math.pi - heading, 2.0 * math.pi)
        # the law's gains are scheduled on the track's curvature averaged over the span, as reverse_track's
        span, ks = self.span, self._kappas
        kappa = (stretch.heading_at(station + 0.5 * span) - stretch.heading_at(station - 0.5 * span)) / span
        kappa = min(max(kappa, ks[0]), ks[-1])
        g = min(max(bisect.bisect_right(ks, kappa) - 1, 0), len(ks) - 2)
        w = (kappa - ks[g]) / (ks[g + 1] - ks[g])
        gain = [a + w * (b - a) for a, b in zip(self._gains[g], self._gains[g + 1])]
        plan = stretch.plan_at(station)
        error = [lateral, psi] + [th - p for th, p in zip(theta, plan[:-1])]
        feedback = sum(gi * ei for gi, ei in zip(gain, error))
        if not self._rate:
            return plan[-1] - feedback
        # with a steering rate the law's input is the curvature's rate, rate = -K_x x - K_k (k - k_plan): the
        # curvature it steers towards is k_plan - K_x x / K_k, and the steering (lag and rate) is asked for that
        return plan[-1] - feedback / gain[-1]


_JOINT_SUBSTEP = 0.005  # m: RK4 on the joint rates, error ~ (h / L)^5 per sub-step


def _joint_step(vehicle: Vehicle, theta: list[float], curvature: float, direction: float, u: float) -> list[float]:
    """The joint angles (rad) after ``u`` m of tractor travel on an arc of ``curvature`` (1/m) in ``direction``.

    RK4 on Martinez et al. (2008) eqs. (2) and (3) (as
    :func:`planner.chain.kinematics.joint_rates`, in scalars: the control
    loop takes one step per tick).
    """
    parts = max(1, math.ceil(u / _JOINT_SUBSTEP))
    h = u / parts
    units = list(zip(vehicle.hitch_offsets.tolist(), vehicle.tongues.tolist()))

    def rate(th):
        a, b = direction, direction * curvature
        out = []
        for (lb, lf), t in zip(units, th):
            c, s = math.cos(t), math.sin(t)
            b_next = -(a * s + lb * b * c) / lf
            out.append(b_next - b)
            a, b = a * c - lb * b * s, b_next
        return out

    for _ in range(parts):
        k1 = rate(theta)
        k2 = rate([t + 0.5 * h * r for t, r in zip(theta, k1)])
        k3 = rate([t + 0.5 * h * r for t, r in zip(theta, k2)])
        k4 = rate([t + h * r for t, r in zip(theta, k3)])
        theta = [t + h / 6.0 * (r1 + 2.0 * r2 + 2.0 * r3 + r4) for t, r1, r2, r3, r4 in zip(theta, k1, k2, k3, k4)]
    return theta


def _chain_at(vehicle: Vehicle, samples: np.ndarray, joints: np.ndarray) -> ChainTrajectory:
    """The chain at the drive's samples (rows ``s, x, y, yaw, curvature, direction``) with its joint angles
    ``joints`` (N, n) (rad), as :func:`planner.chain.kinematics.simulate` places the units."""
    n = vehicle.n_trailers
    N = len(samples)
    poses = np.empty((N, n + 1, 3))
    hitches = np.empty((N, n, 2))
    speed = np.empty((N, n + 1))
    poses[:, 0] = samples[:, 1:4]
    poses[:, 1:, 2] = samples[:, 3:4] + np.cumsum(joints, axis=1)
    a = samples[:, 5].copy()
    b = a * samples[:, 4]
    speed[:, 0] = a
    lbs, lfs = vehicle.hitch_offsets, vehicle.tongues
    for i in range(n):
        cos_t, sin_t = np.cos(joints[:, i]), np.sin(joints[:, i])
        a, b = a * cos_t - lbs[i] * b * sin_t, -(a * sin_t + lbs[i] * b * cos_t) / lfs[i]
        speed[:, i + 1] = a
        hitches[:, i, 0] = poses[:, i, 0] - lbs[i] * np.cos(poses[:, i, 2])
        hitches[:, i, 1] = poses[:, i, 1] - lbs[i] * np.sin(poses[:, i, 2])
        poses[:, i + 1, 0] = hitches[:, i, 0] - lfs[i] * np.cos(poses[:, i + 1, 2])
        poses[:, i + 1, 1] = hitches[:, i, 1] - lfs[i] * np.sin(poses[:, i + 1, 2])
    return ChainTrajectory(s=samples[:, 0].copy(), poses=poses, joint_angles=joints, hitches=hitches,
                           curvature=samples[:, 4].copy(), direction=samples[:, 5].copy(), speed_ratio=speed)


_EXACT_BATCH = 64  # fcl queries per round of the search for a unit's least clearance


def driven_clearance(vehicle: Vehicle, grid: OccupancyGrid, chain: ChainTrajectory) -> tuple[np.ndarray, np.ndarray]:
    """Each unit's least clearance (m) from the obstacles and the map's edge along ``chain``, and where (s, m).

    The distance field's lower bound orders the nodes and fcl's exact
    distance is taken in that order until the next bound is above the best
    exact distance, so the minimum is exact over the chain's nodes.
    """
    world = ObstacleWorld(grid)
    centres = unit_centres(vehicle, chain.poses)
    least = np.empty(vehicle.n_units)
    where = np.empty(vehicle.n_units)
    for u, body in enumerate(vehicle.bodies):
        c, yaws, hl, hw = centres[:, u], chain.poses[:, u, 2], body.half_length, body.half_width
        lower = clearance_lower_bound(grid, c, yaws, hl, hw)
        order = np.argsort(lower)
        best, at = math.inf, 0
        for first in range(0, len(order), _EXACT_BATCH):
            if lower[order[first]] >= best:
                break
            batch = order[first:first + _EXACT_BATCH]
            exact = world.distance(c[batch], yaws[batch], hl, hw, signed=True).distance
            k = int(np.argmin(exact))
            if exact[k] < best:
                best, at = float(exact[k]), int(batch[k])
        least[u], where[u] = best, float(chain.s[at])
    return least, where


def steering_response(curvature: float, command: float, dt: float, time_constant: float,
                      rate: float | None = None, lock: float = math.inf) -> float:
    """The curvature (1/m) a first-order, rate-limited steering reaches ``dt`` seconds after ``command``.

    The lag's exact step towards the command (clipped at the lock), moved by at
    most ``rate * dt`` (``rate`` in 1/(m s); ``None``: no rate limit).
    """
    if math.isfinite(lock):
        command = max(-lock, min(lock, command))
    change = (command - curvature) * (1.0 - math.exp(-dt / time_constant))
    if rate is not None:
        change = max(-rate * dt, min(rate * dt, change))
    return curvature + change


def _command(tracker: str, reference: _Reference, x: float, y: float, yaw: float, d: float, v: float,
             s_ref: float, lateral: float, heading: float, lookahead: float, tau: float,
             feedback_length: float) -> float:
    """The curvature the tracker asks the steering for (1/m)."""
    end = reference.stretch_end_at(s_ref)
    if tracker == "pure_pursuit":
        gx, gy, _ = reference.at(min(s_ref + lookahead, end))
        gx, gy = gx - x, gy - y
        c, s = math.cos(yaw), math.sin(yaw)
        forward, left = c * gx + s * gy, -s * gx + c * gy
        dist2 = forward * forward + left * left
        if dist2 < 1e-6:  # at a cusp or the end: hold the planned curvature
            return reference.at(s_ref)[2]
        return 2.0 * left / dist2
    kappa_ahead = reference.at(min(s_ref + v * tau, end))[2]
    heading_error = math.remainder(yaw - heading, 2.0 * math.pi)
    # along the arc length driven e' = d sin(heading error) and the heading error's rate is d (curvature error):
    # head for the path at the angle that would close the lateral error over the feedback length (pointing
    # straight at it from further away, so a large error cannot ask for more than a right angle), and turn
    # onto that heading over half the feedback length
    wanted = math.asin(max(-1.0, min(1.0, -d * lateral / feedback_length)))
    return kappa_ahead + d * (wanted - heading_error) * 2.0 / feedback_length


def track_deviation(planned: ChainTrajectory, driven: ChainTrajectory, window: float = 1.0
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Each unit's largest distance (m) from its planned track, and the planned arc length where it is.

    A driven node at tractor arc length ``s`` is measured against the planned
    polyline of the same unit within ``window`` metres of ``s`` (the tracker
    drives the planned speed profile, so its arc length is the plan's to
    within its lag along the path), on the stretches of the same direction.
    """
    keep = np.concatenate([np.diff(driven.s) > 1e-12, [True]])
    s_driven = driven.s[keep]
    points = driven.poses[keep][:, :, :2]
    direction = driven.direction[keep]
    s_plan = planned.s
    # the planned segments (node j to j + 1) inside each driven node's window, as one gather per block of nodes
    lo = np.clip(np.searchsorted(s_plan, s_driven - window) - 1, 0, len(s_plan) - 2)
    hi = np.clip(np.searchsorted(s_plan, s_driven + window), 1, len(s_plan) - 1)
    span = int(np.max(hi - lo))
    n_units = planned.poses.shape[1]
    worst = np.zeros(n_units)
    where = np.zeros(n_units)
    block = max(1, 200_000 // max(span * n_units, 1))
    for start in range(0, len(s_driven), block):
        rows = slice(start, start + block)
        j = lo[rows, None] + np.arange(span)[None, :]
        valid = j < hi[rows, None]
        j = np.minimum(j, len(s_plan) - 2)
        valid &= planned.direction[j] == direction[rows, None]
        a = planned.poses[j][..., :2]  # (block, span, units, 2)
        ab = planned.poses[j + 1][..., :2] - a
        p = points[rows][:, None, :, :]
        length2 = np.sum(ab * ab, axis=-1)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.clip(np.where(length2 > 0, np.sum((p - a) * ab, axis=-1) / length2, 0.0), 0.0, 1.0)
        dist = np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)
        dist = np.where(valid[..., None], dist, np.inf).min(axis=1)  # (block, units)
        dist = np.where(np.isfinite(dist), dist, 0.0)  # no planned stretch of this direction near: not measured
        k = np.argmax(dist, axis=0)
        best = dist[k, np.arange(n_units)]
        bigger = best > worst
        worst = np.where(bigger, best, worst)
        where = np.where(bigger, s_driven[rows][k], where)
    return worst, where
