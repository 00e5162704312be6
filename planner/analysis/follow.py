"""Following a drawn line: pure pursuit for the tractor, the whole chain verified.

What swept-path tools call "steer a path": a person draws a line
(:mod:`planner.io.lineio`), the tractor's axle reference point follows it, and
the chain behind is simulated and checked like any path
(:func:`planner.check.verification.verify`).

Controller
----------
Pure pursuit (Coulter, "Implementation of the Pure Pursuit Path Tracking
Algorithm", CMU-RI-TR-92-01, 1992) on the tractor's axle reference point,
which is the rear (drive) axle, the point pure pursuit is defined for. Every
``step`` metres of travel the goal point is the first point of the line,
beyond the point nearest the tractor, at distance ``L_d`` from it; the
tractor then drives the arc through it, curvature ``2 y / L_d^2`` (``y`` the
goal's lateral offset in the tractor's frame), clipped at the steering lock.

**Look-ahead rule:** ``L_d`` = half the tractor's body length
(``(front + rear) / 2``, about one wheelbase, the usual choice for pure
pursuit at walking pace), at least 10 controller steps. On a circle pure
pursuit is exact; it cuts in only where the line's curvature changes, by
less than ``L_d^2 / (8 R)`` where a straight meets an arc of radius R
(measured on every preset, ``tests/test_follow.py``). A longer look-ahead
cuts more: twice the rule's strays four times as far.

Reversing along a line (``reverse``)
------------------------------------
What a yard planner sketches for a dock approach: the line is the path of the
**last trailer's** axle, driven backwards from its first vertex to its last.
The chain starts straight with the last axle on the first vertex, travelling
along the first segment, and the reverse steering law
(:func:`planner.chain.reversing.reverse_track`, the LQR about the chain's
reverse equilibria, the law the search reverses with) steers the last
trailer along it, for one trailer and more. The deviations are the last
axle's; the first place the chain cannot hold the line is the first node
where a joint passes its limit (a jack-knife: the law stops there) or, with a
tolerance, where the last axle strays beyond it. Corners are judged against
the tightest radius the law holds the last trailer on
(``1 / ReverseSteering.max_curvature``) instead of the steering lock.
The steered chain is verified with verification's own checks, in legs:
replayed open loop, a reversing chain departs from the steered motion as
about ``exp(s / L)`` times any rounding (``L`` its shortest tongue), so one
replay of a 60 m line behind 1-2 m tongues jack-knifes where the law held
the line within centimetres. Each leg (at most :data:`LEG_TONGUES` shortest
tongues) is replayed from the pose and joint angles the law had where it
starts, halved until its replay ends within :data:`LEG_TOLERANCE` of the
steered chain, and the legs' reports are joined into one
(:attr:`FollowResult.legs` lists them). So the tractor path alone does not
reproduce the chain over a long reversed line: it is driven, as a driver
reverses, in closed loop (:func:`planner.analysis.tracking.track_path`
steers its reverse stretches by the same law).

A follow is a success only as driven: with ``track`` the followed path is
driven in closed loop, and a drive whose chain jack-knifes, touches an
obstacle, or (with a tolerance) strays from its planned track beyond it is
not FOLLOWED.

Untrackable corners
-------------------
Before driving, the line is read as a designer means it: every vertex is a
corner to be rounded by a fillet tangent to both adjacent segments, of the
largest radius that fits in half of each (so fillets never overlap) and that
keeps within ``corner_tolerance`` of the vertex. A densely drawn arc of radius
R gives R at each of its vertices; a sharp corner gives a small radius. Runs
of vertices whose radius is below the steering lock's ``1 / max_curvature``
are untrackable corners, named with their place and the radius they need.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field, replace

import numpy as np

from planner.analysis.tracking import TrackingOptions, TrackingResult, track_path
from planner.chain.jackknife import reverse_limits
from planner.chain.kinematics import ChainTrajectory
from planner.chain.offtracking import off_tracking
from planner.chain.reversing import ReverseLine, ReverseSteering, TrackResult, reverse_track
from planner.chain.trajectory import SpeedLimits, speed_profile
from planner.check.collision import ObstacleWorld
from planner.check.verification import VerificationReport, VerifyOptions, verify
from planner.core.outputs import to_jsonable
from planner.errors import ConfigError, VehicleError
from planner.io.lineio import DrawnLine, check_line_length, line_from_points
from planner.model.grid import OccupancyGrid
from planner.model.path import Pose, Segment, TractorPath, wrap_angle
from planner.model.vehicle import Vehicle

__all__ = [
    "Corner",
    "FollowOptions",
    "FollowResult",
    "FollowStatus",
    "Leg",
    "LostHold",
    "follow_line",
    "line_corners",
    "lookahead_distance",
    "pure_pursuit",
]

LOOKAHEAD_RULE = "L_d = half the tractor's body length, (front + rear) / 2, at least 10 controller steps"
REVERSE_SPAN_RULE = "the line's curvature averaged over 0.75 max(L_nf, 3 m), the last trailer's tongue L_nf"


class FollowStatus(str, enum.Enum):
    FOLLOWED = "followed"  # verified, every corner trackable (and within the tolerance, if one is given)
    UNTRACKABLE_CORNER = "untrackable_corner"
    VERIFICATION_FAILED = "verification_failed"
    OFF_LINE = "off_line"  # strays further than the requested tolerance
    INCOMPLETE = "incomplete"  # the tractor never reached the line's end
    CANNOT_HOLD = "cannot_hold"  # reversing, a joint passed its limit: the chain cannot hold the line from there


@dataclass(frozen=True)
class FollowOptions:
    """Parameters of :func:`follow_line` (lengths in m).

    Attributes
    ----------
    lookahead : float or None
        Pure pursuit look-ahead L_d; default :func:`lookahead_distance`.
    step : float
        Controller period in metres of tractor travel.
    corner_tolerance : float
        How far a rounded corner may stay from a drawn vertex (the line is a
        drawing, not a survey).
    tolerance : float or None
        Largest deviation of the tractor from the line accepted as followed;
        ``None`` reports the deviation without judging it.
    verify : VerifyOptions or None
        Options of the whole-chain verification.
    reverse : bool
        Reverse the chain with its last trailer's axle on the line (see the
        module docstring); ``lookahead`` is then the span the law averages the
        line's curvature over (default 0.75 max(L_nf, 3 m)).
    tracking : TrackingOptions or None
        How the followed path is then driven in closed loop
        (:func:`planner.analysis.tracking.track_path`: the tracker, the
        steering's lag and rate); default :class:`TrackingOptions`. The
        figures are reported beside the line's own.
    track : bool
        Drive the followed path in closed loop and report the figures
        (``follow`` on the command line does); ``False`` (the default here)
        leaves them out, as a drive of a long line takes seconds.
    """

    lookahead: float | None = None
    step: float = 0.05
    corner_tolerance: float = 0.1
    tolerance: float | None = None
    verify: VerifyOptions | None = None
    reverse: bool = False
    tracking: TrackingOptions | None = None
    track: bool = False

    def __post_init__(self):
        from planner.core.validate import LIMITS, length, real

        for name in ("lookahead", "tolerance"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, length(getattr(self, name), name, ConfigError))
        object.__setattr__(self, "step", real(self.step, "step", ConfigError, low=LIMITS.min_step, high=1.0,
                                              unit="m"))
        object.__setattr__(self, "corner_tolerance", length(self.corner_tolerance, "corner_tolerance", ConfigError))
        for name in ("reverse", "track"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(name, getattr(self, name), "must be true or false")
        if self.tracking is not None and not isinstance(self.tracking, TrackingOptions):
            raise ConfigError("tracking", self.tracking, "must be a TrackingOptions (planner.analysis.tracking)")


@dataclass(frozen=True)
class Corner:
    """A run of drawn vertices tighter than the steering lock.

    ``x, y`` and ``station`` (m along the line) locate its tightest vertex,
    ``station_start``/``station_end`` the run; ``turn`` is the line's total
    change of heading over it (rad, positive left); ``radius`` the largest
    radius (m) that rounds it within the corner tolerance; ``lock_radius`` the
    tightest the tractor can steer; ``deviation`` the tractor's largest
    distance from the line near it (m).
    """

    index: int
    x: float
    y: float
    station: float
    station_start: float
    station_end: float
    turn: float
    radius: float
    lock_radius: float
    deviation: float

    def describe(self) -> str:
        return (f"untrackable corner at ({self.x:.2f}, {self.y:.2f}), {self.station:.2f} m along the line: "
                f"turns {math.degrees(self.turn):+.1f} deg and needs a radius of {self.radius:.2f} m, "
                f"the steering lock allows {self.lock_radius:.2f} m at the least "
                f"(tractor strays {self.deviation:.2f} m there)")


@dataclass(frozen=True)
class LostHold:
    """Where a reversing chain first cannot hold the line: node ``s`` (m of tractor travel), the last axle's
    position ``x, y`` and ``station`` (m along the line), and why."""

    s: float
    x: float
    y: float
    station: float
    why: str

    def describe(self) -> str:
        return (f"the chain cannot hold the line from ({self.x:.2f}, {self.y:.2f}), {self.station:.2f} m along it "
                f"(s = {self.s:.2f} m): {self.why}")


# A reversing chain amplifies a small error by about exp(s / L) (L the shortest tongue), so its tractor path
# alone, replayed open loop, reproduces the steered chain only over some tongues; the steered line is verified
# in legs of at most this many shortest tongues, each replayed from the steered chain's joint angles where it
# starts, and a leg whose replay ends further from the steered chain than LEG_TOLERANCE is halved.
LEG_TONGUES = 5.0
LEG_TOLERANCE = 0.005  # m, at the last axle: verification's own replay tolerance
_SHORTEST_LEG_STEPS = 4


@dataclass(frozen=True)
class Leg:
    """One leg of a steered reverse line's verification: from tractor arc length ``s`` (m), the tractor's
    pose and the joint angles (rad) the steering law had there; ``departure`` (m) is how far the leg's
    open-loop replay ends from the steered chain (the most any joint's angle moves the last axle)."""

    s: float
    pose: Pose
    joint_angles: tuple[float, ...]
    departure: float


@dataclass(frozen=True)
class FollowResult:
    """The result of :func:`follow_line` (lengths m)."""

    status: FollowStatus
    reason: str
    line: DrawnLine = field(repr=False)
    lookahead: float
    lookahead_rule: str
    path: TractorPath = field(repr=False)
    report: VerificationReport = field(repr=False)
    corners: tuple[Corner, ...]
    max_deviation: float
    deviation_s: float
    deviation_xy: tuple[float, float]
    deviation_station: float
    reached_end: bool
    deviation: np.ndarray = field(repr=False)
    options: FollowOptions = field(default_factory=FollowOptions)
    lost: LostHold | None = None
    tracking: TrackingResult | None = field(default=None, repr=False)
    legs: tuple[Leg, ...] = ()

    @property
    def ok(self) -> bool:
        return self.status is FollowStatus.FOLLOWED

    def tracking_figures(self) -> dict | None:
        """The closed-loop drive of the followed path as JSON-ready values (None when it was not driven).

        ``tracker``, ``time_constant`` (s) and ``curvature_rate`` (1/(m s),
        None: the steering has only its lag) say how it was driven;
        ``max_deviation`` (m) is the largest distance of any unit's axle from
        its planned track, ``units`` each unit's (``deviation`` m, at planned
        arc length ``s`` m), ``end_error`` (m) the tractor's miss of the
        path's end and ``duration`` (s) the drive's time.
        """
        found = self.tracking
        if found is None:
            return None
        tracking = self.options.tracking or TrackingOptions()
        rate = tracking.curvature_rate if tracking.curvature_rate is not None else \
            self.report.vehicle.tractor.curvature_rate
        names = self.report.unit_names
        clearance = found.clearance if found.clearance is not None else np.full(len(names), math.inf)
        peaks = np.concatenate([[math.nan], found.peak_joint_angles])
        return {"tracker": tracking.tracker, "time_constant": tracking.time_constant, "curvature_rate": rate,
                "reverse": "the reverse law on the planned last trailer's track" if found.closed_loop_reverse else None,
                "max_deviation": found.max_deviation, "end_error": found.end_error, "duration": found.duration,
                "min_clearance": found.min_clearance, "jackknifed": found.jackknifed,
                "units": [{"unit": name, "deviation": float(d), "s": float(s), "clearance": float(c),
                           "peak_joint_angle_deg": None if u == 0 else math.degrees(float(peaks[u]))}
                          for u, (name, d, s, c) in enumerate(zip(names, found.deviation, found.deviation_s,
                                                                   clearance))]}

    def to_dict(self) -> dict:

        return to_jsonable({
            "status": self.status.value,
            "reason": self.reason,
            "line": {"source": self.line.source, "points": self.line.points, "length": self.line.length},
            "lookahead": self.lookahead,
            "lookahead_rule": self.lookahead_rule,
            "max_deviation": self.max_deviation,
            "deviation_at": {"s": self.deviation_s, "x": self.deviation_xy[0], "y": self.deviation_xy[1],
                             "station": self.deviation_station},
            "reached_end": self.reached_end,
            "corners": [{"index": c.index, "x": c.x, "y": c.y, "station": c.station,
                         "station_start": c.station_start, "station_end": c.station_end,
                         "turn_deg": math.degrees(c.turn), "radius": c.radius, "lock_radius": c.lock_radius,
                         "deviation": c.deviation, "message": c.describe()} for c in self.corners],
            "options": {"lookahead": self.options.lookahead, "step": self.options.step,
                        "corner_tolerance": self.options.corner_tolerance, "tolerance": self.options.tolerance,
                        "reverse": self.options.reverse},
            "follower": "last trailer, reversing" if self.options.reverse else "tractor",
            "lost_hold": None if self.lost is None else {"s": self.lost.s, "x": self.lost.x, "y": self.lost.y,
                                                         "station": self.lost.station, "why": self.lost.why,
                                                         "message": self.lost.describe()},
            "path_length": self.path.length,
            "verified_in_legs": [{"s": leg.s, "pose": {"x": leg.pose.x, "y": leg.pose.y, "yaw": leg.pose.yaw},
                                  "joint_angles": list(leg.joint_angles), "departure": leg.departure}
                                 for leg in self.legs],
            "tracking": self.tracking_figures(),
            "report": self.report.to_dict(),
        })

    def summary(self) -> str:
        lines = [f"follow: {self.status.value.upper()}  {self.reason}",
                 (f"  line {self.line.length:.2f} m ({len(self.line.points)} points), "
                  f"look-ahead {self.lookahead:.2f} m "
                 f"({self.lookahead_rule})"),
                 (f"  {'last trailer' if self.options.reverse else 'tractor'} strays at most "
                  f"{self.max_deviation:.3f} m from the line, at s = {self.deviation_s:.2f} m "
                  f"({self.deviation_xy[0]:.2f}, {self.deviation_xy[1]:.2f}), {self.deviation_station:.2f} m along it")]
        lines += ["  " + c.describe() for c in self.corners]
        if self.lost is not None:
            lines.append("  " + self.lost.describe())
        figures = self.tracking_figures()
        if figures is not None:
            worst = max(figures["units"], key=lambda u: u["deviation"])
            steering = (f"{figures['time_constant']:g} s lag" + (
                f", rate {figures['curvature_rate']:.3f} 1/(m s)" if figures["curvature_rate"] else ", no rate limit"))
            tracker = figures["tracker"] + (" tracker, reversing by the reverse law" if figures["reverse"] else
                                            " tracker")
            clear = (f"; least obstacle clearance {figures['min_clearance']:.3f} m"
                     if math.isfinite(figures["min_clearance"]) else "")
            lines.append(f"  driven in closed loop ({tracker}, steering {steering}): every unit "
                         f"within {figures['max_deviation']:.3f} m of its planned track (the most: {worst['unit']}, "
                         f"at s = {worst['s']:.2f} m); the tractor ends {figures['end_error']:.3f} m from the "
                         f"path's end{clear}")
        if len(self.legs) > 1:
            lines.append(f"  verified in {len(self.legs)} legs, each replayed from the steered chain's joint angles "
                         f"(a reversing chain's open-loop replay departs as exp(s / L)); the most a leg's replay "
                         f"ends off the steered chain: {max(leg.departure for leg in self.legs) * 1000:.1f} mm")
        lines.append(self.report.summary())
        return "\n".join(lines)


def lookahead_distance(vehicle: Vehicle, step: float = 0.05) -> float:
    """The look-ahead rule (m): half the tractor's body length, at least 10 controller steps."""
    return max(0.5 * float(vehicle.tractor.body.length), 10.0 * step)


def _vertex_radii(points: np.ndarray, tolerance: float):
    """Per interior vertex: signed deflection (rad) and the largest rounding radius (m)."""
    d = np.diff(points, axis=0)
    lengths = np.linalg.norm(d, axis=1)
    heading = np.arctan2(d[:, 1], d[:, 0])
    turn = wrap_angle(np.diff(heading))
    half = 0.5 * np.abs(turn)
    with np.errstate(divide="ignore", invalid="ignore"):
        fits = 0.5 * np.minimum(lengths[:-1], lengths[1:]) / np.tan(half)
        within = tolerance / (1.0 / np.cos(half) - 1.0)
    radius = np.where(half > 1e-12, np.minimum(fits, within), np.inf)
    return turn, radius


def line_corners(line: DrawnLine, lock_radius: float, tolerance: float = 0.1):
    """Runs of vertices whose rounding radius is below ``lock_radius`` (see the module docstring).

    Returns a list of ``(first, last, tightest)`` vertex indices and the
    per-vertex ``(turn, radius)`` arrays (interior vertices 1..N-2).
    """
    turn, radius = _vertex_radii(line.points, tolerance)
    tight = radius < lock_radius * (1 - 1e-9)
    runs = []
    k = 0
    while k < len(tight):
        if tight[k]:
            j = k
            while j + 1 < len(tight) and tight[j + 1]:
                j += 1
            t = k + int(np.argmin(radius[k:j + 1]))
            runs.append((k + 1, j + 1, t + 1))
            k = j + 1
        else:
            k += 1
    return runs, turn, radius


def _nearest(points, stations, p, j0, t0, window):
    """Nearest point of the line to ``p`` among segments from (j0, t0) on that start within ``window`` m.

    Progress only moves forward, so a line that passes a place twice is followed in order.
    """
    here = stations[j0] + t0 * (stations[j0 + 1] - stations[j0])
    j1 = int(np.searchsorted(stations, here + window, side="right"))
    j1 = min(max(j1, j0 + 1), len(points) - 1)
    a, b = points[j0:j1], points[j0 + 1:j1 + 1]
    d = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
    t[0] = max(t[0], t0)
    foot = a + t[:, None] * d
    k = int(np.argmin(np.linalg.norm(foot - p, axis=1)))
    return j0 + k, float(t[k])


def _goal(points, j, t, p, lookahead):
    """First point beyond (segment j, parameter t) at distance ``lookahead`` from p, else the line's end."""
    a = points[j] + t * (points[j + 1] - points[j])
    for k in range(j, len(points) - 1):
        b = points[k + 1]
        if np.linalg.norm(b - p) >= lookahead:
            d = b - a
            f = a - p
            qa, qb, qc = d @ d, 2 * f @ d, f @ f - lookahead * lookahead
            if qa < 1e-18:
                return b
            root = (-qb + math.sqrt(max(qb * qb - 4 * qa * qc, 0.0))) / (2 * qa)
            return a + min(max(root, 0.0), 1.0) * d
        a = b
    return points[-1]


def pure_pursuit(line: DrawnLine, lookahead: float, max_curvature: float, step: float = 0.05):
    """Drive the tractor's reference point along ``line`` by pure pursuit; returns (path, reached_end).

    The tractor starts on the first vertex heading along the first segment.
    Each ``step`` m it drives the constant curvature ``2 y / D^2`` towards the
    goal point (clipped at ``max_curvature``); consecutive equal curvatures are
    merged into one segment.
    """
    pts = line.points
    stations = line.stations
    d0 = pts[1] - pts[0]
    x, y, yaw = float(pts[0, 0]), float(pts[0, 1]), math.atan2(d0[1], d0[0])
    start = Pose(x, y, yaw)
    end_dir = (pts[-1] - pts[-2]) / np.linalg.norm(pts[-1] - pts[-2])
    curvatures: list[float] = []
    lengths: list[float] = []
    j, t = 0, 0.0
    max_steps = int(3 * line.length / step + 20 * lookahead / step) + 10
    reached = False
    for _ in range(max_steps):
        p = np.array([x, y])
        j, t = _nearest(pts, stations, p, j, t, lookahead + 2 * step)
        remaining = float((pts[-1] - p) @ end_dir)
        if j == len(pts) - 2 and remaining <= step:
            h = max(remaining, 0.0)
            reached = True
        else:
            h = step
        g = _goal(pts, j, t, p, lookahead) - p
        c, s = math.cos(yaw), math.sin(yaw)
        gx, gy = c * g[0] + s * g[1], -s * g[0] + c * g[1]
        dist2 = gx * gx + gy * gy
        kappa = 2.0 * gy / dist2 if dist2 > 1e-18 else 0.0
        kappa = max(-max_curvature, min(max_curvature, kappa))
        if h > 0:
            if curvatures and curvatures[-1] == kappa:
                lengths[-1] += h
            else:
                curvatures.append(kappa)
                lengths.append(h)
            half = 0.5 * kappa * h
            chord = h * (math.sin(half) / half if abs(half) > 1e-12 else 1.0)
            x += chord * math.cos(yaw + half)
            y += chord * math.sin(yaw + half)
            yaw += kappa * h
        if reached:
            break
    path = TractorPath(start, tuple(Segment(k, 1, h) for k, h in zip(curvatures, lengths)))
    return path, reached


def follow_line(
    vehicle: Vehicle,
    grid: OccupancyGrid,
    line: DrawnLine | np.ndarray,
    options: FollowOptions | None = None,
) -> FollowResult:
    """Follow a drawn line with the tractor and verify the whole chain on ``grid``.

    Parameters
    ----------
    vehicle : Vehicle
        The chain; its tractor's axle reference point follows the line.
    grid : OccupancyGrid
        The map the followed path is verified on.
    line : DrawnLine or array (N, 2)
        The drawn line in the map's world frame (m).
    options : FollowOptions, optional
        Look-ahead, step, corner tolerance, tolerance and the verification's
        options; default those of :class:`FollowOptions`.

    Returns
    -------
    FollowResult
        ``status`` FOLLOWED only when the chain passes verification, no corner
        is tighter than the steering lock and (if a tolerance is given) the
        tractor stays within it.

    Raises
    ------
    PathError
        A line that is not a valid drawn line, or longer than a path may be
        (checked before driving it).
    """
    import shapely

    options = options or FollowOptions()
    if not isinstance(line, DrawnLine):
        line = line_from_points(line)
    check_line_length(line)  # a DrawnLine built directly skipped the reader's checks
    if options.reverse:
        return _follow_reverse(vehicle, grid, line, options)
    lookahead = options.lookahead or lookahead_distance(vehicle, options.step)
    lock = vehicle.tractor.max_curvature
    lock_radius = 1.0 / lock if math.isfinite(lock) else 0.0
    path, reached = pure_pursuit(line, lookahead, lock, options.step)
    report = verify(vehicle, grid, path, options.verify)
    traj = report.trajectory
    drawn = shapely.LineString(line.points)
    tractor = shapely.points(traj.poses[:, 0, :2])
    deviation = shapely.distance(tractor, drawn)
    station = drawn.project(tractor)
    k = int(np.argmax(deviation))

    runs, turn, radius = line_corners(line, lock_radius, options.corner_tolerance)
    stations = line.stations
    corners = []
    for first, last, tightest in runs:
        reach = lookahead + lock_radius  # the tractor rounds a corner within about this of it
        near = (station >= stations[first] - reach) & (station <= stations[last] + reach)
        corners.append(Corner(
            index=tightest, x=float(line.points[tightest, 0]), y=float(line.points[tightest, 1]),
            station=float(stations[tightest]), station_start=float(stations[first]),
            station_end=float(stations[last]), turn=float(np.sum(turn[first - 1:last])),
            radius=float(radius[tightest - 1]), lock_radius=lock_radius,
            deviation=float(deviation[near].max()) if near.any() else math.nan))

    dev = float(deviation[k])
    if not reached:
        status, reason = FollowStatus.INCOMPLETE, "the tractor never reached the end of the line"
    elif corners:
        status = FollowStatus.UNTRACKABLE_CORNER
        reason = f"{len(corners)} untrackable corner(s); the first: " + corners[0].describe()
    elif not report.passed:
        status = FollowStatus.VERIFICATION_FAILED
        first = report.first_violation()
        reason = first.describe(report.unit_names) if first is not None else "verification failed"
    elif options.tolerance is not None and dev > options.tolerance:
        status = FollowStatus.OFF_LINE
        reason = f"the tractor strays {dev:.3f} m from the line, more than the tolerance {options.tolerance:.3f} m"
    else:
        status = FollowStatus.FOLLOWED
        reason = f"verified; the tractor stays within {dev:.3f} m of the line"
    tracking = _driven(vehicle, grid, path, report, options)
    if status is FollowStatus.FOLLOWED:
        status, reason = _drive_verdict(tracking, report, options) or (status, reason)
    return FollowResult(
        status=status, reason=reason, line=line, lookahead=float(lookahead),
        lookahead_rule=LOOKAHEAD_RULE if options.lookahead is None else "given",
        path=path, report=report, corners=tuple(corners), max_deviation=dev, deviation_s=float(traj.s[k]),
        deviation_xy=(float(traj.poses[k, 0, 0]), float(traj.poses[k, 0, 1])),
        deviation_station=float(station[k]), reached_end=reached, deviation=deviation, options=options,
        tracking=tracking,
    )


def _follow_reverse(vehicle: Vehicle, grid: OccupancyGrid, line: DrawnLine, options: FollowOptions) -> FollowResult:
    """:func:`follow_line` with ``options.reverse``: the last trailer's axle backs along the line."""
    import shapely

    if vehicle.n_trailers == 0:
        raise ConfigError("reverse", True, f"{vehicle.name} has no trailer to reverse along the line")
    limits = reverse_limits(vehicle)
    if not limits.reversible:  # plan's refusal (planner.chain.jackknife.require_reversible), in follow's words
        raise VehicleError("vehicle", vehicle.name, f"cannot be steered backwards: {limits.reason}; "
                                                    "follow the line forward (no --reverse)")
    pts = line.points
    d0 = pts[1] - pts[0]
    travel = math.atan2(d0[1], d0[0])
    # the straight chain with its last axle on the first vertex, reversing along the first segment
    ahead = float(np.sum(vehicle.hitch_offsets + vehicle.tongues))
    start = Pose(float(pts[0, 0]) - ahead * math.cos(travel), float(pts[0, 1]) - ahead * math.sin(travel),
                 float(wrap_angle(travel + math.pi)))
    lock = float(vehicle.tractor.max_curvature)
    gamma = lock if math.isfinite(lock) else 1.0 / float(np.min(vehicle.tongues))
    # with a steering rate the law steers within it (clothoid steps), so that the followed path can be
    # driven at the speed limits' top speed; without one, arcs as before
    sharpness = vehicle.tractor.sharpness_limit(SpeedLimits().max_speed)
    try:
        law = ReverseSteering.of(vehicle, gamma, sharpness)
    except VehicleError as exc:  # reversible by its limits, yet no stabilising gain at this lock
        raise VehicleError("vehicle", vehicle.name, "cannot be steered backwards: no reverse steering law "
                                                    f"stabilises it at the tractor's lock {gamma:.3f} 1/m; "
                                                    "follow the line forward (no --reverse)") from exc
    span = options.lookahead or 0.75 * max(float(vehicle.tongues[-1]), 3.0)
    state = np.concatenate([[start.x, start.y, start.yaw], np.zeros(vehicle.n_trailers)])
    track = reverse_track(vehicle, state, ReverseLine(pts), gamma=gamma, step=options.step,
                          max_length=3.0 * line.length + 10.0 * ahead, lookahead=span, law=law,
                          sharpness=sharpness)
    segments = _steps(track, 0, len(track.curvature))
    path = TractorPath(start, segments)
    report, legs = _verify_steered(vehicle, grid, track, options.verify)
    traj = report.trajectory
    drawn = shapely.LineString(pts)
    last = shapely.points(traj.poses[:, -1, :2])
    deviation = shapely.distance(last, drawn)
    station = drawn.project(last)
    k = int(np.argmax(deviation))

    min_radius = 1.0 / law.max_curvature
    runs, turn, radius = line_corners(line, min_radius, options.corner_tolerance)
    stations = line.stations
    corners = []
    for first, last_v, tightest in runs:
        reach = span + min_radius
        near = (station >= stations[first] - reach) & (station <= stations[last_v] + reach)
        corners.append(Corner(
            index=tightest, x=float(pts[tightest, 0]), y=float(pts[tightest, 1]), station=float(stations[tightest]),
            station_start=float(stations[first]), station_end=float(stations[last_v]),
            turn=float(np.sum(turn[first - 1:last_v])), radius=float(radius[tightest - 1]), lock_radius=min_radius,
            deviation=float(deviation[near].max()) if near.any() else math.nan))

    lost = None
    if track.jackknifed:
        over = np.abs(traj.joint_angles[-1]) - vehicle.joint_limits
        j = int(np.argmax(over))
        lost = LostHold(float(traj.s[-1]), float(traj.poses[-1, -1, 0]), float(traj.poses[-1, -1, 1]),
                        float(station[-1]), f"joint {j + 1} passes its limit "
                        f"({math.degrees(abs(traj.joint_angles[-1, j])):.1f} deg > "
                        f"{math.degrees(vehicle.joint_limits[j]):.1f} deg): a jack-knife")
    elif options.tolerance is not None and np.any(deviation > options.tolerance):
        i = int(np.argmax(deviation > options.tolerance))
        lost = LostHold(float(traj.s[i]), float(traj.poses[i, -1, 0]), float(traj.poses[i, -1, 1]), float(station[i]),
                        f"the last trailer strays beyond the tolerance {options.tolerance:.3f} m")
    dev = float(deviation[k])
    if track.jackknifed:
        assert lost is not None
        status, reason = FollowStatus.CANNOT_HOLD, lost.describe()
    elif not track.reached:
        status, reason = FollowStatus.INCOMPLETE, "the last trailer never reached the end of the line"
    elif corners:
        status = FollowStatus.UNTRACKABLE_CORNER
        reason = f"{len(corners)} untrackable corner(s) in reverse; the first: " + corners[0].describe()
    elif not report.passed:
        status = FollowStatus.VERIFICATION_FAILED
        first = report.first_violation()
        reason = first.describe(report.unit_names) if first is not None else "verification failed"
    elif options.tolerance is not None and dev > options.tolerance:
        status = FollowStatus.OFF_LINE
        reason = (f"the last trailer strays {dev:.3f} m from the line, more than the tolerance "
                  f"{options.tolerance:.3f} m")
    else:
        status = FollowStatus.FOLLOWED
        reason = f"verified; reversing, the last trailer stays within {dev:.3f} m of the line"
    tracking = _driven(vehicle, grid, path, report, options)
    if status is FollowStatus.FOLLOWED:
        status, reason = _drive_verdict(tracking, report, options) or (status, reason)
    return FollowResult(
        status=status, reason=reason, line=line, lookahead=float(span),
        lookahead_rule=REVERSE_SPAN_RULE if options.lookahead is None else "given",
        path=path, report=report, corners=tuple(corners), max_deviation=dev, deviation_s=float(traj.s[k]),
        deviation_xy=(float(traj.poses[k, -1, 0]), float(traj.poses[k, -1, 1])),
        deviation_station=float(station[k]), reached_end=track.reached, deviation=deviation, options=options,
        lost=lost, tracking=tracking, legs=legs,
    )


def _drive_verdict(tracking: TrackingResult | None, report: VerificationReport,
                   options: FollowOptions) -> tuple[FollowStatus, str] | None:
    """Why the closed-loop drive of a followed path is not a success (None: it is, or it was not driven).

    A follow is a success only as driven: the driven chain must keep every
    joint within its limit, every unit clear of the obstacles (clearance
    above zero: the verified path keeps the margin, the drive may eat into
    it but not through it) and, with a tolerance, every unit within it of
    its planned track.
    """
    if tracking is None:
        return None
    names = report.unit_names
    if tracking.jackknifed:
        over = np.abs(tracking.chain.joint_angles) > tracking.joint_limits
        k = int(np.argmax(over.any(axis=1)))  # the first node past a limit: the drive is lost from there
        j = int(np.argmax(over[k]))
        x, y = tracking.chain.poses[k, -1, :2]
        return FollowStatus.CANNOT_HOLD, (
            f"driven in closed loop, joint {j + 1} passes its limit {math.degrees(tracking.joint_limits[j]):.1f} deg "
            f"at s = {tracking.chain.s[k]:.2f} m, the last axle at ({x:.2f}, {y:.2f}): a jack-knife")
    if tracking.clearance is not None and tracking.min_clearance <= 0.0:
        u = int(np.argmin(tracking.clearance))
        assert tracking.clearance_s is not None
        return FollowStatus.VERIFICATION_FAILED, (
            f"driven in closed loop, {names[u]} touches an obstacle or the map's edge "
            f"(clearance {tracking.clearance[u]:.3f} m at s = {tracking.clearance_s[u]:.2f} m)")
    if options.tolerance is not None and tracking.max_deviation > options.tolerance:
        u = int(np.argmax(tracking.deviation))
        return FollowStatus.OFF_LINE, (
            f"driven in closed loop, {names[u]} strays {tracking.deviation[u]:.3f} m from its planned track "
            f"(at s = {tracking.deviation_s[u]:.2f} m), more than the tolerance {options.tolerance:.3f} m")
    return None


def _driven(vehicle: Vehicle, grid: OccupancyGrid, path: TractorPath, report: VerificationReport,
            options: FollowOptions) -> TrackingResult | None:
    """The followed path driven in closed loop (issue 21's "checked as driven"), or None when not asked.

    The drive starts as the path does, with the chain's start joints, so the
    deviations are the tracker's and the steering's alone. The speed is the
    speed limits' profile without the steering-rate term: the followed path
    is pure pursuit's staircase of short arcs, and a profile that slowed for
    every step of it would crawl; at full speed the rate-limited steering
    has to keep up with the line itself. Reversing, the path is the reverse
    law's, which steers within the steering rate at that top speed (clothoid
    steps; arcs at the lock of a vehicle without a rate): driven at full speed
    behind the law's arcs, 10 of 27 reversed drawn lines jack-knifed in the
    drive, behind its clothoids 1 of 27 (the rate-limited law itself lost 2
    more, a three-trailer chain on two approaches, reported as CANNOT_HOLD).
    """
    if not options.track or path.length <= 0.0:
        return None
    start_joints = tuple(float(a) for a in report.trajectory.joint_angles[0])
    profile = speed_profile(report.trajectory, SpeedLimits())
    # reversing, the verified chain is the steered one (a long reverse is not reproducible open loop)
    return track_path(vehicle, path, profile, options=options.tracking, initial_joint_angles=start_joints,
                      planned=report.trajectory if options.reverse else None, grid=grid)



def _verify_steered(vehicle: Vehicle, grid: OccupancyGrid, track: TrackResult,
                    options: VerifyOptions | None) -> tuple[VerificationReport, tuple[Leg, ...]]:
    """Verify the chain as the reverse law steered it, leg by leg (see :data:`LEG_TONGUES`).

    Every leg is checked by :func:`planner.check.verification.verify` itself,
    replayed from the steered chain's pose and joint angles where the leg
    starts; the reports are joined into one along the whole line (arc
    lengths from the line's start, the tightest clearances and peaks over
    all legs, off-tracking of the joined chain). A leg whose replay departs
    from the steered chain by more than :data:`LEG_TOLERANCE` at its end is
    halved until it does not (or is a few steps long, and is taken as it is).
    """
    options = options or VerifyOptions()
    world = ObstacleWorld(grid)
    step = float(track.step)
    K = len(track.curvature)
    reach = float(np.sum(np.abs(vehicle.hitch_offsets)) + np.sum(vehicle.tongues))
    first = max(_SHORTEST_LEG_STEPS, int(LEG_TONGUES * float(np.min(vehicle.tongues)) / step))
    reports: list[tuple[int, VerificationReport]] = []
    legs: list[Leg] = []
    k = 0
    while k < K or not reports:
        m = min(first, K - k) if K else 0
        while True:
            pose = Pose(*(float(v) for v in track.tractor[k]))
            joints = tuple(float(a) for a in track.joints[k])
            segs = _steps(track, k, k + m)
            report = verify(vehicle, grid, TractorPath(pose, segs),
                            replace(options, initial_joint_angles=joints), world=world)
            miss = float(np.max(np.abs(report.trajectory.joint_angles[-1] - track.joints[k + m]))) * reach
            if miss <= LEG_TOLERANCE or m <= _SHORTEST_LEG_STEPS:
                break
            m = max(_SHORTEST_LEG_STEPS, m // 2)
        reports.append((k, report))
        legs.append(Leg(k * step, pose, joints, miss))
        k += max(m, 1)
    if len(reports) == 1:
        return reports[0][1], tuple(legs)
    return _joined(vehicle, reports, step, track), tuple(legs)


def _steps(track: TrackResult, first: int, end: int) -> tuple[Segment, ...]:
    """The steered path's steps ``first`` to ``end`` as reverse segments: an arc each, or a clothoid under a
    rate limit (a zero-length segment when there are none)."""
    step = float(track.step)
    ends = track.curvature_end
    segs = tuple(Segment(float(track.curvature[k]), -1, step,
                         curvature_end=None if ends is None or ends[k] == track.curvature[k] else float(ends[k]))
                 for k in range(first, end))
    return segs or (Segment(0.0, -1, 0.0),)


def _joined(vehicle: Vehicle, reports: list[tuple[int, VerificationReport]], step: float,
            track: TrackResult) -> VerificationReport:
    """The legs' reports as one report of the whole line (arc lengths from its start)."""
    parts, violations, warnings = [], [], []
    clear = list(reports[0][1].obstacle_clearance)
    inter = (reports[0][1].interunit_clearance, reports[0][1].interunit_pair, reports[0][1].interunit_s)
    peaks = np.zeros(vehicle.n_trailers)
    for i, (k, rep) in enumerate(reports):
        s0 = k * step
        t = rep.trajectory
        keep = slice(0 if i == 0 else 1, None)  # a leg's first node is the previous leg's last
        parts.append((t.s[keep] + s0, t.poses[keep], t.joint_angles[keep], t.hitches[keep], t.curvature[keep],
                      t.direction[keep], t.speed_ratio[keep]))
        violations += [replace(v, s_start=v.s_start + s0, s_end=v.s_end + s0, s=v.s + s0) for v in rep.violations]
        for u, c in enumerate(rep.obstacle_clearance):
            if i == 0 or c.clearance < clear[u].clearance:
                clear[u] = replace(c, s=c.s + s0)
        if rep.interunit_clearance < inter[0]:
            inter = (rep.interunit_clearance, rep.interunit_pair, rep.interunit_s + s0)
        peaks = np.maximum(peaks, rep.peak_joint_angles)
        warnings += [w for w in rep.warnings if w not in warnings]
    traj = ChainTrajectory(*(np.concatenate([p[f] for p in parts]) for f in range(7)))
    off, off_s, off_series = off_tracking(traj)
    first = reports[0][1]
    violations.sort(key=lambda v: (v.s_start, v.unit))
    return replace(first, passed=not violations, violations=tuple(violations),
                   obstacle_clearance=tuple(clear), interunit_clearance=inter[0], interunit_pair=inter[1],
                   interunit_s=inter[2], peak_joint_angles=peaks, max_off_tracking=off, max_off_tracking_s=off_s,
                   off_tracking=off_series, step=min(rep.step for _, rep in reports), trajectory=traj,
                   warnings=tuple(warnings),
                   options=replace(first.options, initial_joint_angles=tuple(float(a) for a in track.joints[0])))
