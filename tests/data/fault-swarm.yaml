# Fault tests: six pursuers on a ring close in on a goal that circles slowly, so that a
# capture takes long enough (about 41 s of simulated time) for agents to be killed and
# restarted on the way.
name: fault-swarm
dt: 0.01
capture_radius: 0.5
seed: 11
end: {on: first_capture, max_time: 300}
goal:
  start: [0, 0]
  motion: {kind: circle, speed: 1.0, heading: 0.0, turn_rate: 0.2}
swarm:
  - {count: 6, placement: {kind: ring, center: [0, 0], radius: 60}, speed: 1.25, law: vpgl,
     id_prefix: f}
sensing: {range: 10, noise_std: 0.0}
