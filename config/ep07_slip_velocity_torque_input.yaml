# EP07 bogie, slip-velocity tracking (Sec. 2.3), law "slip_velocity_torque_input".
# Gains found on the Sec. 3 run (s_d = 0.1, 20 % mismatch, N +-10 % at 2 Hz, tau = 0.3 s unknown);
# how they were chosen: docs/tuning.md. Every name is in docs/parameters.md.
/**:
  ros__parameters:
    base_params_file: ep07_controller.yaml
    law: slip_velocity_torque_input
    limits: {brake_envelope: true}  # tau = 0 assumed: on a lagged drive it pushes past the peak (issue 14)
    gains:
      gamma: [0.2, 0.02, 0.02]
      adaptation_reference_speed_m_s: 0.0
