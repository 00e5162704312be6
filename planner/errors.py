"""One exception hierarchy for the whole library.

Bad input raises a subclass of :class:`InputError` that names the offending
field and value, so that the CLI can print a single line and exit with 2.
Planning outcomes ("no path found", "verification failed") are *not*
exceptions: they come back as result values with a status.
"""

from __future__ import annotations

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
        super().__init__(f"{where}{field} = {value!r}: {reason}")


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
