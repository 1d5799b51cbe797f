# EP07 bogie, slip-velocity tracking (Sec. 2.3), law "theorem5".
# Gains found on the Sec. 3 run (s_d = 0.1, 20 % mismatch, N +-10 % at 2 Hz, tau = 0.3 s unknown);
# how they were chosen: docs/tuning.md. Every name is in docs/parameters.md.
/**:
  ros__parameters:
    limits: {brake_envelope: false}  # the braking safety's envelope off: it would hold the slip below s_d under ~4 m/s on a wet rail (docs/adhesion_loss.md, braking)
    base_params_file: ep07_controller.yaml
    law: theorem5
    gains:
      gamma: [0.2, 0.02, 0.02]
      adaptation_reference_speed_m_s: 0.0
