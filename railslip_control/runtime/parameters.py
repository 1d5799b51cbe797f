# SPDX-License-Identifier: Apache-2.0
"""Every controller parameter, declared once: name, default, unit, range, meaning.

This table drives the ROS parameter declarations of the controller node, the validation of live
updates, the parameter files in ``config/`` (:func:`load_params_file`) and docs/parameters.md
(generated from it: ``python -m railslip_sim.tools.parameter_docs``). Names are the ROS names (dotted groups).
Defaults come from the dataclasses, so there is one source for each value.
"""

from __future__ import annotations

from dataclasses import fields, replace
from pathlib import Path
from typing import Any, Collection

from railslip_control.estimation.kalman import (
    ESTIMATOR_TYPES, KALMAN_OSCILLATOR, AxleEstimator, EstimatorSettings, OscillatorAxleEstimator)
from railslip_control.laws import registry
from railslip_control.laws.baselines import ReadhesionSettings, SlidingModeSettings
from railslip_control.laws.pi_slip import PIGains
from railslip_control.laws.settings import Gains, Limits
from railslip_control.models.adhesion import AdhesionCurve59
from railslip_control.models.motor_torque import MOTOR_TYPES, CurrentToTorque
from railslip_control.models.nominal_models import NominalModel
from railslip_control.models.tsk_adhesion import TSKAdhesionModel
from railslip_control.estimation.adhesion_observer import S_D_MODES, PeakSeeker, PeakSeekingSettings
from railslip_control.paths import config_dir
from railslip_control.runtime.memo import memoised
from railslip_control.supervision.readhesion import HAND_BACKS, ReadhesionSupervisor, SupervisorSettings
from railslip_control.supervision.vehicle import VEHICLE_CONTROLS
from railslip_msgs_py.contract.parameters import (  # noqa: F401  (ParamSpec, flatten_params: used by others)
    BASE_PARAMS_FILE,
    ParamSpec,
    flatten_params,
    read_params_files,
)
from railslip_msgs_py.contract.parameters import markdown_table as _markdown_table
from railslip_msgs_py.contract.parameters import param as _p
from railslip_msgs_py.contract.parameters import validate as _validate_specs

CONTROLLER_NODE = "railslip_controller"

_G, _L, _M, _A = Gains(), Limits(), NominalModel(), AdhesionCurve59()
_PI, _RA, _SM = PIGains(), ReadhesionSettings(), SlidingModeSettings()
_E = EstimatorSettings()
_S = SupervisorSettings()
_PS = PeakSeekingSettings()
# The EP07's drive as the simulator models it: one DC traction motor per axle, gear 79:18.
EP07_MOTOR = CurrentToTorque("linear", torque_constant_nm_a=12.0, gear_ratio=79.0 / 18.0)


# The motor map's constants (after motor.type), the same in every table that converts current and torque
# (controller, simulator, ros2_control adapter): one set of specs, so the ranges cannot drift apart.
MOTOR_MAP_PARAMETERS: tuple[ParamSpec, ...] = (
    _p("motor.torque_constant_nm_a", EP07_MOTOR.torque_constant_nm_a, "N m/A", "k_t at the motor shaft (linear)",
       lo=0.0, lo_open=True, read_only=True),
    _p("motor.pole_pairs", EP07_MOTOR.pole_pairs, "-", "p (pmsm)", lo=1, read_only=True),
    _p("motor.flux_linkage_wb", EP07_MOTOR.flux_linkage_wb, "Wb", "psi (pmsm)", lo=0.0, lo_open=True,
       read_only=True),
    _p("motor.inductance_d_h", EP07_MOTOR.inductance_d_h, "H", "L_d (pmsm)", lo=0.0, read_only=True),
    _p("motor.inductance_q_h", EP07_MOTOR.inductance_q_h, "H", "L_q (pmsm)", lo=0.0, read_only=True),
    _p("motor.gear_ratio", EP07_MOTOR.gear_ratio, "-", "motor turns per wheel turn", lo=0.0, lo_open=True,
       read_only=True),
    _p("motor.gear_efficiency", EP07_MOTOR.gear_efficiency, "-", "torque efficiency of the gear", lo=0.0,
       lo_open=True, hi=1.0, read_only=True),
)

CONTROLLER_PARAMETERS: tuple[ParamSpec, ...] = (
    _p(BASE_PARAMS_FILE, "", "-", "parameter file whose values come first (this file's override them); "
       "relative names are in the package's config folder; empty: none", read_only=True),
    _p("law", "theorem3", "-", "control law: a name in railslip_control/laws/registry.py (the range column "
       "lists them); fixed while running", read_only=True,
       choices=tuple(registry.LAWS)),
    _p("control_period_s", 1e-3, "s", "sampling period of the law; the node's timer in real-time mode",
       lo=1e-5, hi=0.1, read_only=True),
    _p("s_d", 0.1, "-", "desired slip when no desired-slip topic is given (traction > 0, braking < 0)",
       lo=-0.5, hi=0.5),
    _p("gains.k", _G.k, "1/s", "K of (16)/(49); larger shrinks the slip error bound", lo=0.0, lo_open=True, hi=1e5),
    _p("gains.k_t", _G.k_t, "1/s", "K_T of (20)/(30)/(51)/(53), Theorems 1, 2, 4, 5", lo=0.0, lo_open=True, hi=1e6),
    _p("gains.k_ft", _G.k_ft, "1/s", "K_FT of (37)/(55), Theorems 3, 6", lo=0.0, lo_open=True, hi=1e6),
    _p("gains.gamma", _G.gamma, "-", "diag(Gamma) of (23)/(52) for [c_mu, c_f1, c_f2]", lo=0.0, lo_open=True, hi=1e6),
    _p("gains.upsilon", _G.upsilon, "-", "diag(Upsilon) of (32)/(39)/(54)/(56) for [a_1, a_2]",
       lo=0.0, lo_open=True, hi=1.0),
    _p("gains.sigma", _G.sigma, "-", "sigma of the sigma-modification (0 disables it)", lo=0.0, hi=1e3),
    _p("gains.beta", _G.beta, "1/s", "beta of the command filter (34)", lo=0.0, lo_open=True, hi=1e6),
    _p("gains.derivative_filter_rad_s", _G.derivative_filter_rad_s, "rad/s",
       "bandwidth of the filtered dT_Nd/dt (Theorems 1, 2, 4, 5)", lo=0.0, lo_open=True, hi=1e6),
    _p("gains.torque_error_scale_nm", _G.torque_error_scale_nm, "N m",
       "T_ref in ||e|| = sqrt(e^2 + (e_T/T_ref)^2)", lo=0.0, lo_open=True),
    _p("gains.adaptation_reference_speed_m_s", _G.adaptation_reference_speed_m_s, "m/s",
       "v_ref: slip laws use Gamma (v/v_ref)^2 (0: as written in (23)/(39))", lo=0.0, hi=100.0),
    _p("gains.velocity_filter_hz", _G.velocity_filter_hz, "Hz",
       "low-pass on the measured velocity before slip is formed (0: off)", lo=0.0, hi=1e4),
    _p("gains.filter_rate_margin", _G.filter_rate_margin, "-",
       "rho: the saturation-aware laws' command filter moves at most rho x the rate the lag allows T_N",
       lo=0.0, lo_open=True, hi=1.0),
    _p("gains.command_lowpass_hz", _G.command_lowpass_hz, "Hz",
       "low-pass on the unclipped command, bounding what the drive cannot follow (0: off, the paper)",
       lo=0.0, hi=1e4),
    _p("gains.command_filter_pair_rad_s", _G.command_filter_pair_rad_s, "rad/s",
       "Theorems 3, 6: a critically damped second-order command filter with both poles here, its rate a "
       "state (0: the paper's first-order filter (34) at gains.beta)", lo=0.0, hi=1e6),
    _p("gains.command_filter_damping", _G.command_filter_damping, "-",
       "damping zeta of that second-order command filter", lo=0.0, lo_open=True, hi=1.0),
    _p("gains.k_reference_speed_m_s", _G.k_reference_speed_m_s, "m/s",
       "v_K: below it the outer loop uses K (v_K/|v|)^2, at most 4 K (0: K as written)", lo=0.0, hi=100.0),
    _p("gains.harmonic_hz", _G.harmonic_hz, "Hz",
       "f_h: c_mu gets an adapted harmonic at this frequency (the normal-force oscillation; 0: off, the paper)",
       lo=0.0, hi=500.0),
    _p("gains.gamma_harmonic", _G.gamma_harmonic, "-", "Gamma_h: adaptation gain of the harmonic of c_mu",
       lo=0.0, hi=1e6),
    _p("gains.harmonic_phase_lead_rad", _G.harmonic_phase_lead_rad, "rad",
       "phi_h: lead of the harmonic's regressor (the loop's phase lag at f_h)", lo=-4.0, hi=4.0),
    _p("gains.tau0_s", _G.tau0_s, "s", "nominal torque lag tau_0 of (27) (the known tau in Thm 1, 4)",
       lo=0.0, lo_open=True, hi=10.0),
    _p("gains.gamma0", _G.gamma0, "-", "nominal torque gain gamma_0 of (27)", lo=0.0, lo_open=True, hi=10.0),
    _p("limits.torque_max_nm", _L.torque_max_nm, "N m", "|T_z| limit; adaptation frozen while clipped",
       lo=0.0, lo_open=True),
    _p("limits.v_min_m_s", _L.v_min_m_s, "m/s", "lower edge of the velocity band (slip undefined below)",
       lo=0.0, lo_open=True),
    _p("limits.v_max_m_s", _L.v_max_m_s, "m/s", "upper edge of the velocity band", lo=0.0, lo_open=True),
    _p("limits.guard_torque_nm", _L.guard_torque_nm, "N m",
       "|torque| held outside the band, signed as s_d", lo=0.0),
    _p("limits.torque_ramp_nm_s", _L.torque_ramp_nm_s, "N m/s",
       "rate of every ramp: to the guard torque, to 0 on bad input, in on enable and recovery",
       lo=0.0, lo_open=True),
    _p("limits.torque_hard_max_nm", 100_000.0, "N m", "hard bound on limits.torque_max_nm and "
       "limits.guard_torque_nm that no live update can pass", lo=0.0, lo_open=True, hi=1e7, read_only=True),
    _p("limits.torque_ramp_hard_max_nm_s", 1e6, "N m/s", "hard bound on limits.torque_ramp_nm_s",
       lo=0.0, lo_open=True, hi=1e9, read_only=True),
    _p("limits.handover_speed_m_s", _L.handover_speed_m_s, "m/s", "braking below this |v|: the command tapers "
       "to limits.holding_torque_nm at v_min, as a WSP hands over to the friction brake (0: off)", lo=0.0, hi=100.0),
    _p("limits.holding_torque_nm", _L.holding_torque_nm, "N m", "|braking torque| held below v_min", lo=0.0),
    _p("limits.lock_slip", _L.lock_slip, "-", "braking: slip below -lock_slip brings T_N back to 0, so the "
       "wheel never turns backwards (0: off)", lo=0.0, hi=0.99),
    _p("limits.command_play_nm", _L.command_play_nm, "N m", "width w of a play on the command: it moves only "
       "once the law's output is more than w/2 away (blocks noise-sized moves; 0: off, the paper)", lo=0.0, hi=1e6),
    _p("limits.command_play_noise_gain", _L.command_play_noise_gain, "-", "c: the play's width is min(w, c x the "
       "running mean of the command's |second difference|), no play without noise (0: w fixed)", lo=0.0, hi=1e3),
    _p("limits.drive_lag_s", _L.drive_lag_s, "s", "the drive's torque lag the braking safety plans with: it "
       "predicts the wheel speed over the time its counter-torque needs to undo the braking torque; set the drive's "
       "own: a longer one releases braking early (a lag-free axle braked with 0.3 s did not stop within 3 s, with 0 s "
       "it stopped 0.04 % beyond the ideal)", lo=0.0, hi=10.0),
    _p("limits.lock_adhesion_fraction", _L.lock_adhesion_fraction, "-", "braking safety: the fraction of the "
       "torque the rail carries now that it counts on while a wheel locks (0: none, safe on any rail)", lo=0.0, hi=1.0),
    _p("limits.brake_envelope", _L.brake_envelope, "-", "braking safety: limit a braking command to what its "
       "counter-torque can undo before a sliding wheel stops (on in the baselines' and torque-input laws' configs)"),
    _p("model.wheel_radius_m", _M.wheel_radius_m, "m", "nominal R", lo=0.0, lo_open=True, hi=5.0),
    _p("model.wheel_inertia_kg_m2", _M.wheel_inertia_kg_m2, "kg m^2", "nominal J", lo=0.0, lo_open=True),
    _p("model.mass_kg", _M.mass_kg, "kg", "nominal M (mass on the driven axle)", lo=0.0, lo_open=True),
    _p("model.normal_force_n", 0.0, "N", "nominal N_0; 0 means M g", lo=0.0),
    _p("model.adhesion.type", "eq59", "-", "nominal mu_0: the curve (59) or a trained TSK model (9)-(12)",
       choices=("eq59", "tsk")),
    _p("model.adhesion.mu_max", _A.mu_max, "-", "nominal mu_max of (59)", lo=0.0, lo_open=True, hi=1.0),
    _p("model.adhesion.s_max", _A.s_max, "-", "nominal s_max of (59)", lo=0.0, lo_open=True, hi=1.0),
    _p("model.adhesion.kappa", _A.kappa, "-", "kappa of (59)", lo=0.0, lo_open=True, hi=10.0),
    _p("model.adhesion.tsk.c", (0.12,), "-", "TSK rule centres c_j of (10) (type tsk; `fit_adhesion` writes them)",
       variable_length=True),
    _p("model.adhesion.tsk.a", (0.1,), "-", "TSK rule widths a_j of (10)", lo=0.0, lo_open=True, variable_length=True),
    _p("model.adhesion.tsk.b", (2.0,), "-", "TSK rule exponents b_j of (10)", lo=0.0, lo_open=True,
       variable_length=True),
    _p("model.adhesion.tsk.p1", (0.0,), "-", "TSK consequent slopes p_1j of (9)", variable_length=True),
    _p("model.adhesion.tsk.p0", (0.4,), "-", "TSK consequent offsets p_0j of (9)", variable_length=True),
    _p("model.friction_coeff_nm_s_rad", _M.friction_coeff_nm_s_rad, "N m s/rad", "b_T0 in T_f0 = b_T0 omega",
       lo=0.0),
    _p("model.resistance_linear_n_s_m", _M.resistance_linear_n_s_m, "N s/m", "a_F0 in F_f0", lo=0.0),
    _p("model.resistance_quadratic_n_s2_m2", _M.resistance_quadratic_n_s2_m2, "N s^2/m^2", "b_F0 in F_f0",
       lo=0.0),
    _p("model.resistance_constant_n", _M.resistance_constant_n, "N", "c_F0 in F_f0 (constant term)", lo=0.0),
    # -- the driver's demand (railslip_control.laws.demand, docs/four_axle.md; beyond the paper)
    _p("demand.enabled", False, "-", "apply demand.torque_nm, the law only limiting it (T_z = min(D, T_law) in "
       "traction); false: the law alone, always at the slip it tracks"),
    _p("demand.torque_nm", 0.0, "N m", "the driver's torque demand D for this axle, signed as s_d (a demand "
       "of the other sign counts as 0)", lo=-1e7, hi=1e7),
    _p("demand.source", "parameter", "-", "where D comes from: parameter (demand.torque_nm, the same for every "
       "joint) or topic (traction_demand, effort per joint, stamped; docs/contract.md)", read_only=True,
       choices=("parameter", "topic")),
    _p("demand.stale_after_s", 0.5, "s", "demand.source topic: a traction_demand older than this (against "
       "wheel_speed's stamp), or none yet: the torque ramps to 0 (traction cut off)", lo=0.0, lo_open=True, hi=60.0),
    # -- vehicle-level control over the joints' laws (railslip_control.supervision.vehicle, docs/four_axle.md)
    _p("vehicle.control", "plain", "-", "several joints: the vehicle-level stage over the per-joint cores (a "
       "preset of VEHICLE_CONTROLS: fast cut, coordinator, redistribution, leading-axle margin; beyond the "
       "paper); plain: the per-joint laws under the demand rule alone", read_only=True,
       choices=tuple(VEHICLE_CONTROLS)),
    _p("vehicle.axle_offsets_m", (0.0, 2.7, 10.5, 13.2), "m", "d_i: how far joint i runs behind the first "
       "(one per joint; the coordinator's spots; default: the EP07 plant's)", lo=0.0, hi=1000.0,
       read_only=True, variable_length=True),
    # -- the re-adhesion supervisor above the law (railslip_control.supervision.readhesion, docs/adhesion_loss.md)
    _p("supervisor.enabled", _S.enabled, "-", "shape the law's slip reference on macro-slip (beyond the paper)"),
    _p("supervisor.slip_margin", _S.slip_margin, "-", "trip when the slip is this far beyond the reference "
       "and still growing", lo=0.0, lo_open=True, hi=1.0),
    _p("supervisor.slip_rate_threshold_1_s", _S.slip_rate_threshold_1_s, "1/s",
       "... growing faster than this", lo=0.0, lo_open=True, hi=1e3),
    _p("supervisor.slip_excess", _S.slip_excess, "-", "or trip when this far beyond it at any rate",
       lo=0.0, lo_open=True, hi=10.0),
    _p("supervisor.persistence_s", _S.persistence_s, "s", "a trip condition must hold this long (noise)",
       lo=0.0, hi=1.0),
    _p("supervisor.recovery_fraction", _S.recovery_fraction, "-",
       "reference after a trip, as a fraction of |s_d| (the rising side)", lo=0.0, lo_open=True, hi=1.0),
    _p("supervisor.settle_band", _S.settle_band, "-", "recovered when |s - reference| is below this",
       lo=0.0, lo_open=True, hi=1.0),
    _p("supervisor.hold_s", _S.hold_s, "s", "hold the recovery reference this long once recovered", lo=0.0, hi=60.0),
    _p("supervisor.ramp_rate_1_s", _S.ramp_rate_1_s, "1/s", "then ramp the reference back to s_d at this rate",
       lo=0.0, lo_open=True, hi=100.0),
    _p("supervisor.glide_rate_1_s", _S.glide_rate_1_s, "1/s", "once the slip falls after a trip, glide the "
       "reference from it to the recovery reference at this rate (first order); 0: step to it", lo=0.0, hi=1e3),
    _p("supervisor.hand_back", _S.hand_back, "-", "after the hold: ramp to s_d, or peak_seeking: climb to the "
       "estimated peak (peak_seeking.*) and ramp to s_d once within settle_band of it", choices=HAND_BACKS),
    _p("supervisor.rail_return_margin", _S.rail_return_margin, "-", "while holding or seeking, ramp back to s_d "
       "once the slip is this far below the reference for persistence_s (the rail got better); 0: off",
       lo=0.0, hi=1.0),
    _p("supervisor.landing_lag_s", _S.landing_lag_s, "s", "the drive's torque lag for the landing prediction: "
       "after a trip, glide only once a full torque from now is predicted to end the wheel's fall within "
       "landing_margin of the recovery reference; 0: glide as soon as the slip turns", lo=0.0, hi=10.0),
    _p("supervisor.landing_margin", _S.landing_margin, "-", "how far beyond the recovery reference the "
       "predicted end of the fall may be", lo=0.0, hi=1.0),
    _p("supervisor.peak_estimate_fraction", _S.peak_estimate_fraction, "-", "hand-back seeking climbs first, at "
       "ramp_rate_1_s, to this fraction of s_max estimated from the fall's and the hold's forces; 0: off",
       lo=0.0, hi=1.0),
    # -- automatic s_d (railslip_control.estimation.adhesion_observer, docs/adhesion_loss.md; beyond the paper)
    _p("s_d_mode", _PS.mode, "-", "fixed: track s_d; peak_seeking: move it to the peak of the estimated mu(s)",
       choices=S_D_MODES),
    _p("peak_seeking.bandwidth_rad_s", _PS.bandwidth_rad_s, "rad/s", "poles of the adhesion observer",
       lo=0.0, lo_open=True, hi=1e4),
    _p("peak_seeking.dither", _PS.dither, "-", "amplitude of the slip dither", lo=0.0, lo_open=True, hi=0.1),
    _p("peak_seeking.dither_hz", _PS.dither_hz, "Hz", "frequency of the slip dither", lo=0.0, lo_open=True, hi=100.0),
    _p("peak_seeking.gain", _PS.gain, "1/s", "climb rate per unit of estimated dmu/ds", lo=0.0, lo_open=True, hi=100.0),
    _p("peak_seeking.slope_margin", _PS.slope_margin, "-", "hold where dmu/ds = this (> 0: before the peak)",
       lo=0.0, hi=10.0),
    _p("peak_seeking.rate_1_s", _PS.rate_1_s, "1/s", "rate limit of the seeking", lo=0.0, lo_open=True, hi=10.0),
    _p("peak_seeking.s_min", _PS.s_min, "-", "lowest |s_d| the seeking may choose", lo=0.0, lo_open=True, hi=1.0),
    _p("peak_seeking.s_max", _PS.s_max, "-", "highest |s_d| the seeking may choose", lo=0.0, lo_open=True, hi=1.0),
    # -- the estimation stage in front of the law (railslip_control.estimation.kalman, docs/estimation.md)
    _p("estimator.type", _E.type, "-", "none: the law gets the readings; kalman: filtered omega, v, dv/dt "
       "from the axle/vehicle Kalman filter; kalman_oscillator: the same with the normal-force oscillation in "
       "its force model", choices=ESTIMATOR_TYPES),
    _p("estimator.wheel_speed_noise_rad_s", _E.wheel_speed_noise_rad_s, "rad/s",
       "std of the wheel-speed reading; smaller trusts it more", lo=0.0, lo_open=True, hi=1e3),
    _p("estimator.velocity_noise_m_s", _E.velocity_noise_m_s, "m/s",
       "std of the vehicle-velocity reading; smaller trusts it more", lo=0.0, lo_open=True, hi=1e3),
    _p("estimator.accel_noise_m_s2", _E.accel_noise_m_s2, "m/s^2",
       "std of the acceleration reading (0: acceleration not fused)", lo=0.0, hi=1e3),
    _p("estimator.torque_noise_nm", _E.torque_noise_nm, "N m",
       "std of the error of T_N from the current, per reading (process noise on omega)",
       lo=0.0, lo_open=True, hi=1e7),
    _p("estimator.adhesion_force_drift_n", _E.adhesion_force_drift_n, "N/sqrt(s)",
       "random-walk intensity of the adhesion force: larger follows adhesion changes faster, filters less",
       lo=0.0, lo_open=True, hi=1e9),
    _p("estimator.velocity_drift_m_s", _E.velocity_drift_m_s, "m/s/sqrt(s)",
       "intensity of unmodelled acceleration (resistance error) on v", lo=0.0, lo_open=True, hi=1e3),
    _p("estimator.velocity_delay_s", _E.velocity_delay_s, "s",
       "known transport delay of the velocity reading, compensated in the filter (0: none)", lo=0.0, hi=1.0),
    _p("estimator.oscillation_hz", _E.oscillation_hz, "Hz",
       "kalman_oscillator: the known frequency of the normal-force oscillation in the force model",
       lo=0.0, lo_open=True, hi=500.0),
    _p("estimator.oscillation_drift_n", _E.oscillation_drift_n, "N/sqrt(s)",
       "kalman_oscillator: random-walk intensity of the oscillation's two states", lo=0.0, lo_open=True, hi=1e9),
    _p("estimator.innovation_window_s", _E.innovation_window_s, "s",
       "kalman_oscillator: time constant of the running mean of the wheel-speed innovation's nu^2/S that "
       "raises the force drift while the model misses a force change (0: off, fixed drift)", lo=0.0, hi=10.0),
    _p("estimator.drift_boost_max", _E.drift_boost_max, "-",
       "kalman_oscillator: the largest factor by which that raises the force drift", lo=1.0, hi=1e4),
    _p("estimator.start_boost", _E.start_boost, "-",
       "kalman_oscillator: after each (re)start the force drift is at least this factor times exp(-t/"
       "estimator.start_boost_s), while the law pulls the slip to s_d (1: off)", lo=1.0, hi=1e4),
    _p("estimator.start_boost_s", _E.start_boost_s, "s",
       "kalman_oscillator: time constant of that start-up boost", lo=0.0, lo_open=True, hi=60.0),
    _p("estimator.wheel_speed_noise_relative", _E.wheel_speed_noise_relative, "-",
       "kalman_oscillator: std of the wheel-speed reading relative to its magnitude, added to the absolute one "
       "(variances add)", lo=0.0, hi=1.0),
    _p("estimator.velocity_noise_relative", _E.velocity_noise_relative, "-",
       "kalman_oscillator: std of the velocity reading relative to its magnitude, added to the absolute one", lo=0.0, hi=1.0),
    _p("estimator.oscillation_boost_power", _E.oscillation_boost_power, "-",
       "kalman_oscillator: the innovation boost b raises the oscillation's drift too, to oscillation_drift_n "
       "b^p with p this power (0: off, fixed)", lo=0.0, hi=10.0),
    _p("estimator.gate_sigma", _E.gate_sigma, "-",
       "reject readings whose innovation exceeds this many std (outliers; 0: no gate)", lo=0.0, hi=1e3),
    # -- baselines (law pi_slip, readhesion, sliding_mode)
    _p("baseline.pi.kp_nm", _PI.kp_nm, "N m", "PI: proportional gain per unit slip", lo=0.0),
    _p("baseline.pi.ki_nm_s", _PI.ki_nm_s, "N m/s", "PI: integral gain per unit slip", lo=0.0),
    _p("baseline.readhesion.demand_torque_nm", _RA.demand_torque_nm, "N m", "re-adhesion: the driver's |torque|",
       lo=0.0, lo_open=True),
    _p("baseline.readhesion.slip_threshold", _RA.slip_threshold, "-", "re-adhesion: cut when |s| > |s_d| + this",
       lo=0.0, lo_open=True, hi=1.0),
    _p("baseline.readhesion.accel_threshold_m_s2", _RA.accel_threshold_m_s2, "m/s^2",
       "re-adhesion: or when d(omega R - v)/dt exceeds this", lo=0.0, lo_open=True),
    _p("baseline.readhesion.cut_fraction", _RA.cut_fraction, "-", "re-adhesion: torque kept after a cut",
       lo=0.0, lo_open=True, hi=0.99),
    _p("baseline.readhesion.hold_s", _RA.hold_s, "s", "re-adhesion: hold after a cut", lo=0.0, hi=10.0),
    _p("baseline.readhesion.restore_rate_nm_s", _RA.restore_rate_nm_s, "N m/s", "re-adhesion: restore ramp",
       lo=0.0, lo_open=True),
    _p("baseline.sliding_mode.k_s", _SM.k_s, "1/s", "sliding mode: switching gain", lo=0.0, lo_open=True),
    _p("baseline.sliding_mode.boundary_layer", _SM.boundary_layer, "-", "sliding mode: boundary layer phi",
       lo=0.0, lo_open=True, hi=1.0),
    # -- the node: inputs, safety, current-to-torque map
    _p("start_enabled", False, "-", "publish torque from the start (else only after ~/enable true)"),
    _p("axle_joint", "axle_1", "-", "JointState name of the driven axle in wheel_speed and torque_command",
       read_only=True),
    _p("joints", (), "-", "JointState names of the driven axles this node serves, one ControllerCore each "
       "(docs/four_axle.md); empty: the one axle_joint", read_only=True, variable_length=True, element_type=str),
    _p("torque_input", "motor_current", "-", "where the motor torque T_N comes from: motor_current through motor.* "
       "(one drive), or joint_effort: wheel_speed's effort[i] per joint [N m] (required with more than one joint)",
       read_only=True, choices=("motor_current", "joint_effort")),
    _p("sensor_qos_reliability", "reliable", "-", "QoS reliability of the input subscriptions",
       read_only=True, choices=("reliable", "best_effort")),
    _p("input_topics", "separate", "-", "where the inputs come from: the separate topics (wheel_speed, "
       "vehicle_velocity, ...) or the one bundled drive_state message per sample (docs/contract.md)",
       read_only=True, choices=("separate", "drive_state")),
    _p("realtime.sched_fifo_priority", 0, "-", "SCHED_FIFO priority of the controller process (1..99; 0 = off, the "
       "default; needs CAP_SYS_NICE or an rtprio limit, else the node exits saying so)", lo=0, hi=99, read_only=True),
    _p("realtime.cpu", -1, "-", "pin the controller process to this CPU (-1 = off, the default)", lo=-1, hi=1023,
       read_only=True),
    _p("realtime.cpu_dma_latency_us", -1, "us", "ask Linux's PM QoS (/dev/cpu_dma_latency) for at most this CPU wake-up latency while "
       "the node runs (-1 = off, the default; 0: idle CPUs poll instead of halting, a halted vCPU of a VM "
       "takes 0.1-0.2 ms to wake; needs write access to /dev/cpu_dma_latency, else the node exits saying so)",
       lo=-1, hi=2_000_000_000, read_only=True),
    _p("hot_loop", True, "-", "wait on the input subscriptions (and /clock) alone and serve services, the "
       "diagnostics timer and the watchdog tick between samples every 10 ms (railslip_msgs_py/ros/hot_path.py; "
       "about half the CPU per sample); false: rclpy's SingleThreadedExecutor for everything", read_only=True),
    _p("state_publish_every", 1, "-", "publish controller_state every this many control steps (and at "
       "every status change); 1 = every step, as lockstep runs and recorders expect", lo=1, hi=100000),
    _p("require_desired_slip", False, "-", "desired_slip is a required input (stale -> ramp down) instead of "
       "optional with the s_d parameter as fallback", read_only=True),
    _p("sync_tolerance_s", 5e-4, "s", "act on a wheel_speed sample once every input is this close to it",
       lo=0.0, hi=1.0),
    _p("stale_after_s", 0.02, "s", "an input older than this (against wheel_speed's stamp) is stale: "
       "torque ramps down", lo=0.0, lo_open=True, hi=10.0),
    _p("watchdog_timeout_s", 0.1, "s", "no accepted wheel_speed for this long (sim time in lockstep, "
       "else the wall clock): torque ramps to 0; at least 2 control periods", lo=0.0, lo_open=True, hi=1.0),
    _p("autostart", True, "-", "configure at start (and activate if start_enabled); false: wait for the "
       "lifecycle transitions", read_only=True),
    # -- stamp rules (docs/fail_safe.md)
    _p("stamps.future_tolerance_s", 0.05, "s", "a sample stamped further ahead of the node clock "
       "(or of the wheel_speed stamp) is rejected (future)", lo=0.0, lo_open=True, hi=10.0),
    _p("stamps.max_age_s", 1.0, "s", "a sample stamped further behind the node clock is rejected (too_old)",
       lo=0.0, lo_open=True, hi=60.0),
    _p("stamps.resync_samples", 10, "-", "consecutive increasing samples that establish a new time base "
       "after a jump back (gateway restart)", lo=1, hi=10000),
    # -- plausibility limits: a sample beyond them is invalid (torque ramps to 0)
    _p("plausibility.wheel_speed_max_rad_s", 2000.0, "rad/s", "|wheel speed| above this is implausible",
       lo=0.0, lo_open=True, hi=1e5),
    _p("plausibility.velocity_max_m_s", 150.0, "m/s", "|vehicle velocity| above this is implausible",
       lo=0.0, lo_open=True, hi=1e4),
    _p("plausibility.acceleration_max_m_s2", 20.0, "m/s^2", "|vehicle acceleration| above this is implausible",
       lo=0.0, lo_open=True, hi=1e4),
    _p("plausibility.current_max_a", 1e4, "A", "|i_d| or |i_q| above this is implausible",
       lo=0.0, lo_open=True, hi=1e6),
    _p("plausibility.torque_max_nm", 2e5, "N m", "torque_input joint_effort: |T_N| (wheel_speed effort) and "
       "|traction_demand| above this are implausible", lo=0.0, lo_open=True, hi=1e7),
    _p("plausibility.desired_slip_max", 1.0, "-", "|s_d| above this is implausible", lo=0.0, lo_open=True, hi=10.0),
    _p("plausibility.desired_slip_rate_max_1_s", 100.0, "1/s", "|ds_d/dt| above this is implausible",
       lo=0.0, lo_open=True, hi=1e6),
    _p("latency_warn_s", 0.005, "s", "WARN in /diagnostics when the p99 age of the trigger sample at "
       "publish (node clock, last second) exceeds this", lo=0.0, lo_open=True, hi=10.0),
    _p("motor.type", EP07_MOTOR.motor_type, "-", "current-to-torque map (linear: DC/k_t, pmsm: dq torque)",
       read_only=True, choices=MOTOR_TYPES),
) + MOTOR_MAP_PARAMETERS

SPECS = {spec.name: spec for spec in CONTROLLER_PARAMETERS}


def defaults() -> dict[str, Any]:
    return {spec.name: spec.default for spec in CONTROLLER_PARAMETERS}


_DEFAULTS = defaults()  # validate's (read only; the table is fixed at import)


def validate(values: dict[str, Any], known_valid: Collection[str] = ()) -> list[str]:
    """Reasons why a full or partial set of values is invalid (empty when valid), including the
    cross-checks the dataclasses make (v_max > v_min, guard torque <= limit). ``known_valid``: names
    whose values in ``values`` passed their own checks already (a sweep case's base file, read through
    :func:`load_params_file`): only the others are checked one by one; the cross-checks see them all."""
    reasons = _validate_specs(SPECS, {k: v for k, v in values.items() if k not in known_valid} if known_valid else values)
    if not reasons:
        merged = {**_DEFAULTS, **values}
        reasons += hard_limit_reasons(merged)
    if not reasons:
        try:
            build_settings(merged)
            estimator_settings(merged)
            current_map(merged)
            peak_seeking_settings(merged)  # its cross-checks (s_min < s_max), or a live update raised at the next step
            supervisor_settings(merged)
            if not registry.entry(merged["law"]).adaptive:  # an adaptive law's settings: build_settings' gains, above
                law_settings(merged)
        except ValueError as exc:
            reasons.append(str(exc))
    return reasons


def hard_limit_reasons(v: dict[str, Any]) -> list[str]:
    """The bounds one parameter sets on another (the read-only hard limits, the watchdog's
    [2 control periods, 1 s], several joints need joint_effort and separate topics); each reason
    names both parameters."""
    reasons = []
    hard = float(v["limits.torque_hard_max_nm"])
    for name in ("limits.torque_max_nm", "limits.guard_torque_nm"):
        if float(v[name]) > hard:
            reasons.append(f"{name} must be <= limits.torque_hard_max_nm ({hard:g} N m, read-only); "
                           f"got {v[name]!r}")
    ramp_hard = float(v["limits.torque_ramp_hard_max_nm_s"])
    if float(v["limits.torque_ramp_nm_s"]) > ramp_hard:
        reasons.append(f"limits.torque_ramp_nm_s must be <= limits.torque_ramp_hard_max_nm_s "
                       f"({ramp_hard:g} N m/s, read-only); got {v['limits.torque_ramp_nm_s']!r}")
    joints = tuple(v["joints"])
    if len(joints) > 1 and v["torque_input"] != "joint_effort":
        reasons.append(f"joints has {len(joints)} axles: torque_input must be joint_effort (motor_current carries "
                       f"one drive's current); got {v['torque_input']!r}")
    if len(joints) > 1 and v["input_topics"] == "drive_state":
        reasons.append(f"joints has {len(joints)} axles: input_topics must be separate (drive_state carries one axle)")
    elif v["input_topics"] == "drive_state" and v["torque_input"] == "joint_effort":
        # drive_state carries the currents, no motor torque: the law would get T_N = 0 N m in every step
        reasons.append("input_topics drive_state needs torque_input motor_current (drive_state carries the motor "
                       "currents, not the torque joint_effort reads from wheel_speed's effort)")
    if v["vehicle.control"] != "plain":
        offsets = tuple(v["vehicle.axle_offsets_m"])
        if len(joints) < 2:
            reasons.append(f"vehicle.control {v['vehicle.control']!r} needs several joints; got {list(joints)}")
        elif len(offsets) != len(joints):
            reasons.append(f"vehicle.axle_offsets_m needs one offset per joint ({len(joints)}); got {list(offsets)}")
        elif any(b < a for a, b in zip(offsets, offsets[1:])):
            reasons.append(f"vehicle.axle_offsets_m must grow from the first joint back; got {list(offsets)}")
        if not v["demand.enabled"]:
            reasons.append("vehicle.control other than plain needs demand.enabled (it acts through the demand rule)")
        st = VEHICLE_CONTROLS[v["vehicle.control"]]
        for scale in (st.slip_scale, st.braking_slip_scale):
            if scale is not None and len(scale) != len(joints):
                reasons.append(f"vehicle.control {v['vehicle.control']!r} is set for {len(scale)} joints; "
                               f"got {len(joints)}")
                break
    if len(set(joints)) != len(joints):
        reasons.append(f"joints must not repeat a name; got {list(joints)}")
    two_periods = 2.0 * float(v["control_period_s"])
    if float(v["watchdog_timeout_s"]) < two_periods:
        reasons.append(f"watchdog_timeout_s must be >= 2 control periods (2 x control_period_s = "
                       f"{two_periods:g} s); got {v['watchdog_timeout_s']!r}")
    return reasons


def validate_update(current: dict[str, Any], changes: dict[str, Any]) -> list[str]:
    """Reasons why a live update of ``current`` by ``changes`` is refused (read-only parameters,
    the table's ranges, the hard limits and cross-checks); empty when it may be applied."""
    reasons = [f"{name} is read-only (fixed while the node runs)" for name in changes
               if name in SPECS and SPECS[name].read_only and changes[name] != current.get(name)]
    return reasons or validate({**current, **changes})


@memoised  # shared across a sweep task's cases (memo.scope); the plain call elsewhere
def build_settings(values: dict[str, Any]) -> tuple[NominalModel, Gains, Limits]:
    """The model, gains and limits a full set of parameter values describes."""
    v = values
    if v["model.adhesion.type"] == "tsk":
        adhesion = TSKAdhesionModel(*(v[f"model.adhesion.tsk.{k}"] for k in ("c", "a", "b", "p1", "p0")))
    else:
        adhesion = AdhesionCurve59(float(v["model.adhesion.mu_max"]), float(v["model.adhesion.s_max"]),
                                   float(v["model.adhesion.kappa"]))
    model = NominalModel(
        wheel_radius_m=float(v["model.wheel_radius_m"]),
        wheel_inertia_kg_m2=float(v["model.wheel_inertia_kg_m2"]),
        mass_kg=float(v["model.mass_kg"]),
        normal_force_n=float(v["model.normal_force_n"]) or None,
        adhesion=adhesion,
        friction_coeff_nm_s_rad=float(v["model.friction_coeff_nm_s_rad"]),
        resistance_linear_n_s_m=float(v["model.resistance_linear_n_s_m"]),
        resistance_quadratic_n_s2_m2=float(v["model.resistance_quadratic_n_s2_m2"]),
        resistance_constant_n=float(v["model.resistance_constant_n"]),
    )
    gains = Gains(**{name: v[f"gains.{name}"] for name in (
        "k", "k_t", "k_ft", "gamma", "upsilon", "sigma", "beta", "derivative_filter_rad_s",
        "torque_error_scale_nm", "adaptation_reference_speed_m_s", "velocity_filter_hz", "filter_rate_margin",
        "command_lowpass_hz", "command_filter_pair_rad_s", "command_filter_damping", "k_reference_speed_m_s",
        "harmonic_hz", "gamma_harmonic", "harmonic_phase_lead_rad", "tau0_s", "gamma0")})
    limits = Limits(**{name: float(v[f"limits.{name}"]) for name in (
        "torque_max_nm", "v_min_m_s", "v_max_m_s", "guard_torque_nm", "torque_ramp_nm_s", "handover_speed_m_s",
        "holding_torque_nm", "lock_slip", "command_play_nm", "command_play_noise_gain", "drive_lag_s",
        "lock_adhesion_fraction")}, brake_envelope=bool(v["limits.brake_envelope"]))
    return model, gains, limits


@memoised  # shared across a sweep task's cases (memo.scope); the plain call elsewhere
def estimator_settings(values: dict[str, Any]) -> EstimatorSettings:
    """The estimator settings a full set of parameter values describes."""
    return EstimatorSettings(type=values["estimator.type"], **{
        name: float(values[f"estimator.{name}"]) for name in (
            "wheel_speed_noise_rad_s", "velocity_noise_m_s", "accel_noise_m_s2", "torque_noise_nm",
            "adhesion_force_drift_n", "velocity_drift_m_s", "velocity_delay_s", "gate_sigma", "oscillation_hz",
            "oscillation_drift_n", "innovation_window_s", "drift_boost_max", "start_boost", "start_boost_s",
            "wheel_speed_noise_relative",
            "velocity_noise_relative", "oscillation_boost_power")})


@memoised  # shared across a sweep task's cases (memo.scope); the plain call elsewhere
def supervisor_settings(values: dict[str, Any]) -> SupervisorSettings:
    return SupervisorSettings(enabled=bool(values["supervisor.enabled"]), hand_back=str(values["supervisor.hand_back"]),
                              **{f.name: float(values[f"supervisor.{f.name}"]) for f in fields(SupervisorSettings)
                                 if f.name not in ("enabled", "hand_back")})


@memoised  # shared across a sweep task's cases (memo.scope); the plain call elsewhere
def peak_seeking_settings(values: dict[str, Any]) -> PeakSeekingSettings:
    return PeakSeekingSettings(mode=values["s_d_mode"], **{
        f.name: float(values[f"peak_seeking.{f.name}"]) for f in fields(PeakSeekingSettings) if f.name != "mode"})


def make_supervisor(values: dict[str, Any], settings: tuple | None = None) -> ReadhesionSupervisor:
    """A fresh re-adhesion supervisor (hands s_d on unchanged unless ``supervisor.enabled``), with
    the peak seeker in front of it when ``s_d_mode`` is peak_seeking. ``settings``: the values'
    ``build_settings(values)`` if the caller has it (frozen objects, shared; None builds them)."""
    ps = peak_seeking_settings(values)
    model, gains, limits = build_settings(values) if settings is None else settings
    seeker = PeakSeeker(model, ps) if ps.mode == "peak_seeking" else None
    settings = supervisor_settings(values)
    hand_back = PeakSeeker(model, replace(ps, mode="peak_seeking")) if settings.hand_back == "peak_seeking" else None
    return ReadhesionSupervisor(settings, seeker, hand_back, model=model,
                                torque_max_nm=gains.gamma0 * limits.torque_max_nm)


def make_estimator(values: dict[str, Any], settings: tuple | None = None) -> AxleEstimator:
    """A fresh estimation stage (pass-through when ``estimator.type`` is none) for the values.
    ``settings``: as :func:`make_supervisor`'s."""
    model, _gains, limits = build_settings(values) if settings is None else settings
    settings = estimator_settings(values)
    cls = OscillatorAxleEstimator if settings.type == KALMAN_OSCILLATOR else AxleEstimator
    return cls(model, settings, limits)


@memoised  # shared across a sweep task's cases (memo.scope); the plain call elsewhere
def current_map(values: dict[str, Any]) -> CurrentToTorque:
    """The current-to-torque map a full set of parameter values describes."""
    return CurrentToTorque(
        motor_type=values["motor.type"], torque_constant_nm_a=float(values["motor.torque_constant_nm_a"]),
        pole_pairs=int(values["motor.pole_pairs"]), flux_linkage_wb=float(values["motor.flux_linkage_wb"]),
        inductance_d_h=float(values["motor.inductance_d_h"]), inductance_q_h=float(values["motor.inductance_q_h"]),
        gear_ratio=float(values["motor.gear_ratio"]), gear_efficiency=float(values["motor.gear_efficiency"]))


def law_settings(values: dict[str, Any], name: str | None = None):
    """The settings dataclass of law ``name`` (default: ``values["law"]``) from its parameter
    group (:mod:`railslip_control.laws.registry`): ``Gains`` for the adaptive laws, else the
    baseline's own dataclass, whose fields without a parameter keep their defaults."""
    entry = registry.entry(name or values["law"])
    if entry.adaptive:
        return build_settings(values)[1]
    given = {f.name: float(values[key]) for f in fields(entry.settings_cls)
             if (key := f"{entry.group}.{f.name}") in SPECS}
    return entry.settings_cls(**given)


def make_law(values: dict[str, Any], settings: tuple | None = None):
    """A fresh law instance for a full set of parameter values. ``settings``: as :func:`make_supervisor`'s."""
    model, gains, limits = build_settings(values) if settings is None else settings
    entry = registry.entry(values["law"])
    return entry.cls(model, gains if entry.adaptive else law_settings(values), limits)  # law_settings' own choice


def law_arguments(values: dict[str, Any]) -> tuple:
    """(model, settings, limits) for ``law.retune`` of the law ``values`` name."""
    model, _, limits = build_settings(values)
    return model, law_settings(values), limits


def load_params_file(*paths: str | Path, node: str = CONTROLLER_NODE, namespace: str = "/") -> dict[str, Any]:
    """Read one or more ROS 2 parameter files as rcl does (sections keyed ``/**``, ``/**/node``,
    ``node`` or ``/ns/node``, matched against ``namespace``; nested groups; later files override
    earlier ones, as repeated ``--params-file`` do; a ``base_params_file`` is read first),
    validate the node's parameters and return the full set (defaults filled in)."""
    values = read_params_files(*paths, node=node, namespace=namespace, base_dir=config_dir())
    reasons = validate(values)
    if reasons:
        raise ValueError(f"{', '.join(str(p) for p in paths)}: " + "; ".join(reasons))
    return {**defaults(), **values}


def markdown_table() -> str:
    """The controller's parameter table (docs/parameters.md)."""
    return _markdown_table(CONTROLLER_PARAMETERS)


if __name__ == "__main__":
    print(markdown_table())
