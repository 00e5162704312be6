"""Reversing docks of law steps made continuous in curvature within the steering rate.

Stage 2 docks a chain by steering its trailers backwards with a law
(:mod:`planner.search.dock`) and returns each law step as its own arc: a
reversing dock is hundreds of pieces of a few centimetres, the curvature
stepping at every join, and the speed profile stops to re-steer at each.
:func:`planner.model.clothoids.continuous_path` puts one clothoid at sigma
on each jump and closes each stretch by its pieces' lengths and
curvatures; on hundreds of steps whose ramps all overlap it does not
close. A fit that does close does not help either: the law steers faster
than sigma (the general 2-trailer's law changes its curvature at about
0.11 1/m^2 against a sigma of 0.043), and a passive trailer is unstable
in reverse, so any profile within sigma drives the trailers far off the
law's track (open loop, 8 m and 38 degrees off the truck yard's door 1).

:func:`dock_candidate` therefore drives the dock again, closed loop: the
reverse law with the tractor's curvature rate limited to sigma
(:func:`planner.chain.reversing.reverse_track` with ``sharpness``, as the
curvature-state search docks), from the chain's state at the start of a
reversing stretch, each law step a clothoid, successive clothoids of one
sharpness merged (:func:`merge_clothoids`, the same path). The stretches
before it are made continuous open loop (they are driven forwards, or are
verified like everything else): the jump-by-jump fit, or
:func:`profile_stretch`, which reads a run of short pieces as a sampled
curvature profile kappa(s):

1. **Cell averages.** The stretch's curvature is averaged over cells of
   :data:`CELL` metres (the exact integral of each piece over each cell, so
   the heading each cell turns is kept), joined linearly.
2. **The rate.** The profile is limited to ``|dkappa/ds| <= sigma`` by the
   mean of a forward and a backward rate-limited pass (each sigma-Lipschitz,
   so their mean is; centred on each step, as a ramp centred on a jump
   keeps the turn's heading), to ``|kappa| <= kappa_max``, and, at a cusp
   that must be passed at zero curvature (``across_cusps``), to the cone
   ``sigma * distance`` from that cusp (a clip by a sigma-Lipschitz bound
   keeps the rate).
3. **Merging.** The knots are thinned where the profile is nearly linear
   (Douglas-Peucker in curvature, :data:`KNOT_TOLERANCE`): a chord of a
   sigma-Lipschitz polyline keeps its rate, so each kept stretch between
   knots is one clothoid segment (``curvature`` to ``curvature_end``), or an
   arc where both ends agree.
4. **Closure.** Gauss-Newton steps on the knots' curvatures and the
   stretch's length (the least weighted change, derivatives by differences
   of the closed-form end pose) end the stretch at its old end pose within
   :data:`planner.model.clothoids.FIT_TOLERANCE`.

Every candidate is verified with the whole chain and the goal tolerance;
:func:`planner.smoothing.shortcut.smooth_verified` verifies what it is
given again, like every other candidate, and returns it only if it passes.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import replace

import numpy as np

from planner.chain.jackknife import reverse_limits
from planner.chain.kinematics import simulate
from planner.chain.reversing import ReverseLine, reverse_track
from planner.check.collision import ObstacleWorld
from planner.check.verification import VerificationReport, verify
from planner.model.clothoids import FIT_TOLERANCE, ClothoidPiece, rate_limited
from planner.model.fresnel import clothoid_poses
from planner.model.grid import OccupancyGrid
from planner.model.path import Pose, Segment, TractorPath, wrap_angle
from planner.model.vehicle import Vehicle

from .metrics import continuity

__all__ = ["CELL", "DOCK_STEPS", "KNOT_TOLERANCE", "dock_candidate", "merge_clothoids", "profile_stretch"]

#: m: the cells the stretch's curvature is averaged over (the law's steps are 2.5-5 cm; a cell of 2 cm follows them)
CELL = 0.02
#: 1/m: the largest curvature the thinned profile may leave between a knot and the profile it replaces
KNOT_TOLERANCE = 2e-4
#: m: the law steps a reversing dock is driven again with, tried in this order (longest first: fewer clothoids)
DOCK_STEPS = (0.5, 0.2, 0.05)
# re-driven docks verified at most per path (each is one whole-chain verification): a count, so it ends alike anywhere
_MAX_VERIFIED = 8
# 1/m^2: two clothoids whose sharpness differs by less than this are one (the law at its limit, in rounding)
_SAME_SHARPNESS = 1e-9
# the rate the profile is built at, as a share of sigma: the closure's small changes of the knots stay within sigma
_RATE_SHARE = 0.98
# Gauss-Newton steps of the closure at most (it converges in a few; a failure to is a failed candidate)
_ITERATIONS = 20
# weight of a curvature change (1/m) against a length change (m) in the closure's least change, as the fit's
_CURVATURE_WEIGHT = 1e-2
# 1/m: curvature jumps at or below this are no jump (the rounding of recovered segments)
_STEP = 1e-9


def _stretches(segments: Iterable[Segment]) -> list[list[Segment]]:
    """The segments with length, cut at the cusps (where the direction of travel changes)."""
    out: list[list[Segment]] = []
    for seg in segments:
        if seg.length <= 0.0:
            continue
        if out and out[-1][-1].direction == seg.direction:
            out[-1].append(seg)
        else:
            out.append([seg])
    return out


def _cell_averages(k0: np.ndarray, k1: np.ndarray, lengths: np.ndarray, cells: int) -> np.ndarray:
    """The mean curvature (1/m) of the profile over each of ``cells`` equal cells of the stretch.

    The integral of the piecewise linear profile (the heading it turns, per
    unit of direction) at every cell boundary, differenced: exact, so the
    cells together turn the stretch's heading.
    """
    bounds = np.concatenate([[0.0], np.cumsum(lengths)])
    heading = np.concatenate([[0.0], np.cumsum(0.5 * (k0 + k1) * lengths)])  # integral at the piece boundaries
    edges = np.linspace(0.0, bounds[-1], cells + 1)
    idx = np.clip(np.searchsorted(bounds, edges, side="right") - 1, 0, lengths.size - 1)
    u = np.clip(edges - bounds[idx], 0.0, lengths[idx])
    slope = np.where(lengths[idx] > 0.0, (k1[idx] - k0[idx]) / np.where(lengths[idx] > 0.0, lengths[idx], 1.0), 0.0)
    integral = heading[idx] + k0[idx] * u + 0.5 * slope * u * u
    return np.diff(integral) / np.diff(edges)


def _rate_limited(values: np.ndarray, step: float, rate: float) -> np.ndarray:
    """The mean of a forward and a backward pass limiting ``values`` (spaced ``step`` m) to slope ``rate``.

    Each pass follows the values where they change slowly enough and
    ramps at ``rate`` where they jump, behind the jump (forward) or ahead
    of it (backward); their mean ramps across it, centred.
    """
    most = rate * step
    forward = values.copy()
    for i in range(1, forward.size):
        forward[i] = min(max(forward[i], forward[i - 1] - most), forward[i - 1] + most)
    backward = values.copy()
    for i in range(backward.size - 2, -1, -1):
        backward[i] = min(max(backward[i], backward[i + 1] - most), backward[i + 1] + most)
    return 0.5 * (forward + backward)


def _thinned(s: np.ndarray, k: np.ndarray, tolerance: float) -> np.ndarray:
    """Indices of the knots Douglas-Peucker keeps: the profile between two kept knots is linear within ``tolerance``."""
    keep = np.zeros(s.size, dtype=bool)
    keep[[0, -1]] = True
    todo = [(0, s.size - 1)]
    while todo:
        a, b = todo.pop()
        if b - a < 2:
            continue
        inner = np.arange(a + 1, b)
        chord = k[a] + (k[b] - k[a]) * (s[inner] - s[a]) / (s[b] - s[a])
        off = np.abs(k[inner] - chord)
        worst = int(np.argmax(off))
        if off[worst] > tolerance:
            m = int(inner[worst])
            keep[m] = True
            todo.extend([(a, m), (m, b)])
    return np.flatnonzero(keep)


def _end_pose(start: np.ndarray, knots: np.ndarray, direction: int, spans: np.ndarray) -> np.ndarray:
    """End pose (3,) of the linear profile through ``knots`` (1/m) over ``spans`` (m), in closed form."""
    local = clothoid_poses(np.zeros((spans.size, 3)), knots[:-1], knots[1:], float(direction), spans, spans)
    yaw = start[2] + np.concatenate([[0.0], np.cumsum(local[:-1, 2])])
    c, sn = np.cos(yaw), np.sin(yaw)
    return np.array([start[0] + float(np.sum(c * local[:, 0] - sn * local[:, 1])),
                     start[1] + float(np.sum(sn * local[:, 0] + c * local[:, 1])),
                     start[2] + float(np.sum(local[:, 2]))])


def _closed(start: np.ndarray, target: np.ndarray, knots: np.ndarray, spans: np.ndarray, direction: int,
            free: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The knots and spans, changed as little as it takes, whose profile ends at ``target``; None if it does not.

    The unknowns are the curvatures of the knots marked ``free`` and the
    stretch's length (every span scaled alike); each Gauss-Newton step is
    the least change in metres, a curvature change weighted as
    :data:`_CURVATURE_WEIGHT` 1/m per metre, that removes the miss to first
    order.
    """
    total = float(spans.sum())
    idx = np.flatnonzero(free)
    weights = np.concatenate([np.full(idx.size, _CURVATURE_WEIGHT), [1.0]])

    def unpack(params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k = knots.copy()
        k[idx] = params[:-1]
        return k, spans * (params[-1] / total)

    def miss(params: np.ndarray) -> np.ndarray:
        k, spans_now = unpack(params)
        out = _end_pose(start, k, direction, spans_now) - target
        out[2] = wrap_angle(float(out[2]))
        return out

    params = np.concatenate([knots[idx], [total]])
    residual = miss(params)
    for _ in range(_ITERATIONS):
        if max(math.hypot(residual[0], residual[1]), abs(residual[2])) <= 0.05 * FIT_TOLERANCE:
            break
        delta = np.concatenate([np.full(idx.size, 1e-7), [1e-6]])
        jac = np.empty((3, params.size))
        for j in range(params.size):
            trial = params.copy()
            trial[j] += delta[j]
            jac[:, j] = (miss(trial) - residual) / delta[j]
        step = weights * np.linalg.lstsq(jac * weights[None, :], -residual, rcond=None)[0]
        for _halving in range(6):
            trial = params + step
            if trial[-1] > 0.0:
                got = miss(trial)
                if np.linalg.norm(got) < np.linalg.norm(residual):
                    params, residual = trial, got
                    break
            step = 0.5 * step
        else:
            break
    if max(math.hypot(residual[0], residual[1]), abs(residual[2])) > FIT_TOLERANCE:
        return None
    return unpack(params)


def profile_stretch(start: Pose, stretch: Sequence[Segment], sigma: float, kappa_max: float, *,
                    zero_start: bool = False, zero_end: bool = False, target: Pose | None = None
                    ) -> list[Segment] | None:
    """One stretch (one direction) as a continuous curvature profile within ``sigma``, ending where it ended.

    Parameters
    ----------
    start : Pose
        Where the stretch starts.
    stretch : sequence of Segment
        Segments with length, all of one direction.
    sigma : float
        Largest ``|dkappa/ds|`` (1/m^2), > 0.
    kappa_max : float
        Largest ``|kappa|`` (1/m), > 0.
    zero_start, zero_end : bool
        The profile is zero at the stretch's start (end): a cusp passed with
        continuous curvature.
    target : Pose, optional
        Where the stretch is to end; default where it ends from ``start``.

    Returns
    -------
    list of Segment or None
        Clothoids and arcs (see the module docstring); None when the
        stretch is too short for its ramps to zero or the closure does not
        end it within :data:`planner.model.clothoids.FIT_TOLERANCE`.
    """
    direction = stretch[0].direction
    k0 = np.array([seg.curvature for seg in stretch], dtype=float)
    k1 = np.array([seg.end_curvature for seg in stretch], dtype=float)
    lengths = np.array([seg.length for seg in stretch], dtype=float)
    total = float(lengths.sum())
    cells = max(2, int(math.ceil(total / CELL)))
    step = total / cells
    rate = _RATE_SHARE * sigma
    # knots: the stretch's two ends and the cells' centres; the ends take their cell's mean
    mean = _cell_averages(k0, k1, lengths, cells)
    s = np.concatenate([[0.0], (np.arange(cells) + 0.5) * step, [total]])
    k = np.concatenate([[k0[0]], mean, [k1[-1]]])
    k = _rate_limited(np.interp(np.arange(cells + 1) * step, s, k), step, rate)
    s = np.arange(cells + 1) * step
    limit = np.full(s.size, kappa_max * _RATE_SHARE)
    if zero_start:
        limit = np.minimum(limit, rate * s)
    if zero_end:
        limit = np.minimum(limit, rate * (total - s))
    k = np.clip(k, -limit, limit)
    keep = _thinned(s, k, KNOT_TOLERANCE)
    knots, spans = k[keep], np.diff(s[keep])
    free = np.ones(knots.size, dtype=bool)
    free[0], free[-1] = not zero_start, not zero_end
    goal = (target or TractorPath(start, tuple(stretch)).end_pose()).as_array()
    closed = _closed(start.as_array(), goal, knots, spans, direction, free)
    if closed is None:
        return None
    knots, spans = closed
    slopes = np.abs(np.diff(knots)) / spans
    if np.any(slopes > sigma) or np.any(np.abs(knots) > kappa_max):
        return None
    return _segments(knots, spans, direction)


def _segments(knots: np.ndarray, spans: np.ndarray, direction: int) -> list[Segment]:
    """Segments of the linear profile through ``knots`` (1/m) over ``spans`` (m): clothoids, arcs where flat."""
    return [Segment(a, direction, u, curvature_end=None if abs(b - a) <= _STEP else b)
            for a, b, u in zip(knots[:-1].tolist(), knots[1:].tolist(), spans.tolist())]


def _fitted_stretch(pose: Pose, stretch: Sequence[Segment], sigma: float, kappa_max: float, zero_start: bool,
                    zero_end: bool) -> list[Segment] | None:
    """A stretch before the dock made continuous: kept if it is, else the jump-by-jump fit
    (:func:`planner.model.clothoids.rate_limited`), else :func:`profile_stretch`; None if neither closes."""
    ends_ok = ((not zero_start or abs(stretch[0].curvature) <= _STEP)
               and (not zero_end or abs(stretch[-1].end_curvature) <= _STEP))
    if ends_ok and continuity(stretch, sigma).ok:
        return list(stretch)
    pieces = [ClothoidPiece(seg.curvature, seg.end_curvature, seg.direction, seg.length) for seg in stretch]
    fit = rate_limited(pose, pieces, sigma, kappa_max, zero_start=zero_start, zero_end=zero_end)
    if fit is not None:
        return [Segment(q.curvature, q.direction, q.length, curvature_end=q.curvature_end) for q in fit]
    return profile_stretch(pose, stretch, sigma, kappa_max, zero_start=zero_start, zero_end=zero_end)


def dock_candidate(vehicle: Vehicle, grid: OccupancyGrid, path: TractorPath, report: VerificationReport,
                   sigma: float, kappa_max: float, *, world: ObstacleWorld,
                   ends_well: Callable[[VerificationReport], bool] | None = None,
                   across_cusps: bool = False, goal: Pose | None = None) -> TractorPath | None:
    """A reversing dock of ``path`` driven again under the steering rate: continuous, verified, at the goal.

    A passive trailer is unstable in reverse: along a given tractor
    profile a change of a millimetre grows by about ``exp(s / L)``, so the
    reverse law's steps cannot be smoothed open loop (a fit within sigma of
    a law that steers faster than sigma takes a 2-trailer truck 8 m off its
    door). The last stretch of a path that ends reversing with trailers is
    instead driven again from the chain's state at its start (the cusp, or
    the path's start) by the reverse law with the tractor's curvature rate
    limited to sigma (:func:`planner.chain.reversing.reverse_track` with
    ``sharpness``), its last trailer along the line of ``goal`` (the goal
    last trailer's pose; default where ``report`` has it end, within the
    plan's goal tolerance) as the search's dock shot steers it, each law step a
    clothoid. The law's step is the merging: the steps of
    :data:`DOCK_STEPS` are tried longest first (fewer, longer clothoids;
    the law holds its rate over each), each from the stretch's own first
    curvature and from straight (a stand at a cusp or the start may steer
    either). The stretches before it are made continuous as
    :func:`planner.model.clothoids.continuous_path` does, else as a
    profile (:func:`profile_stretch`); with ``across_cusps`` a cusp is passed
    at zero curvature, the dock starting straight.

    Each candidate is verified (:func:`planner.check.verification.verify`
    with ``report``'s options) and asked ``ends_well``; the first that
    passes is returned, None when none does (or the path does not end
    reversing with trailers, or is continuous already). The goal unit is
    the last: the dock shot steers the last trailer.
    """
    if not vehicle.n_trailers or continuity(path, sigma, across_cusps).ok:
        return None
    stretches = _stretches(path.segments)
    if stretches[-1][0].direction > 0:
        return None
    zero_start = [False] * len(stretches)
    zero_end = [False] * len(stretches)
    if across_cusps:
        for i in range(len(stretches) - 1):
            if abs(stretches[i][-1].end_curvature - stretches[i + 1][0].curvature) > _STEP:
                zero_end[i] = zero_start[i + 1] = True
    options = report.options
    if goal is None:
        x, y, yaw = (float(v) for v in report.trajectory.poses[-1, -1])
        goal = Pose(x, y, yaw)
    limits = reverse_limits(vehicle, kappa_max).limits
    verified = 0
    # the dock from the start of each reversing stretch, the last first (it keeps the search's manoeuvre up to there)
    for m in [i for i, st in enumerate(stretches) if st[0].direction < 0][::-1]:
        head = _continuous_head(stretches[:m], path.start, sigma, kappa_max, zero_start, zero_end, across_cusps)
        if head is None:
            continue
        pose = TractorPath(path.start, tuple(head)).end_pose()
        joints = np.asarray(options.initial_joint_angles if options.initial_joint_angles is not None
                            else np.zeros(vehicle.n_trailers), float)
        if head:
            joints = simulate(vehicle, TractorPath(path.start, tuple(head)), step=report.step,
                              initial_joint_angles=options.initial_joint_angles).joint_angles[-1]
        length = math.fsum(seg.length for st in stretches[m:] for seg in st)
        line = ReverseLine.through(goal.x, goal.y, goal.yaw + math.pi, 2.0 * length + 10.0)
        state = np.concatenate([pose.as_array(), joints])
        first = stretches[m][0].curvature
        starts = [0.0] if across_cusps and m > 0 else [float(np.clip(first, -kappa_max, kappa_max)), 0.0]
        for step in DOCK_STEPS:
            for curvature0 in dict.fromkeys(starts):
                track = reverse_track(vehicle, state, line, gamma=kappa_max, step=step,
                                      max_length=2.0 * length + 10.0, sharpness=_RATE_SHARE * sigma,
                                      curvature0=curvature0, limits=limits)
                if not track.reached or track.jackknifed or not track.curvature.size:
                    continue
                candidate = TractorPath(path.start, tuple(head) + tuple(merge_clothoids(track.segments())),
                                        start_joint_angles=path.start_joint_angles)
                if not continuity(candidate, sigma, across_cusps).ok:
                    continue
                if ends_well is not None:
                    # the goal first, on the dock alone (a fraction of a verification): most misses are caught here
                    dock = TractorPath(pose, tuple(candidate.segments[len(head):]))
                    alone = simulate(vehicle, dock, step=report.step, initial_joint_angles=joints)
                    if not ends_well(replace(report, trajectory=alone)):
                        continue
                if verified >= _MAX_VERIFIED:
                    return None
                verified += 1
                final = verify(vehicle, grid, candidate, options, world=world)
                if final.passed and (ends_well is None or ends_well(final)):
                    return candidate
    return None


def _continuous_head(stretches: Sequence[Sequence[Segment]], start: Pose, sigma: float, kappa_max: float,
                     zero_start: Sequence[bool], zero_end: Sequence[bool], across_cusps: bool) -> list[Segment] | None:
    """The stretches before a dock made continuous (:func:`_fitted_stretch`), one after another; None if one
    does not fit. With ``across_cusps`` the last ends at zero curvature, where the dock starts straight."""
    head: list[Segment] = []
    pose = start
    for i, stretch in enumerate(stretches):
        last = i == len(stretches) - 1
        fitted = _fitted_stretch(pose, stretch, sigma, kappa_max, zero_start[i],
                                 zero_end[i] or (across_cusps and last))
        if fitted is None:
            return None
        head.extend(fitted)
        pose = TractorPath(pose, tuple(fitted)).end_pose()
    return head


def merge_clothoids(segments: list[Segment]) -> list[Segment]:
    """Successive clothoids of one sharpness (the law at its rate limit, or holding) joined: the same path."""
    out: list[Segment] = []
    for seg in segments:
        if out:
            prev = out[-1]
            if (prev.direction == seg.direction and abs(prev.end_curvature - seg.curvature) <= _STEP
                    and abs(prev.sharpness - seg.sharpness) <= _SAME_SHARPNESS):
                out[-1] = Segment(prev.curvature, prev.direction, prev.length + seg.length,
                                  curvature_end=None if abs(seg.end_curvature - prev.curvature) <= _STEP
                                  else seg.end_curvature)
                continue
        out.append(seg)
    return out
