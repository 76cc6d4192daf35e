# Paper scenario (4): navigate around two sets of ladders standing across the route.
# Schema: see astro1.yaml.
name: ladder1
terrain_seed: 14
start: [-14.0, 0.0, 0.0]
waypoints: [[10.0, 0.0], [13.0, 4.0]]
goal_radius: 1.0
time_limit: 75.0
obstacles:
  - {kind: ladder, x: -5.0, y: -0.8, yaw_deg: 180.0, scale: 1.0}
  - {kind: ladder, x: -5.0, y: 0.0, yaw_deg: 180.0, scale: 1.0}
  - {kind: ladder, x: -5.0, y: 0.8, yaw_deg: 180.0, scale: 1.0}
  - {kind: ladder, x: 3.0, y: -0.4, yaw_deg: 180.0, scale: 1.0}
  - {kind: ladder, x: 3.0, y: 0.4, yaw_deg: 180.0, scale: 1.0}
  - {kind: ladder, x: 3.0, y: 1.2, yaw_deg: 180.0, scale: 1.0}
