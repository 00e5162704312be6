# Start/goal poses for parking: x, y in metres, yaw in degrees.
map: parking.yaml
queries:
- start: {x: 3.5, y: 8.5, yaw_deg: 0.0}
  goal: {x: 19.0, y: 6.5, yaw_deg: 0.0}
- start: {x: 5.0, y: 9.0, yaw_deg: 0.0}
  goal: {x: 6.0, y: 5.8, yaw_deg: 180.0}
- start: {x: 10.0, y: 9.0, yaw_deg: 0.0}
  goal: {x: 20.0, y: 4.5, yaw_deg: -90.0}
