"""Whole-chain verification of a tractor path on a map.

:func:`verify` simulates the chain along the path at a step tied to the map's
cell size and checks, for every unit and every node: the joint limits, the
unit's clearance to obstacles (outside the map counts as an obstacle), and
the clearance between units (see :mod:`planner.chain.interunit` for what that means
for adjacent units). It returns a frozen :class:`VerificationReport`: pass or
fail, every violation with where and by how much, and the figures a reviewer
asks for (clearances, peak joint angles, off-tracking from
:mod:`planner.chain.offtracking`, swept envelopes).

Obstacle clearance is decided in two stages, like Nav2's footprint checks: a
cheap conservative bound from the distance field and covering circles screens
every node; the exact fcl distance is computed only where that bound cannot
prove the required clearance, and for the nodes that can hold a unit's minimum.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any

import numpy as np

from planner.chain.interunit import (
    effective_joint_limits,
    joint_contacts,
    nonadjacent_clearance,
    unit_centres,
    unit_corners,
)
from planner.chain.kinematics import ChainTrajectory, simulate
from planner.chain.offtracking import off_tracking
from planner.core.budget import checkpoint
from planner.core.outputs import to_jsonable
from planner.core.validate import LIMITS, boolean, length, real
from planner.errors import ConfigError, PathError
from planner.io.geojson import report_geojson
from planner.model.grid import OccupancyGrid
from planner.model.path import PathNodes, SampledPath, TractorPath, joints_agree
from planner.model.vehicle import Vehicle

from .collision import ObstacleWorld, box_distance
from .footprint import clearance_lower_bound
from .relief import EndRelief

__all__ = [
    "DEFAULT_OBSTACLE_CLEARANCE",
    "ViolationKind",
    "Violation",
    "UnitClearance",
    "VerifyOptions",
    "VerificationReport",
    "verify",
    "clearance_series",
]


DEFAULT_OBSTACLE_CLEARANCE = 0.10
"""m: the obstacle clearance every unit keeps unless told otherwise. Real-map paths planned
at 0 m passed racks at 1.5-9 cm, legal but not what anyone drives; at 0.10 m every bundled
query still plans (fixed seeds, ``max_iterations``; see the README's clearance table)."""


_NEAR_MISS = 0.02  # m: a shortfall up to this is reported as "misses by N mm"


class ViolationKind(str, enum.Enum):
    """What a :class:`Violation` is about.

    ``JOINT_LIMIT``: ``|theta_i|`` beyond the joint's effective limit (rad);
    ``UNIT_OBSTACLE``: a unit's clearance to an obstacle below the required
    one (m); ``UNIT_UNIT``: two units' clearance below the required one (m);
    ``OUTSIDE_MAP``: a body corner outside the map (m outside).
    """

    JOINT_LIMIT = "joint_limit"
    UNIT_OBSTACLE = "unit_obstacle"
    UNIT_UNIT = "unit_unit"
    OUTSIDE_MAP = "outside_map"


@dataclass(frozen=True)
class Violation:
    """One contiguous stretch of path over which one check fails.

    ``s_start``/``s_end`` bound the stretch (m of tractor arc length); ``s``,
    ``x``, ``y`` locate its worst node; ``value`` is the worst measured value
    and ``limit`` what was required: rad for joint limits, m for clearances
    (value < limit). ``side`` is ``"left"``/``"right"`` of the tractor's
    heading for obstacle contacts.
    """

    kind: ViolationKind
    unit: int
    other: int | None
    s_start: float
    s_end: float
    s: float
    x: float
    y: float
    value: float
    limit: float
    side: str | None = None
    obstacle_xy: tuple[float, float] | None = None

    def describe(self, unit_names: Sequence[str], *, short: bool = False) -> str:
        """One line for people: which unit(s), what, by how much, where.

        Parameters
        ----------
        unit_names : sequence of str
            Name of every unit, tractor first (``VerificationReport.unit_names``).
        short : bool
            A label for a picture or a recording (units, what and by how much,
            degrees as ``°``), without the place.

        Examples
        --------
        >>> v = Violation(ViolationKind.JOINT_LIMIT, 1, 0, 2.0, 3.0, 2.5, 1.0, 0.5, 0.9, 0.8)
        >>> v.describe(("tractor", "trailer 1"))
        'trailer 1: joint angle 51.6 deg exceeds its limit 45.8 deg at s = 2.50 m (1.00, 0.50), from s = 2.00 to 3.00 m'
        >>> v.describe(("tractor", "trailer 1"), short=True)
        'trailer 1: joint 51.6° > 45.8°'
        """
        name = unit_names[self.unit]
        pair = f"{name} and {unit_names[self.other]}" if self.other is not None else name
        if short:
            if self.kind is ViolationKind.JOINT_LIMIT:
                return f"{name}: joint {math.degrees(self.value):.1f}° > {math.degrees(self.limit):.1f}°"
            if self.kind is ViolationKind.OUTSIDE_MAP:
                return f"{name}: outside the map by {-self.value:.2f} m"
            if self.kind is ViolationKind.UNIT_UNIT:
                if self.limit <= 0:
                    return f"{pair}: bodies touch"
                return f"{pair}: clearance {self.value:.2f} m < {self.limit:.2f} m"
            return f"{name}: obstacle clearance {self.value:.2f} m < {self.limit:.2f} m"
        where = f"s = {self.s:.2f} m ({self.x:.2f}, {self.y:.2f})"
        span = f"from s = {self.s_start:.2f} to {self.s_end:.2f} m"
        if self.kind is ViolationKind.JOINT_LIMIT:
            return (f"{name}: joint angle {math.degrees(self.value):.1f} deg exceeds its limit "
                    f"{math.degrees(self.limit):.1f} deg at {where}, {span}")
        if self.kind is ViolationKind.UNIT_UNIT:
            return self._near_miss(name, where) + (
                f"{pair}: clearance {self.value:.3f} m < {self.limit:.3f} m at {where}, {span}")
        if self.kind is ViolationKind.OUTSIDE_MAP:
            return f"{name}: leaves the map by {-self.value:.3f} m at {where}, {span}"
        text = (f"{name}: obstacle on its {self.side}, clearance {self.value:.3f} m < {self.limit:.3f} m "
                f"at {where}, {span}")
        return self._near_miss(name, where) + text

    def _near_miss(self, name: str, where: str) -> str:
        # a clearance short by millimetres is said first and plainly: the fix is different
        # (a little more clearance, a margin) from that of a real collision
        short = self.limit - self.value
        if 0.0 < short < _NEAR_MISS:
            mm = 1000.0 * short
            return f"{name} misses by {mm:.0f} mm at {where}; " if mm >= 1.0 else \
                f"{name} misses by {mm:.2f} mm at {where}; "
        return ""


@dataclass(frozen=True)
class UnitClearance:
    """A unit's smallest obstacle clearance (m) along the path, and where.

    ``s`` is the tractor's arc length there, ``x``, ``y`` the unit's axle;
    ``body_xy`` and ``obstacle_xy`` are the nearest points of the body and of
    the obstacle (world frame, m; ``None`` when no obstacle is in reach).
    """

    unit: int
    clearance: float
    s: float
    x: float
    y: float
    body_xy: tuple[float, float] | None = None
    obstacle_xy: tuple[float, float] | None = None


@dataclass(frozen=True)
class VerifyOptions:
    """Parameters of :func:`verify` (lengths in m).

    Attributes
    ----------
    step : float or None
        Node spacing along the tractor path; default half the cell size,
        within [0.005, 0.05].
    obstacle_clearance : float
        Clearance every unit must keep to obstacles, default
        :data:`DEFAULT_OBSTACLE_CLEARANCE` (0.10 m: what a driver keeps from a
        rack or a wall; 0 allows touching).
    tractor_obstacle_clearance, trailer_obstacle_clearance : float or None
        The same for the tractor only or for every trailer; ``None`` takes
        ``obstacle_clearance``. See :meth:`required_clearance`.
    unit_clearance : float
        Clearance required between units (outside hitch regions).
    check_joint_limits : bool
        Check ``|theta_i|`` against each joint's effective limit (stop or body contact).
    initial_joint_angles : tuple of float or None
        Joint angles at the start (rad); default those the path records
        (``start_joint_angles``, read from a plan's output), else a straight
        chain. Given and recorded angles that disagree are an error.
    steering_limit : float or None
        gamma_0m (1/m, eq. (9) of Martínez et al. 2008) of the vehicle: the report warns where the
        path steers tighter (see :attr:`VerificationReport.warnings`). ``None``:
        no such check (verification itself never runs the steering analysis).
    relief : EndRelief or None
        Units whose start (or goal) is clear but inside their margin: near
        that end they must keep the clearance they have there, rising to the
        required one as they leave it (:mod:`planner.check.relief`).
    """

    step: float | None = None
    obstacle_clearance: float = DEFAULT_OBSTACLE_CLEARANCE
    unit_clearance: float = 0.0
    check_joint_limits: bool = True
    initial_joint_angles: tuple[float, ...] | None = None
    steering_limit: float | None = None
    tractor_obstacle_clearance: float | None = None
    trailer_obstacle_clearance: float | None = None
    relief: EndRelief | None = None

    def __post_init__(self):
        if self.step is not None:
            object.__setattr__(self, "step", real(self.step, "step", ConfigError, low=LIMITS.min_step, high=10.0,
                                                  unit="m"))
        for name in ("obstacle_clearance", "unit_clearance"):
            object.__setattr__(self, name, length(getattr(self, name), name, ConfigError, zero=True))
        for name in ("tractor_obstacle_clearance", "trailer_obstacle_clearance"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, length(getattr(self, name), name, ConfigError, zero=True))
        object.__setattr__(self, "check_joint_limits", boolean(self.check_joint_limits, "check_joint_limits",
                                                               ConfigError))
        if self.initial_joint_angles is not None:
            angles = self.initial_joint_angles
            if not isinstance(angles, (tuple, list)) or len(angles) > LIMITS.max_trailers:
                raise ConfigError("initial_joint_angles", angles, "must be a tuple of one angle (rad) per trailer")
            object.__setattr__(self, "initial_joint_angles", tuple(
                real(a, f"initial_joint_angles[{k}]", ConfigError, low=-math.pi, high=math.pi, unit="rad")
                for k, a in enumerate(angles)))
        if self.steering_limit is not None:
            object.__setattr__(self, "steering_limit", real(self.steering_limit, "steering_limit", ConfigError,
                                                            low=0.0, allow_inf=True, unit="1/m"))
        if self.relief is not None and not isinstance(self.relief, EndRelief):
            raise ConfigError("relief", self.relief, "must be an EndRelief (planner.check.relief) or None")

    def required_clearance(self, unit: int) -> float:
        """Obstacle clearance (m) unit ``unit`` must keep (0 is the tractor, 1.. the trailers)."""
        own = self.tractor_obstacle_clearance if unit == 0 else self.trailer_obstacle_clearance
        return float(self.obstacle_clearance if own is None else own)

    def least_clearance(self, unit: int) -> float:
        """The least obstacle clearance (m) unit ``unit`` keeps anywhere: the required one, or its relieved end's."""
        floor = self.relief.floor(unit) if self.relief else None
        need = self.required_clearance(unit)
        return need if floor is None else min(need, floor)

    def resolved_step(self, grid: OccupancyGrid, path_length: float | None = None) -> float:
        """The node spacing: ``step``, or half a cell within [0.005, 0.05] m.

        The default is coarsened to ``2 * path_length / max_nodes`` when it
        would sample the path at more than half of
        :attr:`planner.core.validate.Limits.max_nodes` nodes (bounded memory; the
        other half is left for segment ends). An explicit ``step`` is never
        changed: the path sampler refuses one that needs too many nodes.

        Parameters
        ----------
        grid : OccupancyGrid
            The map to verify on.
        path_length : float, optional
            Length (m) of the path to sample, for the coarsening.

        Returns
        -------
        float
            The spacing (m).
        """
        if self.step is not None:
            return float(self.step)
        default = float(min(0.05, max(0.005, 0.5 * grid.resolution)))
        if path_length is not None and path_length / default > 0.5 * LIMITS.max_nodes:
            default = 2.0 * float(path_length) / LIMITS.max_nodes
        return default


@dataclass(frozen=True)
class VerificationReport:
    """The result of :func:`verify`. Lengths in m, angles in rad."""

    passed: bool
    violations: tuple[Violation, ...]
    obstacle_clearance: tuple[UnitClearance, ...]
    interunit_clearance: float
    interunit_pair: tuple[int, int] | None
    interunit_s: float
    peak_joint_angles: np.ndarray
    joint_limits: np.ndarray
    max_off_tracking: np.ndarray
    max_off_tracking_s: np.ndarray
    off_tracking: np.ndarray = field(repr=False)
    options: VerifyOptions
    step: float
    unit_names: tuple[str, ...]
    vehicle: Vehicle = field(repr=False)
    trajectory: ChainTrajectory = field(repr=False)
    warnings: tuple[str, ...] = ()

    @property
    def min_obstacle_clearance(self) -> float:
        return min((c.clearance for c in self.obstacle_clearance), default=math.inf)

    @property
    def tightest(self) -> UnitClearance | None:
        """The tightest point of the path: the unit closest to an obstacle, by how much and where."""
        finite = [c for c in self.obstacle_clearance if math.isfinite(c.clearance)]
        return min(finite, key=lambda c: c.clearance, default=None)

    def describe_tightest(self) -> str:
        """``"tightest: trailer 3, 0.104 m at s = 12.30 m (4.10, 7.20)"`` (the body's nearest point)."""
        t = self.tightest
        if t is None:
            return "tightest: no obstacle within reach"
        x, y = t.body_xy if t.body_xy is not None else (t.x, t.y)
        return (f"tightest: {self.unit_names[t.unit]}, {t.clearance:.3f} m from an obstacle "
                f"at s = {t.s:.2f} m ({x:.2f}, {y:.2f})")

    def first_violation(self) -> Violation | None:
        return min(self.violations, key=lambda v: v.s_start, default=None)

    @cached_property
    def envelopes(self) -> tuple[Any, ...]:
        """Each unit's swept envelope as a shapely polygon (world frame)."""
        import shapely

        traj = self.trajectory
        every = max(1, int(round(0.05 / self.step)))
        idx = np.unique(np.concatenate([np.arange(0, len(traj.s), every), [len(traj.s) - 1]]))
        corners = unit_corners(self.vehicle, traj.poses[idx])  # (K, units, 4, 2)
        out = []
        for u in range(self.vehicle.n_units):
            c = corners[:, u]
            # hull of consecutive footprints covers the sweep between the sampled nodes
            pairs = np.concatenate([c[:-1], c[1:]], axis=1) if len(c) > 1 else c
            hulls = shapely.convex_hull(shapely.multipoints(pairs))
            out.append(shapely.union_all(hulls))
        return tuple(out)

    def to_geojson(self, *, start=None, goal=None, provenance: dict | None = None) -> dict:
        """Envelopes, tracks, poses and violations as RFC 7946 GeoJSON (see :mod:`planner.io.geojson`)."""

        return report_geojson(self, start=start, goal=goal, provenance=provenance)

    def to_dict(self) -> dict:
        return to_jsonable({
            "passed": self.passed,
            "step": self.step,
            "violations": [
                {"kind": v.kind.value, "unit": v.unit, "unit_name": self.unit_names[v.unit], "other": v.other,
                 "s_start": v.s_start, "s_end": v.s_end, "s": v.s, "x": v.x, "y": v.y, "value": v.value,
                 "limit": v.limit, "side": v.side, "obstacle_xy": v.obstacle_xy,
                 "message": v.describe(self.unit_names)}
                for v in self.violations
            ],
            "obstacle_clearance": [
                {"unit": c.unit, "unit_name": self.unit_names[c.unit], "clearance": c.clearance,
                 "s": c.s, "x": c.x, "y": c.y, "body_xy": c.body_xy, "obstacle_xy": c.obstacle_xy}
                for c in self.obstacle_clearance
            ],
            "tightest": None if self.tightest is None else {
                "unit": self.tightest.unit, "unit_name": self.unit_names[self.tightest.unit],
                "clearance": self.tightest.clearance, "s": self.tightest.s, "body_xy": self.tightest.body_xy,
                "obstacle_xy": self.tightest.obstacle_xy},
            "warnings": list(self.warnings),
            "interunit_clearance": self.interunit_clearance,
            "interunit_pair": self.interunit_pair,
            "interunit_s": self.interunit_s,
            "peak_joint_angles_deg": np.degrees(self.peak_joint_angles),
            "joint_limits_deg": np.degrees(self.joint_limits),
            "max_off_tracking": self.max_off_tracking,
            "max_off_tracking_s": self.max_off_tracking_s,
            "options": {
                "step": self.options.step,
                "obstacle_clearance": self.options.obstacle_clearance,
                "tractor_obstacle_clearance": self.options.required_clearance(0),
                "trailer_obstacle_clearance": self.options.required_clearance(1),
                "unit_clearance": self.options.unit_clearance,
                "check_joint_limits": self.options.check_joint_limits,
                "initial_joint_angles": self.options.initial_joint_angles,
                **({"relief": self.options.relief.to_dict()} if self.options.relief else {}),
            },
        })

    def summary(self) -> str:
        lines = [f"verification: {'PASS' if self.passed else 'FAIL'}  "
                 f"({len(self.trajectory.s)} nodes, step {self.step:.3f} m, "
                 f"path {self.trajectory.s[-1]:.2f} m)"]
        for v in sorted(self.violations, key=lambda v: v.s_start):
            lines.append("  violation  " + v.describe(self.unit_names))
        for w in self.warnings:
            lines.append("  warning    " + w)
        lines.append("unit                 min obstacle clearance     at s      peak |theta|  limit    "
                     "max off-tracking")
        for u, c in enumerate(self.obstacle_clearance):
            if u == 0:
                joint, offt = "", ""
            else:
                joint = (f"{math.degrees(self.peak_joint_angles[u - 1]):8.1f} deg"
                         f" {math.degrees(self.joint_limits[u - 1]):5.1f} deg")
                offt = f"{self.max_off_tracking[u - 1]:8.3f} m"
            lines.append(f"{self.unit_names[u]:<20} {c.clearance:12.3f} m {c.s:12.2f} m  {joint:<24}  {offt}")
        lines.append(self.describe_tightest())
        if self.interunit_pair is not None:
            a, b = self.interunit_pair
            lines.append(f"closest units: {self.unit_names[a]} / {self.unit_names[b]}, "
                         f"{self.interunit_clearance:.3f} m at s = {self.interunit_s:.2f} m")
        return "\n".join(lines)


def _finite(x):
    x = float(x)
    return x if math.isfinite(x) else None


def clearance_series(report: VerificationReport, grid: OccupancyGrid,
                     idx: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Cheap obstacle clearance of every unit along the path: a lower bound, not the exact value.

    Looks the distance field up at each unit's covering circles, minus their
    radius (:func:`planner.check.footprint.clearance_lower_bound`), the bound that
    :func:`verify` screens every node with; the exact minimum of each unit is
    in ``report.obstacle_clearance``.

    Parameters
    ----------
    report : VerificationReport
    grid : OccupancyGrid
        The map the report was made on.
    idx : ndarray of int, optional
        Nodes of ``report.trajectory`` to evaluate; default every node.

    Returns
    -------
    s : ndarray (K,)
        Tractor arc length (m) of the evaluated nodes.
    clearance : ndarray (K, n+1)
        Lower bound (m) of every unit's clearance; negative inside obstacles.
    """
    traj = report.trajectory
    if idx is None:
        idx = np.arange(len(traj.s))
    poses = traj.poses[idx]
    centres = unit_centres(report.vehicle, poses)
    out = np.empty((len(idx), traj.poses.shape[1]))
    for u, body in enumerate(report.vehicle.bodies):
        out[:, u] = clearance_lower_bound(grid, centres[:, u], poses[:, u, 2], body.half_length, body.half_width)
    return traj.s[idx], out


def _runs(mask: np.ndarray):
    """Start and end (inclusive) indices of the True runs of a boolean array."""
    if not mask.any():
        return []
    padded = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return list(zip(edges[0::2], edges[1::2] - 1))


def _unit_boxes(vehicle: Vehicle, traj: ChainTrajectory, unit: int, centres: np.ndarray):
    body = vehicle.bodies[unit]
    return centres[:, unit], traj.poses[:, unit, 2], body.half_length, body.half_width


def _side(traj: ChainTrajectory, k: int, point: np.ndarray) -> str:
    tractor = traj.poses[k, 0]
    heading = np.array([math.cos(tractor[2]), math.sin(tractor[2])])
    rel = point - traj.poses[k, 0, :2]
    cross = heading[0] * rel[1] - heading[1] * rel[0]
    return "left" if cross > 0 else "right"


def _tight_circle_count(half_length: float, half_width: float, slack: float) -> int:
    """Covering circles whose radius exceeds the half width by at most ``slack`` (m)."""
    along = math.sqrt((half_width + slack) ** 2 - half_width ** 2)
    return max(1, math.ceil(half_length / along))


_EXACT_BATCH = 64  # fcl queries per round of the search for a unit's minimum


def _obstacle_clearance(world: ObstacleWorld, grid: OccupancyGrid, vehicle, traj, unit, required, all_centres):
    """Minimum clearance of one unit and the nodes where it is below ``required``.

    Every node whose distance-field bound cannot prove ``required`` is checked
    exactly with fcl. For the minimum, a bound with enough covering circles to
    be loose by at most half a cell plus the field's cell diagonal orders the
    nodes; exact distances are taken in that order until the bound of the next
    node is within half a cell of the best exact distance. Every node left
    unchecked has a true clearance at least the best minus half a cell, so the
    reported minimum is within half a cell of the exact one.
    """
    centres, yaws, hl, hw = _unit_boxes(vehicle, traj, unit, all_centres)
    lower = clearance_lower_bound(grid, centres, yaws, hl, hw)
    exact = np.full(len(lower), np.nan)
    doubtful = np.flatnonzero(lower <= required)
    if doubtful.size:
        exact[doubtful] = world.distance(centres[doubtful], yaws[doubtful], hl, hw, signed=True).distance
    tolerance = 0.5 * grid.resolution
    tight = clearance_lower_bound(grid, centres, yaws, hl, hw, n=_tight_circle_count(hl, hw, tolerance))
    best = float(np.nanmin(exact)) if doubtful.size else math.inf
    order = np.argsort(tight)
    for first in range(0, len(order), _EXACT_BATCH):
        if tight[order[first]] >= best - tolerance:
            break
        batch = order[first:first + _EXACT_BATCH]
        batch = batch[np.isnan(exact[batch])]
        if batch.size:
            exact[batch] = world.distance(centres[batch], yaws[batch], hl, hw, signed=True).distance
            best = min(best, float(np.nanmin(exact[batch])))
    k = int(np.nanargmin(exact)) if np.any(np.isfinite(exact)) else int(np.argmin(lower))
    value = float(exact[k]) if np.isfinite(exact[k]) else float(lower[k])
    failing = np.zeros(len(lower), bool)
    need = np.broadcast_to(required, lower.shape)[doubtful]
    failing[doubtful] = np.where(need > 0, exact[doubtful] < need, exact[doubtful] <= 0.0)
    return value, k, failing, exact, centres, yaws, hl, hw


def _start_joints(vehicle: Vehicle, path, options: VerifyOptions) -> VerifyOptions:
    """The options with the joint angles the check starts from: the option's, else the path's record.

    A path read from a plan made from a bent chain records that chain
    (:attr:`planner.model.path.TractorPath.start_joint_angles`); checking it from a
    straight one checks another motion (in reverse, one that ends metres away).
    """
    recorded = getattr(path, "start_joint_angles", None)
    if recorded is not None and len(recorded) != vehicle.n_trailers and not any(recorded):
        recorded = None  # a straight start is straight for any chain: checking another vehicle on it is fine
    if recorded is None:
        return options
    if len(recorded) != vehicle.n_trailers:
        raise PathError("start_joint_angles", list(recorded),
                        f"the path records {len(recorded)} start joint angle(s), but vehicle {vehicle.name!r} "
                        f"has {vehicle.n_trailers} trailer(s): it was made for another vehicle")
    given = options.initial_joint_angles
    if given is None:
        return replace(options, initial_joint_angles=recorded)
    if not joints_agree(given, recorded):
        raise ConfigError("initial_joint_angles", list(given),
                          f"disagrees with the start joint angles the path records, {list(recorded)} (rad); "
                          "give those, or none to start from them")
    return options


# How far (m) any unit may move between the replay at the default step and at half of it before the
# step is halved again: the re-check at 1 cm must see the chain where the verification saw it.
_REPLAY_TOLERANCE = 0.005
_FINEST_REPLAY_STEP = 0.0025  # m: below this the replay is taken as it is


def _converged_replay(vehicle: Vehicle, path, traj, step: float, initial_joint_angles):
    """The chain's replay at a step fine enough that halving it moves no unit by more than the tolerance.

    Driven forwards a chain forgets a small error; in reverse every trailer
    amplifies it by about ``exp(s / L_f)``, so the replay of a long reverse
    stretch behind short tongues depends on the step: a path that a search
    built and checked at a coarse step can jack-knife when simulated finely
    (a 21.7 m reverse of three 2 m trailers ended with the last joint at
    -0.2 deg at a 5 cm step and at -43 deg at 1 cm). With trailers and
    reverse motion, the step is halved until two replays agree within
    :data:`_REPLAY_TOLERANCE` at every node (or the step reaches
    :data:`_FINEST_REPLAY_STEP`), and the finer replay is checked.
    Forward-only paths and tractors alone keep the default step.

    Returns
    -------
    (ChainTrajectory, float)
        The replay to check and its step (m).
    """
    if vehicle.n_trailers == 0 or not len(traj.s) or not np.any(traj.direction < 0):
        return traj, step
    while step / 2.0 >= _FINEST_REPLAY_STEP:
        checkpoint()  # each halving replays the whole path at twice the nodes
        finer = simulate(vehicle, path, step=step / 2.0, initial_joint_angles=initial_joint_angles)
        moved = 0.0
        for u in range(vehicle.n_units):
            for c in (0, 1):
                at = np.interp(traj.s, finer.s, finer.poses[:, u, c])
                moved = max(moved, float(np.max(np.abs(at - traj.poses[:, u, c]))))
        traj, step = finer, step / 2.0
        if moved <= _REPLAY_TOLERANCE:
            break
    return traj, step


def verify(
    vehicle: Vehicle,
    grid: OccupancyGrid,
    path: TractorPath | SampledPath | PathNodes,
    options: VerifyOptions | None = None,
    *,
    world: ObstacleWorld | None = None,
) -> VerificationReport:
    """Check that the whole chain can drive ``path`` on ``grid``.

    Parameters
    ----------
    vehicle : Vehicle
        The chain to check, every unit with its body, hitch and joint limit.
    grid : OccupancyGrid
        The map; outside it is an obstacle.
    path : TractorPath, SampledPath or PathNodes
        The tractor's path; the chain is simulated behind it at ``options.step``.
    options : VerifyOptions, optional
        Clearances required, step, start joint angles, steering limit to warn
        against; default those of :class:`VerifyOptions` (0.10 m from obstacles).
    world : ObstacleWorld, optional
        Reuse a collision world already built for ``grid`` (it is built otherwise).

    Returns
    -------
    VerificationReport
        ``passed`` is True only when no check fails anywhere; its options carry
        the start joint angles the chain was checked from.

    Raises
    ------
    ConfigError
        ``initial_joint_angles`` disagree with those the path records.
    PathError
        The path records start joint angles for another number of trailers.
    """
    for name, value, kind in (("vehicle", vehicle, Vehicle), ("grid", grid, OccupancyGrid),
                              ("path", path, (TractorPath, SampledPath, PathNodes)),
                              ("options", options, (VerifyOptions, type(None)))):
        if not isinstance(value, kind):
            raise ConfigError(name, value, "must be a " + " or ".join(
                k.__name__ for k in (kind if isinstance(kind, tuple) else (kind,)) if k is not type(None)))
    options = _start_joints(vehicle, path, options or VerifyOptions())
    step = options.resolved_step(grid, None if isinstance(path, PathNodes) else path.length)
    world = world or ObstacleWorld(grid)
    checkpoint()  # a plan's cancel stops it between (and within) verifications, not only between its stages
    traj = simulate(vehicle, path, step=step, initial_joint_angles=options.initial_joint_angles)
    if options.step is None:
        traj, step = _converged_replay(vehicle, path, traj, step, options.initial_joint_angles)
    checkpoint()
    names = vehicle.unit_names
    violations: list[Violation] = []
    s = traj.s

    # joint limits (effective: the stop or the adjacent bodies' contact angle)
    limits = effective_joint_limits(vehicle)
    abs_theta = np.abs(traj.joint_angles)
    peaks = abs_theta.max(axis=0) if len(s) else np.zeros(vehicle.n_trailers)
    if options.check_joint_limits:
        for i in range(vehicle.n_trailers):
            for a, b in _runs(abs_theta[:, i] > limits[i]):
                k = a + int(np.argmax(abs_theta[a:b + 1, i]))
                hx, hy = traj.hitches[k, i]
                violations.append(Violation(ViolationKind.JOINT_LIMIT, i + 1, i, float(s[a]), float(s[b]),
                                            float(s[k]), float(hx), float(hy), float(abs_theta[k, i]),
                                            float(limits[i])))

    # leaving the map: any body corner outside the map rectangle
    corners = unit_corners(vehicle, traj.poses)  # (N, units, 4, 2)
    inside = grid.contains(corners.reshape(-1, 2)).reshape(corners.shape[:-1])
    for u in range(vehicle.n_units):
        out = ~inside[:, u].all(axis=1)
        for a, b in _runs(np.asarray(out)):
            k = a + int(np.argmax((~inside[a:b + 1, u]).sum(axis=1)))
            corner = corners[k, u][~inside[k, u]][0]
            depth = -_outside_depth(grid, corner)
            violations.append(Violation(ViolationKind.OUTSIDE_MAP, u, None, float(s[a]), float(s[b]),
                                        float(s[k]), float(corner[0]), float(corner[1]), depth, 0.0))

    # obstacles, per unit
    body_centres = unit_centres(vehicle, traj.poses)  # (N, units, 2), shared by the checks below
    clearances = []
    for u in range(vehicle.n_units):
        checkpoint()
        required = _required_along(vehicle, traj, u, options)
        value, k, failing, exact, centres, yaws, hl, hw = _obstacle_clearance(
            world, grid, vehicle, traj, u, required, body_centres)
        pose = traj.poses[k, u]
        near = world.distance(centres[k:k + 1], yaws[k:k + 1], hl, hw, signed=True)
        body_xy = obstacle_xy = None
        if np.all(np.isfinite(near.point_on_body[0][:2])) and np.all(np.isfinite(near.point_on_obstacle[0][:2])):
            body_xy = (float(near.point_on_body[0][0]), float(near.point_on_body[0][1]))
            obstacle_xy = (float(near.point_on_obstacle[0][0]), float(near.point_on_obstacle[0][1]))
        clearances.append(UnitClearance(u, value, float(s[k]), float(pose[0]), float(pose[1]), body_xy, obstacle_xy))
        for a, b in _runs(failing):
            seg = exact[a:b + 1]
            kk = a + int(np.nanargmin(seg))
            res = world.distance(centres[kk:kk + 1], yaws[kk:kk + 1], hl, hw, signed=True)
            contact = res.point_on_body[0]
            violations.append(Violation(ViolationKind.UNIT_OBSTACLE, u, None, float(s[a]), float(s[b]),
                                        float(s[kk]), float(contact[0]), float(contact[1]),
                                        float(exact[kk]), float(np.broadcast_to(required, exact.shape)[kk]),
                                        _side(traj, kk, res.point_on_obstacle[0]),
                                        (float(res.point_on_obstacle[0][0]), float(res.point_on_obstacle[0][1]))))

    # between units: adjacent pairs from the contact tables, the rest exactly
    best_pair, best_value, best_s = None, math.inf, float("nan")
    for contact in joint_contacts(vehicle):
        i = contact.joint
        clearance = contact.clearance(traj.joint_angles[:, i - 1])
        k = int(np.argmin(clearance))
        if clearance[k] < best_value:
            best_pair, best_value, best_s = (i - 1, i), float(clearance[k]), float(s[k])
        bad = clearance < options.unit_clearance if options.unit_clearance > 0 else clearance <= 0.0
        for a, b in _runs(bad):
            kk = a + int(np.argmin(clearance[a:b + 1]))
            hx, hy = traj.hitches[kk, i - 1]
            violations.append(Violation(ViolationKind.UNIT_UNIT, i - 1, i, float(s[a]), float(s[b]),
                                        float(s[kk]), float(hx), float(hy), float(clearance[kk]),
                                        options.unit_clearance))
    if vehicle.n_units >= 3:
        # clearance between non-adjacent units changes over decimetres: every ~5 cm is plenty
        # for the figure (overlaps are found at every node below, by _nonadjacent_violations)
        every = max(1, int(round(0.05 / step)))
        nearest, k, pair = nonadjacent_clearance(vehicle, traj.poses[::every])
        k *= every
        if nearest < best_value:
            best_pair, best_value, best_s = pair, nearest, float(s[k])
        violations.extend(_nonadjacent_violations(vehicle, traj, body_centres, options.unit_clearance))

    checkpoint()
    off, off_s, off_series = off_tracking(traj)
    return VerificationReport(
        passed=not violations,
        violations=tuple(sorted(violations, key=lambda v: (v.s_start, v.unit))),
        obstacle_clearance=tuple(clearances),
        interunit_clearance=best_value,
        interunit_pair=best_pair,
        interunit_s=best_s,
        peak_joint_angles=peaks,
        joint_limits=limits,
        max_off_tracking=off,
        max_off_tracking_s=off_s,
        off_tracking=off_series,
        options=options,
        step=step,
        unit_names=names,
        vehicle=vehicle,
        trajectory=traj,
        warnings=_curvature_warnings(options.steering_limit, traj) + (
            options.relief.describe(names, options.required_clearance) if options.relief else ()),
    )


def _required_along(vehicle: Vehicle, traj: ChainTrajectory, unit: int, options: VerifyOptions):
    """The obstacle clearance ``unit`` must keep at each node (m): the required one, relieved near its ends."""
    full = options.required_clearance(unit)
    if not options.relief or options.relief.floor(unit) is None:
        return full
    steps = np.linalg.norm(np.diff(traj.poses[:, unit, :2], axis=0), axis=1)
    travelled = np.concatenate([[0.0], np.cumsum(steps)])
    return options.relief.required_along(unit, full, travelled, 2.0 * vehicle.bodies[unit].half_length)


def _curvature_warnings(gamma: float | None, traj: ChainTrajectory) -> tuple[str, ...]:
    """Say when the path steers tighter than gamma_0m (eq. (9)) though the joints stayed in their limits.

    Such a path passes when it is short enough for the chain not to reach its
    steady angles; it is not a Dubins/Reeds-Shepp path of the planner's radius.
    """
    if gamma is None or not (len(traj.s) and math.isfinite(gamma) and gamma > 0):
        return ()
    k = int(np.argmax(np.abs(traj.curvature)))
    peak = float(abs(traj.curvature[k]))
    if peak <= gamma * (1.0 + 1e-6):
        return ()
    return (f"the path's curvature reaches {peak:.4f} 1/m at s = {traj.s[k]:.2f} m, above the steering limit "
            f"gamma_0m = {gamma:.4f} 1/m: held longer, the chain would exceed a joint limit",)


def _outside_depth(grid: OccupancyGrid, point: np.ndarray) -> float:
    """How far (m) a point lies outside the map rectangle (in the map's own frame)."""
    u, v = grid.world_to_local(point)
    w, h = grid.cols * grid.resolution, grid.rows * grid.resolution
    return float(max(-u, u - w, -v, v - h, 0.0))


def _nonadjacent_violations(vehicle: Vehicle, traj: ChainTrajectory, centres: np.ndarray, required: float):
    """Violations between non-adjacent units, checked exactly with fcl where circles cannot clear them."""
    out = []
    radii = np.array([math.hypot(b.half_length, b.half_width) for b in vehicle.bodies])
    yaw = traj.poses[..., 2]
    for a in range(vehicle.n_units):
        for b in range(a + 2, vehicle.n_units):
            gap = np.linalg.norm(centres[:, a] - centres[:, b], axis=1) - radii[a] - radii[b]
            doubtful = np.flatnonzero(gap <= required)
            if not doubtful.size:
                continue
            ba, bb = vehicle.bodies[a], vehicle.bodies[b]
            res = box_distance(centres[doubtful, a], yaw[doubtful, a], ba.half_length, ba.half_width,
                               centres[doubtful, b], yaw[doubtful, b], bb.half_length, bb.half_width)
            d = np.full(len(gap), np.inf)
            d[doubtful] = res.distance
            bad = d < required if required > 0 else d <= 0.0
            for s0, s1 in _runs(bad):
                kk = s0 + int(np.argmin(d[s0:s1 + 1]))
                mid = 0.5 * (centres[kk, a] + centres[kk, b])
                out.append(Violation(ViolationKind.UNIT_UNIT, a, b, float(traj.s[s0]), float(traj.s[s1]),
                                     float(traj.s[kk]), float(mid[0]), float(mid[1]), float(d[kk]), required))
    return out
