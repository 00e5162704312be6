# AASHTO WB-40 [WB-12] intermediate semitrailer, from the metric dimensions of
# the Green Book's design-vehicle table (A Policy on Geometric Design of
# Highways and Streets, Exhibit 2-1): width 2.4 m, length 13.9 m, front
# overhang 0.9 m, rear overhang 0.8 m, WB1 3.8 m, WB2 8.4 m, kingpin to the
# centre of the rear axle 8.4 m (kingpin on the drive axle). The tractor's
# reference point is its drive axle: front = 0.9 + 3.8 m. Used to compare a
# template with the published minimum turning path (tests/test_template.py).
name: aashto-wb40
description: "AASHTO WB-40 [WB-12] intermediate semitrailer (Green Book dimensions), 13.9 m"
tractor: {front: 4.7, rear: 0.5, width: 2.4, hitch_offset: 0.0, max_curvature: 0.2}
trailers:
  - {tongue: 8.4, hitch_offset: 0.0, joint_limit_deg: 90, front: 9.1, rear: 0.8, width: 2.4}
