# A real map: the TurtleBot3 world (turtlebot3_navigation2/map, 5 cm cells;
# provenance in ../maps/README.md), a 5.5 m hexagon with nine pillars 1.1 m
# apart, with a TurtleBot3-sized robot and cart (../vehicles/tb3-cart.yaml).
# Clearances are scaled down with the vehicle.
name: real-tb3-world-cart
description: "real map: TurtleBot3 world, a TurtleBot3-sized robot with a small cart, between pillars"
map: ../maps/turtlebot3/map.yaml
vehicle: ../vehicles/tb3-cart.yaml
# pillars 1.1 m apart: the cart passes them at 3 cm, below the default 0.10 m obstacle clearance
request: {tractor_clearance: 0.03, obstacle_clearance: 0.03}
queries:
  - {label: west to east between the pillars, start: {x: -2.0, y: -0.55, yaw_deg: 0}, goal: {x: 2.0, y: 0.55, yaw_deg: 0}}
  - {label: south to north between the pillars, start: {x: -0.55, y: -1.9, yaw_deg: 90}, goal: {x: 0.55, y: 1.9, yaw_deg: 90}}
  - {label: round the pillars and back, start: {x: 1.8, y: -0.55, yaw_deg: 90}, goal: {x: -1.8, y: 0.55, yaw_deg: -90}}
quick: {planners: [bitstar], seeds: 2, time_limit: 10.0}
full: {planners: [bitstar, rrtconnect], seeds: 5, time_limit: 10.0}
