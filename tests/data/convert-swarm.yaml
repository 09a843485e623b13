# A small swarm with noise, a random goal and both obstacle kinds, for the conversion tests.
name: convert-swarm
dt: 0.05
capture_radius: 0.5
seed: 3
end: {on: all_captured, max_time: 50}
goal: {start: [0, 0], motion: {kind: random_turns, speed: 0.8, mean_interval: 1.0}}
swarm:
  count: 12
  placement: {kind: ring, center: [0, 0], radius: 12}
  speed: 1.25
  law: dpgl
  alpha_spread: [-0.5, 0.5]
obstacles:
  - {kind: circle, center: [4, 4], radius: 1.0}
  - {kind: polygon, points: [[-6, -6], [-4, -6], [-4, -3]]}
sensing: {range: 8, noise_std: 0.2}
