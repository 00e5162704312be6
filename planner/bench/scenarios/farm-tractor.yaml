# A farm tractor with two off-axle trailers (turning radius ~7 m): up a 10 m
# lane and through a 4.5 m gate met at right angles, which the train can only
# take straightened out.
name: farm-tractor
description: "farm tractor, two off-axle trailers, lane and 4.5 m field gate"
map: farm
vehicle: farm-tractor
queries: bundled
quick: {planners: [bitstar, rrtconnect], seeds: 3, time_limit: 2.0, queries: [0, 2]}
full: {planners: all, seeds: 10, time_limit: 5.0}
