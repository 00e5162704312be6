"""Example maps and start/goal queries, built from a few shapes in numpy.

Each map is a real scenario for a tractor pulling trailers (see
:data:`DESCRIPTIONS`); :data:`QUERIES` holds start/goal poses ``(x [m], y [m],
yaw [rad])`` in free space, each with at least 2.5 m clearance along the 12 m
behind it, where the trailers stand (``parking``, sized for a small AGV and
its cart, keeps 0.6 m along the 2.5 m behind).

Run ``python -m planner.io.scenarios OUTDIR [NAME ...]`` to write ``NAME.yaml``,
``NAME.pgm`` and ``NAME.queries.yaml`` (yaw in degrees) per map, plus a
``README.md``.  The repository's ``maps/`` folder is written this way.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from planner.io.mapio import save_map
from planner.model.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid

__all__ = ["MAP_NAMES", "DESCRIPTIONS", "QUERIES", "build", "build_all", "write_scenarios", "main"]

Pose = tuple[float, float, float]

# Thresholds of the classic ROS example: map_saver's unknown grey (205) reads
# back as unknown only with free_thresh below 1 - 205/255 = 0.196.
_OCCUPIED_THRESH = 0.65
_FREE_THRESH = 0.196


class _Canvas:
    """A grid being drawn in world metres (origin at the lower-left corner, no yaw)."""

    def __init__(self, width: float, height: float, resolution: float, fill: int = FREE):
        self.resolution = resolution
        self.values = np.full((round(height / resolution), round(width / resolution)), fill, dtype=np.int8)

    def _span(self, lo: float, hi: float, size: int) -> slice:
        # Cells whose centres fall inside [lo, hi].
        a = max(0, math.ceil(lo / self.resolution - 0.5 - 1e-9))
        b = min(size, math.floor(hi / self.resolution - 0.5 + 1e-9) + 1)
        return slice(a, max(a, b))

    def rect(self, x0: float, y0: float, x1: float, y1: float, value: int = OCCUPIED) -> None:
        rows, cols = self.values.shape
        self.values[self._span(y0, y1, rows), self._span(x0, x1, cols)] = value

    def _window(self, x0: float, y0: float, x1: float, y1: float):
        rows, cols = self.values.shape
        rs, cs = self._span(y0, y1, rows), self._span(x0, x1, cols)
        y = (np.arange(rs.start, rs.stop) + 0.5) * self.resolution
        x = (np.arange(cs.start, cs.stop) + 0.5) * self.resolution
        return rs, cs, x[None, :], y[:, None]

    def disk(self, cx: float, cy: float, r: float, value: int = OCCUPIED) -> None:
        rs, cs, x, y = self._window(cx - r, cy - r, cx + r, cy + r)
        inside = (x - cx) ** 2 + (y - cy) ** 2 <= r * r
        self.values[rs, cs][inside] = value

    def ellipse(self, cx: float, cy: float, ax: float, ay: float, value: int = OCCUPIED) -> None:
        rs, cs, x, y = self._window(cx - ax, cy - ay, cx + ax, cy + ay)
        inside = ((x - cx) / ax) ** 2 + ((y - cy) / ay) ** 2 <= 1.0
        self.values[rs, cs][inside] = value

    def band(self, points: list[tuple[float, float]], half_width: float, value: int = FREE) -> None:
        """Every cell within ``half_width`` of a polyline (densely sampled arcs included)."""
        pts = np.asarray(points, dtype=float)
        lo, hi = pts.min(axis=0) - half_width, pts.max(axis=0) + half_width
        rs, cs, x, y = self._window(lo[0], lo[1], hi[0], hi[1])
        best = np.full((y.shape[0], x.shape[1]), np.inf)
        for (ax, ay), (bx, by) in zip(pts[:-1], pts[1:]):
            dx, dy = bx - ax, by - ay
            if dx == 0.0 and dy == 0.0:
                continue
            t = np.clip(((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
            best = np.minimum(best, np.hypot(x - ax - t * dx, y - ay - t * dy))
        self.values[rs, cs][best <= half_width] = value

    def border(self, thickness: float) -> None:
        h, w = self.values.shape[0] * self.resolution, self.values.shape[1] * self.resolution
        self.rect(0, 0, w, thickness)
        self.rect(0, h - thickness, w, h)
        self.rect(0, 0, thickness, h)
        self.rect(w - thickness, 0, w, h)

    def grid(self) -> OccupancyGrid:
        return OccupancyGrid(
            values=self.values,
            resolution=self.resolution,
            origin=(0.0, 0.0, 0.0),
            occupied_thresh=_OCCUPIED_THRESH,
            free_thresh=_FREE_THRESH,
        )


def _arc(cx: float, cy: float, r: float, a0_deg: float, a1_deg: float, step: float = 0.05):
    """Points on a circular arc, spaced ``step`` metres apart."""
    a0, a1 = math.radians(a0_deg), math.radians(a1_deg)
    n = max(2, math.ceil(abs(a1 - a0) * r / step) + 1)
    return [(cx + r * math.cos(a), cy + r * math.sin(a)) for a in np.linspace(a0, a1, n)]


def _warehouse() -> OccupancyGrid:
    # 60 x 40 m hall.  Bottom: a staging area.  Middle: seven 4.4 m aisles
    # between 2.4 m racks, ending in a 4.5 m cross aisle; turning from an aisle
    # into the cross aisle is the aisle-to-aisle 90 degree corner where the
    # trailers of a tugger train cut the inside rack corner (4 carts off-track
    # by ~2.4 m at the train's minimum radius).  The cross aisle leads west
    # into a bay that is reachable only that way.
    c = _Canvas(60.0, 40.0, 0.05)
    c.border(0.3)
    c.rect(0.3, 10.3, 14.3, 11.3)  # wall between staging and the bay
    pitch = 6.8  # rack 2.4 m + aisle 4.4 m
    for k in range(7):
        x0 = 14.3 + pitch * k
        c.rect(x0, 10.3, x0 + 2.4, 26.0)  # rack k; aisle k is east of it
    # Block storage north of the cross aisle, with 1.4 m pick gaps too narrow to drive.
    for j in range(4):
        y0 = 30.5 + 2.5 * j
        c.rect(14.3, y0, 59.7, min(y0 + 1.1, 39.7))
    c.rect(14.3, 30.5, 16.0, 39.7)
    # Building columns in front of every other rack, pallets parked at the west end.
    for k in (1, 3, 5):
        x = 15.5 + pitch * k
        c.rect(x - 0.25, 9.8, x + 0.25, 10.3)
    c.rect(0.3, 0.3, 2.5, 4.5)
    return c.grid()


def _yard() -> OccupancyGrid:
    # 80 x 60 m loading yard: warehouse building with eight 6 m dock bays along
    # the north side, parked semitrailers and containers, light poles.
    c = _Canvas(80.0, 60.0, 0.1)
    c.border(0.2)
    c.rect(8.0, 50.0, 72.0, 59.8)  # building
    for i in range(9):
        x = 14.0 + 6.0 * i
        c.rect(x - 0.15, 46.0, x + 0.15, 50.0)  # dock bay dividers
    for i in range(3):
        x0 = 1.0 + 3.6 * i
        c.rect(x0, 10.0, x0 + 2.6, 23.6)  # parked semitrailers on the west fence
    for i in range(2):
        x0 = 74.5 - 3.6 * i
        c.rect(x0, 14.0, x0 + 2.6, 27.6)  # parked semitrailers on the east fence
    c.rect(58.0, 3.0, 70.2, 5.44)  # two stacked 40 ft containers
    c.rect(58.0, 6.0, 64.1, 8.44)  # a 20 ft container
    c.rect(36.0, 0.2, 39.0, 3.0)  # gatehouse
    for x, y in ((25.0, 28.0), (45.0, 28.0), (62.0, 36.0)):
        c.rect(x - 0.2, y - 0.2, x + 0.2, y + 0.2)  # light poles
    c.rect(0.2, 40.0, 6.0, 46.0)  # waste compactor
    return c.grid()


def _farm() -> OccupancyGrid:
    # 100 x 80 m farm: farmyard with barn, sheds, silos and a house in the
    # west; a 15 m lane along the field's west fence (a farm tractor at its
    # ~7 m minimum radius needs ~13 m to turn into the gate); the field is entered
    # through a 4.5 m gate that the lane meets at right angles, narrower than a
    # train's swept width in a tight turn, so the train must straighten first.
    c = _Canvas(100.0, 80.0, 0.1)
    c.border(0.2)
    c.rect(5.0, 30.0, 25.0, 42.0)  # barn
    c.rect(24.0, 55.0, 37.0, 65.0)  # machine shed
    c.rect(5.0, 60.0, 15.0, 72.0)  # farmhouse
    c.rect(30.0, 18.0, 42.0, 24.0)  # workshop
    c.disk(36.0, 38.0, 3.0)  # silos
    c.disk(36.0, 46.0, 3.0)
    c.disk(20.0, 20.0, 2.5)  # manure pit
    c.rect(39.8, 28.0, 40.2, 79.8)  # hedge on the lane's west side
    gate_lo, gate_hi = 37.75, 42.25
    c.rect(54.9, 0.2, 55.1, gate_lo)  # field fence with the gate
    c.rect(54.9, gate_hi, 55.1, 79.8)
    for x, y in ((80.0, 20.0), (90.0, 65.0)):
        c.disk(x, y, 1.5)  # trees in the field
    return c.grid()


def _sbend() -> OccupancyGrid:
    # 50 x 30 m: two rooms joined by an S-bend corridor 4 m wide with 6 m
    # centre-line radius (inner wall radius 4 m).
    c = _Canvas(50.0, 30.0, 0.05, fill=OCCUPIED)
    c.rect(0.3, 0.3, 17.5, 11.5, FREE)  # west room
    c.rect(32.0, 10.0, 49.7, 29.7, FREE)  # east room
    centre = [(17.0, 5.0), (18.0, 5.0)]
    centre += _arc(18.0, 11.0, 6.0, -90.0, 0.0)
    centre += [(24.0, 13.0)]
    centre += _arc(30.0, 13.0, 6.0, 180.0, 90.0)
    centre += [(32.5, 19.0)]
    c.band(centre, 2.0, FREE)
    return c.grid()


def _open_field() -> OccupancyGrid:
    # 200 x 200 m meadow, almost empty: trees, a pond, bale stacks, pylons, and
    # an unmapped patch (unknown cells, obstacles by default).
    c = _Canvas(200.0, 200.0, 0.1)
    for x, y, r in ((60.0, 60.0, 2.5), (75.0, 140.0, 3.0), (130.0, 95.0, 2.0), (150.0, 40.0, 1.5), (40.0, 170.0, 2.0)):
        c.disk(x, y, r)
    c.ellipse(110.0, 150.0, 14.0, 8.0)  # pond
    c.rect(95.0, 60.0, 107.0, 62.4)  # bale stacks
    c.rect(95.0, 64.0, 107.0, 66.4)
    for x in (30.0, 100.0, 170.0):
        c.rect(x - 0.5, 110.0 - 0.5, x + 0.5, 110.0 + 0.5)  # pylon footings
    c.rect(160.0, 160.0, 185.0, 185.0, UNKNOWN)
    return c.grid()


def _parking() -> OccupancyGrid:
    # 24 x 14 m cart parking hall for a small tow AGV: eight 1.4 m wide slots
    # between 0.1 m rails along the north wall and four along the east wall,
    # each 1.8 m deep (a 1.2 x 0.8 m cart parks with 0.3 m either side), a
    # 10 m lane between them and a row of shelving on the south wall, and
    # three building columns in the lane. The cart is reversed into a slot.
    c = _Canvas(24.0, 14.0, 0.05)
    c.border(0.2)
    for j in range(9):
        x = PARKING_NORTH_RAILS_X0 + PARKING_SLOT_PITCH * j
        c.rect(x - 0.05, 13.8 - PARKING_SLOT_DEPTH, x + 0.05, 13.8)  # north slot rails
    for j in range(5):
        y = PARKING_EAST_RAILS_Y0 + PARKING_SLOT_PITCH * j
        c.rect(23.8 - PARKING_SLOT_DEPTH, y - 0.05, 23.8, y + 0.05)  # east slot rails
    c.rect(0.2, 0.2, 20.0, 1.2)  # shelving along the south wall
    for x in (7.0, 13.0, 19.0):
        c.rect(x - 0.2, 3.3, x + 0.2, 3.7)  # columns
    return c.grid()


#: Parking map geometry (m): the north slots' first rail, the east slots' lowest rail,
#: the rail pitch and the slot depth (from the wall's inner face at y = 13.8 / x = 23.8).
PARKING_NORTH_RAILS_X0 = 4.0
PARKING_EAST_RAILS_Y0 = 3.0
PARKING_SLOT_PITCH = 1.5
PARKING_SLOT_DEPTH = 1.8


_BUILDERS: dict[str, Callable[[], OccupancyGrid]] = {
    "warehouse": _warehouse,
    "yard": _yard,
    "farm": _farm,
    "sbend": _sbend,
    "open_field": _open_field,
    "parking": _parking,
}
MAP_NAMES: tuple[str, ...] = tuple(_BUILDERS)

DESCRIPTIONS: dict[str, str] = {
    "warehouse": (
        "60x40 m at 0.05 m: staging area, 4.4 m rack aisles meeting a 4.5 m cross aisle at 90 degrees; "
        "a tugger train that follows a tight tractor path cuts the inside rack corner with its trailers."
    ),
    "yard": (
        "80x60 m at 0.1 m: loading yard with eight 6 m dock bays along the building, parked semitrailers, "
        "containers and light poles; pre-dock goal poses."
    ),
    "farm": (
        "100x80 m at 0.1 m: farmyard buildings and silos, a 15 m lane meeting a 4.5 m field gate at right "
        "angles; the gate is narrower than the train's swept width in a tight turn."
    ),
    "sbend": "50x30 m at 0.05 m: two rooms joined by a 4 m wide S-bend corridor (6 m centre-line radius).",
    "open_field": (
        "200x200 m at 0.1 m: nearly empty meadow with trees, a pond, bale stacks and an unknown patch; "
        "long queries and large-map speed."
    ),
    "parking": (
        "24x14 m at 0.05 m: cart parking for a small tow AGV, eight 1.4 m slots on the north wall and four "
        "on the east wall (1.8 m deep), a 10 m lane with columns; carts are reversed into the slots."
    ),
}


def _pose(x: float, y: float, yaw_deg: float) -> Pose:
    return (x, y, math.radians(yaw_deg))


QUERIES: dict[str, list[tuple[Pose, Pose]]] = {
    "warehouse": [
        # Up an aisle, west along the cross aisle (the corner-cutting turn), into the bay.
        (_pose(18.0, 5.3, 0.0), _pose(7.0, 30.0, 90.0)),
        # Already in aisle 0: one left turn round the inside rack corner into the cross aisle.
        (_pose(18.9, 16.0, 90.0), _pose(8.0, 28.25, 180.0)),
        # From the bay back to the staging area.
        (_pose(7.0, 26.0, 90.0), _pose(42.0, 5.3, 0.0)),
        # Along the staging area.
        (_pose(18.0, 5.3, 0.0), _pose(52.0, 5.3, 0.0)),
    ],
    "yard": [
        # Entrance to a pre-dock pose facing the bay.
        (_pose(30.0, 12.0, 0.0), _pose(29.0, 33.0, 90.0)),
        # Pull away from one dock, line up at another facing away (trailers toward the dock).
        (_pose(41.0, 33.0, 90.0), _pose(59.0, 33.0, -90.0)),
        # From the docks back out past the parked trailers.
        (_pose(23.0, 33.0, -90.0), _pose(50.0, 12.0, 180.0)),
    ],
    "farm": [
        # Farmyard, up the lane, right-angle turn through the gate into the field.
        (_pose(20.0, 6.0, 0.0), _pose(75.0, 40.0, 0.0)),
        # Field back to the farmyard.
        (_pose(75.0, 40.0, 180.0), _pose(20.0, 6.0, 180.0)),
        # Around the barn and silos within the farmyard.
        (_pose(20.0, 6.0, 0.0), _pose(20.0, 50.0, 180.0)),
    ],
    "sbend": [
        (_pose(15.5, 5.0, 0.0), _pose(47.0, 23.5, 0.0)),
        (_pose(35.5, 19.0, 180.0), _pose(3.0, 6.0, 180.0)),
    ],
    "open_field": [
        (_pose(20.0, 20.0, 45.0), _pose(180.0, 120.0, 90.0)),
        (_pose(100.0, 20.0, 90.0), _pose(100.0, 180.0, 90.0)),
        (_pose(30.0, 100.0, 0.0), _pose(170.0, 60.0, -90.0)),
    ],
    # sized for the agv-cart preset (2.4 m from robot front to cart rear), not for 12 m trains
    "parking": [
        # Along the lane, past the columns.
        (_pose(3.5, 8.5, 0.0), _pose(19.0, 6.5, 0.0)),
        # Turn round in the lane.
        (_pose(5.0, 9.0, 0.0), _pose(6.0, 5.8, 180.0)),
        # From the lane to the front of the east slots, heading south.
        (_pose(10.0, 9.0, 0.0), _pose(20.0, 4.5, -90.0)),
    ],
}


def build(name: str) -> OccupancyGrid:
    """Build one example map.

    Parameters
    ----------
    name : str
        One of :data:`MAP_NAMES`.

    Returns
    -------
    OccupancyGrid
    """
    try:
        builder = _BUILDERS[name]
    except KeyError:
        raise KeyError(f"unknown scenario {name!r}; expected one of {', '.join(MAP_NAMES)}") from None
    return builder()


def build_all() -> dict[str, OccupancyGrid]:
    """Every example map, by name."""
    return {name: build(name) for name in MAP_NAMES}


def _queries_yaml(name: str) -> str:
    def pose(p: Pose) -> dict[str, float]:
        return {"x": float(p[0]), "y": float(p[1]), "yaw_deg": round(math.degrees(p[2]), 9)}

    doc = {
        "map": f"{name}.yaml",
        "queries": [{"start": pose(s), "goal": pose(g)} for s, g in QUERIES[name]],
    }
    header = f"# Start/goal poses for {name}: x, y in metres, yaw in degrees.\n"
    return header + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None)


def write_scenarios(outdir: str | Path, names: list[str] | None = None) -> list[Path]:
    """Write maps, their queries and a README into ``outdir``.

    Parameters
    ----------
    outdir : path-like
        Created if missing.
    names : list of str, optional
        Subset of :data:`MAP_NAMES`; default all.  The README always lists all.

    Returns
    -------
    list of pathlib.Path
        Files written.
    """
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for name in names or list(MAP_NAMES):
        grid = build(name)
        written.append(save_map(grid, out / f"{name}.yaml"))
        written.append(out / f"{name}.pgm")
        queries = out / f"{name}.queries.yaml"
        queries.write_text(_queries_yaml(name), encoding="utf-8")
        written.append(queries)
    readme = out / "README.md"
    lines = [
        "# Example maps",
        "",
        "Generated by `python -m planner.io.scenarios maps`; do not edit by hand.",
        "Each map is `NAME.yaml` + `NAME.pgm` (ROS map_server format) with start/goal",
        "queries in `NAME.queries.yaml` (x, y in metres, yaw in degrees).",
        "",
    ]
    lines += [f"- `{name}`: {DESCRIPTIONS[name]}" for name in MAP_NAMES]
    readme.write_text("\n".join(lines) + "\n", encoding="utf-8")
    written.append(readme)
    return written


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python -m planner.io.scenarios OUTDIR [NAME ...]``.

    Parameters
    ----------
    argv : list of str, optional
        Default ``sys.argv[1:]``.
    """
    parser = argparse.ArgumentParser(prog="python -m planner.io.scenarios", description=__doc__.splitlines()[0])
    parser.add_argument("outdir", type=Path, help="folder to write the maps into")
    parser.add_argument("names", nargs="*", metavar="NAME", help="maps to write: " + ", ".join(MAP_NAMES))
    args = parser.parse_args(argv)
    unknown = [n for n in args.names if n not in MAP_NAMES]
    if unknown:
        parser.error(f"unknown map {unknown[0]!r}; choose from {', '.join(MAP_NAMES)}")
    for path in write_scenarios(args.outdir, args.names or None):
        print(path)
    return 0


def write_map(name: str, outdir: str | Path) -> Path:
    """Write one example map (``NAME.yaml`` + ``NAME.pgm``) into ``outdir``; returns the YAML path."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    return save_map(build(name), out / f"{name}.yaml")


#: The scenario ``trailer-planner demo`` plans: from the staging area up an aisle, round the
#: inside rack corner into the cross aisle and into the bay, with the 4-cart tugger train.
DEMO: dict[str, Any] = {
    "map": "warehouse",
    "vehicle": "tugger-train",
    "query": 0,
    "what": "staging area -> bay, round a rack corner the trailers cut",
    # the tractor-only comparison's OMPL iterations: enough for BIT* to come near the tractor's shortest path
    # (about 47 m, hugging the rack corners), which is what makes the carts clip them
    "baseline_iterations": 4000,
}


if __name__ == "__main__":
    sys.exit(main())
