# EP07 bogie on a fast drive (torque lag tau = 0.05 s), law "theorem6": ../ep07_theorem6.yaml with the
# drive-matched tau_0 = 0.033 s (tau_0 ~ tau / 1.5, as tau_0 = 0.2 s for the tau = 0.3 s drive;
# docs/adhesion_loss.md, "Drive-matched gains"). Keep the rest equal to ../ep07_theorem6.yaml
# (tests/claims/test_adhesion_loss.py checks it).
/**:
  ros__parameters:
    base_params_file: ep07_controller.yaml
    law: theorem6
    limits: {brake_envelope: false, drive_lag_s: 0.05}  # the braking safety plans with this drive's lag
    gains:
      gamma: [0.4, 0.02, 0.02]
      adaptation_reference_speed_m_s: 0.0
      tau0_s: 0.033
    estimator: {type: kalman, wheel_speed_noise_rad_s: 0.035, velocity_noise_m_s: 0.02,
      velocity_drift_m_s: 0.01, adhesion_force_drift_n: 20000.0}
