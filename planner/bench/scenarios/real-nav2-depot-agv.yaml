# A real map: Nav2's depot (nav2_bringup/maps/depot, 30 x 15 m at 5 cm;
# provenance in ../maps/README.md) with the agv-cart (0.8 m wide). Pallet
# racks in the north-east are mapped as their legs: aisles at x 17.8-20.5
# and 21.6-24.3 (a building column at x 22.6 in the second) reached over a
# 2.2 m band along the north wall; an open hall in the west.
name: real-nav2-depot-agv
description: "real map: Nav2 depot, tow robot with a cart (dock to aisle end, aisle to aisle)"
map: ../maps/nav2_bringup/depot.yaml
vehicle: agv-cart
queries:
  - {label: west dock to aisle 1, start: {x: 4, y: 3, yaw_deg: 0}, goal: {x: 19.15, y: 9, yaw_deg: -90}}
  - {label: aisle 1 to aisle 2, start: {x: 19.15, y: 10, yaw_deg: 90}, goal: {x: 23.55, y: 9.5, yaw_deg: -90}}
  - {label: across the west hall, start: {x: 12, y: 2, yaw_deg: 180}, goal: {x: 3, y: 12, yaw_deg: 90}}
  - {label: west hall to the east wall, start: {x: 5, y: 8, yaw_deg: 0}, goal: {x: 28.7, y: 8, yaw_deg: -90}}
quick: {planners: [bitstar], seeds: 2, time_limit: 10.0, queries: [0, 1]}
full: {planners: [bitstar, rrtconnect], seeds: 5, time_limit: 10.0}
