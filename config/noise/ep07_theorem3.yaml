# EP07 bogie, law "theorem3" tuned for sensor noise (issue 13; docs/tuning.md, "Lower loop gains
# with c_mu's harmonic" and "The estimator's noise model and drift boost"): over
# config/ep07_theorem3.yaml, K = 150, beta = 550, K_FT = 700, Gamma scaled by ~(150/400)^2, and c_mu's
# adapted 2 Hz harmonic (gains.harmonic_hz; beyond the paper: assumes the normal-force oscillation's
# frequency is known). Estimator kalman_oscillator (the oscillation in its force model) with the
# wheel-speed reading's std 0.29 % of |omega| (+ 0.005 rad/s), T_N's error 50 N m a sample, F_0
# drift 70 N/sqrt(s), raised by up to 10x while the omega innovations are too large
# (estimator.innovation_window_s = 50 ms) and to 30 exp(-t/0.3 s) x after each (re)start
# (estimator.start_boost), when the law pulls the slip to s_d; the oscillation's drift 50 N/sqrt(s)
# raised by the square of that innovation boost (estimator.oscillation_boost_power 2: a bounce off
# 2 Hz is still followed; docs/tuning.md, "The oscillation's drift under the innovation boost").
# A play on the command (limits.command_play_nm 20 kN m, its width min(w, 12 x the running mean of
# the command's |second difference|): no play without noise; beyond the paper, docs/tuning.md, "A play
# on the command"), with Gamma(c_mu) 1.7 (2 before the gate; 4 before that; 6.33 before the play).
# The innovation gate at 25 std (estimator.gate_sigma; 6 before): with 6 the 3 % white-v row was at
# 60 % utilisation on seed 3 (the gate rejected most v readings, so the start's v error stayed, and
# then omega readings of the wheel running off the peak; docs/tuning.md, "The innovation gate and the
# seeds"); 10 % outliers are still rejected.
# 0.2 % white noise on omega and v: RMS 0.0008, command at the limit 0.0 %,
# torque TV 3.36 MN m = 2.73x the clean run's 1.23 (seeds 0-3: 2.51-2.82x; the previous file 2.77-2.89x; shipped file: 0.004, 75 %, 47x).
# Braking started at 6 m/s loses the slip with K = 150 (the open-loop pole grows like 1/v): K is
# scheduled as K (10/v)^2 below 10 m/s (gains.k_reference_speed_m_s). Not the default file: the
# compiled kernel (railslip_sim/scenarios/kernel.py) does not run these stages, the paper laws'
# adhesion-drop peaks are higher with it (see docs/tuning.md), and the 2 Hz is load-bearing (on a plant oscillating at
# 1.5 Hz or 4 Hz these files lose the slip where the shipped ones hold); see docs/tuning.md.
# Gains first found with (cost 192.606 then, with the plain kalman filter):
#   python -m railslip_sim.tools.tune --law theorem3 --set gains.harmonic_hz=2.0 gains.harmonic_phase_lead_rad=1.4 gains.gamma_harmonic=3 gains.k=150 gains.beta=700 gains.k_ft=700 gains.k_reference_speed_m_s=10 gains.gamma=6.33:0.42:0.42 --jobs 2
# then (cost 42.952: before the start-up boost):
#   python -m railslip_sim.tools.tune --law theorem3 --base config/noise/ep07_theorem3.yaml --set estimator.wheel_speed_noise_rad_s=0.005 estimator.wheel_speed_noise_relative=0.002 estimator.adhesion_force_drift_n=1000 estimator.innovation_window_s=0.05 gains.beta=625 gains.k_ft=700 --jobs 2 --write config/noise/ep07_theorem3.yaml
# then (cost 15.503: with F_0 drift 200, T_N error 200 N m):
#   python -m railslip_sim.tools.tune --law theorem3 --base config/noise/ep07_theorem3.yaml --set estimator.adhesion_force_drift_n=200 estimator.start_boost=30 estimator.start_boost_s=0.3 --jobs 2 --write config/noise/ep07_theorem3.yaml
# then (cost 21.539: with beta 625):
#   python -m railslip_sim.tools.tune --law theorem3 --base config/noise/ep07_theorem3.yaml --set estimator.adhesion_force_drift_n=100 estimator.start_boost=30 estimator.torque_noise_nm=50 --jobs 2 --write config/noise/ep07_theorem3.yaml
# then (cost 14.736: before the play):
#   python -m railslip_sim.tools.tune --law theorem3 --base config/noise/ep07_theorem3.yaml --set gains.beta=550 --jobs 2 --write config/noise/ep07_theorem3.yaml
# then, by hand from grids (docs/tuning.md, "A play on the command"), cost 7.612:
#   python -m railslip_sim.tools.tune --law theorem3 --base config/noise/ep07_theorem3.yaml --set gains.gamma=4:0.42:0.42 limits.command_play_nm=20000 limits.command_play_noise_gain=8 --jobs 2
# then, by hand from grids (docs/tuning.md, "The oscillation's drift under the innovation boost"; the
# scoring in tests/bench/bench_noise.py and seeds/bounces beside it):
#   python -m railslip_sim.tools.tune --law theorem3 --base config/noise/ep07_theorem3.yaml --set gains.gamma=2:0.42:0.42 estimator.oscillation_drift_n=50 estimator.oscillation_boost_power=2 estimator.adhesion_force_drift_n=70 estimator.wheel_speed_noise_relative=0.0027 limits.command_play_noise_gain=12 estimator.drift_boost_max=10 --jobs 2
# then, by hand from seeds 0-3 of every row (docs/tuning.md, "The innovation gate and the seeds"):
#   .venv/bin/python tests/bench/bench_noise.py --laws theorem3 --dir noise --seeds 0 1 2 3
/**:
  ros__parameters:
    base_params_file: ep07_theorem3.yaml
    gains:
      gamma: [1.7, 0.42, 0.42]
      harmonic_hz: 2.0
      harmonic_phase_lead_rad: 1.4
      gamma_harmonic: 3.0
      k: 150.0
      beta: 550.0
      k_ft: 700.0
      k_reference_speed_m_s: 10.0
    limits:
      command_play_nm: 20000.0
      command_play_noise_gain: 12.0
    estimator:
      type: kalman_oscillator
      adhesion_force_drift_n: 70.0
      oscillation_drift_n: 50.0
      oscillation_boost_power: 2.0
      drift_boost_max: 10.0
      oscillation_hz: 2.0
      wheel_speed_noise_rad_s: 0.005
      wheel_speed_noise_relative: 0.0029
      innovation_window_s: 0.05
      start_boost: 30.0
      start_boost_s: 0.3
      torque_noise_nm: 50.0
      gate_sigma: 25.0
