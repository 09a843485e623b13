# Scenario 2 of Belkhouche & Belkhouche (2005) (figure 11): the goal starts at (0, 0) and moves
# +y at speed 1; the robot starts at (-50, -50) at speed 1.25; VPGL and DPGL alpha0 = -pi/15
# and +pi/15; capture radius 1. The paper reports t_f = 242 (VPGL), 288 (-pi/15) and 214
# (+pi/15, which leads the goal from here). VPGL's closed form (docs/METHOD.md §2) gives 242.2.
# Our choices: `independent_robots: true` runs the three laws side by side from the same start
# without seeing or touching each other, as the paper's single-robot runs; `all_captured`
# reports every robot's capture time.
name: paper-s2
dt: 0.01
capture_radius: 1.0
end: {on: all_captured, max_time: 600}
goal:
  start: [0, 0]
  motion: {kind: straight, speed: 1.0, heading: 1.5707963267948966}
robots:
  - {id: vpgl, start: [-50, -50], speed: 1.25, law: vpgl}
  - {id: dpgl_minus, start: [-50, -50], speed: 1.25, law: dpgl, alpha: -0.20943951023931956}
  - {id: dpgl_plus, start: [-50, -50], speed: 1.25, law: dpgl, alpha: 0.20943951023931956}
independent_robots: true
sensing: {range: 15, noise_std: 0.0}
