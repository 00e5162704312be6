"""Stage 2: deterministic search in the whole chain's state, Hybrid A* over (x, y, phi_0, theta_1..theta_n).

This is stage 2 of :func:`planner.pipeline.plan`, for what a tractor-only
planner cannot do: reversing a chain into a dock, passing rack ends that
trailers clip, and telling "no path at this resolution" from "not found".

Rooms: :mod:`~planner.search.options` (what the search is asked and answers),
:mod:`~planner.search.rollout` (batched primitives and the chain check),
:mod:`~planner.search.continuous` (the continuity check and the pieces of
continuous-curvature paths),
:mod:`~planner.search.dock` (the trailer-steering law, dock shot, steered
primitives, set-up poses, shunt), :mod:`~planner.search.heuristics` (the
distances to go), :mod:`~planner.search.expand` (one pass) and
:mod:`~planner.search.passes` (:class:`~planner.search.passes.ChainSearch`
and the interleaving of passes).

Algorithm (Dolgov, Thrun, Montemerlo, Diebel, IJRR 29(5), 2010, extended to the chain)
--------------------------------------------------------------------------------------
* A node holds the continuous chain state. The closed set is keyed on the
  tractor pose binned at ``xy_resolution`` / ``yaw_resolution`` and on every
  joint angle binned at ``joint_resolution`` (coarse, so chains that differ
  only a little in their trailers do not prune each other).
* Expansions are constant-curvature tractor primitives of one length, at
  ``curvatures`` evenly spaced values in [-gamma_0m, gamma_0m], forward and
  (with ``allow_reverse``) reverse, simulated and checked together for a
  batch of nodes by :func:`planner.search.rollout.rollout`. In reverse the
  curvature limit guarantees nothing: the simulation decides. A passive
  trailer folds up in reverse within about a tongue length, so the reverse
  primitives instead steer the last trailer at fixed curvatures, the
  tractor's curvature coming from feedback on the joint angles
  (:func:`planner.search.dock.steered_rollout`: one trailer's own law, and
  for two and more :class:`planner.chain.reversing.ReverseSteering`).
* Two primitive lengths: a vehicle whose quarter length is at least 1.25
  times the default primitive is searched with primitives of that quarter
  (``coarse_fraction``, ``coarse_curvatures`` of them) and with the default
  length at once, the two passes interleaved batch by batch on a count of
  work (``coarse_share`` to the coarse pass; see :class:`~planner.search.passes.ChainSearch`).
  The first path found is the answer; ``EXHAUSTED`` always comes from the fine pass.
* Cost: tractor arc length, times ``reverse_cost`` in reverse, times
  ``1 + steer_cost |kappa| / gamma_0m``, plus ``switch_cost`` per change of
  direction, plus ``change_cost |kappa - kappa_parent| / gamma_0m`` per change
  of curvature between primitives (Nav2 Smac's non-straight and change
  penalties; the returned path is then smoothed, :mod:`planner.smoothing`).
* Heuristic (:class:`~planner.search.heuristics.GoalHeuristic`):
  ``heuristic_weight`` times the larger of (a) the goal unit's Dubins or
  Reeds-Shepp distance to its goal at its steady radius, scaled to tractor
  metres (:class:`~planner.search.heuristics.CurveDistance`), and (b) the
  obstacle-aware 2-D distance of its body centre to its goal position, by
  Dijkstra over a grid of ``xy_resolution`` cells, computed once per query
  (:class:`~planner.search.heuristics.ObstacleDistance`). For a tractor goal
  with a turning radius of at least 4 cells, also (c) a heading-aware
  distance on a lattice of arcs over cells and heading bins twice the
  closed set's (:class:`~planner.search.heuristics.HeadingLattice`): in
  aisles narrower than a U-turn, (a) and (b) each see a goal that must be
  entered from the other end as close. (c) orders the search only; it is
  not a bound. With a weight > 1 the search is not optimal (bounded
  suboptimality); it stays complete.
* Analytic expansion: from the best node of a batch within ``shot_range`` of
  the goal (every batch near the goal, every fifth at the edge of the range),
  OMPL's Dubins / Reeds-Shepp curve to the goal (for a trailer goal: to the
  tractor pose with the chain straight behind it) is simulated from that
  node's joint angles and accepted if the whole chain passes and the goal
  unit ends within the tolerances (for a trailer goal that the reversing
  dock shot serves, only every eighth such batch: an open-loop curve
  arriving in reverse jack-knifes). For a one-trailer chain that may
  reverse, the best new child lined up in front of the goal (the trailer
  within 45° of the goal heading, inside a cone ahead of it) also tries a
  reversing dock shot (:func:`~planner.search.dock.reverse_dock_shot`).
* Set-up shots (such a chain only): a dock shot works from a chain lined up
  in front of the bay, which a search from far away reaches late. Every
  second batch, the best node tries a forward Dubins curve to each clear
  :func:`~planner.search.dock.setup_poses` pose not yet reached (where a
  driver starts reversing in: pulled past the bay, the chain straight and
  square to it; ``SearchOptions.setups``), at most ``setup_tries`` times
  each; a curve the whole chain passes adds its end as an ordinary node,
  from which the search goes on.
* A tractor goal in front of a bay (such a chain; the straight chain's
  trailer rear within a trailer width of an obstacle): a reversing dock ends
  with the chain bent, so the tractor cannot arrive square to the bay from a
  dock. The search docks the trailer (goal: the straight chain's trailer
  pose) alongside the direct search (``shunt_share`` of the work), then
  shunts: a forward Dubins curve onto the bay's axis ``shunts`` vehicle
  lengths out, and the dock controller straight back until the tractor is
  at its goal (:func:`~planner.search.dock.shunt`). Without a shunt that
  passes, the direct search goes on alone, and it alone decides ``EXHAUSTED``.

With a steering rate (continuous curvature, issue 21)
----------------------------------------------------
Where the vehicle has a ``lock_to_lock_time``, :func:`planner.pipeline.plan`
passes sigma (:meth:`planner.pipeline.PlanRequest.sharpness`, 1/m^2) and
``continuous_at_cusps``, and the search's paths have continuous curvature
between cusps with ``|dkappa/ds| <= sigma``, by construction (as lattice
planners that carry the steering angle in their state):

* the tractor's curvature is part of the state: a node keeps the curvature it
  arrived at, and the closed set bins it at the ``curvatures`` levels;
* a primitive from curvature ``k`` is a clothoid at the rate limit to a level
  (those the rate reaches within the primitive length, and at least the
  nearest on either side; the clothoid rounded up to whole steps), then an
  arc at that level to the primitive length
  (:func:`~planner.search.rollout.clothoid_rollout`); its change of
  curvature costs ``change_cost`` as a change between primitives does;
* at a cusp and at the start, where the vehicle stands, the curvature may
  jump (arcs at every level), unless ``continuous_at_cusps`` (then the
  primitives start from the node's curvature, and the start is straight);
* a chain that reverses by steering its last trailer does so with the
  law's command rate-limited from the node's curvature, and so does the
  dock shot (:mod:`~planner.search.dock`); the shunt (a Dubins curve) is
  not tried;
* analytic and set-up shots start with a clothoid back to straight, then
  CC-Reeds-Shepp / CC-Dubins (:mod:`planner.model.clothoids`) or a forward
  Dubins curve whose curvature steps are ramped by centred clothoids
  (:func:`~planner.search.continuous.ramped`; it keeps the heading and ends
  within centimetres, which the goal tolerance takes), the shorter first;
* every path the search would return is checked
  (:func:`~planner.search.continuous.curvature_defects`); one that is not
  continuous within sigma is never returned (the search goes on).

Without a steering rate the search is the one above, to the bit.

Completeness for the resolution
-------------------------------
With finitely many primitives and bins the search terminates; an empty open
set means no path exists *at this resolution* (``EXHAUSTED``; a finer one may
still find a path). The 2-D Dijkstra only prunes what no unit placement can
reach: a cell is passable unless the distance field proves an obstacle
within the goal unit's inscribed radius of every point of the cell, so a
goal whose unit cannot get out (walled in) is answered at once.

What the claim rests on, check by check, against :func:`planner.check.verification.verify`
(which samples the path at the same node spacing, ``step``):

* obstacles: the rollout checks every ~cell with a margin that covers the
  motion between checked nodes (``obstacle_clearance + 0.75 spacing + 1 cm``).
  A primitive that only this margin rejects (no joint limit, no certain
  contact, no exact distance below the required clearance) is checked again
  at every node against each unit's own required clearance + 1e-9 m, where
  the child could still matter (not in the closed set, or at the goal), so
  the search never rejects a primitive that verification would pass;
* joint limits: 1e-3 rad inside each effective limit (against rounding
  differences from verification's own simulation);
* curvature: primitives keep |kappa| <= ``gamma``, which the pipeline sets to
  the stage-1 radius (``radius_margin`` / gamma_0m); part of the resolution;
* the closed set: a child is dropped when a cheaper node reached its bin
  (Hybrid A*), although its continuous state differs: part of the resolution;
* analytic and dock shots, the dock candidates' cone and the heuristic's
  weight only order the search or add paths; they never prune. The order
  still decides which continuous state stands for a bin, so ``EXHAUSTED`` is
  this search's answer at its resolution, not a proof: a pass that exhausts
  with one heuristic may find a path with another, or at another length.

Determinism: no randomness, ties broken by insertion order, passes
interleaved on counts; the same inputs give the same path in any process on
any machine, as long as neither the time budget nor ``max_expansions`` stops
the search first. A search stopped and resumed (:meth:`~planner.search.passes.ChainSearch.run`)
makes the same expansions as one that ran through.
"""
