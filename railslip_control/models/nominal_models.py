# SPDX-License-Identifier: Apache-2.0
"""The controller's nominal plant knowledge: eq. (8) and the regressors (13) and (48).

Eq. (8) asks for approximate, linearly parameterised models of the three unknown functions::

    mu_mdl(s)    = theta_mu^T xi_mu(s)      adhesion coefficient [-]
    T_fmdl(omega) = theta_T^T xi_T(omega)    rotational friction torque [N m]
    F_fmdl(v)    = theta_F^T xi_F(v)        running resistance [N]

railslip uses, as Sec. 3 does, the curve (59) for mu_0 (or a trained TSK model, eqs. (9)-(12)),
friction proportional to the wheel speed, and resistance linear in v and v^2:

    T_f0(omega) = b_T0 omega
    F_f0(v)     = c_F0 sign(v) + a_F0 v + b_F0 v |v|   (odd in v: it opposes motion either way;
                                                          c_F0 is Davis' constant term, 0 for EP07)

The adaptive parameters theta_f = [c_mu, c_f1, c_f2] of (13)/(48) scale these nominal models;
theta_f = [1, 1, 1] means "the nominal model is exact".

Sign conventions (shared with railslip_sim): omega > 0 and v > 0 forward; T_N > 0 drives the
wheel forward; traction in forward motion has s > 0, braking s < 0. T_f and F_f have the sign
of omega and v respectively (they oppose motion).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Protocol

from railslip_control.checks import check_positive
from railslip_control.models.adhesion import AdhesionCurve59

STANDARD_GRAVITY_M_S2 = 9.80665


class AdhesionModel(Protocol):
    """Anything that gives mu(s) for a scalar slip: eq. (59) or the TSK model (11)."""

    def mu(self, s: float) -> float: ...


@dataclass(frozen=True)
class NominalModel:
    """Nominal vehicle data and disturbance models known to the controller.

    Attributes
    ----------
    wheel_radius_m : float
        R [m] of eq. (1).
    wheel_inertia_kg_m2 : float
        J [kg m^2] of eq. (1), wheel set and rotor referred to the wheel.
    mass_kg : float
        M [kg] of eq. (2), vehicle mass carried by the driven axle.
    normal_force_n : float | None
        N_0 [N], nominal normal force; None means M g.
    adhesion : AdhesionModel
        mu_0(s), the nominal adhesion curve.
    friction_coeff_nm_s_rad : float
        b_T0 in T_f0 = b_T0 omega [N m s/rad].
    resistance_linear_n_s_m : float
        a_F0 in F_f0 = a_F0 v + b_F0 v|v| [N s/m].
    resistance_quadratic_n_s2_m2 : float
        b_F0 [N s^2/m^2].
    resistance_constant_n : float
        c_F0 [N], a constant (Coulomb-like) resistance, e.g. a load torque on the lab rig.
    """

    wheel_radius_m: float = 0.625
    wheel_inertia_kg_m2: float = 60.0
    mass_kg: float = 20_000.0
    normal_force_n: float | None = None
    adhesion: AdhesionModel = field(default_factory=AdhesionCurve59)
    friction_coeff_nm_s_rad: float = 20.0
    resistance_linear_n_s_m: float = 150.0
    resistance_quadratic_n_s2_m2: float = 6.0
    resistance_constant_n: float = 0.0

    def __post_init__(self) -> None:
        check_positive(self, ("wheel_radius_m", "wheel_inertia_kg_m2", "mass_kg"))
        if self.normal_force_n is not None and not (
            math.isfinite(self.normal_force_n) and self.normal_force_n > 0.0
        ):
            raise ValueError(f"NominalModel.normal_force_n must be > 0, got {self.normal_force_n!r}")

    @functools.cached_property  # read in every control step (xi_f); the dataclass is frozen
    def n0(self) -> float:
        """N_0 [N]: the given nominal normal force, or M g."""
        if self.normal_force_n is not None:
            return self.normal_force_n
        return self.mass_kg * STANDARD_GRAVITY_M_S2

    @functools.cached_property  # read in every control step (xi_f); the dataclass is frozen
    def inertia_terms(self) -> tuple[float, float, float]:
        """(R^2/J, -R/J, -R^2/J - 1/M): the constant factors of the regressors (13) and (48)."""
        r, j, m = self.wheel_radius_m, self.wheel_inertia_kg_m2, self.mass_kg
        return r * r / j, -r / j, -r * r / j - 1.0 / m

    def mu0(self, s: float) -> float:
        """theta_mu0^T xi_mu(s) of (8): the nominal adhesion coefficient [-]."""
        return self.adhesion.mu(s)

    def friction_torque0(self, omega_rad_s: float) -> float:
        """theta_T0^T xi_T(omega) of (8): nominal friction torque [N m]."""
        return self.friction_coeff_nm_s_rad * omega_rad_s

    def resistance_force0(self, v_m_s: float) -> float:
        """theta_F0^T xi_F(v) of (8): nominal running resistance [N]."""
        drag = v_m_s * (self.resistance_linear_n_s_m + self.resistance_quadratic_n_s2_m2 * abs(v_m_s))
        if self.resistance_constant_n and v_m_s != 0.0:
            drag += math.copysign(self.resistance_constant_n, v_m_s)
        return drag


def xi_f_slip(
    model: NominalModel, s: float, omega_rad_s: float, v_m_s: float
) -> tuple[float, float, float]:
    """Regressor xi_f of eq. (13), slip tracking [1/s each]::

        xi_f = [ -(1/v) (R^2/J + (s+1)/M) N_0 mu_0(s),
                 -(R/(J v)) T_f0(omega),
                  (s+1)/(M v) F_f0(v) ]

    Requires v != 0; callers guard with the velocity band.
    """
    r2_j, neg_r_j, _ = model.inertia_terms  # R^2/J, -R/J
    inv_v = 1.0 / v_m_s
    s1_m = (s + 1.0) / model.mass_kg  # (s+1)/M
    return (
        -inv_v * (r2_j + s1_m) * model.n0 * model.adhesion.mu(s),  # mu_0(s) of (8)
        neg_r_j * inv_v * (model.friction_coeff_nm_s_rad * omega_rad_s),  # T_f0(omega) of (8), written out
        s1_m * inv_v * model.resistance_force0(v_m_s),
    )


def xi_f_slip_velocity(
    model: NominalModel, s: float, omega_rad_s: float, v_m_s: float
) -> tuple[float, float, float]:
    """Regressor xi_f of eq. (48), slip-velocity tracking [m/s^2 each]::

        xi_f = [ (-R^2/J - 1/M) N_0 mu_0(s),  -(R/J) T_f0(omega),  (1/M) F_f0(v) ]

    mu_0 still needs the slip s, so (48) too is only meaningful inside the velocity band.
    """
    _, neg_r_j, neg_r2_j_1_m = model.inertia_terms  # -R/J, -R^2/J - 1/M
    return (
        neg_r2_j_1_m * model.n0 * model.adhesion.mu(s),  # mu_0(s) of (8)
        neg_r_j * (model.friction_coeff_nm_s_rad * omega_rad_s),  # T_f0(omega) of (8), written out
        model.resistance_force0(v_m_s) / model.mass_kg,
    )


def slip(omega_rad_s: float, v_m_s: float, wheel_radius_m: float) -> float:
    """Eq. (4): s = (omega R - v)/v [-]. Undefined at v = 0: callers guard with the band."""
    return (omega_rad_s * wheel_radius_m - v_m_s) / v_m_s
