# EP07 bogie, baseline "readhesion" (railslip_control/laws/baselines.py, pi_slip.py), for the scenario suite.
# Its own gains are the baseline.* parameters (docs/parameters.md); the rest as for Theorem 3.
/**:
  ros__parameters:
    base_params_file: ep07_controller.yaml
    law: readhesion
    limits: {brake_envelope: true}  # it pushes past the adhesion peak: the braking safety's envelope (issue 14)
