# The four-axle locomotive: scenario wet_patch of railslip_sim/scenarios/four_axle.py for the
# simulator node: the 200 m wet patch from x = 20 m met at 15 m/s (rail cleaning: each axle that
# passes leaves half the contamination), 400 kN demanded, 17 s.
/**:
  ros__parameters:
    base_params_file: four_axle/dry_full.yaml
    duration_s: 17.0
    initial_velocity_m_s: 15.0
    loco:
      wet_start_m: 20.0
      wet_length_m: 200.0
