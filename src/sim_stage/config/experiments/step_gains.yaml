# The paper's 0.5 N step at six force gains: first-order responses, tau close to 1/(k k_f).
#
# A claim's `paper:` is the figure the paper reports, where it reports one; the claim's band
# is what our model can honestly be expected to meet. test/test_paper_results.py checks every
# claim offline. The inner loop adds its own lag m/k_v = 14 ms, so tau is close to 1/(k k_f)
# while that is much longer than 14 ms (k_f <= 0.2); at k_f = 0.5 (23 ms) the two lags are
# comparable and the response is a little slower and overshoots.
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
     paper: {stated: 'first-order responses, tau close to 1/(k k_f)'},
     text: 'The responses are first order with tau close to 1/(k k_f) (k_f <= 0.2)'}
  - {kind: below, metric: overshoot_pct, where: {k_f: [0.025, 0.05, 0.075, 0.1, 0.2]}, value: 1.0,
     paper: {stated: first-order responses},
     text: "They do not overshoot (< 1 %) while 1/(k k_f) is much longer than the inner loop's 14 ms (k_f <= 0.2)"}
  - {kind: decreasing, metric: time_constant_s, across: k_f, paper: {stated: faster with k_f},
     text: A higher force gain responds faster}
  - {kind: above, metric: overshoot_pct, where: {k_f: 0.5}, value: 1.0, paper: {stated: a small initial oscillation},
     text: "At k_f = 0.5 (1/(k k_f) = 23 ms, near the inner loop's 14 ms) the response overshoots (> 1 %), the
       paper's small initial oscillation (which it puts down to torque-velocity saturation)"}
  - {kind: below, metric: steady_error_pct, where: {k_f: 0.5}, value: 0.3, paper: {value: 0.3, bound: below},
     text: The steady-state error at k_f = 0.5 is below 0.3 %}
  - {kind: below, metric: settling_time_s, where: {k_f: 0.5}, value: 4.5,
     text: At k_f = 0.5 the force settles within 2 % of the step before the run ends (4.5 s after the step)}
