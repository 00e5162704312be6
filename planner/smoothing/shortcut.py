"""The smoothing pass: shortcuts of a verified path by analytic curves, kept where the whole chain passes.

A path from either stage is a chain of constant-curvature pieces as the
stage found them: the chain search's lattice leaves primitives that steer
left and right in turn up a straight aisle, stage 1 the detours of its
samples. The pass replaces sub-sequences of the path's segments by the
shortest forward (or, in a reverse stretch, reverse) Dubins curve of the
planning radius between their end poses (:func:`planner.smoothing.dubins.dubins_segments`: the
curves of :class:`planner.model.omplcurves.CurveMetric`, in closed form),
wherever that leaves a path that weaves less and the whole chain still
passes.

The pass is greedy and deterministic. From each waypoint (a segment
boundary, from the start on) it lengthens the shortcut one waypoint at a
time within the stretch between two cusps (cusps stay where they are: a
curve of one direction does not cross them), and keeps the longest one that

* is shorter than the segments it replaces (a shortest curve already there
  is left alone, without computing it),
* makes the whole path weave less (:meth:`planner.smoothing.metrics.Weave.better_than`:
  fewer curvature sign flips, or as few with less steering in total), and
* passes the chain check from that waypoint to the end of the path (the
  trailers behind the shortcut move differently all the way to the goal):
  joint limits, the map's edges, contact between units, and each unit's
  obstacle clearance as verification requires it (:func:`chain_clear`),
  and still ends at the goal as the plan requires (``ends_well``).

After ``max_failures`` failed checks in a row it moves on to the next
waypoint; counts (:class:`~planner.smoothing.options.SmoothingOptions`)
bound the whole pass, so that it smooths the same way on any machine.
:func:`smooth_verified` then verifies the smoothed path from its start with
:func:`planner.check.verification.verify`, the same independent check as
every returned path, and returns the unsmoothed (verified) path if it fails.

With a steering rate (sigma, :meth:`planner.pipeline.PlanRequest.sharpness`)
the shortcuts are CC-Dubins curves at sigma
(:func:`planner.model.clothoids.cc_dubins`), taken only between waypoints
where they add no curvature jump (zero curvature on both sides, or a jump
there already), and what still jumps after the pass is fitted: each jump
becomes a clothoid at sigma, each stretch re-closed on its end
(:func:`planner.model.clothoids.continuous_path`), and where those
clothoids do not fit, or their path fails, the stretch's curvature is
refitted as one rate-limited profile (:func:`planner.model.clothoids.profile_fit`),
from the smoothest profile to the closest. :func:`smooth_verified`
then prefers a continuous path that passes to a smoother one with steps.
Where reversing is allowed, shortcuts may span cusps there, as
CC-Reeds-Shepp curves (:func:`planner.model.clothoids.cc_reeds_shepp`), and
a path with fewer cusps weaves less whatever its flips
(:meth:`planner.smoothing.metrics.Weave.better_than`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import replace

import numpy as np

from planner.chain.interunit import (
    effective_joint_limits,
    joint_contacts,
    nonadjacent_clearance,
    unit_centres,
    unit_corners,
)
from planner.chain.kinematics import ChainTrajectory, simulate
from planner.check.collision import ObstacleWorld
from planner.check.footprint import clearance_lower_bound
from planner.check.verification import VerificationReport, VerifyOptions, verify
from planner.core.budget import checkpoint
from planner.model.clothoids import PROFILE_ROUGHNESS, cc_dubins, cc_reeds_shepp, continuous_path
from planner.model.fresnel import clothoid_poses
from planner.model.grid import OccupancyGrid
from planner.model.path import Pose, Segment, TractorPath, arc_pose
from planner.model.vehicle import Vehicle

from .dubins import dubins_segments
from .metrics import CURVATURE_STEP, CURVATURE_ZERO, SmoothingSummary, Weave, continuity, weave
from .options import SmoothingOptions
from .profile import dock_candidate

__all__ = ["chain_clear", "smooth_path", "smooth_verified"]

# m: a shortcut must be at least this much shorter than what it replaces (below it, the curve is the same path)
_SHORTER = 1e-6


def chain_clear(vehicle: Vehicle, grid: OccupancyGrid, world: ObstacleWorld, traj: ChainTrajectory,
                options: VerifyOptions) -> bool:
    """Whether the chain's motion ``traj`` passes what verification checks, as a yes or no.

    The same rules and nodes as :func:`planner.check.verification.verify`
    (joint limits, every body corner inside the map, adjacent units by their
    contact tables, non-adjacent units, each unit's obstacle clearance with
    the distance-field bound and exact distances where it cannot decide),
    without the figures a report gives; exact distances from
    :meth:`ObstacleWorld.distance_within` (the same distances as fcl, in
    numpy). The final verification of a smoothed path stays :func:`verify`.
    On a trajectory sampled as verification samples it, it decides as
    verification does, so the final verification of a smoothed path passes.
    """
    poses, joints = traj.poses, traj.joint_angles
    if options.check_joint_limits and traj.n_trailers and np.any(np.abs(joints) > effective_joint_limits(vehicle)):
        return False
    if not np.all(grid.contains(unit_corners(vehicle, poses).reshape(-1, 2))):
        return False
    apart = options.unit_clearance
    for contact in joint_contacts(vehicle):
        clearance = contact.clearance(joints[:, contact.joint - 1])
        if np.any(clearance < apart) if apart > 0 else np.any(clearance <= 0.0):
            return False
    if vehicle.n_units >= 3:
        nearest = nonadjacent_clearance(vehicle, poses, exact=False)[0]
        if (nearest < apart) if apart > 0 else nearest <= 0.0:
            return False
    centres = unit_centres(vehicle, poses)
    for u, body in enumerate(vehicle.bodies):
        need = options.required_clearance(u)
        c, yaw = centres[:, u], poses[:, u, 2]
        doubtful = np.flatnonzero(clearance_lower_bound(grid, c, yaw, body.half_length, body.half_width) <= need)
        # every fourth doubtful node first: a motion that fails, fails over many nodes in a row
        for nodes in (doubtful[::4], np.setdiff1d(doubtful, doubtful[::4], assume_unique=True)):
            if not nodes.size:
                continue
            exact = world.distance_within(c[nodes], yaw[nodes], body.half_length, body.half_width, reach=need + 1e-6)
            if np.any(exact < need) if need > 0 else np.any(exact <= 0.0):
                return False
    return True



def _waypoints(start: Pose, segments: Sequence[Segment]) -> tuple[np.ndarray, np.ndarray]:
    """Pose (M + 1, 3) and arc length (M + 1,) of every segment boundary, the start and the end included."""
    poses = np.empty((len(segments) + 1, 3))
    pose = (start.x, start.y, start.yaw)
    poses[0] = pose
    for k, seg in enumerate(segments):
        if seg.curvature_end is None:
            pose = arc_pose(*pose, seg.curvature, seg.direction, seg.length)
        else:
            pose = tuple(clothoid_poses(np.array(pose), seg.curvature, seg.curvature_end, seg.direction, seg.length,
                                        seg.length).tolist())
        poses[k + 1] = pose
    s = np.concatenate([[0.0], np.cumsum([seg.length for seg in segments])])
    return poses, s


def _curve(radius: float, a: np.ndarray, b: np.ndarray, direction: int, sharpness: float | None = None
           ) -> list[Segment]:
    """The shortest Dubins curve from pose ``a`` to ``b`` driven in ``direction`` (+1 forward, -1 reverse).

    Reversing from ``a`` to ``b`` retraces the forward curve from ``b`` to
    ``a``: its segments in the opposite order, each driven backwards with
    the same curvature (the heading changes by ``direction * curvature`` per
    metre, so the turn is undone). With a ``sharpness`` (1/m^2), the
    CC-Dubins curve of curvature ``1 / radius`` instead
    (:func:`planner.model.clothoids.cc_dubins`): clothoids at that sharpness,
    zero curvature at both ends; ``[]`` when none closes.
    """
    pa, pb = Pose(*map(float, a)), Pose(*map(float, b))
    if sharpness is not None:
        cc = cc_dubins(pa, pb, 1.0 / radius, sharpness, direction)
        if cc is None:
            return []
        return [Segment(p.curvature, p.direction, p.length, curvature_end=p.curvature_end) for p in cc.pieces]
    if direction > 0:
        return list(dubins_segments(pa, pb, radius))
    return [Segment(s.curvature, -1, s.length) for s in reversed(dubins_segments(pb, pa, radius))]


def _rs_curve(radius: float, a: np.ndarray, b: np.ndarray, sharpness: float) -> list[Segment]:
    """The CC-Reeds-Shepp curve of curvature ``1 / radius`` at ``sharpness`` from pose ``a`` to ``b``, cusps
    and all (:func:`planner.model.clothoids.cc_reeds_shepp`); ``[]`` when none closes."""
    cc = cc_reeds_shepp(Pose(*map(float, a)), Pose(*map(float, b)), 1.0 / radius, sharpness)
    if cc is None:
        return []
    return [Segment(p.curvature, p.direction, p.length, curvature_end=p.curvature_end) for p in cc.pieces]


def _stops(segments: Sequence[Segment], s: np.ndarray, spacing: float, continuous: bool = False) -> list[int]:
    """The segment boundaries a shortcut may end at: the start, the end, the cusps, the ends of segments of at
    least ``spacing`` (m), and among runs of shorter segments, boundaries ``spacing`` apart.

    A steered reverse primitive of the chain search is dozens of short
    pieces; a shortcut ending inside one would be one of dozens of curves
    that differ by centimetres. With ``continuous`` (CC curves, which start
    and end straight) only boundaries where the curvature is zero on both
    sides or jumps already: a CC shortcut there adds no jump to the path.
    """
    out = [0]
    for k in range(1, len(segments)):
        before, after = segments[k - 1], segments[k]
        if continuous and before.direction == after.direction:
            k_in, k_out = before.end_curvature, after.curvature
            if abs(k_in - k_out) <= CURVATURE_STEP and abs(k_in) > CURVATURE_ZERO:
                continue  # inside a turn of continuous curvature: a straight-ended curve would add two jumps
        if (before.direction != after.direction or s[k] - s[out[-1]] >= spacing
                or before.length >= spacing or after.length >= spacing):
            out.append(k)
    out.append(len(segments))
    return out


def _check(vehicle: Vehicle, grid: OccupancyGrid, world: ObstacleWorld, options: VerifyOptions, step: float,
           start: np.ndarray, joints: np.ndarray, curve: Sequence[Segment], rejoin: np.ndarray,
           rest: Sequence[Segment], ends_well: Callable[[ChainTrajectory], bool] | None) -> ChainTrajectory | None:
    """The chain's motion along ``curve`` from ``start`` and then ``rest`` from ``rejoin``, if it passes; else None.

    The curve is checked first, alone: most shortcuts that fail, fail on
    their own curve, and it is short next to the rest of the path.
    """
    head = simulate(vehicle, TractorPath(Pose(*map(float, start)), tuple(curve)), step=step,
                    initial_joint_angles=joints)
    if not chain_clear(vehicle, grid, world, head, options):
        return None
    checkpoint()  # the rest of the path is most of a check's work
    if rest:
        tail = simulate(vehicle, TractorPath(Pose(*map(float, rejoin)), tuple(rest)), step=step,
                        initial_joint_angles=head.joint_angles[-1])
        if not chain_clear(vehicle, grid, world, tail, options):
            return None
        head = _joined(head, tail)
    return head if ends_well is None or ends_well(head) else None


def _joined(a: ChainTrajectory, b: ChainTrajectory) -> ChainTrajectory:
    """Trajectory ``b`` after ``a``, its arc length counted on from ``a``'s end."""
    return replace(a, s=np.concatenate([a.s, b.s + a.s[-1]]),
                   **{name: np.concatenate([getattr(a, name), getattr(b, name)])
                      for name in ("poses", "joint_angles", "hitches", "curvature", "direction", "speed_ratio")})


def _joints_at(traj: ChainTrajectory, s: float) -> np.ndarray:
    """The joint angles (rad) at arc length ``s`` of ``traj`` (a segment boundary: both of its nodes agree)."""
    k = int(np.searchsorted(traj.s, s - 1e-9, side="left"))
    return traj.joint_angles[min(k, len(traj.s) - 1)].copy()


def smooth_path(vehicle: Vehicle, grid: OccupancyGrid, path: TractorPath, trajectory: ChainTrajectory,
                options: VerifyOptions, *, radius: float, world: ObstacleWorld,
                ends_well: Callable[[ChainTrajectory], bool] | None = None,
                settings: SmoothingOptions | None = None,
                stop: Callable[[], bool] | None = None,
                sharpness: float | None = None, reverse: bool = False) -> tuple[TractorPath, int, int, int]:
    """Shortcut ``path`` where the chain still passes (see the module docstring); no final verification.

    Parameters
    ----------
    vehicle, grid : Vehicle, OccupancyGrid
    path : TractorPath
        A path that passed verification.
    trajectory : ChainTrajectory
        The chain along ``path`` as its verification simulated it (the
        joint angles at each waypoint are read from it).
    options : VerifyOptions
        What the path was verified with (clearances, step, start joints).
    radius : float
        Turning radius (m) of the shortcuts' curves: the plan's.
    world : ObstacleWorld
        The map's collision world.
    ends_well : callable, optional
        ``ends_well(traj) -> bool`` for the chain's motion from a shortcut
        to the end: whether it still ends where the plan requires (the goal
        unit's pose, the joints aligned); default always.
    settings : SmoothingOptions, optional
        The counts that bound the pass.
    stop : callable, optional
        Polled before each chain check; the pass ends when it returns true
        (the plan's budget).
    sharpness : float, optional
        The steering rate sigma (1/m^2): shortcut with CC-Dubins curves at
        it, between waypoints where they add no curvature jump.
    reverse : bool
        Reversing is allowed: with a ``sharpness``, shortcuts may also span
        cusps, as CC-Reeds-Shepp curves (zero curvature at their cusps);
        without one, cusps stay where they are.

    Returns
    -------
    path : TractorPath
        The smoothed path (``path`` itself when no shortcut was kept).
    shortcuts, checks, curves : int
        Shortcuts kept, chain checks and analytic curves spent.
    """
    settings = settings or SmoothingOptions()
    across_cusps_ok = sharpness is not None and reverse
    step = options.resolved_step(grid, path.length)  # verification's nodes, so the checks decide as it does
    segs = [s for s in path.segments if s.length > 0.0]
    if len(segs) < 2:
        return path, 0, 0, 0
    current = weave(segs)
    traj, traj_from = trajectory, 0.0  # the chain along the current path from arc length traj_from on
    shortcuts = checks = curves = 0
    waypoints: tuple[np.ndarray, np.ndarray] | None = None
    i, sweep_from = 0, 0
    while checks < settings.max_checks and curves < settings.max_curves:
        if i >= len(segs) - 1:
            if shortcuts == sweep_from or (stop is not None and stop()):
                break
            # another sweep from the start: shortcuts may now span the curves the last sweep made
            i, sweep_from = 0, shortcuts
            traj, traj_from = simulate(vehicle, TractorPath(path.start, tuple(segs)), step=step,
                                       initial_joint_angles=options.initial_joint_angles), 0.0
            continue
        direction = segs[i].direction
        end = i
        while end < len(segs) and segs[end].direction == direction:
            end += 1  # the stretch up to the next cusp: segments i .. end - 1
        if waypoints is None:  # after a shortcut, the boundaries are those of the new segments
            waypoints = _waypoints(path.start, segs)
        poses, s = waypoints
        stops = _stops(segs, s, settings.waypoint_spacing, continuous=sharpness is not None)
        after = next(k for k in stops if k > i)  # where the pass goes on if no shortcut from i is kept
        # with reversing allowed and a steering rate, a shortcut may span cusps: a CC-Reeds-Shepp curve
        reach = len(segs) if across_cusps_ok else end
        if reach - i < 2:
            i = end
            continue
        if sharpness is not None and i not in stops:
            i = after  # a CC curve from inside a turn would add a curvature jump
            continue
        joints = _joints_at(traj, s[i] - traj_from)
        best: tuple[int, list[Segment], ChainTrajectory, Weave] | None = None
        failures = 0
        for j in (k for k in stops if i + 2 <= k <= reach):
            if checks >= settings.max_checks or curves >= settings.max_curves:
                break
            curves += 1
            checkpoint()  # a CC curve costs a fraction of a ms, and a sweep may compute hundreds without a check
            if j > end:
                new = _rs_curve(radius, poses[i], poses[j], sharpness)  # type: ignore[arg-type]
            else:
                new = _curve(radius, poses[i], poses[j], direction, sharpness)
            if not new or sum(sg.length for sg in new) >= s[j] - s[i] - _SHORTER:
                continue  # already as short as a curve of this radius gets there
            rest = new + segs[j:]
            candidate = weave(segs[:i] + rest)
            if not candidate.better_than(best[3] if best is not None else current):
                continue
            if stop is not None and stop():
                break
            checks += 1
            moved = _check(vehicle, grid, world, options, step, poses[i], joints, new, poses[j], segs[j:], ends_well)
            if moved is not None:
                best, failures = (j, new, moved, candidate), 0
            else:
                failures += 1
                if failures >= settings.max_failures:
                    break
        if best is None:
            i = after
            continue
        j, new, moved, current = best
        segs = segs[:i] + new + segs[j:]
        traj, traj_from = moved, float(s[i])
        waypoints = None
        shortcuts += 1
        # go on from the shortcut's last segment, which may itself join a longer shortcut
        i += max(1, len(new) - 1)
        if stop is not None and stop():
            break
    if not shortcuts:
        return path, 0, checks, curves
    smoothed = TractorPath(path.start, tuple(segs), start_joint_angles=path.start_joint_angles)
    return smoothed, shortcuts, checks, curves


def smooth_verified(vehicle: Vehicle, grid: OccupancyGrid, path: TractorPath, report: VerificationReport, *,
                    radius: float, world: ObstacleWorld,
                    ends_well: Callable[[VerificationReport], bool] | None = None,
                    settings: SmoothingOptions | None = None,
                    stop: Callable[[], bool] | None = None,
                    sharpness: float | None = None, across_cusps: bool = False, reverse: bool = False
                    ) -> tuple[TractorPath, VerificationReport, SmoothingSummary]:
    """Smooth a verified path and verify the result; the smoothed path only if it passes, else the given one.

    With a steering rate (``sharpness``, sigma 1/m^2) the shortcuts are
    CC-Dubins curves, and what remains is fitted with continuous curvature:
    a path that still has curvature jumps between cusps (or, with
    ``across_cusps``, at cusps) gets a clothoid at sigma in place of each,
    each stretch closed on its old end
    (:func:`planner.model.clothoids.continuous_path`). The candidates are
    verified in this order and the first that passes is returned: the
    smoothed path if it is continuous already; the clothoids' fit of the
    smoothed path, then of the given path; their profile fits at each
    roughness of :data:`planner.model.clothoids.PROFILE_ROUGHNESS`, the
    smoothest first, the smoothed path's before the given one's (each fit
    is made only when the one before failed, and none is verified twice);
    the smoothed path as it is; the given path. So a continuous
    path is preferred to a smoother one with steps, and a path that fails
    is never returned.

    Parameters
    ----------
    vehicle, grid, path
        As for :func:`smooth_path`; ``path`` passed verification as ``report`` says.
    report : VerificationReport
        ``path``'s verification (its options and trajectory are those the
        pass and the final verification use).
    radius, world, settings, stop, sharpness, reverse
        As for :func:`smooth_path`.
    across_cusps : bool
        The fit keeps the curvature continuous through cusps too.
    ends_well : callable, optional
        ``ends_well(report) -> bool``: whether a path verified as ``report``
        ends where the plan requires; the pass asks it of every shortcut's
        motion to the end (as a copy of ``report`` with that trajectory) and
        of the final verification.

    Returns
    -------
    path : TractorPath
    report : VerificationReport
        The returned path's verification (``report`` itself when the given path is returned).
    summary : SmoothingSummary
    """
    settings = settings or SmoothingOptions()
    started = time.perf_counter()
    before = weave(path)
    if not settings.enabled:
        return path, report, SmoothingSummary(before, before, 0, 0, 0, False, 0.0)

    def motion_ends_well(traj: ChainTrajectory) -> bool:
        if ends_well is None:
            return True
        return ends_well(replace(report, trajectory=traj))

    options = report.options
    smoothed, shortcuts, checks, curves = smooth_path(
        vehicle, grid, path, report.trajectory, options, radius=radius, world=world,
        ends_well=motion_ends_well, settings=settings, stop=stop, sharpness=sharpness, reverse=reverse)
    smoothed_ok = sharpness is None or continuity(smoothed, sharpness, across_cusps).ok

    def candidates() -> Iterator[tuple[TractorPath, bool]]:
        """(path, fitted) in the order they are verified; each fit is made only when the one before failed."""
        if shortcuts and smoothed_ok:
            yield smoothed, False
        if sharpness is not None:
            kappa = 1.0 / radius  # the plan's curvature bound, as its shortcuts keep it
            sources = [p for p in ((smoothed, path) if shortcuts else (path,))
                       if not continuity(p, sharpness, across_cusps).ok]
            tried: list[TractorPath] = []
            # the centred clothoids first (the least change where they fit), then one profile per stretch, the
            # smoothest first, of the smoothed path and then of the given one
            fits = [("ramps", PROFILE_ROUGHNESS[0])] + [("profile", w) for w in PROFILE_ROUGHNESS]
            for method, roughness in fits:
                for source in sources:
                    if stop is not None and stop():
                        return
                    checkpoint()  # a fit and its verification take up to a few tenths of a second
                    fit = continuous_path(source, sharpness, kappa, across_cusps=across_cusps, method=method,
                                          roughness=roughness)
                    if fit is not None and fit not in tried:
                        tried.append(fit)
                        yield fit, True
            # a reversing dock driven again within the rate, made only if the fits before it fail
            if sources and not (stop is not None and stop()):
                checkpoint()
                dock = dock_candidate(vehicle, grid, path, report, sharpness, kappa, world=world,
                                      ends_well=ends_well, across_cusps=across_cusps)
                if dock is not None:
                    yield dock, True
            if shortcuts and not smoothed_ok:
                yield smoothed, False

    for candidate, fitted in candidates():
        final = verify(vehicle, grid, candidate, options, world=world)
        if final.passed and (ends_well is None or ends_well(final)):
            return candidate, final, SmoothingSummary(before, weave(candidate), shortcuts, checks, curves, True,
                                                      time.perf_counter() - started, fitted=fitted)
    return path, report, SmoothingSummary(before, before, shortcuts, checks, curves, False,
                                          time.perf_counter() - started)
