description: What TTCA estimates on an arm - the compliance its motion meets - for three Cartesian hold gains
notes: |
  On the 1-D stage the compliance the law's motion meets is the surface's (the stage's ground
  truth says 1/86.9 m/N, and the fit below finds it within 0.3 %). On an arm the motion reaches
  the plate through six joint servos that yield under the force too, so the compliance in
  series is the plate's (1.00e-4 m/N: the tip's travel against the spring's force, in the
  twin) plus the arm's own along the axis. The servos' stiffness alone would give the arm's
  share as J K_p^-1 J^T, 4.47e-5 m/N at this pose; what the law meets is less, and depends on
  the Cartesian hold (`arm.hold_gain_per_s`), which corrects the tool's off-axis deflection
  and so changes how far the joints yield along the axis. `seen_compliance_m_per_n` measures it
  from each run's own rows (the slope of the law's integrated velocity against the force), and
  TTCA's estimate converges to that, not to the plate's, nor to the servos' figure.
  So on an arm set TTC's `gamma` to the compliance in series, not to the surface's; TTCA finds it.
duration_s: 6.0
sim_arm: {}
outer_force_controller:
  controller: ttca
sweep:
  - {param: outer_force_controller.arm.hold_gain_per_s, label: hold, values: [0.5, 2.0, 10.0]}
report:
  figures:
    - {kind: estimate, title: "TTCA's estimate for each hold gain", series: hold_gain_per_s}
    - {kind: metric_vs, metric: seen_compliance_m_per_n, x: hold_gain_per_s, title: 'The compliance the law meets, by hold gain'}
claims:
  - {kind: near, metric: gamma_hat_seen_error_pct, value: 0.0, tolerance: 5.0,
     where: {hold_gain_per_s: [0.5, 2.0, 10.0]},
     text: "TTCA's estimate is the compliance its motion meets on the arm (within 5 %)"}
  - {kind: above, metric: seen_compliance_m_per_n, value: 1.2e-4, where: {hold_gain_per_s: [0.5, 2.0, 10.0]},
     text: "The law meets more than the plate's 1e-4 m/N: the arm's servos yield in series with it"}
