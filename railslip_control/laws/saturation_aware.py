# SPDX-License-Identifier: Apache-2.0
"""Saturation-aware Theorems 3 and 6: bounded command filter and compensated tracking errors.

Beyond the paper (issue 14). The paper's laws assume the drive delivers any T_z; a real drive
clips it at T_max and the lag (5) limits how fast T_N moves. With the paper-exact laws (still
selectable as ``theorem3``/``theorem6``) the adaptation is frozen while the command is clipped,
T_Nd is unbounded and the command filter (34) has no magnitude or rate limit: after a sudden loss
of adhesion they sit in a +-T_max relay cycle. These variants change three things, following
command-filtered backstepping (J. A. Farrell, M. Polycarpou, M. Sharma, W. Dong, "Command
Filtered Backstepping", IEEE Trans. Automatic Control 54(6), 1391-1395, 2009):

1. T_Nd is bounded to +-gamma_0 T_max and the command filter in magnitude and rate
   (:class:`~railslip_control.laws.torque_loops.BoundedCommandFilter`).
2. Compensating signals chi (Farrell et al., eq. (9)-(10) there) carry the part of the tracking
   error that the bounds cause::

       d chi_e/dt = -K chi_e + b (z - T_Nd,0) + b chi_T        b = R/(J v) (slip), R/J (slip velocity)
       d chi_T/dt = -K_FT chi_T + p_2 (T_z - T_z,0)             T_z,0 the unclipped command

   with T_Nd,0 the unbounded desired torque of (16)/(49); both chi are 0 while nothing is bounded.
3. The adaptive laws (39)/(56) and the coupling term alpha run on the compensated errors
   e_bar = e - chi_e and e_FT,bar = e_FT - chi_T, and are never frozen: what saturation does to
   the errors is not mistaken for a model error, and the model error the rail causes (c_mu after a
   drop) is still learnt while the drive is saturated.

The chi are integrated by forward Euler, as the adaptive laws are, and restart at 0 on entering
the velocity band. On entering the band the filter starts at the actual torque, z(0) = T_N(0)
(the paper: z(0) = T_Nd(0)), so that e_FT(0) = 0: with the paper's start the first samples carry a
torque error of the size of T_Nd - T_N, which the sigma-modification turns into a leak that drives
c_mu negative within a sample once the adaptation is no longer frozen.
"""

from __future__ import annotations

import math

from railslip_control.laws.base import AdaptiveSlipController
from railslip_control.laws.outer_loops import SlipTracking, SlipVelocityTracking
from railslip_control.laws.settings import Gains, Limits
from railslip_control.laws.torque_loops import BoundedCommandFilter
from railslip_control.models.nominal_models import NominalModel


class CompensatedCommandFilterController(AdaptiveSlipController):
    """Theorem 3/6 structure with the bounds and compensated errors of the module docstring."""

    loop_cls = BoundedCommandFilter

    def __init__(self, model: NominalModel, gains: Gains, limits: Limits) -> None:
        self.limits = limits
        super().__init__(model, gains, limits)

    def _make_loop(self, gains: Gains):
        return BoundedCommandFilter(gains, self.limits.torque_max_nm)

    def reset(self) -> None:
        super().reset()
        self.chi_e = 0.0
        self.chi_t = 0.0
        self.t_nd_unbounded = math.nan

    def state_finite(self) -> bool:
        return super().state_finite() and math.isfinite(self.chi_e) and math.isfinite(self.chi_t) and (
            math.isfinite(self.loop.filter.y))

    def _track(self, omega_rad_s, v_m_s, torque_nm, s_d, dt_s, accel_m_s2, s_d_rate_1_s) -> float:
        v_m_s, s, (e, xi, t_nd0, _) = self._outer(omega_rad_s, v_m_s, s_d, dt_s, accel_m_s2, s_d_rate_1_s)
        loop = self.loop
        t_nd = loop.bound(t_nd0)
        if not self._in_band:  # bumpless: z starts at the actual torque, so e_FT(0) = 0
            loop.reset(loop.bound(torque_nm))
            self.chi_e = self.chi_t = 0.0
            self._in_band = True
        b = self.tracking.input_gain(v_m_s)
        e_bar = e - self.chi_e
        alpha = -e_bar * b  # (22)/(37): alpha = -e R/(J v), on the compensated error
        t_z, e_ft, xi_ft = loop.command_dt(t_nd, torque_nm, alpha, self.a, dt_s)
        self._sample = (v_m_s, e, xi, e_ft, xi_ft, b, t_nd0, loop.filter.y)
        self.s, self.s_d, self.error, self.t_nd, self.torque_error, self.xi_f = s, s_d, e, t_nd, e_ft, xi
        self.t_nd_unbounded = t_nd0
        return t_z

    def _adapt(self, raw_nm: float, t_z_nm: float, saturated: bool, dt_s: float) -> None:
        v_m_s, e, xi, e_ft, xi_ft, b, t_nd0, z = self._sample
        g = self.gains
        e_bar, e_ft_bar = e - self.chi_e, e_ft - self.chi_t
        leak = g.sigma * math.sqrt(e_bar * e_bar + (e_ft_bar / g.torque_error_scale_nm) ** 2)
        th, gm = self.theta, g.gamma
        rate = dt_s * self.tracking.adaptation_scale(v_m_s, g.adaptation_reference_speed_m_s)
        for i in range(3):
            th[i] += rate * gm[i] * (e_bar * xi[i] - leak * th[i])
        self._adapt_harmonic(e_bar, xi[0], leak, rate)
        a, up = self.a, g.upsilon
        for i in range(2):
            a[i] += dt_s * up[i] * (e_ft_bar * xi_ft[i] - leak * a[i])
        # compensating signals (module docstring, item 2), forward Euler
        chi_e, chi_t = self.chi_e, self.chi_t
        self.chi_e = chi_e + dt_s * (-g.k * chi_e + b * (z - t_nd0) + b * chi_t)
        self.chi_t = chi_t + dt_s * (-g.k_ft * chi_t + g.p2 * (t_z_nm - raw_nm))
        self.loop.advance(self.t_nd, dt_s)
        self._advance_harmonic(g.harmonic_hz, dt_s)


class Theorem3CFB(CompensatedCommandFilterController):
    """Theorem 3 (slip tracking, command filter), saturation-aware: see the module docstring."""

    name = "theorem3_cfb"
    tracking_cls = SlipTracking


class Theorem6CFB(CompensatedCommandFilterController):
    """Theorem 6 (slip-velocity tracking, command filter), saturation-aware."""

    name = "theorem6_cfb"
    tracking_cls = SlipVelocityTracking


SATURATION_AWARE_LAWS = {cls.name: cls for cls in (Theorem3CFB, Theorem6CFB)}
