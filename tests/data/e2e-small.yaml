# A short chase for the end-to-end tests: a goal moving straight up, three pursuers with the
# three laws, capture in about 20 s of simulated time.
name: e2e-small
dt: 0.01
capture_radius: 0.5
end: {on: first_capture, max_time: 120}
seed: 7
goal:
  start: [0, 0]
  motion: {kind: straight, speed: 0.5, heading: 1.5707963}
robots:
  - {id: r0, start: [-15, -10], speed: 1.25, law: vpgl}
  - {id: r1, start: [15, -10], speed: 1.25, law: dpgl, alpha: -0.2094395}
  - {id: r2, start: [0, -20], speed: 1.25, law: pn}
obstacles:
  - {kind: circle, center: [0, -8], radius: 1.5}
sensing: {range: 15, noise_std: 0.0}
