# SPDX-License-Identifier: Apache-2.0
"""The first (outer) adaptive loop: what differs between slip tracking and slip-velocity tracking.

Each class computes, for one sample, the tracking error, the regressor xi_f, the desired torque
T_Nd and the coupling term alpha that the torque loop adds. The adaptive law
d theta_f/dt = e Gamma xi_f - sigma ||e|| Gamma theta_f ((23), (39), (52), (56)) is the same for
both and lives in :mod:`railslip_control.laws.base`.
"""

from __future__ import annotations

import math

from railslip_control.models.nominal_models import NominalModel


class _Tracking:
    """What both outer loops read of the nominal model (8): its constants, read once.

    The tracking is built afresh with the model on every retune, so these never go stale; a field
    of the frozen NominalModel costs a read several times a plain attribute's, and the regressors
    (13)/(48) read a dozen every step. The regressors are written out in :meth:`outer` with them
    (``nominal_models.xi_f_slip``/``xi_f_slip_velocity`` are the same arithmetic, held equal bit for
    bit by tests/unit/test_closed_form.py)."""

    def __init__(self, model: NominalModel) -> None:
        self.model = model
        self.wheel_radius_m, self.wheel_inertia_kg_m2, self.mass_kg = (
            model.wheel_radius_m, model.wheel_inertia_kg_m2, model.mass_kg)
        self._r2_j, self._neg_r_j, self._neg_r2_j_1_m = model.inertia_terms  # R^2/J, -R/J, -R^2/J - 1/M
        self._n0 = model.n0  # N_0
        self._mu0 = model.adhesion.mu  # mu_0(s) of (8)
        self._b_t0 = model.friction_coeff_nm_s_rad  # T_f0 = b_T0 omega
        self._a_f0, self._b_f0, self._c_f0 = (  # F_f0 = c_F0 sign(v) + a_F0 v + b_F0 v |v|
            model.resistance_linear_n_s_m, model.resistance_quadratic_n_s2_m2, model.resistance_constant_n)


class SlipTracking(_Tracking):
    """Sec. 2.2, slip tracking, error e_s = s - s_d (6) [-].

    - xi_f: eq. (13)
    - T_Nd = (J v / R)(-theta_f^T xi_f + ds_d/dt - K e_s), eq. (16)
    - alpha = -e_s R / (J v), eq. (22) (also in (30) and (37))
    """

    name = "slip"
    adaptation_scaled = True  # adaptation_scale is (v/v_ref)^2 (the template reads this flag on its hot path)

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
        e = s - s_d  # e_s (6)
        # xi_f of (13) = [-(1/v)(R^2/J + (s+1)/M) N_0 mu_0(s), -(R/(J v)) T_f0(omega), (s+1)/(M v) F_f0(v)]
        inv_v = 1.0 / v_m_s
        s1_m = (s + 1.0) / self.mass_kg  # (s+1)/M
        xi_1 = -inv_v * (self._r2_j + s1_m) * self._n0 * self._mu0(s)
        xi_2 = self._neg_r_j * inv_v * (self._b_t0 * omega_rad_s)
        f_f0 = v_m_s * (self._a_f0 + self._b_f0 * abs(v_m_s))  # F_f0(v) of (8), as resistance_force0
        if self._c_f0 and v_m_s != 0.0:
            f_f0 += math.copysign(self._c_f0, v_m_s)
        xi_3 = s1_m * inv_v * f_f0
        c_mu, c_f1, c_f2 = theta
        f_hat = c_mu * xi_1 + c_f1 * xi_2 + c_f2 * xi_3  # theta_f^T xi_f
        jv_r = self.wheel_inertia_kg_m2 * v_m_s / self.wheel_radius_m
        t_nd = jv_r * (-f_hat + s_d_rate_1_s - k * e)  # (16)
        alpha = -e / jv_r  # (22)
        return e, (xi_1, xi_2, xi_3), t_nd, alpha


class SlipVelocityTracking(_Tracking):
    """Sec. 2.3, slip-velocity tracking, v_s = s v = omega R - v (45), e_vs = v_s - s_d v [m/s].

    - xi_f: eq. (48)
    - dv_sd/dt = (ds_d/dt) v + s_d dv/dt, eq. (46): needs the vehicle acceleration
    - T_Nd = (J / R)(-theta_f^T xi_f + dv_sd/dt - K e_vs), eq. (49)
    - alpha = -e_vs R / J, eqs. (51), (53), (55)
    """

    name = "slip_velocity"
    adaptation_scaled = False  # adaptation_scale is always 1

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
        e = (omega_rad_s * self.wheel_radius_m - v_m_s) - s_d * v_m_s  # e_vs (45)
        # xi_f of (48) = [(-R^2/J - 1/M) N_0 mu_0(s), -(R/J) T_f0(omega), (1/M) F_f0(v)]
        xi_1 = self._neg_r2_j_1_m * self._n0 * self._mu0(s)
        xi_2 = self._neg_r_j * (self._b_t0 * omega_rad_s)
        f_f0 = v_m_s * (self._a_f0 + self._b_f0 * abs(v_m_s))  # F_f0(v) of (8), as resistance_force0
        if self._c_f0 and v_m_s != 0.0:
            f_f0 += math.copysign(self._c_f0, v_m_s)
        xi_3 = f_f0 / self.mass_kg
        c_mu, c_f1, c_f2 = theta
        f_hat = c_mu * xi_1 + c_f1 * xi_2 + c_f2 * xi_3  # theta_f^T xi_f
        v_sd_rate = s_d_rate_1_s * v_m_s + s_d * accel_m_s2  # (46)
        j_r = self.wheel_inertia_kg_m2 / self.wheel_radius_m
        t_nd = j_r * (-f_hat + v_sd_rate - k * e)  # (49)
        alpha = -e / j_r  # (51), (53), (55)
        return e, (xi_1, xi_2, xi_3), t_nd, alpha
