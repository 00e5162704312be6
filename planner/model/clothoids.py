"""Clothoid pieces, CC turns and continuous-curvature Dubins paths (CC-Dubins).

A path of arcs and lines makes the steering jump at every join; a real
steering turns at a finite rate, which bounds the curvature's derivative along
the path, ``|dkappa/ds| <= sigma_max`` (1/m^2). This module builds the pieces
such paths are made of and the forward continuous-curvature steering function
of Fraichard & Scheuer [1]_:

* :class:`ClothoidPiece`: a piece whose curvature moves linearly from
  ``curvature`` to ``curvature_end`` over ``length``, driven forward or in
  reverse with the conventions of :class:`planner.model.path.Segment` (curvature
  positive to the left whichever way the tractor drives; the heading changes
  by ``direction * kappa(s)`` per metre). :func:`clothoid_poses` gives its
  poses in closed form, through the Fresnel integrals.
* :func:`cc_circle` and :func:`cc_turn`: the elementary CC turn of [1]_
  (clothoid up at ``sigma_max``, arc at ``kappa_max``, clothoid down) and its
  CC circle, on which every turn from one start configuration ends.
* :func:`cc_dubins`: the shortest CC-Dubins path between two poses, among the
  words of [1]_ built over CC circles (TST with inner or outer tangents, TTT,
  and the degenerate T and S), with zero curvature at both ends; forward, or
  reverse all the way.
* :func:`cc_reeds_shepp`: CC paths with cusps (zero curvature at each) over
  a subset of the CC-Reeds-Shepp words; HC paths (a curvature jump at a
  cusp) are not here.

Lengths are in metres, angles in radians, curvature in 1/m, sharpness (the
curvature's derivative with respect to arc length) in 1/m^2.

The pose along a clothoid
-------------------------
With ``b = d k0`` and ``a = d sigma / 2`` (``d`` the direction, ``k0`` the
start curvature, ``sigma`` the sharpness), the heading after ``t`` metres is
``theta0 + b t + a t^2`` and the position, as a complex number,

    p(s) = p0 + d exp(i theta0) I(s),    I(s) = int_0^s exp(i (b t + a t^2)) dt.

Completing the square turns ``I`` into Fresnel integrals (as [1]_ writes the
clothoid from zero curvature; ``scipy.special.fresnel`` uses the same
``pi t^2 / 2`` convention and returns ``(S, C)`` in that order):

    I(s) = sqrt(pi / 2a) exp(-i b^2 / 4a) [E(u(s)) - E(u(0))],
    u(t) = sqrt(2a / pi) (t + b / 2a),    E = C + i S        (a > 0),

and ``I(a, b) = conj(I(-a, -b))`` for ``a < 0``. When the sharpness is small
against the start curvature, ``b^2 / 4a`` (the angle the curve turns between
its inflection point and the piece) is huge and the difference of the two
Fresnel values cancels. There :func:`clothoid_poses` uses the series in
``A = a s^2`` around the arc instead, which is exact for an arc or a line
(``A = 0``) and converges fast for small ``A``:

    I(s) = s sum_n (i A)^n / n! M_2n(B),    M_k(B) = int_0^1 x^k exp(i B x) dx,
    B = b s,

with ``M_k`` from its power series for ``|B| <= 1`` and from the recurrence
``M_k = (exp(iB) - k M_(k-1)) / (iB)`` otherwise (its error grows only in the
terms the factor ``A^n / n!`` makes negligible). The series takes ``|A| <= 1``
at once; a longer piece of such a low sharpness is summed in chunks that are.

References
----------
.. [1] T. Fraichard and A. Scheuer, "From Reeds and Shepp's to
   continuous-curvature paths", IEEE Transactions on Robotics 20(6),
   pp. 1025-1035, 2004.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.special import fresnel

from planner.core.budget import checkpoint
from planner.core.validate import LIMITS, real
from planner.errors import ConfigError, PathError

from .fresnel import clothoid_poses
from .path import Pose, Segment, TractorPath, arc_pose, wrap_angle

__all__ = [
    "ClothoidPiece",
    "clothoid_poses",
    "CCCircle",
    "cc_circle",
    "cc_turn",
    "CCPath",
    "cc_dubins",
    "cc_reeds_shepp",
    "CLOSURE_TOLERANCE",
    "FIT_TOLERANCE",
    "rate_limited",
    "continuous_path",
    "profile_fit",
    "FIT_METHODS",
    "PROFILE_ROUGHNESS",
]

#: Largest position (m) and heading (rad) miss at the goal a returned CC path may have; a word whose
#: pieces, integrated, end further away is not returned.
CLOSURE_TOLERANCE = 1e-9

# Deflections (rad) within this of 2 pi are taken as no deflection: they are rounding of a zero.
_DEFLECTION_ZERO = 1e-12


# ------------------------------------------------------------------ clothoid geometry


@dataclass(frozen=True)
class ClothoidPiece:
    """A piece of tractor path whose curvature changes linearly with arc length.

    The continuous-curvature counterpart of :class:`planner.model.path.Segment`
    (same conventions); ``curvature == curvature_end`` is an arc or a line.

    Attributes
    ----------
    curvature : float
        Curvature at the start (1/m), positive to the left whichever way the
        tractor drives.
    curvature_end : float
        Curvature at the end (1/m).
    direction : int
        +1 forward, -1 reverse.
    length : float
        Arc length (m), >= 0.
    """

    curvature: float
    curvature_end: float
    direction: int
    length: float

    def __post_init__(self) -> None:
        for name in ("curvature", "curvature_end"):
            object.__setattr__(self, name, real(getattr(self, name), f"piece.{name}", PathError,
                                                low=-LIMITS.max_curvature, high=LIMITS.max_curvature,
                                                unit="1/m"))
        if self.direction not in (1, -1) or isinstance(self.direction, bool):
            raise PathError("piece.direction", self.direction, "must be 1 or -1")
        object.__setattr__(self, "direction", int(self.direction))
        object.__setattr__(self, "length", real(self.length, "piece.length", PathError, low=0.0,
                                                high=LIMITS.max_path_length, unit="m"))

    @property
    def sharpness(self) -> float:
        """dkappa/ds (1/m^2) along the piece; 0 for an arc, a line or an empty piece."""
        return (self.curvature_end - self.curvature) / self.length if self.length > 0 else 0.0

    def poses(self, start: ArrayLike, s: ArrayLike) -> np.ndarray:
        """Poses (N, 3) at arc lengths ``s`` (m) from ``start`` (x, y, yaw); see :func:`clothoid_poses`."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        return clothoid_poses(np.asarray(start, dtype=float)[None, :], self.curvature, self.curvature_end,
                              self.direction, self.length, s)

    def end_pose(self, start: ArrayLike) -> np.ndarray:
        """The pose (3,) at the end of the piece driven from ``start``."""
        return self.poses(start, [self.length])[0]


def _piece(curvature: float, curvature_end: float, length: float, direction: int = 1) -> ClothoidPiece:
    """A piece from values this module computed (finite and in range by construction).

    It skips :class:`ClothoidPiece`'s validation, which would cost more than
    the geometry of a whole CC-Dubins query.
    """
    piece = object.__new__(ClothoidPiece)
    for name, value in (("curvature", curvature), ("curvature_end", curvature_end), ("direction", direction),
                        ("length", length)):
        object.__setattr__(piece, name, value)
    return piece


def _chain_starts(start: np.ndarray, pieces: Sequence[ClothoidPiece]) -> np.ndarray:
    """Start pose of every piece and the end pose, shape (M + 1, 3): all pieces in one Fresnel call."""
    if not pieces:
        return start[None, :].copy()
    k0 = np.array([p.curvature for p in pieces])
    k1 = np.array([p.curvature_end for p in pieces])
    d = np.array([float(p.direction) for p in pieces])
    length = np.array([p.length for p in pieces])
    local = clothoid_poses(np.zeros((len(pieces), 3)), k0, k1, d, length, length)  # each from the origin
    out = np.empty((len(pieces) + 1, 3))
    out[0] = start
    x, y, yaw = (float(v) for v in start)
    for k, (dx, dy, dyaw) in enumerate(local.tolist()):
        c, s = math.cos(yaw), math.sin(yaw)
        x, y, yaw = x + c * dx - s * dy, y + s * dx + c * dy, yaw + dyaw
        out[k + 1] = (x, y, yaw)
    return out


# ------------------------------------------------------------------------- CC turns


def _d1(half_deflection: float) -> float:
    """``cos(a) C(sqrt(2a/pi)) + sin(a) S(sqrt(2a/pi))``: the chord of two unit-sharpness clothoids.

    A clothoid from zero curvature at sharpness ``sigma`` that turns by ``a``
    ends at ``sqrt(pi / sigma) (C, S)``; its component along the chord of a
    symmetric pair (heading ``a``) is ``sqrt(pi / sigma) D1(a)``, so the pair
    spans ``2 sqrt(pi / sigma) D1(a)``.
    """
    s_f, c_f = fresnel(math.sqrt(2.0 * half_deflection / math.pi))
    return math.cos(half_deflection) * float(c_f) + math.sin(half_deflection) * float(s_f)


@dataclass(frozen=True)
class CCCircle:
    """The CC circle of a left forward turn from the origin, heading 0 (after [1]_).

    Every elementary CC turn of that start ends on this circle, heading at
    the angle ``mu`` outward from its tangent; the start itself lies on it,
    heading ``mu`` inward. A right turn is the mirror image (``y -> -y``).

    Attributes
    ----------
    kappa_max : float
        Curvature of the turns' arcs (1/m).
    sigma_max : float
        Sharpness of the turns' clothoids (1/m^2).
    center_x, center_y : float
        Centre Omega (m): the centre of the arc at ``kappa_max`` that follows
        the clothoid from the start, as [1]_ defines it.
    radius : float
        r_Omega = |Omega| (m).
    mu : float
        Angle (rad) between the start heading and the circle's tangent there,
        ``atan(center_x / center_y)``.
    deflection_min : float
        ``kappa_max^2 / sigma_max`` (rad): the deflection of two clothoids
        meeting at ``kappa_max``; smaller deflections need a lower sharpness.
    """

    kappa_max: float
    sigma_max: float
    center_x: float
    center_y: float
    radius: float
    mu: float
    deflection_min: float

    @property
    def clothoid_length(self) -> float:
        """Length (m) of the clothoid from 0 to ``kappa_max`` at ``sigma_max``."""
        return self.kappa_max / self.sigma_max


def _check_limits(kappa_max: float, sigma_max: float) -> tuple[float, float]:
    kappa = real(kappa_max, "kappa_max", ConfigError, low=0.0, low_open=True, high=LIMITS.max_curvature,
                 unit="1/m")
    sigma = real(sigma_max, "sigma_max", ConfigError, low=0.0, low_open=True, unit="1/m^2")
    return kappa, sigma


@functools.lru_cache(maxsize=64)
def _cached_circle(kappa: float, sigma: float) -> CCCircle:
    """:func:`cc_circle` of checked limits; a planner asks for the same few again and again."""
    return cc_circle(kappa, sigma)


def cc_circle(kappa_max: float, sigma_max: float) -> CCCircle:
    """The CC circle of turns at curvature ``kappa_max`` and sharpness ``sigma_max``.

    Parameters
    ----------
    kappa_max : float
        Largest curvature (1/m), > 0.
    sigma_max : float
        Largest sharpness |dkappa/ds| (1/m^2), > 0.

    Returns
    -------
    CCCircle

    Raises
    ------
    ConfigError
        Naming ``kappa_max`` or ``sigma_max`` when it is not a positive number.

    Examples
    --------
    A fast steering makes the CC circle the turning circle:

    >>> c = cc_circle(0.5, 1e6)
    >>> round(c.radius, 4), round(c.mu, 4)
    (2.0, 0.0)
    """
    kappa, sigma = _check_limits(kappa_max, sigma_max)
    # end of the clothoid from 0 to kappa (the note's Fresnel form), then the arc's centre from there
    scale = math.sqrt(math.pi / sigma)
    s_f, c_f = fresnel(kappa / math.sqrt(math.pi * sigma))
    x_i, y_i, yaw_i = scale * float(c_f), scale * float(s_f), 0.5 * kappa * kappa / sigma
    cx = x_i - math.sin(yaw_i) / kappa
    cy = y_i + math.cos(yaw_i) / kappa
    return CCCircle(kappa_max=kappa, sigma_max=sigma, center_x=cx, center_y=cy, radius=math.hypot(cx, cy),
                    mu=math.atan2(cx, cy), deflection_min=kappa * kappa / sigma)


def _extra_turns(circle: CCCircle, delta: float) -> float:
    """Whole turns (rad) to add to ``delta`` so that a regular turn (two clothoids at ``sigma_max``) fits."""
    return 2.0 * math.pi * max(1, math.ceil((circle.deflection_min - delta) / (2.0 * math.pi)))


def cc_turn(circle: CCCircle, deflection: float, turn: int = 1) -> tuple[ClothoidPiece, ...]:
    """The elementary CC turn of a deflection on ``circle``'s turns ([1]_), forward.

    * ``deflection >= deflection_min``: a clothoid from 0 to ``kappa_max`` at
      ``sigma_max``, an arc at ``kappa_max`` of the remaining deflection, and
      a clothoid back to 0.
    * ``0 < deflection < deflection_min``: two symmetric clothoids meeting at
      the peak curvature ``sqrt(deflection sigma0) < kappa_max``, at the lower
      sharpness ``sigma0 = 4 pi D1(deflection / 2)^2 / d^2`` that makes the
      turn end on the CC circle, ``d = 2 r_Omega sin(mu + deflection / 2)``
      being the chord the circle sets (the elementary path [1]_ takes from
      Scheuer and Fraichard's earlier work). Where no such sharpness is at most ``sigma_max`` (a deflection
      beyond the elementary paths' reach, ``D1 <= 0``) the turn goes round
      once more, or as often as a regular turn needs, at ``deflection + 2 pi k``
      (the same end pose).
    * ``deflection = 0``: the straight chord of the circle, ``2 r_Omega sin(mu)``.

    Every turn from the same start ends on the same CC circle, heading
    ``mu`` outward from its tangent, with zero curvature.

    Parameters
    ----------
    circle : CCCircle
        From :func:`cc_circle`.
    deflection : float
        Heading change (rad), in ``[0, 2 pi]``.
    turn : int
        +1 a left turn, -1 a right turn (the curvatures change sign).

    Returns
    -------
    tuple of ClothoidPiece
        Forward pieces of positive length; empty never (``deflection = 0`` is
        one straight piece).

    Raises
    ------
    ConfigError
        Naming ``deflection`` or ``turn`` when out of range.
    """
    delta = real(deflection, "deflection", ConfigError, low=0.0, high=2.0 * math.pi, unit="rad")
    if turn not in (1, -1) or isinstance(turn, bool):
        raise ConfigError("turn", turn, "must be 1 (left) or -1 (right)")
    if not isinstance(circle, CCCircle):
        raise ConfigError("circle", circle, "must be a CCCircle from cc_circle()")
    # validated copies: a hand-made CCCircle is not checked, its pieces are
    return tuple(ClothoidPiece(p.curvature, p.curvature_end, p.direction, p.length)
                 for p in _turn_pieces(circle, delta, turn))


def _turn_pieces(circle: CCCircle, delta: float, turn: int) -> tuple[ClothoidPiece, ...]:
    """:func:`cc_turn` without its checks, for ``delta >= 0`` and ``turn`` +-1."""
    kappa, sigma = circle.kappa_max, circle.sigma_max
    if delta <= 1e-14:  # the heading error of a straight in its place is below the closure tolerance
        return (_piece(0.0, 0.0, 2.0 * circle.radius * math.sin(circle.mu)),)
    if delta < circle.deflection_min:
        chord = 2.0 * circle.radius * math.sin(circle.mu + 0.5 * delta)
        d1 = _d1(0.5 * delta)
        sigma0 = 4.0 * math.pi * d1 * d1 / (chord * chord) if chord > 0 and d1 > 0 else math.inf
        if sigma0 <= sigma:
            half = math.sqrt(delta / sigma0)
            peak = turn * math.sqrt(delta * sigma0)
            return (_piece(0.0, peak, half), _piece(peak, 0.0, half))
        delta += _extra_turns(circle, delta)
    rise = kappa / sigma
    arc = (delta - circle.deflection_min) / kappa
    peak = turn * kappa
    pieces = (_piece(0.0, peak, rise), _piece(peak, peak, arc), _piece(peak, 0.0, rise))
    return tuple(p for p in pieces if p.length > 0.0)


# ------------------------------------------------------------------------- CC-Dubins


@dataclass(frozen=True)
class CCPath:
    """A continuous-curvature path: a start pose and clothoid pieces.

    Attributes
    ----------
    start : Pose
        Start pose.
    pieces : tuple of ClothoidPiece
        Consecutive pieces; each starts at the curvature the previous one
        ends with.
    word : str
        The CC-Dubins word it was built as, one letter a turn or straight
        (``"LSR"``, ``"RLR"``, ``"L"``; ``""`` for the empty path).
    """

    start: Pose
    pieces: tuple[ClothoidPiece, ...]
    word: str

    @property
    def length(self) -> float:
        """Total arc length (m)."""
        return float(sum(p.length for p in self.pieces))

    def piece_starts(self) -> np.ndarray:
        """Start pose of every piece, then the end pose: shape (M + 1, 3)."""
        return _chain_starts(self.start.as_array(), self.pieces)

    def end_pose(self) -> np.ndarray:
        """The pose (3,) the pieces end at, integrated in closed form."""
        return self.piece_starts()[-1]

    def sample(self, s: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Poses and curvature at arc lengths ``s`` (m) from the start.

        Parameters
        ----------
        s : array_like, shape (N,)
            Arc lengths in ``[0, length]``.

        Returns
        -------
        poses : ndarray, shape (N, 3)
            ``x, y, yaw`` (m, m, rad; yaw not wrapped).
        curvature : ndarray, shape (N,)
            Curvature (1/m); continuous along the path, so a join gives the
            same value from either side.

        Raises
        ------
        PathError
            Naming ``s`` when a value lies outside ``[0, length]``.
        """
        s = np.atleast_1d(np.asarray(s, dtype=float))
        total = self.length
        if s.size and not (np.all(np.isfinite(s)) and s.min() >= 0.0 and s.max() <= total * (1 + 1e-12)):
            raise PathError("s", s.tolist(), f"arc lengths must lie in [0, {total:g}] m")
        if not self.pieces:
            return np.repeat(self.start.as_array()[None, :], s.size, axis=0), np.zeros(s.size)
        lengths = np.array([p.length for p in self.pieces])
        offsets = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
        index = np.clip(np.searchsorted(offsets, s, side="right") - 1, 0, len(self.pieces) - 1)
        u = np.clip(s - offsets[index], 0.0, lengths[index])
        k0 = np.array([p.curvature for p in self.pieces])[index]
        k1 = np.array([p.curvature_end for p in self.pieces])[index]
        d = np.array([float(p.direction) for p in self.pieces])[index]
        starts = self.piece_starts()[:-1][index]
        poses = clothoid_poses(starts, k0, k1, d, lengths[index], u)
        with np.errstate(divide="ignore", invalid="ignore"):
            curvature = np.where(lengths[index] > 0, k0 + (k1 - k0) * u / lengths[index], k0)
        return poses, curvature


def _as_pose(value: Pose | Sequence[float], field: str) -> Pose:
    if isinstance(value, Pose):
        return value
    try:
        x, y, yaw = value
    except (TypeError, ValueError):
        raise PathError(field, value, "must be a Pose or (x, y, yaw)") from None
    return Pose(x, y, yaw)


def _deflection(change: float, turn: int) -> float:
    """Heading change of a turn in direction ``turn`` in ``[0, 2 pi)``; rounding of a zero gives 0."""
    delta = (turn * change) % (2.0 * math.pi)
    return 0.0 if delta > 2.0 * math.pi - _DEFLECTION_ZERO else delta


def _cc_turn_length(circle: CCCircle, delta: float) -> float:
    """Length (m) of :func:`cc_turn` (``delta`` in ``[0, 2 pi)``), without building its pieces."""
    if delta <= 1e-14:
        return 2.0 * circle.radius * math.sin(circle.mu)
    if delta < circle.deflection_min:
        chord = 2.0 * circle.radius * math.sin(circle.mu + 0.5 * delta)
        d1 = _d1(0.5 * delta)
        sigma0 = 4.0 * math.pi * d1 * d1 / (chord * chord) if chord > 0 and d1 > 0 else math.inf
        if sigma0 <= circle.sigma_max:
            return 2.0 * math.sqrt(delta / sigma0)
        delta += _extra_turns(circle, delta)
    return 2.0 * circle.kappa_max / circle.sigma_max + (delta - circle.deflection_min) / circle.kappa_max


@dataclass(frozen=True)
class _Word:
    """A candidate: its length and how to build it (turns as (turn, deflection), straights as (0, length))."""

    length: float
    word: str
    parts: tuple[tuple[int, float], ...]


def _words(start: Pose, goal: Pose, circle: CCCircle) -> list[_Word]:
    """Every CC-Dubins word between ``start`` and ``goal`` that exists, with its length ([1]_)."""
    r, mu = circle.radius, circle.mu
    ox, oy = circle.center_x, circle.center_y  # = r sin(mu), r cos(mu)
    cs, ss = math.cos(start.yaw), math.sin(start.yaw)
    cg, sg = math.cos(goal.yaw), math.sin(goal.yaw)
    letter = {1: "L", -1: "R"}
    words: list[_Word] = []
    tol = CLOSURE_TOLERANCE
    # S: the goal straight ahead on the start's heading. Closer than 4 r sin(mu) the start's and the goal's
    # CC circles overlap and no TST word reaches it, so it needs a word of its own.
    ahead = cs * (goal.x - start.x) + ss * (goal.y - start.y)
    aside = -ss * (goal.x - start.x) + cs * (goal.y - start.y)
    if ahead > 0.0 and abs(aside) <= tol and abs(wrap_angle(goal.yaw - start.yaw)) <= tol:
        words.append(_Word(ahead, "S", ((0, ahead),)))

    def add(name: str, parts: list[tuple[int, float]]) -> None:
        length = sum(_cc_turn_length(circle, value) if turn else value for turn, value in parts)
        if math.isfinite(length):
            words.append(_Word(length, name, tuple(parts)))

    for t1 in (1, -1):
        # centre of the start's CC circle (start enters it) and of the goal's (goal leaves it)
        x1, y1 = start.x + cs * ox - ss * t1 * oy, start.y + ss * ox + cs * t1 * oy
        for t2 in (1, -1):
            x2, y2 = goal.x - cg * ox - sg * t2 * oy, goal.y - sg * ox + cg * t2 * oy
            dist = math.hypot(x2 - x1, y2 - y1)
            psi = math.atan2(y2 - y1, x2 - x1) if dist > 0 else start.yaw
            l1, l2 = letter[t1], letter[t2]
            if t1 == t2:
                if dist <= tol:  # T: the goal lies on the start's CC circle
                    add(l1, [(t1, _deflection(goal.yaw - start.yaw, t1))])
                if dist >= 2.0 * r * math.sin(mu) - tol:  # TeST: outer tangent, parallel to the centres
                    straight = max(0.0, dist - 2.0 * r * math.sin(mu))
                    add(f"{l1}S{l2}", [(t1, _deflection(psi - start.yaw, t1)), (0, straight),
                                       (t2, _deflection(goal.yaw - psi, t2))])
                if dist <= 4.0 * r + tol:  # TTT: a middle circle of the other hand touching both
                    height = math.sqrt(max(0.0, 4.0 * r * r - 0.25 * dist * dist))
                    for side in (1, -1):
                        xm = x1 + 0.5 * (x2 - x1) - side * height * math.sin(psi)
                        ym = y1 + 0.5 * (y2 - y1) + side * height * math.cos(psi)
                        # heading at the tangent points, mu off the common tangent
                        th1 = math.atan2(ym - y1, xm - x1) + t1 * (0.5 * math.pi - mu)
                        th2 = math.atan2(y2 - ym, x2 - xm) - t1 * (0.5 * math.pi - mu)
                        add(f"{l1}{letter[-t1]}{l2}",
                            [(t1, _deflection(th1 - start.yaw, t1)), (-t1, _deflection(th2 - th1, -t1)),
                             (t2, _deflection(goal.yaw - th2, t2))])
            elif dist >= 2.0 * r - tol:  # TiST: inner tangent (straight length 0 is the TT word)
                ratio = min(1.0, 2.0 * r * math.cos(mu) / dist)
                theta = psi + t1 * math.asin(ratio)
                straight = max(0.0, math.sqrt(max(0.0, dist * dist - 4.0 * r * r * math.cos(mu) ** 2))
                               - 2.0 * r * math.sin(mu))
                add(f"{l1}S{l2}", [(t1, _deflection(theta - start.yaw, t1)), (0, straight),
                                   (t2, _deflection(goal.yaw - theta, t2))])
    return words


def _build(circle: CCCircle, parts: Sequence[tuple[int, float]]) -> tuple[ClothoidPiece, ...]:
    pieces: list[ClothoidPiece] = []
    for turn, value in parts:
        if turn:
            pieces.extend(_turn_pieces(circle, value, turn))
        elif value > 0.0:
            pieces.append(_piece(0.0, 0.0, value))
    # a straight after a turn's straight chord, or two of them, is one straight
    merged: list[ClothoidPiece] = []
    for p in pieces:
        if merged and p.curvature == p.curvature_end == merged[-1].curvature == merged[-1].curvature_end == 0.0:
            merged[-1] = _piece(0.0, 0.0, merged[-1].length + p.length)
        else:
            merged.append(p)
    return tuple(merged)


def _closes(path: CCPath, goal: Pose) -> bool:
    end = path.end_pose()
    return (math.hypot(end[0] - goal.x, end[1] - goal.y) <= CLOSURE_TOLERANCE
            and abs(wrap_angle(float(end[2]) - goal.yaw)) <= CLOSURE_TOLERANCE)


def cc_dubins(start: Pose | Sequence[float], goal: Pose | Sequence[float], kappa_max: float,
              sigma_max: float, direction: int = 1) -> CCPath | None:
    """The shortest CC-Dubins path from ``start`` to ``goal``, all forward or all reverse ([1]_).

    The words are Dubins' built over CC circles: a CC turn on the start's
    circle (left or right), a straight on a tangent between CC circles (outer
    for turns of one hand, inner for opposite hands) or a CC turn on a middle
    circle touching both, and a CC turn on the goal's circle; plus a single
    turn when the goal lies on a start circle and a straight when it lies
    straight ahead. The set is that of the paper and of ``steering_functions``'
    CC00-Dubins; it is not optimal: a goal a little ahead and aside (closer
    than about ``4 r_Omega sin(mu)``) gets a loop, because a TST word needs
    the CC circles at least ``2 r_Omega sin(mu)`` (one hand) or ``2 r_Omega``
    (opposite hands) apart. Every piece starts and ends at
    zero curvature or at ``+-kappa_max``, so the curvature is continuous,
    ``|kappa| <= kappa_max`` and ``|dkappa/ds| <= sigma_max`` by
    construction, and it is zero at both ends. Each candidate is integrated
    piece by piece before it is returned: one that misses the goal by more
    than :data:`CLOSURE_TOLERANCE` (m, rad) is discarded for the next
    shortest.

    Reversing all the way (``direction = -1``) is the forward path from
    ``goal`` to ``start`` driven back: its pieces in the opposite order, each
    from its end curvature to its start curvature (a curve retraced in reverse
    keeps the sign of its curvature), and the word read backwards.

    Parameters
    ----------
    start, goal : Pose or (x, y, yaw)
        Poses (m, m, rad).
    kappa_max : float
        Largest curvature (1/m), > 0.
    sigma_max : float
        Largest sharpness |dkappa/ds| (1/m^2), > 0.
    direction : int
        +1 forward (the default), -1 reverse.

    Returns
    -------
    CCPath or None
        ``None`` when no candidate closes within :data:`CLOSURE_TOLERANCE`
        (numerically degenerate geometry; every word's turns exist for any
        positive limits).

    Raises
    ------
    ConfigError
        Naming ``kappa_max``, ``sigma_max`` or ``direction`` when out of range.
    PathError
        Naming ``start`` or ``goal`` when not a pose.

    Examples
    --------
    >>> p = cc_dubins((0, 0, 0), (12, 8, math.pi / 2), 0.4, 0.1)
    >>> p.word, round(p.length, 3), p.pieces[0].curvature, p.pieces[-1].curvature_end
    ('LRL', 15.991, 0.0, 0.0)
    >>> cc_dubins((0, 0, 0), (10, 0, 0), 0.4, 0.1).word
    'S'
    """
    start, goal = _as_pose(start, "start"), _as_pose(goal, "goal")
    circle = _cached_circle(*_check_limits(kappa_max, sigma_max))
    if direction not in (1, -1) or isinstance(direction, bool):
        raise ConfigError("direction", direction, "must be 1 (forward) or -1 (reverse)")
    if math.hypot(goal.x - start.x, goal.y - start.y) <= CLOSURE_TOLERANCE and \
            abs(wrap_angle(goal.yaw - start.yaw)) <= CLOSURE_TOLERANCE:
        return CCPath(start, (), "")
    origin, target = (start, goal) if direction == 1 else (goal, start)
    for word in sorted(_words(origin, target, circle), key=lambda w: w.length):
        pieces = _build(circle, word.parts)
        if direction == 1:
            path = CCPath(start, pieces, word.word)
        else:
            path = CCPath(start, tuple(_retraced(p) for p in reversed(pieces)), word.word[::-1])
        if _closes(path, goal):
            return path
    return None


def _retraced(piece: ClothoidPiece) -> ClothoidPiece:
    """``piece`` driven back from its end to its start (the same curve, the other direction)."""
    return _piece(piece.curvature_end, piece.curvature, piece.length, -piece.direction)


# ------------------------------------------------------ CC-Reeds-Shepp (with cusps, a subset)


@dataclass(frozen=True)
class _Circle:
    """A CC circle of a path: centre (m), hand (+1 left, -1 right) and driving direction (+1 / -1)."""

    x: float
    y: float
    hand: int
    direction: int


def _offset(circle_radius: tuple[float, float], hand: int, direction: int, leaving: bool) -> tuple[float, float]:
    """Centre of a CC circle in the frame of a configuration on it, entering or leaving it.

    A forward left turn from the origin has its centre at ``(r sin mu, r cos mu)``; the turn's end leaves the
    circle with the centre at ``(-r sin mu, r cos mu)`` in its own frame. A right turn mirrors ``y``; a
    reverse turn of the same curvature is the mirror in ``x`` (a curve retraced backwards).
    """
    ox, oy = circle_radius
    sx = -direction if leaving else direction
    return sx * ox, hand * oy


def _centre(pose: Pose, offsets: tuple[float, float]) -> tuple[float, float]:
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    return pose.x + c * offsets[0] - s * offsets[1], pose.y + s * offsets[0] + c * offsets[1]


def _link(c1: _Circle, c2: _Circle, leave: tuple[float, float], enter: tuple[float, float],
          straight: float) -> tuple[float, float, float]:
    """The configuration (x, y, heading) where a path leaves ``c1`` towards ``c2``.

    ``leave`` and ``enter`` are the centres' offsets in the frames of the
    configurations that leave ``c1`` and enter ``c2``; ``straight`` is the
    signed length driven between them (0 when the circles touch, at a tangent
    point or a cusp). The centres satisfy ``c2 - c1 = R(theta) (enter - leave
    + (straight, 0))``, which gives the heading theta.
    """
    vx, vy = enter[0] - leave[0] + straight, enter[1] - leave[1]
    theta = math.atan2(c2.y - c1.y, c2.x - c1.x) - math.atan2(vy, vx)
    c, s = math.cos(theta), math.sin(theta)
    return c1.x - (c * leave[0] - s * leave[1]), c1.y - (s * leave[0] + c * leave[1]), theta


@dataclass(frozen=True)
class _RSWord:
    """A CC-Reeds-Shepp candidate: turns ``(hand, direction, deflection)``, straights ``(0, d, signed l)``."""

    length: float
    word: str
    parts: tuple[tuple[int, int, float], ...]


def _rs_words(start: Pose, goal: Pose, circle: CCCircle) -> list[_RSWord]:
    """CC-Reeds-Shepp candidates: T, TST with a cusp or none at either end of the straight, and
    T T T with a cusp or none at either join, T T T T with two middle circles (CC paths: zero curvature at
    every cusp)."""
    r_sc = (circle.center_x, circle.center_y)
    tol = CLOSURE_TOLERANCE
    words: list[_RSWord] = []
    letter = {1: "L", -1: "R"}
    sign = {1: "+", -1: "-"}

    def turn_word(c: _Circle) -> str:
        return letter[c.hand] + sign[c.direction]

    def add(name: str, parts: list[tuple[int, int, float]]) -> None:
        length = 0.0
        for hand, _, value in parts:
            length += _cc_turn_length(circle, value) if hand else abs(value)
        if math.isfinite(length):
            words.append(_RSWord(length, name, tuple(parts)))

    def deflection(c: _Circle, heading_in: float, heading_out: float) -> float:
        return _deflection(heading_out - heading_in, c.hand * c.direction)

    # S: the goal straight ahead or behind
    cs, ss = math.cos(start.yaw), math.sin(start.yaw)
    along = cs * (goal.x - start.x) + ss * (goal.y - start.y)
    aside = -ss * (goal.x - start.x) + cs * (goal.y - start.y)
    if along != 0.0 and abs(aside) <= tol and abs(wrap_angle(goal.yaw - start.yaw)) <= tol:
        add("S" + sign[1 if along > 0 else -1], [(0, 1 if along > 0 else -1, along)])

    for d1 in (1, -1):
        for t1 in (1, -1):
            c1 = _Circle(*_centre(start, _offset(r_sc, t1, d1, leaving=False)), t1, d1)
            for d2 in (1, -1):
                for t2 in (1, -1):
                    c2 = _Circle(*_centre(goal, _offset(r_sc, t2, d2, leaving=True)), t2, d2)
                    dist = math.hypot(c2.x - c1.x, c2.y - c1.y)
                    if (t1, d1) == (t2, d2) and dist <= tol:  # T
                        add(turn_word(c1), [(t1, d1, deflection(c1, start.yaw, goal.yaw))])
                    leave = _offset(r_sc, t1, d1, leaving=True)
                    enter = _offset(r_sc, t2, d2, leaving=False)
                    vx, vy = enter[0] - leave[0], enter[1] - leave[1]
                    # T S T, the straight driven either way: |(vx + ds l, vy)| = dist
                    if dist * dist >= vy * vy - tol:
                        root = math.sqrt(max(0.0, dist * dist - vy * vy))
                        for ds in (1, -1):
                            for branch in (root, -root):
                                length = ds * (branch - vx)
                                if length < -tol:
                                    continue
                                length = max(0.0, length)
                                x1, y1, th = _link(c1, c2, leave, enter, ds * length)
                                name = f"{turn_word(c1)}S{sign[ds]}{turn_word(c2)}"
                                add(name, [(t1, d1, deflection(c1, start.yaw, th)), (0, ds, ds * length),
                                           (t2, d2, deflection(c2, th, goal.yaw))])
                    if t2 != t1:
                        _four_circle_words(c1, c2, dist, r_sc, start, goal, add, turn_word, deflection)
                        continue
                    # T T T: a middle circle of the other hand touching both, each join a tangent point
                    # (same direction) or a cusp (the direction changes)
                    tm = -t1
                    for dm in (1, -1):
                        leave1, enter1 = _offset(r_sc, t1, d1, True), _offset(r_sc, tm, dm, False)
                        leave2, enter2 = _offset(r_sc, tm, dm, True), _offset(r_sc, t2, d2, False)
                        a = math.hypot(enter1[0] - leave1[0], enter1[1] - leave1[1])
                        b = math.hypot(enter2[0] - leave2[0], enter2[1] - leave2[1])
                        if dist <= tol or dist > a + b + tol or dist < abs(a - b) - tol:
                            continue
                        along_m = (dist * dist + a * a - b * b) / (2.0 * dist)
                        height = math.sqrt(max(0.0, a * a - along_m * along_m))
                        ux, uy = (c2.x - c1.x) / dist, (c2.y - c1.y) / dist
                        for side in (1, -1):
                            cm = _Circle(c1.x + along_m * ux - side * height * uy,
                                         c1.y + along_m * uy + side * height * ux, tm, dm)
                            _, _, th1 = _link(c1, cm, leave1, enter1, 0.0)
                            _, _, th2 = _link(cm, c2, leave2, enter2, 0.0)
                            add(turn_word(c1) + turn_word(cm) + turn_word(c2),
                                [(t1, d1, deflection(c1, start.yaw, th1)), (tm, dm, deflection(cm, th1, th2)),
                                 (t2, d2, deflection(c2, th2, goal.yaw))])
    return words


def _four_circle_words(c1: _Circle, c4: _Circle, dist: float, r_sc: tuple[float, float], start: Pose, goal: Pose,
                       add, turn_word, deflection) -> None:
    """T T T T words (Reeds-Shepp's CC|CC and C|CC|C): two middle circles, hands alternating.

    The four centres form an isosceles trapezoid: the middle circles' centres
    on a parallel to ``c1 c4``, centred on it, so the first and the last joins
    are of one kind (both tangent points or both cusps) and the middle join of
    the other or the same. That fixes the one free parameter the way
    Reeds-Shepp's equal middle arcs do; other placements are not tried.
    """
    if dist <= CLOSURE_TOLERANCE:
        return
    ux, uy = (c4.x - c1.x) / dist, (c4.y - c1.y) / dist
    t1 = c1.hand
    for da in (1, -1):
        for db in (1, -1):
            offsets = [(_offset(r_sc, t1, c1.direction, True), _offset(r_sc, -t1, da, False)),
                       (_offset(r_sc, -t1, da, True), _offset(r_sc, t1, db, False)),
                       (_offset(r_sc, t1, db, True), _offset(r_sc, c4.hand, c4.direction, False))]
            leg1, middle, leg2 = (math.hypot(e[0] - lv[0], e[1] - lv[1]) for lv, e in offsets)
            if abs(leg1 - leg2) > 1e-12 or (da == c1.direction and db == da and c4.direction == db):
                continue  # not symmetric, or all one direction (never shorter than a TST or TTT word)
            along = 0.5 * (dist - middle)
            if along * along > leg1 * leg1 + CLOSURE_TOLERANCE:
                continue
            height = math.sqrt(max(0.0, leg1 * leg1 - along * along))
            for side in (1, -1):
                bx, by = c1.x + along * ux - side * height * uy, c1.y + along * uy + side * height * ux
                c2 = _Circle(bx, by, -t1, da)
                c3 = _Circle(bx + middle * ux, by + middle * uy, t1, db)
                th = [_link(a, b, lv, e, 0.0)[2] for (a, b), (lv, e) in zip(((c1, c2), (c2, c3), (c3, c4)), offsets)]
                add(turn_word(c1) + turn_word(c2) + turn_word(c3) + turn_word(c4),
                    [(t1, c1.direction, deflection(c1, start.yaw, th[0])), (-t1, da, deflection(c2, th[0], th[1])),
                     (t1, db, deflection(c3, th[1], th[2])), (c4.hand, c4.direction, deflection(c4, th[2], goal.yaw))])


def _rs_build(circle: CCCircle, parts: Sequence[tuple[int, int, float]]) -> tuple[ClothoidPiece, ...]:
    """Pieces of a CC-Reeds-Shepp word: turns ``(hand, direction, deflection)``, straights ``(0, d, signed l)``."""
    pieces: list[ClothoidPiece] = []
    for hand, direction, value in parts:
        if hand:
            # the same turn driven in reverse is its mirror in x: the same pieces, direction -1
            pieces.extend(_piece(p.curvature, p.curvature_end, p.length, direction)
                          for p in _turn_pieces(circle, value, hand))
        elif value != 0.0:
            pieces.append(_piece(0.0, 0.0, abs(value), direction))
    merged: list[ClothoidPiece] = []
    for p in pieces:
        last = merged[-1] if merged else None
        if (last is not None and last.direction == p.direction
                and p.curvature == p.curvature_end == last.curvature == last.curvature_end == 0.0):
            merged[-1] = _piece(0.0, 0.0, last.length + p.length, p.direction)
        else:
            merged.append(p)
    return tuple(merged)


def cc_reeds_shepp(start: Pose | Sequence[float], goal: Pose | Sequence[float], kappa_max: float,
                   sigma_max: float) -> CCPath | None:
    """The shortest CC path with reversing among a subset of the CC-Reeds-Shepp words of [1]_.

    Words over CC circles for both driving directions (a reverse CC turn is
    the forward one mirrored in ``x``): a single turn; a straight ahead or
    behind; T S T with the straight driven either way, so with a cusp or none
    at each of its ends; and T T T through a middle circle of the other hand,
    each join a tangent point (the direction kept) or a cusp (the direction
    changed), which holds Reeds-Shepp's C|C|C, C|CC and CC|C; and T T T T
    through two middle circles placed symmetrically (CC|CC, C|CC|C).
    Curvature is zero at every cusp (CC, not HC, paths). Not yet here: the
    words with a turn between a cusp and a straight (C|CSC, CSC|C, C|CSC|C),
    so the result can be longer than the paper's CC-RS path; it is never
    longer than :func:`cc_dubins` either way, whose words are among these.
    Every candidate is integrated before it is returned, as in
    :func:`cc_dubins`.

    Parameters
    ----------
    start, goal : Pose or (x, y, yaw)
        Poses (m, m, rad).
    kappa_max : float
        Largest curvature (1/m), > 0.
    sigma_max : float
        Largest sharpness |dkappa/ds| (1/m^2), > 0.

    Returns
    -------
    CCPath or None
        The word is written Reeds-Shepp's way, a sign after every letter
        (``"L+R-L+"``, ``"R-S+L+"``); ``None`` when no candidate closes within
        :data:`CLOSURE_TOLERANCE`.

    Raises
    ------
    ConfigError
        Naming ``kappa_max`` or ``sigma_max`` when not a positive number.
    PathError
        Naming ``start`` or ``goal`` when not a pose.

    Examples
    --------
    A goal 2 m to the side, heading the same way (a parallel shift), with cusps:

    >>> p = cc_reeds_shepp((0, 0, 0), (0, 2, 0), 0.4, 0.1)
    >>> "-" in p.word and "+" in p.word, p.length < cc_dubins((0, 0, 0), (0, 2, 0), 0.4, 0.1).length
    (True, True)
    """
    start, goal = _as_pose(start, "start"), _as_pose(goal, "goal")
    circle = _cached_circle(*_check_limits(kappa_max, sigma_max))
    if math.hypot(goal.x - start.x, goal.y - start.y) <= CLOSURE_TOLERANCE and \
            abs(wrap_angle(goal.yaw - start.yaw)) <= CLOSURE_TOLERANCE:
        return CCPath(start, (), "")
    for word in sorted(_rs_words(start, goal, circle), key=lambda w: w.length):
        path = CCPath(start, _rs_build(circle, word.parts), word.word)
        if _closes(path, goal):
            return path
    return None


# ------------------------------------------- the rate-limited fit of a path of arcs and lines

#: Largest position (m) and heading (rad) miss at a stretch's end a fitted path may have.
FIT_TOLERANCE = 2e-7
# what the closure aims at (m, rad); it stops short of it where the profile's rounding sets a floor
_FIT_AIM = 1e-9
# curvature jumps (1/m) below this are taken as none (the rounding of recovered segments)
_FIT_STEP = 1e-9
# quasi-Newton steps of the closure at most; it converges in a few, a failure to do so is a failed fit
_FIT_ITERATIONS = 30
# weight of a curvature change (1/m) against a length change (m) in the closure's least change:
# 0.01 1/m counts as much as 1 m, so the closure moves joins rather than bends arcs
_CURVATURE_WEIGHT = 1e-2


def _ramped(k0: np.ndarray, k1: np.ndarray, lengths: np.ndarray, sigma: float, zero_start: bool,
            zero_end: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The profile with every curvature jump replaced by a ramp at ``sigma``, centred on the jump.

    ``k0``, ``k1``, ``lengths`` are the pieces of one stretch (curvature at
    start and end, length > 0). Each jump ``J`` at arc length ``s_j`` becomes
    a ramp of length ``|J| / sigma`` centred on ``s_j``: the curvature's
    integral, the heading change, is the same as the step's, so only the
    position drifts. Ramps that overlap add up; one that would leave the
    stretch is cut at its end. ``zero_start`` / ``zero_end`` add a jump from
    (to) zero curvature at the stretch's start (end), and ramps are moved
    inwards there instead. Returns the pieces (start and end curvature,
    length) of the new profile, or None when a ramp is longer than a
    stretch with a zero end.
    """
    n = lengths.size
    bounds = np.concatenate([[0.0], np.cumsum(lengths)])
    total = float(bounds[-1])
    pos = bounds[1:-1]
    jumps = k0[1:] - k1[:-1]
    if zero_start:
        pos, jumps = np.concatenate([[0.0], pos]), np.concatenate([[k0[0]], jumps])
    if zero_end:
        pos, jumps = np.concatenate([pos, [total]]), np.concatenate([jumps, [-k1[-1]]])
    keep = np.abs(jumps) > _FIT_STEP
    pos, jumps = pos[keep], jumps[keep]
    width = np.abs(jumps) / sigma
    if (zero_start or zero_end) and np.any(width > total):
        return None
    low = pos - 0.5 * width
    # a ramp that would begin before a zero start (end after a zero end) is moved in, so the curvature
    # is zero there; at a free end (the path's start or end, a cusp that may jump) it is cut off instead:
    # the vehicle stands there, and a cut ramp keeps the heading change closer than a moved one
    if zero_start:
        low = np.maximum(low, 0.0)
    if zero_end:
        low = np.minimum(low, total - width)
    breaks = np.unique(np.concatenate([bounds, low, low + width]))
    breaks = breaks[(breaks >= 0.0) & (breaks <= total)]

    def value(s: np.ndarray, right: bool) -> np.ndarray:
        idx = np.clip(np.searchsorted(bounds, s, side="right" if right else "left") - 1, 0, n - 1)
        frac = (s - bounds[idx]) / lengths[idx]
        k = k0[idx] + (k1[idx] - k0[idx]) * frac
        step = (s[:, None] >= pos[None, :]) if right else (s[:, None] > pos[None, :])
        ramp = np.clip((s[:, None] - low[None, :]) / width[None, :], 0.0, 1.0)
        return k + ((ramp - step) * jumps[None, :]).sum(axis=1)

    ka, kb, span = value(breaks[:-1], True), value(breaks[1:], False), np.diff(breaks)
    # the sums of ramps round a zero to 1e-16 or so: a line stays a line
    ka[np.abs(ka) < _FIT_STEP * 1e-3] = 0.0
    kb[np.abs(kb) < _FIT_STEP * 1e-3] = 0.0
    keep = span > 1e-12
    return ka[keep], kb[keep], span[keep]


def _chain_end(start: np.ndarray, ka: np.ndarray, kb: np.ndarray, direction: int, span: np.ndarray) -> np.ndarray:
    """End pose (3,) of pieces driven one after another from ``start``, in closed form."""
    local = clothoid_poses(np.zeros((span.size, 3)), ka, kb, float(direction), span, span)
    yaw = start[2] + np.concatenate([[0.0], np.cumsum(local[:-1, 2])])
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([start[0] + float(np.sum(c * local[:, 0] - s * local[:, 1])),
                     start[1] + float(np.sum(s * local[:, 0] + c * local[:, 1])),
                     start[2] + float(np.sum(local[:, 2]))])


def _miss_size(residual: np.ndarray) -> float:
    """The larger of a closure residual's position (m) and heading (rad) miss."""
    return max(math.hypot(residual[0], residual[1]), abs(residual[2]))


def _closure_jacobian(origin: np.ndarray, k0: np.ndarray, k1: np.ndarray, lengths: np.ndarray, direction: int,
                      free_len: np.ndarray, free_k: np.ndarray) -> np.ndarray:
    """d(end pose)/d(parameters) of the stretch as its pieces are, without the ramps, shape (3, P).

    Lengthening piece ``i`` (curvature ``k``) by ``dl`` moves the rest along
    the tangent at its end and turns it by ``d k dl`` about that point;
    bending it by ``dk`` turns the rest by ``d dk du`` about every point of
    the piece (integrated by Simpson's rule). The ramps move each derivative
    a little; the closure's line search absorbs that, and computing the
    derivatives so costs no integration of the ramped profile.
    """
    n = lengths.size
    ends = np.empty((n + 1, 3))
    ends[0] = origin
    for i in range(n):
        if k0[i] == k1[i]:
            x, y, yaw = ends[i]
            ends[i + 1] = arc_pose(x, y, yaw, k0[i], direction, lengths[i])
        else:
            ends[i + 1] = clothoid_poses(ends[i][None, :], k0[i], k1[i], float(direction), lengths[i], lengths[i])[0]
    end = ends[-1]
    cols = []
    for i in free_len:
        x, y, yaw = ends[i + 1]
        k = k0[i]
        cols.append([direction * math.cos(yaw) - direction * k * (end[1] - y),
                     direction * math.sin(yaw) + direction * k * (end[0] - x), direction * k])
    for i in free_k:
        x, y, yaw = ends[i]
        nodes = np.array([arc_pose(x, y, yaw, k0[i], direction, u) for u in np.linspace(0.0, lengths[i], 5)])
        w = np.array([1.0, 4.0, 2.0, 4.0, 1.0]) * (lengths[i] / 12.0)
        cols.append([-direction * float(w @ (end[1] - nodes[:, 1])), direction * float(w @ (end[0] - nodes[:, 0])),
                     direction * lengths[i]])
    return np.array(cols, dtype=float).T.reshape(3, len(cols))


def _merge_same_sign(k0: list[float], k1: list[float], lengths: list[float], sigma: float) -> None:
    """Merge two jumps of one sign whose ramps would overlap (their rates would add), in place.

    The constant piece between them goes; its length goes to its
    neighbours in the share that keeps the curvature's integral (the
    heading), so the two jumps become one at their weighted middle.
    """
    changed = True
    while changed:
        changed = False
        for m in range(1, len(lengths) - 1):
            ka, km, kb = k1[m - 1], k0[m], k0[m + 1]
            constant = k0[m] == k1[m] and k0[m - 1] == k1[m - 1] and k0[m + 1] == k1[m + 1]
            up, down = km - ka, kb - km
            if not constant or abs(up) <= _FIT_STEP or abs(down) <= _FIT_STEP or (up > 0) != (down > 0):
                continue
            if lengths[m] >= 0.5 * (abs(up) + abs(down)) / sigma:
                continue  # the ramps meet at most: the rate holds
            left = lengths[m] * (kb - km) / (kb - ka)
            lengths[m - 1] += left
            lengths[m + 1] += lengths[m] - left
            del k0[m], k1[m], lengths[m]
            changed = True
            break


def rate_limited(start: Pose | Sequence[float], pieces: Sequence[ClothoidPiece], sigma_max: float,
                 kappa_max: float, *, zero_start: bool = False, zero_end: bool = False
                 ) -> tuple[ClothoidPiece, ...] | None:
    """A continuous-curvature version of one stretch of pieces (one direction), ending where it ended.

    Every curvature jump between pieces (and, with ``zero_start`` or
    ``zero_end``, from zero curvature at the stretch's start or to zero at
    its end) becomes a clothoid at the sharpness ``sigma_max`` centred on the
    jump, which keeps each turn's heading change; jumps of one sign whose
    clothoids would overlap are first merged into one. The path's end then
    drifts a little, and the closure takes it back: the least change (a
    quasi-Newton step at a time, lengths in metres weighted against
    curvature; the derivatives of the path without its clothoids to start,
    Broyden's updates after) of the lengths of the arcs and lines and the
    curvature of the arcs that ends the stretch at its old end pose within
    :data:`FIT_TOLERANCE`. Pieces that were clothoids keep their own.

    Parameters
    ----------
    start : Pose or (x, y, yaw)
        Where the stretch starts.
    pieces : sequence of ClothoidPiece
        The stretch, all of one direction; pieces of no length are dropped.
    sigma_max : float
        Largest sharpness (1/m^2), > 0.
    kappa_max : float
        Largest curvature (1/m) the closure may bend an arc to.
    zero_start, zero_end : bool
        Start (end) the stretch at zero curvature (through a cusp that must
        keep the curvature continuous).

    Returns
    -------
    tuple of ClothoidPiece or None
        The pieces, continuous in curvature with ``|dkappa/ds| <= sigma_max``
        and ``|kappa| <= kappa_max``; the given pieces when they already are;
        None when no such fit closes (a ramp longer than the stretch, a
        piece the closure would shorten below zero, no convergence).

    Raises
    ------
    ConfigError
        Naming ``sigma_max`` or ``kappa_max`` when not a positive number, or
        ``pieces`` when they mix driving directions.
    """
    kappa, sigma = _check_limits(kappa_max, sigma_max)
    origin = _as_pose(start, "start").as_array()
    kept = [p for p in pieces if p.length > 0.0]
    if not kept:
        return ()
    direction = kept[0].direction
    if any(p.direction != direction for p in kept):
        raise ConfigError("pieces", [p.direction for p in kept], "a stretch is driven in one direction")
    k0 = [float(p.curvature) for p in kept]
    k1 = [float(p.curvature_end) for p in kept]
    lengths = [float(p.length) for p in kept]
    steps = [abs(b - a) for a, b in zip(k1[:-1], k0[1:])]
    if zero_start:
        steps.append(abs(k0[0]))
    if zero_end:
        steps.append(abs(k1[-1]))
    sharp = max(abs(b - a) / u for a, b, u in zip(k0, k1, lengths))
    if max(steps, default=0.0) <= _FIT_STEP and sharp <= sigma * (1.0 + 1e-9):
        return tuple(kept)
    target = _chain_end(origin, np.array(k0), np.array(k1), direction, np.array(lengths))
    _merge_same_sign(k0, k1, lengths, sigma)
    # each arc in two halves, each with its own length and curvature: a stretch of one line and one arc
    # would leave the closure three unknowns for its three equations, and their one solution can be far
    split: list[tuple[float, float, float]] = []
    for a, b, u in zip(k0, k1, lengths):
        split.extend([(a, b, 0.5 * u)] * 2 if a == b != 0.0 else [(a, b, u)])
    k0, k1, lengths = (list(v) for v in zip(*split))
    bendable = np.ones(len(lengths), dtype=bool)
    for _round in range(6):
        closed = _close(origin, target, np.array(k0), np.array(k1), np.array(lengths), direction, sigma,
                        zero_start, zero_end, bendable)
        if closed is None:
            return None
        fit_k0, fit_k1, fit_len = closed
        ka, kb, span = _ramped(fit_k0, fit_k1, fit_len, sigma, zero_start, zero_end)  # type: ignore[misc]
        bent = (fit_k0 == fit_k1) & (np.abs(fit_k0) > kappa * (1.0 + 1e-12))
        if np.any(bent & bendable):
            bendable &= ~bent  # the closure bent an arc past the limit: close again with it as it was
            continue
        if np.any(np.abs(ka) > kappa * (1.0 + 1e-12)) or np.any(np.abs(kb) > kappa * (1.0 + 1e-12)):
            return None
        if not np.any(np.abs(kb - ka) > sigma * (1.0 + 1e-9) * span + 1e-12):
            return tuple(_piece(float(a), float(b), float(u), direction) for a, b, u in zip(ka, kb, span))
        # the closure brought two jumps of one sign close enough that their clothoids add up: merge, close again
        k0, k1, lengths = fit_k0.tolist(), fit_k1.tolist(), fit_len.tolist()
        count = len(lengths)
        _merge_same_sign(k0, k1, lengths, sigma)
        if len(lengths) == count:
            return None
        bendable = np.ones(len(lengths), dtype=bool)
    return None


def _close(origin: np.ndarray, target: np.ndarray, base_k0: np.ndarray, base_k1: np.ndarray, base_len: np.ndarray,
           direction: int, sigma: float, zero_start: bool, zero_end: bool, bendable: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The closure of :func:`rate_limited`: the pieces (start, end curvature, length) whose ramped profile ends
    at ``target``, changed as little as it takes; None when it does not get within :data:`FIT_TOLERANCE`.
    Only the arcs marked ``bendable`` may change their curvature (one bent past the limit is closed again
    without)."""
    free_len = np.flatnonzero(base_k0 == base_k1)  # arcs and lines: their lengths close the stretch
    free_k = free_len[(base_k0[free_len] != 0.0) & bendable[free_len]]  # and the arcs' curvature (a line stays)
    weights = np.concatenate([np.ones(free_len.size), np.full(free_k.size, _CURVATURE_WEIGHT)])

    def unpack(params: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        a, b, u = base_k0.copy(), base_k1.copy(), base_len.copy()
        u[free_len] = params[:free_len.size]
        a[free_k] = b[free_k] = params[free_len.size:]
        return a, b, u

    def miss(params: np.ndarray) -> np.ndarray | None:
        a, b, u = unpack(params)
        if np.any(u <= 0.0):
            return None
        ramped = _ramped(a, b, u, sigma, zero_start, zero_end)
        if ramped is None:
            return None
        out = _chain_end(origin, *ramped[:2], direction, ramped[2]) - target
        out[2] = wrap_angle(float(out[2]))
        return out

    params = np.concatenate([base_len[free_len], base_k0[free_k]])
    residual = miss(params)
    jac: np.ndarray | None = None
    fresh = False  # whether jac is the analytic one, not yet updated
    if residual is None:
        return None
    for _ in range(_FIT_ITERATIONS):
        if _miss_size(residual) <= _FIT_AIM or not params.size:
            break
        checkpoint()
        if jac is None:
            jac, fresh = _closure_jacobian(origin, *unpack(params), direction, free_len, free_k), True
        step = weights * np.linalg.lstsq(jac * weights[None, :], -residual, rcond=None)[0]
        size = float(np.linalg.norm(residual))
        for _halving in range(6):  # a full step, or less where the ramps' moves make it overshoot
            trial = miss(params + step)
            if trial is not None and float(np.linalg.norm(trial)) < size:
                # Broyden's update: the derivatives without the ramps start it, the steps taken correct it
                jac = jac + np.outer(trial - residual - jac @ step, step) / float(step @ step)
                params, residual, fresh = params + step, trial, False
                break
            step = 0.5 * step
        else:
            if fresh:
                break  # no step helps: as close as the closure gets
            jac = None  # the updates went astray: start again from the derivatives at this point
    if _miss_size(residual) > FIT_TOLERANCE:
        return None
    return unpack(params)


#: The fits :func:`continuous_path` knows: ``"ramps"`` (centred clothoids, :func:`rate_limited`, with
#: :func:`profile_fit` where they do not fit) and ``"profile"`` (:func:`profile_fit` for every stretch
#: with a jump).
FIT_METHODS = ("ramps", "profile")
#: Weights of the profile fit's roughness (its curvature's change between knots) against its offset from
#: the old path, smoothest first: :func:`planner.smoothing.shortcut.smooth_verified` verifies the fits in
#: this order, and the smoothest whose chain passes is returned.
PROFILE_ROUGHNESS = (10.0, 3.0, 0.3)


def _continuous(pieces: Sequence[ClothoidPiece], sigma: float, zero_start: bool, zero_end: bool) -> bool:
    """Whether a stretch is continuous within the rate already (with its zero start or end, if asked)."""
    steps = [abs(b.curvature - a.curvature_end) for a, b in zip(pieces, pieces[1:])]
    if zero_start and pieces:
        steps.append(abs(pieces[0].curvature))
    if zero_end and pieces:
        steps.append(abs(pieces[-1].curvature_end))
    return max(steps, default=0.0) <= _FIT_STEP and all(
        abs(p.curvature_end - p.curvature) <= sigma * (1.0 + 1e-9) * p.length for p in pieces)


def continuous_path(path: TractorPath, sigma_max: float, kappa_max: float, *,
                    across_cusps: bool = False, method: str = "ramps",
                    roughness: float = PROFILE_ROUGHNESS[0]) -> TractorPath | None:
    """``path`` with continuous curvature within ``sigma_max``, stretch by stretch between cusps.

    Each stretch is fitted on its own first and keeps its end pose, so the
    cusps stay where they were and the path ends where it did: with
    ``method="ramps"`` by :func:`rate_limited` (centred clothoids, the least
    change where they fit) and by :func:`profile_fit` where they do not;
    with ``method="profile"`` by :func:`profile_fit` at ``roughness``. A
    stretch that fits neither way (too short between its cusps to turn its
    heading within the rate) is fitted by one profile together with the
    stretch before it, the one after it, or both: the cusps between them
    move, the ends of the three stay. At a cusp the curvature may jump (the
    vehicle stands there); with ``across_cusps`` a cusp whose two sides
    disagree is passed at zero curvature on both. Stretches already
    continuous are kept as they are.

    Parameters
    ----------
    path : TractorPath
    sigma_max, kappa_max : float
        As for :func:`rate_limited`.
    across_cusps : bool
        Keep the curvature continuous through cusps too.
    method : str
        One of :data:`FIT_METHODS`.
    roughness : float
        The profiles' roughness weight (:func:`profile_fit`).

    Returns
    -------
    TractorPath or None
        With clothoid segments (``curvature_end``) where the curvature
        changes; None when a stretch does not fit.

    Raises
    ------
    ConfigError
        Naming ``method`` when it is not one of :data:`FIT_METHODS`.

    Examples
    --------
    A line into a quarter circle: the jump becomes a clothoid, the end stays put.

    >>> p = TractorPath(Pose(0, 0, 0), (Segment(0.0, 1, 10.0), Segment(0.2, 1, math.pi / 0.4)))
    >>> c = continuous_path(p, 0.05, 0.25)
    >>> c.has_clothoids, bool(np.allclose(c.end_pose().as_array(), p.end_pose().as_array(), atol=1e-6))
    (True, True)
    """
    # the fits solve small least-squares problems: with a threaded BLAS their sums are split between threads
    # differently from process to process (last digits), and a matrix's worker would plan another path than
    # the same plan alone; one thread also costs a tenth of the time on these sizes
    with _blas_pools().limit(limits=1, user_api="blas"):
        return _continuous_path(path, sigma_max, kappa_max, across_cusps=across_cusps, method=method,
                                roughness=roughness)


@functools.cache
def _blas_pools():
    """The process's BLAS thread pools (numpy's and scipy's: scipy.optimize is loaded first so its own counts)."""
    import scipy.optimize  # noqa: F401  heavy: loaded with the first fit, as the profile fit loads it
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def _continuous_path(path: TractorPath, sigma_max: float, kappa_max: float, *, across_cusps: bool, method: str,
                     roughness: float) -> TractorPath | None:
    """The body of :func:`continuous_path` (within one BLAS thread)."""
    segs = [s for s in path.segments if s.length > 0.0]
    stretches: list[list[Segment]] = []
    for seg in segs:
        if stretches and stretches[-1][-1].direction == seg.direction:
            stretches[-1].append(seg)
        else:
            stretches.append([seg])
    zero_start = [False] * len(stretches)
    zero_end = [False] * len(stretches)
    if across_cusps:
        for k in range(len(stretches) - 1):
            if abs(stretches[k][-1].end_curvature - stretches[k + 1][0].curvature) > _FIT_STEP:
                zero_end[k] = zero_start[k + 1] = True
    if method not in FIT_METHODS:
        raise ConfigError("method", method, f"must be one of {', '.join(FIT_METHODS)}")
    pieces = [[_piece(s.curvature, s.end_curvature, s.length, s.direction) for s in stretch] for stretch in stretches]
    starts = [path.start]
    for stretch in stretches[:-1]:
        starts.append(TractorPath(starts[-1], tuple(stretch)).end_pose())
    fits: list[tuple[ClothoidPiece, ...] | None] = []
    for k in range(len(stretches)):
        checkpoint()  # a long path's fit takes tens of ms: a plan's cancel is seen between its stretches
        z0, z1 = zero_start[k], zero_end[k]
        fitted = None
        if method == "ramps" or _continuous(pieces[k], sigma_max, z0, z1):
            fitted = rate_limited(starts[k], pieces[k], sigma_max, kappa_max, zero_start=z0, zero_end=z1)
        if fitted is None:
            fitted = profile_fit(starts[k], pieces[k], sigma_max, kappa_max, zero_start=z0, zero_end=z1,
                                 roughness=roughness)
        fits.append(fitted)
    # a stretch that fits on no profile of its own (too short to turn its heading within the rate between
    # its cusps) is fitted with its neighbours: the cusps between them may move
    owner = list(range(len(stretches)))  # the first stretch of the joint fit each stretch belongs to
    for k in range(len(stretches)):
        if fits[k] is not None or owner[k] != k:
            continue
        for first, last in ((k - 1, k), (k, k + 1), (k - 1, k + 1)):
            if first < 0 or last >= len(stretches) or owner[first] != first or \
                    any(owner[j] != j for j in range(first, last + 1)):
                continue
            joint = profile_fit(starts[first], [p for j in range(first, last + 1) for p in pieces[j]], sigma_max,
                                kappa_max, zero_start=zero_start[first], zero_end=zero_end[last],
                                across_cusps=across_cusps, roughness=roughness)
            if joint is not None:
                fits[first] = joint
                for j in range(first + 1, last + 1):
                    owner[j], fits[j] = first, ()
                break
    if any(f is None for f in fits):
        return None
    out = [Segment(p.curvature, p.direction, p.length, curvature_end=p.curvature_end)
           for fitted in fits for p in fitted]  # type: ignore[union-attr]
    return TractorPath(path.start, tuple(out), start_joint_angles=path.start_joint_angles)


# ------------------------------------------------ the profile fit: a stretch's curvature as one rate-limited profile

# the profile's knots are at most this far apart (m), and at most this many along a stretch: the cost of its
# solver grows with the cube of their number
_PROFILE_SPACING = 0.5
_PROFILE_KNOTS = 80
# iterations of the profile's solver (SLSQP) at most
_PROFILE_ITERATIONS = 100
# weights of the profile fit's least change: position (m) against heading (rad) against curvature (1/m m^0.5)
_PROFILE_HEADING_WEIGHT = 1.0
_PROFILE_CURVATURE_WEIGHT = 0.1
# weight (m^2) of the length factor's growth in the least change, and the factor at most
_PROFILE_LENGTH_WEIGHT = 1.0
_PROFILE_LONGER = 1.5
_PROFILE_SHORTER = 0.6
# curvature (in units of kappa_max) below which a knot of the profile's first solution is held straight
_PROFILE_FAINT = 1e-2


def _heading_at(k0: np.ndarray, k1: np.ndarray, lengths: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``int_0^s kappa`` (rad, without the direction) of a piecewise linear curvature profile, exactly."""
    bounds = np.concatenate([[0.0], np.cumsum(lengths)])
    idx = np.clip(np.searchsorted(bounds, s, side="right") - 1, 0, lengths.size - 1)
    u = np.clip(s - bounds[idx], 0.0, lengths[idx])
    slope = (k1 - k0) / lengths
    before = np.concatenate([[0.0], np.cumsum(0.5 * (k0 + k1) * lengths)])
    return before[idx] + k0[idx] * u + 0.5 * slope[idx] * u * u


def _knot_poses(origin: np.ndarray, ka: np.ndarray, kb: np.ndarray, direction: np.ndarray, length: np.ndarray
                ) -> np.ndarray:
    """Poses (2 M + 1, 3) at the start, the middle and the end of M pieces driven one after another from
    ``origin`` (curvature ``ka`` to ``kb``, ``direction``, ``length``): exact (closed form), in one call."""
    mid = 0.5 * (ka + kb)
    a, b = np.empty(2 * ka.size), np.empty(2 * ka.size)
    a[0::2], b[0::2], a[1::2], b[1::2] = ka, mid, mid, kb
    d, half = np.repeat(direction, 2), np.repeat(0.5 * length, 2)
    local = clothoid_poses(np.zeros((a.size, 3)), a, b, d, half, half)
    yaw = origin[2] + np.concatenate([[0.0], np.cumsum(local[:, 2])])
    c, s = np.cos(yaw[:-1]), np.sin(yaw[:-1])
    out = np.empty((a.size + 1, 3))
    out[0] = origin
    out[1:, 0] = origin[0] + np.cumsum(c * local[:, 0] - s * local[:, 1])
    out[1:, 1] = origin[1] + np.cumsum(s * local[:, 0] + c * local[:, 1])
    out[1:, 2] = yaw[1:]
    return out


@dataclass(frozen=True)
class _Knots:
    """Where a profile's knots lie: ``first[k]`` the index of stretch ``k``'s first knot, ``count[k]`` its
    pieces (its knots are ``first[k] .. first[k] + count[k]``), ``spacing[k]`` (m) at a length factor of 1,
    ``direction[k]``; the knots of stretches that meet at a cusp are two, one on either side."""

    first: np.ndarray
    count: np.ndarray
    spacing: np.ndarray
    direction: np.ndarray

    @property
    def size(self) -> int:
        return int(self.first[-1] + self.count[-1] + 1)

    def pieces(self, v: np.ndarray, factor: np.ndarray) -> tuple[np.ndarray, ...]:
        """Start and end curvature, direction and length of every piece between two knots of one stretch."""
        idx = np.concatenate([np.arange(f, f + c) for f, c in zip(self.first, self.count)])
        return (v[idx], v[idx + 1], np.repeat(self.direction, self.count).astype(float),
                np.repeat(self.spacing * factor, self.count))

    def cumulative(self, weights: np.ndarray) -> np.ndarray:
        """The matrix (K, K) taking values at the knots to the trapezoid integral, from the first knot to each,
        of ``weights`` (per stretch, per metre) times the value: nothing is gained across a cusp."""
        size = self.size
        t = np.zeros((size, size))
        for k, (f, c) in enumerate(zip(self.first, self.count)):
            if k:
                t[f] = t[f - 1]
            w = 0.5 * self.spacing[k] * weights[k]
            for j in range(f + 1, f + c + 1):
                t[j] = t[j - 1]
                t[j, j - 1] += w
                t[j, j] += w
        return t


def profile_fit(start: Pose | Sequence[float], pieces: Sequence[ClothoidPiece], sigma_max: float, kappa_max: float,
                *, zero_start: bool = False, zero_end: bool = False, across_cusps: bool = False,
                roughness: float = PROFILE_ROUGHNESS[0]) -> tuple[ClothoidPiece, ...] | None:
    """Pieces refitted as one rate-limited curvature profile, ending where they ended; cusps may move.

    Where :func:`rate_limited`'s centred clothoids cannot be placed (pieces
    shorter than the clothoid a jump needs, jumps that follow each other
    faster than the rate allows, as a steered reverse primitive's dozens of
    5 cm arcs, an arc at the curvature limit with no room for its
    clothoids), the pieces are fitted as a whole. Each stretch between cusps
    gets a curvature profile linear between equally spaced knots (one
    clothoid piece between two knots, at most :data:`_PROFILE_SPACING` apart
    and :data:`_PROFILE_KNOTS` in all where that allows), with

    * ``|kappa| <= kappa_max`` at every knot (so everywhere),
    * ``|dkappa/ds| <= sigma_max`` between knots,
    * zero curvature at a zero start or end, and with ``across_cusps`` on
      both sides of every cusp; elsewhere the curvature may jump at a cusp,
    * the end pose as it was (three equations); the cusps in between may
      move (a stretch between two cusps too short to turn its heading within
      the rate is fitted with its neighbours),
    * each stretch's length free within :data:`_PROFILE_SHORTER` to
      :data:`_PROFILE_LONGER` times its old length,

    and, among those, the least change of the path: the squared position
    offset from the old path at every knot (its first-order estimate: the
    heading offsets integrated along the old path's normals), plus the
    heading offset, a little of the curvature offset from the old profile's
    local mean, and the length changed. A sequential quadratic program
    (scipy's SLSQP) solves it, with the end pose's derivatives in closed
    form (a change of curvature at ``s`` turns the rest of the path about
    ``p(s)``; Simpson's rule over each knot's hat function, which is exact
    for the profile's quadratic heading); the result is checked in closed
    form against :data:`FIT_TOLERANCE`, the curvature limit and the rate.

    Parameters
    ----------
    start, sigma_max, kappa_max, zero_start, zero_end
        As for :func:`rate_limited`.
    pieces : sequence of ClothoidPiece
        Consecutive pieces, cusps allowed; pieces of no length are dropped.
    across_cusps : bool
        Zero curvature on both sides of every cusp.
    roughness : float
        Weight of the profile's curvature changes (one of
        :data:`PROFILE_ROUGHNESS`): higher is smoother and further from the
        old path.

    Returns
    -------
    tuple of ClothoidPiece or None
        The profile's pieces (consecutive pieces of one sharpness merged);
        None when no profile closes within :data:`FIT_TOLERANCE` (pieces
        that cannot turn their heading within the rate, no convergence).
    """
    from scipy.optimize import minimize  # heavy (a fifth of a second): loaded when a profile is first fitted

    kappa, sigma = _check_limits(kappa_max, sigma_max)
    origin = _as_pose(start, "start").as_array()
    kept = [p for p in pieces if p.length > 0.0]
    if not kept:
        return ()
    groups: list[list[ClothoidPiece]] = []
    for p in kept:
        if groups and groups[-1][-1].direction == p.direction:
            groups[-1].append(p)
        else:
            groups.append([p])
    k0 = np.array([p.curvature for p in kept], dtype=float)
    k1 = np.array([p.curvature_end for p in kept], dtype=float)
    d_old = np.array([float(p.direction) for p in kept])
    lengths = np.array([p.length for p in kept], dtype=float)
    target = _chain_starts(origin, kept)[-1]
    totals = np.array([sum(p.length for p in g) for g in groups])
    budget = max(_PROFILE_KNOTS, 2 * len(groups))
    counts = np.array([int(max(2, min(math.ceil(t / _PROFILE_SPACING), round(budget * t / totals.sum()))))
                       for t in totals])
    knots = _Knots(first=np.concatenate([[0], np.cumsum(counts + 1)[:-1]]), count=counts,
                   spacing=totals / counts, direction=np.array([g[0].direction for g in groups], dtype=float))
    size = knots.size
    # each knot's arc length along the old path, from the start
    offsets = np.concatenate([[0.0], np.cumsum(totals)[:-1]])
    s_knot = np.concatenate([o + np.arange(c + 1) * h for o, c, h in zip(offsets, counts, knots.spacing)])
    # the old path's heading (without the start's) at each knot, its curvature's mean over the knot's cell
    signed = _heading_at(k0 * d_old, k1 * d_old, lengths, np.clip(s_knot, 0.0, float(totals.sum())))
    cell = np.repeat(knots.spacing, counts + 1)
    low = np.concatenate([np.maximum(o + np.arange(c + 1) * h - 0.5 * h, o) for o, c, h
                          in zip(offsets, counts, knots.spacing)])
    high = np.concatenate([np.minimum(o + np.arange(c + 1) * h + 0.5 * h, o + t) for o, c, h, t
                           in zip(offsets, counts, knots.spacing, totals)])
    d_knot = np.repeat(knots.direction, counts + 1)
    mean = np.clip(d_knot * (_heading_at(k0 * d_old, k1 * d_old, lengths, high)
                             - _heading_at(k0 * d_old, k1 * d_old, lengths, low)) / (high - low), -kappa, kappa)
    yaw = origin[2] + signed
    turn = knots.cumulative(knots.direction)  # curvature at the knots -> heading gained (rad)
    move = knots.cumulative(knots.direction)  # heading offset along the normals -> position offset (m)
    # the least change as rows of a linear least-squares objective in the knots' curvature (in units of
    # kappa): the first-order position offset at the knots, the heading offset, the curvature offset
    # the curvature's change between knots of one stretch (1/m per m^0.5): a profile that swings back and
    # forth to keep closer to the old path steers more, and its swings through zero read as sign flips
    steps = np.concatenate([np.arange(f, f + c) for f, c in zip(knots.first, knots.count)])
    rough = np.zeros((steps.size, size))
    h_step = np.repeat(knots.spacing, counts)
    rough[np.arange(steps.size), steps] = -1.0 / np.sqrt(h_step)
    rough[np.arange(steps.size), steps + 1] = 1.0 / np.sqrt(h_step)
    rows = np.vstack([move @ (-np.sin(yaw)[:, None] * turn), move @ (np.cos(yaw)[:, None] * turn),
                      _PROFILE_HEADING_WEIGHT * turn, _PROFILE_CURVATURE_WEIGHT * np.sqrt(cell)[:, None] * np.eye(size),
                      roughness * rough])
    rhs = np.concatenate([move @ (-np.sin(yaw) * signed), move @ (np.cos(yaw) * signed),
                          _PROFILE_HEADING_WEIGHT * signed, _PROFILE_CURVATURE_WEIGHT * np.sqrt(cell) * mean,
                          np.zeros(rough.shape[0])])
    rows = rows * kappa
    n_groups = len(groups)
    x0 = np.concatenate([mean / kappa, np.ones(n_groups)])
    fixed = np.zeros(size, dtype=bool)  # knots held at zero curvature
    fixed[0], fixed[-1] = zero_start, zero_end
    if across_cusps:
        fixed[knots.first[1:]] = fixed[knots.first[1:] - 1] = True
    x0[:size][fixed] = 0.0
    base = rows @ x0[:size] - rhs
    scale = 1.0 / max(1e-6, float(base @ base) + _PROFILE_LENGTH_WEIGHT * float(totals.sum()))
    length_weight = _PROFILE_LENGTH_WEIGHT * totals

    def objective(x: np.ndarray) -> tuple[float, np.ndarray]:
        r = rows @ x[:size] - rhs
        grow = x[size:] - 1.0
        grad = np.concatenate([2.0 * (rows.T @ r), 2.0 * length_weight * grow])
        return scale * (float(r @ r) + float(length_weight @ (grow * grow))), scale * grad

    def poses_of(x: np.ndarray) -> np.ndarray:
        ka, kb, d, u = knots.pieces(kappa * x[:size], x[size:])
        return _knot_poses(origin, ka, kb, d, u)

    def end_miss(x: np.ndarray) -> np.ndarray:
        out = poses_of(x)[-1] - target
        out[2] = wrap_angle(float(out[2]))
        return out

    def end_jacobian(x: np.ndarray) -> np.ndarray:
        poses = poses_of(x)
        end = poses[-1]
        jac = np.zeros((3, size + n_groups))
        # a change of curvature at s turns the rest about p(s): J (end - p(s)) per unit; Simpson over each
        # knot's hat function, within its stretch
        fx, fy = -(end[1] - poses[:, 1]), end[0] - poses[:, 0]
        start_piece = 0
        for k, (f, c) in enumerate(zip(knots.first, knots.count)):
            h = knots.spacing[k] * x[size + k]
            p = slice(2 * start_piece, 2 * (start_piece + c) + 1)
            for row, values in ((0, fx[p]), (1, fy[p])):
                at, half = values[0::2], values[1::2]
                w = np.empty(c + 1)
                w[1:-1] = (half[:-1] + at[1:-1] + half[1:]) * (h / 3.0)
                w[0] = (at[0] + 2.0 * half[0]) * (h / 6.0)
                w[-1] = (2.0 * half[-1] + at[-1]) * (h / 6.0)
                jac[row, f:f + c + 1] = w
            jac[2, f:f + c + 1] = h
            jac[2, f] = jac[2, f + c] = 0.5 * h
            jac[:, f:f + c + 1] *= knots.direction[k] * kappa
            start_piece += c
        # a stretch's length factor: by a difference (one more integration each)
        miss = end_miss(x)
        for k in range(n_groups):
            bumped = x.copy()
            bumped[size + k] += 1e-7
            jac[:, size + k] = (end_miss(bumped) - miss) / 1e-7
        return jac

    # the curvature change between consecutive knots of one stretch, per unit of x, and the rate's bound
    pairs = np.concatenate([np.arange(f, f + c) for f, c in zip(knots.first, knots.count)])
    group_of = np.repeat(np.arange(n_groups), counts)
    diff = np.zeros((pairs.size, size + n_groups))
    diff[np.arange(pairs.size), pairs] = -kappa
    diff[np.arange(pairs.size), pairs + 1] = kappa
    allow = np.zeros((pairs.size, size + n_groups))
    # a hair inside the rate, so the closure's last steps have room
    allow[np.arange(pairs.size), size + group_of] = sigma * knots.spacing[group_of] * (1.0 - 1e-5)
    rate_jac = np.vstack([allow - diff, allow + diff])
    constraints = [{"type": "eq", "fun": end_miss, "jac": end_jacobian},
                   {"type": "ineq", "fun": lambda x: rate_jac @ x, "jac": lambda x: rate_jac}]

    def solve(start: np.ndarray, zero: np.ndarray) -> np.ndarray:
        bounds = [(0.0, 0.0) if z else (-1.0 + 1e-12, 1.0 - 1e-12) for z in zero]
        bounds += [(_PROFILE_SHORTER, _PROFILE_LONGER)] * n_groups
        begin = start.copy()
        begin[:size][zero] = 0.0
        with np.errstate(all="ignore"):
            # a plan's cancel is seen between the solver's iterations (a few ms each)
            result = minimize(objective, begin, jac=True, method="SLSQP", bounds=bounds, constraints=constraints,
                              options={"maxiter": _PROFILE_ITERATIONS, "ftol": 1e-10},
                              callback=lambda _x: checkpoint())
        return np.asarray(result.x, dtype=float)

    x = solve(x0, fixed)
    # the least change leaves a trace of curvature on the straights, which would read as sign flips: hold
    # those knots at zero and solve again from there
    faint = ~fixed & (np.abs(x[:size]) < _PROFILE_FAINT)
    if np.any(faint) and np.all(np.isfinite(x)):
        fixed = fixed | faint
        x = solve(x, fixed)
    if not np.all(np.isfinite(x)):
        return None
    x[:size] = np.clip(x[:size], -1.0, 1.0)
    # the last of the closure: least-norm Newton steps on the three equations in the knots' curvature
    for _ in range(4):
        miss = end_miss(x)
        if _miss_size(miss) <= _FIT_AIM:
            break
        jac = end_jacobian(x)
        jac[:, size:] = 0.0
        jac[:, :size][:, fixed] = 0.0
        x = x + np.linalg.lstsq(jac, -miss, rcond=None)[0]
        x[:size] = np.clip(x[:size], -1.0, 1.0)
    ka, kb, d, u = knots.pieces(kappa * x[:size], x[size:])
    if _miss_size(end_miss(x)) > FIT_TOLERANCE or np.any(np.abs(kb - ka) > sigma * u * (1.0 + 1e-9)):
        return None
    merged: list[list[float]] = []
    for a, b, dd, uu in zip(ka.tolist(), kb.tolist(), d.tolist(), u.tolist()):
        if merged:
            last = merged[-1]
            if last[2] == dd and abs((b - a) / uu - (last[1] - last[0]) / last[3]) <= 1e-12 * sigma:
                last[1], last[3] = b, last[3] + uu
                continue
        merged.append([a, b, dd, uu])
    out = tuple(_piece(0.0 if abs(a) < _FIT_STEP * 1e-3 else a, 0.0 if abs(b) < _FIT_STEP * 1e-3 else b, uu,
                       int(dd)) for a, b, dd, uu in merged)
    miss = _chain_starts(origin, out)[-1] - target
    miss[2] = wrap_angle(float(miss[2]))
    return out if _miss_size(miss) <= FIT_TOLERANCE else None
