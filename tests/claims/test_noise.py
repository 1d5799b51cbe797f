# SPDX-License-Identifier: Apache-2.0
"""Slip control under sensor noise (issue 13): the shipped configs with their estimation stage
against the same configs handed the raw readings (estimator.type = none, the paper's setting).
Bounds are looser than the issue's targets (docs/tuning.md has the measured figures)."""

import numpy as np
import pytest
from cases import run_case

from railslip_control.paths import config_dir
from railslip_control.runtime.parameters import load_params_file

RAW = {"estimator.type": "none"}
NOISE_GAINS = ("gains.k", "gains.beta", "gains.k_ft", "gains.gamma", "gains.harmonic_hz", "gains.gamma_harmonic",
               "gains.harmonic_phase_lead_rad", "gains.k_reference_speed_m_s", "estimator.type",
               "estimator.adhesion_force_drift_n", "estimator.oscillation_drift_n", "estimator.oscillation_hz",
               "estimator.wheel_speed_noise_rad_s", "estimator.wheel_speed_noise_relative", "estimator.innovation_window_s",
               "estimator.drift_boost_max", "estimator.start_boost", "estimator.start_boost_s", "estimator.torque_noise_nm",
               "limits.command_play_nm", "limits.command_play_noise_gain", "estimator.oscillation_boost_power",
               "estimator.gate_sigma")


def noise_tuned(law):
    """The overlay config/noise/ep07_<law>.yaml (lower loop gains, c_mu's 2 Hz harmonic, the estimator
    with the normal-force oscillation in its force model)."""
    values = load_params_file(config_dir() / "noise" / f"ep07_{law}.yaml")
    return {name: values[name] for name in NOISE_GAINS}


def saturated_fraction(traces, limit_nm=80_000.0):
    after = traces["t_s"] >= 0.5
    return float(np.mean(np.abs(traces["torque_command_nm"][after]) >= limit_nm))


def test_theorem3_keeps_the_clean_sec3_run_with_its_estimator():
    """The estimator must not cost the clean run: RMS <= 0.0005, utilisation >= 99.9 %."""
    _, m, _ = run_case("theorem3")
    assert m.rms_slip_error <= 0.0005 and m.adhesion_utilisation >= 0.999


def test_one_percent_velocity_noise_filtered_where_the_raw_readings_saturate_the_command():
    traces, m, _ = run_case("theorem3", "suite/noise/white_v_1.yaml")
    raw_traces, raw, _ = run_case("theorem3", "suite/noise/white_v_1.yaml", controller=RAW)
    assert m.rms_slip_error <= 0.005 and m.adhesion_utilisation >= 0.99
    assert saturated_fraction(traces) <= 0.04  # 2.5 % measured
    assert raw.rms_slip_error > 3 * m.rms_slip_error and saturated_fraction(raw_traces) > 0.5


@pytest.mark.parametrize("law", ["theorem6"])
def test_three_percent_velocity_noise_loses_the_slip_only_without_the_estimator(law):
    traces, m, _ = run_case(law, "suite/noise/white_v_3.yaml")
    raw_traces, _, _ = run_case(law, "suite/noise/white_v_3.yaml", controller=RAW)
    after = traces["t_s"] >= 0.5
    assert np.max(np.abs(traces["slip"][after])) < 0.5 and m.adhesion_utilisation >= 0.95
    assert np.max(np.abs(raw_traces["slip"][raw_traces["t_s"] >= 0.5])) > 0.5  # lost


def test_outliers_are_rejected():
    _, m, _ = run_case("theorem3", "suite/noise/outliers.yaml")
    assert m.rms_slip_error <= 0.005 and m.adhesion_utilisation >= 0.99



def total_variation_ratio(traces, clean_traces):
    return float(np.sum(np.abs(np.diff(traces["torque_command_nm"])))
                 / np.sum(np.abs(np.diff(clean_traces["torque_command_nm"]))))


def test_two_tenths_percent_noise_on_omega_and_v_with_the_harmonic_and_lower_gains():
    """0.2 % white on omega and v (issue 13's hardest row; targets RMS <= 0.002, at the limit
    <= 2 %, torque TV <= 3x the clean run): config/noise/ep07_theorem3.yaml measured 0.0008, 0.0 %,
    2.73x = 3.36 MN m over a clean 1.23 (seeds 0-3 2.51-2.82x; docs/tuning.md, "The innovation gate
    and the seeds"; before the gate change 2.86x = 3.48 MN m over 1.22), bounds 0.0016, 1 %, 3.3x and
    4.2 MN m; the same file with the oscillation's drift of before (300 N/sqrt(s), not boosted) 4.0x
    (checked below); the previous file (Gamma(c_mu)
    4, the play, drift 300) 0.0011, 0.0 %, 5.1x = 6.9 MN m over 1.35; before the play (Gamma(c_mu)
    6.33, no play) 0.0012, 0.07 %, 7.2x = 15.2 MN m, and these gains without the play 7.1x (checked
    below). The overlay of the
    previous round (fixed wheel-speed std 0.035 rad/s, F_0 drift 1500 N/sqrt(s), no boosts, beta
    700): 0.0018, 5.0 %, 25.1x = 46.1 MN m; this round's intermediate files: 0.0016, 1.2 %, 15.6x
    = 28.5 MN m (drift 1000); 0.0013, 0.3 %, 7.4x = 22.3 MN m over a clean TV of 3.0 (drift 200,
    T_N error 200 N m); 0.0011, 0.07 %, 9.2x = 16.9 MN m (drift 100, beta 625). The same gains with
    the random-walk filter (estimator.type kalman, F drift 2e4 N/sqrt(s)): far more at the limit.
    The shipped config/ep07_theorem3.yaml (K = 400, beta = K_FT = 1000, no harmonic): 0.0041 and
    76 %. The clean run keeps RMS <= 0.0005 (0.00029)."""
    tuned = noise_tuned("theorem3")
    scenario = "suite/noise/white_both_0p2.yaml"
    traces, m, _ = run_case("theorem3", scenario, controller=tuned)
    clean_traces, clean, _ = run_case("theorem3", controller=tuned)
    walk = {**tuned, "estimator.type": "kalman", "estimator.adhesion_force_drift_n": 20_000.0,
            "estimator.wheel_speed_noise_rad_s": 0.035}
    walk_traces, _, _ = run_case("theorem3", scenario, controller=walk)
    prev_traces, prev, _ = run_case("theorem3", scenario)
    assert m.rms_slip_error <= 0.0016 and m.adhesion_utilisation >= 0.998  # 99.91 % measured (no target here)
    assert saturated_fraction(traces) <= 0.01
    assert total_variation_ratio(traces, clean_traces) <= 3.3
    assert np.sum(np.abs(np.diff(traces["torque_command_nm"]))) <= 4.2e6
    # the oscillation's drift of before (300 N/sqrt(s), fixed): 4.0x measured
    fixed_osc = {**tuned, "estimator.oscillation_drift_n": 300.0, "estimator.oscillation_boost_power": 0.0}
    fixed_traces, _, _ = run_case("theorem3", scenario, controller=fixed_osc)
    fixed_clean, _, _ = run_case("theorem3", controller=fixed_osc)
    assert total_variation_ratio(fixed_traces, fixed_clean) > 3.8
    # the estimated slip's step per sample (what the laws amplify into the command's TV), after 2 s:
    # 0.00009 measured, the previous file's filter 0.00017, the previous round's 0.00046
    no_play = {**tuned, "limits.command_play_nm": 0.0}
    no_play_traces, _, _ = run_case("theorem3", scenario, controller=no_play)
    no_play_clean, _, _ = run_case("theorem3", controller=no_play)
    assert total_variation_ratio(no_play_traces, no_play_clean) > 6.0  # 6.9 measured
    # the play's width follows the noise: the clean run keeps its command (TV within 0.6 %)
    assert abs(total_variation_ratio(clean_traces, no_play_clean) - 1.0) < 0.05
    late = traces["t_s"] >= 2.0
    assert np.std(np.diff(traces["slip_estimated"][late])) <= 0.00013
    assert saturated_fraction(walk_traces) > 0.10  # measured with the play; 0.0 % above
    assert prev.rms_slip_error > 0.0035 and saturated_fraction(prev_traces) > 0.6
    assert clean.rms_slip_error <= 0.0005 and clean.adhesion_utilisation >= 0.999


def test_the_start_boost_keeps_the_clean_bound_and_the_innovation_boost_follows_a_rail_change():
    """The overlay's F_0 drift (100 N/sqrt(s)) is too small for the start transient (the law pulls
    the slip from 0.05 to 0.1 and F moves by ~12 kN): without estimator.start_boost the clean run
    is lost (RMS 0.23 measured; 0.00029 with it). After a rail change (mu_max 0.34 -> 0.20
    at 2 s, the paper law loses the slip either way) the innovation-driven boost lets the filter
    follow the force when the innovation gate is narrow (estimator.gate_sigma 6, the overlay's
    before): the command at the limit on 24.6 % of the steps after 0.5 s, 47.4 % with
    estimator.innovation_window_s = 0. With the overlay's gate of 25 std the filter takes the
    drop's readings either way (25.4 % with the boost, 26.6 % without; measured). The current
    file without the start boost: clean RMS 0.0014 (0.00019 with it)."""
    tuned = noise_tuned("theorem3")
    _, no_start, _ = run_case("theorem3", controller={**tuned, "estimator.start_boost": 1.0})
    assert no_start.rms_slip_error > 0.00055
    drop = "adhesion_loss/drop_020_kept.yaml"
    traces, _, _ = run_case("theorem3", drop, controller=tuned)
    assert saturated_fraction(traces) < 0.3
    narrow = {**tuned, "estimator.gate_sigma": 6.0}
    boosted, _, _ = run_case("theorem3", drop, controller=narrow)
    fixed, _, _ = run_case("theorem3", drop, controller={**narrow, "estimator.innovation_window_s": 0.0})
    assert saturated_fraction(boosted) < 0.3 and saturated_fraction(fixed) > 0.35


def test_the_noise_tuned_gains_brake_from_6_m_s_only_with_the_speed_scheduled_k():
    """Braking from 6 m/s at s_d = -0.1: with K = 150 fixed the wheel locks (|s| > 1 within the
    first second); K (10/v)^2 (gains.k_reference_speed_m_s = 10, at most 4 K) holds it."""
    tuned = noise_tuned("theorem3")
    short = {"initial_velocity_m_s": 6.0, "duration_s": 1.5}
    traces, _, _ = run_case("theorem3", "ep07_sec3_braking.yaml", controller=tuned, scenario_overrides=short)
    fixed, _, _ = run_case("theorem3", "ep07_sec3_braking.yaml", controller={**tuned, "gains.k_reference_speed_m_s": 0.0},
                           scenario_overrides=short)
    after = traces["t_s"] >= 0.5
    assert np.max(np.abs(traces["slip"][after])) < 0.15
    assert np.max(np.abs(fixed["slip"][after])) > 1.0


def test_two_tenths_percent_noise_theorem6_overlay():
    """config/noise/ep07_theorem6.yaml on the 0.2 % row: RMS 0.0008, at the limit 0.0 %, TV 2.62x the
    clean run (seeds 0-3 2.61-2.72x measured; the file before the gate change, gate 6 and Gamma(c_mu)
    0.017: 2.72-2.88x; oscillation drift 300 fixed and Gamma(c_mu) 0.04: 5.0x; before the play and
    Gamma(c_mu) 0.056 -> 0.04: 8.5x; the previous round's overlay 0.0016, 4.2 %, 28.5x); clean RMS
    0.0002. On a plant bouncing at 1.5 Hz (the file's 2 Hz) held (RMS 0.0059, max |s| 0.12
    measured); without the oscillation drift's boost RMS 0.0124, max error 0.038, 1.6 % at the limit
    (with the gate of before, 6 std, lost without the boost: max |s| 2.3)."""
    tuned = noise_tuned("theorem6")
    traces, m, _ = run_case("theorem6", "suite/noise/white_both_0p2.yaml", controller=tuned)
    clean_traces, clean, _ = run_case("theorem6", controller=tuned)
    assert m.rms_slip_error <= 0.0016 and saturated_fraction(traces) <= 0.01
    assert total_variation_ratio(traces, clean_traces) <= 3.3
    assert clean.rms_slip_error <= 0.0005 and clean.adhesion_utilisation >= 0.999
    bounce = {"plant.normal_force_frequency_hz": 1.5}
    held, held_m, _ = run_case("theorem6", "suite/noise/white_both_0p2.yaml", controller=tuned, scenario_overrides=bounce)
    assert np.max(np.abs(held["slip"][held["t_s"] >= 0.5])) < 0.2 and held_m.rms_slip_error < 0.01
    _, fixed_m, _ = run_case("theorem6", "suite/noise/white_both_0p2.yaml",
                             controller={**tuned, "estimator.oscillation_boost_power": 0.0}, scenario_overrides=bounce)
    assert fixed_m.rms_slip_error > 0.01


def test_theorem6_overlay_holds_three_percent_velocity_noise_on_another_seed():
    """The 3 % white-v row (target: not lost, utilisation >= 95 %) with sensor-noise seed 1:
    config/noise/ep07_theorem6.yaml measured 99.89 % (max error 0.013). With the innovation gate of
    before (estimator.gate_sigma 6: the filter's v std 0.02 m/s against the reading's 0.3, so most
    v readings were rejected and the start's v error of +0.16 m/s stayed; the estimated slip 0.013
    low, the wheel ran off the adhesion peak at 0.12 s and the gate then rejected 25 omega readings
    in a row while the command came back up) the slip is lost (max |s| 1.7, utilisation 39 %;
    the previous file: 1.7, 38 %). docs/tuning.md, "The innovation gate and the seeds"."""
    tuned = noise_tuned("theorem6")
    seed1 = {"seed": 1}
    traces, m, _ = run_case("theorem6", "suite/noise/white_v_3.yaml", controller=tuned, scenario_overrides=seed1)
    assert np.max(np.abs(traces["slip"][traces["t_s"] >= 0.5])) < 0.2 and m.adhesion_utilisation >= 0.97
    gated, _, _ = run_case("theorem6", "suite/noise/white_v_3.yaml", controller={**tuned, "estimator.gate_sigma": 6.0},
                           scenario_overrides=seed1)
    assert np.max(np.abs(gated["slip"][gated["t_s"] >= 0.5])) > 0.5


def test_the_noise_overlay_holds_a_bounce_half_a_hertz_off_its_harmonic():
    """The overlays' 2 Hz (harmonic and filter) on a plant whose N(t) oscillates at 1.5 Hz, 0.2 %
    noise: not lost (RMS 0.0058, max |s| 0.113 measured). The innovation boost of the oscillation's
    drift (estimator.oscillation_boost_power 2) halves its error with the small drift (50 N/sqrt(s)):
    without it RMS 0.0122, max error 0.039 (measured); with the gate of before (estimator.gate_sigma
    6) the slip is lost without it (max |s| 2.8; the file before the gate change 1.7); with the
    drift fixed at 300, Gamma(c_mu) 2 or 3 lost it too (RMS 0.22 / 0.08, an earlier file)."""
    tuned = noise_tuned("theorem3")
    bounce = {"plant.normal_force_frequency_hz": 1.5}
    traces, m, _ = run_case("theorem3", "suite/noise/white_both_0p2.yaml", controller=tuned, scenario_overrides=bounce)
    assert np.max(np.abs(traces["slip"][traces["t_s"] >= 0.5])) < 0.2 and m.rms_slip_error < 0.01
    _, fixed_m, _ = run_case("theorem3", "suite/noise/white_both_0p2.yaml",
                             controller={**tuned, "estimator.oscillation_boost_power": 0.0}, scenario_overrides=bounce)
    assert fixed_m.rms_slip_error > 0.01


def test_theorem3_overlay_holds_three_percent_velocity_noise_on_seed_3():
    """The 3 % white-v row (target: not lost, utilisation >= 95 %) with sensor-noise seed 3:
    config/noise/ep07_theorem3.yaml measured 99.75 %; with the gate of before (estimator.gate_sigma 6)
    58.4 % (the file before the gate change: 60.1 %). docs/tuning.md, "The innovation gate and the seeds"."""
    tuned = noise_tuned("theorem3")
    _, m, _ = run_case("theorem3", "suite/noise/white_v_3.yaml", controller=tuned, scenario_overrides={"seed": 3})
    assert m.adhesion_utilisation >= 0.97
    _, gated, _ = run_case("theorem3", "suite/noise/white_v_3.yaml", controller={**tuned, "estimator.gate_sigma": 6.0},
                           scenario_overrides={"seed": 3})
    assert gated.adhesion_utilisation < 0.9
