# Simulator base file: the EP07 bogie of Sec. 3 (railslip_sim/plants/ep07_bogie.py): the plant's data with the ~20 %
# mismatch against the controller's model.
# Scenario files name it in base_params_file and set the run (and what differs); docs/parameters.md.
/**:
  ros__parameters:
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
      slip_velocity_floor: 0.4
      slip_velocity_decay_s_m: 0.5
