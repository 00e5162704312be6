"""The kinematics of the passive chain along a tractor path, in arc length.

The tractor path (:mod:`planner.model.path`) is a sequence of segments driven
forward or backward: arcs and lines (what Dubins and Reeds-Shepp curves are
made of) or clothoids, whose curvature moves linearly along them (what
continuous-curvature paths are made of); or a user's sampled poses, read as
constant curvature between samples. :func:`simulate` returns the pose of every unit and every joint
angle along the tractor's arc length ``s``.

Model
-----
Eqs. (2) and (3) of Martínez et al. (IEEE TCST 16(4), 2008), eq. (3) read as
the absolute yaw rate of unit i (the README's "Conventions"), written per unit
of the tractor's arc length. The hitch point h_i moves with unit i-1's body;
trailer i's heading obeys ``dphi_i/ds = (n_i . dh_i/ds) / L_if`` with
``n_i = (-sin phi_i, cos phi_i)``. With ``z = exp(i phi_i)`` and the hitch
velocity ``c = dh_x/ds + i dh_y/ds`` this is the Riccati equation

    dz/ds = (c - conj(c) z**2) / (2 L_if),

which is linear in homogeneous coordinates ``z = u / w``:
``d[u, w]/ds = A(s) [u, w]`` with ``A = [[0, c], [conj c, 0]] / (2 L_if)``.
Each step's propagator is the exponential of the two-term Magnus expansion for
A varying linearly over the step (its first term is the step times A at the
step's midpoint; along a clothoid the nodes carry the curvature at their own
arc length, so the tractor's part of A is exactly linear and the step second
order, as along an arc); the products of the propagators are formed by
parallel prefix scans within blocks of bounded growth, and the blocks are
applied to the state in turn (:func:`joint_rotations` says why: one product
over a long reverse loses the straight chain to rounding), so a whole path costs
a few dozen numpy operations per block of steps instead of a Python loop over steps.

Accuracy: exact (to rounding) while the hitch moves in a straight line; in
general the global heading error is O(h^2) in the node spacing h. Measured
(``tests/test_kinematics.py``): below 2e-6 rad at h = 1 cm on the reference
chains; halving h divides the error by ~4.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from planner.core.validate import instance
from planner.errors import PathError
from planner.model.path import PathNodes, SampledPath, TractorPath
from planner.model.vehicle import Vehicle

__all__ = [
    "ChainTrajectory",
    "simulate",
    "steady_curvatures",
    "steady_joint_angles",
]


@dataclass(frozen=True)
class ChainTrajectory:
    """Every unit's motion along the tractor's arc length.

    Attributes
    ----------
    s : ndarray (N,)
        Tractor arc length (m) at each node.
    poses : ndarray (N, n+1, 3)
        Axle reference pose ``x, y, yaw`` of every unit (m, rad); yaw is
        continuous (unwrapped) along the path.
    joint_angles : ndarray (N, n)
        theta_i = phi_i - phi_(i-1) (rad), counter-clockwise positive.
    hitches : ndarray (N, n, 2)
        Position of hitch i (m).
    curvature, direction : ndarray (N,)
        The tractor's steering curvature (1/m) and direction at each node.
    speed_ratio : ndarray (N, n+1)
        ``v_i / |v_0|`` (signed), eq. (2) of the paper.
    """

    s: np.ndarray
    poses: np.ndarray
    joint_angles: np.ndarray
    hitches: np.ndarray
    curvature: np.ndarray
    direction: np.ndarray
    speed_ratio: np.ndarray

    @property
    def n_trailers(self) -> int:
        return self.joint_angles.shape[1]


def _compose(p_late, q_late, p_early, q_early):
    """Product of matrices ``[[p, q], [conj q, conj p]]`` (the later one on the left)."""
    return (
        p_late * p_early + q_late * np.conj(q_early),
        p_late * q_early + q_late * np.conj(p_early),
    )


def _hillis_steele(p, q, normalise: bool):
    """Inclusive prefix products along the last axis, in place (log2 rounds)."""
    d, n = 1, p.shape[-1]
    while d < n:
        new_p, new_q = _compose(p[..., d:], q[..., d:], p[..., :-d], q[..., :-d])
        if normalise:
            scale = np.abs(new_p)
            new_p /= scale
            new_q /= scale
        p[..., d:] = new_p
        q[..., d:] = new_q
        d *= 2
    return p, q


_BLOCK_GROWTH = 2.0  # largest growth exponent of one block's propagator in joint_rotations
_BLOCK_NODES = 128  # and most steps per block: a scan of log2(128) rounds, a primitive of 3 m at 2.5 cm in one


def joint_rotations(p: np.ndarray, q: np.ndarray, root: np.ndarray, z0) -> np.ndarray:
    """``exp(i theta)`` after every step, from step propagators and the start ``z0``.

    ``p, q`` are the steps' matrices ``[[p, q], [conj q, conj p]]`` along the
    last axis (any leading axes; :func:`magnus_steps`; overwritten), ``root`` their growth
    exponents and ``z0`` the start (broadcastable to the leading axes).
    Returns the image of ``z0`` under the prefix products, shape of ``p``, of
    unit modulus.

    Why blocks, applied one after the other: in reverse the straight (or
    steady) chain is a repelling fixed point and the product of the steps up
    to arc length ``s`` grows like ``exp(R)``, ``R`` the summed growth
    exponents (``s / (2 L_if)`` for a straight reverse). Its image of ``z0``
    is ``(p z0 + q) / (conj(q) z0 + conj(p))``, whose numerator and
    denominator near that fixed point are ``exp(-R)`` formed as a
    difference of two terms of size ``exp(R)``: the relative error grows as
    ``eps exp(2 R)`` and once ``exp(-2 R)`` is below the rounding of 1
    (``R`` above ~18, a 15 m straight reverse for a 0.42 m tongue) the
    normalised product is the rank-one ``[[1, -1], [-1, 1]]`` and the straight
    start becomes ``0 / 0``: NaN joint angles, which an unnormalised product
    reaches by overflow as well. The formula is not singular (the product's
    determinant is 1 and the denominator at least ``exp(-R) / 2``), the
    evaluation is. So products are formed only within blocks whose growth is
    at most ``_BLOCK_GROWTH`` (relative error ``eps exp(4)``), and the blocks'
    maps are applied to the chain's state in turn. A start on the fixed point
    then stays on it exactly, as the model says, and any other start leaves it
    as fast as the model says (``exp(s / L_if)``), until the joint limit stops it.
    """
    K = p.shape[-1]
    lead = p.shape[:-1]
    z = np.broadcast_to(np.asarray(z0, dtype=complex), lead).copy()
    if K == 0:
        return np.empty(p.shape, dtype=complex)
    # a non-finite start (the caller rejects its result) must not size the blocks
    growth = float(np.max(root, initial=0.0, where=np.isfinite(root)))
    block = int(min(K, _BLOCK_NODES, max(1, math.floor(_BLOCK_GROWTH / max(growth, 1e-300)))))
    n_blocks = -(-K // block)
    pad = n_blocks * block - K
    if pad:
        p = np.concatenate([p, np.ones(lead + (pad,), complex)], axis=-1)
        q = np.concatenate([q, np.zeros(lead + (pad,), complex)], axis=-1)
    # views where p, q are contiguous: the scan works in place (callers pass fresh arrays)
    P = np.ascontiguousarray(p, dtype=complex).reshape(lead + (n_blocks, block))
    Q = np.ascontiguousarray(q, dtype=complex).reshape(lead + (n_blocks, block))
    _hillis_steele(P, Q, normalise=False)  # within each block: |P| <= exp(_BLOCK_GROWTH)
    starts = np.empty(lead + (n_blocks,), dtype=complex)
    for j in range(n_blocks):
        starts[..., j] = z
        if j + 1 == n_blocks:
            break
        tp, tq = P[..., j, -1], Q[..., j, -1]
        z = (tp * z + tq) / (np.conj(tq) * z + np.conj(tp))
        z /= np.abs(z)
    zs = starts[..., None]
    zeta = (P * zs + Q) / (np.conj(Q) * zs + np.conj(P))
    zeta = zeta.reshape(lead + (n_blocks * block,))[..., :K]
    return zeta / np.abs(zeta)


SERIES_MU2 = 1e-2  # |mu2| up to which magnus_steps uses the power series


def magnus_steps(a, b, h, lb: float, lf: float):
    """Step propagators of the joint-angle Riccati equation (see :func:`_propagate_joint`).

    ``a = v_(i-1)/|v_0|`` and ``b = dphi_(i-1)/ds`` at the nodes along the last
    axis (any leading axes); ``h`` the step lengths (broadcastable to one node
    fewer). Returns ``(p, q, root)``: the step ``k`` maps
    ``zeta -> (p zeta + q) / (conj(q) zeta + conj(p))``, the exponential of the
    two-term Magnus expansion for A linear over the step; ``root`` is the
    step's growth exponent. One function for :func:`simulate` and the search's
    batched rollout, so both integrate the chain with the same arithmetic.
    """
    alpha = (a - 1j * lb * b) / (2.0 * lf)
    beta = -0.5 * b
    a0, a1 = alpha[..., :-1], alpha[..., 1:]
    b0, b1 = beta[..., :-1], beta[..., 1:]
    k = h * h / 6.0  # (h^2 / 12) * 2 from the commutator [A1, A0]
    beta_step = 0.5 * h * (b0 + b1) + k * np.imag(a1 * np.conj(a0))
    alpha_step = 0.5 * h * (a0 + a1) + 1j * k * (b1 * a0 - b0 * a1)
    mu2 = alpha_step.real ** 2 + alpha_step.imag ** 2 - beta_step * beta_step
    root = np.sqrt(np.abs(mu2))
    if root.size and float(np.max(np.abs(mu2))) <= SERIES_MU2:
        # cosh r / cos r and sinh r / r, sin r / r are one power series in mu2 = +-r^2 each;
        # node-spaced steps keep |mu2| tiny, where five terms are exact to rounding (the
        # next term is below mu2^5 / 3.6e6 < 3e-17) and cost a fraction of four
        # transcendental functions
        cos_like = 1.0 + mu2 * (1 / 2 + mu2 * (1 / 24 + mu2 * (1 / 720 + mu2 * (1 / 40320))))
        sin_over = 1.0 + mu2 * (1 / 6 + mu2 * (1 / 120 + mu2 * (1 / 5040 + mu2 * (1 / 362880))))
    else:
        hyperbolic = mu2 >= 0
        small = root < 1e-6
        safe = np.where(small, 1.0, root)
        cos_like = np.where(hyperbolic, np.cosh(root), np.cos(root))
        sin_over = np.where(
            small, 1.0 + mu2 / 6.0, np.where(hyperbolic, np.sinh(root), np.sin(root)) / safe
        )
    p = cos_like + 1j * (beta_step * sin_over)
    q = alpha_step * sin_over
    return p, q, root


def _propagate_joint(a, b, ds, lb, lf, theta0):
    """Joint angle theta_i at every node given unit i-1's motion.

    ``a = v_(i-1)/|v_0|`` and ``b = dphi_(i-1)/ds`` at every node. In unit
    i-1's frame the hitch moves with ``c = a - i L_b b``; the relative heading
    ``zeta = exp(i theta_i)`` obeys the Riccati equation

        dzeta/ds = (c - conj(c) zeta**2) / (2 L_f) - i b zeta,

    eq. (3) of the paper (read as the absolute rate) minus the towing unit's
    own rotation. It is solved as the linear system
    ``A = [[-i b/2, c/(2 L_f)], [conj c/(2 L_f), i b/2]]`` with a two-term Magnus step for A linear over each step.

    Returns ``exp(i theta_i)`` at every node (complex, shape (N,)).
    """
    p, q, root = magnus_steps(a, b, ds, lb, lf)
    zeta = np.empty(len(a), dtype=complex)
    z0 = complex(math.cos(theta0), math.sin(theta0))
    zeta[0] = z0
    if len(a) > 1:
        zeta[1:] = joint_rotations(p, q, root, z0)
    return zeta


def joint_rates(vehicle: Vehicle, joints, k0, direction: float):
    """Joint rates and the last unit's speed and yaw rate per metre of tractor travel.

    ``joints`` (..., n) (rad), ``k0`` (...) the tractor's curvature (1/m, the
    path's convention), ``direction`` +1 forward, -1 reverse. Martinez et al.
    (2008) eqs. (2) and (3, as the absolute yaw rate) with ``v_0 = direction``.
    Returns ``(dtheta/ds (..., n), a_n, b_n)``: ``a_n = v_n / |v_0|`` and
    ``b_n = dphi_n / ds``. The one body of the forward aligning law's and the
    reverse law's linearisations.
    """
    joints = np.asarray(joints, float)
    a = direction * np.ones(joints.shape[:-1])
    b = direction * np.asarray(k0, float) * np.ones(joints.shape[:-1])
    rates = np.empty(joints.shape)
    for i, (lb, lf) in enumerate(zip(vehicle.hitch_offsets, vehicle.tongues)):
        th = joints[..., i]
        cos_t, sin_t = np.cos(th), np.sin(th)
        b_next = -(a * sin_t + lb * b * cos_t) / lf
        rates[..., i] = b_next - b
        a, b = a * cos_t - lb * b * sin_t, b_next
    return rates, a, b


def simulate(
    vehicle: Vehicle,
    path: TractorPath | SampledPath | PathNodes,
    *,
    step: float = 0.01,
    initial_joint_angles: Iterable[float] | None = None,
) -> ChainTrajectory:
    """Simulate the whole chain along a tractor path.

    Parameters
    ----------
    vehicle : Vehicle
        The chain: the tractor and its trailers' tongues, hitch offsets and limits.
    path : TractorPath, SampledPath or PathNodes
        The tractor's path; sampled at ``step`` unless already nodes.
    step : float
        Largest node spacing along the tractor path (m). Heading error is
        O(step^2); see the module docstring for measured figures.
    initial_joint_angles : sequence of float, optional
        theta_1..theta_n at the start (rad); default all zero (straight chain).

    Returns
    -------
    ChainTrajectory
        Every unit's pose and every joint angle at each node, in the tractor's
        arc length (forward and reverse); the joint limits are not checked here
        (:func:`planner.check.verification.verify` does).

    Examples
    --------
    >>> from planner.model.path import Pose, Segment, TractorPath
    >>> from planner.model.vehicle import load_vehicle
    >>> v = load_vehicle("auriga-alpha-like")
    >>> path = TractorPath(Pose(0, 0, 0), (Segment(0.0, 1, 5.0),))
    >>> traj = simulate(v, path)
    >>> bool(np.allclose(traj.poses[-1, 2, :2], [5 - 0.7 - 0.991 - 0.47 - 0.916, 0.0]))
    True
    """

    instance(vehicle, Vehicle, "vehicle", PathError, what="a Vehicle (planner.model.vehicle.load_vehicle makes one)")
    instance(path, (TractorPath, SampledPath, PathNodes), "path", PathError,
             what="a TractorPath, SampledPath or PathNodes")
    nodes = path if isinstance(path, PathNodes) else path.nodes(step)
    n = vehicle.n_trailers
    N = len(nodes)
    if initial_joint_angles is None:
        theta0 = np.zeros(n)
    else:
        theta0 = np.asarray(list(initial_joint_angles), dtype=float)
        if theta0.shape != (n,) or not np.all(np.isfinite(theta0)):
            raise PathError("initial_joint_angles", theta0.tolist(), f"needs {n} finite angles (rad)")

    # Every node carries the motion of its own segment; segment boundaries are two
    # nodes at the same s, so a step never straddles a change of curvature or direction.
    ds = np.diff(nodes.s)
    joints = np.empty((N, n))
    speed = np.empty((N, n + 1))
    a = nodes.direction.astype(float)  # v_0 / |v_0|
    b = a * nodes.curvature  # dphi_0 / ds
    speed[:, 0] = a
    lbs, lfs = vehicle.hitch_offsets, vehicle.tongues
    for i in range(n):
        zeta = _propagate_joint(a, b, ds, lbs[i], lfs[i], theta0[i])
        cos_t, sin_t = zeta.real, zeta.imag
        theta = np.arctan2(sin_t, cos_t)
        if np.abs(theta).max() > 3.0:  # a jack-knife past +-pi: keep the angle continuous
            theta = np.unwrap(theta)
        joints[:, i] = theta
        # the paper's eqs. (2) and (3, as the absolute yaw rate), per unit of tractor arc length
        a, b = a * cos_t - lbs[i] * b * sin_t, -(a * sin_t + lbs[i] * b * cos_t) / lfs[i]
        speed[:, i + 1] = a

    poses = np.empty((N, n + 1, 3))
    hitches = np.empty((N, n, 2))
    poses[:, 0] = nodes.poses
    poses[:, 1:, 2] = nodes.poses[:, 2:3] + np.cumsum(joints, axis=1)
    cos_all, sin_all = np.cos(poses[:, :, 2]), np.sin(poses[:, :, 2])
    for i in range(n):
        hx = poses[:, i, 0] - lbs[i] * cos_all[:, i]
        hy = poses[:, i, 1] - lbs[i] * sin_all[:, i]
        hitches[:, i, 0], hitches[:, i, 1] = hx, hy
        poses[:, i + 1, 0] = hx - lfs[i] * cos_all[:, i + 1]
        poses[:, i + 1, 1] = hy - lfs[i] * sin_all[:, i + 1]
    return ChainTrajectory(
        s=nodes.s.copy(),
        poses=poses,
        joint_angles=joints,
        hitches=hitches,
        curvature=nodes.curvature.copy(),
        direction=nodes.direction.copy(),
        speed_ratio=speed,
    )


def steady_curvatures(vehicle: Vehicle, gamma0: float) -> np.ndarray:
    """Steady curvature of every unit for a constant tractor curvature, eq. (5) of the paper.

    Returns shape (n+1,) (1/m); ``nan`` from the first unit with no equilibrium on.

    Parameters
    ----------
    vehicle : Vehicle
    gamma0 : float
        The tractor's constant curvature (1/m).
    """
    out = np.full(vehicle.n_units, np.nan)
    out[0] = gamma0
    for i in range(vehicle.n_trailers):
        lb, lf = vehicle.hitch_offsets[i], vehicle.tongues[i]
        g = out[i]
        radicand = 1.0 + g * g * (lb * lb - lf * lf)
        if radicand <= -1e-12 or math.isnan(radicand):
            break
        # at the equilibrium limit (6) itself the axle turns on the spot
        out[i + 1] = g / math.sqrt(radicand) if radicand > 1e-12 else math.copysign(math.inf, g)
    return out


def steady_joint_angles(vehicle: Vehicle, gamma0: float) -> np.ndarray:
    """Forward-stable equilibrium joint angles theta_is^(1) (rad) for curvature ``gamma0``.

    theta_is = -atan(gamma_(i-1)s L_(i-1)b) - atan(gamma_is L_if) (the paper's
    steady response); a left turn (gamma0 > 0) gives negative angles. ``nan`` where
    no equilibrium exists.

    Parameters
    ----------
    vehicle : Vehicle
    gamma0 : float
        The tractor's constant curvature (1/m), positive to the left.

    Returns
    -------
    ndarray, shape (n,)
    """
    g = steady_curvatures(vehicle, gamma0)
    return -np.arctan(g[:-1] * vehicle.hitch_offsets) - np.arctan(g[1:] * vehicle.tongues)
