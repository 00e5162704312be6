# Start/goal poses for farm: x, y in metres, yaw in degrees.
map: farm.yaml
queries:
- start: {x: 20.0, y: 6.0, yaw_deg: 0.0}
  goal: {x: 75.0, y: 40.0, yaw_deg: 0.0}
- start: {x: 75.0, y: 40.0, yaw_deg: 180.0}
  goal: {x: 20.0, y: 6.0, yaw_deg: 180.0}
- start: {x: 20.0, y: 6.0, yaw_deg: 0.0}
  goal: {x: 20.0, y: 50.0, yaw_deg: 180.0}
