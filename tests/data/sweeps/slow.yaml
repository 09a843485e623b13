# Eight runs of equal cost, about half a second each on a quiet core (30 000 ticks: a goal
# faster than the robot is never caught), long enough to kill a worker or stop the sweep in
# the middle of it.
name: slow
generate: {start_distance: 10, goal_speed: 1.0, max_time: 300}
set: {speed_ratio: 0.9, goal_motion: straight}
grid:
  seed: [1, 2, 3, 4, 5, 6, 7, 8]
