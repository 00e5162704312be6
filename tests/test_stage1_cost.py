"""What a stage-1 answer costs (issue 23): no improvement window by default, no segment recovery for a dropped path."""

from __future__ import annotations

import numpy as np

from planner import PlanRequest, Pose, plan
from planner.model.grid import OccupancyGrid
from planner.model.vehicle import load_vehicle
from planner.sampling import tractor


def _slalom() -> OccupancyGrid:
    """30 x 16 m, two walls from alternate sides: a tractor path with turns, which OMPL's simplifier shortens."""
    cells = np.zeros((160, 300), np.int8)
    cells[:100, 95:105] = 100
    cells[60:, 195:205] = 100
    return OccupancyGrid(cells, 0.1)


def test_a_default_plan_returns_its_verified_first_solution_without_an_improvement_window(monkeypatch):
    allowances = []
    real = tractor.plan_tractor

    def spied(grid, query, **kw):
        judge = kw["improve_after"]

        def judged(path):
            allowances.append(judge(path))
            return allowances[-1]

        return real(grid, query, **dict(kw, improve_after=judged))

    monkeypatch.setattr(tractor, "plan_tractor", spied)
    result = plan(_slalom(), load_vehicle("agv-cart"), PlanRequest(start=Pose(3, 3, 0), goal=Pose(27, 13, 0),
                                                                   time_limit=20.0))
    assert result.ok and result.statistics.stage == "tractor", result.reason
    assert allowances == [None]  # verified, and returned as it is: no OMPL time went into improving it


def test_the_raw_solution_is_not_recovered_when_the_simplified_one_is_kept(monkeypatch):
    recovered = []
    real = tractor.path_from_states

    def counted(recovery, start, states):
        recovered.append(len(states))
        return real(recovery, start, states)

    monkeypatch.setattr(tractor, "path_from_states", counted)
    body = load_vehicle("agv-cart").tractor.body
    kept = 0
    for seed in range(6):
        recovered.clear()
        found = tractor.plan_tractor(_slalom(), tractor.TractorQuery(
            start=Pose(3, 3, 0), goal=Pose(27, 13, 0), turning_radius=2.0, footprint=body, seed=seed,
            clearance=0.1, max_iterations=2000), improve_after=lambda path: None)
        assert found.ok
        # the simplified path's states alone; the raw path's only when it is the one returned
        assert len(recovered) == 1, (seed, recovered)
        kept += found.simplified
    assert kept >= 2
