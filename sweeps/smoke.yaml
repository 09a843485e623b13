# A small sweep the tests run: 4 guidance variants x 2 speed ratios x 2 random draws = 16 runs
# of a few sim seconds each (well under a second of wall time), obstacles included.
name: smoke
generate:
  start_distance: 8
  arena: 60
  obstacle_density: 1.0   # about 4 circles in the 60 m x 60 m arena
  obstacle_radius: 2.0
  max_time: 40
list:
  - {law: vpgl}
  - {law: dpgl, alpha: 0.20943951023931953}    # +pi/15
  - {law: dpgl, alpha: -0.20943951023931953}   # -pi/15
  - {law: pn}
grid:
  speed_ratio: [1.25, 2.0]
draws:
  count: 2
  seed: 11
  params:
    seed: {integers: [0, 1000000]}
    goal_motion: {choice: [straight, circle, zigzag, random_turns, evasive]}
