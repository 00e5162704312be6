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
# Queries 0, 3 and 4 all have solutions (verified paths, 2026-12-16), but within 10 s they are solved
# only sometimes (0) or not at all (3, 4), so they stay here as open targets:
# - 0: stage 1 finds a verified path in ~1 of 2 runs; stage 2 alone does not finish within 10 s.
# - 3 (past the column into the north corridor): stage 2 alone finds a path after 40,917 expansions
#   (339 s at load ~3); stage 1 with a 60 or 120 s budget did in 2 of 3 runs (seed 1 both times; attempt 3, at 25.9 and 10.4 s).
# - 4 (an 81 m path: south, west along the bottom wall, up the west aisle, east, down aisle 1):
#   stage 2 finds it after 27,138 expansions (2.89 m primitives exhaust after 139; 73-133 s);
#   stage 1 did not within 60 s (2 seeds, 16 attempts).
queries:
  - {label: cross aisle to the far end of aisle 2, start: {x: -2, y: 1.5, yaw_deg: 0}, goal: {x: 2, y: -18, yaw_deg: -90}}
  - {label: aisle 1 to aisle 2, start: {x: -5.5, y: -6, yaw_deg: 90}, goal: {x: 2, y: -16, yaw_deg: -90}}
  - {label: east dock lane to the west of the cross aisle, start: {x: 9.5, y: -6, yaw_deg: 90}, goal: {x: -8, y: 1.5, yaw_deg: 180}}
  - {label: aisle 2 to the north corridor (past a column), start: {x: 2, y: -8, yaw_deg: 90}, goal: {x: 0, y: 14, yaw_deg: 0}}
  - {label: east side to the far end of aisle 1, start: {x: 11, y: -8, yaw_deg: -90}, goal: {x: -5.5, y: -18, yaw_deg: -90}}
quick: {planners: [bitstar], seeds: 2, time_limit: 10.0, queries: [0, 1, 2]}
full: {planners: [bitstar, rrtconnect], seeds: 5, time_limit: 10.0}
