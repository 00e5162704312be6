"""OMPL's Dubins (forward) and Reeds-Shepp curves of one radius, as distances and exact segments.

Both stages use them: stage 1 recovers its paths' segments through :func:`segment_recovery`,
stage 2 measures and shoots curves with :class:`CurveMetric`. This module and
:mod:`planner.sampling.tractor` are the only ones that import OMPL.
"""

from __future__ import annotations

import numpy as np
from ompl import base as ob

from planner.core.validate import is_finite_real
from planner.errors import ConfigError
from planner.model.curves import SegmentRecovery, path_from_states
from planner.model.path import Pose, Segment, wrap_angle

__all__ = [
    "CurveMetric",
]


# ---------------------------------------------------------- segment recovery


class _OmplCurve:
    """OMPL's curves as the two callables :class:`~planner.model.curves.SegmentRecovery` takes.

    The states are set once per edge: the recovery passes the same pose
    tuples for every point of one edge.
    """

    def __init__(self, space):
        self.space = space
        self.a = space.allocState()
        self.b = space.allocState()
        self.out = space.allocState()
        self.pa = self.pb = None

    def _set(self, pa, pb) -> None:
        if pa is not self.pa or pb is not self.pb:
            for st, p in ((self.a, pa), (self.b, pb)):
                st.setX(p[0])
                st.setY(p[1])
                st.setYaw(p[2])
            self.pa, self.pb = pa, pb

    def interpolate(self, pa, pb, t: float):
        self._set(pa, pb)
        self.space.interpolate(self.a, self.b, t, self.out)
        o = self.out
        return o.getX(), o.getY(), o.getYaw()

    def distance(self, pa, pb) -> float:
        self._set(pa, pb)
        return self.space.distance(self.a, self.b)


def segment_recovery(space, turning_radius: float) -> SegmentRecovery:
    """Segment recovery along the curves of an OMPL Dubins or Reeds-Shepp state space of that radius."""
    curve = _OmplCurve(space)
    return SegmentRecovery(curve.interpolate, curve.distance, turning_radius)


# ------------------------------------------------------- curves between poses


class CurveMetric:
    """OMPL's Dubins (forward) or Reeds-Shepp curves of one radius, for the chain search.

    Parameters
    ----------
    turning_radius : float
        Radius r (m) of the curves' arcs.
    allow_reverse : bool
        Reeds-Shepp (shortest with reverse segments) instead of forward Dubins.
    screen : callable, optional
        A cheap test of a curve before :meth:`segments` recovers its segments
        (bisection, milliseconds a curve): called with poses of the curve
        (M, 3) ``screen.spacing`` metres apart (the start left out, the end
        in), False when they prove the curve of no use to the caller, who
        then gets no segments (``()``) and :attr:`refused_length` the
        curve's length (m; 0 after any other call), to account for it as
        though its segments had been tried.

    Examples
    --------
    >>> m = CurveMetric(2.0, allow_reverse=False)
    >>> round(float(m.distances(np.array([[0.0, 0.0, 0.0]]), Pose(5.0, 0.0, 0.0))[0]), 9)
    5.0
    >>> [(s.curvature, s.direction, round(s.length, 6)) for s in m.segments(Pose(0, 0, 0), Pose(5, 0, 0))]
    [(0.0, 1, 5.0)]
    """

    def __init__(self, turning_radius: float, allow_reverse: bool, screen=None):
        if not (is_finite_real(turning_radius) and turning_radius > 0):
            raise ConfigError("turning_radius", turning_radius, "must be a positive number of metres")
        self.turning_radius = float(turning_radius)
        self.allow_reverse = bool(allow_reverse)
        r = self.turning_radius
        self._space = ob.ReedsSheppStateSpace(r) if allow_reverse else ob.DubinsStateSpace(r, isSymmetric=False)
        self._a, self._b = self._space.allocState(), self._space.allocState()
        self._out = self._space.allocState()
        self._total = 0.0
        self.screen = screen
        self.refused_length = 0.0

    def distances(self, starts: np.ndarray, goal: Pose) -> np.ndarray:
        """Length (m) of the shortest curve from each pose ``starts`` (N, 3) to ``goal``."""
        a, b, dist = self._a, self._b, self._space.distance
        b.setX(float(goal.x))
        b.setY(float(goal.y))
        b.setYaw(float(wrap_angle(goal.yaw)))
        starts = np.asarray(starts, float).reshape(-1, 3)
        out = np.empty(len(starts))
        for k, (x, y, yaw) in enumerate(starts.tolist()):
            a.setX(x)
            a.setY(y)
            a.setYaw(float(wrap_angle(yaw)))
            out[k] = dist(a, b)
        return out

    def poses(self, start: Pose, goal: Pose, spacing: float) -> np.ndarray:
        """Poses (M, 3) along the shortest curve from ``start`` to ``goal`` at most ``spacing`` (m) apart.

        The start is left out and the goal is the last; none when the poses coincide.
        """
        a, b, out, space = self._a, self._b, self._out, self._space
        for st, p in ((a, start), (b, goal)):
            st.setX(float(p.x))
            st.setY(float(p.y))
            st.setYaw(float(wrap_angle(p.yaw)))
        total = self._total = space.distance(a, b)
        if not total > 0:
            return np.zeros((0, 3))
        n = max(1, int(np.ceil(total / spacing)))
        poses = np.empty((n, 3))
        for i in range(n):
            space.interpolate(a, b, (i + 1) / n, out)
            poses[i] = out.getX(), out.getY(), out.getYaw()
        return poses

    def segments(self, start: Pose, goal: Pose) -> tuple[Segment, ...]:
        """The shortest curve from ``start`` to ``goal`` as exact constant-curvature segments.

        ``()`` when the curve has no length or the :attr:`screen` refuses it.
        """
        self.refused_length = 0.0
        if self.screen is not None and not self.screen(self.poses(start, goal, self.screen.spacing)):
            self.refused_length = self._total
            return ()
        path = path_from_states(segment_recovery(self._space, self.turning_radius), start,
                                [(float(p.x), float(p.y), float(wrap_angle(p.yaw))) for p in (start, goal)])
        return tuple(s for s in path.segments if s.length > 0.0)
