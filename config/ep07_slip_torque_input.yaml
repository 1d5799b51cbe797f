# EP07 bogie, slip tracking (Sec. 2.2), law "slip_torque_input".
# Gains found on the Sec. 3 run (s_d = 0.1, 20 % mismatch, N +-10 % at 2 Hz, tau = 0.3 s unknown);
# how they were chosen: docs/tuning.md. Every name is in docs/parameters.md.
/**:
  ros__parameters:
    base_params_file: ep07_controller.yaml
    law: slip_torque_input
    limits: {brake_envelope: true}  # it pushes past the adhesion peak: the braking safety's envelope (issue 14)
