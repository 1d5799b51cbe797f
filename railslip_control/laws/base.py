# SPDX-License-Identifier: Apache-2.0
"""The structure shared by Theorems 1-6, written once.

One sample of the adaptive laws (sampling period dt_s), as the template
:meth:`SlipLaw.step` (guard -> track -> clip -> adapt) runs it; every law, the baselines included,
shares steps 1 and 4 and supplies its own tracking (and adaptation):

0. Optionally low-pass the measured vehicle velocity (``Gains.velocity_filter_hz``).
1. Check the inputs. Non-finite values, or |v| outside the band v_min < |v| < v_max of Sec. 2.2,
   put the controller in a guard mode: adaptation frozen, the command ramped (at
   ``torque_ramp_nm_s``) to the guard torque (to 0 on non-finite input). No slip is computed,
   so nothing is divided by ~0, and the command stays finite.
2. Outer loop (:mod:`outer_loops`): error e, regressor xi_f, desired torque T_Nd, alpha.
3. Torque loop (:mod:`torque_loops`): command T_z and torque error e_T (or e_FT).
3a. Optionally low-pass the unclipped command (``Gains.command_lowpass_hz``; beyond the paper,
   issue 13): a first-order filter, exact ZOH, started at the command in force on entering the
   band (bumpless); its state is kept within +-10 torque_max_nm (finite, little wind-up).
3b. Optionally pass it through a play of width ``Limits.command_play_nm`` (beyond the paper,
   issue 13; every law): the command moves only once the law's output is more than w/2 away from
   it (:meth:`SlipLaw._play`). Restarted on every guard and retune.
4. Clip |T_z| <= torque_max_nm. While clipped the adaptation is frozen (no wind-up of
   theta_f, a).
5. Adaptive laws, integrated by forward Euler over dt_s:
   theta_f += dt (e Gamma xi_f - sigma ||e|| Gamma theta_f)        (23), (39), (52), (56)
   (Gamma optionally scaled by (v/v_ref)^2 in slip tracking, see Gains)
   a       += dt (e_T Upsilon xi_T - sigma ||e|| Upsilon a)        (32), (39), (54), (56)
   with ||e|| = sqrt(e^2 + (e_T / T_ref)^2), T_ref = torque_error_scale_nm.
6. Filters of the torque loop advanced (exact ZOH update).

On (re-)entering the band the filters restart at the current T_Nd (z(0) = T_Nd(0), eq. (34)).
"""

from __future__ import annotations

import math

from railslip_control.laws.settings import Gains, Limits
from railslip_control.laws.torque_loops import CommandFilter, SecondOrderCommandFilter
from railslip_control.models.nominal_models import NominalModel, slip

LOCK_RATE_FILTER_S = 0.005  # braking safety: time constant of the filtered wheel-speed rate it uses [s]
LOCK_COUNTER_GAIN = 10.0  # braking safety: the counter-torque is this x the braking torque T_N (at most T_max)
LOCK_ENVELOPE = 0.9  # braking safety: a braking command keeps the counter-torque's worst fall within this x omega
LOCK_ENVELOPE_ITERATIONS = 40  # bisection steps for that limit (stops at 1 N m)
K_SCHEDULE_MAX = 4.0  # the speed-scheduled K (Gains.k_reference_speed_m_s) stays within this x K
COMMAND_LOWPASS_BOUND = 10.0  # the command low-pass's state is kept within this x torque_max_nm
COMMAND_PLAY_NOISE_WINDOW_S = 0.02  # time constant of the play's running mean of |second difference| [s]



def play(y: float, u: float, width: float) -> float:
    """The play (backlash) operator of width w, one sample: the output y moves only when the input
    u leaves [y - w/2, y + w/2], and then to its nearer edge: ``min(max(y, u - w/2), u + w/2)``.
    Beyond the paper (issue 13; ``Limits.command_play_nm``, :meth:`SlipLaw._play`)."""
    half = 0.5 * width
    return min(max(y, u - half), u + half)


TRACKING = "tracking"
SATURATED = "saturated"
BELOW_BAND = "below_band"
ABOVE_BAND = "above_band"
INVALID_INPUT = "invalid_input"


def counter_drop_rad_s(braking_nm: float, carried_nm: float, lag_s: float, torque_max_nm: float,
                       inertia_kg_m2: float) -> float:
    """How far the wheel speed falls [rad/s] while the braking safety's counter-torque undoes a
    braking torque B = ``braking_nm`` through the drive's first-order lag tau (5), if the rail
    carries only ``carried_nm`` (c) of it meanwhile: (1/J) int max(0, T_N(t) - c) dt. The
    counter-torque is T_max down to B_1 = T_max / G, then G |T_N| (G = LOCK_COUNTER_GAIN), so
    T_N falls as (T_max + B) e^(-t/tau) - T_max, then as B_1 e^(-(1 + G) t/tau), which gives
    tau [(B - B_e) - (T_max + c) ln((T_max + B)/(T_max + B_e))] with B_e = max(B_1, c), plus
    tau/(1 + G) [(B_s - c) - c ln(B_s / c)] with B_s = min(B, B_1) while c < B_1."""
    b, c, t_max, g = braking_nm, max(carried_nm, 0.0), torque_max_nm, LOCK_COUNTER_GAIN
    if b <= c or lag_s <= 0.0:
        return 0.0
    b1 = t_max / g
    area = 0.0
    if b > b1:
        b_e = max(b1, c)
        area += (b - b_e) - (t_max + c) * math.log((t_max + b) / (t_max + b_e))
    if c < b1:
        b_s = min(b, b1)
        area += ((b_s - c) - (c * math.log(b_s / c) if c > 0.0 else 0.0)) / (1.0 + g)
    return lag_s * area / inertia_kg_m2


class SlipLaw:
    """What every law offers the runner and the node, and the one template of a step.

    ``step(omega_rad_s, v_m_s, torque_nm, s_d, dt_s, accel_m_s2=0, s_d_rate_1_s=0) -> T_z``
    with omega the wheel speed, v the vehicle velocity, torque_nm the actual motor torque T_N
    (from the current), s_d the desired slip, returning the torque command T_z [N m].
    After a step, ``status``, ``s``, ``s_d``, ``error``, ``t_nd``, ``torque_error`` and
    ``command_nm`` describe it (ControllerCore publishes them as controller_state, with
    :meth:`adaptive_state`).

    :meth:`step` is the template every law shares: guard -> track -> clip -> adapt. A law
    supplies only

    - :meth:`_track` (required): compute the unclipped command from an in-band sample, and the
      describing fields it can fill before the clip;
    - :meth:`_adapt` (optional): update the law's own state once the clipped command is known
      (adaptive laws: theta_f, a and the filters; PI: the integrator);
    - :meth:`_leave_band` (optional): forget what must not survive a guarded sample.
    """

    name = "law"
    restarts = 0  # times the law's state was started afresh after an arithmetic failure
    uses_acceleration = False
    """True for laws that read the vehicle acceleration (slip-velocity laws, (46))."""

    def __init__(self, model: NominalModel, settings, limits: Limits) -> None:
        self.model = model
        self.settings = settings
        self.limits = limits
        self.reset()

    def reset(self) -> None:
        self.command_nm = 0.0  # the law's own command (before the braking safety)
        self.output_nm = 0.0  # what left the law (after the braking safety); callers that apply another torque set it
        self.status = BELOW_BAND
        self.s = math.nan
        self.s_d = math.nan
        self.error = math.nan
        self.t_nd = math.nan
        self.torque_error = math.nan
        self._in_band = False
        self._handover_nm = math.nan
        self.lock_release = False
        self._direction = 1.0
        self._omega_prev = self._omega_rate = math.nan
        self._dt_s = 0.0
        self._torque_nm = 0.0
        self._command_lp = math.nan  # state of the optional command low-pass (AdaptiveSlipController)
        self._play_nm = math.nan  # state of the optional command play (Limits.command_play_nm)
        self._play_inputs = (0.0, 0.0)  # its last two inputs and the running mean of |second difference|
        self._play_noise_nm = 0.0

    def retune(self, model: NominalModel, settings, limits: Limits) -> None:
        """New settings from the next step on. The default (baselines): start the law afresh
        with them and carry on from the current command and status, as a new instance would."""
        command, output, status = self.command_nm, self.output_nm, self.status
        self.model, self.settings, self.limits = model, settings, limits
        self.reset()
        self.command_nm, self.output_nm, self.status = command, output, status

    def adaptive_state(self) -> tuple[float, float, float, float, float, float]:
        """(filter state [N m], c_mu, c_f1, c_f2, a_1, a_2) for controller_state; NaN for laws
        without them."""
        return (math.nan,) * 6

    # -- the template ----------------------------------------------------------------------------
    def step(self, omega_rad_s: float, v_m_s: float, torque_nm: float, s_d: float, dt_s: float,
             accel_m_s2: float = 0.0, s_d_rate_1_s: float = 0.0) -> float:
        """One sample: guard -> track -> clip -> adapt, then braking safety (module docstring)."""
        self._dt_s = dt_s if math.isfinite(dt_s) else 0.0
        self._torque_nm = torque_nm if math.isfinite(torque_nm) else 0.0
        status = self._guard(omega_rad_s, v_m_s, torque_nm, s_d, dt_s, (accel_m_s2, s_d_rate_1_s))
        if status is not None:
            self._leave_band()
            return self._brake_safety(self._ramp(status, s_d, dt_s), self._watched(omega_rad_s), v_m_s, torque_nm, s_d)
        try:
            raw = self._track(omega_rad_s, v_m_s, torque_nm, s_d, dt_s, accel_m_s2, s_d_rate_1_s)
        except ArithmeticError:  # finite but absurd inputs (omega = 1e160 squared): never raise
            raw = math.nan
        if not math.isfinite(raw):  # never act on it
            return self._restart(s_d, dt_s)
        raw = self._shape(raw, dt_s)
        if self.limits.command_play_nm > 0.0:
            raw = self._play(raw, dt_s)
        t_z, saturated = self._clip(raw)
        t_z = self._taper(t_z, v_m_s, s_d)
        try:
            self._adapt(raw, t_z, saturated, dt_s)
        except ArithmeticError:
            return self._restart(s_d, dt_s)
        if not self.state_finite():
            return self._restart(s_d, dt_s)
        self.command_nm = t_z
        self.status = SATURATED if saturated else TRACKING
        self._in_band = True
        return self._brake_safety(t_z, self._watched(omega_rad_s), v_m_s, torque_nm, s_d)

    #: Set by the caller for one step (the runner, ControllerCore): the measured wheel speed [rad/s]
    #: the braking safety watches. A law's omega comes from the estimation stage, whose innovation
    #: gate may take a wheel falling into lock for an outlier and hold its estimate (seen: the
    #: estimate at 3.5 rad/s while the wheel turned backwards at -6 rad/s). None: the law's omega.
    safety_wheel_speed_rad_s: float | None = None

    def _watched(self, omega_rad_s: float) -> float:
        watched = self.safety_wheel_speed_rad_s
        return omega_rad_s if watched is None else watched

    # -- braking safety, shared by every law (beyond the paper, issue 14) ----------------------------
    def _taper(self, t_z: float, v_m_s: float, s_d: float) -> float:
        """Braking below the handover speed: |T_z| <= T_h + (|T| at handover - T_h) x ramp in |v|."""
        lim = self.limits
        speed = abs(v_m_s)
        if s_d >= 0.0 or lim.handover_speed_m_s <= lim.v_min_m_s or speed >= lim.handover_speed_m_s:
            self._handover_nm = math.nan
            return t_z
        if not math.isfinite(self._handover_nm):  # latch the braking torque T_N at the handover
            self._handover_nm = max(abs(self._torque_nm), lim.holding_torque_nm)
        frac = (speed - lim.v_min_m_s) / (lim.handover_speed_m_s - lim.v_min_m_s)
        cap = lim.holding_torque_nm + (self._handover_nm - lim.holding_torque_nm) * frac
        return min(max(t_z, -cap), cap)

    def _brake_safety(self, t_z: float, omega_rad_s: float, v_m_s: float, torque_nm: float,
                      s_d: float) -> float:
        """Never turn the wheel against the motion (beyond the paper, issue 14); the last stage of
        every law's step while braking. It limits what leaves the law (``output_nm``) and leaves the
        law's own ``command_nm`` as the law made it. With the braking torque B = |T_N|, the wheel
        speed omega in the direction of travel, its filtered rate, the drive's lag tau =
        ``limits.drive_lag_s`` and c = ``limits.lock_adhesion_fraction`` x the torque the rail
        carries now (B + J d omega/dt):

        - the counter-torque (LOCK_COUNTER_GAIN |T_N|, at most T_max, against the braking torque;
          it brings T_N towards 0 and stops at 0) replaces the command when the wheel is, or is
          predicted to be, slower than (1 - lock_slip) |v| / R, the prediction looking ahead by the
          time the counter-torque needs to undo B through the lag, tau ln(1 + B / T_max) (plus
          the rate filter's delay and one sample); or when the wheel's fall while the counter-torque
          undid B (:func:`counter_drop_rad_s`, the rail carrying c) would exceed omega, i.e. the
          wheel would turn backwards before B is undone;
        - otherwise a braking command is limited so that T_N after this sample (through the lag)
          keeps that fall within LOCK_ENVELOPE x omega: the counter-torque, if needed from the next
          sample on, can always stop the wheel's fall before it turns backwards."""
        lim = self.limits
        finite = math.isfinite(omega_rad_s) and math.isfinite(v_m_s)
        rate = self._omega_rate
        if finite and math.isfinite(self._omega_prev) and self._dt_s > 0.0:
            raw = (omega_rad_s - self._omega_prev) / self._dt_s
            rate = raw if not math.isfinite(rate) else rate + (raw - rate) * min(1.0, self._dt_s / LOCK_RATE_FILTER_S)
        self._omega_prev = omega_rad_s if finite else math.nan
        self._omega_rate = rate if finite else math.nan
        if lim.lock_slip <= 0.0 or not finite or v_m_s == 0.0 or s_d >= 0.0:
            self.lock_release = False
            self.output_nm = t_z
            return t_z
        direction = 1.0 if v_m_s > 0.0 else -1.0
        braking_nm = max(0.0, -direction * torque_nm) if math.isfinite(torque_nm) else 0.0
        speed = omega_rad_s * direction  # the wheel speed in the direction of travel [rad/s]
        t_max, lag, inertia = lim.torque_max_nm, lim.drive_lag_s, self.model.wheel_inertia_kg_m2
        ahead, carried = speed, 0.0
        if math.isfinite(rate):
            decel = min(rate * direction, 0.0)
            ahead = speed + decel * (lag * math.log1p(braking_nm / t_max) + LOCK_RATE_FILTER_S + self._dt_s)
            carried = lim.lock_adhesion_fraction * max(0.0, braking_nm + inertia * rate * direction)
        floor = (1.0 - lim.lock_slip) * abs(v_m_s) / self.model.wheel_radius_m
        envelope = lim.brake_envelope
        if (speed < floor or ahead < floor
                or envelope and counter_drop_rad_s(braking_nm, carried, lag, t_max, inertia) > max(speed, 0.0)):
            t_z = direction * min(t_max, LOCK_COUNTER_GAIN * braking_nm)
            self.lock_release = True
            self.output_nm = t_z
            return t_z
        self.lock_release = False
        want = -direction * t_z  # the braking torque asked for
        if envelope and want > braking_nm and lag > 0.0 and self._dt_s > 0.0:
            follow = -math.expm1(-self._dt_s / lag)  # T_N moves this fraction of the way to the command in a sample
            budget = LOCK_ENVELOPE * speed
            if counter_drop_rad_s(braking_nm + (want - braking_nm) * follow, carried, lag, t_max, inertia) > budget:
                lo, hi = braking_nm, want  # the largest T_N after this sample within the budget
                if counter_drop_rad_s(lo, carried, lag, t_max, inertia) > budget:
                    hi = lo
                for _ in range(LOCK_ENVELOPE_ITERATIONS):
                    if hi - lo <= 1.0:
                        break
                    mid = 0.5 * (lo + hi)
                    if counter_drop_rad_s(mid, carried, lag, t_max, inertia) <= budget:
                        lo = mid
                    else:
                        hi = mid
                t_z = -direction * max(0.0, braking_nm + (lo - braking_nm) / follow)
        self.output_nm = t_z
        return t_z

    def _restart(self, s_d: float, dt_s: float) -> float:
        """Beyond the paper: a sample drove the law's arithmetic out of range (an overflow, a
        non-finite command or state). Start the law's state afresh (theta_f = 1, a = 1), keep the
        command and ramp it to 0 like any invalid input; ``restarts`` counts these."""
        command, output = self.command_nm, self.output_nm
        self.reset()
        self.command_nm, self.output_nm = command, output
        self.restarts += 1
        return self._ramp(INVALID_INPUT, s_d, dt_s)

    def state_finite(self) -> bool:
        """False when the law's own state (adaptive parameters, integrator) is no longer finite."""
        return True

    def _track(self, omega_rad_s: float, v_m_s: float, torque_nm: float, s_d: float, dt_s: float,
               accel_m_s2: float, s_d_rate_1_s: float) -> float:
        """The law's own part: the unclipped command T_z [N m] for an in-band, finite sample.
        ``self._in_band`` is False on the first sample after a guard (filters restart)."""
        raise NotImplementedError

    def _shape(self, raw_nm: float, dt_s: float) -> float:
        """Between the tracking and the clip: shape the unclipped command (default: as it is)."""
        return raw_nm

    def _play(self, raw_nm: float, dt_s: float) -> float:
        """Step 3b: the optional play (backlash) operator of width w = ``Limits.command_play_nm`` on
        the unclipped command (beyond the paper, issue 13)::

            y <- min(max(y, u - w/2), u + w/2)

        With ``Limits.command_play_noise_gain`` c > 0 the width follows the command's own noise,
        w = min(w_max, c m), m the running mean (first order, COMMAND_PLAY_NOISE_WINDOW_S) of the
        second difference |u_k - 2 u_k-1 + u_k-2| of the input, which a smooth command barely has
        and white noise of std sigma has at 1.95 sigma: no play without noise (a clean run, a
        calm low-adhesion brake keep the law's command), and a band sized to the noise with it.

        The output y moves only when the input u leaves [y - w/2, y + w/2], and then just to its
        edge: |y - u| <= w/2 always (the lag is at most w/2), moves of u smaller than w (noise
        amplified by the loops) are blocked once y sits inside them, and after a reversal a step
        of u passes less what is left of the band. Its total variation never exceeds u's (plus the
        first move from the start value). Started at the command in force on entering the band
        (bumpless); restarted on every guard and retune; kept within +-COMMAND_LOWPASS_BOUND
        torque_max_nm. The clip (with ControllerCore's command window), the braking taper and the
        braking safety come after it, so it never bypasses them. Why and how much: docs/tuning.md,
        "A play on the command"."""
        lim = self.limits
        y = self._play_nm
        if y != y or y == math.inf or y == -math.inf:  # not started (NaN): at the command in force
            y = self.command_nm if math.isfinite(self.command_nm) else raw_nm
            self._play_inputs = (raw_nm, raw_nm)
            self._play_noise_nm = 0.0
        half = 0.5 * lim.command_play_nm
        gain = lim.command_play_noise_gain
        if gain > 0.0:
            u1, u2 = self._play_inputs
            self._play_inputs = (raw_nm, u1)
            d2 = raw_nm - 2.0 * u1 + u2
            m = self._play_noise_nm
            m += (dt_s / COMMAND_PLAY_NOISE_WINDOW_S if dt_s < COMMAND_PLAY_NOISE_WINDOW_S else 1.0) * (
                (d2 if d2 >= 0.0 else -d2) - m)
            self._play_noise_nm = m
            if 0.5 * gain * m < half:
                half = 0.5 * gain * m
        # play(y, raw_nm, 2 half) written out (hot path), then kept within +-COMMAND_LOWPASS_BOUND T_max
        if y < raw_nm - half:
            y = raw_nm - half
        elif y > raw_nm + half:
            y = raw_nm + half
        bound = COMMAND_LOWPASS_BOUND * lim.torque_max_nm
        if y > bound:
            y = bound
        elif y < -bound:
            y = -bound
        self._play_nm = y
        return y

    def _adapt(self, raw_nm: float, t_z_nm: float, saturated: bool, dt_s: float) -> None:
        """After the clip: update the law's state (default: nothing to adapt)."""

    def _leave_band(self) -> None:
        """On a guarded sample, before the ramp (default: nothing to forget)."""

    # -- the guard, shared by every law --------------------------------------------------------
    def _guard(self, omega_rad_s, v_m_s, torque_nm, s_d, dt_s, extra=()) -> str | None:
        """Return the guard status if this sample must not be acted on, else None."""
        values = (omega_rad_s, v_m_s, torque_nm, s_d, dt_s, *extra)
        if not all(math.isfinite(x) for x in values) or dt_s <= 0.0:
            return INVALID_INPUT
        speed = abs(v_m_s)
        if v_m_s != 0.0:
            self._direction = 1.0 if v_m_s > 0.0 else -1.0
        if speed <= self.limits.v_min_m_s:
            return BELOW_BAND
        if speed >= self.limits.v_max_m_s:
            return ABOVE_BAND
        return None

    def _ramp(self, status: str, s_d: float, dt_s: float) -> float:
        lim = self.limits
        if status != BELOW_BAND and status != ABOVE_BAND or not math.isfinite(s_d):
            target = 0.0
        else:
            target = math.copysign(lim.guard_torque_nm, s_d) if s_d != 0.0 else 0.0
            if s_d < 0.0 and lim.handover_speed_m_s > lim.v_min_m_s:  # braking: hold against the motion
                target = -math.copysign(max(lim.guard_torque_nm, lim.holding_torque_nm), self._direction)
        step = lim.torque_ramp_nm_s * (dt_s if math.isfinite(dt_s) and dt_s > 0.0 else 0.0)
        delta = min(max(target - self.output_nm, -step), step)  # from what the drive was told: bumpless
        self.command_nm = self.output_nm = self.output_nm + delta
        self.status = status
        self._in_band = False
        self._command_lp = math.nan
        self._play_nm = math.nan
        return self.command_nm

    def hold(self, status: str, dt_s: float) -> float:
        """Do not act on this sample: ramp the command to 0 (at torque_ramp_nm_s over dt_s),
        freeze the adaptation and restart the filters when tracking resumes. For callers that
        know more than the law does: stale inputs, a watchdog, a disabled drive."""
        return self._ramp(status, math.nan, dt_s)

    #: Set by the caller for one step (ControllerCore's bumpless ramp-in, beyond the paper):
    #: (lo, hi) [N m] the command must stay in besides |T_z| <= torque_max_nm. A command clipped
    #: to it counts as saturated (adaptation frozen) and sets ``window_bound``.
    command_window: tuple[float, float] | None = None
    window_bound = False

    def _clip(self, t_z: float) -> tuple[float, bool]:
        t_max = self.limits.torque_max_nm
        lo, hi = -t_max, t_max
        window = self.command_window
        if window is not None:  # intersect, never leaving [-t_max, t_max]
            lo, hi = max(lo, min(window[0], t_max)), min(hi, max(window[1], -t_max))
        self.window_bound = False
        if t_z > hi:
            self.window_bound = hi < t_max
            return hi, True
        if t_z < lo:
            self.window_bound = lo > -t_max
            return lo, True
        return t_z, False



class AdaptiveSlipController(SlipLaw):
    """An outer loop (slip or slip velocity) + a torque loop + the two adaptive laws.

    Subclasses (railslip_control.laws.theorems) name the two loops as class attributes.
    ``settings`` is the :class:`~railslip_control.laws.settings.Gains` (also ``gains``).
    """

    tracking_cls: type = type(None)
    loop_cls: type = type(None)

    def __init__(self, model: NominalModel, gains: Gains, limits: Limits) -> None:
        self.limits = limits
        self.tracking = self.tracking_cls(model)
        self.loop = self._make_loop(gains)
        super().__init__(model, gains, limits)

    def _make_loop(self, gains: Gains):
        if self.loop_cls is CommandFilter and gains.command_filter_pair_rad_s > 0.0:  # beyond the paper
            return SecondOrderCommandFilter(gains)
        return self.loop_cls(gains)

    @property
    def gains(self) -> Gains:
        return self.settings

    def retune(self, model: NominalModel, gains: Gains, limits: Limits) -> None:
        """New settings from the next step on, keeping the state (theta_f, a, filters, command).

        This is how live parameter updates take effect: nothing is reset, so an update does not
        kick the torque."""
        filter_y = self.loop.filter_state
        self.model, self.settings, self.limits = model, gains, limits
        self.tracking = self.tracking_cls(model)
        self.loop = self._make_loop(gains)
        if math.isfinite(filter_y):
            self.loop.reset(filter_y)
        self._play_nm = math.nan  # the play restarts at the command in force (bumpless, any new width)

    @property
    def uses_acceleration(self) -> bool:
        """True for the slip-velocity laws, which need dv/dt in (46)."""
        return self.tracking.name == "slip_velocity"

    def reset(self) -> None:
        super().reset()
        self.theta = [1.0, 1.0, 1.0]  # theta_f = [c_mu, c_f1, c_f2], Sec. 2.2: start at 1
        self.theta_h = [0.0, 0.0]  # harmonic of c_mu at Gains.harmonic_hz (beyond the paper): start at 0
        self._harmonic_phase = 0.0  # 2 pi f_h t [rad], advanced every step (in band or not)
        self.a = [1.0, 1.0]  # a = [a_1, a_2] of (28): 1 when tau_0, gamma_0 are exact
        self.xi_f = (math.nan, math.nan, math.nan)
        self.velocity_filtered = math.nan
        self._sample = None

    @property
    def filter_state(self) -> float:
        """z of (34) (Theorems 3, 6) or the derivative filter's y (Theorems 1, 2, 4, 5) [N m]."""
        return self.loop.filter_state

    def state_finite(self) -> bool:
        # x - x is 0 for every finite x and NaN for +-inf and NaN, so the sum is 0 exactly when all are
        # finite: floats only, no call (seven math.isfinite calls cost ~30 ns more a step, a generator ~0.4 us)
        (c_mu, c_f1, c_f2), (a_1, a_2), (h_c, h_s) = self.theta, self.a, self.theta_h
        return (c_mu - c_mu + c_f1 - c_f1 + c_f2 - c_f2 + a_1 - a_1 + a_2 - a_2 + h_c - h_c + h_s - h_s) == 0.0

    def adaptive_state(self) -> tuple[float, float, float, float, float, float]:
        th, a = self.theta, self.a
        return (self.loop.filter_state, th[0], th[1], th[2], a[0], a[1])

    def _shape(self, raw_nm: float, dt_s: float) -> float:
        """Step 3a: the optional command low-pass (Gains.command_lowpass_hz; 0 = off, the paper).

        Beyond the paper (issue 13). The torque loops (20), (30), (37) invert the drive lag (5)
        with gains ~tau_0 (beta + K_FT) ~ 400 at high frequency, so measurement noise in the slip
        reaches T_z amplified by ~(J v/R) K tau_0 (beta + K_FT) while the lag (tau = 0.3 s) passes
        almost nothing of it above a few tens of rad/s to the wheel: this filter bounds what the
        command carries at frequencies the drive cannot follow."""
        hz = self.settings.command_lowpass_hz  # self.gains, without the property call (hot path)
        if hz <= 0.0:
            return raw_nm
        y = self._command_lp
        if not math.isfinite(y):
            y = self.command_nm if math.isfinite(self.command_nm) else raw_nm
        y += (1.0 - math.exp(-2.0 * math.pi * hz * dt_s)) * (raw_nm - y)
        bound = COMMAND_LOWPASS_BOUND * self.limits.torque_max_nm
        y = min(max(y, -bound), bound)
        self._command_lp = y
        return y

    def _filtered_velocity(self, v_m_s: float, dt_s: float) -> float:
        """Step 0: the optional low-pass on the measured velocity (Gains.velocity_filter_hz)."""
        hz = self.settings.velocity_filter_hz  # self.gains, without the property call (hot path)
        if hz > 0.0:
            if not self._in_band or not math.isfinite(self.velocity_filtered):
                self.velocity_filtered = v_m_s
            else:
                self.velocity_filtered += (1.0 - math.exp(-2.0 * math.pi * hz * dt_s)) * (
                    v_m_s - self.velocity_filtered)
            return self.velocity_filtered
        return v_m_s

    def _outer(self, omega_rad_s, v_m_s, s_d, dt_s, accel_m_s2, s_d_rate_1_s):
        """Steps 0 and 2: the (filtered) v, the slip s and the outer loop's (e, xi, T_Nd, alpha);
        returns (v, s, outer); shared by every law that specialises the torque loop (the paper's laws
        run the same lines written out in :meth:`_track`)."""
        g = self.settings
        if g.velocity_filter_hz > 0.0:
            v_m_s = self._filtered_velocity(v_m_s, dt_s)
        s = slip(omega_rad_s, v_m_s, self.model.wheel_radius_m)
        k = g.k if g.k_reference_speed_m_s <= 0.0 else self._scheduled_k(g, v_m_s)
        e, xi, t_nd, alpha = self.tracking.outer(
            self.theta, k, s, omega_rad_s, v_m_s, accel_m_s2, s_d, s_d_rate_1_s)
        if g.harmonic_hz > 0.0:
            t_nd = self._with_harmonic(t_nd, xi[0], v_m_s)
        return v_m_s, s, (e, xi, t_nd, alpha)

    @staticmethod
    def _scheduled_k(g: Gains, v_m_s: float) -> float:
        """K of the outer loop, scheduled as K (v_K/v)^2 below v_K = Gains.k_reference_speed_m_s > 0
        (at most K_SCHEDULE_MAX K)."""
        k = g.k
        if abs(v_m_s) < g.k_reference_speed_m_s:
            ratio = g.k_reference_speed_m_s / abs(v_m_s)
            k = min(k * ratio * ratio, K_SCHEDULE_MAX * k)
        return k

    def _with_harmonic(self, t_nd: float, xi_1: float, v_m_s: float) -> float:
        """T_Nd of (16)/(49) with c_mu + h(t), h the harmonic of c_mu (Gains.harmonic_hz > 0)."""
        ph = self._harmonic_phase
        h = self.theta_h[0] * math.cos(ph) + self.theta_h[1] * math.sin(ph)
        return t_nd - h * xi_1 / self.tracking.input_gain(v_m_s)

    # The harmonic's phase 2 pi f_h t advances by dt every step, in band or not: at the end of
    # _adapt on a tracked step, in _leave_band on a guarded one, after _restart on a failed one (the
    # three ways out of the template's step; an override of step() around the template would cost
    # every step a call).
    def _advance_harmonic(self, hz: float, dt_s: float) -> None:
        if hz > 0.0 and math.isfinite(dt_s) and dt_s > 0.0:
            self._harmonic_phase = math.fmod(self._harmonic_phase + 2.0 * math.pi * hz * dt_s, 2.0 * math.pi)

    def _leave_band(self) -> None:
        self._advance_harmonic(self.settings.harmonic_hz, self._dt_s)  # _dt_s: dt, or 0 when not finite

    def _restart(self, s_d: float, dt_s: float) -> float:
        t_z = super()._restart(s_d, dt_s)
        self._advance_harmonic(self.settings.harmonic_hz, dt_s)
        return t_z

    def _adapt_harmonic(self, e: float, xi0: float, leak: float, rate: float) -> None:
        """The harmonic of c_mu (Gains.harmonic_hz; beyond the paper, issue 13), adapted like c_mu
        in (23)/(39) with the regressor xi_f,1 [cos, sin](2 pi f_h t + phi_h)::

            d theta_h/dt = Gamma_h (e xi_f,1 [cos, sin](2 pi f_h t + phi_h) - sigma ||e|| theta_h)

        ``rate`` is dt times the speed scaling of Gamma. The lead phi_h is the phase by which the
        closed loop's error lags an injection at f_h (adaptive feedforward cancellation: the
        gradient converges when |phi_h - that phase| < 90 deg)."""
        g = self.gains
        if g.harmonic_hz <= 0.0:
            return
        ph = self._harmonic_phase + g.harmonic_phase_lead_rad
        gain = rate * g.gamma_harmonic
        th = self.theta_h
        th[0] += gain * (e * xi0 * math.cos(ph) - leak * th[0])
        th[1] += gain * (e * xi0 * math.sin(ph) - leak * th[1])

    def _track(self, omega_rad_s, v_m_s, torque_nm, s_d, dt_s, accel_m_s2, s_d_rate_1_s) -> float:
        """Steps 0, 2 and 3 of the module docstring: (filtered) v, outer loop, torque loop.

        Steps 0 and 2 are :meth:`_outer`'s lines written out (its call, arguments and nested
        result cost every step ~30 bytecodes)."""
        g = self.settings
        if g.velocity_filter_hz > 0.0:  # step 0
            v_m_s = self._filtered_velocity(v_m_s, dt_s)
        s = (omega_rad_s * self.tracking.wheel_radius_m - v_m_s) / v_m_s  # (4): nominal_models.slip written out
        k = g.k if g.k_reference_speed_m_s <= 0.0 else self._scheduled_k(g, v_m_s)
        e, xi, t_nd, alpha = self.tracking.outer(  # step 2: (6), (13), (16), (22) or (45)-(49)
            self.theta, k, s, omega_rad_s, v_m_s, accel_m_s2, s_d, s_d_rate_1_s)
        if g.harmonic_hz > 0.0:
            t_nd = self._with_harmonic(t_nd, xi[0], v_m_s)
        if not self._in_band:
            self.loop.reset(t_nd)
            self._in_band = True
        t_z, e_t, xi_a = self.loop.command(t_nd, torque_nm, alpha, self.a)
        self._sample = (v_m_s, e, xi, e_t, xi_a)
        self.s = s
        self.s_d = s_d
        self.error = e
        self.t_nd = t_nd
        self.torque_error = e_t
        self.xi_f = xi
        return t_z

    def _adapt(self, raw_nm: float, t_z_nm: float, saturated: bool, dt_s: float) -> None:
        """Steps 4-6: the adaptive laws (frozen while clipped), then the torque loop's filters."""
        v_m_s, e, xi, e_t, xi_a = self._sample
        g = self.settings  # the Gains
        if not saturated:
            e_norm = math.sqrt(e * e + (e_t / g.torque_error_scale_nm) ** 2)
            leak = g.sigma * e_norm
            ref = g.adaptation_reference_speed_m_s  # Gamma scaled by (v/v_ref)^2: the tracking's adaptation_scale,
            if ref > 0.0 and self.tracking.adaptation_scaled:  # written out (a call costs the step ~50 ns)
                ratio = v_m_s / ref
                rate = dt_s * (ratio * ratio)
            else:
                rate = dt_s
            # theta_f += dt (e Gamma xi_f - sigma ||e|| Gamma theta_f), written out per entry (a loop or a
            # comprehension over three entries costs the step 0.3-1 us in CPython)
            c_mu, c_f1, c_f2 = self.theta
            g_mu, g_f1, g_f2 = g.gamma
            xi_1, xi_2, xi_3 = xi
            self.theta = [c_mu + rate * g_mu * (e * xi_1 - leak * c_mu), c_f1 + rate * g_f1 * (e * xi_2 - leak * c_f1),
                          c_f2 + rate * g_f2 * (e * xi_3 - leak * c_f2)]
            if g.harmonic_hz > 0.0:
                self._adapt_harmonic(e, xi_1, leak, rate)
            if xi_a is not None:  # a += dt (e_T Upsilon xi_T - sigma ||e|| Upsilon a)
                a_1, a_2 = self.a
                u_1, u_2 = g.upsilon
                xi_t1, xi_t2 = xi_a
                self.a = [a_1 + dt_s * u_1 * (e_t * xi_t1 - leak * a_1), a_2 + dt_s * u_2 * (e_t * xi_t2 - leak * a_2)]
        self.loop.advance(self.t_nd, dt_s)
        if g.harmonic_hz > 0.0:  # dt is finite and > 0 here (the guard)
            self._advance_harmonic(g.harmonic_hz, dt_s)
