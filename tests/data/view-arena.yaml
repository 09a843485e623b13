# A long real-time run to watch in the viewer tests: a goal faster than its pursuers circles
# among obstacles, so robots keep moving, meet obstacles (avoidance mode) and rarely capture.
name: view-arena
dt: 0.01
capture_radius: 0.5
end: {on: all_captured, max_time: 600}
seed: 3
bounds: [[-30, -30], [30, 30]]
goal:
  start: [0, 0]
  motion: {kind: circle, speed: 1.5, heading: 0.0, turn_rate: 0.12}
robots:
  - {id: r0, start: [-20, -20], speed: 1.0, law: vpgl}
  - {id: r1, start: [20, -20], speed: 1.0, law: dpgl, alpha: -0.3}
  - {id: r2, start: [20, 20], speed: 1.0, law: dpgl, alpha: 0.3}
  - {id: r3, start: [-20, 20], speed: 1.0, law: pn}
  - {id: r4, start: [0, -25], speed: 1.0, law: vpgl}
  - {id: r5, start: [0, 25], speed: 1.0, law: dpgl, alpha: 0.2}
obstacles:
  - {kind: circle, center: [6, 6], radius: 2.0}
  - {kind: circle, center: [-8, 4], radius: 2.5}
  - {kind: circle, center: [0, -12], radius: 2.0}
  - {kind: circle, center: [10, -8], radius: 1.5}
  - {kind: polygon, points: [[-14, -14], [-10, -14], [-10, -10], [-14, -10]]}
sensing: {range: 10, noise_std: 0.0}
