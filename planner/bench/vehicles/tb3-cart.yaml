# A scaled-down tow robot for the TurtleBot3 world map, whose pillars stand
# 1.1 m apart: a TurtleBot3 Burger sized robot (datasheet 138 x 178 mm,
# differential drive, axle point taken at mid-length, so no curvature limit
# of its own) towing a small 0.25 x 0.18 m cart on a hook 0.12 m behind the
# axle (0.05 m beyond the robot's rear); the cart's fixed axle 0.05 m from its
# rear edge, its front 0.05 m behind the hook. The cart and hook are a
# benchmark construction at the robot's scale, not a product.
name: tb3-cart
description: "TurtleBot3-Burger-sized robot (0.14 x 0.18 m) with a 0.25 x 0.18 m cart"
tractor: {front: 0.07, rear: 0.07, width: 0.18, hitch_offset: 0.12}
trailers:
  - {tongue: 0.25, hitch_offset: 0.0, joint_limit_deg: 70, front: 0.2, rear: 0.05, width: 0.18}
