"""What recordings and pictures share: unit colours, path and violation colours, sampling.

A unit, a driving direction or a kind of violation looks the same in a rerun
recording (:mod:`viz.recording`) and in a picture (:mod:`viz.plots`); both
sample the chain at the same nodes. This module imports neither rerun nor
matplotlib.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "SAMPLE_SPACING",
    "UNIT_COLOURS",
    "PATH_FORWARD",
    "PATH_REVERSE",
    "VIOLATION_COLOURS",
    "ATTEMPT_COLOUR",
    "BASELINE_COLOUR",
    "FORBIDDEN_COLOUR",
    "shown_attempts",
    "unit_colour",
    "unit_slug",
    "sample_indices",
    "mm_keys",
]

SAMPLE_SPACING = 0.05  # m of tractor travel between logged steps

# One colour per unit, shared with viz.plots so a unit looks the same everywhere
# (tab10 without its grey, which the occupancy map already uses).
UNIT_COLOURS = (
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (188, 189, 34), (23, 190, 207),
)
PATH_FORWARD = (20, 60, 220)
PATH_REVERSE = (200, 0, 160)
VIOLATION_COLOURS = {
    "joint_limit": (230, 120, 0),
    "unit_obstacle": (220, 0, 0),
    "unit_unit": (160, 0, 200),
    "outside_map": (120, 0, 0),
}
ATTEMPT_COLOUR = (110, 110, 110)
BASELINE_COLOUR = (225, 120, 0)  # the tractor planned alone: orange, apart from the attempts' grey
FORBIDDEN_COLOUR = (230, 60, 60)


def shown_attempts(result) -> tuple:
    """The attempts of a plan that its picture and its recording show, in order (empty: none to show).

    Every candidate that failed verification, even when it is the only
    attempt (stage 1's first candidate failed, stage 2 found the path): it
    is what the plan had to get past. And every attempt when the repair loop
    ran (more than one), with its forbidden discs.
    """
    attempts = tuple(getattr(result, "attempts", ()) or ())
    if len(attempts) > 1:
        return attempts
    returned = getattr(result, "report", None)
    return tuple(a for a in attempts if a.report is not None and a.report is not returned and not a.report.passed)


def unit_colour(unit: int) -> tuple[int, int, int]:
    """RGB (0-255) of unit ``unit`` (0: tractor), shared by recordings and plots."""
    return UNIT_COLOURS[unit % len(UNIT_COLOURS)]


def unit_slug(name: str) -> str:
    """An entity-path part for a unit name (``"trailer 1"`` -> ``"trailer_1"``)."""
    return "".join(c if c.isalnum() else "_" for c in name.strip().lower()) or "unit"


# ---------------------------------------------------------------- sampling


def sample_indices(s: np.ndarray, spacing: float = SAMPLE_SPACING) -> np.ndarray:
    """Indices of the nodes to log: the first node at or past every ``spacing`` of ``s``, and the last.

    Parameters
    ----------
    s : ndarray (N,)
        Non-decreasing arc length (m).
    spacing : float
        Distance between logged nodes (m).

    Returns
    -------
    ndarray of int
        Increasing indices with distinct millimetre keys ``round(1000 s)``.
    """
    s = np.asarray(s, float)
    if len(s) == 0:
        return np.zeros(0, int)
    marks = np.arange(s[0], s[-1], spacing)
    # a node within 1 µm below a mark counts as reaching it (s is a float sum)
    idx = np.unique(np.concatenate([np.searchsorted(s, marks - 1e-6, side="left"), [len(s) - 1]]))
    # two nodes closer than 1 mm would share a timeline key: keep the later one
    keys = mm_keys(s[idx])
    keep = np.concatenate([keys[1:] != keys[:-1], [True]])
    return idx[keep]


def mm_keys(s) -> np.ndarray:
    """Arc lengths (m) as integer millimetres, the keys of the ``s_mm`` timeline."""
    return np.round(np.asarray(s, float) * 1000.0).astype(np.int64)
