"""The demo tells its story (issue 24 item 10).

A plan whose stage 1 candidate failed verification (a trailer clips the rack)
shows that candidate in its picture and its recording although there is one
attempt. The demo's own plan passes at its first candidate, so the demo also
plans the tractor alone, as a chain-unaware planner would, and draws what that
path does to the carts (``test_examples.py`` checks the real demo's run); the
DXF is written or its absence is said in one line; the DXF header's extents
frame the drawing.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.chain.steering import steering_limit
from planner.chain.trajectory import speed_profile
from planner.check.verification import verify
from planner.model.grid import OccupancyGrid
from planner.model.path import Pose, Segment, TractorPath
from planner.model.vehicle import load_vehicle
from planner.pipeline import Attempt, PlanRequest, PlanResult, PlanStatistics, PlanStatus

START = Pose(12.0, 5.0, 0.0)


@pytest.fixture(scope="module")
def grid():
    """30 x 20 m at 0.1 m, walled, with a block north-east of the start that a left turn cuts."""
    values = np.zeros((200, 300), np.int8)
    values[:, :3] = values[:, -3:] = values[:3, :] = values[-3:, :] = 100
    values[80:200, 220:240] = 100
    return OccupancyGrid(values, 0.1)


@pytest.fixture(scope="module")
def story(grid):
    """A plan as the demo's: stage 1's only candidate clips the block, stage 2's path passes."""
    vehicle = load_vehicle("tugger-train")
    clipping = TractorPath(START, (Segment(0.0, 1, 6.0), Segment(0.25, 1, math.pi / 2 / 0.25),
                                   Segment(0.0, 1, 4.0)))
    rejected = verify(vehicle, grid, clipping)
    assert not rejected.passed
    good_path = TractorPath(START, (Segment(0.0, 1, 6.0),))
    good = verify(vehicle, grid, good_path)
    assert good.passed
    attempts = (Attempt(0, "exact", clipping, rejected, 4.0, 0.1, (), 0, 0.1, "forbid 1 disc(s) where trailers "
                        "touched"),)
    return PlanResult(
        status=PlanStatus.SUCCESS, reason="stage 2 (chain search, probe after attempt 1)", path=good_path,
        report=good, trajectory=speed_profile(good.trajectory), attempts=attempts,
        statistics=PlanStatistics(0.1, 0.2, 0.3, 1, "bitstar", 0, stage="chain"),
        request=PlanRequest(start=START, goal=Pose(18.0, 5.0, 0.0)), steering=steering_limit(vehicle),
        turning_radius=4.0, vehicle=vehicle)


def test_the_only_candidate_that_failed_is_shown(story):
    from dataclasses import replace

    from viz.style import shown_attempts

    assert shown_attempts(story) == story.attempts
    passed = replace(story, attempts=(replace(story.attempts[0], report=story.report),))
    assert shown_attempts(passed) == ()  # the returned path's own attempt is the path, not a candidate
    assert shown_attempts(replace(story, attempts=())) == ()


def test_the_picture_draws_the_rejected_candidate_with_one_attempt(tmp_path, story, grid):
    pytest.importorskip("matplotlib")
    from dataclasses import replace

    from PIL import Image

    from viz.plots import plot_plan

    with_candidate = np.asarray(Image.open(plot_plan(story, grid, tmp_path / "story.png", title="t")).convert("RGB"))
    without = np.asarray(Image.open(plot_plan(replace(story, attempts=()), grid, tmp_path / "bare.png", title="t"))
                         .convert("RGB"))
    # before: a single attempt drew nothing, so both pictures were the same
    assert with_candidate.shape != without.shape or np.any(with_candidate != without)


def test_the_recording_logs_the_rejected_candidate_with_one_attempt(tmp_path, story, grid):
    pytest.importorskip("rerun")
    from viz.recording import record_plan

    summary = record_plan(story, grid, tmp_path / "story.rrd")
    entities = set(summary.entities)
    # before: a single attempt was not logged at all
    assert any(e.startswith("world/attempts/0/tractor_path") for e in entities), sorted(entities)
    assert any(e.startswith("world/attempts/0/violations") for e in entities), sorted(entities)
    assert "world/attempts/0/note" in entities


def test_the_dxf_header_extents_frame_the_drawing(story):
    ezdxf = pytest.importorskip("ezdxf")
    import io

    from planner.io.dxf import dxf_text, report_layers

    doc = ezdxf.read(io.StringIO(dxf_text(report_layers(story.report))))
    lo, hi = doc.header["$EXTMIN"], doc.header["$EXTMAX"]
    # before: ezdxf's placeholders, +1e20 / -1e20
    assert all(abs(v) < 1e6 for v in (*lo, *hi)), (lo, hi)
    x0, y0, x1, y1 = np.array([env.bounds for env in story.report.envelopes]).T
    assert lo[0] <= x0.min() + 1e-6 and lo[1] <= y0.min() + 1e-6
    assert hi[0] >= x1.max() - 1e-6 and hi[1] >= y1.max() - 1e-6
    # the extents are the drawing's, not the map's: within the text's reach of the envelopes
    assert hi[0] - lo[0] < (x1.max() - x0.min()) + 10.0
    assert not doc.audit().has_errors


def test_the_demo_says_in_one_line_why_there_is_no_dxf():
    from planner.cli.main import _demo_absences

    assert _demo_absences({"png": "p.png", "dxf": "p.dxf"}, ["p.png", "p.dxf"]) == []
    assert _demo_absences({"png": "p.png", "dxf": None}, ["p.png"]) == [
        "no DXF written: pip install ezdxf (or '.[dxf]') for plan.dxf"]
    assert _demo_absences({"png": "p.png", "dxf": "p.dxf"}, ["p.png"]) == [
        "no DXF written: the plan has no path checked for the whole chain to draw"]
    assert _demo_absences({"png": None, "dxf": "p.dxf"}, ["p.dxf"]) == [
        "no picture written: pip install matplotlib (or '.[png]') for plan.png"]


def _tractor_only(path, report):
    from planner.analysis.baseline import TractorOnly
    from planner.sampling.tractor import PlannerName, TractorPlan, TractorStatus

    plan = TractorPlan(TractorStatus.EXACT, path, path.length, 0.01, 0.02, PlannerName("bitstar"), 0)
    return TractorOnly(plan, report, 4.0, 4000)


def test_the_tractor_only_comparison_is_drawn_and_recorded_with_the_unit_it_makes_clip(story, grid, tmp_path):
    pytest.importorskip("rerun")
    pytest.importorskip("matplotlib")
    from matplotlib.figure import Figure

    from viz.plots import _draw_baseline, plot_plan
    from viz.recording import record_plan

    clipping = story.attempts[0]
    baseline = _tractor_only(clipping.path, clipping.report)
    worst = clipping.report.first_violation()
    assert baseline.chain_passed is False and baseline.describe().startswith("the tractor alone (bitstar, 4000 ")
    assert clipping.report.unit_names[worst.unit] in baseline.describe()
    labels = _draw_baseline(Figure().add_subplot(), baseline, story.report.unit_names, step=0.05)
    assert labels[0].startswith("the tractor alone, trailers ignored")
    assert labels[1].startswith(f"tractor alone, rejected: {clipping.report.unit_names[worst.unit]}")
    assert plot_plan(story, grid, tmp_path / "p.png", baseline=baseline).stat().st_size > 0
    summary = record_plan(story, grid, tmp_path / "p.rrd", baseline=baseline)
    assert any(e.startswith("world/baseline/tractor_path") for e in summary.entities)
    assert "world/baseline/note" in summary.entities
    assert any(e.startswith("world/baseline/violations") for e in summary.entities)
    without = record_plan(story, grid, tmp_path / "q.rrd")
    assert not any(e.startswith("world/baseline") for e in without.entities) and without.recording_id != \
        summary.recording_id
