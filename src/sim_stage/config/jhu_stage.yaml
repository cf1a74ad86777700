# The JHU linear stage of Roy & Whitcomb (IEEE T-RA 2002), as sim_stage parameters.
#
# Calibrated to the paper's inner-loop and sensor figures only (DESIGN.md section 4); the
# outer force-loop results are predictions of this model, not fits.
# `force_experiment calibrate --params-file config/jhu_stage.yaml` re-derives every
# calibrated value and prints the model's figures beside the paper's; test/test_calibration.py
# asserts them.
#
# Usage: ros2 run sim_stage sim_stage --ros-args --params-file config/jhu_stage.yaml
sim_stage:
  ros__parameters:
    rate_hz: 1000.0            # paper: servo rate 1 kHz
    inner_loop: p              # paper: P velocity loop in the experiments
    k_v_ns_per_m: 30000.0      # paper: P velocity gain k_v = 30 000 N s/m
    # Calibrated: a P velocity loop is first order with bandwidth a = k_v / m; the paper's
    # velocity error peaking near +-17 % at 2 Hz gives a = w / sqrt(1/0.17^2 - 1) = 72.8 rad/s,
    # so m = k_v / a = 412 kg. Check: at 0.5 Hz this predicts 4.3 %, the paper says < 5 %.
    # (The paper's ~20 Hz position bandwidth is not consistent with 17 % at 2 Hz under a
    # first-order velocity loop, which would need a ~11.6 Hz velocity bandwidth; we calibrate
    # the velocity loop to the velocity errors, which are what the force loop sees, and the
    # position servo's gain to the bandwidth: position.k_p_per_s below.)
    mass_kg: 412.0
    # Position servo (servo_interface: position): a P position loop with velocity feed-forward
    # around the velocity loop above, X/X_r = a (s + k_p) / (s^2 + a s + a k_p), a = k_v/m.
    # Calibrated: the paper's "about 20 Hz closed-loop position bandwidth" (3 dB down at 20 Hz)
    # gives k_p = 62.9 1/s; this is the figure the velocity loop could not use (above). It
    # predicts velocity errors of 0.2 % at 0.5 Hz and 3.5 % at 2 Hz through the position servo,
    # against 4.3 % and 17 % through the velocity loop (not reported by the paper).
    position.k_p_per_s: 62.9
    # Assumed (the paper gives no figure): torque-speed line chosen so that the 0.5 N step
    # saturates the motor at k_f = 0.5 (demand k_v k_f 0.5 N = 7500 N) but not at k_f = 0.2
    # (3000 N), as the paper reports saturation at k_f = 0.5 only.
    force_limit_n: 5000.0
    no_load_speed_m_per_s: 1.0
    command_limit_m_per_s: 1.0   # assumed: servo command clamp
    # Friction: bounded by the paper's servo velocity error below 5 % at 0.5 Hz. The loop's lag
    # alone gives 4.3 % there; friction adds about F / k_v of error at the reversals, against a
    # command of gamma A w = 7.2 mm/s, so F must stay below about 0.7 % * 7.2 mm/s * k_v = 1.5 N.
    # We take about half of that budget (the paper gives no friction figure). The steady step
    # error this leaves, (F_s + f) / (k_v k_f) = 0.02 % at k_f = 0.5, is below the paper's 0.3 %.
    coulomb_n: 0.5
    stiction_n: 0.8
    stribeck_velocity_m_per_s: 0.001
    viscous_ns_per_m: 50.0
    stiffness_n_per_m: 86.9    # paper: environment k = 86.9 N/m (gamma = 0.0115 m/N), linear
    backdrivable: true
    sensor.range_n: 2.0        # paper: +-2 N rating
    sensor.bits: 16            # paper: 16-bit; 4 N / 2^16 = 61 uN (the paper quotes 64 uN)
    sensor.noise_std_n: 0.0001 # paper: noise about 0.1 mN
    sensor.latency_samples: 0  # paper: force measurement to actuator command < 1 ms
    sensor.bias_n: 0.0
    sensor.dropout_probability: 0.0
# What the controller is told of the axis it drives - the servo (its servo.* parameters, the PI
# check of k_f), the environment's compliance (gamma = 1/k, TTC's feed-forward, and where
# TTCA's estimate starts) and the sensor's range: the stage's own figures above, which the
# product does not know by itself. A test holds them equal to the stage's.
outer_force_controller:
  ros__parameters:
    gamma: 0.01150747986191024              # 1/86.9 m/N, the environment above
    gamma_hat_initial: 0.01150747986191024
    sensor_range_n: 2.0                     # the sensor above (the product's default is as low)
    servo.inner_loop: p
    servo.mass_kg: 412.0
    servo.k_v_ns_per_m: 30000.0
    servo.k_i_n_per_m: 0.0
    servo.backdrivable: true
