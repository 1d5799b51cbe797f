# EP07 bogie, slip tracking (Sec. 2.2), law "theorem2".
# Gains found on the Sec. 3 run (s_d = 0.1, 20 % mismatch, N +-10 % at 2 Hz, tau = 0.3 s unknown);
# how they were chosen: docs/tuning.md. Every name is in docs/parameters.md.
/**:
  ros__parameters:
    base_params_file: ep07_controller.yaml
    law: theorem2
    limits: {brake_envelope: false}  # the braking safety's envelope off: it would hold the slip below s_d under ~4 m/s on a wet rail (docs/adhesion_loss.md, braking)
