# Defaults of the outer force controller: the paper's sine test with the adaptive law.
# Usage: ros2 run force_control outer_force_controller --ros-args --params-file config/outer_force_controller.yaml
outer_force_controller:
  ros__parameters:
    controller: ttca           # spr | ttc | ttca
    k_f: 0.5                   # m/(N s), the paper's sine test
    alpha: 1.0                 # adaptation gain, the paper's sine test
    gamma: 0.0115075           # m/N, exact compliance 1/86.9
    gamma_hat_initial: 0.0115075
    gamma_min: 0.0001          # projection bounds of the estimate (m/N)
    gamma_max: 1.0
    contact_threshold_n: 0.02
    contact_hysteresis_n: 0.01
    excitation_threshold_n_per_s: 0.001
    blend_time_s: 0.05
    velocity_limit_m_per_s: 0.5
    feedforward: secant
    reference.type: sine       # f_d(t) = 0.3 + 0.2 sin(2 pi 0.5 t) N
    reference.offset_n: 0.3
    reference.amplitude_n: 0.2
    reference.frequency_hz: 0.5
    reference.start_time_s: 0.0
