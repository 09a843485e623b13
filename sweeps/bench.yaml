# `pursuit bench sweep`: eight runs of equal cost, about a second each on a quiet core (a goal
# faster than its robot is never caught, so every run is exactly 80 000 ticks of one robot).
name: bench
generate: {start_distance: 10, goal_speed: 1.0, max_time: 800}
set: {speed_ratio: 0.9, goal_motion: straight}
grid:
  seed: [1, 2, 3, 4, 5, 6, 7, 8]
