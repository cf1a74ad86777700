# The paper's sine test through each command interface a real arm takes: a joint velocity (the
# paper's), a joint position (a position-servoed axis calibrated to the paper's 20 Hz position
# bandwidth) and a Cartesian twist (MoveIt Servo's input). doc/real_arms.md says why the errors differ.
description: SPR, TTC and TTCA on the 0.5 Hz sine through a velocity, a position and a twist interface
duration_s: 20.0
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
