# EP07 bogie, law "theorem6" tuned for sensor noise (issue 13; docs/tuning.md, "Lower loop gains
# with c_mu's harmonic"): over config/ep07_theorem6.yaml, K = 150, beta = K_FT = 700, Gamma scaled
# by ~(150/400)^2, and c_mu's adapted 2 Hz harmonic (gains.harmonic_hz; beyond the paper: assumes the
# normal-force oscillation's frequency is known). 0.2 % white noise on omega and v: RMS 0.0016,
# command at the limit 4.2 % (shipped file: 0.0043, 75 %); the estimator with the oscillation in its
# force model (estimator.type kalman_oscillator, cost 97.6; with the plain kalman filter 19 %). Braking started at 6 m/s
# loses the slip with K = 150 (the open-loop pole grows like 1/v): K is scheduled as K (10/v)^2
# below 10 m/s (gains.k_reference_speed_m_s). Not the default file because the compiled kernel
# (railslip_sim/scenarios/kernel.py) does not run these stages yet, and because the 2 Hz is
# load-bearing: on a plant oscillating at 1.5 Hz (with noise) or 4 Hz (even clean) these files lose
# the slip where the shipped ones hold; see docs/tuning.md.
# tuned by railslip_sim.tools.tune (docs/tuning.md), cost 228.005:
#   python -m railslip_sim.tools.tune --law theorem6 --set gains.harmonic_hz=2.0 gains.harmonic_phase_lead_rad=1.4 gains.gamma_harmonic=0.03 gains.k=150 gains.beta=700 gains.k_ft=700 gains.k_reference_speed_m_s=10 gains.gamma=0.056:0.0028:0.0028 --jobs 2
#   then: --base config/noise/ep07_theorem6.yaml --set estimator.type=kalman_oscillator estimator.adhesion_force_drift_n=1500 estimator.oscillation_drift_n=300 estimator.oscillation_hz=2.0
/**:
  ros__parameters:
    base_params_file: ep07_theorem6.yaml
    gains:
      gamma: [0.056, 0.0028, 0.0028]
      harmonic_hz: 2.0
      harmonic_phase_lead_rad: 1.4
      gamma_harmonic: 0.03
      k: 150.0
      beta: 700.0
      k_ft: 700.0
      k_reference_speed_m_s: 10.0
    estimator:
      type: kalman_oscillator
      adhesion_force_drift_n: 1500.0
      oscillation_drift_n: 300.0
      oscillation_hz: 2.0
