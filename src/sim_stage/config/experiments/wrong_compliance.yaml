# TTC's feed-forward with a wrong compliance (half and twice the truth) vs the right one, 1 Hz sine.
description: TTC at 1 Hz with gamma = 0.5x, 1x and 2x the true compliance
duration_s: 20.0
params_files: [jhu_stage.yaml, sine_test.yaml]
outer_force_controller: {controller: ttc, reference.frequency_hz: 1.0}
sweep:
  - {param: outer_force_controller.gamma, label: gamma, values: [0.00575375, 0.0115075, 0.023015]}
report:
  figures:
    - {kind: time_series, title: 'TTC with a wrong and the right compliance'}
    - {kind: metric_vs, metric: peak_error_pct, x: gamma, title: 'Peak error vs assumed compliance'}
claims:
  - {kind: less, metric: peak_error_pct, lower: {gamma: 0.0115075}, higher: {gamma: [0.00575375, 0.023015]},
     text: The right compliance tracks better than a wrong one}
