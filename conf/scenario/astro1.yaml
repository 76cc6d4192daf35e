# Paper scenario (1): drive from one side of an astronaut to the other.
# Schema (parce_bench.sim.scenarios.Scenario): name; terrain_seed; start [x, y, heading_deg];
# waypoints [[x, y], ...] visited in order (the last is the goal); goal_radius (m);
# time_limit (s of simulated time); obstacles [{kind, x, y, yaw_deg, scale}], kinds from
# parce_bench.sim.assets (astronaut, habitat, ladder, or any registered kind).
name: astro1
terrain_seed: 11
start: [-14.0, 0.0, 0.0]
waypoints: [[10.0, 0.0], [14.0, 5.0]]
goal_radius: 1.0
time_limit: 75.0
obstacles:
  - {kind: astronaut, x: -2.0, y: 0.0, yaw_deg: 90.0, scale: 1.0}
