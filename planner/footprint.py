"""Cheap, conservative clearance bounds for rectangular footprints.

This module needs only numpy and a :class:`~planner.maps.OccupancyGrid`; it
does not import fcl, so a planner's hot path can use it without the exact
collision world.  The bound is *sound*: when it is positive the box is
certainly collision-free, with at least that much clearance.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from planner.errors import VehicleError
from planner.maps import OccupancyGrid

__all__ = ["covering_circles", "clearance_lower_bound"]

# Absorbs floating-point rounding in the distance field and the point
# transforms, so the bound stays below the exact distance in the worst case
# where both half-diagonal allowances are tight.
_ROUNDING_SLACK = 1e-9


def _half_size(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise VehicleError(name, value, "must be a number [m]")
    value = float(value)
    if not math.isfinite(value) or value <= 0:
        raise VehicleError(name, value, "must be a finite length > 0 [m]")
    return value


def covering_circles(half_length: float, half_width: float, n: int | None = None) -> tuple[np.ndarray, float]:
    """Equal circles on a box's long axis whose union covers the box.

    The box ``[-half_length, half_length] x [-half_width, half_width]`` is cut
    into ``k`` equal slabs across its length; each slab's circumscribed circle
    is centred on the slab, so the covering radius is
    ``r = sqrt((half_length / k)**2 + half_width**2)``.

    Parameters
    ----------
    half_length, half_width : float
        Half sizes of the box [m] along and across its heading.
    n : int, optional
        Number of circles ``k``; default ``ceil(half_length / half_width)``, which
        keeps each slab no longer than the box is wide (``r <= sqrt(2) * half_width``).

    Returns
    -------
    offsets : numpy.ndarray
        ``(k,)`` circle centres along the heading from the box centre [m], read-only.
    radius : float
        Covering radius ``r`` [m].
    """
    hl = _half_size("half_length", half_length)
    hw = _half_size("half_width", half_width)
    if n is None:
        k = max(1, math.ceil(hl / hw - 1e-12))
    elif isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise VehicleError("n", n, "must be a whole number of circles >= 1")
    else:
        k = int(n)
    return _circles(hl, hw, k)


@functools.lru_cache(maxsize=256)
def _circles(hl: float, hw: float, k: int) -> tuple[np.ndarray, float]:
    # Cached: a planner asks for the same few unit sizes millions of times.
    step = hl / k
    offsets = -hl + step * (2.0 * np.arange(k) + 1.0)
    offsets.setflags(write=False)
    return offsets, math.hypot(step, hw)


def clearance_lower_bound(
    grid: OccupancyGrid,
    centers: np.ndarray,
    yaws: np.ndarray,
    half_length: float,
    half_width: float,
    n: int | None = None,
) -> np.ndarray:
    """A lower bound on each oriented box's clearance, from the grid's distance field.

    ``bound = min_i distance_at(center + offset_i * heading) - r - resolution * sqrt(2)``,
    with circles from :func:`covering_circles`.

    Parameters
    ----------
    grid : OccupancyGrid
    centers : array_like, shape (N, 2)
        Box centres [m].
    yaws : array_like, shape (N,)
        Box headings [rad].
    half_length, half_width : float
        Box half sizes [m].
    n : int, optional
        Number of covering circles (see :func:`covering_circles`).

    Returns
    -------
    numpy.ndarray
        ``(N,)`` [m].  For a box that is free, the bound is at most its exact
        distance to the obstacles (occupied cells and the world outside the map);
        for a box that overlaps them, the bound is at most 0.  So ``bound > 0``
        proves the box collision-free; ``bound <= 0`` decides nothing.

    Notes
    -----
    Every point of the box is within ``r`` of a circle centre, and clearance is
    1-Lipschitz, so the box's clearance is at least the smallest centre
    clearance minus ``r``.  The distance field is measured between cell
    centres and looked up in the cell containing the point; the true clearance
    of a point is at least the field value minus one cell diagonal (half for
    the point's place in its cell, half for the extent of the nearest obstacle
    cell), which is what is subtracted.
    """
    offsets, radius = covering_circles(half_length, half_width, n)
    centers = np.asarray(centers, dtype=float).reshape(-1, 2)
    yaws = np.asarray(yaws, dtype=float).reshape(-1)
    heading = np.empty((yaws.shape[0], 1, 2))
    np.cos(yaws, out=heading[:, 0, 0])
    np.sin(yaws, out=heading[:, 0, 1])
    points = offsets[:, None] * heading
    points += centers[:, None, :]
    nearest = grid.distance_at(points).min(axis=1)
    return nearest - (radius + grid.resolution * math.sqrt(2.0) + _ROUNDING_SLACK)
