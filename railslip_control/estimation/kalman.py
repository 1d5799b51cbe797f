# SPDX-License-Identifier: Apache-2.0
"""A Kalman filter on the axle and vehicle dynamics, between the sensors and the slip laws.

Beyond the paper: the paper feeds the measured omega, v (and dv/dt) straight into the laws and
says only that "moderate noise" on v gave similar results. Measured here (docs/estimation.md), 0.2 %
white noise on omega and v already puts the Theorem 3 command at its limit on most steps: the
laws multiply the slip error by (J v/R) K and then by tau_0 K_FT. This stage hands the laws
filtered signals instead.

Model (the controller's nominal model (8), with the adhesion force left free)::

    J domega/dt = T_N - R F - T_f0(omega)              (1)
    M dv/dt     = F - F_f0(v)                          (2)
    dF/dt       = w_F                                  F = mu N: a random walk, no adhesion curve

State x = [omega (rad/s), v (m/s), F (N)]; input T_N (the motor torque from the measured current,
trapezoid over the sample); measurements omega, v (optionally read ``velocity_delay_s`` late:
v_meas = v - delay dv/dt), and dv/dt when given. The adhesion force F is estimated from the wheel's
torque balance, so no adhesion curve (and none of its ~20 % error) enters the filter; the normal-
force oscillation and the friction/resistance errors are what w_F and the velocity drift absorb.

Discretisation: mean by forward Euler over dt (the model's time constants J/b_T0, M/F_f0' are
seconds to hours against dt of 50 us-1 ms); covariance P <- Phi P Phi^T + Q with Phi = I + dt A,
A the Jacobian at the estimate, and Q = diag((dt sigma_T/J)^2, q_v dt, q_F dt). Measurements are
applied one at a time (scalar updates; they are independent); an innovation larger than
``gate_sigma`` standard deviations is rejected as an outlier, unless ``GATE_RELEASE`` readings in
a row were rejected (then the filter has lost the signal, not the reverse, and takes it again).

Outputs, after each step (attributes): omega_rad_s, v_m_s, accel_m_s2 = dv/dt of (2) at the
estimate, slip = (omega R - v)/v, slip_rate_1_s = (R domega/dt - (1 + s) dv/dt)/v, and
adhesion_force_n = F. The pass-through (``estimator.type = none``) hands on the readings, the given
acceleration, the raw slip and its backward difference (outside the band and in
pass-through, slip is formed with max(|v|, v_min) in the denominator, so it stays finite).

Resets: the filter (re)starts at the readings (F from the torque balance with domega/dt = 0,
P0 = diag(r_omega^2, r_v^2, (N_0 mu_0,max)^2)) whenever it enters the velocity band, and the
caller resets it on every guard (stale input, watchdog, disabled). A step with a non-finite input
or a band violation hands on the readings unfiltered and leaves the filter reset; a step whose
result is not finite (only possible from absurd inputs, ~1e150) restarts it at the readings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from railslip_control.checks import check_positive
from railslip_control.laws.settings import Limits
from railslip_control.models.nominal_models import NominalModel

PASS_THROUGH = "none"
KALMAN = "kalman"
KALMAN_OSCILLATOR = "kalman_oscillator"
ESTIMATOR_TYPES = (PASS_THROUGH, KALMAN, KALMAN_OSCILLATOR)
GATE_RELEASE = 25  # readings in a row rejected by the gate before the filter takes them again

# estimator status (controller_state.est_status)
EST_RESET = 0.0
EST_RUNNING = 1.0
EST_PASS_THROUGH = 2.0


@dataclass(frozen=True)
class EstimatorSettings:
    """Noise settings in the units of the inputs (standard deviations per reading) and of the
    model errors (intensities of white noise). See the module docstring for the model.

    Attributes
    ----------
    type : str
        "kalman", "kalman_oscillator" (:class:`OscillatorAxleEstimator`: the adhesion force with a
        normal-force oscillation at ``oscillation_hz``) or "none" (pass-through: the laws get the
        readings, as in the paper).
    wheel_speed_noise_rad_s : float
        Std of the wheel-speed reading [rad/s] (r_omega).
    velocity_noise_m_s : float
        Std of the vehicle-velocity reading [m/s] (r_v).
    accel_noise_m_s2 : float
        Std of the acceleration reading [m/s^2]; 0: acceleration not fused even when given.
    torque_noise_nm : float
        Std of the error of T_N from the current map, per reading [N m] (process noise on omega).
    adhesion_force_drift_n : float
        Intensity sqrt(q_F) [N/sqrt(s)] of the random walk of F: larger follows adhesion changes
        (and N(t)) faster and filters omega less.
    velocity_drift_m_s : float
        Intensity sqrt(q_v) [m/s/sqrt(s)] of the unmodelled acceleration (resistance error).
    velocity_delay_s : float
        Known transport delay of the velocity reading [s] (0: none).
    gate_sigma : float
        Reject an innovation beyond this many standard deviations (0: no gate).
    oscillation_hz : float
        "kalman_oscillator" only: the known frequency [Hz] of the normal-force oscillation.
    oscillation_drift_n : float
        "kalman_oscillator" only: intensity [N/sqrt(s)] of the random walk of the oscillation's two
        states (adhesion_force_drift_n is then that of its mean F_0).
    innovation_window_s : float
        "kalman_oscillator" only: time constant [s] of the running mean rho of the wheel-speed
        reading's normalised innovation nu^2/S; 0: off (the force drift is fixed, as before).
        On, the drift of F_0 is ``adhesion_force_drift_n * min(drift_boost_max, max(1, rho))``:
        consistent innovations (rho ~ 1) leave it, a force change the model does not predict
        (innovations k times too large) raises it k-fold for as long as it lasts.
    drift_boost_max : float
        "kalman_oscillator" only: the largest factor of that boost (>= 1).
    start_boost : float
        "kalman_oscillator" only: after each (re)start the F_0 drift is also at least
        ``adhesion_force_drift_n * start_boost * exp(-t/start_boost_s)`` (t since the start): the
        law is pulling the slip to s_d then and the force moves with it. 1 (default): off.
    start_boost_s : float
        "kalman_oscillator" only: the time constant [s] of that start-up boost.
    wheel_speed_noise_relative : float
        "kalman_oscillator" only: std of the wheel-speed reading relative to |omega| [-]; the
        reading's variance is then r_omega^2 + (this |omega|)^2 (a noise of 0.2 % of the reading).
    velocity_noise_relative : float
        "kalman_oscillator" only: the same for the velocity reading, r_v^2 + (this |v|)^2.
    oscillation_boost_power : float
        "kalman_oscillator" only: the innovation boost b = min(drift_boost_max, max(1, rho)) (see
        ``innovation_window_s``) raises the oscillation's drift too, to ``oscillation_drift_n * b**p``
        with p this power; 0 (default): off, the oscillation's drift is fixed (as before). Lets the
        oscillation's drift be small (filters omega more at the loop's 17-60 Hz) while a bounce at
        another frequency than ``oscillation_hz`` (innovations too large) is still followed.
    """

    type: str = PASS_THROUGH
    wheel_speed_noise_rad_s: float = 0.035
    velocity_noise_m_s: float = 0.02
    accel_noise_m_s2: float = 0.0
    torque_noise_nm: float = 200.0
    adhesion_force_drift_n: float = 2e4
    velocity_drift_m_s: float = 0.05
    velocity_delay_s: float = 0.0
    gate_sigma: float = 6.0
    oscillation_hz: float = 2.0
    oscillation_drift_n: float = 300.0
    innovation_window_s: float = 0.0
    drift_boost_max: float = 30.0
    start_boost: float = 1.0
    start_boost_s: float = 0.3
    wheel_speed_noise_relative: float = 0.0
    velocity_noise_relative: float = 0.0
    oscillation_boost_power: float = 0.0

    def __post_init__(self) -> None:
        if self.type not in ESTIMATOR_TYPES:
            raise ValueError(f"EstimatorSettings.type must be one of {ESTIMATOR_TYPES}, got {self.type!r}")
        check_positive(self, ("wheel_speed_noise_rad_s", "velocity_noise_m_s", "torque_noise_nm",
                              "adhesion_force_drift_n", "velocity_drift_m_s", "oscillation_hz",
                              "oscillation_drift_n"))
        check_positive(self, ("accel_noise_m_s2", "velocity_delay_s", "gate_sigma", "innovation_window_s",
                              "wheel_speed_noise_relative", "velocity_noise_relative",
                              "oscillation_boost_power"),
                       allow_zero=True)
        for name in ("drift_boost_max", "start_boost"):
            if not getattr(self, name) >= 1.0:
                raise ValueError(f"EstimatorSettings.{name} must be >= 1, got {getattr(self, name)}")
        check_positive(self, ("start_boost_s",))


class AxleEstimator:
    """The estimation stage: ``step(omega, v, accel, torque, dt) -> (omega, v, dv/dt)`` for the law.

    ``accel_m_s2`` is NaN when no acceleration is given. After each step the attributes of the
    module docstring hold the estimate; :meth:`reset` forgets it (guards, re-entering the band).
    """

    def __init__(self, model: NominalModel, settings: EstimatorSettings, limits: Limits) -> None:
        self.model, self.settings, self.limits = model, settings, limits
        self.passthrough = settings.type == PASS_THROUGH
        self.resets = 0
        self.rejected = 0
        self.reset()

    @property
    def force_prior_n(self) -> float:
        """The std of the adhesion force's prior at a (re)start: the model's largest force [N]. From the model
        in force (a live update assigns a new one and keeps the state), not the one the stage was built with."""
        model = self.model
        return model.n0 * max(abs(model.mu0(s)) for s in (0.02, 0.05, 0.1, 0.2, 0.3))

    def reset(self) -> None:
        self.running = False
        self.status = EST_RESET
        self.omega_rad_s = self.v_m_s = self.accel_m_s2 = math.nan
        self.slip = self.slip_rate_1_s = self.adhesion_force_n = math.nan
        self._torque_prev = math.nan
        self._rejects = [0, 0, 0]

    # -- the step -----------------------------------------------------------------------------
    def step(self, omega_rad_s: float, v_m_s: float, accel_m_s2: float, torque_nm: float,
             dt_s: float) -> tuple[float, float, float]:
        ok = (math.isfinite(omega_rad_s) and math.isfinite(v_m_s) and math.isfinite(torque_nm)
              and math.isfinite(dt_s) and dt_s > 0.0
              and self.limits.v_min_m_s < abs(v_m_s) < self.limits.v_max_m_s)
        if not ok:
            return self._hand_on(omega_rad_s, v_m_s, accel_m_s2, dt_s, reset=True)
        if self.passthrough:
            return self._hand_on(omega_rad_s, v_m_s, accel_m_s2, dt_s, reset=False)
        if not self.running:
            self._start(omega_rad_s, v_m_s, torque_nm)
        else:
            self._predict(torque_nm, dt_s)
            self._correct(omega_rad_s, v_m_s, accel_m_s2)
            self.status = EST_RUNNING
            if not self._healthy():  # left the band the readings are in, or overflowed: restart
                self._start(omega_rad_s, v_m_s, torque_nm)
        self._torque_prev = torque_nm
        self._outputs(torque_nm)
        if not (math.isfinite(self.slip_rate_1_s) and math.isfinite(self.accel_m_s2)):
            self._start(omega_rad_s, v_m_s, torque_nm)
            self._outputs(torque_nm)
        return self.omega_rad_s, self.v_m_s, self.accel_m_s2

    def _healthy(self) -> bool:
        values = (self.w, self.v, self.f, self.p11, self.p12, self.p13, self.p22, self.p23, self.p33)
        return (all(math.isfinite(x) for x in values) and self.p11 > 0.0 and self.p22 > 0.0
                and self.p33 > 0.0 and abs(self.v) > 0.5 * self.limits.v_min_m_s)

    def _hand_on(self, omega, v, accel, dt_s, reset: bool):
        """The readings unfiltered (pass-through, or a step the filter must not act on)."""
        r = self.model.wheel_radius_m
        s_prev = self.slip
        if reset:
            self.running = False
            self._torque_prev = math.nan
        self.status = EST_PASS_THROUGH if self.passthrough and not reset else EST_RESET
        self.omega_rad_s, self.v_m_s = omega, v
        self.accel_m_s2 = accel if math.isfinite(accel) else 0.0
        self.adhesion_force_n = math.nan
        if math.isfinite(v) and math.isfinite(omega):  # below the band: v_min stands in for |v|
            den = v if abs(v) >= self.limits.v_min_m_s else math.copysign(self.limits.v_min_m_s, v)
            self.slip = (omega * r - v) / den
        else:
            self.slip = math.nan
        if math.isfinite(s_prev) and math.isfinite(self.slip) and dt_s > 0.0 and not reset:
            self.slip_rate_1_s = (self.slip - s_prev) / dt_s
        else:
            self.slip_rate_1_s = 0.0 if math.isfinite(self.slip) else math.nan
        return self.omega_rad_s, self.v_m_s, self.accel_m_s2

    def _start(self, omega: float, v: float, torque_nm: float) -> None:
        m, st = self.model, self.settings
        self.w, self.v = omega, v
        self.f = (torque_nm - m.friction_torque0(omega)) / m.wheel_radius_m
        self.p11, self.p12, self.p13 = st.wheel_speed_noise_rad_s ** 2, 0.0, 0.0
        self.p22, self.p23 = st.velocity_noise_m_s ** 2, 0.0
        self.p33 = self.force_prior_n ** 2
        self._rejects = [0, 0, 0]
        self.running = True
        self.status = EST_RESET
        self.resets += 1

    def _predict(self, torque_nm: float, h: float) -> None:
        m, st = self.model, self.settings
        r, j, mass = m.wheel_radius_m, m.wheel_inertia_kg_m2, m.mass_kg
        t_in = 0.5 * (torque_nm + self._torque_prev) if math.isfinite(self._torque_prev) else torque_nm
        w, v, f = self.w, self.v, self.f
        self.w = w + h * (t_in - r * f - m.friction_torque0(w)) / j
        self.v = v + h * (f - m.resistance_force0(v)) / mass
        # Phi = I + h A; A = [[-b/J, 0, -R/J], [0, -F_f0'(v)/M, 1/M], [0, 0, 0]]
        f11 = 1.0 - h * m.friction_coeff_nm_s_rad / j
        f13 = -h * r / j
        f22 = 1.0 - h * (m.resistance_linear_n_s_m + 2.0 * m.resistance_quadratic_n_s2_m2 * abs(v)) / mass
        f23 = h / mass
        p11, p12, p13, p22, p23, p33 = self.p11, self.p12, self.p13, self.p22, self.p23, self.p33
        a11 = f11 * p11 + f13 * p13
        a12 = f11 * p12 + f13 * p23
        a13 = f11 * p13 + f13 * p33
        b22 = f22 * p22 + f23 * p23
        b23 = f22 * p23 + f23 * p33
        q_w = h * st.torque_noise_nm / j
        self.p11 = a11 * f11 + a13 * f13 + q_w * q_w
        self.p12 = a12 * f22 + a13 * f23
        self.p13 = a13
        self.p22 = b22 * f22 + b23 * f23 + st.velocity_drift_m_s ** 2 * h
        self.p23 = b23
        self.p33 = p33 + st.adhesion_force_drift_n ** 2 * h

    def _gated(self, channel: int, innovation: float, s: float) -> bool:
        """The innovation gate: True (reading rejected, counted) when the innovation is beyond
        gate_sigma standard deviations of its variance ``s``, unless ``channel`` has been rejected
        GATE_RELEASE times in a row (then the filter takes it again: a real step, not an outlier)."""
        gate = self.settings.gate_sigma
        if gate > 0.0 and innovation * innovation > gate * gate * s:
            if self._rejects[channel] < GATE_RELEASE:
                self._rejects[channel] += 1
                self.rejected += 1
                return True
        self._rejects[channel] = 0
        return False

    def _update(self, channel: int, innovation: float, h1: float, h2: float, h3: float, r_var: float) -> None:
        """Scalar measurement update with row H = [h1, h2, h3] and noise variance r_var."""
        p11, p12, p13, p22, p23, p33 = self.p11, self.p12, self.p13, self.p22, self.p23, self.p33
        ph1 = p11 * h1 + p12 * h2 + p13 * h3
        ph2 = p12 * h1 + p22 * h2 + p23 * h3
        ph3 = p13 * h1 + p23 * h2 + p33 * h3
        s = h1 * ph1 + h2 * ph2 + h3 * ph3 + r_var
        if self._gated(channel, innovation, s):
            return
        k1, k2, k3 = ph1 / s, ph2 / s, ph3 / s
        self.w += k1 * innovation
        self.v += k2 * innovation
        self.f += k3 * innovation
        self.p11 = p11 - k1 * ph1
        self.p12 = p12 - k1 * ph2
        self.p13 = p13 - k1 * ph3
        self.p22 = p22 - k2 * ph2
        self.p23 = p23 - k2 * ph3
        self.p33 = p33 - k3 * ph3

    def _correct(self, omega: float, v_meas: float, accel: float) -> None:
        m, st = self.model, self.settings
        mass = m.mass_kg
        self._update(0, omega - self.w, 1.0, 0.0, 0.0, st.wheel_speed_noise_rad_s ** 2)
        d = -(m.resistance_linear_n_s_m + 2.0 * m.resistance_quadratic_n_s2_m2 * abs(self.v)) / mass
        delay = st.velocity_delay_s
        if delay > 0.0:  # v_meas = v(t - delay) ~ v - delay dv/dt
            predicted = self.v - delay * (self.f - m.resistance_force0(self.v)) / mass
            self._update(1, v_meas - predicted, 0.0, 1.0 - delay * d, -delay / mass, st.velocity_noise_m_s ** 2)
        else:
            self._update(1, v_meas - self.v, 0.0, 1.0, 0.0, st.velocity_noise_m_s ** 2)
        if st.accel_noise_m_s2 > 0.0 and math.isfinite(accel):
            predicted = (self.f - m.resistance_force0(self.v)) / mass
            self._update(2, accel - predicted, 0.0, d, 1.0 / mass, st.accel_noise_m_s2 ** 2)

    def _outputs(self, torque_nm: float) -> None:
        m = self.model
        r = m.wheel_radius_m
        w, v, f = self.w, self.v, self.f
        self.omega_rad_s, self.v_m_s, self.adhesion_force_n = w, v, f
        w_rate = (torque_nm - r * f - m.friction_torque0(w)) / m.wheel_inertia_kg_m2
        v_rate = (f - m.resistance_force0(v)) / m.mass_kg
        s = (w * r - v) / v
        self.accel_m_s2 = v_rate
        self.slip = s
        self.slip_rate_1_s = (r * w_rate - (1.0 + s) * v_rate) / v

    def state(self) -> tuple[float, ...]:
        """(omega, v, dv/dt, slip, slip rate, F, status) for controller_state."""
        return (self.omega_rad_s, self.v_m_s, self.accel_m_s2, self.slip, self.slip_rate_1_s,
                self.adhesion_force_n, self.status)



class OscillatorAxleEstimator(AxleEstimator):
    """The filter of :class:`AxleEstimator` with a normal-force oscillation in the force model.

    Beyond the paper (issue 13). State x = [omega, v, F_0, F_c, F_s]; the adhesion force is
    F = F_0 + F_c, with F_0 a random walk (``adhesion_force_drift_n``) and [F_c, F_s] a harmonic
    oscillator at the known frequency f_N = ``oscillation_hz`` (exact rotation by 2 pi f_N dt per
    sample) driven by white noise (``oscillation_drift_n``)::

        J domega/dt = T_N - R (F_0 + F_c) - T_f0(omega)
        M dv/dt     = F_0 + F_c - F_f0(v)
        dF_0/dt = w_0,   d[F_c, F_s]/dt = 2 pi f_N [-F_s, F_c] + w_osc

    Assumes what the plant of Sec. 3 has, N(t) = N_0 (1 + a sin(2 pi f_N t)), with f_N known (a
    bogie's bounce mode; the plant's f_N is our choice, the paper gives none); amplitude and phase
    are estimated. A force that follows the oscillation needs a smaller random walk on F_0 than
    :class:`AxleEstimator` needs on F, so omega is filtered more. Everything else (readings, delay,
    acceleration, gate, resets, outputs with F = F_0 + F_c) as in :class:`AxleEstimator`. The
    covariance is symmetric: its 15 upper-triangle entries are kept (``cov`` gives the 5 x 5) and
    propagated with the sparse Phi written out.
    """

    def _start(self, omega: float, v: float, torque_nm: float) -> None:
        m, st = self.model, self.settings
        f = (torque_nm - m.friction_torque0(omega)) / m.wheel_radius_m
        self.x = [omega, v, f, 0.0, 0.0]
        osc = (0.1 * self.force_prior_n) ** 2
        diag = (st.wheel_speed_noise_rad_s ** 2 + (st.wheel_speed_noise_relative * omega) ** 2,
                st.velocity_noise_m_s ** 2 + (st.velocity_noise_relative * v) ** 2, self.force_prior_n ** 2, osc, osc)
        # upper triangle, row by row: p00 p01 p02 p03 p04 p11 p12 p13 p14 p22 p23 p24 p33 p34 p44
        self._p = (diag[0], 0.0, 0.0, 0.0, 0.0, diag[1], 0.0, 0.0, 0.0, diag[2], 0.0, 0.0, diag[3], 0.0, diag[4])
        w_n = 2.0 * math.pi * st.oscillation_hz
        self._rotation_dt = -1.0
        self._w_n = w_n
        self.age_s = 0.0  # time since this (re)start [s] (start-up boost)
        self.innovation_ratio = 1.0  # rho: running mean of nu^2/S of the wheel-speed reading
        self.drift_boost = 1.0
        self.w, self.v, self.f = omega, v, f
        self._rejects = [0, 0, 0]
        self.running = True
        self.status = EST_RESET
        self.resets += 1

    def _healthy(self) -> bool:
        x, p = self.x, self._p
        # a NaN or inf anywhere makes the sum non-finite (a finite sum that overflows only restarts it)
        return (math.isfinite(sum(x)) and math.isfinite(sum(p))
                and p[0] > 0.0 and p[5] > 0.0 and p[9] > 0.0 and abs(x[1]) > 0.5 * self.limits.v_min_m_s)

    @property
    def cov(self) -> list[list[float]]:
        """The covariance as a 5 x 5 list (from the 15 kept entries)."""
        p00, p01, p02, p03, p04, p11, p12, p13, p14, p22, p23, p24, p33, p34, p44 = self._p
        return [[p00, p01, p02, p03, p04], [p01, p11, p12, p13, p14], [p02, p12, p22, p23, p24],
                [p03, p13, p23, p33, p34], [p04, p14, p24, p34, p44]]

    def _predict(self, torque_nm: float, h: float) -> None:
        m, st = self.model, self.settings
        r, j, mass = m.wheel_radius_m, m.wheel_inertia_kg_m2, m.mass_kg
        t_in = 0.5 * (torque_nm + self._torque_prev) if math.isfinite(self._torque_prev) else torque_nm
        w, v, f0, fc, fs = self.x
        self._dt_s = h
        force = f0 + fc
        if h != self._rotation_dt:
            self._rotation_dt = h
            self._cos, self._sin = math.cos(self._w_n * h), math.sin(self._w_n * h)
        c, sn = self._cos, self._sin
        self.x = [w + h * (t_in - r * force - m.friction_torque0(w)) / j, v + h * (force - m.resistance_force0(v)) / mass,
                  f0, c * fc - sn * fs, sn * fc + c * fs]
        f11 = 1.0 - h * m.friction_coeff_nm_s_rad / j
        f13 = -h * r / j
        f22 = 1.0 - h * (m.resistance_linear_n_s_m + 2.0 * m.resistance_quadratic_n_s2_m2 * abs(v)) / mass
        f23 = h / mass
        q_w = h * st.torque_noise_nm / j
        boost = self.drift_boost
        if st.start_boost > 1.0:  # the start-up boost (EstimatorSettings.start_boost)
            self.age_s += h
            boost = max(boost, st.start_boost * math.exp(-self.age_s / st.start_boost_s))
        drift = st.adhesion_force_drift_n * boost
        q_osc = st.oscillation_drift_n ** 2 * h
        if st.oscillation_boost_power > 0.0 and self.drift_boost > 1.0:  # EstimatorSettings.oscillation_boost_power
            q_osc *= self.drift_boost ** (2.0 * st.oscillation_boost_power)
        p00, p01, p02, p03, p04, p11, p12, p13, p14, p22, p23, p24, p33, p34, p44 = self._p
        # B = P Phi^T (the entries Phi B needs), then the upper triangle of Phi B + Q
        s0, s1, s2, s3 = p02 + p03, p12 + p13, p22 + p23, p23 + p33
        b00, b01, b03, b04 = f11 * p00 + f13 * s0, f22 * p01 + f23 * s0, c * p03 - sn * p04, sn * p03 + c * p04
        b11, b13, b14 = f22 * p11 + f23 * s1, c * p13 - sn * p14, sn * p13 + c * p14
        b20, b21, b23, b24 = f11 * p02 + f13 * s2, f22 * p12 + f23 * s2, c * p23 - sn * p24, sn * p23 + c * p24
        b30, b31, b33, b34 = f11 * p03 + f13 * s3, f22 * p13 + f23 * s3, c * p33 - sn * p34, sn * p33 + c * p34
        b43, b44 = c * p34 - sn * p44, sn * p34 + c * p44
        self._p = (f11 * b00 + f13 * (b20 + b30) + q_w * q_w, f11 * b01 + f13 * (b21 + b31),
                   f11 * p02 + f13 * (p22 + p23), f11 * b03 + f13 * (b23 + b33), f11 * b04 + f13 * (b24 + b34),
                   f22 * b11 + f23 * (b21 + b31) + st.velocity_drift_m_s ** 2 * h, f22 * p12 + f23 * (p22 + p23),
                   f22 * b13 + f23 * (b23 + b33), f22 * b14 + f23 * (b24 + b34),
                   p22 + drift * drift * h, b23, b24,
                   c * b33 - sn * b43 + q_osc, c * b34 - sn * b44, sn * b34 + c * b44 + q_osc)

    def _update_row(self, channel: int, innovation: float, row, r_var: float) -> None:
        """Scalar measurement update with row H (5 entries, or an int i for the unit row e_i) and
        noise variance r_var: P <- P - (P H^T)(P H^T)^T / s on the 15 kept entries."""
        p00, p01, p02, p03, p04, p11, p12, p13, p14, p22, p23, p24, p33, p34, p44 = self._p
        rows = ((p00, p01, p02, p03, p04), (p01, p11, p12, p13, p14), (p02, p12, p22, p23, p24),
                (p03, p13, p23, p33, p34), (p04, p14, p24, p34, p44))
        if isinstance(row, int):  # H = the unit row e_row: P H is a column of P
            h0, h1, h2, h3, h4 = ph = rows[row]
            s = ph[row] + r_var
        else:
            ph = tuple(q[0] * row[0] + q[1] * row[1] + q[2] * row[2] + q[3] * row[3] + q[4] * row[4] for q in rows)
            h0, h1, h2, h3, h4 = ph
            s = row[0] * h0 + row[1] * h1 + row[2] * h2 + row[3] * h3 + row[4] * h4 + r_var
        if self._gated(channel, innovation, s):
            return
        g = innovation / s
        x = self.x
        self.x = [x[0] + g * h0, x[1] + g * h1, x[2] + g * h2, x[3] + g * h3, x[4] + g * h4]
        k0, k1, k2, k3, k4 = h0 / s, h1 / s, h2 / s, h3 / s, h4 / s
        self._p = (p00 - k0 * h0, p01 - k0 * h1, p02 - k0 * h2, p03 - k0 * h3, p04 - k0 * h4,
                   p11 - k1 * h1, p12 - k1 * h2, p13 - k1 * h3, p14 - k1 * h4,
                   p22 - k2 * h2, p23 - k2 * h3, p24 - k2 * h4, p33 - k3 * h3, p34 - k3 * h4, p44 - k4 * h4)

    def _correct(self, omega: float, v_meas: float, accel: float) -> None:
        m, st = self.model, self.settings
        mass = m.mass_kg
        x = self.x
        r_w = st.wheel_speed_noise_rad_s ** 2 + (st.wheel_speed_noise_relative * x[0]) ** 2
        r_v = st.velocity_noise_m_s ** 2 + (st.velocity_noise_relative * x[1]) ** 2
        innovation = omega - x[0]
        if st.innovation_window_s > 0.0:  # the drift boost (EstimatorSettings.innovation_window_s)
            ratio = innovation * innovation / (self._p[0] + r_w)
            rho = self.innovation_ratio + min(1.0, self._dt_s / st.innovation_window_s) * (ratio - self.innovation_ratio)
            self.innovation_ratio = rho
            self.drift_boost = min(st.drift_boost_max, max(1.0, rho))
        self._update_row(0, innovation, 0, r_w)
        x = self.x
        d = -(m.resistance_linear_n_s_m + 2.0 * m.resistance_quadratic_n_s2_m2 * abs(x[1])) / mass
        delay = st.velocity_delay_s
        if delay > 0.0:  # v_meas = v(t - delay) ~ v - delay dv/dt
            predicted = x[1] - delay * (x[2] + x[3] - m.resistance_force0(x[1])) / mass
            self._update_row(1, v_meas - predicted, (0.0, 1.0 - delay * d, -delay / mass, -delay / mass, 0.0),
                             r_v)
        else:
            self._update_row(1, v_meas - x[1], 1, r_v)
        if st.accel_noise_m_s2 > 0.0 and math.isfinite(accel):
            x = self.x
            predicted = (x[2] + x[3] - m.resistance_force0(x[1])) / mass
            self._update_row(2, accel - predicted, (0.0, d, 1.0 / mass, 1.0 / mass, 0.0), st.accel_noise_m_s2 ** 2)

    def _outputs(self, torque_nm: float) -> None:
        x = self.x
        self.w, self.v, self.f = x[0], x[1], x[2] + x[3]
        super()._outputs(torque_nm)
