# Issue 9's defining yard manoeuvre: the 16.5 m tractor-semitrailer reverses
# its trailer into a dock bay (goal_unit: last). Bays are the eight 5.7 m gaps
# between the dividers at x = 14 + 6 k (planner/scenarios.py, yard); the goal
# is the trailer's axle on the bay's centre line, heading away from the dock
# (-90 deg), its rear 0.3 m short of the dock face at y = 50 (axle 4.3 m
# ahead of the rear: y = 45.4). The bays are 4 m deep, so the trailer's rear
# 4.3 m is between the dividers and the axle stands 0.6 m out of them.
# Starts are where a driver sets up: pulled forward past the bay along the
# yard (heading east, y = 34, below the light pole at (62, 36)), one from
# the other side (heading west), one from the gate lane and issue 9's example
# start (20, 25). The straight chain at every start and goal passes the
# verifier (tests/test_bench_scenarios.py).
name: docking-yard-semitrailer
description: "semitrailer reversing its trailer into 8 dock bays (goal on the last unit)"
map: yard
vehicle: semitrailer
request: {allow_reverse: true}
queries:
  - {label: bay 1 from the lane, goal_unit: last, start: {x: 27, y: 34, yaw_deg: 0}, goal: {x: 17, y: 45.4, yaw_deg: -90}}
  - {label: bay 2 from the lane, goal_unit: last, start: {x: 33, y: 34, yaw_deg: 0}, goal: {x: 23, y: 45.4, yaw_deg: -90}}
  - {label: bay 3 from the lane, goal_unit: last, start: {x: 39, y: 34, yaw_deg: 0}, goal: {x: 29, y: 45.4, yaw_deg: -90}}
  - {label: bay 4 from the lane, goal_unit: last, start: {x: 45, y: 34, yaw_deg: 0}, goal: {x: 35, y: 45.4, yaw_deg: -90}}
  - {label: bay 5 from issue 9's start, goal_unit: last, start: {x: 20, y: 25, yaw_deg: 0}, goal: {x: 41, y: 45.4, yaw_deg: -90}}
  - {label: bay 6 from the lane, goal_unit: last, start: {x: 57, y: 34, yaw_deg: 0}, goal: {x: 47, y: 45.4, yaw_deg: -90}}
  - {label: bay 7 from the east, goal_unit: last, start: {x: 43, y: 34, yaw_deg: 180}, goal: {x: 53, y: 45.4, yaw_deg: -90}}
  - {label: bay 8 from the gate lane, goal_unit: last, start: {x: 50, y: 16, yaw_deg: 90}, goal: {x: 59, y: 45.4, yaw_deg: -90}}
quick: {planners: [bitstar], seeds: 2, time_limit: 10.0, queries: [0, 4, 6, 7]}
full: {planners: [bitstar, rrtconnect], seeds: 5, time_limit: 10.0}
