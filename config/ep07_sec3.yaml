# The paper's Sec. 3 experiment (Figs. 4-7): EP07 bogie accelerating for 5 s at s_d = 0.1.
# The plant differs from the controller's model by about 20 %: s_max 0.096 (model 0.12), mu_max
# 0.34 (model 0.4), friction and resistance 20 % higher (look-up tables), N +-10 % at 2 Hz, torque
# lag tau = 0.3 s, gamma = 1 (the controller assumes tau_0 = 0.2 s). s_d = 0.1 lies on the falling
# side of the plant's curve.
railslip_simulator:
  ros__parameters:
    seed: 0
    duration_s: 5.0
    control_period_s: 0.001
    initial_velocity_m_s: 10.0
    initial_slip: 0.05
    slip_profile_t_s: [0.0]
    slip_profile_s_d: [0.1]
    plant:
      mass_kg: 20000.0
      wheel_inertia_kg_m2: 60.0
      wheel_radius_m: 0.625
      axle_load_n: 0.0
      normal_force_oscillation: 0.1
      normal_force_frequency_hz: 2.0
      torque_lag_s: 0.3
      torque_gain: 1.0
      adhesion: {mu_max: 0.34, s_max: 0.096, kappa: 2.0}
      speed_dependence: none
