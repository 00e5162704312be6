# Stations on maps/warehouse.yaml for `trailer-planner matrix` (the 12 of benchmarks/bench_matrix.py).
# Tractor axle poses: x, y in metres, heading in degrees; each leaves room for the 11.6 m
# tugger train standing straight behind it. goal_unit (tractor | last | unit index) and tags
# are optional; pairs: all (the default), a list of [from, to], or {from_tags: [...], to_tags: [...]}.
stations:
  - {name: stage-w, x: 16.0, y: 5.3, yaw_deg: 0, tags: [staging]}
  - {name: stage-mid, x: 34.0, y: 5.3, yaw_deg: 0, tags: [staging]}
  - {name: stage-e, x: 40.0, y: 8.0, yaw_deg: 180, tags: [staging]}
  - {name: stage-back, x: 44.0, y: 3.0, yaw_deg: 180, tags: [staging]}
  - {name: aisle-0, x: 18.9, y: 22.0, yaw_deg: 90, tags: [aisle]}
  - {name: aisle-2, x: 32.5, y: 22.0, yaw_deg: 90, tags: [aisle]}
  - {name: aisle-4, x: 46.1, y: 22.0, yaw_deg: 90, tags: [aisle]}
  - {name: aisle-1-s, x: 25.7, y: 14.0, yaw_deg: 270, tags: [aisle]}
  - {name: aisle-3-s, x: 39.3, y: 14.0, yaw_deg: 270, tags: [aisle]}
  - {name: cross-w, x: 24.0, y: 28.25, yaw_deg: 180, tags: [cross]}
  - {name: cross-e, x: 50.0, y: 28.25, yaw_deg: 0, tags: [cross]}
  - {name: bay, x: 8.0, y: 28.25, yaw_deg: 180, tags: [bay]}
pairs: all
