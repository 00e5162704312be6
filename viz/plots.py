"""Static pictures for review (matplotlib, headless): the swept path on the map, and profiles over s.

Figures are drawn on an Agg canvas directly (no pyplot), so nothing here
depends on a display or changes matplotlib's global backend, and files are
written atomically (:func:`planner.core.outputs.write_atomic`).

Colours per unit are those of the rerun recordings (:mod:`viz.style`).
"""

from __future__ import annotations

import io
import math
import os
from pathlib import Path

import numpy as np

from planner.core.outputs import write_atomic
from planner.errors import OptionalDependencyError

from .style import (
    ATTEMPT_COLOUR,
    BASELINE_COLOUR,
    FORBIDDEN_COLOUR,
    PATH_FORWARD,
    PATH_REVERSE,
    VIOLATION_COLOURS,
    sample_indices,
    shown_attempts,
    unit_colour,
)

__all__ = ["plot_plan", "plot_verification", "plot_profiles", "plot_pose", "png_metadata"]

_DPI = 150
_MAX_LISTED = 12  # violations named in the legend of a map picture


def import_matplotlib():
    """matplotlib's Figure and Agg canvas, or the error that names the extra to install."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise OptionalDependencyError("matplotlib", "--png pictures") from exc
    return Figure, FigureCanvasAgg


def rgb(colour, alpha: float | None = None):
    """A 0-255 colour as matplotlib's 0-1 RGB (RGBA with ``alpha``)."""
    c = tuple(v / 255.0 for v in colour[:3])
    return c if alpha is None else c + (alpha,)


def png_metadata(provenance: dict | None) -> dict[str, str]:
    """PNG text chunks: ``Software``, the run id and the provenance (versions, seed, configuration) as JSON.

    What goes in is :func:`planner.core.outputs.png_text`'s to decide; this only draws.
    """
    from planner.core.outputs import png_text

    return png_text(provenance)


def save_png(fig, canvas_cls, png_path, provenance: dict | None = None) -> Path:
    """Render a figure and write it as a PNG (atomically), the provenance in its text chunks."""
    canvas_cls(fig)
    buf = io.BytesIO()
    # "tight" keeps the legends placed outside the axes inside the picture
    fig.savefig(buf, format="png", dpi=_DPI, bbox_inches="tight", pad_inches=0.15,
                metadata=png_metadata(provenance))
    return write_atomic(png_path, buf.getvalue())


def _unpack(result_or_report):
    """(report or None, plan result or None) from either kind of input."""
    if hasattr(result_or_report, "attempts") and hasattr(result_or_report, "status"):
        return result_or_report.report, result_or_report
    return result_or_report, None


# ---------------------------------------------------------------- the map


def draw_map(ax, grid):
    """The occupancy grid at its origin and resolution (free white, occupied black, unknown grey), outlined."""
    from matplotlib.colors import ListedColormap
    from matplotlib.transforms import Affine2D

    values = np.asarray(grid.values).astype(float)
    # 0..100 as darkness; unknown (-1) gets its own light grey
    shade = np.where(values < 0, np.nan, 1.0 - values / 100.0)
    cmap = ListedColormap(np.linspace([0.12, 0.12, 0.12], [1.0, 1.0, 1.0], 101)).with_extremes(
        bad=(0.80, 0.82, 0.80))
    ox, oy, yaw = map(float, grid.origin)
    im = ax.imshow(
        np.ma.masked_invalid(shade), cmap=cmap, vmin=0.0, vmax=1.0, origin="lower", interpolation="nearest",
        extent=(0.0, grid.cols * grid.resolution, 0.0, grid.rows * grid.resolution), zorder=0,
    )
    # row 0 is at the origin (origin="lower"); the map frame is rotated by yaw about it
    im.set_transform(Affine2D().rotate(yaw).translate(ox, oy) + ax.transData)
    outline = _map_outline(grid)
    ax.plot(outline[:, 0], outline[:, 1], color="0.4", lw=0.8, zorder=1)
    return im


def _map_outline(grid) -> np.ndarray:
    ox, oy, yaw = map(float, grid.origin)
    w, h = grid.cols * grid.resolution, grid.rows * grid.resolution
    local = np.array([[0, 0], [w, 0], [w, h], [0, h], [0, 0]], float)
    c, s = math.cos(yaw), math.sin(yaw)
    return local @ np.array([[c, s], [-s, c]]) + [ox, oy]


def _path_lines(ax, xy, direction, *, colours=(PATH_FORWARD, PATH_REVERSE), width=1.6, label=True,
                zorder=4, alpha=1.0):
    direction = np.asarray(direction)
    cuts = np.flatnonzero(np.diff(direction) != 0) + 1
    seen = set()
    for a, b in zip(np.concatenate([[0], cuts]), np.concatenate([cuts, [len(xy)]])):
        seg = xy[max(a - 1, 0):b]
        if len(seg) < 2:
            continue
        forward = direction[a] >= 0
        name = "tractor path" + ("" if forward else " (reverse)")
        ax.plot(seg[:, 0], seg[:, 1], color=rgb(colours[0] if forward else colours[1]), lw=width,
                ls="-" if forward else "--", alpha=alpha, zorder=zorder,
                label=name if label and name not in seen else None)
        seen.add(name)


def _pose_marker(ax, pose, colour, text, length):
    x, y, yaw = (float(v) for v in pose)
    ax.annotate("", xy=(x + length * math.cos(yaw), y + length * math.sin(yaw)), xytext=(x, y),
                arrowprops=dict(arrowstyle="-|>", color=colour, lw=2.0), zorder=8)
    ax.plot([x], [y], "o", color=colour, ms=6, zorder=8)
    ax.annotate(text, (x, y), xytext=(-6, -12), textcoords="offset points", color=colour,
                fontsize=8, fontweight="bold", zorder=8)


def _outline_indices(s: np.ndarray, vehicle) -> np.ndarray:
    """Nodes at which to draw the chain: about 12 along the path, no closer than the chain's length."""
    length = float(s[-1] - s[0]) if len(s) else 0.0
    spacing = max(length / 12.0, 0.8 * float(vehicle.total_length), 0.5)
    idx = sample_indices(s, spacing) if length > 0 else np.array([0])
    return np.unique(np.concatenate([[0], idx, [len(s) - 1]]))


def _view_limits(points: np.ndarray, grid, margin_fraction=0.08, min_margin=1.5):
    lo, hi = points.min(axis=0), points.max(axis=0)
    margin = max(min_margin, margin_fraction * float(max(hi - lo)))
    lo, hi = lo - margin, hi + margin
    if grid is not None:
        # never show much beyond the map: the picture is about the map
        gx0, gy0, gx1, gy1 = grid.bounds()
        pad = 0.02 * max(gx1 - gx0, gy1 - gy0)
        lo = np.maximum(lo, [gx0 - pad, gy0 - pad])
        hi = np.minimum(hi, [gx1 + pad, gy1 + pad])
        if np.any(hi <= lo):
            lo, hi = np.array([gx0 - pad, gy0 - pad]), np.array([gx1 + pad, gy1 + pad])
    return lo, hi


def _map_figure(Figure, grid, lo, hi, legend_width: float):
    """An 11 in wide figure whose one equal-aspect axes shows ``lo``..``hi`` (m), with the map drawn if given.

    ``legend_width`` (in) is kept beside the axes for the legend; the height
    follows the view's aspect, within 4.5-15 in.
    """
    aspect = float((hi[1] - lo[1]) / max(hi[0] - lo[0], 1e-9))
    width = 11.0
    height = float(np.clip((width - legend_width) * aspect, 3.5, 14.0)) + 1.0
    fig = Figure(figsize=(width, height), layout="constrained")
    ax = fig.add_subplot()
    ax.set_aspect("equal")
    ax.set_facecolor((0.93, 0.93, 0.93))
    if grid is not None:
        draw_map(ax, grid)
    return fig, ax


def plot_plan(result_or_report, grid, png_path: str | os.PathLike, *, title: str | None = None,
              provenance: dict | None = None, ends=None, baseline=None) -> Path:
    """Draw the swept path of a plan or a verification on its map and save it as PNG.

    Shows the map (at its origin and resolution), every unit's swept envelope
    in its own colour (legend), the chain's body outlines at intervals, the
    tractor path (reverse dashed), start and goal, and every violation marked
    and labelled, and the tightest point (the unit closest to an obstacle, by
    how much). For a plan whose repair loop ran, the earlier attempts'
    tractor paths (grey) and their forbidden discs (red dashed) are drawn too,
    and so is a candidate that failed verification when it is the only
    attempt (stage 2 found the path): each rejected candidate with the
    outline of the unit at its first violation.
    A plan without a path (no_path, invalid start or goal) shows the chain
    standing at the start and at the goal, green where free and red where
    not, and the tractor's tightest turning circles there.

    Parameters
    ----------
    result_or_report : planner.pipeline.PlanResult or planner.check.verification.VerificationReport
    grid : planner.model.grid.OccupancyGrid or None
    png_path : str or PathLike
        Written atomically.
    title : str, optional
        Replaces the default title (vehicle, outcome).
    provenance : dict, optional
        Stored in the PNG's text metadata (:func:`png_metadata`).
    ends : sequence of planner.check.posecheck.PoseCheck, optional
        For a plan without a path: the chain checked at the start and at the goal
        (:func:`planner.check.posecheck.plan_end_checks`), drawn with the turning circles.
    baseline : planner.analysis.baseline.TractorOnly, optional
        The tractor planned alone (trailers ignored) and the chain's report along
        it: its path is drawn dotted, and the unit at its first violation outlined
        and named in the legend (what a chain-unaware planner would have returned).

    Returns
    -------
    Path
        The PNG written.

    Raises
    ------
    OptionalDependencyError
        When matplotlib is not installed.
    """
    Figure, Canvas = import_matplotlib()
    from matplotlib.patches import Circle, Polygon

    from planner.chain.interunit import unit_corners

    report, result = _unpack(result_or_report)
    # frame the chain's sweep when there is one, else the whole map
    focus = []
    if report is None and grid is not None:
        focus.append(_map_outline(grid))
    if report is not None:
        focus.append(report.trajectory.poses[:, :, :2].reshape(-1, 2))
        for env in report.envelopes:
            if not env.is_empty:
                x0, y0, x1, y1 = env.bounds
                focus.append(np.array([[x0, y0], [x1, y1]]))
    if result is not None:
        req = result.request
        focus.append(np.array([[req.start.x, req.start.y], [req.goal.x, req.goal.y]]))
    points = np.concatenate(focus) if focus else np.zeros((1, 2))
    lo, hi = _view_limits(points, grid)
    fig, ax = _map_figure(Figure, grid, lo, hi, legend_width=3.6)

    vehicle = report.vehicle if report is not None else (result.vehicle if result is not None else None)
    names = tuple(report.unit_names) if report is not None else (
        vehicle.unit_names if vehicle else ())

    shown = shown_attempts(result) if result is not None else ()
    if shown:
        step = report.step if report is not None else 0.05
        first, discs_labelled = True, False
        for attempt in shown:
            if attempt.path is not None and (report is None or attempt.report is not report):
                try:
                    nodes = attempt.path.nodes(step)
                except Exception:  # a degenerate candidate must not stop the picture
                    nodes = None
                if nodes is not None and len(nodes.s) > 1:
                    ax.plot(nodes.poses[:, 0], nodes.poses[:, 1], color=rgb(ATTEMPT_COLOUR), lw=0.9,
                            ls=":", zorder=3, label="earlier attempts" if first else None)
                    first = False
                if attempt.report is not None and not attempt.report.passed:
                    _draw_rejected(ax, attempt, names)
            for x, y, r in attempt.forbidden:
                ax.add_patch(Circle((x, y), r, fill=False, ec=rgb(FORBIDDEN_COLOUR), ls="--", lw=1.0, zorder=3,
                                    label=None if discs_labelled else "forbidden discs (repair)"))
                discs_labelled = True

    if baseline is not None and baseline.path is not None:
        _draw_baseline(ax, baseline, names, step=report.step if report is not None else 0.05)

    if report is not None:
        traj = report.trajectory
        for u, env in enumerate(report.envelopes):
            parts = [p for p in getattr(env, "geoms", [env]) if not p.is_empty and hasattr(p, "exterior")]
            for k, poly in enumerate(parts):
                ax.add_patch(Polygon(np.asarray(poly.exterior.coords), closed=True,
                                     fc=rgb(unit_colour(u), 0.22), ec=rgb(unit_colour(u), 0.9), lw=0.8,
                                     zorder=2, label=f"{names[u]} envelope" if k == 0 else None))
                for hole in poly.interiors:
                    ax.add_patch(Polygon(np.asarray(hole.coords), closed=True, fc="none",
                                         ec=rgb(unit_colour(u), 0.9), lw=0.6, zorder=2))
        idx = _outline_indices(traj.s, report.vehicle)
        corners = unit_corners(report.vehicle, traj.poses[idx])  # (K, units, 4, 2)
        for k in range(len(idx)):
            for u in range(corners.shape[1]):
                ax.add_patch(Polygon(corners[k, u], closed=True, fc="none", ec=rgb(unit_colour(u)),
                                     lw=0.9, zorder=5))
            hitches = traj.hitches[idx[k]]
            if len(hitches):
                ax.plot(hitches[:, 0], hitches[:, 1], ".", color="0.15", ms=3, zorder=6)
        _path_lines(ax, traj.poses[:, 0, :2], traj.direction)

        # numbers on the map, the words in the legend: labels on the map overlap where violations cluster
        ordered = sorted(report.violations, key=lambda v: v.s_start)
        for j, v in enumerate(ordered, start=1):
            colour = rgb(VIOLATION_COLOURS.get(v.kind.value, (255, 0, 0)))
            listed = j <= _MAX_LISTED
            label = f"{j}: {v.describe(names, short=True)} @ s = {v.s:.1f} m" if listed else None
            ax.plot([v.x], [v.y], marker="X", ms=10, color=colour, mec="white", mew=0.8, ls="none", zorder=9,
                    label=label)
            ax.annotate(str(j), (v.x, v.y), xytext=(5, 5), textcoords="offset points", fontsize=8,
                        fontweight="bold", color=colour, zorder=10,
                        bbox=dict(boxstyle="round,pad=0.15", fc="white", ec=colour, alpha=0.85))
        if len(ordered) > _MAX_LISTED:
            ax.plot([], [], ls="none", label=f"… and {len(ordered) - _MAX_LISTED} more (see the report)")

    arrow = max(0.6, 0.6 * float(vehicle.tractor.body.length)) if vehicle is not None else 1.0
    if result is not None:
        req = result.request
        start, goal = (req.start.x, req.start.y, req.start.yaw), (req.goal.x, req.goal.y, req.goal.yaw)
    elif report is not None:
        start, goal = report.trajectory.poses[0, 0], report.trajectory.poses[-1, 0]
    else:
        start = goal = None
    if start is not None:
        _pose_marker(ax, start, (0.0, 0.55, 0.0), "start", arrow)
        _pose_marker(ax, goal, (0.75, 0.0, 0.0), "goal", arrow)
    if report is not None:
        _draw_tightest(ax, report, names)
    if result is not None and result.path is None and ends:
        _draw_ends(ax, result, ends)

    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, color="0.6", lw=0.3, alpha=0.5)
    ax.set_title(title or _title(report, result), fontsize=10)
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, framealpha=0.9)
    return save_png(fig, Canvas, png_path, provenance)


def _draw_baseline(ax, baseline, names, *, step: float) -> list[str]:
    """The tractor-only path (dotted) and its first violation (the unit outlined there); returns the labels drawn."""
    nodes = baseline.path.nodes(step)
    label = f"the tractor alone, trailers ignored ({baseline.path.length:.1f} m)"
    ax.plot(nodes.poses[:, 0], nodes.poses[:, 1], color=rgb(BASELINE_COLOUR), lw=1.1, ls=(0, (1, 1.5)), zorder=3,
            label=label)
    labels = [label]
    if baseline.report is not None:
        labels += _draw_violation(ax, baseline.report, names, "tractor alone", BASELINE_COLOUR)
    return labels


def _draw_violation(ax, report, names, who: str, fill) -> list[str]:
    """A rejected path's first violation: the offending unit outlined there, marked, named in the legend."""
    from matplotlib.patches import Polygon

    from planner.chain.interunit import unit_corners

    worst = report.first_violation()
    if worst is None:
        return []
    traj = report.trajectory
    k = int(np.argmin(np.abs(traj.s - worst.s)))
    colour = rgb(VIOLATION_COLOURS.get(worst.kind.value, (255, 0, 0)))
    corners = unit_corners(report.vehicle, traj.poses[k:k + 1])[0, worst.unit]
    ax.add_patch(Polygon(corners, closed=True, fc=rgb(fill, 0.25), ec=colour, ls="--", lw=1.2, zorder=8))
    label = f"{who}, rejected: {worst.describe(names, short=True)}"
    ax.plot([worst.x], [worst.y], marker="X", ms=9, color=rgb(fill), mec=colour, mew=1.2, ls="none", zorder=9,
            label=label)
    return [label]


def _draw_rejected(ax, attempt, names):
    """A rejected candidate's first violation: the offending unit's outline there, marked and named in the legend.

    So the picture shows why the candidate was rejected (the trailer that
    clips the rack), not only the tractor path it took; the first violation
    is the one the plan's reason names.
    """
    _draw_violation(ax, attempt.report, names, f"attempt {attempt.index + 1}", ATTEMPT_COLOUR)


TIGHTEST = (0.9, 0.0, 0.7)
FREE_COLOUR = (0.10, 0.62, 0.20)
BLOCKED_COLOUR = (0.85, 0.05, 0.05)


def _draw_tightest(ax, report, names):
    tight = report.tightest
    if tight is None:
        return
    bx, by = tight.body_xy if tight.body_xy is not None else (tight.x, tight.y)
    if tight.obstacle_xy is not None:
        ox, oy = tight.obstacle_xy
        ax.plot([bx, ox], [by, oy], color=TIGHTEST, lw=1.6, zorder=11)
    ax.plot([bx], [by], marker="o", ms=9, mfc="none", mec=TIGHTEST, mew=2.0, ls="none", zorder=11,
            label=f"tightest: {names[tight.unit]}, {tight.clearance:.3f} m @ s = {tight.s:.1f} m")


def _draw_chain(ax, check, label: str | None = None):
    """A :class:`planner.check.posecheck.PoseCheck`: each body green when free, red when not."""
    from matplotlib.patches import Polygon

    for u in check.units:
        colour = FREE_COLOUR if u.free else BLOCKED_COLOUR
        ax.add_patch(Polygon(u.corners, closed=True, fc=colour + (0.35,), ec=colour, lw=1.4, zorder=7))
        near = u.nearest
        if not u.free and near.body_xy is not None and near.clearance < u.required:
            ax.plot([near.body_xy[0]], [near.body_xy[1]], "x", color=BLOCKED_COLOUR, ms=8, mew=2, zorder=9)
    hitches = check.report.trajectory.hitches[0]
    if len(hitches):
        ax.plot(hitches[:, 0], hitches[:, 1], ".", color="0.1", ms=4, zorder=8)
    if label:
        free = sum(u.free for u in check.units)
        if free:
            ax.plot([], [], "s", color=FREE_COLOUR, label=f"{label}: {free} unit(s) free")
        if free < len(check.units):
            ax.plot([], [], "s", color=BLOCKED_COLOUR,
                    label=f"{label}: {len(check.units) - free} unit(s) NOT free (x: nearest point)")


def _draw_ends(ax, result, ends):
    """The chain at start and goal (checked by the library) and the turning circles of radius R there."""
    from matplotlib.patches import Circle

    radius = float(result.turning_radius)
    for k, (name, check) in enumerate(zip(("chain at start", "chain at goal"), ends)):
        if check is None:  # e.g. a non-finite pose: nothing to draw there, the rest still helps
            continue
        _draw_chain(ax, check, name)
        pose = check.pose
        for side in (1.0, -1.0):
            cx = pose.x - side * radius * math.sin(pose.yaw)
            cy = pose.y + side * radius * math.cos(pose.yaw)
            ax.add_patch(Circle((cx, cy), radius, fill=False, ec="0.25", ls=(0, (4, 3)), lw=0.9, zorder=4,
                                label=f"turning circles, R = {radius:.2f} m" if k == 0 and side > 0 else None))


def _nice_step(extent: float) -> float:
    """1, 2 or 5 times a power of ten, giving about 6-12 grid lines over ``extent`` (m)."""
    raw = max(extent, 1e-9) / 12.0
    power = 10.0 ** math.floor(math.log10(raw))
    for m in (1.0, 2.0, 5.0, 10.0):
        if raw <= m * power:
            return m * power
    return 10.0 * power


def plot_pose(grid, check, png_path: str | os.PathLike, *, title: str | None = None,
              provenance: dict | None = None, window: tuple[float, float, float, float] | None = None) -> Path:
    """Draw the map with a metric grid in map coordinates, and the chain at a pose if given.

    Parameters
    ----------
    grid : planner.model.grid.OccupancyGrid
    check : planner.check.posecheck.PoseCheck or None
        The chain is drawn green where it is free and red where it is not, the
        tractor pose as an arrow; ``None`` draws the map alone.
    png_path : str or PathLike
        Written atomically.
    title : str, optional
    provenance : dict, optional
        Stored in the PNG's text metadata.
    window : (x0, y0, x1, y1), optional
        The part of the map to draw (m, map frame); default the whole map.

    Returns
    -------
    Path
    """
    Figure, Canvas = import_matplotlib()
    from matplotlib.ticker import MultipleLocator

    outline = _map_outline(grid)
    if window is not None:
        lo, hi = np.array(window[:2], float), np.array(window[2:], float)
    else:
        lo, hi = outline.min(axis=0), outline.max(axis=0)
        pad = 0.02 * float(max(hi - lo))
        lo, hi = lo - pad, hi + pad
    fig, ax = _map_figure(Figure, grid, lo, hi, legend_width=3.0)
    ox, oy, oyaw = map(float, grid.origin)
    ax.plot([ox], [oy], "+", color=(0.1, 0.3, 0.8), ms=10, mew=1.5, zorder=3,
            label=f"map origin ({ox:g}, {oy:g}, {math.degrees(oyaw):g}°)")
    if lo[0] < 0 < hi[0] and lo[1] < 0 < hi[1]:
        ax.axhline(0.0, color=(0.1, 0.3, 0.8), lw=0.7, alpha=0.6, zorder=1)
        ax.axvline(0.0, color=(0.1, 0.3, 0.8), lw=0.7, alpha=0.6, zorder=1)
    major = _nice_step(float(max(hi - lo)))
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_locator(MultipleLocator(major))
        axis.set_minor_locator(MultipleLocator(major / 5.0))
    ax.grid(True, which="major", color=(0.2, 0.35, 0.8), lw=0.5, alpha=0.55)
    ax.grid(True, which="minor", color=(0.2, 0.35, 0.8), lw=0.3, alpha=0.2)
    ax.tick_params(labelsize=8)
    if check is not None:
        _draw_chain(ax, check, "chain")
        vehicle = check.report.vehicle
        p = check.pose
        _pose_marker(ax, (p.x, p.y, p.yaw), (0.1, 0.1, 0.35),
                     f"({p.x:.2f}, {p.y:.2f}, {math.degrees(p.yaw):.0f}°)",
                     max(0.6, 0.6 * float(vehicle.tractor.body.length)))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel("x (m, map frame)")
    ax.set_ylabel("y (m, map frame)")
    if title is None:
        title = (f"{grid.cols} x {grid.rows} cells at {grid.resolution:g} m — grid every {major:g} m"
                 f" (minor {major / 5:g} m)")
        if check is not None:
            title += f" — {check.report.vehicle.name}: {'FREE' if check.passed else 'NOT FREE'}"
    ax.set_title(title, fontsize=10)
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, framealpha=0.9)
    return save_png(fig, Canvas, png_path, provenance)


def _title(report, result) -> str:
    parts = []
    vehicle = report.vehicle if report is not None else result.vehicle if result is not None else None
    if vehicle is not None:
        parts.append(f"{vehicle.name} ({vehicle.n_trailers} trailer{'s' if vehicle.n_trailers != 1 else ''})")
    if result is not None:
        parts.append(f"plan: {result.status.value}, {len(result.attempts)} attempt(s)")
    if report is not None:
        n = len(report.violations)
        parts.append(f"verification {'PASS' if report.passed else 'FAIL'}"
                     + (f", {n} violation{'s' if n != 1 else ''}" if n else "")
                     + f", path {report.trajectory.s[-1]:.1f} m")
    return " — ".join(parts)


def plot_verification(report, grid, png_path: str | os.PathLike, *, provenance: dict | None = None) -> Path:
    """:func:`plot_plan` for a verification report (the CLI's ``verify --png``)."""
    return plot_plan(report, grid, png_path, provenance=provenance)


# ---------------------------------------------------------------- profiles


def _shade_reverse(ax, s, direction):
    direction = np.asarray(direction)
    rev = direction < 0
    if not rev.any():
        return
    padded = np.concatenate([[False], rev, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    for k, (a, b) in enumerate(zip(edges[0::2], edges[1::2] - 1)):
        ax.axvspan(s[a], s[b], color="0.85", zorder=0, label="reverse" if k == 0 else None)


def _shade_spans(ax, violations, colour, label):
    """One band per stretch of s where any of ``violations`` holds (overlaps merged, so shades do not stack)."""
    spans = sorted((v.s_start, v.s_end) for v in violations)
    merged: list[list[float]] = []
    for a, b in spans:
        if merged and a <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], b)
        else:
            merged.append([a, b])
    for k, (a, b) in enumerate(merged):
        ax.axvspan(a, max(b, a + 1e-3), color=rgb(colour), alpha=0.18, zorder=0, label=label if k == 0 else None)


def plot_profiles(report, png_path: str | os.PathLike, *, grid=None, provenance: dict | None = None) -> Path:
    """Joint angles (deg) against their limits, and obstacle clearance per unit, over s; save as PNG.

    Parameters
    ----------
    report : planner.check.verification.VerificationReport
    png_path : str or PathLike
        Written atomically.
    grid : planner.model.grid.OccupancyGrid, optional
        The map of the report. With it the lower panel shows every unit's
        clearance lower bound (distance field at its covering circles, every
        ~5 cm); without it only each unit's exact minimum clearance (marked).
    provenance : dict, optional
        Stored in the PNG's text metadata (:func:`png_metadata`), run id included.

    Returns
    -------
    Path

    Raises
    ------
    OptionalDependencyError
        When matplotlib is not installed.
    """
    Figure, Canvas = import_matplotlib()
    traj = report.trajectory
    names = tuple(report.unit_names)
    fig = Figure(figsize=(10.0, 7.0), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    s = traj.s

    _shade_reverse(ax1, s, traj.direction)
    for i in range(traj.joint_angles.shape[1]):
        colour = rgb(unit_colour(i + 1))
        lim = math.degrees(float(report.joint_limits[i]))
        ax1.plot(s, np.degrees(traj.joint_angles[:, i]), color=colour, lw=1.3, label=f"θ{i + 1}")
        ax1.axhline(lim, color=colour, ls="--", lw=0.9, alpha=0.8, label=f"±limit θ{i + 1} ({lim:.1f}°)")
        ax1.axhline(-lim, color=colour, ls="--", lw=0.9, alpha=0.8)
    _shade_spans(ax1, [v for v in report.violations if v.kind.value == "joint_limit"],
                 VIOLATION_COLOURS["joint_limit"], "joint-limit violation")
    ax1.axhline(0.0, color="0.5", lw=0.5)
    ax1.set_ylabel("joint angle (deg)")
    ax1.set_title(f"{report.vehicle.name}: joint angles and limits (CCW positive)", fontsize=10)
    ax1.grid(True, lw=0.3, alpha=0.6)
    if traj.joint_angles.shape[1]:
        ax1.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)

    _shade_reverse(ax2, s, traj.direction)
    top = 0.0
    if grid is not None:
        from planner.check.verification import clearance_series

        s_lb, lower = clearance_series(report, grid, sample_indices(report.trajectory.s))
        for u, name in enumerate(names):
            ax2.plot(s_lb, lower[:, u], color=rgb(unit_colour(u)), lw=1.2, label=f"{name} (lower bound)")
        top = float(np.nanmax(lower)) if lower.size else 0.0
    for u, c in enumerate(report.obstacle_clearance):
        if math.isfinite(c.clearance):
            ax2.plot([c.s], [c.clearance], marker="D", ms=6, color=rgb(unit_colour(u)), mec="black", mew=0.6,
                     ls="none", label=f"{names[u]} exact min {c.clearance:.2f} m")
            top = max(top, c.clearance)
    required = report.options.obstacle_clearance
    ax2.axhline(required, color="red", ls="--", lw=1.0, label=f"required {required:.2f} m")
    _shade_spans(ax2, [v for v in report.violations if v.kind.value in ("unit_obstacle", "outside_map")],
                 VIOLATION_COLOURS["unit_obstacle"], "obstacle / outside-map violation")
    # far from obstacles the bound grows without interest: keep the near range readable
    ax2.set_ylim(min(-0.1, required - 0.1, *(c.clearance - 0.1 for c in report.obstacle_clearance
                                             if math.isfinite(c.clearance))),
                 max(0.5, min(top, 3.0) + 0.1))
    ax2.set_ylabel("obstacle clearance (m)")
    ax2.set_xlabel("tractor arc length s (m)")
    ax2.set_title("clearance (lower bound from the distance field; diamonds: exact minimum)"
                  if grid is not None else "exact minimum clearance per unit", fontsize=10)
    ax2.grid(True, lw=0.3, alpha=0.6)
    ax2.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax2.set_xlim(float(s[0]), float(s[-1]) if s[-1] > s[0] else float(s[0]) + 1.0)
    return save_png(fig, Canvas, png_path, provenance)
