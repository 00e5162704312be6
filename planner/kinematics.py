"""Tractor paths and the kinematics of the passive chain along them, in arc length.

A tractor path is a sequence of constant-curvature segments driven forward or
backward (what Dubins and Reeds-Shepp curves are made of), or a user's sampled
poses, read as constant curvature between samples. :func:`simulate` returns the
pose of every unit and every joint angle along the tractor's arc length ``s``.

Model
-----
Deck eqs. (2) and (3, corrected) of Martínez et al. (2008), written per unit
of the tractor's arc length. The hitch point h_i moves with unit i-1's body;
trailer i's heading obeys ``dphi_i/ds = (n_i . dh_i/ds) / L_if`` with
``n_i = (-sin phi_i, cos phi_i)``. With ``z = exp(i phi_i)`` and the hitch
velocity ``c = dh_x/ds + i dh_y/ds`` this is the Riccati equation

    dz/ds = (c - conj(c) z**2) / (2 L_if),

which is linear in homogeneous coordinates ``z = u / w``:
``d[u, w]/ds = A(s) [u, w]`` with ``A = [[0, c], [conj c, 0]] / (2 L_if)``.
Each step's propagator is the exponential of the two-term Magnus expansion for
A varying linearly over the step; the product of all propagators is formed by a
parallel prefix scan, so a whole path costs a few dozen numpy operations per
trailer instead of a Python loop over steps.

Accuracy: exact (to rounding) while the hitch moves in a straight line; in
general the global heading error is O(h^2) in the node spacing h. Measured
(``tests/test_kinematics.py``): below 2e-6 rad at h = 1 cm on the reference
chains; halving h divides the error by ~4.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from .errors import PathError
from .geometry import wrap_angle
from .vehicle import Vehicle

__all__ = [
    "Pose",
    "Segment",
    "TractorPath",
    "PathNodes",
    "ChainTrajectory",
    "simulate",
    "steady_joint_angles",
    "steady_curvatures",
]


@dataclass(frozen=True)
class Pose:
    """A planar pose: position (m) and heading (rad)."""

    x: float
    y: float
    yaw: float

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.yaw], dtype=float)


@dataclass(frozen=True)
class Segment:
    """A piece of tractor path with constant steering curvature.

    Attributes
    ----------
    curvature : float
        Steering curvature gamma_0 (1/m), positive to the left whichever way
        the tractor drives; the heading changes by ``direction * curvature``
        per metre of arc.
    direction : int
        +1 forward, -1 reverse.
    length : float
        Arc length (m), >= 0.
    """

    curvature: float
    direction: int
    length: float


def _arc_points(start: np.ndarray, curvature, direction, u):
    """Poses at arc lengths ``u`` along arcs from ``start`` ((..., 3) arrays)."""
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
    motion *leaving* it towards node ``k + 1``. Segment boundaries appear as two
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


def _nodes_from_arcs(starts, curvature, direction, lengths, step, s0=None) -> PathNodes:
    starts = np.asarray(starts, dtype=float).reshape(-1, 3)
    curvature = np.asarray(curvature, dtype=float)
    direction = np.asarray(direction, dtype=float)
    lengths = np.asarray(lengths, dtype=float)
    counts = np.maximum(1, np.ceil(lengths / step - 1e-9).astype(int)) + 1  # nodes per segment
    seg = np.repeat(np.arange(len(lengths)), counts)
    first = np.cumsum(counts) - counts
    local = np.arange(seg.size) - first[seg]
    u = lengths[seg] * local / (counts[seg] - 1)
    poses = _arc_points(starts[seg], curvature[seg], direction[seg], u)
    if s0 is None:
        s0 = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
    return PathNodes(
        s=s0[seg] + u,
        poses=poses,
        curvature=curvature[seg],
        direction=direction[seg],
        segment=seg,
    )


@dataclass(frozen=True)
class TractorPath:
    """A tractor path: a start pose and constant-curvature segments.

    Examples
    --------
    >>> p = TractorPath(Pose(0, 0, 0), (Segment(0.0, 1, 10.0), Segment(0.2, 1, np.pi / 0.4)))
    >>> round(p.length, 3), np.round(p.end_pose().as_array(), 6).tolist()
    (17.854, [15.0, 5.0, 1.570796])
    """

    start: Pose
    segments: tuple[Segment, ...]

    def __post_init__(self):
        for k, seg in enumerate(self.segments):
            if not (math.isfinite(seg.length) and seg.length >= 0):
                raise PathError(f"segments[{k}].length", seg.length, "must be a finite number >= 0 (m)")
            if seg.direction not in (1, -1):
                raise PathError(f"segments[{k}].direction", seg.direction, "must be 1 or -1")
            if not math.isfinite(seg.curvature):
                raise PathError(f"segments[{k}].curvature", seg.curvature, "must be finite (1/m)")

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
        return max((abs(s.curvature) for s in self.segments if s.length > 0), default=0.0)

    def segment_starts(self) -> np.ndarray:
        """Start pose of every segment, shape (M, 3)."""
        starts = np.empty((len(self.segments), 3))
        pose = self.start.as_array()
        for k, seg in enumerate(self.segments):
            starts[k] = pose
            pose = _arc_points(pose, seg.curvature, seg.direction, seg.length)
        return starts

    def end_pose(self) -> Pose:
        if not self.segments:
            return self.start
        last = self.segments[-1]
        end = _arc_points(self.segment_starts()[-1], last.curvature, last.direction, last.length)
        return Pose(float(end[0]), float(end[1]), float(end[2]))

    def nodes(self, step: float) -> PathNodes:
        """Sample the path at most ``step`` metres apart (exact poses on each arc)."""
        if not step > 0:
            raise PathError("step", step, "must be > 0 (m)")
        if not self.segments:
            raise PathError("segments", [], "a path needs at least one segment")
        segs = self.segments
        return _nodes_from_arcs(
            self.segment_starts(),
            [s.curvature for s in segs],
            [s.direction for s in segs],
            [s.length for s in segs],
            step,
        )

    def then(self, *segments: Segment) -> "TractorPath":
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
    ) -> "SampledPath":
        """A path known only as sampled poses; see :class:`SampledPath`."""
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

    @classmethod
    def from_arrays(cls, x, y, yaw, curvature=None, direction=None, s=None) -> "SampledPath":
        poses = np.stack([np.asarray(x, float), np.asarray(y, float), np.asarray(yaw, float)], -1)
        if poses.ndim != 2 or len(poses) < 2:
            raise PathError("samples", len(poses), "a sampled path needs at least 2 samples")
        if not np.all(np.isfinite(poses)):
            bad = int(np.argwhere(~np.isfinite(poses))[0, 0])
            raise PathError(f"samples[{bad}]", poses[bad].tolist(), "x, y, yaw must be finite")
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
        if not np.all(np.isfinite(curvature)):
            bad = int(np.argwhere(~np.isfinite(curvature))[0, 0])
            raise PathError(f"samples[{bad}].curvature", curvature[bad], "must be finite (1/m)")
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
        if not step > 0:
            raise PathError("step", step, "must be > 0 (m)")
        lengths = np.diff(self.s)
        return _nodes_from_arcs(
            self.poses[:-1], self.curvature[:-1], self.direction[:-1], lengths, step, s0=self.s[:-1]
        )


# ---------------------------------------------------------------- the chain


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
        v_i / |v_0| (signed), deck eq. (2).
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

    def final_joint_angles(self) -> np.ndarray:
        return self.joint_angles[-1].copy()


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


def _prefix_products(p: np.ndarray, q: np.ndarray, growth: float):
    """Prefix products ``E_k ... E_0`` of matrices ``[[p, q], [conj q, conj p]]``.

    Matrices of this form are a group (SU(1,1) up to a real scale), so two
    complex numbers describe each. Only their action as Moebius maps is used,
    which a real rescaling does not change: results are divided by ``|p|``.
    A two-level scan (within blocks, then across block totals) halves the work
    of a flat scan. ``growth`` bounds ``log |E_k|`` and sizes the blocks so that
    the unnormalised in-block products cannot overflow.
    """
    n = len(p)
    block = int(min(64, max(2, 2 ** math.floor(math.log2(max(2.0, 300.0 / max(growth, 1e-12)))))))
    n_blocks = -(-n // block)
    pad = n_blocks * block - n
    P = np.concatenate([p, np.ones(pad, complex)]).reshape(n_blocks, block)
    Q = np.concatenate([q, np.zeros(pad, complex)]).reshape(n_blocks, block)
    _hillis_steele(P, Q, normalise=False)
    scale = np.abs(P[:, -1])
    tp, tq = P[:, -1] / scale, Q[:, -1] / scale
    _hillis_steele(tp, tq, normalise=True)
    # block j is preceded by the product of blocks 0..j-1
    lead_p = np.concatenate([[1.0 + 0j], tp[:-1]])
    lead_q = np.concatenate([[0j], tq[:-1]])
    P, Q = _compose(P, Q, lead_p[:, None], lead_q[:, None])
    P, Q = P.reshape(-1)[:n], Q.reshape(-1)[:n]
    scale = np.abs(P)
    return P / scale, Q / scale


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

    deck eq. (3, corrected) minus the towing unit's own rotation. It is solved
    as the linear system ``A = [[-i b/2, c/(2 L_f)], [conj c/(2 L_f), i b/2]]``
    with a two-term Magnus step for A linear over each step.

    Returns ``exp(i theta_i)`` at every node (complex, shape (N,)).
    """
    p, q, root = magnus_steps(a, b, ds, lb, lf)
    growth = float(root.max()) if root.size else 0.0
    zeta = np.empty(len(a), dtype=complex)
    z0 = complex(math.cos(theta0), math.sin(theta0))
    zeta[0] = z0
    if len(a) > 1:
        p, q = _prefix_products(p, q, growth)
        zeta[1:] = (p * z0 + q) / (np.conj(q) * z0 + np.conj(p))
    return zeta / np.abs(zeta)


def simulate(
    vehicle: Vehicle,
    path: "TractorPath | SampledPath | PathNodes",
    *,
    step: float = 0.01,
    initial_joint_angles: Iterable[float] | None = None,
) -> ChainTrajectory:
    """Simulate the whole chain along a tractor path.

    Parameters
    ----------
    vehicle : Vehicle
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

    Examples
    --------
    >>> from planner.vehicle import load_vehicle
    >>> v = load_vehicle("auriga-alpha-like")
    >>> path = TractorPath(Pose(0, 0, 0), (Segment(0.0, 1, 5.0),))
    >>> traj = simulate(v, path)
    >>> bool(np.allclose(traj.poses[-1, 2, :2], [5 - 0.7 - 0.991 - 0.47 - 0.916, 0.0]))
    True
    """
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
        # deck eqs. (2) and (3, corrected), per unit of tractor arc length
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
    """Steady curvature of every unit for a constant tractor curvature, deck eq. (5).

    Returns shape (n+1,) (1/m); ``nan`` from the first unit with no equilibrium on.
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

    theta_is = -atan(gamma_(i-1)s L_(i-1)b) - atan(gamma_is L_if) (deck, steady
    response); a left turn (gamma0 > 0) gives negative angles. ``nan`` where
    no equilibrium exists.
    """
    g = steady_curvatures(vehicle, gamma0)
    return -np.arctan(g[:-1] * vehicle.hitch_offsets) - np.arctan(g[1:] * vehicle.tongues)
