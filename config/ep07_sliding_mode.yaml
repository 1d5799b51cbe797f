# EP07 bogie, baseline "sliding_mode" (railslip_control/laws/baselines.py, pi_slip.py), for the scenario suite.
# Its own gains are the baseline.* parameters (docs/parameters.md); the rest as for Theorem 3.
/**:
  ros__parameters:
    base_params_file: ep07_controller.yaml
    law: sliding_mode
    limits: {brake_envelope: true}  # a baseline: the braking safety's envelope (issue 14)
