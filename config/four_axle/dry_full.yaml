# The four-axle locomotive (plant_type four_axle, docs/four_axle.md): scenario dry_full of
# railslip_sim/scenarios/four_axle.py for the simulator node. 400 kN demanded (above the ~267 kN the
# dry rail gives) from 10 m/s with a 400 t train, s_d = 0.1 on every axle, 8 s. The driver's demand
# is published on traction_demand (D = F_d R / 4 per axle); tests/unit/test_four_axle_registry.py
# holds this file to the offline scenario.
/**:
  ros__parameters:
    plant_type: four_axle
    duration_s: 8.0
    control_period_s: 0.001
    initial_velocity_m_s: 10.0
    initial_slip: 0.02
    slip_profile_t_s: [0.0]
    slip_profile_s_d: [0.1]
    traction_demand_t_s: [0.0]
    traction_demand_n: [400000.0]
    loco:
      trailing_mass_kg: 400000.0
      plant_step_s: 0.00025
