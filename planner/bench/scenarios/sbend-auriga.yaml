# The Auriga-alpha-like robot with 2 carts through a 4 m wide S-bend (6 m
# centre-line radius) between two rooms, both ways.
name: sbend-auriga
description: "Auriga-alpha-like robot with 2 carts through a 4 m S-bend corridor"
map: sbend
vehicle: auriga-alpha-like
queries: bundled
quick: {planners: [bitstar, rrtconnect], seeds: 3, time_limit: 2.0}
full: {planners: all, seeds: 10, time_limit: 5.0}
