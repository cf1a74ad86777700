# The outer force controller's site settings: a copy of this file is where an arm's own values go.
# Usage: ros2 run force_control outer_force_controller --ros-args --params-file config/outer_force_controller.yaml
#
# Every default is in the parameter table (doc/parameters.md, `ros2 param describe`), and the
# defaults are the paper's sine test with the adaptive law: TTCA, k_f = 0.5 m/(N s),
# alpha = 1.0, f_d(t) = 0.3 + 0.2 sin(2 pi 0.5 t) N - but no environment is assumed: gamma = 0
# (TTC feeds nothing forward) and TTCA's estimate starts at gamma_min, the stiffest. What the
# controller knows of your arm's servo and environment goes here (the simulated stage's:
# config/jhu_stage.yaml). Set only what your arm changes, with a comment saying why, for example:
#   gamma: 0.001                 # the fixture's spring, 1000 N/m
#   force_limit_n: 1.0           # the fixture's load cell is rated for 1 N
#   sensor_frame_id: tool0_ft    # our driver's frame
outer_force_controller:
  ros__parameters: {}
