# EP07 bogie, law "theorem3_cfb": Theorem 3 made saturation-aware (bounded T_Nd and command filter,
# compensated tracking errors; railslip_control/laws/saturation_aware.py) with the re-adhesion
# supervisor on (railslip_control/supervision/readhesion.py; it glides the reference down from the slip's
# peak after a trip, once its landing prediction (supervisor.landing_lag_s = the drive's tau) says a full
# torque from now ends the wheel's fall near the recovery reference;
# it hands back through the peak seeker, first climbing to 0.85 x its two-point s_max estimate
# (supervisor.peak_estimate_fraction), and ramps back to s_d when the rail gets better).
# Beyond the paper: docs/adhesion_loss.md.
# The gains are those of the base file ep07_controller.yaml (Gamma [30, 3, 3], tau_0 = 0.2 s, for a
# tau = 0.3 s drive) and there is no estimation stage: not ep07_theorem3.yaml's Gamma(c_mu) 45 and
# Kalman filter (the figures of docs/adhesion_loss.md were measured with these).
/**:
  ros__parameters:
    limits: {brake_envelope: true}  # the braking safety's envelope (issue 14): without it 3 of 100 drawn brakes (50 per law, 2.6-3.6 m/s, tau 0.12-0.22 s) turned the wheel backwards; the adhesion-loss report is the same to the bit with it
    base_params_file: ep07_controller.yaml
    law: theorem3_cfb
    gains: {filter_rate_margin: 0.7}
    supervisor: {enabled: true, glide_rate_1_s: 10.0, hold_s: 0.1, hand_back: peak_seeking, rail_return_margin: 0.02,
                 recovery_fraction: 0.55,
                 landing_lag_s: 0.3, peak_estimate_fraction: 0.85}
