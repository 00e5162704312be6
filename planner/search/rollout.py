"""Batched chain rollouts: many motion primitives simulated and checked in one numpy call.

The chain-state search (:mod:`planner.search.expand`) expands each node by a few
short constant-curvature tractor motions. Simulated one by one with
:func:`planner.chain.kinematics.simulate`, almost all of their cost would be
per-call overhead, so here every primitive of a batch of nodes is simulated
at once over arrays shaped ``(primitives, steps, units)``:

* the tractor's poses are closed-form arcs;
* each joint angle uses the same two-term Magnus step as ``simulate``
  (:func:`planner.chain.kinematics.magnus_steps`), composed over the steps by the
  same blockwise prefix products (:func:`planner.chain.kinematics.joint_rotations`). With the node spacing of
  verification this reproduces ``simulate`` to rounding, which matters in
  reverse, where the chain amplifies any difference;
* checks, cheapest first, and a primitive fails at its first failing node:
  a simulation that is not finite (it fails at node 1 and is never looked
  up on the map), the effective joint limits (stop or body contact,
  :func:`planner.chain.interunit.effective_joint_limits`), every unit's
  distance-field clearance bound with tight covering circles, a certain-
  collision test (an obstacle inside a circle inscribed in the body), exact
  distances only for the nodes the bound leaves undecided
  (:meth:`planner.check.collision.ObstacleWorld.distance_within`, numpy over the
  rectangles fcl holds), leaving the map (the distance field and the exact
  distances count the outside as an obstacle),
  and non-adjacent units' overlap (circumcircles, then exact rectangles).

The checks are the search's own; whatever the search returns is verified
again, independently, by :func:`planner.check.verification.verify`.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from planner.chain.interunit import effective_joint_limits, joint_contacts
from planner.chain.kinematics import joint_rotations, magnus_steps
from planner.core.geometry import box_corners, rect_rect_distance
from planner.model.grid import OccupancyGrid
from planner.model.path import arc_points
from planner.model.vehicle import Vehicle

__all__ = ["ChainModel", "RolloutResult", "chain_model", "check_chain", "clothoid_rollout", "rollout", "step_pieces",
           "unit_poses"]

_ROUNDING_SLACK = 1e-9
_JOINT_MARGIN = 1e-3  # rad kept inside each effective joint limit, against rounding differences with verification


@dataclass(frozen=True, eq=False)
class ChainModel:
    """What the rollout needs of a vehicle, as arrays (m, rad).

    Attributes
    ----------
    vehicle : Vehicle
    joint_limits : ndarray (n,)
        Effective limits (rad): the stop or the adjacent bodies' contact angle.
    circle_unit, circle_offset, circle_radius, circle_inscribed : ndarray (C,)
        Covering circles of every unit: their unit, centre ahead of the unit's
        axle (m), covering radius (m), and the radius of the disc around the
        centre that lies inside the body (m).
    unit_slices : ndarray (units,)
        Start index of each unit's circles (for ``np.minimum.reduceat``).
    reach : ndarray (units,)
        Largest distance (m) from a unit's body centre to the far side of its
        covering circles: a body centre whose field value exceeds it by two
        cell diagonals and the margin clears every circle.
    half_length, half_width : ndarray (units,)
        Every unit's body half sizes (m), for the exact distances.
    circle_reach : ndarray (C,)
        Each circle's distance from its unit's body centre plus its radius (m):
        ``reach`` circle by circle.
    centre_offset : ndarray (units,)
        How far each unit's body centre is ahead of its axle (m).
    """

    vehicle: Vehicle
    joint_limits: np.ndarray
    circle_unit: np.ndarray
    circle_offset: np.ndarray
    circle_radius: np.ndarray
    circle_inscribed: np.ndarray
    unit_slices: np.ndarray
    circumradii: np.ndarray
    pairs: tuple[tuple[int, int], ...]
    resolution: float
    reach: np.ndarray
    half_length: np.ndarray
    half_width: np.ndarray
    circle_reach: np.ndarray
    centre_offset: np.ndarray


def chain_model(vehicle: Vehicle, resolution: float) -> ChainModel:
    """Precompute the rollout's arrays; covering circles loose by at most half a cell (m).

    Examples
    --------
    >>> from planner.model.vehicle import load_vehicle
    >>> m = chain_model(load_vehicle("tugger-train"), 0.05)
    >>> int(m.unit_slices.size), bool(m.circle_radius.max() - 0.5 <= 0.025 + 1e-12)
    (5, True)
    """
    limits = effective_joint_limits(vehicle)
    units: list[int] = []
    offsets: list[float] = []
    radii: list[float] = []
    inscribed: list[float] = []
    starts: list[int] = []
    slack = 0.5 * float(resolution)
    for u, body in enumerate(vehicle.bodies):
        hl, hw = body.half_length, body.half_width
        along = math.sqrt((hw + slack) ** 2 - hw * hw)
        k = max(1, math.ceil(hl / along - 1e-12))
        step = hl / k
        local = -hl + step * (2.0 * np.arange(k) + 1.0)
        starts.append(len(units))
        units.extend([u] * k)
        offsets.extend(local + body.center_offset)
        radii.extend([math.hypot(step, hw)] * k)
        inscribed.extend(np.minimum(hw, hl - np.abs(local)))
    n_units = vehicle.n_units
    pairs = tuple((a, b) for a in range(n_units) for b in range(a + 2, n_units))
    return ChainModel(
        vehicle=vehicle,
        joint_limits=limits,
        circle_unit=np.array(units, dtype=np.intp),
        circle_offset=np.array(offsets, float),
        circle_radius=np.array(radii, float),
        circle_inscribed=np.array(inscribed, float),
        unit_slices=np.array(starts, dtype=np.intp),
        circumradii=np.array([math.hypot(b.half_length, b.half_width) for b in vehicle.bodies]),
        pairs=pairs,
        resolution=float(resolution),
        reach=np.array([np.max(np.abs(np.asarray(offsets[lo:hi]) - b.center_offset) + np.asarray(radii[lo:hi]))
                        for b, lo, hi in zip(vehicle.bodies, starts, starts[1:] + [len(units)])]),
        half_length=np.array([b.half_length for b in vehicle.bodies]),
        half_width=np.array([b.half_width for b in vehicle.bodies]),
        circle_reach=np.abs(np.array(offsets, float) - np.array([vehicle.bodies[u].center_offset for u in units]))
        + np.array(radii, float),
        centre_offset=np.array([b.center_offset for b in vehicle.bodies], float),
    )


@dataclass(frozen=True)
class RolloutResult:
    """Outcome of :func:`rollout` for ``P`` primitives.

    Attributes
    ----------
    ok : ndarray (P,) bool
    end : ndarray (P, 3 + n)
        Final chain state ``x, y, phi_0, theta_1..theta_n`` (m, rad; phi_0 unwrapped).
    end_poses : ndarray (P, n + 1, 3)
        Final axle pose of every unit.
    fail_node : ndarray (P,) int
        First failing node (1..K), K + 1 where the primitive passed.
    exact_checks : int
        Boxes whose exact distance was computed.
    """

    ok: np.ndarray
    end: np.ndarray
    end_poses: np.ndarray
    fail_node: np.ndarray
    exact_checks: int


def _joint_chain(vehicle: Vehicle, a, b, h, theta0):
    """Joint angles (P, K+1, n) and unit headings' increments for tractor motion (a, b) (P, K+1)."""
    n = vehicle.n_trailers
    P, N = a.shape
    joints = np.empty((P, N, n))
    lbs, lfs = vehicle.hitch_offsets, vehicle.tongues
    for i in range(n):
        p, q, root = magnus_steps(a, b, h, lbs[i], lfs[i])
        # blocks applied in turn, not one product per node: a long reverse from a straight
        # chain otherwise evaluates 0 / 0 (kinematics.joint_rotations says why)
        zeta = joint_rotations(p, q, root, np.exp(1j * theta0[:, i]))
        theta = np.empty((P, N))
        theta[:, 0] = theta0[:, i]
        theta[:, 1:] = np.angle(zeta)
        joints[:, :, i] = theta
        cos_t, sin_t = np.cos(theta), np.sin(theta)
        # Martínez et al. (2008) eqs. (2) and (3, as the absolute yaw rate), per unit of tractor arc length
        a, b = a * cos_t - lbs[i] * b * sin_t, -(a * sin_t + lbs[i] * b * cos_t) / lfs[i]
    return joints


def unit_poses(vehicle: Vehicle, tractor: np.ndarray, joints: np.ndarray) -> np.ndarray:
    """Axle poses (..., n+1, 3) of every unit from tractor poses (..., 3) and joint angles (..., n)."""
    n = vehicle.n_trailers
    out = np.empty(tractor.shape[:-1] + (n + 1, 3))
    out[..., 0, :] = tractor
    out[..., 1:, 2] = tractor[..., 2:3] + np.cumsum(joints, axis=-1)
    c, s = np.cos(out[..., 2]), np.sin(out[..., 2])
    lbs, lfs = vehicle.hitch_offsets, vehicle.tongues
    for i in range(n):
        out[..., i + 1, 0] = out[..., i, 0] - lbs[i] * c[..., i] - lfs[i] * c[..., i + 1]
        out[..., i + 1, 1] = out[..., i, 1] - lbs[i] * s[..., i] - lfs[i] * s[..., i + 1]
    return out


def check_chain(model: ChainModel, grid: OccupancyGrid, world, poses: np.ndarray, joints: np.ndarray,
                *, obstacle_margin=0.0, joint_margin: float = 0.0,
                unit_clearance: float = 0.0, every: int = 1, required_clearance=None) -> tuple[np.ndarray, int]:
    """First failing node of each of ``P`` chain motions.

    Parameters
    ----------
    model : ChainModel
    grid : OccupancyGrid
    world : ObstacleWorld or None
        Exact distances (:meth:`~planner.check.collision.ObstacleWorld.distance_within`) where the
        distance-field bound cannot decide;
        without it an undecided node fails (conservative).
    poses : ndarray (P, K, n+1, 3)
        Axle poses of every unit at the nodes to check.
    joints : ndarray (P, K, n)
        Joint angles at those nodes (rad).
    obstacle_margin : float or ndarray (units,)
        Clearance every unit (or each unit) must keep (m); > 0 also covers the
        motion between the checked nodes.
    joint_margin : float
        Kept below each effective joint limit (rad).
    unit_clearance : float
        Clearance between adjacent units outside the hitch region (m); 0 uses
        the contact angle folded into the effective limit.
    every : int
        Joint limits are checked at every node, obstacles and non-adjacent
        units at every ``every``-th node and the last (``obstacle_margin`` must
        cover the motion in between).
    required_clearance : float or ndarray (units,), optional
        The obstacle clearance verification requires (m). A motion whose only
        failures are clearances between this and ``obstacle_margin`` (nothing
        certain: no joint limit, no obstacle inside a body, no overlap of
        units, no exact distance below it) is checked again at every node
        against ``required_clearance`` plus rounding slack, so that the
        sub-sampling's margin never rejects a motion that verification, which
        checks the same nodes, would pass.

    Returns
    -------
    first_fail : ndarray (P,) int
        Index of the first failing node, ``K`` where every node passes.
    exact_checks : int
        Number of boxes whose exact distance was computed.
    """
    return _checked(model, grid, world, poses, joints, obstacle_margin, joint_margin, unit_clearance, every,
                    required_clearance, None)


def _checked(model: ChainModel, grid: OccupancyGrid, world, poses: np.ndarray, joints: np.ndarray, obstacle_margin,
             joint_margin: float, unit_clearance: float, every: int, required_clearance,
             worth: Callable[[np.ndarray], np.ndarray] | None) -> tuple[np.ndarray, int]:
    """:func:`check_chain`, with the second check limited to the soft failures ``worth`` selects.

    ``worth`` maps indices of motions (M,) to a mask (M,); None selects all.
    """
    n_units = model.vehicle.n_units
    margin = np.broadcast_to(np.asarray(obstacle_margin, float), (n_units,))
    required = None if required_clearance is None else np.broadcast_to(
        np.asarray(required_clearance, float) + _ROUNDING_SLACK, (n_units,))
    if required is not None and not np.any(margin > required):
        required = None
    fail, exact_checks, soft = _first_failures(model, grid, world, poses, joints, margin, joint_margin,
                                               unit_clearance, every, required)
    redo = np.flatnonzero(soft)
    if redo.size and worth is not None:
        redo = redo[np.asarray(worth(redo), bool)]
    if redo.size:
        assert required is not None  # soft failures exist only against a required clearance
        again, more, _ = _first_failures(model, grid, world, poses[redo], joints[redo], required, joint_margin,
                                         unit_clearance, 1, None)
        fail[redo] = again
        exact_checks += more
    return fail, exact_checks


def _first_failures(model: ChainModel, grid: OccupancyGrid, world, poses: np.ndarray, joints: np.ndarray,
                    margin: np.ndarray, joint_margin: float, unit_clearance: float, every: int,
                    hard_below: np.ndarray | None) -> tuple[np.ndarray, int, np.ndarray]:
    """:func:`check_chain`'s one pass at per-unit ``margin`` (m).

    Returns the first failing nodes, the exact-check count, and which failed
    motions failed only softly: on clearances, none certain, no exact
    distance below ``hard_below`` (m, per unit; None: no motion is soft).
    """
    vehicle = model.vehicle
    P, K = poses.shape[:2]
    fail = np.full(P, K, dtype=np.intp)
    soft = np.zeros(P, bool)

    def first(bad: np.ndarray) -> np.ndarray:  # (P, k) -> first True index or k
        return np.where(bad.any(axis=1), np.argmax(bad, axis=1), bad.shape[1])

    if vehicle.n_trailers:
        bad = (np.abs(joints) > model.joint_limits - joint_margin).any(axis=-1)
        if unit_clearance > 0:
            for contact in joint_contacts(vehicle):
                bad |= contact.clearance(joints[..., contact.joint - 1]) < unit_clearance
        fail = np.minimum(fail, first(bad))
    sub = _checked_nodes(K, max(1, int(every)))
    fail_full = fail
    fail = np.searchsorted(sub, fail_full)  # in terms of the sub-sampled nodes
    Ks = len(sub)
    # a joint failure anywhere fails the motion whatever the obstacle margin: then it is not soft
    alive = np.flatnonzero(fail_full == K) if hard_below is not None else np.flatnonzero(fail > 0)
    if not alive.size:
        return fail_full, 0, soft
    pa = poses[np.ix_(alive, sub)]
    centres = _body_centres(model, pa)  # (A, Ks, units, 2)
    bound, certain = _circle_bounds(model, grid, pa, centres, margin)
    bad_obstacle = np.asarray(certain.any(axis=-1))
    undecided = (bound <= 0.0) & ~certain
    if len(model.pairs):
        for a, b in model.pairs:
            gap = np.linalg.norm(centres[..., a, :] - centres[..., b, :], axis=-1)
            doubt = gap - model.circumradii[a] - model.circumradii[b] <= unit_clearance
            if doubt.any():
                ka = np.nonzero(doubt)
                ba, bb = vehicle.bodies[a], vehicle.bodies[b]
                ca = box_corners(centres[ka][:, a], pa[ka][:, a, 2], ba.half_length, ba.half_width)
                cb = box_corners(centres[ka][:, b], pa[ka][:, b, 2], bb.half_length, bb.half_width)
                d = rect_rect_distance(ca, cb)
                hit = d < unit_clearance if unit_clearance > 0 else d <= 0.0
                bad_obstacle[ka[0][hit], ka[1][hit]] = True
    fail_alive = np.minimum(fail[alive], first(bad_obstacle))
    hard = np.asarray(bad_obstacle.any(axis=1))
    exact_checks = 0
    # exact distances only where the bound is undecided, before the first certain failure
    und = undecided & (np.arange(Ks)[None, :, None] < fail_alive[:, None, None])
    if und.any():
        if world is None:
            fail_alive = np.minimum(fail_alive, first(np.asarray(und.any(axis=-1))))
        else:
            # every unit's undecided boxes in one call (its fixed cost once), each with its own size and reach
            i, k, u = np.nonzero(und)
            reach = np.maximum(margin, 0.0 if hard_below is None else hard_below) + 0.01
            d = world.distance_within(centres[i, k, u], pa[i, k, u, 2], model.half_length[u], model.half_width[u],
                                      reach[u])
            exact_checks += len(i)
            bad = d <= margin[u]
            exact_bad = np.zeros(und.shape[:2], bool)
            exact_bad[i[bad], k[bad]] = True
            if hard_below is not None:
                hard[i[d < hard_below[u] - 2.0 * _ROUNDING_SLACK]] = True
            fail_alive = np.minimum(fail_alive, first(exact_bad))
    # back to full node indices: a failure at sub-node j is at node sub[j]
    fail_sub = np.where(fail_alive < Ks, sub[np.minimum(fail_alive, Ks - 1)], K)
    fail_full = fail_full.copy()
    fail_full[alive] = np.minimum(fail_full[alive], fail_sub)
    if hard_below is not None:
        soft[alive] = (fail_sub < K) & ~hard
    return fail_full, exact_checks, soft


def _circle_bounds(model: ChainModel, grid: OccupancyGrid, pa: np.ndarray, centres: np.ndarray,
                   margin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance-field bounds of every unit at every node: the clearance left (m, > 0 clears), and certain contact.

    ``pa`` (A, K, units, 3) axle poses, ``centres`` (A, K, units, 2) body
    centres, ``margin`` (units,) m. Returns ``bound`` (A, K, units), the
    smallest field value less covering radius, cell diagonal and margin over
    the unit's circles (1 where the body centre alone clears them), and
    ``certain`` (A, K, units), an obstacle inside the body for sure.
    """
    res = grid.resolution
    diag = res * math.sqrt(2.0)
    n_units = model.vehicle.n_units
    # one lookup per unit first: a cell value is within |p - c| + diag of the one at the body
    # centre c (the field is 1-Lipschitz between cell centres), so a centre this clear clears
    # every covering circle, and the circles are looked up only for the units it leaves open
    centre_field = grid.distance_at(centres)  # (A, Ks, units)
    open_unit = centre_field <= model.reach + (2.0 * diag + margin + 2.0 * _ROUNDING_SLACK)
    bound = np.ones(centre_field.shape)
    certain = np.zeros(centre_field.shape, bool)
    if open_unit.any():
        cu = model.circle_unit
        bounds = np.append(model.unit_slices, len(cu))
        for u in range(n_units):
            ia, ik = np.nonzero(open_unit[..., u])
            if not ia.size:
                continue
            lo, hi = int(bounds[u]), int(bounds[u + 1])
            # circle by circle, the same rule: the centre's value clears a circle within its own reach of it, and
            # only the others are looked up (the ends of a long body, mostly); an open unit has one at least
            need = centre_field[ia, ik, u][:, None] <= model.circle_reach[lo:hi] + (2.0 * diag + margin[u]
                                                                                  + 2.0 * _ROUNDING_SLACK)
            row, circle = np.nonzero(need)
            counts = need.sum(axis=1)
            starts = np.cumsum(counts) - counts  # each open unit's first looked-up circle (it has one at least)
            sel = pa[ia, ik, u]  # (M, 3)
            off = model.circle_offset[lo:hi][circle]
            points = np.empty((len(row), 2))
            points[:, 0] = sel[row, 0] + off * np.cos(sel[row, 2])
            points[:, 1] = sel[row, 1] + off * np.sin(sel[row, 2])
            field = grid.distance_at(points)  # (L,), rows in order
            margin_c = field - (model.circle_radius[lo:hi][circle] + diag + margin[u] + _ROUNDING_SLACK)
            bound[ia, ik, u] = np.minimum.reduceat(margin_c, starts)
            # an obstacle certainly within the disc inscribed in the body around a circle centre:
            # d_area(point) <= field - res/2 + diag/2 (see OccupancyGrid.distance_field)
            certain[ia, ik, u] = np.logical_or.reduceat(field - 0.5 * res + 0.5 * diag
                                                        < model.circle_inscribed[lo:hi][circle], starts)
    return bound, certain


def _body_centres(model: ChainModel, poses: np.ndarray) -> np.ndarray:
    """Every unit's body centre (..., units, 2) at its axle poses (..., units, 3) (m)."""
    yaw = poses[..., 2]
    out = np.empty(poses.shape[:-1] + (2,))
    np.multiply(model.centre_offset, np.cos(yaw), out=out[..., 0])
    np.multiply(model.centre_offset, np.sin(yaw), out=out[..., 1])
    out += poses[..., :2]
    return out


@functools.lru_cache(maxsize=64)
def _checked_nodes(K: int, every: int) -> np.ndarray:
    """The nodes (0..K-1) whose obstacles :func:`check_chain` checks: every ``every``-th and the last (read-only)."""
    sub = np.unique(np.concatenate([np.arange(0, K, every), [K - 1]]))
    sub.setflags(write=False)
    return sub


def rollout(model: ChainModel, grid: OccupancyGrid, states: np.ndarray, curvature: np.ndarray,
            direction: np.ndarray, length: float, step: float, *, world=None,
            obstacle_margin=0.0, joint_margin: float = 0.0, unit_clearance: float = 0.0,
            check_every: int = 1, required_clearance=None,
            recheck: Callable[[np.ndarray], np.ndarray] | None = None) -> RolloutResult:
    """Simulate and check ``P`` constant-curvature primitives from ``P`` chain states.

    Parameters
    ----------
    model : ChainModel
    grid : OccupancyGrid
    states : ndarray (P, 3 + n)
        ``x, y, phi_0, theta_1..theta_n`` at the start of each primitive (m, rad).
    curvature, direction : ndarray (P,)
        Tractor steering curvature (1/m, positive left) and direction (+1 / -1).
    length : float
        Arc length of every primitive (m); it is cut into ``ceil(length / step)``
        equal steps, the node spacing :func:`planner.chain.kinematics.simulate` uses
        for a segment of that length.
    step : float
        Largest node spacing (m).
    world : ObstacleWorld, optional
        For exact distances where the bound is undecided.
    obstacle_margin, joint_margin, unit_clearance, required_clearance
        See :func:`check_chain`.
    check_every : int
        Check obstacles at every k-th node (and the last); joints at every node.
    recheck : callable, optional
        With ``required_clearance``: maps the final chain states (M, 3 + n) of
        primitives that failed only on the margin to a mask (M,) of those
        worth the second check (default all); the others stay failed.

    Returns
    -------
    RolloutResult
        Per primitive: passed or not, the first failing node, the final chain state and unit poses.

    Examples
    --------
    >>> from planner.model.vehicle import load_vehicle
    >>> v = load_vehicle("auriga-alpha-like")
    >>> grid = OccupancyGrid(np.zeros((200, 200), dtype=np.int8), 0.1)
    >>> r = rollout(chain_model(v, 0.1), grid, np.array([[10.0, 10.0, 0.0, 0.0, 0.0]]),
    ...             np.array([0.0]), np.array([1.0]), 1.0, 0.05)
    >>> bool(r.ok[0]), np.round(r.end[0, :3], 9).tolist()
    (True, [11.0, 10.0, 0.0])
    """
    vehicle = model.vehicle
    states = np.asarray(states, float)
    P = states.shape[0]
    K = max(1, math.ceil(length / step - 1e-9))
    h = length / K
    u = h * np.arange(K + 1)
    kappa = np.asarray(curvature, float)[:, None]
    d = np.asarray(direction, float)[:, None]
    tractor = arc_points(states[:, None, :3], kappa, d, u[None, :])  # (P, K+1, 3)
    a = np.broadcast_to(d, (P, K + 1))
    b = np.broadcast_to(d * kappa, (P, K + 1))
    joints = _joint_chain(vehicle, a, b, h, states[:, 3:])
    return _judged(model, grid, world, vehicle, tractor, joints, obstacle_margin=obstacle_margin,
                   joint_margin=joint_margin, unit_clearance=unit_clearance, check_every=check_every,
                   required_clearance=required_clearance, recheck=recheck)


def clothoid_rollout(model: ChainModel, grid: OccupancyGrid, states: np.ndarray, curvature: np.ndarray,
                     curvature_end: np.ndarray, direction: np.ndarray, clothoid_length: np.ndarray, length: float,
                     step: float, **checks) -> RolloutResult:
    """:func:`rollout` for primitives whose curvature moves: a clothoid, then an arc at its end curvature.

    Each primitive's curvature goes linearly from ``curvature`` to
    ``curvature_end`` (1/m) over its first ``clothoid_length`` metres (0: an
    arc all along) and holds ``curvature_end`` for the rest of ``length``
    (m). The tractor's poses are the clothoid's closed form
    (:func:`planner.model.fresnel.clothoid_poses`) and the arc's; the nodes
    carry the curvature at their own arc length, as
    :meth:`planner.model.path.TractorPath.nodes` places them on the two
    segments when ``clothoid_length`` and ``length`` are whole multiples of
    ``step``, so the joints come out of the same Magnus steps as in
    :func:`planner.chain.kinematics.simulate`.

    Parameters
    ----------
    states : ndarray (P, 3 + n)
    curvature, curvature_end, direction, clothoid_length : ndarray (P,)
    length, step : float
    **checks
        Those of :func:`rollout` (``world``, ``obstacle_margin``, ...).

    Examples
    --------
    >>> from planner.model.vehicle import load_vehicle
    >>> v = load_vehicle("auriga-alpha-like")
    >>> grid = OccupancyGrid(np.zeros((200, 200), dtype=np.int8), 0.1)
    >>> r = clothoid_rollout(chain_model(v, 0.1), grid, np.array([[10.0, 10.0, 0.0, 0.0, 0.0]]), np.array([0.0]),
    ...                      np.array([0.4]), np.array([1.0]), np.array([1.0]), 2.0, 0.05)
    >>> bool(r.ok[0]), round(float(r.end[0, 2]), 9)
    (True, 0.6)
    """
    from planner.model.fresnel import clothoid_poses

    vehicle = model.vehicle
    states = np.asarray(states, float)
    P = states.shape[0]
    K = max(1, math.ceil(length / step - 1e-9))
    h = length / K
    u = h * np.arange(K + 1)[None, :]
    k0 = np.asarray(curvature, float)[:, None]
    k1 = np.asarray(curvature_end, float)[:, None]
    d = np.asarray(direction, float)[:, None]
    lc = np.asarray(clothoid_length, float)[:, None]
    on_clothoid = u <= lc + _ROUNDING_SLACK
    along = np.minimum(u, lc)
    start = states[:, None, :3]
    tractor = clothoid_poses(start, k0, k1, d, lc, along)  # (P, K+1, 3); past the clothoid its end pose
    turn_in = clothoid_poses(states[:, :3], k0[:, 0], k1[:, 0], d[:, 0], lc[:, 0], lc[:, 0])
    beyond = arc_points(turn_in[:, None, :], k1, d, np.maximum(u - lc, 0.0))
    tractor = np.where(on_clothoid[..., None], tractor, beyond)
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = np.where(lc > 0, k0 + (k1 - k0) * along / np.where(lc > 0, lc, 1.0), k1)
    a = np.broadcast_to(d, (P, K + 1))
    b = d * kappa
    joints = _joint_chain(vehicle, a, b, h, states[:, 3:])
    return _judged(model, grid, checks.pop("world", None), vehicle, tractor, joints,
                   obstacle_margin=checks.pop("obstacle_margin", 0.0), joint_margin=checks.pop("joint_margin", 0.0),
                   unit_clearance=checks.pop("unit_clearance", 0.0), check_every=checks.pop("check_every", 1),
                   required_clearance=checks.pop("required_clearance", None), recheck=checks.pop("recheck", None))


def _judged(model, grid, world, vehicle, tractor, joints, *, obstacle_margin, joint_margin, unit_clearance,
            check_every, required_clearance, recheck) -> RolloutResult:
    """Every unit's poses from the tractor's and the joints' rollouts, checked; the result of a batch.

    ``tractor`` is (P, K+1, 3), ``joints`` (P, K+1, n); a primitive passes when no node 1..K fails.
    """
    K = tractor.shape[1] - 1
    poses = unit_poses(vehicle, tractor, joints)
    end = np.concatenate([tractor[:, -1], joints[:, -1]], axis=1)
    # A primitive whose simulation is not finite is rejected at its first node and never
    # reaches the grid or the exact distances: a NaN position is in no cell. (The kinematics
    # keep long reverses finite, joint_rotations; this holds whatever produced the NaN.)
    finite = np.isfinite(poses[:, 1:]).all(axis=(1, 2, 3)) & np.isfinite(joints[:, 1:]).all(axis=(1, 2))
    first_fail = np.zeros(len(poses), dtype=np.intp)
    exact = 0
    if finite.any():
        kept = np.flatnonzero(finite)
        worth = None if recheck is None else (lambda idx: recheck(end[kept[idx]]))
        whole = kept.size == len(poses)
        first_fail[kept], exact = _checked(
            model, grid, world, poses[:, 1:] if whole else poses[kept, 1:],
            joints[:, 1:] if whole else joints[kept, 1:], obstacle_margin, joint_margin,
            unit_clearance, check_every, required_clearance, worth)
    ok = first_fail == K
    fail_node = np.where(ok, K + 1, first_fail + 1)
    return RolloutResult(ok=ok, end=end, end_poses=poses[:, -1], fail_node=fail_node, exact_checks=exact)


def step_pieces(curvature: np.ndarray, step: float, direction: int = -1) -> list[tuple]:
    """The pieces ``(curvature, direction, length)`` of motions driven in steps of ``step`` m, one per row (G, K).

    Each row's steps at one curvature, consecutive steps of equal curvature
    joined (their lengths summed in order, as
    :func:`planner.model.path.merge_pieces` sums them, so the pieces are
    the same to the bit): the tractor pieces of a steered reverse
    primitive, whose law moves the curvature at almost every step, built in
    one pass over the rows instead of piece by piece.
    """
    rows = np.asarray(curvature, float)
    if not rows.size:
        return [() for _ in range(len(rows))]
    same = rows[:, 1:] == rows[:, :-1]
    sums = [float(step)]
    for _ in range(rows.shape[1] - 1):  # the lengths of runs of 1..K steps, summed as merge_pieces does
        sums.append(sums[-1] + step)
    out: list[tuple] = []
    for row, joined in zip(rows.tolist(), same.any(axis=1).tolist()):
        if not joined:
            out.append(tuple(zip(row, itertools.repeat(direction), itertools.repeat(sums[0]))))
            continue
        pieces: list[tuple] = []
        run = 0
        for j, k in enumerate(row):
            if j + 1 < len(row) and row[j + 1] == k:
                run += 1
                continue
            pieces.append((k, direction, sums[run]))
            run = 0
        out.append(tuple(pieces))
    return out


def _check_spacing(q) -> tuple[int, np.ndarray]:
    """Obstacles are checked every ~cell: that node stride, and the per-unit margin (m) covering the motion between.

    ``q`` is the search's query (:class:`planner.search.options._Query`).
    """
    every = max(1, math.floor(q.grid.resolution / q.step + 1e-9))
    return every, q.obstacle_clearance + 0.75 * every * q.step + 0.01


def _drives_clear(q, traj) -> tuple[bool, int]:
    """Whether the whole chain passes the search's checks along a simulated trajectory, and the exact-check count.

    The checks of a rollout (:func:`check_chain` at the search's sub-sampling
    margin, the exact second check at each unit's required clearance), for the
    curves the search adds whole: analytic and dock shots, set-ups, shunts.
    ``q`` is the search's query (:class:`planner.search.options._Query`).
    """
    every, margin = _check_spacing(q)
    fail, exact = check_chain(q.model, q.grid, q.world, traj.poses[None, 1:], traj.joint_angles[None, 1:],
                              obstacle_margin=margin, joint_margin=_JOINT_MARGIN, unit_clearance=q.unit_clearance,
                              every=every, required_clearance=q.obstacle_clearance)
    return bool(fail[0] == len(traj.s) - 1), exact
