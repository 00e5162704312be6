# A real map: Nav2's warehouse (nav2_bringup/maps/warehouse, 30 x 50 m at
# 3 cm; provenance in ../maps/README.md) with the tugger train (4 carts,
# 1.0 m wide). Three racks 18 m long with 5-6 m aisles in the south, a cross
# aisle, a long shelf with a corridor north of it, and thin shelving along the
# east wall that only opens to the west of x = 7.6.
name: real-nav2-warehouse-tugger
description: "real map: Nav2 warehouse, tugger train (dock to aisle end, aisle to aisle)"
map: ../maps/nav2_bringup/warehouse.yaml
vehicle: tugger-train
# the north-corridor goal leaves the last cart 8 cm from a column: below the default 0.10 m
request: {obstacle_clearance: 0.05}
# Every query has a solution. Stage 2 alone, count-bound (2026-12-16, the passes interleaved,
# the heading-aware distance, 7 coarse curvatures): 62 / 158 / 54 / 758 / 1,606 expansions for
# queries 0-4. Before: query 0 was solved within 10 s in ~1 run in 4 (stage 1), query 4 in none
# (stage 2 alone then needed 23,342 expansions, 73-133 s), query 3 in ~8 s.
queries:
  - {label: cross aisle to the far end of aisle 2, start: {x: -2, y: 1.5, yaw_deg: 0}, goal: {x: 2, y: -18, yaw_deg: -90}}
  - {label: aisle 1 to aisle 2, start: {x: -5.5, y: -6, yaw_deg: 90}, goal: {x: 2, y: -16, yaw_deg: -90}}
  - {label: east dock lane to the west of the cross aisle, start: {x: 9.5, y: -6, yaw_deg: 90}, goal: {x: -8, y: 1.5, yaw_deg: 180}}
  - {label: aisle 2 to the north corridor (past a column), start: {x: 2, y: -8, yaw_deg: 90}, goal: {x: 0, y: 14, yaw_deg: 0}}
  - {label: east side to the far end of aisle 1, start: {x: 11, y: -8, yaw_deg: -90}, goal: {x: -5.5, y: -18, yaw_deg: -90}}
quick: {planners: [bitstar], seeds: 2, time_limit: 10.0, queries: [0, 1, 2]}
full: {planners: [bitstar, rrtconnect], seeds: 5, time_limit: 10.0}
