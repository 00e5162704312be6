# Start/goal poses for open_field: x, y in metres, yaw in degrees.
map: open_field.yaml
queries:
- start: {x: 20.0, y: 20.0, yaw_deg: 45.0}
  goal: {x: 180.0, y: 120.0, yaw_deg: 90.0}
- start: {x: 100.0, y: 20.0, yaw_deg: 90.0}
  goal: {x: 100.0, y: 180.0, yaw_deg: 90.0}
- start: {x: 30.0, y: 100.0, yaw_deg: 0.0}
  goal: {x: 170.0, y: 60.0, yaw_deg: -90.0}
