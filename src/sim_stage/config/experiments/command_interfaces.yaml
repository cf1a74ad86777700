# The paper's sine test through each command interface a real arm takes: a joint velocity (the
# paper's), a joint position (a position-servoed axis calibrated to the paper's 20 Hz position
# bandwidth) and a Cartesian twist (MoveIt Servo's input). doc/real_arms.md says why the errors differ.
description: SPR, TTC and TTCA on the 0.5 Hz sine through a velocity, a position and a twist interface
duration_s: 20.0
notes: |
  How the position interface changes the errors, and why. A position-servoed joint follows its
  reference through a P position loop with velocity feed-forward around the velocity loop,
  X/X_r = a (s + k_p) / (s^2 + a s + a k_p) with a = k_v/m = 72.8 rad/s and k_p = 62.9 1/s (the
  paper's 20 Hz position bandwidth). Its velocity error is therefore s^2 / (s^2 + a s + a k_p)
  of the reference - 0.27 % at 0.5 Hz in the model - against s / (s + a), 4.6 %, for the
  velocity loop alone: the position loop integrates the velocity error away. TTC's force error
  is bounded by the inner loop's velocity error over k_f, so TTC and TTCA track about twice as
  well through the position servo (what is left is friction and the sampled feed-forward). SPR
  has no feed-forward: its error comes from the reference's rate, not from the servo, and
  barely moves. The twist interface drives the same velocity loop as the joint velocity one,
  and gives the same numbers to the last digit.
params_files: [jhu_stage.yaml, sine_test.yaml]
sweep:
  - {param: outer_force_controller.controller, label: '', values: [spr, ttc, ttca]}
  - {param: [sim_stage.servo_interface, outer_force_controller.command_interface], label: via_,
     values: [velocity, position, twist]}
report:
  figures:
    - {kind: overlay, title: 'TTCA through each interface', where: {controller: ttca}}
    - {kind: metric_vs, metric: peak_error_pct, x: via, title: 'Peak error by command interface'}
claims:
  - {kind: less, metric: peak_error_pct, across: controller,
     lower: {controller: [ttc, ttca], via: position}, higher: {controller: [ttc, ttca], via: velocity},
     text: 'TTC and TTCA track better through the position servo: its position loop corrects the velocity loop lag'}
  - {kind: less, metric: peak_error_pct, across: via,
     lower: {controller: [ttc, ttca]}, higher: {controller: spr},
     text: TTC and TTCA beat SPR through every interface}
