# Figure 3 of Belkhouche & Belkhouche (2005), goal G1: a fixed goal at (-5, 0), the robot at
# (5, 0), DPGL with alpha0 = +pi/10 and -pi/10 (speed 1.25); t_f = (r0 - eps) /
# (v_R cos alpha0) (Prop. 4), mirror-image paths about the x axis.
# Our choices: `independent_robots: true` runs the +pi/10 and -pi/10 robots side by side in one
# world without seeing or touching each other, as the paper's single-robot runs; capture
# radius 0.1 so that the paths reach the goal.
name: fig3-g1
dt: 0.01
capture_radius: 0.1
end: {on: all_captured, max_time: 60}
goal:
  start: [-5, 0]
  motion: {kind: straight, speed: 0.0, heading: 0.0}
robots:
  - {id: dpgl_plus, start: [5, 0], speed: 1.25, law: dpgl, alpha: 0.3141592653589793}
  - {id: dpgl_minus, start: [5, 0], speed: 1.25, law: dpgl, alpha: -0.3141592653589793}
independent_robots: true
sensing: {range: 15, noise_std: 0.0}
