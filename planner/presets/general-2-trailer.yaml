# General 2-trailer: a car-like truck with an off-axle hitch behind its rear
# axle, a dolly and a semitrailer, in the style of the full-scale research
# vehicle of Linkoping University and Scania: O. Ljungqvist, N. Evestedt,
# D. Axehill, M. Cirillo, H. Pettersson, "A path planning and path-following
# control framework for a general 2-trailer with a car-like tractor",
# J. Field Robotics 36(8):1345-1377, 2019 (arXiv:1904.01651); also N. Evestedt,
# O. Ljungqvist, D. Axehill, IEEE IV 2016 (doi:10.1109/IVS.2016.7535535).
# Kinematic lengths as the paper's vehicle table gives them to our recollection
# (L1 = 4.62 m tractor wheelbase, M1 = 1.66 m hitch behind the drive axle,
# L2 = 3.87 m drawbar to the dolly axle, L3 = 8.0 m kingpin to the semitrailer
# axle, the kingpin on the dolly axle, steering lock 0.73 rad = 42 deg); they
# were not re-read from the paper for this file, so treat the preset as
# "LiU-like", not as the vehicle's data.
# max_curvature = tan(0.73) / 4.62 = 0.194 1/m; wheelbase 4.62 m (L1), so the outputs carry the road-wheel angle.
# Bodies (assumed, typical of a 6x4 tractor, an A-dolly and a 13.6 m
# semitrailer, width 2.55 m): truck front 4.62 + 1.45 m overhang ahead of the
# drive axle, frame 1.2 m behind it; dolly 1.2 m frame about its axle;
# semitrailer 9.6 m ahead of its axle (kingpin setting 1.6 m) and 4.0 m behind.
# Joint stops (assumed): drawbar 60 deg, semitrailer on the dolly 60 deg.
# Steering rate: lock_to_lock_time 6 s, the AutoTURN-class swept-path tools' default (issue 21);
# the source gives none.
name: general-2-trailer
description: "General 2-trailer (LiU-like): car-like truck, off-axle hitch 1.66 m, dolly, semitrailer"
tractor: {front: 6.07, rear: 1.2, width: 2.55, hitch_offset: 1.66, max_curvature: 0.194, lock_to_lock_time: 6.0,
          wheelbase: 4.62}
trailers:
  - {tongue: 3.87, hitch_offset: 0.0, joint_limit_deg: 60, front: 0.6, rear: 0.6, width: 2.4}
  - {tongue: 8.0, hitch_offset: 0.0, joint_limit_deg: 60, front: 9.6, rear: 4.0, width: 2.55}
