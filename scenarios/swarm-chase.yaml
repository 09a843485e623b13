# The demo: 20 pursuers chase an evasive goal across a bounded 80 m x 80 m arena with
# obstacles. The goal (speed 1) starts ahead of the pack and runs straight away from the
# nearest pursuer once one is within 12 m, sliding along the walls; the pursuers (speed 1.25)
# start in two columns on the left: 10 DPGL robots with deviations spread over [-0.5, 0.5] rad
# (they fan out and cut the goal off) and 10 VPGL robots. Robots are obstacles to each other.
# Since v_R > v_G, capture is guaranteed whatever the goal does (Props. 2, 3). All choices
# here are ours; placement is seeded.
name: swarm-chase
dt: 0.01
capture_radius: 1.0
seed: 7
end: {on: first_capture, max_time: 150}
bounds: [[-40, -40], [40, 40]]
goal:
  start: [16, 0]
  motion: {kind: evasive, speed: 1.0, heading: 0.7, flee_range: 12.0}
swarm:
  - {count: 10, placement: {kind: box, min: [-30, -28], max: [-22, 28]}, speed: 1.25,
     law: dpgl, alpha_spread: [-0.5, 0.5], id_prefix: d}
  - {count: 10, placement: {kind: box, min: [-24, -28], max: [-16, 28]}, speed: 1.25,
     law: vpgl, id_prefix: v}
obstacles:
  - {kind: circle, center: [12, 6], radius: 2.0}
  - {kind: circle, center: [-10, 12], radius: 2.5}
  - {kind: circle, center: [-6, -8], radius: 1.5}
  - {kind: circle, center: [6, -15], radius: 2.0}
  - {kind: circle, center: [20, -20], radius: 3.0}
  - {kind: circle, center: [-25, 32], radius: 2.0}
  - {kind: polygon, points: [[16, 18], [21, 18], [21, 21], [16, 21]]}
  - {kind: polygon, points: [[-4, 24], [1, 22], [3, 27]]}
sensing: {range: 15, noise_std: 0.0}
