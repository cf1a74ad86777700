description: Force while sliding - TTCA holding 10 N while pose_path runs a 100 mm line out and back on the flat plate (friction 0.3), at 20 and 50 mm/s, beside SPR and TTC
notes: |
  The arm's shipped settings (config/arm_joint_positions.yaml), a constant f_d = 10 N on the
  1e4 N/m plate with Coulomb friction 0.3, and the task node's own logic (pose_path's
  PathStream, at 100 Hz): the path begins once the contact has held 0.5 s, and its speed ramps
  up from rest and down to rest at 0.05 m/s^2 at each end of the line. The figures are taken from
  the sample the path began to the one it ended: the force error's RMS and peak (% of f_d), the
  streamed frame's distance across its path in the plate's plane, the contacts lost. With a
  constant f_d the three laws are one: the feed-forward f_d' gamma is zero, so SPR, TTC and
  TTCA answer every sample alike and their rows agree to the digit. Where the line turns back
  the friction reverses (from -3 N to +3 N along the path) while the tip stands, and the force
  moves with it: that, not the sliding, sets the peak (about 11 % of f_d, against 2.3 % while
  sliding at speed at 20 mm/s): the issue's goal of a 5 % peak is met on the straight and not
  through the turn. The joint servos' compliance at the tip (J K^-1 J^T) couples the 6 N along
  the path into 2.07 N along the normal, and the force loop (time constant c / k_f) takes part
  of it up while the friction turns over (124 ms): 1.03-1.24 N predicted, 1.08 N measured
  (test_arm_twin). Servos twice and four times as stiff (sim_arm.servo.bandwidth_hz 28.3 and
  40) leave 0.53 and 0.29 of the turn's excess (0.5 and 0.25 predicted), a slower ramp little
  (9.6 % at a quarter of the acceleration), the Cartesian hold's gain nothing. Without the ramp
  the turn's peak was 1.9 N at 20 mm/s, and at 50 mm/s the contact opened there (9.5 N).
duration_s: 13.0
sim_arm: {}
outer_force_controller:
  reference.amplitude_n: 0.0
pose_path:
  path.shape: line
  path.length_m: 0.1
sweep:
  - {param: outer_force_controller.controller, values: [spr, ttc, ttca]}
  - {param: pose_path.path.speed_m_per_s, label: v, values: [0.02, 0.05]}
claims:
  - {kind: below, metric: moving_rms_pct, value: 2.0, where: {speed_m_per_s: [0.02]},
     text: 'At 20 mm/s the force error while moving is at most 2 % of f_d RMS, turns and stops included'}
  - {kind: below, metric: cruise_peak_pct, value: 5.0, where: {speed_m_per_s: [0.02]},
     text: 'At 20 mm/s the force error while sliding at speed peaks at most 5 % of f_d'}
  - {kind: below, metric: moving_peak_pct, value: 12.0,
     text: "Where the line turns back the force moves by up to 11 % of f_d: over the issue's 5 % goal, set there by the friction's reversal through the joint servos' compliance (1.03-1.24 N predicted, 1.08 N measured)"}
  - {kind: below, metric: cross_track_rms_mm, value: 0.2, where: {speed_m_per_s: [0.02]},
     text: 'At 20 mm/s the tool keeps within 0.2 mm RMS of its path in the plane'}
  - {kind: below, metric: cross_track_max_mm, value: 0.5, where: {speed_m_per_s: [0.02]},
     text: 'At 20 mm/s the tool keeps within 0.5 mm of its path in the plane'}
  - {kind: below, metric: moving_rms_pct, value: 5.0, where: {speed_m_per_s: [0.05]},
     text: 'At 50 mm/s the force error while moving is at most 5 % of f_d RMS'}
  - {kind: below, metric: contacts_lost, value: 0.5,
     text: 'No contact is lost while moving'}
