# Start/goal poses for warehouse: x, y in metres, yaw in degrees.
map: warehouse.yaml
queries:
- start: {x: 18.0, y: 5.3, yaw_deg: 0.0}
  goal: {x: 7.0, y: 30.0, yaw_deg: 90.0}
- start: {x: 18.9, y: 16.0, yaw_deg: 90.0}
  goal: {x: 8.0, y: 28.25, yaw_deg: 180.0}
- start: {x: 7.0, y: 26.0, yaw_deg: 90.0}
  goal: {x: 42.0, y: 5.3, yaw_deg: 0.0}
- start: {x: 18.0, y: 5.3, yaw_deg: 0.0}
  goal: {x: 52.0, y: 5.3, yaw_deg: 0.0}
