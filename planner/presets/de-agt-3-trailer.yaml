# Three on-axle trailers behind a car-like tractor: the benchmark geometry of
# DE-AGT (Zheng et al., MERL, 2025), tractor wheelbase 2.396 m and trailer
# lengths 2 m (hitch to axle), every hitch on the axle ahead (the "standard
# n-trailer", differentially flat). Only those lengths are taken from the
# source; the rest is assumed and stated here: steering lock 0.6 rad
# (max_curvature = tan(0.6) / 2.396 = 0.285 1/m), joint stops 80 deg,
# a 1.8 m wide tractor 3.3 m ahead of and 0.5 m behind its rear axle,
# trailers 1.4 m wide with 0.9 m ahead of and 0.5 m behind their axles (short
# bodies on a drawbar: with on-axle hitches a 2 m trailer leaves 0.6 m between bodies).
# Steering rate: lock_to_lock_time 6 s, the AutoTURN-class swept-path tools' default (issue 21);
# the source gives none. wheelbase: the source's, so the CSV and nav_msgs/Path outputs carry the road-wheel angle.
name: de-agt-3-trailer
description: "DE-AGT benchmark chain (MERL 2025): wheelbase 2.396 m, three on-axle 2 m trailers"
tractor: {front: 3.3, rear: 0.5, width: 1.8, hitch_offset: 0.0, max_curvature: 0.285, lock_to_lock_time: 6.0,
          wheelbase: 2.396}
trailers:
  - {tongue: 2.0, hitch_offset: 0.0, joint_limit_deg: 80, front: 0.9, rear: 0.5, width: 1.4}
  - {tongue: 2.0, hitch_offset: 0.0, joint_limit_deg: 80, front: 0.9, rear: 0.5, width: 1.4}
  - {tongue: 2.0, hitch_offset: 0.0, joint_limit_deg: 80, front: 0.9, rear: 0.5, width: 1.4}
