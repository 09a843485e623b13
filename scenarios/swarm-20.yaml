# A demo beyond the paper: 20 pursuers close in on an evasive goal among obstacles inside a
# bounded 80 m x 80 m arena. The goal (speed 1) cruises until a pursuer comes within 8 m,
# then runs straight away from the nearest one, sliding along the walls. Pursuers (speed
# 1.25) start on two rings around it: 10 DPGL robots with deviations spread over
# [-0.5, 0.5] rad (they fan out and cut the goal off) and 10 VPGL robots nearer in.
# Robots are obstacles to each other. All choices here are ours; placement is seeded.
name: swarm-20
dt: 0.01
capture_radius: 1.0
seed: 7
end: {on: first_capture, max_time: 120}
bounds: [[-40, -40], [40, 40]]
goal:
  start: [0, 0]
  motion: {kind: evasive, speed: 1.0, heading: 0.7, flee_range: 8.0}
swarm:
  - {count: 10, placement: {kind: ring, center: [0, 0], radius: 32}, speed: 1.25, law: dpgl,
     alpha_spread: [-0.5, 0.5], id_prefix: d}
  - {count: 10, placement: {kind: ring, center: [0, 0], radius: 24}, speed: 1.25, law: vpgl,
     id_prefix: v}
obstacles:
  - {kind: circle, center: [12, 6], radius: 2.0}
  - {kind: circle, center: [-10, 12], radius: 2.5}
  - {kind: circle, center: [-14, -8], radius: 1.5}
  - {kind: circle, center: [6, -15], radius: 2.0}
  - {kind: circle, center: [20, -20], radius: 3.0}
  - {kind: circle, center: [-25, 22], radius: 2.0}
  - {kind: polygon, points: [[16, 18], [21, 18], [21, 21], [16, 21]]}
  - {kind: polygon, points: [[-24, -24], [-19, -26], [-17, -21]]}
sensing: {range: 15, noise_std: 0.0}
