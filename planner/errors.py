"""One exception hierarchy for the whole library.

Bad input raises a subclass of :class:`InputError` that names the offending
field and value, so that the CLI can print a single line and exit with 2.
Planning outcomes ("no path found", "verification failed") are *not*
exceptions: they come back as result values with a status.
"""

from __future__ import annotations

import reprlib
from typing import Any

__all__ = [
    "TrailerPlannerError",
    "InputError",
    "VehicleError",
    "MapError",
    "PathError",
    "ConfigError",
    "OptionalDependencyError",
]


class TrailerPlannerError(Exception):
    """Base of every error this library raises on purpose."""


class InputError(TrailerPlannerError, ValueError):
    """Invalid user input: a field that is missing, unknown, or out of range.

    Parameters
    ----------
    field : str
        Dotted name of the offending field, e.g. ``"trailers[1].tongue"``.
    value : Any
        The value that was given (``None`` when the field is missing).
    reason : str
        What is wrong with it, phrased to follow "field = value: ".
    source : str, optional
        File or argument the value came from.
    """

    def __init__(self, field: str, value: Any, reason: str, source: str | None = None):
        self.field = field
        self.value = value
        self.reason = reason
        self.source = source
        where = f"{source}: " if source else ""
        # one line of bounded length whatever the value is (a huge or nested value, a newline)
        message = f"{where}{field} = {_short(value)}: {reason}"
        super().__init__(" ".join(message.split()))


_REPR = reprlib.Repr()
_REPR.maxstring = 80
_REPR.maxother = 80
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 6
_REPR.maxlevel = 3


def _short(value: Any) -> str:
    """``repr(value)`` cut to about 100 characters, safe for recursive or huge values."""
    try:
        text = _REPR.repr(value)
    except Exception:  # a value whose repr fails still gets a message
        text = f"<{type(value).__name__}>"
    return text if len(text) <= 120 else text[:117] + "..."


class VehicleError(InputError):
    """A vehicle description is malformed or physically impossible."""


class MapError(InputError):
    """An occupancy-grid map (YAML or image) cannot be read as given."""


class PathError(InputError):
    """A path file or path argument is malformed."""


class ConfigError(InputError):
    """A planner/verifier option or command-line argument is invalid."""


class OptionalDependencyError(TrailerPlannerError, ImportError):
    """A feature needs a package that is not installed (e.g. rerun-sdk)."""

    def __init__(self, package: str, feature: str):
        self.package = package
        self.feature = feature
        super().__init__(f"{feature} needs the '{package}' package: pip install '{package}'")
