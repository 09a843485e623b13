# Six runs of about a second each (20 000 ticks: a goal faster than the robot is never caught),
# long enough to kill a worker in the middle of the sweep.
name: slow
generate: {start_distance: 10, goal_speed: 1.0, max_time: 200}
set: {speed_ratio: 0.9, goal_motion: straight}
grid:
  seed: [1, 2, 3, 4, 5, 6]
