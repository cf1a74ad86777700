# TTC on the 2 Hz sine at several force gains: limsup |df| <= M / k_f, so a higher gain tracks better.
description: TTC at 2 Hz for k_f 0.1 ... 0.5
duration_s: 20.0
params_files: [jhu_stage.yaml, sine_test.yaml]
outer_force_controller: {controller: ttc, reference.frequency_hz: 2.0}
sweep:
  - {param: outer_force_controller.k_f, label: kf, values: [0.1, 0.2, 0.3, 0.4, 0.5]}
report:
  figures:
    - {kind: metric_vs, metric: peak_error_pct, x: k_f, title: 'TTC at 2 Hz: peak error vs force gain'}
    - {kind: metric_vs, metric: force_error_bound_ratio, x: k_f,
       title: 'Peak force error over the inner-loop bound (peak velocity error / k_f)'}
    - {kind: inner_loop, where: {k_f: [0.1, 0.5]}, series: k_f, title: 'The inner loop at k_f = 0.1 and 0.5'}
claims:
  - {kind: decreasing, metric: peak_error_pct, across: k_f, text: "TTC's error falls as k_f rises (bound M / k_f)"}
  # The inner-loop bound itself (DESIGN section 3): the steady peak force error over the peak
  # velocity error / k_f. The theory's bound is 1 for exact compliance in continuous time; the
  # sampled loop and the sensor's noise in the sensed force may exceed it a little (the sine
  # sweep's TTC reaches 1.08 at 0.5 Hz, where the error is smallest), hence 1.1.
  - {kind: below, metric: force_error_bound_ratio, value: 1.1,
     text: "TTC's steady force error stays within the inner loop's velocity error over k_f"}
