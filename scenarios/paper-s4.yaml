# Scenario 4 of Belkhouche & Belkhouche (2005) (figure 15): two obstacles appear in the robot's
# path one after the other; the robot takes a left detour each time and reaches the goal.
# Our layout (the paper gives none): goal from (30, 0) along +y at speed 1, the robot at
# (-10, 0) at speed 1.25 with VPGL. Each obstacle lies just to the right of the line of sight
# at the moment it comes within the sensing range (15 m), so the LOS is nearer the sector's
# left edge and eq. 45 picks the left side: the first blocks at t = 4.0, the second at
# t = 21.1; pursuit resumes after each (t = 6.1 and 23.2). Capture at t = 84.0.
name: paper-s4
dt: 0.01
capture_radius: 1.0
end: {on: first_capture, max_time: 200}
goal:
  start: [30, 0]
  motion: {kind: straight, speed: 1.0, heading: 1.5707963267948966}
robots:
  - {id: vpgl, start: [-10, 0], speed: 1.25, law: vpgl}
obstacles:
  - {kind: circle, center: [12.0, 1.2], radius: 1.5, id: o1}
  - {kind: circle, center: [28.0, 18.6], radius: 1.5, id: o2}
sensing: {range: 15, noise_std: 0.0}
