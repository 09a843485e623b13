# Eight runs of equal cost, 0.6 to 2 s each on this machine's fast and slow days (120 000
# ticks: a goal faster than the robot is never caught), long enough to kill a worker or stop
# the sweep in the middle of it (at 30 000 ticks a fast day finished all eight before a
# Ctrl-C after the first could land).
name: slow
generate: {start_distance: 10, goal_speed: 1.0, max_time: 1200}
set: {speed_ratio: 0.9, goal_motion: straight}
grid:
  seed: [1, 2, 3, 4, 5, 6, 7, 8]
