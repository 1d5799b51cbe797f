# SPDX-License-Identifier: Apache-2.0
"""The first (outer) adaptive loop: what differs between slip tracking and slip-velocity tracking.

Each class computes, for one sample, the tracking error, the regressor xi_f, the desired torque
T_Nd and the coupling term alpha that the torque loop adds. The adaptive law
d theta_f/dt = e Gamma xi_f - sigma ||e|| Gamma theta_f ((23), (39), (52), (56)) is the same for
both and lives in :mod:`railslip_control.laws.base`.
"""

from __future__ import annotations

from railslip_control.models.nominal_models import NominalModel, xi_f_slip, xi_f_slip_velocity


class SlipTracking:
    """Sec. 2.2, slip tracking, error e_s = s - s_d (6) [-].

    - xi_f: eq. (13)
    - T_Nd = (J v / R)(-theta_f^T xi_f + ds_d/dt - K e_s), eq. (16)
    - alpha = -e_s R / (J v), eq. (22) (also in (30) and (37))
    """

    name = "slip"
    adaptation_scaled = True  # adaptation_scale is (v/v_ref)^2 (the template reads this flag on its hot path)

    def __init__(self, model: NominalModel) -> None:
        self.model = model

    @staticmethod
    def adaptation_scale(v_m_s: float, reference_speed_m_s: float) -> float:
        """(v/v_ref)^2 when v_ref > 0, else 1 (see Gains.adaptation_reference_speed_m_s)."""
        if reference_speed_m_s > 0.0:
            ratio = v_m_s / reference_speed_m_s
            return ratio * ratio
        return 1.0

    def input_gain(self, v_m_s: float) -> float:
        """b = R/(J v) [1/(N m s)]: de_s/dt = b (T_N - T_Nd) - K e_s + ... (from (8), (16))."""
        m = self.model
        return m.wheel_radius_m / (m.wheel_inertia_kg_m2 * v_m_s)

    def outer(
        self, theta: list[float], k: float, s: float, omega_rad_s: float, v_m_s: float,
        accel_m_s2: float, s_d: float, s_d_rate_1_s: float,
    ) -> tuple[float, tuple[float, float, float], float, float]:
        """Return (e_s, xi_f, T_Nd [N m], alpha [N m/s])."""
        m = self.model
        e = s - s_d
        xi = xi_f_slip(m, s, omega_rad_s, v_m_s)
        (c_mu, c_f1, c_f2), (xi_1, xi_2, xi_3) = theta, xi
        f_hat = c_mu * xi_1 + c_f1 * xi_2 + c_f2 * xi_3
        jv_r = m.wheel_inertia_kg_m2 * v_m_s / m.wheel_radius_m
        t_nd = jv_r * (-f_hat + s_d_rate_1_s - k * e)
        alpha = -e / jv_r
        return e, xi, t_nd, alpha


class SlipVelocityTracking:
    """Sec. 2.3, slip-velocity tracking, v_s = s v = omega R - v (45), e_vs = v_s - s_d v [m/s].

    - xi_f: eq. (48)
    - dv_sd/dt = (ds_d/dt) v + s_d dv/dt, eq. (46): needs the vehicle acceleration
    - T_Nd = (J / R)(-theta_f^T xi_f + dv_sd/dt - K e_vs), eq. (49)
    - alpha = -e_vs R / J, eqs. (51), (53), (55)
    """

    name = "slip_velocity"
    adaptation_scaled = False  # adaptation_scale is always 1

    def __init__(self, model: NominalModel) -> None:
        self.model = model

    @staticmethod
    def adaptation_scale(v_m_s: float, reference_speed_m_s: float) -> float:
        """Always 1: xi_f of (48) carries no 1/v."""
        return 1.0

    def input_gain(self, v_m_s: float) -> float:
        """b = R/J [1/(kg m)]: de_vs/dt = b (T_N - T_Nd) - K e_vs + ... ((47), (49))."""
        m = self.model
        return m.wheel_radius_m / m.wheel_inertia_kg_m2

    def outer(
        self, theta: list[float], k: float, s: float, omega_rad_s: float, v_m_s: float,
        accel_m_s2: float, s_d: float, s_d_rate_1_s: float,
    ) -> tuple[float, tuple[float, float, float], float, float]:
        """Return (e_vs [m/s], xi_f, T_Nd [N m], alpha [N m/s])."""
        m = self.model
        e = (omega_rad_s * m.wheel_radius_m - v_m_s) - s_d * v_m_s
        xi = xi_f_slip_velocity(m, s, omega_rad_s, v_m_s)
        (c_mu, c_f1, c_f2), (xi_1, xi_2, xi_3) = theta, xi
        f_hat = c_mu * xi_1 + c_f1 * xi_2 + c_f2 * xi_3
        v_sd_rate = s_d_rate_1_s * v_m_s + s_d * accel_m_s2
        j_r = m.wheel_inertia_kg_m2 / m.wheel_radius_m
        t_nd = j_r * (-f_hat + v_sd_rate - k * e)
        alpha = -e / j_r
        return e, xi, t_nd, alpha
