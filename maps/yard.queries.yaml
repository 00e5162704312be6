# Start/goal poses for yard: x, y in metres, yaw in degrees.
map: yard.yaml
queries:
- start: {x: 30.0, y: 12.0, yaw_deg: 0.0}
  goal: {x: 29.0, y: 33.0, yaw_deg: 90.0}
- start: {x: 41.0, y: 33.0, yaw_deg: 90.0}
  goal: {x: 59.0, y: 33.0, yaw_deg: -90.0}
- start: {x: 23.0, y: 33.0, yaw_deg: -90.0}
  goal: {x: 50.0, y: 12.0, yaw_deg: 180.0}
