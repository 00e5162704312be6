# AASHTO WB-62 [WB-19] interstate semitrailer as in the 2001 Green Book: width
# 2.6 m, front overhang 1.2 m, WB1 6.6 m, kingpin to the centre of the rear
# tandem 12.3 m (40.5 ft; NCHRP Report 505 recommended 12.5 m), rear overhang
# 0.8 m, kingpin on the drive axle. Used to compare a template with the
# published minimum turning path (tests/test_template.py).
name: aashto-wb62
description: "AASHTO WB-62 [WB-19] interstate semitrailer (2001 Green Book dimensions), 20.9 m"
tractor: {front: 7.8, rear: 0.5, width: 2.6, hitch_offset: 0.0, max_curvature: 0.2}
trailers:
  - {tongue: 12.3, hitch_offset: 0.0, joint_limit_deg: 90, front: 13.5, rear: 0.8, width: 2.6}
