# EP07 bogie on a fast drive (torque lag tau = 0.05 s), law "theorem3_cfb": ../ep07_theorem3_cfb.yaml with the
# drive-matched tau_0 = 0.033 s (tau_0 ~ tau / 1.5, as tau_0 = 0.2 s for the tau = 0.3 s drive) and
# filter_rate_margin 1.0 (0.7 on the slow drive): the bounded command filter may then move as fast as
# the lag it assumes, and the law commands -T_max from the first sample whose slip shows a drop;
# supervisor.glide_rate_1_s 60/s (10/s on the slow drive; ~3/tau); supervisor.landing_lag_s 0.05 s (the drive's tau)
# (docs/adhesion_loss.md, "Drive-matched gains"). Keep the rest equal to ../ep07_theorem3_cfb.yaml
# (tests/claims/test_adhesion_loss.py checks it).
/**:
  ros__parameters:
    base_params_file: ep07_controller.yaml
    law: theorem3_cfb
    limits: {brake_envelope: true, drive_lag_s: 0.05}  # the braking safety plans with this drive's lag
    gains: {filter_rate_margin: 1.0, tau0_s: 0.033}
    supervisor: {enabled: true, glide_rate_1_s: 60.0, hold_s: 0.1, hand_back: peak_seeking, rail_return_margin: 0.02,
                 recovery_fraction: 0.55,
                 landing_lag_s: 0.05, peak_estimate_fraction: 0.85}
