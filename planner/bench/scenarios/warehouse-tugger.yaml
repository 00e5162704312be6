# The headline case: a tugger train with 4 carts in the warehouse. The bundled
# queries (planner/scenarios.py) include turns from a rack aisle into the cross
# aisle, where carts that follow a tight tractor path cut the inside rack
# corner, and a run along the staging area.
name: warehouse-tugger
description: "tugger train (4 carts) between staging area, rack aisles and the bay"
map: warehouse
vehicle: tugger-train
queries: bundled
quick: {planners: [bitstar, rrtconnect], seeds: 3, time_limit: 2.0}
full: {planners: all, seeds: 10, time_limit: 5.0}
