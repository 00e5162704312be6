# A real map: the AWS RoboMaker small warehouse (maps/005, 14 x 21 m at 5 cm;
# provenance in ../maps/README.md) with the agv-cart. Shelving in the
# south-east as rows of legs with 1.9 m aisles, pallet stacks in the middle.
name: real-aws-warehouse-agv
description: "real map: AWS RoboMaker small warehouse, tow robot with a cart"
map: ../maps/aws-small-warehouse/map.yaml
vehicle: agv-cart
queries:
  - {label: west hall to the end of aisle 1, start: {x: -3.5, y: -4, yaw_deg: 90}, goal: {x: 3.65, y: -8, yaw_deg: -90}}
  - {label: aisle 1 to the west hall, start: {x: 3.65, y: -5, yaw_deg: 90}, goal: {x: -3.5, y: -8, yaw_deg: -90}}
  - {label: south end to the north along the middle, start: {x: 1.0, y: -7.5, yaw_deg: 90}, goal: {x: 0.5, y: 6.5, yaw_deg: 90}}
  - {label: middle into aisle 2, start: {x: -1, y: -1, yaw_deg: 0}, goal: {x: 5.55, y: -6, yaw_deg: -90}}
quick: {planners: [bitstar], seeds: 2, time_limit: 10.0, queries: [0, 2]}
full: {planners: [bitstar, rrtconnect], seeds: 5, time_limit: 10.0}
