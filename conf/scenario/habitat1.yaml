# Paper scenario (3): drive around a habitat module up to the front of its hatch (+x side).
# Schema: see astro1.yaml.
name: habitat1
terrain_seed: 13
start: [-28.0, 0.0, 0.0]
waypoints: [[10.0, 2.0], [5.0, 0.0]]
goal_radius: 1.0
time_limit: 90.0
obstacles:
  - {kind: habitat, x: 0.0, y: 0.0, yaw_deg: 0.0, scale: 1.0}
