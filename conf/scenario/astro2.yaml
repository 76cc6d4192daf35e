# Paper scenario (2): drive from the back to the front of an astronaut (a second one stands
# on the way to the goal). Schema: see astro1.yaml.
name: astro2
terrain_seed: 12
start: [-16.0, -2.0, 0.0]
waypoints: [[6.0, -1.0], [4.0, 8.0]]
goal_radius: 1.0
time_limit: 90.0
obstacles:
  - {kind: astronaut, x: -4.0, y: -1.45, yaw_deg: 0.0, scale: 1.0}
  - {kind: astronaut, x: 5.0, y: 3.5, yaw_deg: -90.0, scale: 1.0}
