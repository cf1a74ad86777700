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
claims:
  - {kind: decreasing, metric: peak_error_pct, across: k_f, text: "TTC's error falls as k_f rises (bound M / k_f)"}
