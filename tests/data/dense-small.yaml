# A short dense swarm for the tests: 30 pursuers at random in a 66 m x 66 m arena (each senses
# about six others within 15 m), four obstacles, an evasive goal; 2 s of simulated time.
name: dense-small
dt: 0.01
capture_radius: 1.0
seed: 30
end: {on: all_captured, max_time: 2.0}
bounds: [[-33, -33], [33, 33]]
goal:
  start: [0, 0]
  motion: {kind: evasive, speed: 1.0, heading: 0.3, flee_range: 10.0}
swarm: {count: 30, placement: {kind: random}, speed: 1.25, law: dpgl,
        alpha_spread: [-0.5, 0.5], id_prefix: s}
sensing: {range: 15, noise_std: 0.0}
obstacles:
  - {kind: circle, center: [-15.69, -4.21], radius: 1.18}
  - {kind: circle, center: [5.5, 16.79], radius: 2.74}
  - {kind: circle, center: [-10.31, -23.19], radius: 1.8}
  - {kind: circle, center: [5.44, -14.84], radius: 2.29}
