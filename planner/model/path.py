"""Tractor paths: poses, segments (arcs, lines and clothoids) and sampled paths.

These are the values every stage passes around: the planner returns a
:class:`TractorPath`, a user may give a :class:`SampledPath`, and
:func:`planner.chain.kinematics.simulate` runs the chain along the
:class:`PathNodes` either of them samples. Lengths are in metres, angles in
radians; a segment's curvature is positive to the left whichever way the
tractor drives.

An arc of curvature ``k`` driven ``u`` metres in direction ``d`` from heading
``th`` turns the heading by ``d k u`` and moves the point along the chord
``d u sinc(d k u / 2)`` at the mid heading ``th + d k u / 2``
(:func:`arc_points`, :func:`arc_pose`); that form is exact for straight lines
too, so no case split is needed. A segment with a ``curvature_end`` is a
clothoid, whose poses come from the Fresnel form of
:func:`planner.model.fresnel.clothoid_poses`.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from planner.core.validate import LIMITS, angle, coordinate, integer, real
from planner.errors import PathError

__all__ = [
    "wrap_angle",
    "arc_points",
    "arc_pose",
    "Pose",
    "Segment",
    "PathNodes",
    "arc_nodes",
    "TractorPath",
    "SampledPath",
    "merge_pieces",
]


def wrap_angle(angle: ArrayLike) -> Any:
    """Wrap angles to the interval [-pi, pi) (rad).

    A Python number gives a float (cheap enough for scalar callbacks), anything
    else an ndarray.

    Parameters
    ----------
    angle : float or array_like
        Angles (rad).

    Examples
    --------
    >>> round(wrap_angle(3 * math.pi / 2), 6)
    -1.570796
    >>> wrap_angle(np.array([0.0, 2 * np.pi])).round(6).tolist()
    [0.0, 0.0]
    """
    if type(angle) is float:  # the common case first: the ABC check below costs more than the arithmetic
        return (angle + math.pi) % (2.0 * math.pi) - math.pi
    if isinstance(angle, numbers.Real) and not isinstance(angle, (bool, np.bool_)):
        return (float(angle) + math.pi) % (2.0 * math.pi) - math.pi
    return (np.asarray(angle, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


def arc_pose(x: float, y: float, th: float, k: float, d: int, u: float) -> tuple[float, float, float]:
    """Pose after ``u`` metres of curvature ``k`` (1/m) driven in direction ``d`` (+1/-1).

    The scalar twin of :func:`arc_points`, for callbacks that handle one pose.

    Parameters
    ----------
    x, y, th : float
        Start pose (m, m, rad).
    k : float
        Curvature (1/m), positive to the left whichever way the tractor drives.
    d : int
        +1 forward, -1 reverse.
    u : float
        Arc length driven (m).

    Examples
    --------
    >>> [round(v, 6) for v in arc_pose(0.0, 0.0, 0.0, 0.5, 1, math.pi)]
    [2.0, 2.0, 1.570796]
    """
    dth = d * k * u
    half = 0.5 * dth
    sinc = math.sin(half) / half if abs(half) > 1e-8 else 1.0 - half * half / 6.0
    chord = d * u * sinc
    mid = th + half
    return x + chord * math.cos(mid), y + chord * math.sin(mid), th + dth


@dataclass(frozen=True)
class Pose:
    """A planar pose: position (m) and heading (rad)."""

    x: float
    y: float
    yaw: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "x", coordinate(self.x, "pose.x", PathError))
        object.__setattr__(self, "y", coordinate(self.y, "pose.y", PathError))
        object.__setattr__(self, "yaw", angle(self.yaw, "pose.yaw", PathError))

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.yaw], dtype=float)


@dataclass(frozen=True)
class Segment:
    """A piece of tractor path: an arc or a line, or a clothoid when it carries ``curvature_end``.

    Attributes
    ----------
    curvature : float
        Steering curvature gamma_0 (1/m) at the segment's start, positive to
        the left whichever way the tractor drives; the heading changes by
        ``direction * curvature`` per metre of arc.
    direction : int
        +1 forward, -1 reverse.
    length : float
        Arc length (m), >= 0.
    curvature_end : float or None
        The curvature (1/m) at the segment's end: the curvature moves linearly
        from ``curvature`` to ``curvature_end`` over ``length`` (a clothoid, of
        sharpness :attr:`sharpness`). ``None``: constant curvature (an arc or a
        line); a value equal to ``curvature`` is stored as ``None``, since it
        is the same arc.
    """

    curvature: float
    direction: int
    length: float
    curvature_end: float | None = field(default=None, kw_only=True)

    def __post_init__(self) -> None:
        _check_segment(self, "segment")

    def __repr__(self) -> str:
        # an arc reads as it always did; only a clothoid names its end curvature
        tail = "" if self.curvature_end is None else f", curvature_end={self.curvature_end!r}"
        return f"Segment(curvature={self.curvature!r}, direction={self.direction!r}, length={self.length!r}{tail})"

    @property
    def end_curvature(self) -> float:
        """The curvature (1/m) the segment ends with: ``curvature_end``, or ``curvature`` for an arc."""
        return self.curvature if self.curvature_end is None else self.curvature_end

    @property
    def is_clothoid(self) -> bool:
        return self.curvature_end is not None

    @property
    def sharpness(self) -> float:
        """dkappa/ds along the segment (1/m^2); 0 for an arc, a line or an empty clothoid."""
        if self.curvature_end is None or self.length <= 0:
            return 0.0
        return (self.curvature_end - self.curvature) / self.length


def _check_segment(seg: Segment, where: str) -> None:
    """The one rule for a segment: |curvature| and |curvature_end| <= max_curvature, direction +-1,
    0 <= length <= max_path_length."""
    k, d, u = seg.curvature, seg.direction, seg.length
    # the stages' own segments (exact floats and ints, within range) pass on a few comparisons: the general
    # checks below would only return the same values, and stage 2 makes tens of thousands of segments a plan
    if (seg.curvature_end is None and type(k) is float and type(d) is int and type(u) is float
            and -LIMITS.max_curvature <= k <= LIMITS.max_curvature and (d == 1 or d == -1)
            and 0.0 <= u <= LIMITS.max_path_length):
        return
    object.__setattr__(seg, "curvature", real(seg.curvature, f"{where}.curvature", PathError,
                                              low=-LIMITS.max_curvature, high=LIMITS.max_curvature, unit="1/m"))
    if seg.curvature_end is not None:
        end = real(seg.curvature_end, f"{where}.curvature_end", PathError, low=-LIMITS.max_curvature,
                   high=LIMITS.max_curvature, unit="1/m")
        object.__setattr__(seg, "curvature_end", None if end == seg.curvature else end)
    direction = integer(seg.direction, f"{where}.direction", PathError, low=-1, high=1)
    if direction == 0:
        raise PathError(f"{where}.direction", seg.direction, "must be 1 or -1")
    object.__setattr__(seg, "direction", direction)
    object.__setattr__(seg, "length", real(seg.length, f"{where}.length", PathError, low=0.0,
                                           high=LIMITS.max_path_length, unit="m"))


def _check_node_count(lengths: np.ndarray, step: float) -> None:
    """Refuse a sampling that would exceed :attr:`planner.core.validate.Limits.max_nodes` (bounded memory)."""
    count = float(np.sum(np.maximum(1.0, np.ceil(np.asarray(lengths, dtype=float) / step)) + 1.0))
    if count > LIMITS.max_nodes:
        total = float(np.sum(lengths))
        raise PathError("step", step, f"would sample the {total:g} m path at {count:.3g} nodes; at most "
                                      f"{LIMITS.max_nodes} are allowed: use a step of at least "
                                      f"{total / (LIMITS.max_nodes - 2 * len(lengths)):.3g} m")


def arc_points(start: np.ndarray, curvature: np.ndarray | float, direction: np.ndarray | float,
               u: np.ndarray | float) -> np.ndarray:
    """Poses at arc lengths ``u`` (m) along arcs from ``start``, vectorised.

    Parameters
    ----------
    start : ndarray, shape (..., 3)
        Start poses ``x, y, yaw`` (m, rad).
    curvature, direction, u : float or ndarray, shape (...)
        Curvature (1/m), direction (+1/-1) and arc length (m) of each arc.

    Returns
    -------
    ndarray, shape (..., 3)
    """
    heading_change = direction * curvature * u
    half = 0.5 * heading_change
    # chord = u * sinc(half) along the mid-heading; np.sinc(x) = sin(pi x)/(pi x)
    chord = direction * u * np.sinc(half / np.pi)
    mid = start[..., 2] + half
    x = start[..., 0] + chord * np.cos(mid)
    y = start[..., 1] + chord * np.sin(mid)
    return np.stack([x, y, start[..., 2] + heading_change], axis=-1)


@dataclass(frozen=True)
class PathNodes:
    """The tractor path sampled at nodes, ready for :func:`simulate`.

    Node ``k`` carries the tractor pose and the curvature and direction of the
    motion *leaving* it towards node ``k + 1``; along a clothoid the curvature
    is the one at the node, and it moves linearly to the next node's (the
    kinematics read it so, as the curvature at each step's midpoint). Segment boundaries appear as two
    nodes at the same ``s`` (the end of one segment, the start of the next), so
    curvature steps and cusps are resolved exactly.

    Attributes are ``(N,)`` arrays except ``poses``, ``(N, 3)``.
    """

    s: np.ndarray
    poses: np.ndarray
    curvature: np.ndarray
    direction: np.ndarray
    segment: np.ndarray

    def __len__(self) -> int:
        return len(self.s)

    @property
    def length(self) -> float:
        return float(self.s[-1]) if len(self.s) else 0.0


def merge_pieces(pieces) -> list[list]:
    """Consecutive ``(curvature, direction, length)`` pieces of one curvature and direction joined (m).

    Examples
    --------
    >>> merge_pieces([(0.1, 1, 1.0), (0.1, 1, 0.5), (0.1, -1, 2.0)])
    [[0.1, 1, 1.5], [0.1, -1, 2.0]]
    """
    merged: list[list] = []
    last: list = [None, None, 0.0]  # the piece being joined (no piece compares equal to its None)
    for k, d, u in pieces:
        if k == last[0] and d == last[1] and merged:
            last[2] += u
        else:
            last = [k, d, u]
            merged.append(last)
    return merged


def nodes_from_arcs(starts, curvature, direction, lengths, step, s0=None, curvature_end=None) -> PathNodes:
    """Nodes at most ``step`` apart along segments from ``starts`` (see :class:`PathNodes`).

    ``curvature_end`` (one value per segment, NaN for an arc) makes a segment a
    clothoid: its nodes carry the curvature at their own arc length and their
    poses come from :func:`planner.model.fresnel.clothoid_poses`; the arcs'
    nodes are computed as without it, to the bit.
    """
    starts = np.asarray(starts, dtype=float).reshape(-1, 3)
    curvature = np.asarray(curvature, dtype=float)
    direction = np.asarray(direction, dtype=float)
    lengths = np.asarray(lengths, dtype=float)
    counts = np.maximum(1, np.ceil(lengths / step - 1e-9).astype(int)) + 1  # nodes per segment
    seg = np.repeat(np.arange(len(lengths)), counts)
    first = np.cumsum(counts) - counts
    local = np.arange(seg.size) - first[seg]
    u = lengths[seg] * local / (counts[seg] - 1)
    poses = arc_points(starts[seg], curvature[seg], direction[seg], u)
    node_curvature = curvature[seg]
    if curvature_end is not None:
        end = np.asarray(curvature_end, dtype=float)[seg]
        clothoid = ~np.isnan(end)
        if np.any(clothoid):
            from planner.model.fresnel import clothoid_poses  # scipy's Fresnel integrals, loaded when first needed

            c = np.flatnonzero(clothoid)
            k0, k1, span = curvature[seg[c]], end[c], lengths[seg[c]]
            poses[c] = clothoid_poses(starts[seg[c]], k0, k1, direction[seg[c]], span, u[c])
            with np.errstate(divide="ignore", invalid="ignore"):
                node_curvature = node_curvature.copy()
                node_curvature[c] = np.where(span > 0, k0 + (k1 - k0) * (u[c] / np.where(span > 0, span, 1.0)),
                                             k0)
    if s0 is None:
        s0 = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
    return PathNodes(
        s=s0[seg] + u,
        poses=poses,
        curvature=node_curvature,
        direction=direction[seg],
        segment=seg,
    )


def arc_nodes(curvature: float, length: float, step: float) -> PathNodes:
    """Nodes of one forward arc from the origin, for the library's own analyses (the step response).

    Not bounded by the user-path limits of :mod:`planner.core.validate` (the
    analysis bounds its own length); a user's path goes through
    :class:`Segment` and :class:`TractorPath`, which are.
    """
    return nodes_from_arcs(np.zeros(3), [float(curvature)], [1.0], [float(length)], float(step))


# two records of the start joints agree within this (rad): the report keeps the option as given,
# the chain the simulated start, which the kinematics normalise (a few 1e-17 rad apart)
START_JOINTS_AGREE = 1e-6


def joints_agree(a, b) -> bool:
    """Whether two records of the start joint angles (rad) name the same chain (within ``START_JOINTS_AGREE``)."""
    return len(a) == len(b) and all(abs(x - y) <= START_JOINTS_AGREE for x, y in zip(a, b))


def start_joint_angles(value: Any, source: str | None = None, name: str = "start_joint_angles"
                       ) -> tuple[float, ...] | None:
    """Joint angles theta_1..theta_n (rad) a path records for its start, validated; None if it records none.

    A path read from a planner's output knows the bent chain it was planned
    from (:func:`planner.io.pathio.path_from_dict`); the verifier starts from
    those angles unless told otherwise, so a bent start is not re-checked as
    a straight one.
    """
    if value is None:
        return None
    if isinstance(value, (str, bytes, dict)) or not isinstance(value, (Sequence, np.ndarray)):
        raise PathError(name, value, "must be a list of joint angles (rad), one per trailer", source)
    if len(value) > LIMITS.max_trailers:
        raise PathError(name, len(value), f"at most {LIMITS.max_trailers} joint angles", source)
    return tuple(real(a, f"{name}[{k}]", PathError, low=-math.pi, high=math.pi, unit="rad", source=source)
                 for k, a in enumerate(value))


def _segment_end(pose: np.ndarray, seg: Segment) -> np.ndarray:
    """The pose after driving ``seg`` from ``pose``: the arc formula, or the clothoid's closed form."""
    if seg.curvature_end is None:
        return arc_points(pose, seg.curvature, seg.direction, seg.length)
    from planner.model.fresnel import clothoid_poses  # scipy's Fresnel integrals, loaded when first needed

    return clothoid_poses(pose, seg.curvature, seg.curvature_end, seg.direction, seg.length, seg.length)


def _arc_starts(start: np.ndarray, segments: Sequence[Segment]) -> np.ndarray:
    """Start pose (M, 3) of every one of ``segments`` (arcs and lines) from ``start``, all at once.

    The same arithmetic as driving them one by one with :func:`arc_points`
    (each segment's chord and heading change elementwise, then the running
    sums in order), so the poses are those to the bit.
    """
    m = len(segments)
    k = np.fromiter((sg.curvature for sg in segments), float, m)
    d = np.fromiter((sg.direction for sg in segments), float, m)
    u = np.fromiter((sg.length for sg in segments), float, m)
    heading_change = d * k * u
    half = 0.5 * heading_change
    chord = d * u * np.sinc(half / np.pi)
    th = np.add.accumulate(np.concatenate([start[2:3], heading_change]))  # th[j]: the heading at segment j
    mid = th[:-1] + half
    x = np.add.accumulate(np.concatenate([start[0:1], chord * np.cos(mid)]))
    y = np.add.accumulate(np.concatenate([start[1:2], chord * np.sin(mid)]))
    return np.stack([x[:-1], y[:-1], th[:-1]], axis=-1)


@dataclass(frozen=True)
class TractorPath:
    """A tractor path: a start pose and segments (arcs, lines and clothoids).

    Examples
    --------
    >>> p = TractorPath(Pose(0, 0, 0), (Segment(0.0, 1, 10.0), Segment(0.2, 1, np.pi / 0.4)))
    >>> round(p.length, 3), np.round(p.end_pose().as_array(), 6).tolist()
    (17.854, [15.0, 5.0, 1.570796])
    """

    start: Pose
    segments: tuple[Segment, ...]
    #: the chain's joint angles at the start (rad), when the path records them (see :func:`start_joint_angles`)
    start_joint_angles: tuple[float, ...] | None = field(default=None, kw_only=True)

    def __post_init__(self):
        object.__setattr__(self, "start_joint_angles", start_joint_angles(self.start_joint_angles))
        if not isinstance(self.start, Pose):
            raise PathError("start", self.start, "must be a Pose")
        if not isinstance(self.segments, (tuple, list)):
            raise PathError("segments", self.segments, "must be a tuple of Segment")
        object.__setattr__(self, "segments", tuple(self.segments))
        for k, seg in enumerate(self.segments):
            if not isinstance(seg, Segment):
                raise PathError(f"segments[{k}]", seg, "must be a Segment")
        total = sum(seg.length for seg in self.segments)
        if total > LIMITS.max_path_length:
            raise PathError("segments", f"{total:g} m in total",
                            f"a path may be at most {LIMITS.max_path_length:g} m long")

    @property
    def length(self) -> float:
        return float(sum(s.length for s in self.segments))

    @property
    def cusps(self) -> int:
        """Number of changes of driving direction between non-empty segments."""
        dirs = [s.direction for s in self.segments if s.length > 0]
        return sum(1 for a, b in zip(dirs, dirs[1:]) if a != b)

    @property
    def max_abs_curvature(self) -> float:
        """The largest |curvature| (1/m) along the path; a clothoid's is at one of its ends."""
        return max((max(abs(s.curvature), abs(s.end_curvature)) for s in self.segments if s.length > 0),
                   default=0.0)

    @property
    def has_clothoids(self) -> bool:
        """Whether some segment's curvature varies along it (a ``curvature_end``)."""
        return any(s.curvature_end is not None for s in self.segments)

    def segment_starts(self) -> np.ndarray:
        """Start pose of every segment, shape (M, 3)."""
        if not self.has_clothoids:
            return _arc_starts(self.start.as_array(), self.segments)
        starts = np.empty((len(self.segments), 3))
        pose = self.start.as_array()
        for k, seg in enumerate(self.segments):
            starts[k] = pose
            pose = _segment_end(pose, seg)
        return starts

    def end_pose(self) -> Pose:
        if not self.segments:
            return self.start
        end = _segment_end(self.segment_starts()[-1], self.segments[-1])
        return Pose(float(end[0]), float(end[1]), float(end[2]))

    def nodes(self, step: float) -> PathNodes:
        """Sample the path at most ``step`` metres apart (exact poses on each arc).

        Parameters
        ----------
        step : float
            Largest spacing (m) between nodes, > 0.

        Returns
        -------
        PathNodes
            Segment boundaries appear as two nodes at the same ``s``.
        """
        if not step > 0:
            raise PathError("step", step, "must be > 0 (m)")
        if not self.segments:
            raise PathError("segments", [], "a path needs at least one segment")
        segs = self.segments
        _check_node_count(np.array([seg.length for seg in segs]), step)
        return nodes_from_arcs(
            self.segment_starts(),
            [s.curvature for s in segs],
            [s.direction for s in segs],
            [s.length for s in segs],
            step,
            curvature_end=[math.nan if s.curvature_end is None else s.curvature_end for s in segs]
            if self.has_clothoids else None,
        )

    @classmethod
    def from_pieces(cls, start: Pose, pieces) -> TractorPath:
        """A path of ``(curvature, direction, length)`` pieces, joined by :func:`merge_pieces`.

        Pieces of zero length left after joining are dropped; with none left
        the path is one zero-length straight.

        Examples
        --------
        >>> TractorPath.from_pieces(Pose(0, 0, 0), [(0.0, 1, 1.0), (0.0, 1, 2.0), (0.5, -1, 0.0)]).segments
        (Segment(curvature=0.0, direction=1, length=3.0),)
        """
        segments = tuple(Segment(float(k), int(d), float(u)) for k, d, u in merge_pieces(pieces) if u > 0.0)
        return cls(start, segments or (Segment(0.0, 1, 0.0),))

    def then(self, *segments: Segment) -> TractorPath:
        """This path followed by ``segments``.

        Parameters
        ----------
        *segments : Segment
            Segments to drive after this path's last one.

        Returns
        -------
        TractorPath
        """
        return TractorPath(self.start, self.segments + tuple(segments))

    @classmethod
    def from_samples(
        cls,
        x: Sequence[float],
        y: Sequence[float],
        yaw: Sequence[float],
        curvature: Sequence[float] | None = None,
        direction: Sequence[int] | None = None,
        s: Sequence[float] | None = None,
    ) -> SampledPath:
        """A path known only as sampled poses; see :class:`SampledPath`.

        Parameters
        ----------
        x, y, yaw : sequence of float
            Sampled poses (m, m, rad).
        curvature : sequence of float, optional
            Curvature (1/m) driven from each sample; default from the headings.
        direction : sequence of int, optional
            +1 / -1 per sample; default forward.
        s : sequence of float, optional
            Arc length (m) at each sample; default the chord lengths summed.
        """
        return SampledPath.from_arrays(x, y, yaw, curvature, direction, s)


@dataclass(frozen=True)
class SampledPath:
    """A tractor path given as sampled poses (e.g. a user's own path generator).

    Between samples k and k+1 the tractor is taken to drive the constant
    curvature of sample k from sample k's own pose, so positions are reset to
    the given samples (a tracker reading curvature references does the same).
    When no curvature is given it is estimated from consecutive headings.
    """

    s: np.ndarray
    poses: np.ndarray
    curvature: np.ndarray
    direction: np.ndarray
    #: the chain's joint angles at the start (rad), when the path records them (see :func:`start_joint_angles`)
    start_joint_angles: tuple[float, ...] | None = field(default=None, kw_only=True)

    def __post_init__(self):
        object.__setattr__(self, "start_joint_angles", start_joint_angles(self.start_joint_angles))

    @classmethod
    def from_arrays(cls, x: ArrayLike, y: ArrayLike, yaw: ArrayLike, curvature: ArrayLike | None = None,
                    direction: ArrayLike | None = None, s: ArrayLike | None = None) -> SampledPath:
        """Validate and store sampled poses.

        Parameters
        ----------
        x, y, yaw : array_like, shape (N,)
            Sampled poses (m, m, rad), N >= 2, finite.
        curvature : array_like, shape (N,), optional
            Curvature (1/m) driven from each sample; default from consecutive headings.
        direction : array_like, shape (N,), optional
            +1 / -1 per sample; default forward.
        s : array_like, shape (N,), optional
            Arc length (m), non-decreasing; default the chord lengths summed.

        Returns
        -------
        SampledPath

        Raises
        ------
        PathError
            Naming the sample and field of the first bad value.
        """
        try:
            poses = np.stack([np.asarray(x, float), np.asarray(y, float), np.asarray(yaw, float)], -1)
        except (TypeError, ValueError) as exc:
            raise PathError("samples", "x, y, yaw", f"must be three equal-length sequences of numbers "
                                                    f"({' '.join(str(exc).split())[:80]})") from None
        if poses.ndim != 2 or len(poses) < 2:
            raise PathError("samples", len(poses), "a sampled path needs at least 2 samples")
        if len(poses) > LIMITS.max_samples:
            raise PathError("samples", len(poses), f"a sampled path may have at most {LIMITS.max_samples} samples")
        ok = np.isfinite(poses) & (np.abs(poses) <= np.array([LIMITS.max_coordinate, LIMITS.max_coordinate, 1e6]))
        if not np.all(ok):
            bad = int(np.argwhere(~ok)[0, 0])
            raise PathError(f"samples[{bad}]", poses[bad].tolist(),
                            f"x, y must be finite within +-{LIMITS.max_coordinate:g} m, yaw within +-1e6 rad")
        if direction is None:
            direction = np.ones(len(poses))
        direction = np.asarray(direction, dtype=float)
        if not np.all(np.isin(direction, (1.0, -1.0))):
            bad = int(np.argwhere(~np.isin(direction, (1.0, -1.0)))[0, 0])
            raise PathError(f"samples[{bad}].direction", direction[bad], "must be 1 or -1")
        if s is None:
            step = np.linalg.norm(np.diff(poses[:, :2], axis=0), axis=1)
            s = np.concatenate([[0.0], np.cumsum(step)])
        s = np.asarray(s, dtype=float)
        if np.any(np.diff(s) < 0) or not np.all(np.isfinite(s)):
            bad = int(np.argmax(np.diff(s) < 0)) + 1
            raise PathError(f"samples[{bad}].s", float(s[bad]), "s must be finite and non-decreasing")
        if curvature is None:
            ds = np.diff(s)
            dyaw = wrap_angle(np.diff(poses[:, 2]))
            with np.errstate(divide="ignore", invalid="ignore"):
                k = np.where(ds > 0, dyaw / (direction[:-1] * ds), 0.0)
            curvature = np.concatenate([k, k[-1:]])
        curvature = np.asarray(curvature, dtype=float)
        if curvature.shape != (len(poses),) or direction.shape != (len(poses),) or s.shape != (len(poses),):
            raise PathError("samples", len(poses), "curvature, direction and s need one value per sample")
        ok = np.abs(curvature) <= LIMITS.max_curvature
        if not np.all(ok):
            bad = int(np.argwhere(~ok)[0, 0])
            raise PathError(f"samples[{bad}].curvature", float(curvature[bad]),
                            f"must be finite, in [-{LIMITS.max_curvature:g}, {LIMITS.max_curvature:g}] 1/m")
        if s[-1] - s[0] > LIMITS.max_path_length:
            raise PathError("samples", f"{s[-1] - s[0]:g} m",
                            f"a path may be at most {LIMITS.max_path_length:g} m long")
        return cls(s=s, poses=poses, curvature=curvature, direction=direction)

    @property
    def length(self) -> float:
        return float(self.s[-1] - self.s[0])

    @property
    def cusps(self) -> int:
        return int(np.count_nonzero(np.diff(self.direction) != 0))

    @property
    def max_abs_curvature(self) -> float:
        return float(np.max(np.abs(self.curvature[:-1]))) if len(self.curvature) > 1 else 0.0

    @property
    def start(self) -> Pose:
        return Pose(*map(float, self.poses[0]))

    def end_pose(self) -> Pose:
        return Pose(*map(float, self.poses[-1]))

    def nodes(self, step: float) -> PathNodes:
        """Sample the path at most ``step`` metres apart, driving each sample's curvature from its pose.

        Parameters
        ----------
        step : float
            As for :meth:`TractorPath.nodes`.

        Returns
        -------
        PathNodes
            Every given sample is a node; the nodes between lie on its arc.
        """
        if not step > 0:
            raise PathError("step", step, "must be > 0 (m)")
        lengths = np.diff(self.s)
        _check_node_count(lengths, step)
        return nodes_from_arcs(
            self.poses[:-1], self.curvature[:-1], self.direction[:-1], lengths, step, s0=self.s[:-1]
        )
