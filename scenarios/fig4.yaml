# Figure 4 of Belkhouche & Belkhouche (2005) (and the ranges of figure 5): a fixed goal at
# (10, 0), the robot at (0, 0), an obstacle on the line of sight between them; DPGL with
# alpha0 = +pi/10 and -pi/10 passes it without ever entering obstacle avoidance mode.
# Our layout (the paper gives none): a circle of radius 0.6 centred at (6, 0) on the LOS.
# With a fixed goal the DPGL path is a logarithmic spiral whose lateral offset from the LOS
# peaks at 1.17 m when the range is 3.8 m (x = 6.4): it passes the obstacle surface at
# 0.77 m, and along the whole path the desired heading stays at least 7 degrees outside the
# obstacle's beam (enlarged by d_R 0.3 + a 0.2-0.3 m margin), so pursuit mode never ends.
# `independent_robots: true`: the +pi/10 and -pi/10 robots run side by side without seeing or
# touching each other, as the paper's single-robot runs; t_f = (10 - 0.1) / (1.25 cos(pi/10))
# = 8.33 s.
name: fig4
dt: 0.01
capture_radius: 0.1
end: {on: all_captured, max_time: 60}
goal:
  start: [10, 0]
  motion: {kind: straight, speed: 0.0, heading: 0.0}
robots:
  - {id: dpgl_plus, start: [0, 0], speed: 1.25, law: dpgl, alpha: 0.3141592653589793}
  - {id: dpgl_minus, start: [0, 0], speed: 1.25, law: dpgl, alpha: -0.3141592653589793}
obstacles:
  - {kind: circle, center: [6, 0], radius: 0.6, id: los_obstacle}
independent_robots: true
sensing: {range: 15, noise_std: 0.0}
