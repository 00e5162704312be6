"""The goal check before planning (issue 23 item 2): the Dijkstra of the goal's reachability only when it can matter.

The cheap side (:func:`planner.pipeline._goal_connected`, one labelling of the
passable cells kept with the grid) decides the same "reachable" as
:func:`planner.search.heuristics.goal_reachability`; a plan whose goal it
vouches for leaves the distances to stage 2, which makes them when it runs.
"""

from __future__ import annotations

import numpy as np

from planner import PlanRequest, Pose, load_vehicle, pipeline, plan
from planner.model.grid import OccupancyGrid
from planner.search import heuristics


def pockets() -> OccupancyGrid:
    """30 x 20 m: a walled pocket, a room behind a wall with a 0.4 m slot (too narrow for the cart), open ground."""
    cells = np.zeros((200, 300), np.int8)
    cells[60:140, 180:260] = 100
    cells[80:120, 200:240] = 0  # a 4 m pocket walled in
    cells[:, 100:110] = 100
    cells[150:154, 100:110] = 0  # a 0.4 m slot: narrower than any unit
    return OccupancyGrid(cells, 0.1)


def test_the_cheap_goal_check_agrees_with_the_reachability_it_stands_in_for():
    grid, vehicle = pockets(), load_vehicle("agv-cart")
    rng = np.random.default_rng(5)
    seen = set()
    for x, y, yaw, gx, gy, gyaw in rng.uniform([1, 1, -3, 1, 1, -3], [29, 19, 3, 29, 19, 3], (60, 6)):
        request = PlanRequest(start=Pose(x, y, yaw), goal=Pose(gx, gy, gyaw))
        reach = heuristics.goal_reachability(grid, vehicle, request.start, None, 0, request.goal,
                                             request.search.xy_resolution)
        cheap = pipeline._goal_connected(grid, vehicle, request, 0)
        assert cheap == reach.reachable, (x, y, gx, gy)
        seen.add(cheap)
    assert seen == {True, False}


def test_a_goal_the_cheap_check_vouches_for_is_planned_without_the_dijkstra(monkeypatch):
    calls = []
    real = heuristics.passable_distance

    def counted(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(heuristics, "passable_distance", counted)
    grid, vehicle = pockets(), load_vehicle("agv-cart")
    result = plan(grid, vehicle, PlanRequest(start=Pose(3, 5, 0), goal=Pose(8, 5, 0), time_limit=20.0))
    assert result.ok and result.statistics.stage == "tractor", result.reason
    assert calls == []
    # a walled-in goal is still answered before any planning, by the full check
    walled = plan(grid, vehicle, PlanRequest(start=Pose(3, 5, 0), goal=Pose(22, 10, 0), time_limit=20.0))
    assert walled.status.value == "search_exhausted" and "obstacles cut them apart" in walled.reason
    assert calls == [1] and walled.statistics.attempts == 0
