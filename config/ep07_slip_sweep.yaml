# A slip sweep on the Sec. 3 plant: s_d ramps from 0.02 to 0.25 over 6 s (Theorem 3 holds it on
# both sides of the peak), so that a recording covers the adhesion curve and the plant's peak
# (s_max = 0.096) can be fitted from it (fit_adhesion --bag).
railslip_simulator:
  ros__parameters:
    seed: 0
    duration_s: 7.0
    control_period_s: 0.001
    initial_velocity_m_s: 10.0
    initial_slip: 0.02
    slip_profile_t_s: [0.0, 0.5, 6.5]
    slip_profile_s_d: [0.02, 0.02, 0.25]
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
