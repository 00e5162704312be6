"""Steering a chain of any number of trailers backwards, as a driver does.

A passive trailer is unstable in reverse: along a constant tractor curvature
every joint angle drifts away from its equilibrium, so a chain is reversed
by steering its last trailer and letting the tractor's curvature follow. This
module holds the one law that does so for every ``n`` (:class:`ReverseSteering`),
a batched reverse rollout under it (:func:`reverse_rollout`), and a follower
that steers the last trailer along a reference line (:func:`reverse_track`),
which the reversing dock shot, the shunt and ``follow --reverse`` use.

The law (LQR about the chain's reverse equilibria)
--------------------------------------------------
Write ``c`` for the curvature of the path the last trailer's axle traces in
its direction of travel (counter-clockwise positive; in reverse ``c = -kappa_n``
for the forward-convention curvature ``kappa_n`` of
:mod:`planner.chain.kinematics`). For every ``c`` the chain has one
equilibrium, every unit on a concentric circle (Martínez et al. 2008, eq. (5)
inverted): joint angles ``theta_eq(c)`` and a tractor curvature ``k0_eq(c)``.
Unstable in reverse, it is stabilised as the LiU framework does for the
general 2-trailer (Ljungqvist et al., J. Field Robotics 36(8), 2019): the
kinematics (eqs. (2) and (3), as the absolute yaw rate, per metre of
tractor travel) are linearised about the equilibrium and an LQR gain with
Bryson's weights (each joint's clip, the tractor's lock) feeds back the joint
errors, ``k0 = k0_eq(c) - K(c) (theta - theta_eq(c))``, clipped at the lock.
Equilibria and gains are tabulated over ``c`` and interpolated (gain
scheduling), so one call serves a batch of chains. A path follower adds the
last trailer's lateral and heading error to a line to the state
(:meth:`ReverseSteering.track_curvature`). The commanded ``c`` is limited to
equilibria within 0.6 of each joint's reverse limit (the jack-knife angle of
:mod:`planner.chain.jackknife` or the joint's stop, at most 40°) and within
0.6 of the tractor's lock, so that the feedback keeps authority to recover.

One trailer keeps its own law (:class:`planner.search.dock.TrailerSteering`,
feedback linearisation of the one joint), which the search's recorded
one-trailer paths were made with; this law covers ``n = 1`` as well, but in
the search's place of that one (primitives, dock shot and shunt) it docked
fewer of the semitrailer's yard bays, each of its steered primitives and its
dock shot costing the search more expansions there on its own (the
semitrailer's long tongue and small lock make the LQR's joint response slower
than the one-trailer law's), while the AGV's cart docked with fewer; measured
twice (issue 22), so the swap is not made.

Integration: behind the first trailer the chain's coefficients change within
a step, and a reversing chain amplifies an error by about ``exp(s / L_f)``,
so every step of two trailers and more (and every clothoid step) is
integrated in sub-steps of :data:`SUBSTEP` (:func:`reverse_chain_step`), as
finely as verification's converged replay. Under a steering-rate limit
(``sharpness``) the law's input is the curvature's rate
(:meth:`ReverseSteering.curvature_rate`) and each step a clothoid.

Conventions: SI and radians; joint angles ``theta_i = phi_i - phi_(i-1)``,
counter-clockwise positive, as :func:`planner.chain.kinematics.simulate`.
"""

from __future__ import annotations

import cmath
import functools
import math
from dataclasses import dataclass, field

import numpy as np

from planner.chain.jackknife import reverse_limits
from planner.chain.kinematics import SERIES_MU2, _hillis_steele, joint_rates, magnus_steps
from planner.errors import VehicleError
from planner.model.path import Segment
from planner.model.vehicle import Vehicle

__all__ = [
    "ReverseLine",
    "ReverseStepper",
    "SUBSTEP",
    "ReverseSteering",
    "TrackResult",
    "first_joint_step",
    "law_clips",
    "clothoid_pieces",
    "rate_limited",
    "reverse_chain_step",
    "reverse_equilibrium",
    "reverse_rollout",
    "reverse_track",
    "scalar_first_joint_step",
]

_CLIP_FRACTION = 0.6  # of a joint's limit: the largest steady joint angle the law asks for
_CLIP_CAP = math.radians(40.0)  # and never more than this
_HOLD_SHARE = 0.6  # of the tractor's lock: the largest steady tractor curvature the law asks for
_WEIGHT_FLOOR = math.radians(1.0)  # smallest Bryson weight of a state (rad or m) in the law's LQR
_TABLE_POINTS = 41  # equilibria (and gains) tabulated over the commanded curvature
_LATERAL_SCALE = 0.15  # of max(L_nf, 3 m): the last trailer's lateral error weighed like a joint at its clip


def reverse_rates(vehicle: Vehicle, joints, k0):
    """Joint rates and the last unit's speed and yaw rate per metre of tractor travel in reverse.

    ``joints`` (..., n) (rad), ``k0`` (...) the tractor's curvature (1/m,
    the path's convention). Martínez et al. (2008) eqs. (2) and (3, as the
    absolute yaw rate) with ``v_0 = -1``. Returns ``(dtheta/ds (..., n), a_n,
    b_n)``: ``a_n = v_n / |v_0|`` (negative while reversing) and ``b_n =
    dphi_n / ds``.
    """
    return joint_rates(vehicle, joints, k0, -1.0)


def reverse_equilibrium(vehicle: Vehicle, kappa: float) -> tuple[np.ndarray, float] | None:
    """The chain's equilibrium for a last-trailer curvature ``kappa`` (1/m, travel convention).

    Where the last trailer traces a circle of curvature ``kappa`` in reverse,
    every unit ahead traces a concentric one (Martínez et al. eq. (5),
    inverted: ``c_(i-1) = c_i / sqrt(1 + c_i^2 (L_if^2 - L_(i-1)b^2))``) and
    ``theta_i = atan(c_(i-1) L_(i-1)b) + atan(c_i L_if)``. Returns the joint
    angles (n,) (rad) and the tractor's curvature (1/m, the path's
    convention), or None where a radicand is not positive (no equilibrium).
    """
    n = vehicle.n_trailers
    lbs, lfs = vehicle.hitch_offsets, vehicle.tongues
    c = float(kappa)
    joints = np.empty(n)
    for i in range(n - 1, -1, -1):
        radicand = 1.0 + c * c * (lfs[i] ** 2 - lbs[i] ** 2)
        if radicand <= 0.0:
            return None
        ahead = c / math.sqrt(radicand)
        joints[i] = math.atan(ahead * lbs[i]) + math.atan(c * lfs[i])
        c = ahead
    return joints, -c


def _tracking_rates(vehicle: Vehicle, x: np.ndarray, k0: float, c_line: float) -> np.ndarray:
    """d/ds of ``(e, psi, theta_1..theta_n)``: the last unit's lateral and heading error to a line, then the joints."""
    rates, a_n, b_n = reverse_rates(vehicle, x[2:], k0)
    speed = -a_n  # the last unit's speed backwards, per metre of tractor travel
    return np.concatenate([[speed * math.sin(x[1]), b_n + a_n * c_line], rates])


def _jacobians(fun, x0: np.ndarray, u0: float) -> tuple[np.ndarray, np.ndarray]:
    """Central-difference Jacobians (A, B) of ``fun(x, u)`` at ``(x0, u0)``."""
    eps = 1e-6
    A = np.column_stack([(fun(x0 + eps * e, u0) - fun(x0 - eps * e, u0)) / (2 * eps) for e in np.eye(len(x0))])
    B = ((fun(x0, u0 + eps) - fun(x0, u0 - eps)) / (2 * eps))[:, None]
    return A, B


def _lqr(A: np.ndarray, B: np.ndarray, weights: np.ndarray, gamma: float) -> np.ndarray:
    """The LQR gain of ``dx/ds = A x + B u``, Bryson's weights: ``1 / weights^2`` on x, ``1 / gamma^2`` on u.

    Weights are floored at :data:`_WEIGHT_FLOOR`: a joint whose reverse limit
    is a fraction of a degree would otherwise make the Riccati equation too
    ill-conditioned to solve. Raises ``ValueError`` where it still cannot be solved.
    """
    from scipy.linalg import solve_continuous_are

    Q = np.diag(1.0 / np.maximum(np.asarray(weights, float), _WEIGHT_FLOOR) ** 2)
    R = np.array([[1.0 / gamma ** 2]])
    try:
        P = solve_continuous_are(A, B, Q, R)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise ValueError(f"no reverse steering gain: {exc}") from exc
    return (np.linalg.solve(R, B.T @ P))[0]


@dataclass(frozen=True, eq=False)
class ReverseSteering:
    """The reverse steering law of a chain of ``n >= 1`` trailers (m, rad, 1/m); see the module docstring.

    Tables over the commanded last-trailer curvature ``kappa`` (travel
    convention, ``|kappa| <= max_curvature``): the equilibrium joint angles
    and tractor curvature, and two LQR gains about that equilibrium, one on
    the joints alone (a primitive that holds ``kappa``) and one that adds the
    last trailer's lateral and heading error to a line (a path follower).

    Attributes
    ----------
    gamma : float
        Largest |tractor curvature| (1/m) the law commands.
    max_curvature : float
        Largest |kappa| (1/m): the equilibrium within each joint's clip and
        within a share of ``gamma``, so that the feedback keeps authority.
    kappas : ndarray (G,)
    theta_eq : ndarray (G, n)
    k0_eq : ndarray (G,)
    gain_joints : ndarray (G, n)
    gain_track : ndarray (G, n + 2)
    sharpness : float or None
        With a steering-rate limit sigma (1/m^2), the law's input is the
        rate of the tractor's curvature and the curvature is one more state:
        the gains (:attr:`gain_joints_rate` (G, n + 1),
        :attr:`gain_track_rate` (G, n + 3), the last column on the curvature's
        error) are the LQR of the chain with that integrator ahead of it,
        Bryson's weight ``sigma`` on the rate, so the law commands what a
        steering of that rate can follow (:meth:`curvature_rate`,
        :meth:`track_rate`). None: no rate limit, no rate gains.
    """

    gamma: float
    max_curvature: float
    kappas: np.ndarray
    theta_eq: np.ndarray
    k0_eq: np.ndarray
    gain_joints: np.ndarray
    gain_track: np.ndarray
    sharpness: float | None = None
    gain_joints_rate: np.ndarray | None = None
    gain_track_rate: np.ndarray | None = None

    @classmethod
    def of(cls, vehicle: Vehicle, gamma: float, sharpness: float | None = None) -> ReverseSteering:
        """The law for ``vehicle`` at tractor curvatures up to ``gamma`` (1/m), cached per vehicle and ``gamma``;
        with ``sharpness`` (1/m^2) its rate gains as well."""
        try:
            return _law(vehicle, float(gamma), None if sharpness is None else float(sharpness))
        except ValueError as exc:
            if isinstance(exc, VehicleError):
                raise
            raise VehicleError("vehicle", vehicle.name, f"has no reverse steering law: {exc}") from exc

    @property
    def n(self) -> int:
        return self.theta_eq.shape[1]

    def _table(self, kappa):
        kappa = np.clip(np.asarray(kappa, float), -self.max_curvature, self.max_curvature)
        ks = self.kappas
        pos = np.interp(kappa, ks, np.arange(len(ks), dtype=float))
        lo = np.minimum(np.floor(pos).astype(np.intp), len(ks) - 2)
        w = (pos - lo)[..., None]
        return lo, w

    def _at(self, table: np.ndarray, lo, w):
        return table[lo] * (1.0 - w) + table[lo + 1] * w

    def equilibrium(self, kappa):
        """Equilibrium joint angles (..., n) (rad) and tractor curvature (...) (1/m) for ``kappa`` (clipped)."""
        lo, w = self._table(kappa)
        return self._at(self.theta_eq, lo, w), self._at(self.k0_eq[:, None], lo, w)[..., 0]

    def curvature(self, joints, kappa):
        """The tractor curvature (1/m, the path's convention) that holds the last trailer at curvature ``kappa``.

        ``joints`` (..., n) joint angles (rad); ``kappa`` (...) the wanted
        curvature of the last trailer's path in its direction of travel (1/m,
        counter-clockwise positive), clipped to ``max_curvature``. Works on
        scalars and arrays alike.
        """
        lo, w = self._table(kappa)
        theta = self._at(self.theta_eq, lo, w)
        k0 = self._at(self.k0_eq[:, None], lo, w)[..., 0]
        gain = self._at(self.gain_joints, lo, w)
        k0 = k0 - np.sum(gain * (np.asarray(joints, float) - theta), axis=-1)
        return np.clip(k0, -self.gamma, self.gamma)

    def track_curvature(self, joints, lateral, heading, kappa_line):
        """The tractor curvature (1/m) that steers the last trailer onto a line of curvature ``kappa_line``.

        ``lateral`` (m, left of the travel direction positive) and ``heading``
        (rad, its direction of travel less the line's) are the last trailer's
        errors; ``joints`` (..., n) rad.
        """
        lo, w = self._table(kappa_line)
        theta = self._at(self.theta_eq, lo, w)
        k0 = self._at(self.k0_eq[:, None], lo, w)[..., 0]
        gain = self._at(self.gain_track, lo, w)
        err = np.concatenate([np.atleast_1d(np.asarray(lateral, float))[..., None],
                              np.atleast_1d(np.asarray(heading, float))[..., None],
                              np.atleast_1d(np.asarray(joints, float) - theta)], axis=-1)
        k0 = k0 - np.sum(gain * err, axis=-1)
        return np.clip(k0, -self.gamma, self.gamma)

    def curvature_rate(self, joints, kappa, k_now):
        """The rate (1/m^2, within ``sharpness``) of the tractor's curvature that holds the last trailer at ``kappa``.

        ``k_now`` (...) is the tractor's present curvature (1/m); the law
        needs :attr:`sharpness` (``ReverseSteering.of(..., sharpness=...)``).
        """
        if self.gain_joints_rate is None or self.sharpness is None:
            raise ValueError("curvature_rate needs a law made with a sharpness")
        lo, w = self._table(kappa)
        err = np.concatenate([np.asarray(joints, float) - self._at(self.theta_eq, lo, w),
                              (np.asarray(k_now, float) - self._at(self.k0_eq[:, None], lo, w)[..., 0])[..., None]],
                             axis=-1)
        rate = -np.sum(self._at(self.gain_joints_rate, lo, w) * err, axis=-1)
        return np.clip(rate, -self.sharpness, self.sharpness)

    def track_rate(self, joints, lateral, heading, kappa_line, k_now):
        """:meth:`track_curvature` under the rate limit: the rate (1/m^2) of the tractor's curvature."""
        if self.gain_track_rate is None or self.sharpness is None:
            raise ValueError("track_rate needs a law made with a sharpness")
        lo, w = self._table(kappa_line)
        err = np.concatenate([np.atleast_1d(np.asarray(lateral, float))[..., None],
                              np.atleast_1d(np.asarray(heading, float))[..., None],
                              np.atleast_1d(np.asarray(joints, float) - self._at(self.theta_eq, lo, w)),
                              np.atleast_1d(np.asarray(k_now, float)
                                            - self._at(self.k0_eq[:, None], lo, w)[..., 0])[..., None]], axis=-1)
        rate = -np.sum(self._at(self.gain_track_rate, lo, w) * err, axis=-1)
        return np.clip(rate, -self.sharpness, self.sharpness)


def _with_rate(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of the chain with an integrator ahead of its input: the curvature a state, its rate the input."""
    m = A.shape[0]
    A_aug = np.zeros((m + 1, m + 1))
    A_aug[:m, :m] = A
    A_aug[:m, m] = B[:, 0]
    B_aug = np.zeros((m + 1, 1))
    B_aug[m, 0] = 1.0
    return A_aug, B_aug


def law_clips(vehicle: Vehicle, gamma: float) -> np.ndarray:
    """The largest steady joint angles (n,) (rad) the law asks for at tractor curvatures up to ``gamma`` (1/m).

    A share of each joint's reverse limit (:func:`planner.chain.jackknife.reverse_limits`:
    the jack-knife angle or the joint's stop, whichever is smaller), at most
    40°: a joint held past the jack-knife angle cannot be brought back, and
    one held near it leaves the feedback no authority to recover.
    """
    return np.minimum(_CLIP_FRACTION * reverse_limits(vehicle, gamma).limits, _CLIP_CAP)


@functools.lru_cache(maxsize=64)
def _law(vehicle: Vehicle, gamma: float, sharpness: float | None = None) -> ReverseSteering:
    n = vehicle.n_trailers
    if n == 0:
        raise ValueError("a reverse steering law needs a chain with trailers")
    clips = law_clips(vehicle, gamma)
    hold = _HOLD_SHARE * gamma

    def fits(kappa: float) -> bool:
        eq = reverse_equilibrium(vehicle, kappa)
        return eq is not None and bool(np.all(np.abs(eq[0]) <= clips)) and abs(eq[1]) <= hold

    # the largest |kappa| whose equilibrium fits, by bisection (fits() holds at 0 and shrinks outwards)
    lo, hi = 0.0, float(1.0 / min(vehicle.tongues))
    while fits(hi) and hi < 1e3:
        hi *= 2.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if fits(mid) else (lo, mid)
    kmax = lo
    kappas = np.linspace(-kmax, kmax, _TABLE_POINTS)
    theta_eq = np.empty((len(kappas), n))
    k0_eq = np.empty(len(kappas))
    g_joints = np.empty((len(kappas), n))
    g_track = np.empty((len(kappas), n + 2))
    g_joints_rate = np.empty((len(kappas), n + 1))
    g_track_rate = np.empty((len(kappas), n + 3))
    scale = _LATERAL_SCALE * max(float(vehicle.tongues[-1]), 3.0)  # Bryson: the lateral error a stage tolerates
    for g, kappa in enumerate(kappas):
        eq = reverse_equilibrium(vehicle, float(kappa))
        assert eq is not None
        theta_eq[g], k0_eq[g] = eq
        A, B = _jacobians(lambda th, u: reverse_rates(vehicle, th, u)[0], theta_eq[g], k0_eq[g])
        g_joints[g] = _lqr(A, B, clips, gamma)
        if sharpness is not None:
            g_joints_rate[g] = _lqr(*_with_rate(A, B), np.concatenate([clips, [gamma]]), sharpness)
        x0 = np.concatenate([[0.0, 0.0], theta_eq[g]])
        A, B = _jacobians(lambda x, u, c=float(kappa): _tracking_rates(vehicle, x, u, c), x0, k0_eq[g])
        weights = np.concatenate([[scale, _CLIP_CAP], clips])
        g_track[g] = _lqr(A, B, weights, gamma)
        if sharpness is not None:
            g_track_rate[g] = _lqr(*_with_rate(A, B), np.concatenate([weights, [gamma]]), sharpness)
    if sharpness is None:
        return ReverseSteering(float(gamma), kmax, kappas, theta_eq, k0_eq, g_joints, g_track)
    return ReverseSteering(float(gamma), kmax, kappas, theta_eq, k0_eq, g_joints, g_track, sharpness,
                           g_joints_rate, g_track_rate)


# ------------------------------------------------------------------ integration


def first_joint_step(theta: np.ndarray, k0: np.ndarray, h: float, lb: float, lf: float,
                      a2: np.ndarray, b2: np.ndarray) -> np.ndarray:
    """The first joint's angles (P,) after one reverse step ``h`` at constant tractor curvatures ``k0`` (P,).

    :func:`planner.chain.kinematics.magnus_steps` for a = -1, b = -k0
    constant over the step (alpha h, beta h, no commutator), with its power
    series inlined where it applies: per step only the joint angle changes,
    and for small (P,) arrays numpy's per-call overhead is the cost.
    ``a2``, ``b2`` (P, 2) are scratch arrays for the general case.
    """
    alpha_s = h * (-1.0 + 1j * lb * k0) / (2.0 * lf)
    beta_s = 0.5 * h * k0
    mu2 = alpha_s.real ** 2 + alpha_s.imag ** 2 - beta_s * beta_s
    if float(np.max(np.abs(mu2))) <= SERIES_MU2:
        cos_like = 1.0 + mu2 * (1 / 2 + mu2 * (1 / 24 + mu2 * (1 / 720 + mu2 * (1 / 40320))))
        sin_over = 1.0 + mu2 * (1 / 6 + mu2 * (1 / 120 + mu2 * (1 / 5040 + mu2 * (1 / 362880))))
        p0, q0 = cos_like + 1j * (beta_s * sin_over), alpha_s * sin_over
    else:
        b2[:, 0] = b2[:, 1] = -k0
        p, q, _ = magnus_steps(a2, b2, h, lb, lf)
        p0, q0 = p[:, 0], q[:, 0]
    z = np.exp(1j * theta)
    z = (p0 * z + q0) / (np.conj(q0) * z + np.conj(p0))
    return np.angle(z)


def scalar_first_joint_step(theta: float, k0: float, h: float, lb: float, lf: float) -> float:
    """:func:`first_joint_step` for one scalar state, with the closed-form cosh / cos rather than the series.

    It is kept apart from the batched step on purpose: the two agree to
    rounding, but not bit for bit, and the one-trailer dock shot feeds each
    joint angle back into its law, so sharing one routine would move its
    curvatures in their last bits and with them the recorded paths that end in one.
    """
    a, b = -1.0, -k0
    alpha_s = h * (a - 1j * lb * b) / (2.0 * lf)
    beta_s = -0.5 * h * b
    mu2 = alpha_s.real ** 2 + alpha_s.imag ** 2 - beta_s * beta_s
    root = math.sqrt(abs(mu2))
    if root < 1e-6:
        cos_like, sin_over = (math.cosh(root) if mu2 >= 0 else math.cos(root)), 1.0 + mu2 / 6.0
    elif mu2 >= 0:
        cos_like, sin_over = math.cosh(root), math.sinh(root) / root
    else:
        cos_like, sin_over = math.cos(root), math.sin(root) / root
    pp = cos_like + 1j * beta_s * sin_over
    qq = alpha_s * sin_over
    z = cmath.exp(1j * theta)
    z = (pp * z + qq) / (qq.conjugate() * z + pp.conjugate())
    return math.atan2(z.imag, z.real)


# Longest sub-step (m) over which the chain behind the first trailer is integrated with the two-node
# Magnus step: that step is exact only for constant coefficients, and the coefficients of joint i > 1
# (unit i-1's motion) change within a search step; in reverse the error grows like exp(s / L_f),
# so the search's chain must be integrated as finely as verification's converged replay.
SUBSTEP = 0.0025


def reverse_chain_step(vehicle: Vehicle, theta: np.ndarray, k_start: np.ndarray, k_end: np.ndarray, h: float,
                       substeps: int) -> np.ndarray:
    """Joint angles (P, n) after a reverse tractor step of ``h`` m whose curvature moves linearly.

    The tractor's curvature (1/m) goes from ``k_start`` (P,) to ``k_end``
    (P,) over the step (equal: an arc; else a clothoid). The step is cut
    into ``substeps`` equal pieces and every joint is propagated over them
    with :func:`planner.chain.kinematics.magnus_steps` from unit i-1's
    motion at the sub-nodes, as :func:`planner.chain.kinematics.simulate`
    does at its nodes, the products over the pieces formed by a prefix
    scan. Along an arc the first joint's coefficients are constant and its
    propagator to every sub-node is the closed-form exponential instead
    (the same map, fewer operations).
    """
    P, n = theta.shape
    t = _fractions(substeps)
    hs = h / substeps
    arc = k_end is k_start or bool(np.array_equal(k_start, k_end))
    a = np.full((P, substeps + 1), -1.0)
    b = -(k_start[:, None] + (k_end - k_start)[:, None] * t)  # dphi_0/ds = direction * curvature
    out = np.empty_like(theta)
    zeta = np.empty((P, substeps + 1), dtype=complex)
    for i, (lb, lf) in enumerate(zip(vehicle.hitch_offsets, vehicle.tongues)):
        lb, lf = float(lb), float(lf)
        zeta[:, 0] = np.exp(1j * theta[:, i])
        if i == 0 and arc:
            p, q = _constant_propagators(k_start, lb, lf, h * t[1:])
        else:
            p, q, _ = magnus_steps(a, b, hs, lb, lf)
            _hillis_steele(p, q, normalise=False)  # one step's growth is small: no blocks needed
        z0 = zeta[:, :1]
        z = (p * z0 + q) / (np.conj(q) * z0 + np.conj(p))
        zeta[:, 1:] = z / np.abs(z)
        out[:, i] = np.angle(zeta[:, -1])
        if i + 1 < n:
            cos_t, sin_t = zeta.real, zeta.imag
            # Martínez et al. (2008) eqs. (2) and (3, as the absolute yaw rate), per unit of tractor arc length
            a, b = a * cos_t - lb * b * sin_t, -(a * sin_t + lb * b * cos_t) / lf
    return out


@functools.lru_cache(maxsize=16)
def _fractions(substeps: int) -> np.ndarray:
    return np.linspace(0.0, 1.0, substeps + 1)


def _constant_propagators(k0: np.ndarray, lb: float, lf: float, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(p, q)`` (P, M) of the first joint over reverse arc lengths ``s`` (M,) at constant curvatures ``k0`` (P,).

    For a = -1, b = -k0 constant the Riccati system's matrix is constant and
    its exponential over ``s`` is :func:`planner.chain.kinematics.magnus_steps`'s
    closed form with ``alpha s`` and ``beta s``.
    """
    alpha = ((-1.0 + 1j * lb * k0) / (2.0 * lf))[:, None] * s
    beta = (0.5 * k0)[:, None] * s
    mu2 = alpha.real ** 2 + alpha.imag ** 2 - beta * beta
    if float(np.max(np.abs(mu2))) <= SERIES_MU2:
        cos_like = 1.0 + mu2 * (1 / 2 + mu2 * (1 / 24 + mu2 * (1 / 720 + mu2 * (1 / 40320))))
        sin_over = 1.0 + mu2 * (1 / 6 + mu2 * (1 / 120 + mu2 * (1 / 5040 + mu2 * (1 / 362880))))
    else:
        root = np.sqrt(np.abs(mu2))
        small = root < 1e-6
        safe = np.where(small, 1.0, root)
        hyperbolic = mu2 >= 0
        cos_like = np.where(hyperbolic, np.cosh(root), np.cos(root))
        sin_over = np.where(small, 1.0 + mu2 / 6.0, np.where(hyperbolic, np.sinh(root), np.sin(root)) / safe)
    return cos_like + 1j * (beta * sin_over), alpha * sin_over


class ReverseStepper:
    """One reverse step of length ``h`` for ``P`` chains at once: an arc, or a clothoid under a rate limit.

    One trailer at constant curvature has constant coefficients and takes the
    exact step of :func:`first_joint_step`. Otherwise (a second trailer, whose
    towing unit's motion changes over the step, or a clothoid step) the
    step is integrated by :func:`reverse_chain_step` in sub-steps of at most
    :data:`SUBSTEP`, so that the chain ends where
    :func:`planner.chain.kinematics.simulate` at a fine step puts it.
    """

    def __init__(self, vehicle: Vehicle, P: int, h: float):
        self.vehicle = vehicle
        self.lbs = [float(v) for v in vehicle.hitch_offsets]
        self.lfs = [float(v) for v in vehicle.tongues]
        self.h = float(h)
        self.substeps = max(1, math.ceil(self.h / SUBSTEP - 1e-9))
        self.a2 = np.full((P, 2), -1.0)
        self.b2 = np.empty((P, 2))

    def joints(self, theta: np.ndarray, k0: np.ndarray, k1: np.ndarray | None = None) -> np.ndarray:
        """Joint angles (P, n) after the step from ``theta`` (P, n); curvature ``k0`` (P,), to ``k1`` if given."""
        if k1 is None and theta.shape[1] == 1:
            out = np.empty_like(theta)
            out[:, 0] = first_joint_step(theta[:, 0], k0, self.h, self.lbs[0], self.lfs[0], self.a2, self.b2)
            return out
        return reverse_chain_step(self.vehicle, theta, k0, k0 if k1 is None else k1, self.h, self.substeps)

    def tractor(self, x, y, phi, k0, k1=None):
        """The tractor's pose after the step: the arc of :func:`planner.model.path.arc_points`, backwards,
        or the clothoid of :func:`planner.model.fresnel.clothoid_poses` from ``k0`` to ``k1``."""
        h = self.h
        if k1 is not None:
            from planner.model.fresnel import clothoid_poses  # scipy's Fresnel integrals, loaded when first needed

            end = clothoid_poses(np.stack([x, y, phi], axis=-1), k0, k1, -1.0, h, h)
            return end[..., 0], end[..., 1], end[..., 2]
        half = -0.5 * h * k0
        chord = -h * np.sinc(half / np.pi)
        return x + chord * np.cos(phi + half), y + chord * np.sin(phi + half), phi + 2.0 * half


def rate_limited(commanded, previous, sharpness: float, h: float):
    """The curvature (1/m) a steering of ``sharpness`` (1/m^2) reaches in ``h`` m from ``previous`` to ``commanded``."""
    reach = float(sharpness) * h
    return np.clip(commanded, np.asarray(previous) - reach, np.asarray(previous) + reach)


def _next_curvature(rate, k_now, sharpness: float, h: float, gamma: float):
    """The curvature (1/m) after ``h`` m at the law's ``rate``: within the lock, and within the rate limit."""
    return rate_limited(np.clip(np.asarray(k_now) + np.asarray(rate) * h, -gamma, gamma), k_now, sharpness, h)


def clothoid_pieces(curvature_nodes, h: float) -> list[Segment]:
    """Reverse segments of ``h`` m from curvatures at the nodes (K + 1,): a clothoid per step, arcs merged."""
    segs: list[Segment] = []
    ks = [float(v) for v in curvature_nodes]
    for k0, k1 in zip(ks[:-1], ks[1:]):
        if k0 == k1 and segs and segs[-1].curvature_end is None and segs[-1].curvature == k0:
            segs[-1] = Segment(k0, -1, segs[-1].length + h)
        else:
            segs.append(Segment(k0, -1, h, curvature_end=None if k0 == k1 else k1))
    return segs


def reverse_rollout(vehicle: Vehicle, states: np.ndarray, kappa, length: float, step: float, gamma: float,
                    law: ReverseSteering | None = None, *, sharpness: float | None = None,
                    curvature0=0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Reverse ``P`` chains for ``length`` m, each steering its last trailer at a constant curvature.

    Parameters
    ----------
    vehicle : Vehicle
    states : ndarray (P, 3 + n)
        ``x, y, phi_0, theta_1..theta_n`` at the start (m, rad).
    kappa : ndarray (P,)
        The last trailer's wanted path curvature in its direction of travel (1/m, counter-clockwise positive).
    length, step : float
        Arc length of the tractor (m), cut into ``K = ceil(length / step)`` equal steps.
    gamma : float
        Largest |tractor curvature| (1/m).
    law : ReverseSteering, optional
        Default ``ReverseSteering.of(vehicle, gamma)``.
    sharpness : float, optional
        Largest rate of the tractor's curvature (1/m^2, sigma): the law's
        command passes a rate limiter, ``|dk| <= sharpness * h`` per step from
        ``curvature0`` (float or (P,), 1/m), and each step is a clothoid from
        the curvature reached to the next. None: the law's curvature is held
        over each step (an arc).

    Returns
    -------
    tractor : ndarray (P, K + 1, 3)
        The tractor's poses at the nodes.
    joints : ndarray (P, K + 1, n)
        The joint angles at the nodes.
    curvature : ndarray (P, K), or (P, K + 1) with ``sharpness``
        The tractor's constant curvature over each step (the law at the
        step's start); with ``sharpness`` the curvature at every node (step
        ``k`` a clothoid from ``curvature[:, k]`` to ``curvature[:, k + 1]``).
    """
    states = np.asarray(states, float)
    P, n = states.shape[0], vehicle.n_trailers
    K = max(1, math.ceil(length / step - 1e-9))
    h = length / K
    law = law or ReverseSteering.of(vehicle, gamma, sharpness)
    stepper = ReverseStepper(vehicle, P, h)
    tractor = np.empty((P, K + 1, 3))
    joints = np.empty((P, K + 1, n))
    limited = sharpness is not None
    curv = np.empty((P, K + 1 if limited else K))
    tractor[:, 0] = states[:, :3]
    theta = states[:, 3:].copy()
    joints[:, 0] = theta
    kappa = np.broadcast_to(np.asarray(kappa, float), (P,))
    x, y, phi = (tractor[:, 0, i].copy() for i in range(3))
    if limited:
        k_now = np.broadcast_to(np.asarray(curvature0, float), (P,)).copy()
        curv[:, 0] = k_now
    for k in range(K):
        if sharpness is not None:
            k1 = _next_curvature(law.curvature_rate(theta, kappa, k_now), k_now, sharpness, h, law.gamma)
            theta = stepper.joints(theta, k_now, k1)
            x, y, phi = stepper.tractor(x, y, phi, k_now, k1)
            k_now = k1
            curv[:, k + 1] = k1
        else:
            k0 = law.curvature(theta, kappa)
            curv[:, k] = k0
            theta = stepper.joints(theta, k0)
            x, y, phi = stepper.tractor(x, y, phi, k0)
        joints[:, k + 1] = theta
        tractor[:, k + 1, 0], tractor[:, k + 1, 1], tractor[:, k + 1, 2] = x, y, phi
    return tractor, joints, curv


# ------------------------------------------------------------------ following a line


@dataclass(frozen=True, eq=False)
class ReverseLine:
    """A line a unit's axle is to trace in reverse, from ``points[0]`` to ``points[-1]`` (m).

    ``points`` (N, 2), N >= 2, consecutive points distinct.
    """

    points: np.ndarray
    _stations: np.ndarray = field(init=False, repr=False)
    _headings: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        pts = np.asarray(self.points, float)
        d = np.diff(pts, axis=0)
        lengths = np.hypot(d[:, 0], d[:, 1])
        if pts.ndim != 2 or pts.shape[0] < 2 or pts.shape[1] != 2 or not np.all(lengths > 0):
            raise ValueError("a reverse line needs at least two distinct consecutive points (N, 2)")
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "_stations", np.concatenate([[0.0], np.cumsum(lengths)]))
        object.__setattr__(self, "_headings", np.unwrap(np.arctan2(d[:, 1], d[:, 0])))

    @classmethod
    def through(cls, end_x: float, end_y: float, heading: float, length: float) -> ReverseLine:
        """The straight line of ``length`` m that ends at ``(end_x, end_y)`` travelling at ``heading`` (rad)."""
        c, s = math.cos(heading), math.sin(heading)
        return cls(np.array([[end_x - length * c, end_y - length * s], [end_x, end_y]]))

    @property
    def length(self) -> float:
        return float(self._stations[-1])

    def heading_at(self, station):
        """The line's heading (rad) at ``station`` (m), the segment's; the ends extend straight."""
        st = self._stations
        j = np.clip(np.searchsorted(st, station, side="right") - 1, 0, len(st) - 2)
        return self._headings[j]

    def locate(self, p: np.ndarray, lo: float, window: float) -> tuple[float, float, float]:
        """The nearest point of the line to ``p`` (2,) among stations in ``[lo, lo + window]``.

        Returns its station, the signed lateral offset of ``p`` (m, left of the
        travel direction positive) and the line's heading there (rad). Beyond
        the ends the line extends straight.
        """
        st, pts = self._stations, self.points
        j0 = max(0, int(np.searchsorted(st, lo, side="right")) - 1)
        j1 = min(len(pts) - 1, max(j0 + 1, int(np.searchsorted(st, lo + window, side="right"))))
        a, b = pts[j0:j1], pts[j0 + 1:j1 + 1]
        d = b - a
        seg = np.hypot(d[:, 0], d[:, 1])
        t = np.einsum("ij,ij->i", p - a, d) / (seg * seg)
        lo_t = np.zeros_like(t)
        lo_t[0] = -np.inf if j0 == 0 else 0.0
        hi_t = np.ones_like(t)
        hi_t[-1] = np.inf if j1 == len(pts) - 1 else 1.0
        t = np.clip(t, lo_t, hi_t)
        t[0] = max(t[0], (lo - st[j0]) / seg[0]) if j0 > 0 or lo > 0 else t[0]
        foot = a + t[:, None] * d
        k = int(np.argmin(np.hypot(*(foot - p).T)))
        u = d[k] / seg[k]
        r = p - foot[k]
        return float(st[j0 + k] + t[k] * seg[k]), float(u[0] * r[1] - u[1] * r[0]), float(math.atan2(u[1], u[0]))

    def curvature_ahead(self, station: float, span: float) -> float:
        """The line's mean curvature (1/m) over ``[station - span / 2, station + span / 2]``: a smoothed feedforward."""
        h0, h1 = self.heading_at(station - 0.5 * span), self.heading_at(station + 0.5 * span)
        return float(h1 - h0) / span


@dataclass(frozen=True)
class TrackResult:
    """The outcome of :func:`reverse_track`.

    Attributes
    ----------
    curvature : ndarray (K,)
        The tractor's curvature over each step (1/m); the path is K reverse segments of ``step`` m.
    step : float
        The step (m).
    tractor, joints : ndarray (K + 1, 3), (K + 1, n)
        The chain at the nodes (m, rad).
    lateral, heading : ndarray (K + 1,)
        The tracked unit's lateral offset from the line (m, left positive) and
        heading error of its direction of travel (rad) at the nodes.
    station : ndarray (K + 1,)
        The tracked unit's station along the line (m).
    reached : bool
        Whether the stopping unit reached the line's end.
    jackknifed : bool
        Whether a joint passed its limit (the track stops there).
    curvature_end : ndarray (K,) or None
        Under a rate limit (``sharpness``), the curvature at each step's end
        (1/m): step ``k`` is a clothoid from ``curvature[k]`` to
        ``curvature_end[k]``. None: every step is an arc.
    """

    curvature: np.ndarray
    step: float
    tractor: np.ndarray
    joints: np.ndarray
    lateral: np.ndarray
    heading: np.ndarray
    station: np.ndarray
    reached: bool
    jackknifed: bool
    curvature_end: np.ndarray | None = None

    def segments(self) -> list[Segment]:
        """The tractor's reverse segments: arcs of ``step`` m (equal neighbours merged), or a clothoid per step."""
        if self.curvature_end is not None:
            return clothoid_pieces(np.concatenate([self.curvature[:1], self.curvature_end]), self.step)
        segs: list[Segment] = []
        for k0 in self.curvature.tolist():
            if segs and segs[-1].curvature == k0:
                segs[-1] = Segment(k0, -1, segs[-1].length + self.step)
            else:
                segs.append(Segment(k0, -1, self.step))
        return segs


def _unit_pose(lbs, lfs, x, y, phi, theta, unit: int):
    """Axle pose of ``unit`` from the tractor's pose and the joint angles (scalars)."""
    yaw = phi
    for i in range(unit):
        nxt = yaw + theta[i]
        x, y = x - lbs[i] * math.cos(yaw) - lfs[i] * math.cos(nxt), y - lbs[i] * math.sin(yaw) - lfs[i] * math.sin(nxt)
        yaw = nxt
    return x, y, yaw


def reverse_track(vehicle: Vehicle, state, line: ReverseLine, *, gamma: float, step: float, max_length: float,
                  lookahead: float | None = None, stop_unit: int | None = None, stop_at: float | None = None,
                  law: ReverseSteering | None = None, limits=None, sharpness: float | None = None,
                  curvature0: float = 0.0) -> TrackResult:
    """Reverse the chain from ``state`` with its last trailer's axle following ``line``.

    The last trailer is steered onto the line by
    :meth:`ReverseSteering.track_curvature`: the LQR on its lateral and
    heading error and the joints, about the equilibrium for the line's
    curvature averaged over ``lookahead`` m (default 0.75 max(L_nf, 3 m)),
    so that a corner is met smoothly. Each step is a constant-curvature
    tractor segment of ``step`` m, integrated as :func:`reverse_rollout` does;
    with ``sharpness`` (1/m^2) the command passes a rate limiter from
    ``curvature0`` (1/m), ``|dk| <= sharpness * step`` per step, and each
    step is a clothoid (:attr:`TrackResult.curvature_end`).

    It stops when unit ``stop_unit`` (default the last) is ``stop_at`` m
    (default 0) short of the line's end, measured along the line's last
    direction with the chain straight, when a joint passes ``limits`` (rad,
    default the vehicle's joint limits), or after ``max_length`` m.
    """
    n = vehicle.n_trailers
    law = law or ReverseSteering.of(vehicle, gamma, sharpness)
    if sharpness is not None and law.sharpness != sharpness:
        law = ReverseSteering.of(vehicle, law.gamma, sharpness)
    lbs, lfs = [float(v) for v in vehicle.hitch_offsets], [float(v) for v in vehicle.tongues]
    limits = np.asarray(vehicle.joint_limits if limits is None else limits, float)
    span = lookahead or 0.75 * max(lfs[-1], 3.0)
    stop_unit = n if stop_unit is None else int(stop_unit)
    # where the stopping unit's axle is, the chain straight with the last trailer at the line's end
    end = line.points[-1]
    end_heading = float(line.heading_at(line.length))
    ux, uy = math.cos(end_heading), math.sin(end_heading)  # travel
    ahead = float(sum(lbs[i] + lfs[i] for i in range(stop_unit, n))) + (stop_at or 0.0)
    sx, sy = end[0] - ahead * ux, end[1] - ahead * uy
    chain_length = float(sum(lbs) + sum(lfs)) + step
    stepper = ReverseStepper(vehicle, 1, step)
    x, y, phi = (float(v) for v in np.asarray(state, float)[:3])
    theta = np.asarray(state, float)[3:3 + n].copy()
    curv: list[float] = []
    curv_end: list[float] = []
    k_now = float(curvature0)
    tractors, joints, lat, head, stations = [], [], [], [], []
    station = 0.0
    reached = jackknifed = False
    for _ in range(int(max_length / step) + 1):
        px, py, yaw = _unit_pose(lbs, lfs, x, y, phi, theta, n)
        station, e, line_heading = line.locate(np.array([px, py]), max(0.0, station - step), 2.0 * span + 4 * step)
        psi = (yaw + math.pi - line_heading + math.pi) % (2.0 * math.pi) - math.pi
        tractors.append((x, y, phi))
        joints.append(theta.copy())
        lat.append(e)
        head.append(psi)
        stations.append(station)
        qx, qy, _ = (x, y, phi) if stop_unit == 0 else _unit_pose(lbs, lfs, x, y, phi, theta, stop_unit)
        # along the line's last direction, once the last trailer is near the end (a curved line may pass it earlier)
        if station >= line.length - ahead - chain_length and (sx - qx) * ux + (sy - qy) * uy <= 0.5 * step:
            reached = True
            break
        if np.any(np.abs(theta) > limits):
            jackknifed = True
            break
        if sharpness is None:
            k0 = float(law.track_curvature(theta[None], e, psi, line.curvature_ahead(station, span))[0])
            curv.append(k0)
            theta = stepper.joints(theta[None], np.array([k0]))[0]
            xs, ys, ps = stepper.tractor(np.array([x]), np.array([y]), np.array([phi]), np.array([k0]))
        else:
            rate = law.track_rate(theta[None], e, psi, line.curvature_ahead(station, span), np.array([k_now]))
            k1 = float(_next_curvature(rate, np.array([k_now]), sharpness, step, law.gamma)[0])
            curv.append(k_now)
            curv_end.append(k1)
            theta = stepper.joints(theta[None], np.array([k_now]), np.array([k1]))[0]
            xs, ys, ps = stepper.tractor(np.array([x]), np.array([y]), np.array([phi]), np.array([k_now]),
                                         np.array([k1]))
            k_now = k1
        x, y, phi = float(xs[0]), float(ys[0]), float(ps[0])
    return TrackResult(np.array(curv), float(step), np.array(tractors), np.array(joints).reshape(-1, n),
                       np.array(lat), np.array(head), np.array(stations), reached, jackknifed,
                       None if sharpness is None else np.array(curv_end))
