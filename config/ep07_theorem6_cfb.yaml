# EP07 bogie, law "theorem6_cfb": Theorem 6 made saturation-aware (bounded T_Nd and command filter,
# compensated tracking errors; railslip_control/laws/saturation_aware.py) with the re-adhesion
# supervisor on (railslip_control/supervision/readhesion.py; it glides the reference down from the slip's
# peak after a trip, once its landing prediction (supervisor.landing_lag_s = the drive's tau) says a full
# torque from now ends the wheel's fall near the recovery reference,
# and hands back through the peak seeker, first climbing to 0.85 x its two-point s_max estimate
# (supervisor.peak_estimate_fraction)). Beyond the paper: docs/adhesion_loss.md.
# Gains: ep07_controller.yaml's (tau = 0.3 s drive, tau_0 = 0.2 s, no estimator) with Gamma (0.3, 0.02, 0.02):
# with Gamma(c_mu) 0.2 the Sec. 3 run had RMS 0.00053, with 0.3 it has 0.00038 (target 0.0005).
/**:
  ros__parameters:
    limits: {brake_envelope: true}  # the braking safety's envelope (issue 14): without it 3 of 100 drawn brakes (50 per law, 2.6-3.6 m/s, tau 0.12-0.22 s) turned the wheel backwards; the adhesion-loss report is the same to the bit with it
    base_params_file: ep07_controller.yaml
    law: theorem6_cfb
    gains:
      gamma: [0.3, 0.02, 0.02]
      adaptation_reference_speed_m_s: 0.0
      filter_rate_margin: 0.7
    supervisor: {enabled: true, glide_rate_1_s: 10.0, hold_s: 0.1, hand_back: peak_seeking, rail_return_margin: 0.02,
                 recovery_fraction: 0.55,
                 landing_lag_s: 0.3, peak_estimate_fraction: 0.85}
