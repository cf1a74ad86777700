# The paper's 0.5 N step at six force gains: first-order responses, tau close to 1/(k k_f).
description: 0.5 N force step at k_f 0.025 ... 0.5 (SPR; a step has no feed-forward to speak of)
duration_s: 5.0
params_files: [jhu_stage.yaml]
outer_force_controller:
  controller: spr
  reference.type: step
  reference.offset_n: 0.0
  reference.amplitude_n: 0.5
  reference.start_time_s: 0.5
sweep:
  - {param: outer_force_controller.k_f, label: kf, values: [0.025, 0.05, 0.075, 0.1, 0.2, 0.5]}
report:
  figures:
    - {kind: overlay, signal: f_n, series: k_f, title: 'Step responses per force gain'}
    - {kind: metric_vs, metric: time_constant_s, x: k_f, title: 'Time constant vs force gain'}
claims:
  - {kind: first_order, where: {}, stiffness_n_per_m: 86.9, tolerance_pct: 10.0, max_k_f: 0.2,
     text: 'The responses are first order with tau close to 1/(k k_f) (k_f <= 0.2)'}
  - {kind: decreasing, metric: time_constant_s, across: k_f, text: A higher force gain responds faster}
  - {kind: below, metric: steady_error_pct, where: {k_f: 0.5}, value: 0.3,
     text: The steady-state error at k_f = 0.5 is below 0.3 %}
