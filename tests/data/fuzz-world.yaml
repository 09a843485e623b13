# Fuzz tests: a world that keeps stepping for minutes (a fixed goal 400 m away), three robots.
name: fuzz-world
dt: 0.01
capture_radius: 0.5
seed: 3
end: {on: first_capture, max_time: 3600}
goal:
  start: [0, 0]
  motion: {kind: straight, speed: 0.0, heading: 0.0}
robots:
  - {id: r0, start: [-400, 0], speed: 1.25, law: vpgl}
  - {id: r1, start: [400, 0], speed: 1.25, law: dpgl, alpha: 0.3}
  - {id: r2, start: [0, -400], speed: 1.25, law: pn}
sensing: {range: 15, noise_std: 0.0}
