# Scenario 3 of Belkhouche & Belkhouche (2005) (figures 13, 14): a goal moving parallel to the
# y axis and two obstacles. The robot follows VPGL until the first obstacle blocks its desired
# heading (point A), avoids with a changing deviation (B, C), and follows VPGL again after C.
# Our layout (the paper gives none): goal from (30, 0) along +y at speed 1, the robot at
# (0, 0) at speed 1.25. Both obstacles sit on the obstacle-free VPGL path (which passes
# (18.5, 6.3) at t = 16 and (23.5, 11.9) at t = 22; capture at t = 62.7 without obstacles,
# the closed form of docs/METHOD.md §2, 68.5 with them):
# a circle and a square. Sensing range 15, so the first obstacle comes into view, and blocks,
# at t = 8.7 near (10.6, 1.8) (point A); one detour passes both obstacles, and pursuit resumes
# at t = 22.8 near (25.1, 10.9), behind the second. For the dashed obstacle-free comparison
# run the same file without `obstacles`.
name: paper-s3
dt: 0.01
capture_radius: 1.0
end: {on: first_capture, max_time: 200}
goal:
  start: [30, 0]
  motion: {kind: straight, speed: 1.0, heading: 1.5707963267948966}
robots:
  - {id: vpgl, start: [0, 0], speed: 1.25, law: vpgl}
obstacles:
  - {kind: circle, center: [18.0, 6.5], radius: 1.5, id: o1}
  - {kind: polygon, points: [[22.5, 11.0], [24.5, 11.0], [24.5, 13.0], [22.5, 13.0]], id: o2}
sensing: {range: 15, noise_std: 0.0}
