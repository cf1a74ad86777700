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
    - {kind: overlay, signal: gamma_hat_m_per_n, series: alpha, title: 'Compliance estimate per adaptive gain'}
    - {kind: metric_vs, metric: peak_error_pct, x: alpha, title: 'Peak error (second half) vs adaptive gain'}
claims:
  - {kind: near, metric: gamma_hat_final, where: {alpha: [2.0, 5.0, 10.0]}, value: 0.0115075, tolerance: 0.0006,
     text: 'With enough adaptive gain gamma_hat converges to the true compliance (within 5 %)'}
  - {kind: decreasing, metric: gamma_hat_convergence_s, across: alpha, text: A higher adaptive gain converges faster}
