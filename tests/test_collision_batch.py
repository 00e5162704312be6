"""ObstacleWorld.distance on a batch (issue 23): numpy box distances near obstacles, fcl only where they cannot say.

A verification asks for the distances of hundreds of boxes near obstacles at
once; the nearest points are read for one box at a time. The batch takes the
distances of clear boxes within reach from the numpy box distances and finds
their points with fcl only when they are read, so these check both: the same
distances and points as fcl box by box, and fewer fcl queries.
"""

from __future__ import annotations

import numpy as np

from planner.check import collision
from planner.check.collision import ObstacleWorld
from planner.io.scenarios import build


def near_boxes(world: ObstacleWorld, n: int, seed: int, hl: float, hw: float):
    """``n`` boxes of the warehouse, most of them within a metre of a rack or the wall."""
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = world.grid.bounds()
    centres = rng.uniform([x0, y0], [x1, y1], (8 * n, 2))
    yaws = rng.uniform(-np.pi, np.pi, 8 * n)
    one_by_one = np.array([world.distance(centres[i:i + 1], yaws[i:i + 1], hl, hw).distance[0]
                           for i in range(8 * n)])
    # mostly clear boxes within reach, some colliding: as a verification's doubtful nodes
    pick = np.concatenate([np.flatnonzero((one_by_one > 0) & (one_by_one < 0.9))[:n],
                           np.flatnonzero(one_by_one <= 0)[:n // 10]])
    return centres[pick], yaws[pick], one_by_one[pick]


def test_a_batch_gives_fcls_distances_and_points_with_fewer_fcl_queries(monkeypatch):
    world = ObstacleWorld(build("warehouse"))
    hl, hw = 1.1, 0.45
    centres, yaws, reference = near_boxes(world, 150, seed=3, hl=hl, hw=hw)
    placed = []
    real = collision._placed_box

    def counted(c, *args):
        placed.append(len(c))
        return real(c, *args)

    monkeypatch.setattr(collision, "_placed_box", counted)
    for signed in (True, False):
        placed.clear()
        batch = world.distance(centres, yaws, hl, hw, signed=signed)
        clear = reference > 0
        assert clear.sum() == 150 and (~clear).sum() == 15  # clear boxes within reach, and colliding ones
        expected = reference if signed else np.maximum(reference, 0.0)
        assert np.abs(batch.distance - expected).max() <= 1e-12
        assert np.array_equal(batch.colliding, ~clear)
        # most boxes were measured without an fcl query ...
        assert sum(placed) < 0.3 * len(centres), placed
        # ... and their points, read later, are fcl's for each box alone
        for i in (0, 7, 42, 99):
            alone = world.distance(centres[i:i + 1], yaws[i:i + 1], hl, hw, signed=signed)
            np.testing.assert_array_equal(batch.point_on_body[i], alone.point_on_body[0])
            np.testing.assert_array_equal(batch.point_on_obstacle[i], alone.point_on_obstacle[0])
