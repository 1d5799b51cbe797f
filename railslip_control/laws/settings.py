# SPDX-License-Identifier: Apache-2.0
"""Gains and limits of the adaptive slip controllers (the paper's K, K_T, K_FT, Gamma, Upsilon,
sigma, beta) and of their discrete-time implementation.

The paper gives no gains. ``config/ep07_<law>.yaml`` holds the ones chosen for the EP07 bogie and
docs/tuning.md says how they were found. Units: 1/s for K, K_T, K_FT, beta; Gamma and Upsilon are
diagonal (positive definite as the theorems require) with units that make theta_f and a
dimensionless.
"""

from __future__ import annotations

from dataclasses import dataclass

from railslip_control.checks import check_positive


@dataclass(frozen=True, slots=True)  # slots: a field read costs ~half a plain dataclass's (class-level
class Gains:  # defaults shadow the instance's fields there); the laws read a dozen fields every step
    """Design parameters of Theorems 1-6.

    Attributes
    ----------
    k : float
        K [1/s] in (16)/(49): bandwidth of the slip (or slip-velocity) error. Larger K shrinks the
        UUB bound eps/K_min; too large excites the torque loop and the sampling.
    k_t : float
        K_T [1/s] in (20), (30), (51), (53): torque-error gain of Theorems 1, 2, 4, 5.
    k_ft : float
        K_FT [1/s] in (37), (55): filtered-torque-error gain of Theorems 3 and 6.
    gamma : tuple[float, float, float]
        diag(Gamma) of (23)/(52): adaptation gains of theta_f = [c_mu, c_f1, c_f2].
    upsilon : tuple[float, float]
        diag(Upsilon) of (32)/(39)/(54)/(56): adaptation gains of a = [a_1, a_2].
    sigma : float
        sigma of the sigma-modification -sigma ||e|| Gamma theta; > 0 keeps theta, a bounded.
    beta : float
        beta [1/s] of the command filter (34), Theorems 3 and 6.
    derivative_filter_rad_s : float
        Bandwidth [rad/s] of the filtered derivative that stands for dT_Nd/dt in Theorems 1, 2,
        4, 5 (same first-order filter as (34): dT_Nd/dt ~ beta_d (T_Nd - y), dy/dt = beta_d
        (T_Nd - y)).
    torque_error_scale_nm : float
        T_ref [N m]: ||e|| in the sigma-modification is computed as sqrt(e_s^2 + (e_T/T_ref)^2)
        so that a dimensionless slip error and a torque error can be added (PAPER_NOTES:
        "Scaling").
    adaptation_reference_speed_m_s : float
        v_ref [m/s]; 0 (default) integrates (23)/(39) as written. When > 0, the slip-tracking laws
        use Gamma (v/v_ref)^2 in place of Gamma: xi_f of (13) scales with 1/v, so the adaptive
        loop's bandwidth (~ sqrt(Gamma) |xi_f|) grows like 1/v as the vehicle slows and the loop
        goes unstable at low speed; the scaling keeps it speed-independent, the same as in the
        slip-velocity laws (48), where xi_f does not carry 1/v. No effect on Theorems 4-6.
    velocity_filter_hz : float
        Cut-off [Hz] of a first-order low-pass on the measured vehicle velocity before slip is
        computed; 0 (default) uses the measurement as it is. The vehicle velocity changes slowly
        (|dv/dt| ~ 3 m/s^2 here), so 20-50 Hz costs ~0.001 of slip on clean data and halves the
        slip error under white velocity noise (docs/results.md, scenario suite).
    filter_rate_margin : float
        rho [-] of the saturation-aware laws (``theorem3_cfb``, ``theorem6_cfb``; beyond the
        paper): the bounded command filter moves no faster than rho times the rate at which the
        lag (5) lets T_N move under the largest command. No effect on the paper's laws.
    command_lowpass_hz : float
        Cut-off [Hz] of a first-order low-pass on the unclipped command T_z (beyond the paper,
        issue 13; 0, the default, is the law as written): bounds the command's high-frequency
        content, where the torque loop's inversion of the lag amplifies measurement noise and the
        drive cannot follow. See AdaptiveSlipController._shape.
    command_filter_pair_rad_s : float
        w [rad/s] (beyond the paper, issue 13; 0, the default, is the first-order filter (34) at
        beta): Theorems 3 and 6 use a critically damped second-order command filter with both poles
        at w, whose rate dz/dt is a filter state (torque_loops.SecondOrderCommandFilter).
    command_filter_damping : float
        zeta [-] of that filter, in (0, 1].
    k_reference_speed_m_s : float
        v_K [m/s] (beyond the paper, issue 13; 0, the default, is K as written): below v_K the
        outer loop uses K (v_K/|v|)^2, at most 4 K. The open-loop slip dynamics past the peak have a
        pole ~R^2 N dmu/ds/(J v) that grows as the vehicle slows, so a K low enough for sensor noise
        at speed is too low for a start at low speed (braking from 6 m/s loses the slip with K = 150).
    harmonic_hz : float
        f_h [Hz] (beyond the paper, issue 13; 0, the default, is the law as written): c_mu gets a
        harmonic c_mu + theta_h,c cos(2 pi f_h t) + theta_h,s sin(2 pi f_h t), adapted like c_mu, so
        that a normal-force oscillation of known frequency (the bogie's bounce, N(t) of Sec. 3) is
        cancelled by feedforward instead of by loop gain (which also amplifies sensor noise).
    gamma_harmonic : float
        Gamma_h, the adaptation gain of the two harmonic coefficients (units of Gamma's c_mu entry).
    harmonic_phase_lead_rad : float
        phi_h [rad]: lead of the harmonic regressor, the phase by which the closed loop's slip
        error lags a torque injection at f_h (|error| < 90 deg keeps the adaptation convergent).
    tau0_s : float
        tau_0 [s], nominal torque-generation time constant of (5)/(27).
    gamma0 : float
        gamma_0 [-], nominal torque-generation gain of (5)/(27).
    """

    k: float = 400.0
    k_t: float = 1000.0
    k_ft: float = 1000.0
    gamma: tuple[float, float, float] = (30.0, 3.0, 3.0)
    upsilon: tuple[float, float] = (1e-8, 1e-8)
    sigma: float = 0.1
    beta: float = 1000.0
    derivative_filter_rad_s: float = 1000.0
    torque_error_scale_nm: float = 1000.0
    adaptation_reference_speed_m_s: float = 0.0
    velocity_filter_hz: float = 0.0
    filter_rate_margin: float = 0.7
    command_lowpass_hz: float = 0.0
    command_filter_pair_rad_s: float = 0.0
    command_filter_damping: float = 1.0
    k_reference_speed_m_s: float = 0.0
    harmonic_hz: float = 0.0
    gamma_harmonic: float = 1.0
    harmonic_phase_lead_rad: float = 1.4
    tau0_s: float = 0.2
    gamma0: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "gamma", tuple(float(g) for g in self.gamma))
        object.__setattr__(self, "upsilon", tuple(float(u) for u in self.upsilon))
        if len(self.gamma) != 3 or len(self.upsilon) != 2:
            raise ValueError("Gains.gamma needs 3 entries (c_mu, c_f1, c_f2), upsilon 2 (a_1, a_2)")
        check_positive(
            self,
            ("k", "k_t", "k_ft", "gamma", "upsilon", "beta", "derivative_filter_rad_s",
             "torque_error_scale_nm", "tau0_s", "gamma0", "filter_rate_margin", "command_filter_damping"),
        )
        if self.command_filter_damping > 1.0:
            raise ValueError(f"Gains.command_filter_damping must be in (0, 1], got {self.command_filter_damping}")
        check_positive(self, ("sigma", "adaptation_reference_speed_m_s", "velocity_filter_hz", "command_lowpass_hz",
                              "command_filter_pair_rad_s", "harmonic_hz", "gamma_harmonic", "k_reference_speed_m_s"),
                       allow_zero=True)

    @property
    def p1(self) -> float:
        """p_1 = 1/tau_0 [1/s], eq. (27)."""
        return 1.0 / self.tau0_s

    @property
    def p2(self) -> float:
        """p_2 = gamma_0/tau_0 [1/s], eq. (27)."""
        return self.gamma0 / self.tau0_s


@dataclass(frozen=True)
class Limits:
    """Where and how hard the controller may act.

    Attributes
    ----------
    torque_max_nm : float
        |T_z| <= torque_max_nm [N m]; while the command is clipped the adaptation is frozen.
    v_min_m_s, v_max_m_s : float
        The band 0 < v_min < |v| < v_max of Sec. 2.2 [m/s]. Outside it slip is not defined
        (or the design speed is exceeded) and the controller falls back to a guard torque.
    guard_torque_nm : float
        |T_z| target [N m] outside the band, signed as s_d (traction +, braking -); 0 means
        "no torque where slip cannot be controlled".
    torque_ramp_nm_s : float
        Rate [N m/s] at which the command moves to the guard torque (or to 0 on invalid input).
    handover_speed_m_s : float
        Braking (s_d < 0) below this |v| [m/s]: the command's magnitude tapers linearly in |v|
        from its value at the handover speed to ``holding_torque_nm`` at v_min, as a wheel-slide
        protection hands over to the friction brake; below v_min the guard holds
        ``holding_torque_nm``. 0 disables the taper. Beyond the paper (issue 14).
    holding_torque_nm : float
        |braking torque| [N m] held below v_min while braking (signed against the motion).
    lock_slip : float
        Braking: when the wheel turns slower than (1 - lock_slip) |v| / R (slip below -lock_slip)
        the command is replaced by a counter-torque that brings T_N back towards 0 (never past
        it), so the wheel never turns against the direction of travel. 0 disables it.
    command_play_nm : float
        w [N m] of a play (backlash) operator on the unclipped command of every law (beyond the
        paper, issue 13; 0, the default, is the law as written): the command moves only once the
        law's output leaves [T_z - w/2, T_z + w/2], so sample-to-sample moves smaller than w
        (measurement noise amplified by the loops) do not reach the drive. See SlipLaw._play.
    command_play_noise_gain : float
        c [-]: 0 (default) keeps the play's width at command_play_nm; > 0 makes it
        min(command_play_nm, c m), m the running mean of the command's |second difference| (its
        noise; ~0 on a smooth command), so there is no play without noise.
    drive_lag_s : float
        The drive's torque lag tau [s] of (5) the braking safety plans with: it predicts the wheel
        speed over the time the counter-torque needs to undo the braking torque through that lag,
        tau ln(1 + |T_N| / torque_max_nm). Set it to the drive's lag or above (a longer one acts
        earlier). Beyond the paper (issue 14).
    lock_adhesion_fraction : float
        The fraction of the torque the rail carries now that the braking safety counts on while a
        wheel locks (the adhesion curve's value at a locked wheel over its present value: for
        (59) with kappa = 2, 2 s_max/(1 + s_max^2) of the peak, 0.12-0.19 for s_max 0.06-0.096).
        0 assumes a rail that carries nothing (safe on any rail, brakes less at low speed).
    brake_envelope : bool
        Braking: limit a braking command so that the counter-torque can always stop a sliding
        wheel's fall before it turns backwards (and apply it when it could not). For laws that
        push past the adhesion peak (the baselines, the torque-input laws on a lagged drive); it
        limits the braking torque at low speed on a slow drive. Beyond the paper (issue 14).
    """

    torque_max_nm: float = 80_000.0
    v_min_m_s: float = 1.0
    v_max_m_s: float = 60.0
    guard_torque_nm: float = 0.0
    torque_ramp_nm_s: float = 100_000.0
    handover_speed_m_s: float = 2.5
    holding_torque_nm: float = 0.0
    lock_slip: float = 0.5
    command_play_nm: float = 0.0
    command_play_noise_gain: float = 0.0
    drive_lag_s: float = 0.3
    lock_adhesion_fraction: float = 0.15
    brake_envelope: bool = False

    def __post_init__(self) -> None:
        check_positive(self, ("torque_max_nm", "v_min_m_s", "v_max_m_s", "torque_ramp_nm_s"))
        check_positive(self, ("guard_torque_nm", "handover_speed_m_s", "holding_torque_nm", "lock_slip",
                              "command_play_nm", "command_play_noise_gain", "drive_lag_s", "lock_adhesion_fraction"),
                       allow_zero=True)
        if self.lock_adhesion_fraction > 1.0:
            raise ValueError("Limits.lock_adhesion_fraction must be <= 1")
        if self.lock_slip >= 1.0:
            raise ValueError("Limits.lock_slip must be < 1 (1 is a locked wheel)")
        if self.holding_torque_nm > self.torque_max_nm:
            raise ValueError("Limits.holding_torque_nm must not exceed torque_max_nm")
        if self.v_max_m_s <= self.v_min_m_s:
            raise ValueError(f"Limits: v_max_m_s ({self.v_max_m_s}) must exceed v_min_m_s ({self.v_min_m_s})")
        if self.guard_torque_nm > self.torque_max_nm:
            raise ValueError("Limits.guard_torque_nm must not exceed torque_max_nm")
