# The EU semitrailer preset with its semitrailer lengthened by 1.0 m between
# the kingpin and the axle group (14.6 m trailer, 17.5 m combination). It is
# over the 16.5 m limit and must fail the 12.50 / 5.30 m turning-circle test:
# the trailer cuts into the inner circle (tests/test_turntest.py).
name: semitrailer-lengthened
description: "EU semitrailer with the trailer lengthened 1 m between kingpin and axles (17.5 m)"
tractor: {front: 4.8, rear: 0.9, width: 2.55, hitch_offset: -0.3, max_curvature: 0.28}
trailers:
  - {tongue: 8.7, hitch_offset: 0.0, joint_limit_deg: 90, front: 10.3, rear: 4.3, width: 2.55}
