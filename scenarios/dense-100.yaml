# A benchmark beyond the paper: a DENSE swarm. 100 pursuers start uniformly at random inside
# a 120 m x 120 m arena (seeded, no overlaps), so that each senses about six others within
# its 15 m range, among 12 circular obstacles and an evasive goal. The obstacle layout was
# drawn once with numpy's default_rng(100) (radii 1-3 m, 4 m apart, 12 m clear of the goal's
# start) and is written out here. Every robot chases until all have captured, so a timed
# measurement never ends early. All choices are ours: `pursuit bench loop` runs it.
name: dense-100
dt: 0.01
capture_radius: 1.0
seed: 100
end: {on: all_captured, max_time: 100000}
bounds: [[-60, -60], [60, 60]]
goal:
  start: [0, 0]
  motion: {kind: evasive, speed: 1.0, heading: 0.3, flee_range: 10.0}
swarm: {count: 100, placement: {kind: random}, speed: 1.25, law: dpgl,
        alpha_spread: [-0.5, 0.5], id_prefix: s}
sensing: {range: 15, noise_std: 0.0}
obstacles:
  - {kind: circle, center: [36.18, 10.43], radius: 1.58}
  - {kind: circle, center: [-49.36, 51.15], radius: 2.19}
  - {kind: circle, center: [31.35, 44.32], radius: 2.38}
  - {kind: circle, center: [-33.48, 52.0], radius: 1.57}
  - {kind: circle, center: [13.96, 8.75], radius: 2.2}
  - {kind: circle, center: [3.81, 53.54], radius: 2.0}
  - {kind: circle, center: [29.27, -0.63], radius: 3.0}
  - {kind: circle, center: [51.69, -11.49], radius: 1.64}
  - {kind: circle, center: [39.12, 32.33], radius: 2.38}
  - {kind: circle, center: [-9.88, -11.91], radius: 1.26}
  - {kind: circle, center: [13.55, -45.1], radius: 1.55}
  - {kind: circle, center: [-46.18, 2.61], radius: 2.09}
