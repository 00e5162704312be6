"""How much a path weaves: curvature sign flips and steering effort, defined once for every caller.

A driver judges a path by how often the steering crosses from one side to
the other and by how much it has to turn the wheel. Both figures are read
from the path's segments (a :class:`~planner.model.path.TractorPath`, or any
sequence of objects with ``curvature``, ``direction`` and ``length``):

* **Curvature sign flips.** The path is cut at its cusps (the direction of
  travel changes; the vehicle stands there). Within each cusp-free stretch,
  the curvature is read along the path (an arc's constant curvature; a
  clothoid segment's ``curvature`` at its start and ``curvature_end`` at its
  end); straight pieces (curvature 0) are skipped, and every change of sign
  between two successive nonzero curvatures is one flip. So a left turn, a
  straight and a right turn is one flip, a left turn, a straight and another
  left turn none, and a change of sign at a cusp none.
* **Steering effort.** The total change of curvature along the whole path,
  ``sum |delta kappa|`` (1/m): the jumps at every join between segments
  (cusps included, where the steering turns standing), and the linear change
  inside a clothoid segment; reported per 10 m of path, so that paths of any
  length compare (``10 * total / length``, 1/m per 10 m; 0 for a path of no
  length).

Curvature is positive to the left whichever way the tractor drives (see
:mod:`planner.model.path`); pieces of no length take no part in either figure.
:class:`SmoothingSummary` holds both figures before and after the smoothing
pass (:mod:`planner.smoothing.shortcut`), as a plan's statistics report them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

__all__ = ["CLEAR_GAIN", "CURVATURE_STEP", "CURVATURE_ZERO", "Continuity", "SmoothingSummary", "Weave", "continuity",
           "curvature_flips", "steering_effort", "weave"]

#: |curvature| (1/m) at or below which a piece counts as straight: well above the rounding of
#: recovered Dubins segments, well below any curvature a vehicle steers on purpose
CURVATURE_ZERO = 1e-9
#: largest curvature jump (1/m) between two joined pieces that still counts as continuous: the rounding of
#: pieces built from closed forms, far below any step a steering would feel
CURVATURE_STEP = 1e-6
#: relative slack on the sharpness limit: a clothoid built at exactly sigma may round a little above it
SHARPNESS_SLACK = 1e-6
#: among paths of as many flips, one with at most this share of the other's total steering weaves less
CLEAR_GAIN = 0.75


def _pieces(segments: Iterable[Any]) -> list[tuple[float, float, int, float]]:
    """``(curvature at start, curvature at end, direction, length)`` of every piece with length."""
    out = []
    for seg in segments:
        length = float(seg.length)
        if length <= 0.0:
            continue
        k0 = float(seg.curvature)
        k1 = getattr(seg, "curvature_end", None)  # a clothoid segment's end curvature, when the path has them
        out.append((k0, k0 if k1 is None else float(k1), int(seg.direction), length))
    return out


def _segments_of(path: Any) -> Iterable[Any]:
    return path.segments if hasattr(path, "segments") else path


def curvature_flips(path: Any) -> int:
    """Number of curvature sign flips between cusps (see the module docstring).

    Parameters
    ----------
    path : TractorPath or sequence of Segment

    Examples
    --------
    >>> from planner.model.path import Segment
    >>> curvature_flips([Segment(0.2, 1, 1.0), Segment(0.0, 1, 3.0), Segment(-0.2, 1, 1.0)])
    1
    >>> curvature_flips([Segment(0.2, 1, 1.0), Segment(-0.2, -1, 1.0)])  # across a cusp: no flip
    0
    """
    return _flips(_pieces(_segments_of(path)))


def _flips(pieces) -> int:
    flips = 0
    sign, direction = 0, 0
    for k0, k1, d, _ in pieces:
        if d != direction:  # a cusp (or the start): the steering side starts afresh
            sign, direction = 0, d
        for k in (k0, k1):
            if abs(k) <= CURVATURE_ZERO:
                continue
            s = 1 if k > 0 else -1
            if sign and s != sign:
                flips += 1
            sign = s
    return flips


def steering_total(path: Any) -> float:
    """``sum |delta kappa|`` along the path (1/m): the jumps at joins, and the change inside clothoid segments."""
    return _total(_pieces(_segments_of(path)))


def _total(pieces) -> float:
    total, last = 0.0, None
    for k0, k1, _, _ in pieces:
        if last is not None:
            total += abs(k0 - last)
        total += abs(k1 - k0)
        last = k1
    return total


def steering_effort(path: Any) -> float:
    """Steering effort: the total curvature change per 10 m of path (1/m per 10 m; see the module docstring).

    Examples
    --------
    >>> from planner.model.path import Segment
    >>> round(steering_effort([Segment(0.2, 1, 5.0), Segment(-0.2, 1, 5.0)]), 6)
    0.4
    """
    pieces = _pieces(_segments_of(path))
    return _effort(pieces, math.fsum(p[3] for p in pieces))


def _effort(pieces, length: float) -> float:
    return 10.0 * _total(pieces) / length if length > 0.0 else 0.0


@dataclass(frozen=True)
class Weave:
    """A path's weave: curvature sign flips, steering effort (1/m per 10 m), length (m) and cusps."""

    flips: int
    effort: float
    length: float
    cusps: int

    def to_dict(self) -> dict:
        return {"curvature_sign_flips": self.flips, "steering_effort_per_10m": self.effort,
                "length": self.length, "cusps": self.cusps}

    def better_than(self, other: Weave) -> bool:
        """Fewer cusps; or as many and fewer flips; or as many of both with at most :data:`CLEAR_GAIN` of the
        other's total steering.

        The order the smoothing pass improves in: a cusp less is a stop and
        a re-steer less; a flip less is what a driver sees; among paths of
        as many flips only a clear cut in steering is worth a chain check (a
        shortcut that saves a few per cent of it moves the path by
        centimetres).
        """
        if self.cusps != other.cusps:
            return self.cusps < other.cusps
        mine = self.effort * self.length
        theirs = other.effort * other.length
        return self.flips < other.flips or (self.flips == other.flips and mine <= CLEAR_GAIN * theirs - 1e-12)


def weave(path: Any) -> Weave:
    """The :class:`Weave` of a path (a TractorPath, or a sequence of segments).

    Examples
    --------
    >>> from planner.model.path import Segment
    >>> weave([Segment(0.1, 1, 2.0), Segment(-0.1, 1, 2.0), Segment(0.1, -1, 1.0)])
    Weave(flips=1, effort=0.8, length=5.0, cusps=1)
    """
    pieces = _pieces(_segments_of(path))
    dirs = [p[2] for p in pieces]
    length = math.fsum(p[3] for p in pieces)
    return Weave(_flips(pieces), _effort(pieces, length), length, sum(1 for a, b in zip(dirs, dirs[1:]) if a != b))


@dataclass(frozen=True)
class Continuity:
    """Whether a path's curvature is continuous and within a steering rate (see :func:`continuity`).

    Attributes
    ----------
    continuous : bool
        No curvature jump above :data:`CURVATURE_STEP` between joined pieces
        of one driving direction (and, with ``across_cusps``, at cusps too).
    max_jump : float
        The largest such jump (1/m); 0 when there is none.
    max_sharpness : float
        The largest ``|dkappa/ds|`` (1/m^2) inside any piece (a clothoid's;
        arcs and lines have none).
    sharpness_limit : float or None
        sigma (1/m^2) the path was judged against; None: no rate to keep.
    within_rate : bool or None
        ``max_sharpness <= sharpness_limit`` (with :data:`SHARPNESS_SLACK`);
        None without a limit.
    across_cusps : bool
        Whether jumps at cusps counted.
    """

    continuous: bool
    max_jump: float
    max_sharpness: float
    sharpness_limit: float | None
    within_rate: bool | None
    across_cusps: bool

    @property
    def ok(self) -> bool:
        """Continuous and within the rate (when there is one): what a path planned with a steering rate must be."""
        return self.continuous and self.within_rate is not False

    def to_dict(self) -> dict:
        return {"continuous_curvature": self.continuous, "max_curvature_jump": self.max_jump,
                "max_sharpness": self.max_sharpness, "sharpness_limit": self.sharpness_limit,
                "within_rate": self.within_rate, "across_cusps": self.across_cusps}


def continuity(path: Any, sigma: float | None = None, across_cusps: bool = False) -> Continuity:
    """How continuous a path's curvature is, and how fast it changes, against the steering rate ``sigma``.

    The one check of issue 21's promise, for every caller (the plan's
    statistics, the smoothing pass, the stages): between cusps the
    curvature at each join must be the same from either side (within
    :data:`CURVATURE_STEP`), and inside every piece ``|dkappa/ds|`` at most
    sigma. At a cusp the vehicle stands and may re-steer, so a jump there
    counts only with ``across_cusps``. Pieces of no length are skipped.

    Parameters
    ----------
    path : TractorPath or sequence of Segment
    sigma : float or None
        The sharpness limit (1/m^2), e.g. :meth:`planner.pipeline.PlanRequest.sharpness`; None: none.
    across_cusps : bool
        Count jumps at cusps too (``PlanRequest.continuous_at_cusps``).

    Examples
    --------
    >>> from planner.model.path import Segment
    >>> c = continuity([Segment(0.0, 1, 2.0, curvature_end=0.2), Segment(0.2, 1, 1.0)], sigma=0.1)
    >>> c.continuous, round(c.max_sharpness, 3), c.within_rate
    (True, 0.1, True)
    >>> continuity([Segment(0.0, 1, 2.0), Segment(0.2, 1, 1.0)], sigma=0.1).max_jump
    0.2
    """
    pieces = _pieces(_segments_of(path))
    jump, sharp = 0.0, 0.0
    for (_, k_end, d_a, _), (k_next, _, d_b, _) in zip(pieces, pieces[1:]):
        if d_a == d_b or across_cusps:
            jump = max(jump, abs(k_next - k_end))
    for k0, k1, _, length in pieces:
        sharp = max(sharp, abs(k1 - k0) / length)
    within = None if sigma is None else sharp <= sigma * (1.0 + SHARPNESS_SLACK)
    return Continuity(jump <= CURVATURE_STEP, jump, sharp, sigma, within, across_cusps)


@dataclass(frozen=True)
class SmoothingSummary:
    """What the smoothing pass made of one path (times in s).

    ``before`` and ``after`` are the weave of the path as the stage found it
    and as returned; ``shortcuts`` the shortcuts kept, ``checks`` and
    ``curves`` the chain checks and analytic curves the pass spent;
    ``kept`` whether the smoothed path passed its final verification (when
    it did not, the unsmoothed path is returned and ``after`` is ``before``);
    ``fitted`` whether the returned path is the continuous-curvature fit of
    a path with curvature jumps (a vehicle with a steering rate).
    """

    before: Weave
    after: Weave
    shortcuts: int
    checks: int
    curves: int
    kept: bool
    time: float
    fitted: bool = False

    def to_dict(self) -> dict:
        return {"before": self.before.to_dict(), "after": self.after.to_dict(), "shortcuts": self.shortcuts,
                "checks": self.checks, "curves": self.curves, "kept": self.kept, "elapsed": self.time,
                "fitted": self.fitted}
