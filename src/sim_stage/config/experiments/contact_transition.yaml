# Start 1 mm off the surface and command 0.3 N: SPR approaches mode-less at k_f f_d; TTC and
# TTCA run without feed-forward until contact, then blend it in.
description: 0.3 N from 1 mm off the surface, SPR/TTC/TTCA
duration_s: 10.0
params_files: [jhu_stage.yaml]
sim_stage: {initial_gap_m: 0.001}
outer_force_controller:
  reference.type: step
  reference.offset_n: 0.0
  reference.amplitude_n: 0.3
  reference.start_time_s: 0.0
sweep:
  - {param: outer_force_controller.controller, label: '', values: [spr, ttc, ttca]}
report:
  figures:
    - {kind: time_series, title: 'Contact from 1 mm off the surface'}
claims:
  - {kind: near, metric: contact_events, value: 1, tolerance: 0, text: Contact is made once and kept (no bouncing)}
  - {kind: below, metric: overshoot_pct, value: 20.0, text: The force overshoots by less than 20 % on impact}
