# Speed-dependent adhesion whose peak slip moves with slip velocity (issue 14): the Polach-type
# dependence of the EP07 plant (railslip_sim/plants/ep07_bogie.py: mu (59) x ((1 - A) exp(-B |s v|) + A),
# A = 0.4, B = 0.5 s/m, our constants) on mu_max 0.4, s_max 0.12; accelerating from 5 m/s the
# peak slip moves from 0.104 to about 0.085 and the maximum from 0.34 to 0.25. s_d = 0.1.
/**:
  ros__parameters:
    base_params_file: ep07_plant.yaml
    seed: 0
    duration_s: 6.0
    control_period_s: 0.001
    initial_velocity_m_s: 5.0
    initial_slip: 0.05
    slip_profile_t_s: [0.0]
    slip_profile_s_d: [0.1]
    plant:
      adhesion: {mu_max: 0.4, s_max: 0.12}
      speed_dependence: polach_type
      slip_velocity_floor: 0.4
      slip_velocity_decay_s_m: 0.5
      rail_change_t_s: []
      rail_change_mu_max: []
      rail_change_s_max: []
