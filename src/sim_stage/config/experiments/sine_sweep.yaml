# The paper's sine test (Roy & Whitcomb 2002, Figs. 6-7): f_d(t) = 0.3 + 0.2 sin(2 pi f t) N,
# k_f = 0.5, alpha = 1.0, exact gamma, SPR/TTC/TTCA at 0.25 ... 3 Hz.
#
# Each claim's `paper:` is the figure the paper reports (peak error, % of the amplitude; read
# off its plots: `about` it, or `below` it) or what it states; the verdict compares with it.
# The claim's own band is what our model, calibrated to the paper's inner-loop and sensor
# figures only, can honestly be expected to meet (a regression check); where the model differs
# from the paper, `why` says why. src/sim_stage/test/test_paper_results.py checks every claim
# offline and keeps the table in doc/experiments.md in step with it.
description: SPR, TTC and TTCA on the sine test from 0.25 to 3 Hz (paper Figs. 6 and 7)
duration_s: 20.0
params_files: [jhu_stage.yaml, sine_test.yaml]
sweep:
  - {param: outer_force_controller.controller, label: '', values: [spr, ttc, ttca]}
  - {param: outer_force_controller.reference.frequency_hz, label: f, values: [0.25, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0]}
report:
  figures:
    - {kind: time_series, where: {frequency_hz: 0.5}, title: 'Sine test at 0.5 Hz (paper Fig. 6)'}
    - {kind: metric_vs, metric: peak_error_pct, x: frequency_hz, series: controller,
       title: 'Peak force error vs reference frequency (paper Fig. 7)'}
    - {kind: inner_loop, where: {controller: ttc, frequency_hz: 3.0}, series: controller,
       title: 'TTC at 3 Hz: the velocity the law asks for, the axis velocity, the inner loop error'}
claims:
  - {kind: less, metric: peak_error_pct, lower: {controller: [ttc, ttca]}, higher: {controller: spr},
     across: frequency_hz, paper: {stated: at every frequency}, text: TTC and TTCA beat SPR at every frequency}
  - {kind: increasing, metric: peak_error_pct, where: {controller: spr}, across: frequency_hz,
     paper: {stated: 'about 10 % at 0.5 Hz to about 45 % at 3 Hz'}, text: "SPR's error grows with frequency"}
  - {kind: near, metric: peak_error_pct, where: {controller: spr, frequency_hz: 3.0}, value: 45.0, tolerance: 5.0,
     paper: {value: 45.0, bound: about}, text: SPR reaches about +-45 % at 3 Hz}
  # The model's own band is 10 +- 3: the model is a little above 10 % there.
  - {kind: near, metric: peak_error_pct, where: {controller: [ttc, ttca], frequency_hz: 3.0}, value: 10.0,
     tolerance: 3.0, paper: {value: 10.0, bound: below}, text: TTC and TTCA stay within +-10 % at 3 Hz,
     why: "TTC's error follows the inner loop's velocity error, and the model's inner loop is
       calibrated to the paper's 0.5 and 2 Hz figures only; the paper reports none at 3 Hz to check
       it by, so the gap is not traced further"}
  - {kind: ratio_at_least, metric: peak_error_pct, numerator: {controller: spr, frequency_hz: 0.5},
     denominator: {controller: ttc, frequency_hz: 0.5}, value: 3.0, paper: {stated: '~10 vs ~2.5 %'},
     text: At 0.5 Hz SPR's error is at least 3x TTC's}
  # The model's band is 5 ... 15 %: it predicts SPR near its exact-tracking value
  # w / sqrt(w^2 + (k k_f)^2) = 7.2 % at 0.5 Hz.
  - {kind: near, metric: peak_error_pct, where: {controller: spr, frequency_hz: 0.5}, value: 10.0, tolerance: 5.0,
     paper: {value: 10.0, bound: about}, text: SPR is about +-10 % at 0.5 Hz,
     why: "the model predicts SPR near its exact-tracking value w / sqrt(w^2 + (k k_f)^2) = 7.2 %; the
       paper's plot is read at about 10 %"}
  # The model claims only the paper's figure as an upper bound.
  - {kind: below, metric: peak_error_pct, where: {controller: ttc, frequency_hz: 0.5}, value: 2.5,
     paper: {value: 2.5, bound: about}, text: TTC is about +-2.5 % at 0.5 Hz,
     why: "the model has none of the paper's unmodelled disturbances (structural modes, a not quite
       linear spring), so it is far better than the paper there"}
  - {kind: below, metric: peak_error_pct, where: {controller: ttca, frequency_hz: 0.5}, value: 2.0,
     paper: {value: 2.0, bound: below}, text: TTCA is below +-2 % at 0.5 Hz}
