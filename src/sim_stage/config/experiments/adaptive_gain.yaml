# TTCA on the 0.25 Hz sine with k_f = 0.075, starting from half the true compliance: how fast
# gamma_hat converges for adaptive gains 0.5 ... 10.
description: TTCA at 0.25 Hz, k_f = 0.075, gamma_hat(0) = gamma / 2, alpha 0.5 ... 10
duration_s: 40.0
params_files: [jhu_stage.yaml, sine_test.yaml]
outer_force_controller:
  controller: ttca
  k_f: 0.075
  gamma_hat_initial: 0.00575375
  reference.frequency_hz: 0.25
sweep:
  - {param: outer_force_controller.alpha, label: alpha, values: [0.5, 1.0, 2.0, 5.0, 10.0]}
report:
  figures:
    - {kind: estimate, where: {alpha: [0.5, 2.0, 10.0]}, series: alpha,
       title: 'Compliance estimate per adaptive gain, with its steady mean +- 5 % and the true 1/k'}
    - {kind: metric_vs, metric: peak_error_pct, x: alpha, title: 'Peak error (second half) vs adaptive gain'}
claims:
  # Against the true compliance of the stage's ground truth, 1/86.9 m/N.
  - {kind: near, metric: gamma_hat_error_pct, where: {alpha: [2.0, 5.0, 10.0]}, value: 0.0, tolerance: 5.0,
     text: 'With enough adaptive gain gamma_hat converges to the true compliance (within 5 %)'}
  # Convergence time: from when on gamma_hat stays within 5 % of its own steady mean (the
  # steady window's). Against the last sample, as before, the steady ripple (up to +-3.4 % at
  # alpha 10) made it read "never" (39 s of 40) for the higher gains.
  - {kind: decreasing, metric: gamma_hat_settle_5pct_s, across: alpha,
     text: 'A higher adaptive gain converges faster (within 5 % of its steady mean)'}
