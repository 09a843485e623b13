# `pursuit bench sweep`: sixteen runs of equal cost, about a second each on a quiet core. A
# goal twice as fast as its robot that does not head straight at it is never caught (seeds 8, 11
# and 14 do, so they are left out): every run is exactly 80 000 ticks of one robot, checked.
name: bench
generate: {start_distance: 10, goal_speed: 1.0, max_time: 800}
set: {speed_ratio: 0.5, goal_motion: straight}
grid:
  seed: [1, 2, 3, 4, 5, 6, 7, 9, 10, 12, 13, 15, 16, 17, 18, 19]
