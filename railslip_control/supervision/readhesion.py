# SPDX-License-Identifier: Apache-2.0
"""Re-adhesion supervisor: above any law, it shapes the slip reference the law tracks.

Beyond the paper (issue 14). The paper's laws track a given s_d; after a sudden loss of
adhesion the wheel is far past the new curve's peak, on the falling side, where tracking s_d is
an unstable problem for the lagging drive. The supervisor watches the estimated slip s and its
rate ds/dt that the controller core hands it (from the estimation stage,
:mod:`railslip_control.estimation.kalman`; the raw slip and its backward difference in
pass-through) and does what a drive's wheel-slip protection does:

===========  ==========================================================================  =========
state        reference handed to the law                                                 leaves
===========  ==========================================================================  =========
normal       s_d as given                                                                trip
recovering   sign(s_d) r |s_d| (r = ``recovery_fraction``): a slip on the rising side     in band
holding      the same, for ``hold_s`` once |s - s_ref| < ``settle_band``                   hold_s
ramping      back towards s_d at ``ramp_rate_1_s``                                       at s_d
seeking      (``hand_back: peak_seeking``, after holding) the peak seeker's reference,   near s_d
             started at the recovery reference (first climbing to the peak estimate,
             below); ramping once its s* is within ``settle_band`` of |s_d|
===========  ==========================================================================  =========

Glide (``glide_rate_1_s`` lambda > 0; 0: off): while recovering, once the slip has turned (its
rate has the other sign than s_d) the reference starts at the slip and decays to the recovery
reference, d r/dt = -lambda (r - r_rec), handed on with that rate. The law then sees a small
error it can track instead of the whole excess: with a step to r_rec its desired torque stays
clipped until the slip is nearly back, the lagging torque is still at the cut (-26 kN m seen)
when the wheel re-adheres, and the slip overshoots into the other sign (-0.4 after a drop to
mu_max 0.12). Hand-back ``peak_seeking``: on a rail whose peak has moved below s_d the ramp back
to s_d would put the wheel past the new peak; the seeker
(:class:`~railslip_control.estimation.adhesion_observer.PeakSeeker`, the ``peak_seeking.*``
settings) climbs from the recovery reference to the estimated peak instead. Both are beyond the
paper; both are off unless configured (``config/ep07_theorem3_cfb.yaml`` turns them on).

Landing (``landing_lag_s`` tau > 0; 0: off): the glide starts only once the slip has turned *and*
a full torque from now, sign gamma_0 T_max through the lag tau, is predicted to end the wheel's
fall (sign d omega/dt >= 0) within ``landing_margin`` of the recovery reference; until then the
reference stays at r_rec and the law keeps cutting. The prediction integrates the torque balance
(1), J d omega/dt = T_N - R F_a - T_f, forward (Euler, ``LANDING_STEP_S``, at most
``LANDING_HORIZON_S``) at constant v, with F_a(s) = F_now mu_0(s) / mu_0(s_now): the nominal curve's
shape through the force the torque balance gives now (d omega/dt = v ds/dt / R). Without it the
glide released the cut as soon as the slip turned, the torque was still near its lowest when the
wheel re-adhered, and the wheel crashed through the peak to a slip near 0 and waited there for the
lagging torque; a later release costs a little descent speed but lands with more torque.
Beyond the paper; off unless configured.

Peak estimate (``peak_estimate_fraction`` f > 0; 0: off): the seeker's slope estimate is slow to
move off the recovery reference (the normal force's oscillation is larger in mu_hat than the
dither's effect), so on a rail whose peak is well above r_rec the hand-back sat at r_rec for
~0.3 s. The supervisor estimates the new curve's s_max from two points of the recovery it has just
seen, both from the torque balance (1) as the landing prediction computes it: the excursion (the mean of F_a |s| over its samples beyond
``PEAK_FALL_SLIP`` while recovering; F_a s -> 2 N mu_max s_max far up the falling side) and the
hold (the mean force and slip), :func:`two_point_peak`. Seeking then first climbs at
``ramp_rate_1_s`` to f times that estimate (at most |s_d|), if that is more than ``settle_band``
above the reference, and seeks from there. Beyond the paper; off unless configured.

Trip (macro-slip), in traction and braking alike (signs by sign(s_d)): the slip is beyond the
reference by more than ``slip_margin`` and still growing faster than ``slip_rate_threshold_1_s``,
or beyond it by more than ``slip_excess`` whatever its rate; either condition must hold for
``persistence_s`` on end (noise robustness: white noise on the slip rate crosses the threshold on
single samples, not for milliseconds on end). A trip from any state restarts recovery. The
reference rate handed on is the ramp's, so laws that use ds_d/dt ((16), (46)) see it.

The supervisor knows nothing of the law: ``step(s, s_rate, s_d, s_d_rate, dt_s, omega, T_N)``
returns the (reference, rate) to hand on (omega and T_N feed the seekers); ``state``, ``reason``
and ``trips`` describe it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from railslip_control.checks import check_positive

NORMAL = "normal"
RECOVERING = "recovering"
HOLDING = "holding"
RAMPING = "ramping"
SEEKING = "seeking"
OFF = "off"
STATE_CODES = {OFF: 0.0, NORMAL: 1.0, RECOVERING: 2.0, HOLDING: 3.0, RAMPING: 4.0, SEEKING: 5.0}
HAND_BACK_RAMP = "ramp"
HAND_BACK_PEAK_SEEKING = "peak_seeking"
HAND_BACKS = (HAND_BACK_RAMP, HAND_BACK_PEAK_SEEKING)
RAIL_RETURN_ARM_S = 0.05  # s near the held/sought reference before a shortfall counts as a better rail
LANDING_STEP_S = 0.002  # Euler step of the landing prediction [s]
LANDING_HORIZON_S = 0.8  # how far ahead it looks [s]
PEAK_FALL_SLIP = 0.4  # the peak estimate's far point: samples of the excursion beyond this slip [-]


def two_point_peak(fall_force_slip_n: float, hold_force_n: float, hold_slip: float) -> float:
    """s_max of a curve (59), F = 2 N mu_max s_max s / (s_max^2 + s^2), from two points: far up the
    falling side F s -> 2 N mu_max s_max whatever s_max is, so the fall's F |s| = q gives
    2 N mu_max s_max; the force F_0 held at the slip s_0 then gives s_max^2 = q s_0 / F_0 - s_0^2.
    From exact forces it is never above the true s_max (q is short of its limit by the factor
    s^2 / (s_max^2 + s^2)); nan where the points do not describe a peak above 0."""
    if not (fall_force_slip_n > 0.0 and hold_force_n > 0.0 and hold_slip > 0.0):
        return math.nan
    sq = fall_force_slip_n * hold_slip / hold_force_n - hold_slip * hold_slip
    return math.sqrt(sq) if sq > 0.0 else math.nan


@dataclass(frozen=True)
class SupervisorSettings:
    """See the module docstring. Slips are dimensionless, rates in 1/s, times in s."""

    enabled: bool = False
    slip_margin: float = 0.03
    slip_rate_threshold_1_s: float = 1.0
    slip_excess: float = 0.15
    persistence_s: float = 0.01
    recovery_fraction: float = 0.5
    settle_band: float = 0.02
    hold_s: float = 0.3
    ramp_rate_1_s: float = 0.3
    glide_rate_1_s: float = 0.0
    hand_back: str = HAND_BACK_RAMP
    rail_return_margin: float = 0.0
    landing_lag_s: float = 0.0  # the drive's torque lag tau for the landing prediction [s]; 0: glide at the turn
    landing_margin: float = 0.2  # the predicted stop may be this far beyond the recovery reference [-]
    peak_estimate_fraction: float = 0.0  # seeking starts at this fraction of the two-point s_max estimate; 0: off

    def __post_init__(self) -> None:
        if self.hand_back not in HAND_BACKS:
            raise ValueError(f"SupervisorSettings.hand_back must be one of {', '.join(HAND_BACKS)}; "
                             f"got {self.hand_back!r}")
        check_positive(self, ("slip_margin", "slip_rate_threshold_1_s", "slip_excess", "recovery_fraction",
                              "settle_band", "ramp_rate_1_s"))
        check_positive(self, ("persistence_s", "hold_s", "glide_rate_1_s", "rail_return_margin",
                              "landing_lag_s", "landing_margin", "peak_estimate_fraction"), allow_zero=True)
        if self.recovery_fraction > 1.0:
            raise ValueError("SupervisorSettings.recovery_fraction must be <= 1")
        if self.peak_estimate_fraction > 1.0:
            raise ValueError("SupervisorSettings.peak_estimate_fraction must be <= 1")


class ReadhesionSupervisor:
    """``peak_seeker`` (a :class:`~railslip_control.estimation.adhesion_observer.PeakSeeker`, or
    None for ``s_d_mode: fixed``) moves s_d to the estimated peak before the supervisor acts.
    ``model`` (the law's :class:`~railslip_control.models.nominal_models.NominalModel`) and
    ``torque_max_nm`` (gamma_0 T_max, the largest torque the drive delivers) feed the landing
    prediction (``landing_lag_s`` > 0)."""

    def __init__(self, settings: SupervisorSettings, peak_seeker=None, hand_back_seeker=None, model=None,
                 torque_max_nm: float = math.nan) -> None:
        if settings.enabled and settings.hand_back == HAND_BACK_PEAK_SEEKING and hand_back_seeker is None:
            raise ValueError("ReadhesionSupervisor: hand_back peak_seeking needs a hand_back_seeker")
        if settings.enabled and settings.landing_lag_s > 0.0 and (model is None or not torque_max_nm > 0.0):
            raise ValueError("ReadhesionSupervisor: landing_lag_s > 0 needs the model and torque_max_nm")
        self.model, self.torque_max_nm = model, torque_max_nm
        self.settings = settings
        self.peak_seeker = peak_seeker
        self.hand_back_seeker = hand_back_seeker
        self.trips = 0
        self.reset()

    def reset(self) -> None:
        """Back to normal (on a guard, a disable, a stale input): the next trip starts afresh."""
        for seeker in (getattr(self, "peak_seeker", None), getattr(self, "hand_back_seeker", None)):
            if seeker is not None:
                seeker.reset()
        self.state = NORMAL if self.settings.enabled else OFF
        self.reason = ""
        self.reference = math.nan
        self._suspect_s = 0.0
        self._left_s = 0.0
        self._target = math.nan
        self._gliding = False
        self._better_s = 0.0
        self._armed_s = 0.0
        self._fall = [0.0, 0]  # sum of the excursion's F_a |s| beyond PEAK_FALL_SLIP (peak estimate), count
        self._hold = [0.0, 0.0, 0]  # sum of the hold's F_a, of its |s| and the count
        self._climb_to = math.nan

    @property
    def state_code(self) -> float:
        return STATE_CODES[self.state]

    def _tripped(self, excess: float, excess_rate: float, dt_s: float) -> str:
        st = self.settings
        if excess > st.slip_excess:
            why = "slip beyond the reference"
        elif excess > st.slip_margin and excess_rate > st.slip_rate_threshold_1_s:
            why = "slip growing past the reference"
        else:
            self._suspect_s = 0.0
            return ""
        self._suspect_s += dt_s
        return why if self._suspect_s >= st.persistence_s - 1e-12 else ""

    def _rail_returned(self, shortfall: float, dt_s: float) -> bool:
        """The slip, after it has been within ``settle_band`` of the held or sought reference for
        ``RAIL_RETURN_ARM_S``, has fallen below it by ``rail_return_margin`` for ``persistence_s`` on
        end: the rail carries more than the reference was chosen for. (Unarmed, the undershoot of the
        re-adhering wheel right after a recovery would count.)"""
        st = self.settings
        if st.rail_return_margin <= 0.0:
            return False
        if abs(shortfall) < st.settle_band:
            self._armed_s += dt_s
        if shortfall <= st.rail_return_margin or self._armed_s < RAIL_RETURN_ARM_S - 1e-12:
            self._better_s = 0.0
            return False
        self._better_s += dt_s
        return self._better_s >= st.persistence_s - 1e-12

    def landing_stop(self, s: float, s_rate_1_s: float, omega_rad_s: float, torque_nm: float, sign: float) -> float:
        """The slip at which the wheel's fall back from a macro-slip would end (its excess stops
        shrinking: sign d omega/dt >= 0) if the drive were commanded sign gamma_0 T_max from now
        (module docstring, "Landing"); nan where it cannot be predicted."""
        m, tau = self.model, self.settings.landing_lag_s
        r, j, c = m.wheel_radius_m, m.wheel_inertia_kg_m2, m.friction_coeff_nm_s_rad
        curve = m.adhesion
        v = omega_rad_s * r / (1.0 + s) if s > -1.0 else math.nan
        mu_now = curve.mu(s)
        if not (math.isfinite(v) and v > 0.5 and math.isfinite(torque_nm) and abs(mu_now) > 1e-9):
            return math.nan
        # F_a now from the torque balance (1), d omega/dt = v ds/dt / R (the vehicle's acceleration neglected)
        force_scale = (torque_nm - c * omega_rad_s - j * v * s_rate_1_s / r) / r / mu_now
        if not force_scale > 0.0:  # F_a against the slip's sign: the inputs are not a wheel on a rail
            return math.nan
        target, h = sign * self.torque_max_nm, LANDING_STEP_S
        omega, torque, slip = omega_rad_s, torque_nm, s
        for _ in range(int(LANDING_HORIZON_S / h)):
            slip = (omega * r - v) / v
            accel = (torque - r * force_scale * curve.mu(slip) - c * omega) / j
            if sign * accel >= 0.0 or sign * slip <= 0.0:
                return slip
            omega += h * accel
            torque += h * (target - torque) / tau
        return slip

    def _balance_force(self, s: float, s_rate_1_s: float, omega_rad_s: float, torque_nm: float) -> float:
        """|F_a| from the torque balance (1) (as in :meth:`landing_stop`); nan where it cannot be had."""
        m = self.model
        if m is None or not (math.isfinite(omega_rad_s) and math.isfinite(torque_nm) and s > -1.0):
            return math.nan
        r = m.wheel_radius_m
        v = omega_rad_s * r / (1.0 + s)
        return abs(torque_nm - m.friction_coeff_nm_s_rad * omega_rad_s - m.wheel_inertia_kg_m2 * v * s_rate_1_s / r) / r

    def peak_estimate(self) -> float:
        """The new curve's s_max by :func:`two_point_peak` from this recovery's excursion (the mean of
        F_a |s| beyond ``PEAK_FALL_SLIP``) and hold (the mean force and |slip|); nan without both."""
        if self._fall[1] == 0 or self._hold[2] == 0:
            return math.nan
        return two_point_peak(self._fall[0] / self._fall[1], self._hold[0] / self._hold[2],
                              self._hold[1] / self._hold[2])

    def _may_land(self, s: float, s_rate_1_s: float, omega_rad_s: float, torque_nm: float, sign: float) -> bool:
        """The glide may start: no landing prediction is configured or possible, or it says the fall
        would end within ``landing_margin`` of the recovery reference."""
        if self.settings.landing_lag_s <= 0.0:
            return True
        stop = self.landing_stop(s, s_rate_1_s, omega_rad_s, torque_nm, sign)
        return not math.isfinite(stop) or sign * (stop - self._target) <= self.settings.landing_margin

    def step(self, s: float, s_rate_1_s: float, s_d: float, s_d_rate_1_s: float,
             dt_s: float, omega_rad_s: float = math.nan, torque_nm: float = math.nan) -> tuple[float, float]:
        """(reference, its rate) for the law this sample. omega and T_N feed the peak seeker."""
        if self.peak_seeker is not None:
            s_d, s_d_rate_1_s = self.peak_seeker.step(omega_rad_s, torque_nm, s_d, s_d_rate_1_s, dt_s)
        st = self.settings
        if not st.enabled:
            return s_d, s_d_rate_1_s
        if not (math.isfinite(s) and math.isfinite(s_rate_1_s) and math.isfinite(s_d) and dt_s > 0.0):
            self.reset()
            return s_d, s_d_rate_1_s
        sign = 1.0 if s_d >= 0.0 else -1.0
        reference = s_d if self.state == NORMAL or not math.isfinite(self.reference) else self.reference
        why = self._tripped(sign * (s - reference), sign * s_rate_1_s, dt_s)
        if why:
            if self.state in (NORMAL, RAMPING, HOLDING, SEEKING):
                self.trips += 1
            if self.state != RECOVERING:  # a new excursion (a re-trip while recovering keeps its far point)
                self._fall = [0.0, 0]
            self.state, self.reason = RECOVERING, why
            self.reference = self._target = sign * st.recovery_fraction * abs(s_d)
            self._suspect_s = 0.0
            self._gliding = False
            self._armed_s = self._better_s = 0.0
            self._hold, self._climb_to = [0.0, 0.0, 0], math.nan
        if self.state == NORMAL:
            return s_d, s_d_rate_1_s
        if self.state == RECOVERING:
            if st.peak_estimate_fraction > 0.0 and sign * s > PEAK_FALL_SLIP:  # the far point of the estimate
                f = self._balance_force(s, s_rate_1_s, omega_rad_s, torque_nm)
                if math.isfinite(f):
                    self._fall[0] += f * abs(s)
                    self._fall[1] += 1
            rate = 0.0
            if st.glide_rate_1_s > 0.0:  # glide down from the slip's peak (module docstring)
                if (not self._gliding and sign * s_rate_1_s < 0.0 and sign * (s - self._target) > st.settle_band
                        and self._may_land(s, s_rate_1_s, omega_rad_s, torque_nm, sign)):
                    self._gliding, self.reference = True, s
                if self._gliding:
                    rate = -st.glide_rate_1_s * (self.reference - self._target)
                    self.reference += rate * dt_s
            if abs(s - self._target) < st.settle_band:
                self.state, self._left_s, self.reference = HOLDING, st.hold_s, self._target
                return self.reference, 0.0
            return self.reference, rate
        if self.state in (HOLDING, SEEKING) and self._rail_returned(sign * (self.reference - s), dt_s):
            self.state, self.reason = RAMPING, "rail returned"  # the ramp, from the reference
            if self.hand_back_seeker is not None:
                self.hand_back_seeker.reset()
        if self.state == HOLDING:
            self._left_s -= dt_s
            if st.peak_estimate_fraction > 0.0:
                f = self._balance_force(s, s_rate_1_s, omega_rad_s, torque_nm)
                if math.isfinite(f):
                    self._hold[0] += f
                    self._hold[1] += abs(s)
                    self._hold[2] += 1
            if self._left_s <= 0.0:
                self.state = RAMPING
                if st.hand_back == HAND_BACK_PEAK_SEEKING:
                    self.state = SEEKING
                    self.hand_back_seeker.start(self.reference)
                    if st.peak_estimate_fraction > 0.0:
                        to = min(st.peak_estimate_fraction * self.peak_estimate(), abs(s_d))
                        self._climb_to = to if to > abs(self.reference) + st.settle_band else math.nan  # clearly above
            return self.reference, 0.0
        if self.state == SEEKING:  # the seeker climbs to the peak; near s_d the ramp takes over
            seeker = self.hand_back_seeker
            ref, rate = seeker.step(omega_rad_s, torque_nm, s_d, s_d_rate_1_s, dt_s)
            if not (math.isfinite(omega_rad_s) and math.isfinite(torque_nm)):
                self.state = RAMPING  # a caller without omega and T_N: the ramp hand-back
                seeker.reset()
            elif not (math.isfinite(ref) and math.isfinite(seeker.s_star)):  # its observer restarted
                seeker.start(self.reference)
                return self.reference, 0.0
            else:
                if self._climb_to > seeker.s_star:  # climb at the ramp's rate to the estimated peak's fraction
                    step = min(st.ramp_rate_1_s * dt_s, self._climb_to - seeker.s_star)
                    seeker.s_star += step
                    ref += sign * step
                    rate += sign * step / dt_s
                else:
                    self._climb_to = math.nan
                self.reference = ref
                if seeker.s_star < abs(s_d) - st.settle_band:
                    return ref, rate
                self.state = RAMPING  # from where the seeker is
                seeker.reset()
        # ramping back to s_d
        step = st.ramp_rate_1_s * dt_s
        gap = s_d - self.reference
        if abs(gap) <= step:
            self.state, self.reason, self.reference = NORMAL, "", math.nan
            return s_d, s_d_rate_1_s
        self.reference += math.copysign(step, gap)
        return self.reference, math.copysign(st.ramp_rate_1_s, gap)
