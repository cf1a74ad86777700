# The environment stiffens from 86.9 to 173.8 N/m at 5 s, mid-run: TTC keeps its now wrong
# gamma, TTCA re-estimates it. The error window is the second half (10-20 s): after the transient.
description: Stiffness doubles at 5 s on the 0.5 Hz sine, TTC vs TTCA
duration_s: 20.0
params_files: [jhu_stage.yaml, sine_test.yaml]
sim_stage: {stiffness_schedule: [0.0, 86.9, 5.0, 173.8]}
outer_force_controller: {alpha: 5.0}
sweep:
  - {param: outer_force_controller.controller, label: '', values: [ttc, ttca]}
report:
  figures:
    - {kind: time_series, title: 'Stiffness doubles at 5 s'}
    - {kind: estimate, series: controller, title: 'Compliance estimate against the true 1/k'}
claims:
  - {kind: less, metric: peak_error_pct, lower: {controller: ttca}, higher: {controller: ttc},
     text: After the change TTCA tracks better than TTC}
  - {kind: near, metric: gamma_hat_error_pct, where: {controller: ttca}, value: 0.0, tolerance: 10.0,
     text: "TTCA's estimate follows the new compliance (1/173.8 m/N, within 10 %, from the stage's ground truth)"}
