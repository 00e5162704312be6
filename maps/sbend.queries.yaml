# Start/goal poses for sbend: x, y in metres, yaw in degrees.
map: sbend.yaml
queries:
- start: {x: 15.5, y: 5.0, yaw_deg: 0.0}
  goal: {x: 47.0, y: 23.5, yaw_deg: 0.0}
- start: {x: 35.5, y: 19.0, yaw_deg: 180.0}
  goal: {x: 3.0, y: 6.0, yaw_deg: 180.0}
