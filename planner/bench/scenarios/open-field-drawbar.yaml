# Long queries (150-200 m) for a drawbar truck across a 200 m meadow: the
# large-map case of the scenario suite.
name: open-field-drawbar
description: "drawbar truck across a 200 m meadow (long queries, large map)"
map: open_field
vehicle: drawbar-truck
queries: bundled
quick: {planners: [bitstar, rrtconnect], seeds: 3, time_limit: 2.0, queries: [0]}
full: {planners: all, seeds: 10, time_limit: 5.0}
