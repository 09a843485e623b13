# The paper's claims over many random maneuvers (`make sweep-report` runs it and writes its
# report into the README). 340 random cases, each run with six guidance variants: VPGL, PN and
# DPGL with alpha0 = +-pi/15 and +-pi/8, so every comparison is paired (same start, goal motion,
# speed ratio and seed). 2040 runs.
# - VPGL vs DPGL vs PN capture time for v_R / v_G from 1.05 to 2 (robot speed = ratio x goal
#   speed 1 m/s), over five goal maneuvers;
# - the sign of alpha0 relative to the goal's heading (scenarios 1 and 2 generalised: the
#   random start and goal heading make +alpha0 lead the goal in about half the cases);
# - capture rate: Props. 2 and 3 say VPGL always captures when v_R > v_G. Each run is given
#   1.5 times VPGL's worst-case capture time (r0 - eps) / (v_R - v_G) (eq. 11 with alpha_R = 0),
#   so a VPGL run that is not captured would contradict them.
name: paper-claims
generate:
  goal_speed: 1.0
list:
  - {law: vpgl}
  - {law: pn}
  - {law: dpgl, alpha: 0.20943951023931953}    # +pi/15
  - {law: dpgl, alpha: -0.20943951023931953}   # -pi/15
  - {law: dpgl, alpha: 0.39269908169872414}    # +pi/8
  - {law: dpgl, alpha: -0.39269908169872414}   # -pi/8
set:
  time_limit_factor: 1.5
draws:
  count: 340
  seed: 2005
  params:
    seed: {integers: [0, 1000000000]}
    speed_ratio: {uniform: [1.05, 2.0]}
    goal_motion: {choice: [straight, circle, zigzag, random_turns, evasive]}
    start_distance: {uniform: [10.0, 30.0]}
