# A 16.5 m tractor-semitrailer to and from pre-dock poses in the loading yard.
name: yard-semitrailer
description: "tractor-semitrailer to pre-dock poses past parked trailers"
map: yard
vehicle: semitrailer
queries: bundled
quick: {planners: [bitstar, rrtconnect], seeds: 3, time_limit: 2.0}
full: {planners: all, seeds: 10, time_limit: 5.0}
