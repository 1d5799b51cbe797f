# SPDX-License-Identifier: Apache-2.0
"""Baselines with the adaptive laws' interface (:class:`~railslip_control.laws.base.SlipLaw`),
to compare against on the same runs. All three use the same velocity band, guard and torque limit.

- :class:`~railslip_control.laws.pi_slip.SlipPI` (in pi_slip.py): PI on slip with anti-windup.
- :class:`ReadhesionTorqueReduction`: the classical anti-slip control the paper starts from
  (Sec. 1, ref. [3]): the command follows the driver's demand until excessive slip is detected
  (slip above ``slip_threshold`` beyond |s_d|, or a wheel-slip acceleration d(omega R - v)/dt
  above ``accel_threshold_m_s2``); then the torque is cut to ``cut_fraction`` of its value at
  once, held for ``hold_s``, and restored towards the demand at ``restore_rate_nm_s``.
- :class:`SlidingModeSlip`: sliding-mode slip control with a boundary layer (the paper's ref.
  [13] family): sliding variable e_s = s - s_d, the nominal equivalent torque of (16) with
  theta_f = 1 and no adaptation, plus a switching term smoothed inside |e_s| < phi::

      T_z = (J v / R)(-1^T xi_f + ds_d/dt - k_s sat(e_s / phi))

  Its chattering shows in the torque total variation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from railslip_control.checks import check_positive
from railslip_control.laws.base import SlipLaw
from railslip_control.laws.settings import Limits
from railslip_control.models.nominal_models import NominalModel, slip, xi_f_slip


@dataclass(frozen=True)
class ReadhesionSettings:
    demand_torque_nm: float = 60_000.0  # |T| the driver asks for (signed as s_d)
    slip_threshold: float = 0.02  # excessive slip: |s| > |s_d| + this [-]
    accel_threshold_m_s2: float = 3.0  # or d(omega R - v)/dt beyond this [m/s^2]
    cut_fraction: float = 0.6  # torque after a cut, as a fraction of the torque at detection
    hold_s: float = 0.2  # hold the reduced torque this long [s]
    restore_rate_nm_s: float = 20_000.0  # then ramp back towards the demand [N m/s]

    def __post_init__(self) -> None:
        check_positive(self, ("demand_torque_nm", "slip_threshold", "accel_threshold_m_s2", "cut_fraction",
                              "restore_rate_nm_s"))
        check_positive(self, ("hold_s",), allow_zero=True)
        if self.cut_fraction >= 1.0:
            raise ValueError("ReadhesionSettings.cut_fraction must be < 1")


class ReadhesionTorqueReduction(SlipLaw):
    name = "readhesion"
    uses_acceleration = True

    def __init__(self, model: NominalModel, settings: ReadhesionSettings, limits: Limits) -> None:
        super().__init__(model, settings, limits)

    def reset(self) -> None:
        super().reset()
        self.hold_left_s = 0.0
        self.last_slip_velocity = math.nan
        self.cuts = 0

    def _leave_band(self) -> None:
        self.last_slip_velocity = math.nan

    def _track(self, omega_rad_s, v_m_s, torque_nm, s_d, dt_s, accel_m_s2, s_d_rate_1_s) -> float:
        st = self.settings
        sign = 1.0 if s_d >= 0.0 else -1.0
        s = slip(omega_rad_s, v_m_s, self.model.wheel_radius_m)
        v_s = omega_rad_s * self.model.wheel_radius_m - v_m_s
        slip_accel = 0.0 if math.isnan(self.last_slip_velocity) else (v_s - self.last_slip_velocity) / dt_s
        self.last_slip_velocity = v_s
        excessive = sign * s > abs(s_d) + st.slip_threshold or sign * slip_accel > st.accel_threshold_m_s2
        command = self.command_nm if self._in_band else torque_nm  # its own command, never the braking safety's
        command = sign * max(0.0, sign * command)  # a torque reduction lies between 0 and the demand
        if excessive and self.hold_left_s <= 0.0:
            command *= st.cut_fraction
            self.hold_left_s = st.hold_s
            self.cuts += 1
        elif self.hold_left_s > 0.0:
            self.hold_left_s -= dt_s
        else:
            target = sign * st.demand_torque_nm
            step = st.restore_rate_nm_s * dt_s
            command += min(max(target - command, -step), step)
        self.s, self.s_d, self.error = s, s_d, s - s_d
        self._torque_nm = torque_nm
        return command

    def _adapt(self, raw_nm: float, t_z_nm: float, saturated: bool, dt_s: float) -> None:
        self.t_nd, self.torque_error = t_z_nm, self._torque_nm - t_z_nm


@dataclass(frozen=True)
class SlidingModeSettings:
    k_s: float = 400.0  # switching gain [1/s]
    boundary_layer: float = 0.01  # phi [-]: sat(e/phi) is linear inside |e| < phi

    def __post_init__(self) -> None:
        check_positive(self, ("k_s", "boundary_layer"))


class SlidingModeSlip(SlipLaw):
    name = "sliding_mode"

    def __init__(self, model: NominalModel, settings: SlidingModeSettings, limits: Limits) -> None:
        super().__init__(model, settings, limits)

    def _track(self, omega_rad_s, v_m_s, torque_nm, s_d, dt_s, accel_m_s2, s_d_rate_1_s) -> float:
        m, st = self.model, self.settings
        s = slip(omega_rad_s, v_m_s, m.wheel_radius_m)
        e = s - s_d
        xi = xi_f_slip(m, s, omega_rad_s, v_m_s)
        sat = max(-1.0, min(1.0, e / st.boundary_layer))
        self.s, self.s_d, self.error = s, s_d, e
        self._torque_nm = torque_nm
        return m.wheel_inertia_kg_m2 * v_m_s / m.wheel_radius_m * (-(xi[0] + xi[1] + xi[2]) + s_d_rate_1_s
                                                                    - st.k_s * sat)

    def _adapt(self, raw_nm: float, t_z_nm: float, saturated: bool, dt_s: float) -> None:
        self.t_nd, self.torque_error = t_z_nm, self._torque_nm - t_z_nm
