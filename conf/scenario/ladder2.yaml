# Paper scenario (5): navigate between two sets of ladders (a 2.4 m gap at y = 0); the
# straight line to the first waypoint runs into the left set. Schema: see astro1.yaml.
name: ladder2
terrain_seed: 15
start: [-12.0, 6.0, 0.0]
waypoints: [[10.0, -2.0], [16.0, 4.0]]
goal_radius: 1.0
time_limit: 90.0
obstacles:
  - {kind: ladder, x: 0.0, y: 1.5, yaw_deg: 180.0, scale: 1.0}
  - {kind: ladder, x: 0.0, y: 2.3, yaw_deg: 180.0, scale: 1.0}
  - {kind: ladder, x: 0.0, y: 3.1, yaw_deg: 180.0, scale: 1.0}
  - {kind: ladder, x: 0.0, y: -1.5, yaw_deg: 180.0, scale: 1.0}
  - {kind: ladder, x: 0.0, y: -2.3, yaw_deg: 180.0, scale: 1.0}
  - {kind: ladder, x: 0.0, y: -3.1, yaw_deg: 180.0, scale: 1.0}
