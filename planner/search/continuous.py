"""Continuous curvature in the chain search: the check every returned path passes, and the path's pieces.

Where the vehicle has a steering rate (``sigma``, 1/m^2,
:meth:`planner.pipeline.PlanRequest.sharpness`), the search carries the
tractor's curvature in its state and its primitives are clothoid pieces at
the rate limit (:mod:`planner.search.expand`), so its paths are continuous by
construction. :func:`curvature_defects` is the independent check of that
construction, applied to every path the search would return
(:meth:`planner.search.expand.Pass.found`): a path that fails it is not
returned.

A search piece is a tuple ``(curvature, direction, length)`` (an arc or a
line, as without a steering rate) or ``(curvature, direction, length,
curvature_end)`` (a clothoid when the two curvatures differ).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.chain.reversing import ReverseSteering
from planner.model.path import Pose, Segment, TractorPath
from planner.model.vehicle import Vehicle

from .dock import TrailerSteering

__all__ = ["CurvatureDefects", "clothoid_length", "curvature_defects", "dock_start", "is_continuous",
           "path_of_pieces", "piece_of_segment", "ramped", "steered_start"]

#: Slack (1/m, 1/m^2) of the check for rounding: the search's curvatures are level values or
#: their differences over whole steps, so a real defect is many orders above it.
CONTINUITY_SLACK = 1e-9


@dataclass(frozen=True)
class CurvatureDefects:
    """What keeps a path from being continuous within a sharpness.

    Attributes
    ----------
    largest_jump : float
        The largest curvature step (1/m) at a join the check covers (between
        cusps; also at cusps when they must be continuous).
    largest_sharpness : float
        The largest |dkappa/ds| (1/m^2) of any clothoid segment.
    where : int or None
        Index of the first segment whose start (a jump) or whose sharpness is
        out of bounds; None when the path passes.
    """

    largest_jump: float
    largest_sharpness: float
    where: int | None


def curvature_defects(path: TractorPath, sharpness: float, *, at_cusps: bool = False,
                      slack: float = CONTINUITY_SLACK) -> CurvatureDefects:
    """How far ``path`` is from continuous curvature with ``|dkappa/ds| <= sharpness``.

    Zero-length segments are skipped (they are no motion). A change of
    direction is a cusp, where the vehicle stands: the curvature may jump
    there unless ``at_cusps``. A jump at a join is a segment boundary whose
    curvature differs on its two sides by more than ``slack``.

    Parameters
    ----------
    path : TractorPath
    sharpness : float
        sigma (1/m^2), > 0.
    at_cusps : bool
        Whether the curvature must be continuous through cusps too.
    slack : float
        Rounding allowance (1/m for jumps, 1/m^2 for sharpness).

    Examples
    --------
    >>> p = TractorPath(Pose(0, 0, 0), (Segment(0.0, 1, 1.0, curvature_end=0.2), Segment(0.2, 1, 1.0)))
    >>> curvature_defects(p, 0.2).where is None, curvature_defects(p, 0.1).where
    (True, 0)
    >>> curvature_defects(TractorPath(Pose(0, 0, 0), (Segment(0.0, 1, 1.0), Segment(0.3, 1, 1.0))), 1.0).where
    1
    """
    jump = rate = 0.0
    where: int | None = None
    previous: Segment | None = None
    for i, seg in enumerate(path.segments):
        if seg.length <= 0.0:
            continue
        seg_rate = abs(seg.sharpness)
        rate = max(rate, seg_rate)
        bad = seg_rate > sharpness + slack
        if previous is not None and (at_cusps or previous.direction == seg.direction):
            step = abs(seg.curvature - previous.end_curvature)
            jump = max(jump, step)
            bad |= step > slack
        if bad and where is None:
            where = i
        previous = seg
    return CurvatureDefects(jump, rate, where)


def is_continuous(path: TractorPath, sharpness: float, *, at_cusps: bool = False) -> bool:
    """Whether ``path`` has continuous curvature (between cusps, or everywhere) within ``sharpness`` (1/m^2)."""
    return curvature_defects(path, sharpness, at_cusps=at_cusps).where is None


def piece_of_segment(seg: Segment) -> tuple:
    """A segment as a search piece: 3 values for an arc, 4 (with the end curvature) for a clothoid."""
    if seg.curvature_end is None:
        return (seg.curvature, seg.direction, seg.length)
    return (seg.curvature, seg.direction, seg.length, seg.curvature_end)


def path_of_pieces(start: Pose, pieces) -> TractorPath:
    """A path of search pieces (see the module docstring), consecutive arcs of one curvature and direction joined.

    Clothoids stay as they are (two with one sharpness would join, but the
    search's pieces seldom line up so, and a join changes nothing driven).
    Pieces of zero length are dropped; with none left the path is one
    zero-length straight, as :meth:`TractorPath.from_pieces` makes it.

    Examples
    --------
    >>> segs = path_of_pieces(Pose(0, 0, 0), [(0.0, 1, 1.0, 0.2), (0.2, 1, 0.5), (0.2, 1, 0.5, 0.2)]).segments
    >>> [(s.curvature, s.length, s.curvature_end) for s in segs]
    [(0.0, 1.0, 0.2), (0.2, 1.0, None)]
    """
    merged: list[list] = []
    for piece in pieces:
        k, d, u = float(piece[0]), int(piece[1]), float(piece[2])
        k1 = float(piece[3]) if len(piece) > 3 else k
        if u <= 0.0:
            continue
        if k1 == k and merged and merged[-1][3] == k == merged[-1][0] and merged[-1][1] == d:
            merged[-1][2] += u
        else:
            merged.append([k, d, u, k1])
    segments = tuple(Segment(k, d, u, curvature_end=None if k1 == k else k1) for k, d, u, k1 in merged)
    return TractorPath(start, segments or (Segment(0.0, 1, 0.0),))


def clothoid_length(change: float, sharpness: float, step: float) -> float:
    """The length (m) of a clothoid changing the curvature by ``change`` (1/m) at most at ``sharpness``.

    Rounded up to whole steps of ``step`` (m), so that the search's rollout
    and verification place their nodes alike; 0 for no change.

    Examples
    --------
    >>> clothoid_length(0.2, 0.1, 0.05), clothoid_length(0.0, 0.1, 0.05)
    (2.0, 0.0)
    """
    if change == 0.0:
        return 0.0
    return max(1, math.ceil(abs(change) / sharpness / step - 1e-9)) * step



def ramped(segments, sharpness: float) -> tuple[Segment, ...] | None:
    """Constant-curvature ``segments`` made continuous: each curvature step a clothoid centred on its join.

    The clothoid of a step of ``dk`` is ``|dk| / sharpness`` long, half on
    either side of the join, so it turns the heading by what the step did
    (the area under the curvature is kept) and moves the end only by the
    second-order difference of the two heading profiles: millimetres to
    centimetres for the steps of a Dubins curve, which a goal tolerance
    takes (the caller simulates the result and checks where it ends). The
    first and last pieces keep their curvature at the curve's ends.

    An arc between two straights too short to hold its two clothoids (a
    small correction of a Dubins curve: a few degrees at full lock) becomes
    two clothoids meeting at the peak ``sqrt(|kappa| length sharpness)``,
    centred on the arc's middle: the same deflection, the elementary CC turn
    of Fraichard & Scheuer (2004) without its arc, reaching into the
    straights on either side. None when a piece is shorter than what its
    neighbours' clothoids take of it, or the segments change direction or
    already hold clothoids.

    Examples
    --------
    >>> segs = ramped([Segment(0.0, 1, 1.0), Segment(0.5, 1, 3.0), Segment(0.0, 1, 2.0)], 0.5)
    >>> [(s.curvature, s.end_curvature, s.length) for s in segs]
    [(0.0, 0.0, 0.5), (0.0, 0.5, 1.0), (0.5, 0.5, 2.0), (0.5, 0.0, 1.0), (0.0, 0.0, 1.5)]
    >>> segs = ramped([Segment(0.0, 1, 1.0), Segment(0.5, 1, 0.25), Segment(0.0, 1, 1.0)], 0.5)
    >>> [(s.curvature, s.end_curvature, s.length) for s in segs]
    [(0.0, 0.0, 0.625), (0.0, 0.25, 0.5), (0.25, 0.0, 0.5), (0.0, 0.0, 0.625)]
    """
    live: list[list] = []
    for seg in segments:
        if seg.length <= 0.0:
            continue
        if seg.is_clothoid or (live and seg.direction != live[0][1]):
            return None
        if live and live[-1][0] == seg.curvature:
            live[-1][2] += seg.length
        else:
            live.append([seg.curvature, seg.direction, seg.length])
    if not live:
        return None
    n = len(live)
    # the short arcs between straights, as their triangles' peaks (None: the piece keeps its curvature)
    peak: list[float | None] = [None] * n
    for i in range(1, n - 1):
        k, length = live[i][0], live[i][2]
        if k != 0.0 and live[i - 1][0] == 0.0 == live[i + 1][0] and length < abs(k) / sharpness:
            peak[i] = math.copysign(math.sqrt(abs(k) * length * sharpness), k)
    # what the clothoids take of each piece at its start and at its end (m)
    head, tail = [0.0] * n, [0.0] * n
    ramps = [0.0] * n  # the clothoid at the join after piece i (its length)
    for i in range(n - 1):
        if peak[i] is None and peak[i + 1] is None:
            ramps[i] = abs(live[i + 1][0] - live[i][0]) / sharpness
            tail[i] += 0.5 * ramps[i]
            head[i + 1] += 0.5 * ramps[i]
    for i, p in enumerate(peak):
        if p is not None:
            reach = abs(p) / sharpness - 0.5 * live[i][2]
            tail[i - 1] += reach
            head[i + 1] += reach
    out: list[Segment] = []
    for i, (k, d, length) in enumerate(live):
        p = peak[i]
        if p is not None:
            w = abs(p) / sharpness
            out.extend((Segment(0.0, d, w, curvature_end=p), Segment(p, d, w, curvature_end=0.0)))
            continue
        hold = length - head[i] - tail[i]
        if hold < -1e-12:
            return None
        if hold > 0.0:
            out.append(Segment(k, d, hold))
        if ramps[i] > 0.0:
            out.append(Segment(k, d, ramps[i], curvature_end=live[i + 1][0]))
    return tuple(out)


def steered_start(vehicle: Vehicle, gamma: float, states: np.ndarray, kappa_t: np.ndarray, arrival: np.ndarray,
                  stands: np.ndarray, at_cusps: bool) -> np.ndarray:
    """The tractor curvature (1/m) each steered reverse primitive starts at: free where the vehicle stands.

    A node reached in reverse goes on from the curvature it arrived at
    (``arrival``, 1/m): the path is continuous through it. At the root and
    at a cusp (``stands``), where the vehicle stands and may steer, it
    starts at what the trailer-steering law commands there, as the arcs'
    search does (:class:`planner.search.dock.TrailerSteering` for one
    trailer, :class:`planner.chain.reversing.ReverseSteering` for more),
    so that the primitive steers the trailer from its first metre instead
    of ramping away from the forward curvature it stood on; unless
    ``at_cusps``, where it starts at the arrival curvature (straight at the
    root).

    Parameters
    ----------
    vehicle : Vehicle
    gamma : float
        Largest |tractor curvature| (1/m).
    states : ndarray (P, 3 + n)
        The chain states the primitives start from.
    kappa_t : ndarray (P,)
        The last trailer's wanted curvature of each primitive (1/m).
    arrival : ndarray (P,)
        The curvature each node arrived at (1/m), NaN at the root.
    stands : ndarray (P,) of bool
        Whether the vehicle stands there (root or cusp).
    at_cusps : bool
        Whether the curvature must be continuous through cusps too.
    """
    held = np.nan_to_num(np.asarray(arrival, float), nan=0.0)
    if at_cusps or not np.any(stands):
        return held
    if vehicle.n_trailers == 1:
        law = TrailerSteering.of(vehicle, gamma)
        first = law.curvature(states[:, 3], law.reference(kappa_t))
    else:
        first = ReverseSteering.of(vehicle, gamma).curvature(states[:, 3:], kappa_t)
    return np.where(stands, first, held)


def dock_start(free: tuple | None, arrival: float) -> float:
    """The curvature (1/m) a rate-limited reversing dock shot starts at.

    Where the vehicle stands and may steer (the dock follows a forward
    arrival: a cusp, without ``continuous_at_cusps``) the caller passes
    ``free``, the same shot without a rate limit, and the dock starts at what
    the law commands first: that shot's first curvature (the law and its
    clip are one, :func:`planner.search.dock.reverse_dock_shot`), so that it
    steers the trailer from its first metre instead of ramping away from
    the forward curvature it stood on. Else (``free`` None or without a
    path) the curvature it arrived at (``arrival``, 1/m): continuous.
    """
    return float(free[0].curvature) if free else float(arrival)
