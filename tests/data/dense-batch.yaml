# A dense swarm just above the batch guidance's threshold (72 robots, `BATCH_FROM` is 64) for
# the tests: dense-small's density (each robot senses about six others within 15 m) in a
# 102 m x 102 m arena, nine obstacles, an evasive goal; 1 s of simulated time.
name: dense-batch
dt: 0.01
capture_radius: 1.0
seed: 72
end: {on: all_captured, max_time: 1.0}
bounds: [[-51, -51], [51, 51]]
goal:
  start: [0, 0]
  motion: {kind: evasive, speed: 1.0, heading: 0.3, flee_range: 10.0}
swarm: {count: 72, placement: {kind: random}, speed: 1.25, law: dpgl,
        alpha_spread: [-0.5, 0.5], id_prefix: s}
sensing: {range: 15, noise_std: 0.0}
obstacles:
  - {kind: circle, center: [-24.2, -6.5], radius: 1.18}
  - {kind: circle, center: [8.5, 25.9], radius: 2.74}
  - {kind: circle, center: [-15.9, -35.8], radius: 1.8}
  - {kind: circle, center: [8.4, -22.9], radius: 2.29}
  - {kind: circle, center: [31.0, 4.2], radius: 1.5}
  - {kind: circle, center: [-36.7, 22.3], radius: 2.1}
  - {kind: circle, center: [22.8, 38.1], radius: 1.3}
  - {kind: circle, center: [40.2, -30.4], radius: 2.5}
  - {kind: circle, center: [-5.1, 42.6], radius: 1.6}
