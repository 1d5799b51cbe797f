# EP07 bogie, slip-velocity tracking (Sec. 2.3), law "theorem6".
# Gains found on the Sec. 3 run (s_d = 0.1, 20 % mismatch, N +-10 % at 2 Hz, tau = 0.3 s unknown);
# how they were chosen: docs/tuning.md. Every name is in docs/parameters.md.
# Noise-aware tuning (issue 13; docs/tuning.md, "Noise-aware tuning"): the estimation stage on,
# Gamma(c_mu) 0.4 instead of 0.2. Found with railslip_sim.tools.tune, cost 532.2:
#   python -m railslip_sim.tools.tune --law theorem6 --set estimator.type=kalman estimator.wheel_speed_noise_rad_s=0.035 estimator.velocity_noise_m_s=0.02 estimator.velocity_drift_m_s=0.01 estimator.adhesion_force_drift_n=20000 gains.k=400 gains.k_ft=1000 gains.beta=1000 --grid gains.gamma=0.3:0.02:0.02,0.4:0.02:0.02
/**:
  ros__parameters:
    limits: {brake_envelope: false}  # the braking safety's envelope off: it would hold the slip below s_d under ~4 m/s on a wet rail (docs/adhesion_loss.md, braking)
    base_params_file: ep07_controller.yaml
    law: theorem6
    gains:
      gamma: [0.4, 0.02, 0.02]
      adaptation_reference_speed_m_s: 0.0
    estimator:
      type: kalman
      wheel_speed_noise_rad_s: 0.035
      velocity_noise_m_s: 0.02
      velocity_drift_m_s: 0.01
      adhesion_force_drift_n: 20000.0
