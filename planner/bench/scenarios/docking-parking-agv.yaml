# A small tow robot reversing its cart into a parking slot (goal_unit: last)
# on the parking map (planner/scenarios.py): eight 1.4 m slots on the north
# wall (rails at x = 4 + 1.5 j, wall face y = 13.8) and four on the east wall
# (rails at y = 3 + 1.5 j, wall face x = 23.8), 1.8 m deep. The goal is the
# cart's fixed axle on the slot's centre line, the cart facing out of the
# slot, its rear 0.1 m from the wall (axle 0.3 m ahead of the rear). Starts
# are in the lane, a few metres past the slot or heading towards it.
name: docking-parking-agv
description: "tow robot reversing a cart into 8 parking slots (goal on the cart)"
map: parking
vehicle: agv-cart
# the bays were laid out for touching clearance; the default 0.10 m leaves a parked AGV 0.1 mm short
request: {allow_reverse: true, obstacle_clearance: 0.05}
queries:
  - {label: north slot 1, goal_unit: last, start: {x: 7, y: 10, yaw_deg: 0}, goal: {x: 4.75, y: 13.4, yaw_deg: -90}}
  - {label: north slot 3, goal_unit: last, start: {x: 10, y: 9.5, yaw_deg: 0}, goal: {x: 7.75, y: 13.4, yaw_deg: -90}}
  - {label: north slot 5 heading west, goal_unit: last, start: {x: 13, y: 9, yaw_deg: 180}, goal: {x: 10.75, y: 13.4, yaw_deg: -90}}
  - {label: north slot 7 from behind, goal_unit: last, start: {x: 9, y: 10, yaw_deg: 0}, goal: {x: 13.75, y: 13.4, yaw_deg: -90}}
  - {label: north slot 8, goal_unit: last, start: {x: 12, y: 8, yaw_deg: 0}, goal: {x: 15.25, y: 13.4, yaw_deg: -90}}
  - {label: east slot 2 heading south, goal_unit: last, start: {x: 18, y: 8, yaw_deg: -90}, goal: {x: 23.4, y: 5.25, yaw_deg: 180}}
  - {label: east slot 4, goal_unit: last, start: {x: 16, y: 6, yaw_deg: 0}, goal: {x: 23.4, y: 8.25, yaw_deg: 180}}
  - {label: east slot 1 heading south, goal_unit: last, start: {x: 20, y: 10, yaw_deg: -90}, goal: {x: 23.4, y: 3.75, yaw_deg: 180}}
quick: {planners: [bitstar], seeds: 2, time_limit: 10.0, queries: [1, 3, 5]}
full: {planners: [bitstar, rrtconnect], seeds: 5, time_limit: 10.0}
