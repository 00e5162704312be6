"""The vehicle: a tractor and n passive trailers, and how it is described in YAML.

Notation follows Martínez et al. (IEEE TCST 16(4), 2008) as summarised in
``shared/reference/kinematics.md``: unit 0 is the tractor, units 1..n are
trailers. Each unit has an axle reference point. ``hitch_offset`` of unit i-1
is L_(i-1)b, the distance from its axle *back* to hitch i (negative: the hitch
is ahead of the axle, like a fifth wheel). ``tongue`` of trailer i is L_if, from
hitch i back to trailer i's axle. Lengths are metres, angles radians; the YAML
edge carries degrees in fields that say so (``joint_limit_deg``).

Joint-angle sign (used everywhere in this package): theta_i = phi_i - phi_(i-1),
counter-clockwise positive, the deck's sign. In a steady left turn (curvature
> 0) every theta_i is negative.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .errors import VehicleError

__all__ = [
    "Body",
    "Tractor",
    "Trailer",
    "Vehicle",
    "load_vehicle",
    "vehicle_from_dict",
    "vehicle_to_dict",
    "preset_names",
]


@dataclass(frozen=True)
class Body:
    """A unit's body rectangle relative to its axle reference point (m).

    ``front`` is how far the body reaches ahead of the axle, ``rear`` how far
    behind it (either may be negative as long as ``front + rear > 0``).
    """

    front: float
    rear: float
    width: float

    @property
    def length(self) -> float:
        return self.front + self.rear

    @property
    def half_length(self) -> float:
        return 0.5 * (self.front + self.rear)

    @property
    def half_width(self) -> float:
        return 0.5 * self.width

    @property
    def center_offset(self) -> float:
        """Signed distance from the axle to the rectangle's centre, forward positive (m)."""
        return 0.5 * (self.front - self.rear)


@dataclass(frozen=True)
class Tractor:
    """The driven unit.

    Attributes
    ----------
    body : Body
    hitch_offset : float
        L_0b (m), axle to hitch 1, positive behind the axle.
    max_curvature : float
        Steering lock as a curvature (1/m); ``inf`` when not limited.
    """

    body: Body
    hitch_offset: float = 0.0
    max_curvature: float = math.inf


@dataclass(frozen=True)
class Trailer:
    """A passive trailer.

    Attributes
    ----------
    tongue : float
        L_if > 0 (m), hitch ahead to this trailer's axle.
    joint_limit : float
        theta_im (rad), mechanical limit of the joint ahead, a magnitude in (0, pi).
    body : Body
    hitch_offset : float
        L_ib (m), axle to the hitch behind (unused on the last trailer).
    hitch_region_radius : float or None
        Radius (m) of the disc around the hitch ahead inside which this trailer's
        body may overlap the towing unit's (a coupling: fifth wheel, drawbar
        eye). ``None``: computed from the straight chain, see
        :func:`planner.interunit.hitch_region_radius`.
    """

    tongue: float
    joint_limit: float
    body: Body
    hitch_offset: float = 0.0
    hitch_region_radius: float | None = None


@dataclass(frozen=True)
class Vehicle:
    """A tractor and its trailers (immutable and hashable, so analyses can be cached)."""

    name: str
    tractor: Tractor
    trailers: tuple[Trailer, ...] = ()
    description: str = ""

    @property
    def n_trailers(self) -> int:
        return len(self.trailers)

    @property
    def n_units(self) -> int:
        return 1 + len(self.trailers)

    @property
    def unit_names(self) -> tuple[str, ...]:
        """How reports and pictures name the units: ``("tractor", "trailer 1", ...)``."""
        return ("tractor",) + tuple(f"trailer {i}" for i in range(1, len(self.trailers) + 1))

    @property
    def bodies(self) -> tuple[Body, ...]:
        return (self.tractor.body,) + tuple(t.body for t in self.trailers)

    @cached_property
    def hitch_offsets(self) -> np.ndarray:
        """L_(i-1)b for i = 1..n, shape (n,) (m)."""
        units = (self.tractor,) + self.trailers[:-1]
        return np.array([u.hitch_offset for u in units][: self.n_trailers], dtype=float)

    @cached_property
    def tongues(self) -> np.ndarray:
        """L_if for i = 1..n, shape (n,) (m)."""
        return np.array([t.tongue for t in self.trailers], dtype=float)

    @cached_property
    def joint_limits(self) -> np.ndarray:
        """theta_im for i = 1..n, shape (n,) (rad)."""
        return np.array([t.joint_limit for t in self.trailers], dtype=float)

    @property
    def has_off_axle_inner_hitch(self) -> bool:
        """True when some hitch 1..n-1 is off-axle: the case needing the dynamic analysis."""
        return bool(np.any(self.hitch_offsets[: max(self.n_trailers - 1, 0)] != 0.0))

    @property
    def total_length(self) -> float:
        """Length of the straight chain from the tractor's front to the last rear (m)."""
        front = self.tractor.body.front
        x_axle, rear = 0.0, self.tractor.body.rear
        for lb, trailer in zip(self.hitch_offsets, self.trailers):
            x_axle = x_axle - lb - trailer.tongue
            rear = max(rear, -(x_axle - trailer.body.rear))
        return front + rear


# ---------------------------------------------------------------- YAML edge

_TRACTOR_KEYS = {"front", "rear", "width", "hitch_offset", "max_curvature"}
_TRACTOR_REQUIRED = {"front", "rear", "width"}
_TRAILER_KEYS = {
    "tongue", "hitch_offset", "joint_limit_deg", "front", "rear", "width", "hitch_region_radius",
}
_TRAILER_REQUIRED = {"tongue", "joint_limit_deg", "front", "rear", "width"}
_TOP_KEYS = {"name", "description", "tractor", "trailers"}


def _number(value: Any, field_name: str, source: str | None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise VehicleError(field_name, value, "must be a number", source)
    value = float(value)
    if not math.isfinite(value):
        raise VehicleError(field_name, value, "must be finite", source)
    return value


def _check_keys(data: Any, allowed: set[str], required: set[str], where: str, source):
    if not isinstance(data, Mapping):
        raise VehicleError(where, data, "must be a mapping of keys to values", source)
    unknown = sorted(set(data) - allowed)
    if unknown:
        name = f"{where}.{unknown[0]}" if where else unknown[0]
        raise VehicleError(
            name, data[unknown[0]], f"unknown key (allowed: {', '.join(sorted(allowed))})", source
        )
    for key in sorted(required):
        if key not in data:
            name = f"{where}.{key}" if where else key
            raise VehicleError(name, None, "is required", source)


def _body(data: Mapping, where: str, source) -> Body:
    front = _number(data["front"], f"{where}.front", source)
    rear = _number(data["rear"], f"{where}.rear", source)
    width = _number(data["width"], f"{where}.width", source)
    if width <= 0:
        raise VehicleError(f"{where}.width", width, "must be > 0", source)
    if front + rear <= 0:
        raise VehicleError(f"{where}.rear", rear, "front + rear (the body length) must be > 0", source)
    return Body(front, rear, width)


def vehicle_from_dict(data: Any, source: str | None = None) -> Vehicle:
    """Build a :class:`Vehicle` from the YAML mapping; unknown keys are errors.

    Parameters
    ----------
    data : mapping
        The parsed vehicle YAML (lengths in m, angles in degrees where the key says so).
    source : str, optional
        Where it came from, for error messages.

    Raises
    ------
    VehicleError
        Naming the field and value of the first problem found.
    """
    _check_keys(data, _TOP_KEYS, {"tractor"}, "", source)
    name = data.get("name", Path(source).stem if source else "vehicle")
    if not isinstance(name, str) or not name:
        raise VehicleError("name", name, "must be a non-empty string", source)
    description = data.get("description", "")
    if not isinstance(description, str):
        raise VehicleError("description", description, "must be a string", source)

    t = data["tractor"]
    _check_keys(t, _TRACTOR_KEYS, _TRACTOR_REQUIRED, "tractor", source)
    max_curvature = math.inf
    if t.get("max_curvature") is not None:
        max_curvature = _number(t["max_curvature"], "tractor.max_curvature", source)
        if max_curvature <= 0:
            raise VehicleError("tractor.max_curvature", max_curvature, "must be > 0 (1/m)", source)
    tractor = Tractor(
        body=_body(t, "tractor", source),
        hitch_offset=_number(t.get("hitch_offset", 0.0), "tractor.hitch_offset", source),
        max_curvature=max_curvature,
    )

    raw_trailers = data.get("trailers", []) or []
    if not isinstance(raw_trailers, list):
        raise VehicleError("trailers", raw_trailers, "must be a list", source)
    trailers = []
    for k, tr in enumerate(raw_trailers):
        where = f"trailers[{k}]"
        _check_keys(tr, _TRAILER_KEYS, _TRAILER_REQUIRED, where, source)
        tongue = _number(tr["tongue"], f"{where}.tongue", source)
        if tongue <= 0:
            raise VehicleError(f"{where}.tongue", tongue, "must be > 0 (m)", source)
        limit_deg = _number(tr["joint_limit_deg"], f"{where}.joint_limit_deg", source)
        if not 0 < limit_deg < 180:
            raise VehicleError(f"{where}.joint_limit_deg", limit_deg, "must be in (0, 180) degrees", source)
        region = tr.get("hitch_region_radius")
        if region is not None:
            region = _number(region, f"{where}.hitch_region_radius", source)
            if region < 0:
                raise VehicleError(f"{where}.hitch_region_radius", region, "must be >= 0 (m)", source)
        trailers.append(
            Trailer(
                tongue=tongue,
                joint_limit=math.radians(limit_deg),
                body=_body(tr, where, source),
                hitch_offset=_number(tr.get("hitch_offset", 0.0), f"{where}.hitch_offset", source),
                hitch_region_radius=region,
            )
        )
    return Vehicle(name=name, tractor=tractor, trailers=tuple(trailers), description=description)


def vehicle_to_dict(vehicle: Vehicle) -> dict:
    """The YAML/JSON mapping of a vehicle (degrees at this edge); inverse of :func:`vehicle_from_dict`.

    Parameters
    ----------
    vehicle : Vehicle
    """
    tr = vehicle.tractor
    out: dict[str, Any] = {
        "name": vehicle.name,
        "tractor": {
            "front": tr.body.front,
            "rear": tr.body.rear,
            "width": tr.body.width,
            "hitch_offset": tr.hitch_offset,
            "max_curvature": None if math.isinf(tr.max_curvature) else tr.max_curvature,
        },
        "trailers": [],
    }
    if vehicle.description:
        out["description"] = vehicle.description
    for t in vehicle.trailers:
        item = {
            "tongue": t.tongue,
            "hitch_offset": t.hitch_offset,
            "joint_limit_deg": math.degrees(t.joint_limit),
            "front": t.body.front,
            "rear": t.body.rear,
            "width": t.body.width,
        }
        if t.hitch_region_radius is not None:
            item["hitch_region_radius"] = t.hitch_region_radius
        out["trailers"].append(item)
    return out


def preset_names() -> list[str]:
    """Names of the bundled vehicle presets."""
    folder = resources.files("planner") / "presets"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def _read_yaml(text: str, source: str):
    import yaml

    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        line = getattr(getattr(exc, "problem_mark", None), "line", None)
        where = f"line {line + 1}" if line is not None else "file"
        raise VehicleError(where, source, f"is not valid YAML ({getattr(exc, 'problem', exc)})") from None


def load_vehicle(spec: str | Path | Vehicle) -> Vehicle:
    """Load a vehicle from a preset name or a YAML file path.

    Parameters
    ----------
    spec : str, Path or Vehicle
        A name from :func:`preset_names`, or a path to a YAML file.

    Examples
    --------
    >>> v = load_vehicle("auriga-alpha-like")
    >>> v.n_trailers, float(v.tongues[0])
    (2, 0.991)
    """
    if isinstance(spec, Vehicle):
        return spec
    text_spec = str(spec)
    if text_spec in preset_names():
        ref = resources.files("planner") / "presets" / f"{text_spec}.yaml"
        return vehicle_from_dict(_read_yaml(ref.read_text(), text_spec), source=f"preset {text_spec}")
    path = Path(text_spec)
    if not path.suffix and not path.exists():
        raise VehicleError(
            "vehicle", text_spec, f"is neither a preset ({', '.join(preset_names())}) nor a file"
        )
    try:
        text = path.read_text()
    except OSError as exc:
        raise VehicleError("vehicle", text_spec, f"cannot be read ({exc.strerror or exc})") from None
    return vehicle_from_dict(_read_yaml(text, text_spec), source=text_spec)


def with_trailers(vehicle: Vehicle, trailers: tuple[Trailer, ...]) -> Vehicle:
    """A copy of ``vehicle`` with a different trailer tuple (for scaling studies)."""
    return replace(vehicle, trailers=tuple(trailers))
