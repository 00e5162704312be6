"""Rerun recordings of steering limits, verifications and plans, for review.

Each ``record_*`` function builds its own explicit :class:`rerun.RecordingStream`
(no global rerun state is touched), logs everything a reviewer needs, and writes
one ``.rrd`` file atomically, with a default blueprint: the map seen from above
next to time-series plots. The entity paths are listed in ``viz/ENTITIES.md``.

Choices that a reader of the files should know:

* **Top-down 3-D view, not a 2-D view.** Rerun's 2-D views draw +y downwards
  and ignore view coordinates (rerun issue #1387), which would mirror the map
  and swap left and right turns. Everything spatial is therefore logged as 3-D
  primitives in the z = 0 plane of a z-up world and shown by a 3-D view whose
  eye looks straight down. Body outlines are closed line strips (rerun's boxes
  cannot rotate in 2-D).
* **The arc-length timeline is ``s_mm``**, a sequence in millimetres of tractor
  arc length: rerun timelines are integers or times, and a duration timeline
  would print metres as seconds (and 200 m as "3m 20s"). When a speed profile
  is known, ``time`` (a duration, seconds) indexes the same rows.
* **Reproducible content.** No wall-clock timeline, no recording start time,
  and a recording id derived from the inputs; ``rerun rrd compare`` reports two
  recordings of the same inputs as equal (chunk ids still differ byte-wise).
* Per-step data (body outlines, hitches, joint angles, clearances) is sampled
  every ~5 cm of tractor travel and logged column-wise with ``send_columns``.

rerun is imported inside the functions: ``planner`` and ``viz`` import without it;
every ``record_*`` function raises :class:`planner.errors.OptionalDependencyError`
when rerun-sdk is not installed.
"""

from __future__ import annotations

import errno
import hashlib
import math
import os
import time
import uuid
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planner.core.files import write_atomic
from planner.errors import OptionalDependencyError

from .style import (
    ATTEMPT_COLOUR,
    BASELINE_COLOUR,
    FORBIDDEN_COLOUR,
    PATH_FORWARD,
    PATH_REVERSE,
    VIOLATION_COLOURS,
    mm_keys,
    sample_indices,
    shown_attempts,
    unit_colour,
    unit_slug,
)

__all__ = [
    "APPLICATION_ID",
    "S_TIMELINE",
    "TIME_TIMELINE",
    "RecordingSummary",
    "record_limits",
    "record_verification",
    "record_plan",
]

APPLICATION_ID = "trailer-planner"
S_TIMELINE = "s_mm"  # sequence: tractor arc length in millimetres
TIME_TIMELINE = "time"  # duration: seconds along the speed profile
# Layers: with every primitive in one plane, small z offsets decide what is
# drawn over what in the top-down view.
_Z_MAP = -0.02
_Z_ENVELOPE = 0.0
_Z_PATH = 0.01
_Z_BODY = 0.02
_Z_MARK = 0.03


@dataclass(frozen=True)
class RecordingSummary:
    """What a ``record_*`` call wrote.

    Attributes
    ----------
    path : Path
        The ``.rrd`` file.
    recording_id : str
        Derived from the inputs: the same inputs give the same id.
    entities : tuple of str
        Every entity path logged.
    steps : int
        Rows on the ``s_mm`` timeline of every per-step entity.
    log_seconds : float
        Wall time (s) from opening the stream to the flushed stream: building and
        logging the data (including the report's swept envelopes, when they were
        not computed before), not importing rerun.
    """

    path: Path
    recording_id: str
    entities: tuple[str, ...]
    steps: int
    log_seconds: float


# ---------------------------------------------------------------- plumbing


def _import_rerun():
    try:
        import rerun as rr
        import rerun.blueprint as rrb
    except ImportError as exc:
        raise OptionalDependencyError("rerun-sdk", "--rrd recordings") from exc
    return rr, rrb


def _digest(*items: Any) -> str:
    """A recording id (UUID text) from the inputs, so the same inputs give the same id."""
    h = hashlib.sha256()

    def feed(x):
        if isinstance(x, np.ndarray):
            a = np.ascontiguousarray(x)
            h.update(f"{a.dtype.str}{a.shape}".encode())
            h.update(a.tobytes())
        elif isinstance(x, (list, tuple)):
            h.update(b"(")
            for item in x:
                feed(item)
            h.update(b")")
        else:
            h.update(repr(x).encode())
        h.update(b"|")

    for item in items:
        feed(item)
    return str(uuid.UUID(bytes=h.digest()[:16], version=5))


def _grid_key(grid) -> tuple:
    if grid is None:
        return ("no map",)
    return (np.asarray(grid.values), float(grid.resolution), tuple(map(float, grid.origin)))


def _trajectory_key(traj) -> tuple:
    return (traj.s, traj.poses, traj.joint_angles)


class _Rrd:
    """An explicit recording stream, encoded in memory and written with the library's checked atomic write.

    rerun's own file sink writes from a thread of its own: on a full disk
    it logged errors, raised an untyped ``RuntimeError`` at the flush (once it
    hung there) and left its file behind. So the stream is a
    :func:`rerun.binary_stream` and the bytes go through
    :func:`planner.core.files.write_atomic`, like every other output: a write
    that fails is an ``OSError`` naming the file, and no temporary is left.
    """

    #: seconds a flush of the in-memory stream may take before it is called a failure (it never hangs)
    FLUSH_TIMEOUT = 120.0

    def __init__(self, rr, path, recording_id: str, name: str, blueprint):
        self.rr = rr
        self.path = Path(path)
        self.entities: set[str] = set()
        self.recording_id = recording_id
        # properties carry a wall-clock start time: send only the name
        self.rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id, send_properties=False)
        self.rec.set_log_time_enabled(False)
        self.stream = rr.binary_stream(self.rec)
        self.rec.send_blueprint(blueprint, make_active=False, make_default=True)
        self.rec.send_recording_name(name)
        # z up, so the orbit camera of the map view turns about the map's normal
        self.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP)

    def log(self, entity: str, *archetypes, static: bool = True):
        self.entities.add(entity)
        self.rec.log(entity, *archetypes, static=static)

    def columns(self, entity: str, indexes, columns):
        self.entities.add(entity)
        self.rec.send_columns(entity, indexes=indexes, columns=columns)

    def flush(self) -> None:
        """Encode everything logged so far (in memory; bounded by :attr:`FLUSH_TIMEOUT`)."""
        try:
            self.stream.flush(timeout_sec=self.FLUSH_TIMEOUT)
        except RuntimeError as exc:  # rerun's error for a flush that did not complete
            raise OSError(errno.EIO, f"the recording could not be encoded ({exc})", str(self.path)) from None

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        try:
            if exc_type is None:
                self.flush()
                data = self.stream.read(flush=False) or b""
        finally:
            self.rec.disconnect()
        if exc_type is None:
            write_atomic(self.path, data)
        return False


class _Index:
    """The timeline columns of the logged steps (``s_mm``, and ``time`` when known)."""

    def __init__(self, rr, s: np.ndarray, t: np.ndarray | None):
        self.rr = rr
        self.s = np.asarray(s, float)
        self.t = None if t is None else np.asarray(t, float)

    def __len__(self):
        return len(self.s)

    def columns(self, rows: np.ndarray | None = None):
        s = self.s if rows is None else self.s[rows]
        cols = [self.rr.TimeColumn(S_TIMELINE, sequence=mm_keys(s))]
        if self.t is not None:
            t = self.t if rows is None else self.t[rows]
            cols.append(self.rr.TimeColumn(TIME_TIMELINE, duration=np.asarray(t, float)))
        return cols

    def at(self, s_values: Sequence[float]):
        """Timeline columns for arbitrary arc lengths (time interpolated along the profile)."""
        s_values = np.asarray(s_values, float)
        cols = [self.rr.TimeColumn(S_TIMELINE, sequence=mm_keys(s_values))]
        if self.t is not None:
            cols.append(self.rr.TimeColumn(TIME_TIMELINE, duration=np.interp(s_values, self.s, self.t)))
        return cols


def _xyz(points_2d: np.ndarray, z: float) -> np.ndarray:
    p = np.asarray(points_2d, np.float32)
    return np.concatenate([p, np.full(p.shape[:-1] + (1,), z, np.float32)], axis=-1)


def _ui(rr, points: float):
    # radii in UI points stay readable at any zoom, unlike metres
    return rr.components.Radius.ui_points(points)


def _circle(x: float, y: float, r: float, n: int = 48) -> np.ndarray:
    a = np.linspace(0.0, 2.0 * math.pi, n + 1)
    return np.stack([x + r * np.cos(a), y + r * np.sin(a)], -1)


def _rings(geometry) -> list[np.ndarray]:
    """Exterior and interior rings (closed, (K, 2)) of a shapely polygon or multipolygon."""
    if geometry is None or geometry.is_empty:
        return []
    polys = getattr(geometry, "geoms", [geometry])
    rings = []
    for poly in polys:
        if not hasattr(poly, "exterior"):
            continue
        rings.append(np.asarray(poly.exterior.coords))
        rings.extend(np.asarray(r.coords) for r in poly.interiors)
    return rings


def _map_corners(grid) -> np.ndarray:
    ox, oy, yaw = map(float, grid.origin)
    w, h = grid.values.shape[1] * grid.resolution, grid.values.shape[0] * grid.resolution
    local = np.array([[0, 0], [w, 0], [w, h], [0, h]], float)
    c, s = math.cos(yaw), math.sin(yaw)
    return local @ np.array([[c, s], [-s, c]]) + [ox, oy]


def _eye(rrb, points: np.ndarray):
    """A camera straight above the centre of ``points`` that sees all of them (60 deg field of view)."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    cx, cy = 0.5 * (lo + hi)
    extent = float(max(hi[0] - lo[0], hi[1] - lo[1], 1.0))
    height = 1.0 * extent
    # a hair of tilt keeps an orbit camera off its pole, where "up" is undefined
    return rrb.EyeControls3D(
        position=[cx, cy - 1e-3 * extent, height], look_target=[cx, cy, 0.0], eye_up=[0.0, 1.0, 0.0]
    )


def _map_view(rrb, name: str, focus: np.ndarray, contents=None):
    kwargs = {} if contents is None else {"contents": contents}
    return rrb.Spatial3DView(origin="world", name=name, eye_controls=_eye(rrb, focus),
                             line_grid=False, **kwargs)


def _blueprint(rrb, map_views, plots: Sequence[tuple[str, str]], text: str | None):
    side = [rrb.TimeSeriesView(origin=origin, name=name) for origin, name in plots]
    if text:
        side.append(rrb.TextDocumentView(origin=text, name="report"))
    left = map_views[0] if len(map_views) == 1 else rrb.Tabs(*map_views)
    return rrb.Blueprint(
        rrb.Horizontal(left, rrb.Vertical(*side), column_shares=[3, 2]),
        rrb.TimePanel(timeline=S_TIMELINE),
        collapse_panels=False,
    )


# ---------------------------------------------------------------- content


def _log_map(out: _Rrd, grid):
    rr = out.rr
    values = np.asarray(grid.values)
    rows, cols = values.shape
    # GridMap draws the buffer's first row at the far (+y) edge; our row 0 is at the origin
    image = np.ascontiguousarray(np.flipud(values).astype(np.int8)).view(np.uint8)
    ox, oy, yaw = map(float, grid.origin)
    out.log("world/map", rr.GridMap(
        data=image.tobytes(),
        format=rr.components.ImageFormat(width=cols, height=rows, color_model="L", channel_datatype="U8"),
        cell_size=float(grid.resolution),
        translation=[ox, oy, _Z_MAP],
        rotation_axis_angle=rr.RotationAxisAngle(axis=[0.0, 0.0, 1.0], radians=yaw),
        colormap=rr.components.Colormap.RvizMap,
    ))


def _log_polyline_by_direction(out: _Rrd, entity: str, xy: np.ndarray, direction: np.ndarray, z: float,
                               colours=(PATH_FORWARD, PATH_REVERSE), width: float = 2.0):
    """A path as line strips, one per stretch of constant direction (reverse in its own colour)."""
    rr = out.rr
    direction = np.asarray(direction)
    cuts = np.flatnonzero(np.diff(direction) != 0) + 1
    strips, colors, labels = [], [], []
    for a, b in zip(np.concatenate([[0], cuts]), np.concatenate([cuts, [len(xy)]])):
        seg = xy[max(a - 1, 0):b]  # share the cusp node so the drawing is continuous
        if len(seg) < 2:
            continue
        forward = direction[a] >= 0
        strips.append(_xyz(seg, z))
        colors.append(colours[0] if forward else colours[1])
        labels.append("forward" if forward else "reverse")
    if strips:
        out.log(entity, rr.LineStrips3D(strips, colors=colors, radii=_ui(rr, width), labels=labels,
                                        show_labels=False))


def _log_pose_arrow(out: _Rrd, entity: str, pose, label: str, colour, length: float):
    rr = out.rr
    x, y, yaw = (float(v) for v in pose)
    out.log(entity, rr.Arrows3D(
        origins=[[x, y, _Z_MARK]], vectors=[[length * math.cos(yaw), length * math.sin(yaw), 0.0]],
        colors=[colour], labels=[label], radii=_ui(rr, 3.0),
    ))


def _log_chain(out: _Rrd, vehicle, traj, idx: np.ndarray, index: _Index, names: Sequence[str]):
    """Body outline of every unit, hitch and axle points, at every logged step (column-wise)."""
    from planner.chain.interunit import unit_corners

    rr = out.rr
    k = len(idx)
    poses = traj.poses[idx]
    corners = unit_corners(vehicle, poses)  # (K, units, 4, 2)
    times = index.columns()
    for u, name in enumerate(names):
        entity = f"world/chain/{unit_slug(name)}/body"
        closed = np.concatenate([corners[:, u], corners[:, u, :1]], axis=1)  # (K, 5, 2)
        out.log(entity, rr.LineStrips3D.from_fields(colors=[unit_colour(u)], radii=[_ui(rr, 1.5)],
                                                    labels=[name], show_labels=False))
        out.columns(entity, times, rr.LineStrips3D.columns(strips=_xyz(closed, _Z_BODY)))
    n_units = poses.shape[1]
    out.log("world/chain/axles", rr.Points3D.from_fields(
        colors=[unit_colour(u) for u in range(n_units)], radii=[_ui(rr, 3.0)], labels=list(names),
        show_labels=False))
    out.columns("world/chain/axles", times,
                rr.Points3D.columns(positions=_xyz(poses[:, :, :2], _Z_MARK).reshape(-1, 3))
                .partition(np.full(k, n_units)))
    n = traj.hitches.shape[1]
    if n:
        out.log("world/chain/hitches", rr.Points3D.from_fields(
            colors=[(30, 30, 30)], radii=[_ui(rr, 2.5)],
            labels=[f"hitch {i}" for i in range(1, n + 1)], show_labels=False))
        out.columns("world/chain/hitches", times,
                    rr.Points3D.columns(positions=_xyz(traj.hitches[idx], _Z_MARK).reshape(-1, 3))
                    .partition(np.full(k, n)))


def _log_series(out: _Rrd, entity: str, index: _Index, values: np.ndarray, name: str, colour,
                width: float = 1.5):
    rr = out.rr
    out.log(entity, rr.SeriesLines(names=[name], colors=[colour], widths=[width]))
    out.columns(entity, index.columns(), rr.Scalars.columns(scalars=np.asarray(values, float)))


def _log_constant(out: _Rrd, entity: str, index: _Index, value: float, name: str, colour):
    """A horizontal line over the whole path: two points, at its first and last step."""
    rr = out.rr
    ends = np.array([0, len(index) - 1]) if len(index) > 1 else np.array([0])
    out.log(entity, rr.SeriesLines(names=[name], colors=[colour], widths=[1.0]))
    out.columns(entity, index.columns(ends), rr.Scalars.columns(scalars=np.full(len(ends), float(value))))


def _log_joint_series(out: _Rrd, index: _Index, joint_angles: np.ndarray, limits: np.ndarray,
                      root: str = "plots/joint_angles"):
    """theta_i (deg) and +-its effective limit, per joint."""
    for i in range(joint_angles.shape[1]):
        colour = unit_colour(i + 1)  # joint i turns unit i: use that unit's colour
        base = f"{root}/joint_{i + 1}"
        _log_series(out, f"{base}/angle", index, np.degrees(joint_angles[:, i]), f"θ{i + 1} (deg)", colour)
        lim = math.degrees(float(limits[i]))
        pale = tuple(int(0.5 * c + 0.5 * 255) for c in colour)
        _log_constant(out, f"{base}/limit_upper", index, lim, f"θ{i + 1} limit +{lim:.1f} deg", pale)
        _log_constant(out, f"{base}/limit_lower", index, -lim, f"θ{i + 1} limit -{lim:.1f} deg", pale)


def _log_violations(out: _Rrd, entity: str, violations, names):
    rr = out.rr
    if not violations:
        return
    out.log(entity, rr.Points3D(
        [[v.x, v.y, _Z_MARK] for v in violations],
        colors=[VIOLATION_COLOURS.get(v.kind.value, (255, 0, 0)) for v in violations],
        radii=_ui(rr, 6.0),
        labels=[f"{v.describe(names, short=True)} @ s={v.s:.1f} m" for v in violations],
        show_labels=True,
    ))


TIGHTEST_COLOUR = (230, 0, 180)


def _log_tightest(out: _Rrd, report, names):
    """The plan's tightest point: the body's nearest point, the obstacle's, and the gap between them."""
    rr = out.rr
    tight = report.tightest
    if tight is None or tight.body_xy is None:
        return
    label = f"tightest: {names[tight.unit]} {tight.clearance:.3f} m @ s={tight.s:.1f} m"
    points = [[*tight.body_xy, _Z_MARK]]
    if tight.obstacle_xy is not None:
        points.append([*tight.obstacle_xy, _Z_MARK])
        out.log("world/tightest/gap", rr.LineStrips3D([points], colors=[TIGHTEST_COLOUR], radii=_ui(rr, 1.5)))
    out.log("world/tightest", rr.Points3D(points[:1], colors=[TIGHTEST_COLOUR], radii=_ui(rr, 7.0),
                                          labels=[label], show_labels=True))


def _log_verification_content(out: _Rrd, report, grid, speed_trajectory, *, start=None, goal=None,
                               text: str | None = None):
    """Everything a verification report shows; returns the number of logged steps."""
    rr = out.rr
    traj = report.trajectory
    names = tuple(report.unit_names)
    idx = sample_indices(traj.s)
    times = None
    if speed_trajectory is not None:
        times = np.asarray(speed_trajectory.time, float)
        if len(times) != len(traj.s):
            raise ValueError("speed_trajectory must have one time per node of report.trajectory")
        times = times[idx]
    index = _Index(rr, traj.s[idx], times)

    if grid is not None:
        _log_map(out, grid)
    tractor = traj.poses[:, 0]
    _log_polyline_by_direction(out, "world/path/tractor", tractor[:, :2], traj.direction, _Z_PATH)
    arrow = max(0.5, 0.5 * float(report.vehicle.tractor.body.length))
    _log_pose_arrow(out, "world/path/start", start if start is not None else tractor[0], "start",
                    (0, 150, 0), arrow)
    _log_pose_arrow(out, "world/path/goal", goal if goal is not None else tractor[-1], "goal",
                    (200, 0, 0), arrow)
    for u, env in enumerate(report.envelopes):
        rings = _rings(env)
        if rings:
            colour = unit_colour(u) + (200,)
            out.log(f"world/envelopes/{unit_slug(names[u])}", rr.LineStrips3D(
                [_xyz(r, _Z_ENVELOPE) for r in rings], colors=[colour] * len(rings), radii=_ui(rr, 1.0),
                labels=[f"{names[u]} envelope"] * len(rings), show_labels=False))
    _log_violations(out, "world/violations", report.violations, names)
    _log_tightest(out, report, names)

    _log_chain(out, report.vehicle, traj, idx, index, names)
    _log_joint_series(out, index, traj.joint_angles[idx], report.joint_limits)
    # the steering as planned: steps at the joins of arcs, ramps along clothoids
    _log_series(out, "plots/curvature/tractor", index, traj.curvature[idx], "tractor curvature 1/m", (60, 60, 160))
    if grid is not None:
        from planner.check.verification import clearance_series

        _, lower = clearance_series(report, grid, idx)
        for u, name in enumerate(names):
            _log_series(out, f"plots/clearance/{unit_slug(name)}/lower_bound", index, lower[:, u],
                        f"{name} clearance (lower bound) m", unit_colour(u))
        _log_constant(out, "plots/clearance/required", index, report.options.required_clearance(0),
                      "required clearance m (tractor)", (200, 0, 0))
        if report.vehicle.n_trailers and report.options.required_clearance(1) != report.options.required_clearance(0):
            _log_constant(out, "plots/clearance/required_trailers", index, report.options.required_clearance(1),
                          "required clearance m (trailers)", (230, 120, 0))
    for u, c in enumerate(report.obstacle_clearance):
        if math.isfinite(c.clearance):
            entity = f"plots/clearance/{unit_slug(names[u])}/exact_min"
            out.log(entity, rr.SeriesPoints(names=[f"{names[u]} exact minimum m"], colors=[unit_colour(u)],
                                            markers=["diamond"], marker_sizes=[6.0]))
            out.columns(entity, index.at([c.s]), rr.Scalars.columns(scalars=[c.clearance]))
    if speed_trajectory is not None:
        _log_series(out, "plots/speed/tractor", index, np.asarray(speed_trajectory.speed, float)[idx],
                    "tractor speed m/s", (60, 60, 60))
    out.log("report/summary", rr.TextDocument(text or report.summary(), media_type="text/plain"))
    return len(idx)


def _plot_views(has_clearance: bool, has_speed: bool):
    plots = [("plots/joint_angles", "joint angles (deg) and limits"), ("plots/curvature", "tractor curvature (1/m)")]
    if has_clearance:
        plots.append(("plots/clearance", "obstacle clearance (lower bound, m)"))
    if has_speed:
        plots.append(("plots/speed", "speed (m/s)"))
    return plots


def _focus_points(report, grid) -> np.ndarray:
    pts = [report.trajectory.poses[:, :, :2].reshape(-1, 2)]
    if grid is not None:
        pts.append(_map_corners(grid))
    return np.concatenate(pts)


# ---------------------------------------------------------------- public API


def record_verification(report, grid, path: str | os.PathLike, *, speed_trajectory=None) -> RecordingSummary:
    """Write a recording of a verification report.

    Parameters
    ----------
    report : planner.check.verification.VerificationReport
    grid : planner.model.grid.OccupancyGrid or None
        The map the report was made on (``None``: no map, no clearance series).
    path : str or PathLike
        The ``.rrd`` file to write (replaced atomically).
    speed_trajectory : planner.chain.trajectory.Trajectory, optional
        Speed profile along ``report.trajectory``; adds the ``time`` timeline (s)
        and a speed plot (m/s).

    Returns
    -------
    RecordingSummary
    """
    rr, rrb = _import_rerun()
    started = time.perf_counter()
    rid = _digest("verification", _trajectory_key(report.trajectory), _grid_key(grid), report.vehicle.name,
                  speed_trajectory.time if speed_trajectory is not None else None)
    bp = _blueprint(rrb, [_map_view(rrb, "map", _focus_points(report, grid))],
                    _plot_views(grid is not None, speed_trajectory is not None), "report")
    with _Rrd(rr, path, rid, f"verification {report.vehicle.name}", bp) as out:
        steps = _log_verification_content(out, report, grid, speed_trajectory)
        out.flush()
        elapsed = time.perf_counter() - started
    return RecordingSummary(Path(path), rid, tuple(sorted(out.entities)), steps, elapsed)


def _attempt_nodes(attempt, step: float):
    path = attempt.path
    if path is None:
        return None
    try:
        return path.nodes(step)
    except Exception:  # a degenerate candidate must not stop the recording of the others
        return None


def _log_attempts(out: _Rrd, attempts, names, step: float) -> list[np.ndarray]:
    """Each attempt's tractor path, forbidden discs and violations under ``world/attempts/<k>``."""
    rr = out.rr
    focus = []
    for attempt in attempts:
        base = f"world/attempts/{attempt.index}"
        nodes = _attempt_nodes(attempt, step)
        if nodes is not None and len(nodes.s) > 1:
            xy = nodes.poses[:, :2]
            focus.append(xy)
            shade = (ATTEMPT_COLOUR, tuple(int(0.6 * c + 0.4 * 255) for c in PATH_REVERSE))
            _log_polyline_by_direction(out, f"{base}/tractor_path", xy, nodes.direction, _Z_PATH, shade, 1.5)
        if attempt.forbidden:
            out.log(f"{base}/forbidden", rr.LineStrips3D(
                [_xyz(_circle(x, y, r), _Z_PATH) for x, y, r in attempt.forbidden],
                colors=[FORBIDDEN_COLOUR] * len(attempt.forbidden), radii=_ui(rr, 1.5),
                labels=[f"attempt {attempt.index}: forbidden r={r:.2f} m" for _, _, r in attempt.forbidden],
                show_labels=False))
        if attempt.report is not None:
            _log_violations(out, f"{base}/violations", attempt.report.violations, names)
        note = f"attempt {attempt.index}: {attempt.tractor_status}"
        if attempt.report is not None:
            note += ", verification " + ("passed" if attempt.report.passed else
                                         f"failed ({len(attempt.report.violations)} violations)")
        if attempt.repair:
            note += f"; next: {attempt.repair}"
        out.log(f"{base}/note", rr.TextDocument(note, media_type="text/plain"))
    return focus


def _log_baseline(out: _Rrd, baseline, names, step: float) -> None:
    """The tractor planned alone (trailers ignored) under ``world/baseline``: its path, the chain's violations."""
    rr = out.rr
    nodes = baseline.path.nodes(step)
    shade = (BASELINE_COLOUR, tuple(int(0.6 * c + 0.4 * 255) for c in BASELINE_COLOUR))
    _log_polyline_by_direction(out, "world/baseline/tractor_path", nodes.poses[:, :2], nodes.direction, _Z_PATH,
                               shade, 1.5)
    if baseline.report is not None:
        _log_violations(out, "world/baseline/violations", baseline.report.violations, names)
    out.log("world/baseline/note", rr.TextDocument(baseline.describe(), media_type="text/plain"))


def _plan_text(result) -> str:
    st = result.statistics
    lines = [f"status: {result.status.value}", f"reason: {result.reason}",
             f"turning radius used: {result.turning_radius:.3f} m",
             f"attempts: {st.attempts}, planner {st.planner}, seed {st.seed}, total {st.total_time:.2f} s"]
    for a in result.attempts:
        lines.append(f"  attempt {a.index}: {a.tractor_status}"
                     + ("" if a.report is None else (", PASS" if a.report.passed else ", FAIL"))
                     + (f"; repair: {a.repair}" if a.repair else ""))
    if result.report is not None:
        lines += ["", result.report.summary()]
    return "\n".join(lines)


def record_plan(result, grid, path: str | os.PathLike, *, baseline=None) -> RecordingSummary:
    """Write a recording of a planning result: the verified path, its speed profile and the attempts.

    The returned path (or, on failure, the last verified candidate) is shown as
    in :func:`record_verification`, with the ``time`` timeline when a speed
    profile exists. When the repair loop ran (more than one attempt), every
    attempt's tractor path, forbidden discs and violations are logged under
    ``world/attempts/<k>`` and shown in their own tab; so is a single
    candidate that failed verification (stage 2 found the path returned).

    Parameters
    ----------
    result : planner.pipeline.PlanResult
    grid : planner.model.grid.OccupancyGrid
    path : str or PathLike
        The ``.rrd`` file to write (replaced atomically).
    baseline : planner.analysis.baseline.TractorOnly, optional
        The tractor planned alone (trailers ignored) and the chain's report
        along it, logged under ``world/baseline`` with its violations and shown
        in a view of its own: what a chain-unaware planner would have returned.

    Returns
    -------
    RecordingSummary
    """
    rr, rrb = _import_rerun()
    started = time.perf_counter()
    report = result.report
    baseline = baseline if baseline is not None and baseline.path is not None else None
    speed = result.trajectory if report is not None else None
    if speed is not None and len(speed.time) != len(report.trajectory.s):
        speed = None  # a profile of another sampling cannot index these rows
    repaired = bool(shown_attempts(result))  # a failed candidate, or the repair loop's attempts
    request = result.request
    start = (request.start.x, request.start.y, request.start.yaw)
    goal = (request.goal.x, request.goal.y, request.goal.yaw)
    rid = _digest("plan", result.status.value, _trajectory_key(report.trajectory) if report else None,
                  _grid_key(grid), result.vehicle.name, start, goal,
                  [(a.index, a.tractor_status, a.forbidden) for a in result.attempts],
                  None if baseline is None else _trajectory_key(baseline.report.trajectory)
                  if baseline.report is not None else baseline.path.length)
    focus = [np.array([start[:2], goal[:2]])]
    if grid is not None:
        focus.append(_map_corners(grid))
    if report is not None:
        focus.append(report.trajectory.poses[:, :, :2].reshape(-1, 2))
    focus = np.concatenate(focus)
    views = [_map_view(rrb, "map", focus, contents=["+ world/**", "- world/attempts/**", "- world/baseline/**"])]
    if repaired:
        views.append(_map_view(rrb, "attempts", focus, contents=["+ world/**", "- world/baseline/**"]))
    if baseline is not None:
        views.append(_map_view(rrb, "tractor alone", focus, contents=["+ world/**", "- world/attempts/**"]))
    bp = _blueprint(rrb, views, _plot_views(grid is not None and report is not None, speed is not None),
                    "report")
    names = tuple(report.unit_names) if report is not None else result.vehicle.unit_names
    with _Rrd(rr, path, rid, f"plan {result.vehicle.name} ({result.status.value})", bp) as out:
        steps = 0
        if report is not None:
            steps = _log_verification_content(out, report, grid, speed, start=start, goal=goal,
                                              text=_plan_text(result))
        else:
            if grid is not None:
                _log_map(out, grid)
            arrow = max(0.5, 0.5 * float(result.vehicle.tractor.body.length))
            _log_pose_arrow(out, "world/path/start", start, "start", (0, 150, 0), arrow)
            _log_pose_arrow(out, "world/path/goal", goal, "goal", (200, 0, 0), arrow)
            out.log("report/summary", rr.TextDocument(_plan_text(result), media_type="text/plain"))
        step = report.step if report is not None else 0.05
        if repaired:
            _log_attempts(out, result.attempts, names, step)
        if baseline is not None:
            _log_baseline(out, baseline, names, step)
        out.flush()
        elapsed = time.perf_counter() - started
    return RecordingSummary(Path(path), rid, tuple(sorted(out.entities)), steps, elapsed)


def record_limits(limit, vehicle, path: str | os.PathLike) -> RecordingSummary:
    """Write a recording of a steering limit: the step response of every joint against its limit.

    The chain starts in the steady turn at -gamma_0m and the tractor steps to
    +gamma_0m (the worst case behind the dynamic analysis). Logged: the joint
    angles (deg) and their effective limits over ``s_mm``, the chain driving
    the manoeuvre (body outlines, hitches), and the limits table as text.

    Parameters
    ----------
    limit : planner.chain.steering.SteeringLimit
    vehicle : planner.model.vehicle.Vehicle
        The vehicle ``limit`` was computed for.
    path : str or PathLike
        The ``.rrd`` file to write (replaced atomically).

    Returns
    -------
    RecordingSummary
        ``steps`` counts the logged rows of the step response (0 without trailers).
    """
    rr, rrb = _import_rerun()
    from planner.chain.steering import step_manoeuvre

    started = time.perf_counter()
    gamma = float(limit.gamma_max)
    manoeuvre = step_manoeuvre(limit, vehicle)
    step, traj = manoeuvre.step, manoeuvre.trajectory
    limits = np.array([j.effective_joint_limit for j in limit.joints])
    rid = _digest("limits", vehicle.name, gamma, limits, step.joint_angles if step is not None else None)
    names = vehicle.unit_names
    focus = traj.poses[:, :, :2].reshape(-1, 2) if traj is not None else np.zeros((1, 2))
    bp = _blueprint(rrb, [_map_view(rrb, "step manoeuvre", focus)],
                    [("plots/joint_angles", "step response: joint angles (deg) and limits")], "report")
    with _Rrd(rr, path, rid, f"steering limit {vehicle.name}", bp) as out:
        steps = 0
        if step is not None and len(step.s) > 1:
            idx = sample_indices(step.s)
            index = _Index(rr, step.s[idx], None)
            _log_joint_series(out, index, step.joint_angles[idx], limits)
            steps = len(idx)
            if traj is not None:
                _log_polyline_by_direction(out, "world/path/tractor", traj.poses[:, 0, :2], traj.direction,
                                           _Z_PATH)
                tidx = np.clip(np.searchsorted(traj.s, step.s[idx] - step.s[0]), 0, len(traj.s) - 1)
                _log_chain(out, vehicle, traj, tidx, index, names)
        out.log("report/limits", rr.TextDocument(limit.summary(), media_type="text/plain"))
        out.flush()
        elapsed = time.perf_counter() - started
    return RecordingSummary(Path(path), rid, tuple(sorted(out.entities)), steps, elapsed)

