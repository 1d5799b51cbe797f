# SPDX-License-Identifier: Apache-2.0
"""The laboratory stand of Sec. 3: a friction gear driven by a permanent-magnet synchronous motor.

Datasheet
=========

A driving wheel (radius R_1) on the shaft of a PMSM is pressed with the normal force N against a
receiving wheel (radius R_2) on a second PMSM that acts as the load. Gear ratio n = R_2/R_1 (the
receiving wheel turns n times slower). Slip is taken between the two surface speeds, so the
receiving wheel's surface speed plays the vehicle velocity::

    s = (omega_1 R_1 - omega_2 R_2) / (omega_2 R_2),     v = omega_2 R_2

Equations::

    J_1 domega_1/dt = T_e - R_1 F_a - b_1 omega_1                   driving wheel + rotor
    J_2 domega_2/dt = R_2 F_a - T_L - b_2 omega_2                   receiving wheel + load rotor
    F_a = mu(s) N,  mu from eq. (59) with its maximum at s_max = 0.2 (the paper: "s ~ 0.2")

    driving PMSM in the rotor (dq) frame, omega_e = p omega_1:
    L_d di_d/dt = u_d - R_s i_d + omega_e L_q i_q
    L_q di_q/dt = u_q - R_s i_q - omega_e (L_d i_d + psi)
    T_e = 1.5 p (psi i_q + (L_d - L_q) i_d i_q)

    inner PI current loop (the inverter's field-oriented control), references
    i_d* = 0, i_q* = T_z / (1.5 p psi), gains k_p = L omega_c, k_i = R_s omega_c (bandwidth
    omega_c), decoupling of the omega_e terms, voltages clipped to |u| <= U_dc / sqrt(3).

    load (receiving PMSM): ``load_mode = "torque"``: T_L = load_torque_nm (constant);
    ``"speed"``: T_L = k_load (omega_2 - omega_2_ref), a speed-controlled brake.

State ``x``

=====  =========  ======  ===============================================
index  name       unit    meaning (sign: > 0 driving forward)
=====  =========  ======  ===============================================
0      omega_1    rad/s   driving wheel
1      omega_2    rad/s   receiving wheel
2      i_d        A       d-axis current
3      i_q        A       q-axis current
4      z_d        A s     current-loop integrator, d axis
5      z_q        A s     current-loop integrator, q axis
6      x          m       distance rolled by the receiving wheel
=====  =========  ======  ===============================================

Input T_z [N m]: the torque command of the controller, ZOH over the control period (50 us, as
the paper's dSpace 1103). Outputs: encoder speeds of both wheels (quantised, ``speed_quantum``),
the measured currents i_d, i_q, the vehicle velocity v = omega_2 R_2.

Parameters (our choice, plausible for a ~3 kW lab machine): p = 4, psi = 0.1 Wb, L_d = L_q =
2 mH (surface magnets), R_s = 0.4 Ohm, U_dc = 300 V, rated 15 A -> 9 N m, 3000 rpm; R_1 = 0.05 m,
R_2 = 0.10 m; J_1 = 0.004 kg m^2, J_2 = 0.2 kg m^2 (a flywheel standing in for the vehicle);
N = 300 N; mu_max = 0.3 at s_max = 0.2; T_L = 3 N m; current-loop bandwidth 3000 rad/s. Fixed-step
RK4 at 10 us.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from railslip_control.checks import check_positive
from railslip_control.models.adhesion import AdhesionCurve59
from railslip_msgs_py.contract.parameters import param
from railslip_sim.plants import compiled
from railslip_sim.plants.protocol import IntegratedPlant, Measurement, PlantEntry, Truth
from railslip_sim.plants.sensors import _round


@dataclass(frozen=True)
class PMSMRigParams:
    pole_pairs: int = 4
    flux_linkage_wb: float = 0.1
    inductance_d_h: float = 2e-3
    inductance_q_h: float = 2e-3
    stator_resistance_ohm: float = 0.4
    dc_link_v: float = 300.0
    current_limit_a: float = 25.0
    current_loop_bandwidth_rad_s: float = 3000.0
    driving_radius_m: float = 0.05
    receiving_radius_m: float = 0.10
    driving_inertia_kg_m2: float = 0.004
    receiving_inertia_kg_m2: float = 0.2
    driving_friction_nm_s_rad: float = 1e-4
    receiving_friction_nm_s_rad: float = 2e-3
    normal_force_n: float = 300.0
    normal_force_oscillation: float = 0.0
    normal_force_frequency_hz: float = 5.0
    adhesion: AdhesionCurve59 = field(default_factory=lambda: AdhesionCurve59(0.3, 0.2, 2.0))
    load_mode: str = "torque"
    load_torque_nm: float = 3.0
    load_gain_nm_s_rad: float = 0.5
    load_speed_ref_rad_s: float = 20.0
    speed_quantum_rad_s: float = 0.05
    current_noise_a: float = 0.0
    slip_regularisation_m_s: float = 0.05
    plant_step_s: float = 1e-5

    def __post_init__(self) -> None:
        check_positive(self, ("flux_linkage_wb", "inductance_d_h", "inductance_q_h", "stator_resistance_ohm",
                              "dc_link_v", "current_limit_a", "current_loop_bandwidth_rad_s", "driving_radius_m",
                              "receiving_radius_m", "driving_inertia_kg_m2", "receiving_inertia_kg_m2",
                              "normal_force_n", "slip_regularisation_m_s", "plant_step_s"))
        if self.load_mode not in ("torque", "speed"):
            raise ValueError(f"PMSMRigParams.load_mode must be 'torque' or 'speed', got {self.load_mode!r}")
        if self.pole_pairs < 1:
            raise ValueError("PMSMRigParams.pole_pairs must be >= 1")

    @property
    def gear_ratio(self) -> float:
        """n = R_2 / R_1: driving-wheel turns per receiving-wheel turn at zero slip."""
        return self.receiving_radius_m / self.driving_radius_m

    @property
    def equivalent_mass_kg(self) -> float:
        """The receiving side seen at its surface, J_2 / R_2^2: the controller's M."""
        return self.receiving_inertia_kg_m2 / self.receiving_radius_m**2

    @property
    def torque_per_amp_nm_a(self) -> float:
        return 1.5 * self.pole_pairs * self.flux_linkage_wb

    def normal_force(self, t_s: float) -> float:
        return self.normal_force_n * (1.0 + self.normal_force_oscillation
                                      * math.sin(2.0 * math.pi * self.normal_force_frequency_hz * t_s))

    def slip(self, omega_1: float, omega_2: float) -> float:
        """The rig's slip between the two surface speeds [-]."""
        v = omega_2 * self.receiving_radius_m
        den = v if abs(v) >= self.slip_regularisation_m_s else math.copysign(self.slip_regularisation_m_s, v)
        return (omega_1 * self.driving_radius_m - v) / den

    def torque(self, i_d: float, i_q: float) -> float:
        """T_e = 1.5 p (psi i_q + (L_d - L_q) i_d i_q) [N m]."""
        return 1.5 * self.pole_pairs * (self.flux_linkage_wb * i_q
                                        + (self.inductance_d_h - self.inductance_q_h) * i_d * i_q)


def rig_rhs(t_s: float, x, t_z: float, p: PMSMRigParams) -> tuple[float, ...]:
    """Right-hand side of the datasheet's equations (mechanics, dq currents, current-loop PI)."""
    omega_1, omega_2, i_d, i_q, z_d, z_q = x[0], x[1], x[2], x[3], x[4], x[5]
    f_a = p.adhesion.mu(p.slip(omega_1, omega_2)) * p.normal_force(t_s)
    t_e = p.torque(i_d, i_q)
    if p.load_mode == "torque":
        t_load = p.load_torque_nm if omega_2 > 0.0 else 0.0
    else:
        t_load = p.load_gain_nm_s_rad * (omega_2 - p.load_speed_ref_rad_s)
    d_omega_1 = (t_e - p.driving_radius_m * f_a - p.driving_friction_nm_s_rad * omega_1) / p.driving_inertia_kg_m2
    d_omega_2 = (p.receiving_radius_m * f_a - t_load - p.receiving_friction_nm_s_rad * omega_2) \
        / p.receiving_inertia_kg_m2
    # the inverter's PI current loop with decoupling
    omega_e = p.pole_pairs * omega_1
    i_q_ref = max(-p.current_limit_a, min(p.current_limit_a, t_z / p.torque_per_amp_nm_a))
    e_d, e_q = -i_d, i_q_ref - i_q
    kp_d, kp_q = p.inductance_d_h * p.current_loop_bandwidth_rad_s, p.inductance_q_h * p.current_loop_bandwidth_rad_s
    ki = p.stator_resistance_ohm * p.current_loop_bandwidth_rad_s
    u_d = kp_d * e_d + ki * z_d - omega_e * p.inductance_q_h * i_q
    u_q = kp_q * e_q + ki * z_q + omega_e * (p.inductance_d_h * i_d + p.flux_linkage_wb)
    u_max = p.dc_link_v / math.sqrt(3.0)
    u_d = max(-u_max, min(u_max, u_d))
    u_q = max(-u_max, min(u_max, u_q))
    d_i_d = (u_d - p.stator_resistance_ohm * i_d + omega_e * p.inductance_q_h * i_q) / p.inductance_d_h
    d_i_q = (u_q - p.stator_resistance_ohm * i_q - omega_e * (p.inductance_d_h * i_d + p.flux_linkage_wb)) \
        / p.inductance_q_h
    return d_omega_1, d_omega_2, d_i_d, d_i_q, e_d, e_q, omega_2 * p.receiving_radius_m


class PMSMRig(IntegratedPlant):
    """The friction-gear rig (module datasheet), a :class:`~railslip_sim.plants.protocol.Plant`."""

    rhs = staticmethod(rig_rhs)

    def __init__(self, params: PMSMRigParams | None = None, seed: int = 0) -> None:
        self.params = params or PMSMRigParams()
        self.seed = seed
        self.reset()

    def reset(self, v0_m_s: float = 2.0, s0: float = 0.05, torque_nm: float | None = None,
              seed: int | None = None) -> None:
        p = self.params
        if seed is not None:
            self.seed = seed
        self.rng = np.random.default_rng(self.seed)
        self.t_s = 0.0
        omega_2 = v0_m_s / p.receiving_radius_m
        omega_1 = v0_m_s * (1.0 + s0) / p.driving_radius_m
        if torque_nm is None:  # driving wheel in torque equilibrium
            torque_nm = p.driving_radius_m * p.adhesion.mu(s0) * p.normal_force(0.0) + p.driving_friction_nm_s_rad * omega_1
        i_q = torque_nm / p.torque_per_amp_nm_a
        ki = p.stator_resistance_ohm * p.current_loop_bandwidth_rad_s
        # integrator that holds i_q in steady state: u_q = R i_q + omega_e psi, kp e + ki z + ff = u
        z_q = (p.stator_resistance_ohm * i_q) / ki
        self.x = [omega_1, omega_2, 0.0, i_q, 0.0, z_q, 0.0]
        self.command_nm = float(torque_nm)
        self.last_currents = (0.0, i_q)

    _packed: tuple | None = None  # (params, compiled.rig_pack(params)) for compiled_rk4

    def _pack(self):
        if self._packed is None or self._packed[0] is not self.params:
            self._packed = (self.params, compiled.rig_pack(self.params))
        return self._packed[1]

    def compiled_rk4(self, u: float, h: float, n: int) -> list[float] | None:
        """:func:`~railslip_sim.plants.compiled.rig_rk4`: rig_rhs and rk4 compiled (same results)."""
        pv = self._pack()
        return None if pv is None else compiled.rig_rk4(self.t_s, np.array(self.x), u, h, n, pv).tolist()

    def compiled_derivatives(self, t_s: float, x, u: float) -> list[float] | None:
        pv = self._pack()
        return None if pv is None else compiled.rig_derivatives(t_s, np.array(x), u, pv).tolist()

    @property
    def velocity_m_s(self) -> float:
        """v = omega_2 R_2, the receiving wheel's surface speed."""
        return self.x[1] * self.params.receiving_radius_m

    def currents(self) -> tuple[float, float]:
        """Measured (i_d, i_q) [A]."""
        noise = self.params.current_noise_a
        i_d, i_q = self.x[2], self.x[3]
        if noise > 0.0:
            i_d += noise * self.rng.standard_normal()
            i_q += noise * self.rng.standard_normal()
        return i_d, i_q

    def _quantise(self, omega: float) -> float:
        q = self.params.speed_quantum_rad_s
        return q * _round(omega / q) if q > 0.0 else omega  # a diverged omega: itself, not int()'s ValueError

    def measure(self) -> Measurement:
        p = self.params
        omega_1, omega_2 = self._quantise(self.x[0]), self._quantise(self.x[1])
        accel = self.derivatives(self.t_s, self.x, self.command_nm)[1] * p.receiving_radius_m
        i_d, i_q = self.currents()
        self.last_currents = (i_d, i_q)
        return Measurement(self.t_s, omega_1, omega_2 * p.receiving_radius_m, accel, p.torque(i_d, i_q),
                           motor_current_a=(i_q, i_d))

    def truth(self) -> Truth:
        p = self.params
        omega_1, omega_2 = self.x[0], self.x[1]
        s = p.slip(omega_1, omega_2)
        n = p.normal_force(self.t_s)
        mu = p.adhesion.mu(s)
        return Truth(t_s=self.t_s, wheel_speed_rad_s=omega_1, velocity_m_s=omega_2 * p.receiving_radius_m,
                     torque_nm=p.torque(self.x[2], self.x[3]), slip=s, mu=mu, adhesion_force_n=mu * n,
                     normal_force_n=n, available_force_n=p.adhesion.mu_max * n,
                     friction_torque_nm=p.driving_friction_nm_s_rad * omega_1,
                     resistance_force_n=p.load_torque_nm / p.receiving_radius_m, distance_m=self.x[6])


# -- the rig's scenario parameters (``rig.*``) and its registry entry ------------------------------
_D = PMSMRigParams()
_POSITIVE = dict(lo=0.0, lo_open=True)
_MEANING = {  # field: (unit, meaning, range)
    "pole_pairs": ("-", "p, pole pairs of the driving PMSM", dict(lo=1)),
    "flux_linkage_wb": ("Wb", "psi, magnet flux linkage", _POSITIVE),
    "inductance_d_h": ("H", "L_d", _POSITIVE),
    "inductance_q_h": ("H", "L_q", _POSITIVE),
    "stator_resistance_ohm": ("Ohm", "R_s", _POSITIVE),
    "dc_link_v": ("V", "U_dc; the voltages are clipped to U_dc / sqrt(3)", _POSITIVE),
    "current_limit_a": ("A", "|i_q*| limit of the inverter", _POSITIVE),
    "current_loop_bandwidth_rad_s": ("rad/s", "omega_c of the inverter's PI current loop", _POSITIVE),
    "driving_radius_m": ("m", "R_1, driving wheel (its speed is wheel_speed)", _POSITIVE),
    "receiving_radius_m": ("m", "R_2, receiving wheel (its surface speed is the velocity)", _POSITIVE),
    "driving_inertia_kg_m2": ("kg m^2", "J_1, driving wheel + rotor", _POSITIVE),
    "receiving_inertia_kg_m2": ("kg m^2", "J_2, receiving wheel + load rotor + flywheel", _POSITIVE),
    "driving_friction_nm_s_rad": ("N m s/rad", "b_1, viscous friction of the driving side", dict(lo=0.0)),
    "receiving_friction_nm_s_rad": ("N m s/rad", "b_2, viscous friction of the receiving side", dict(lo=0.0)),
    "normal_force_n": ("N", "N, the force pressing the wheels together", _POSITIVE),
    "normal_force_oscillation": ("-", "relative amplitude of N(t), < 1", dict(lo=0.0)),
    "normal_force_frequency_hz": ("Hz", "frequency of N(t)", dict(lo=0.0)),
    "load_mode": ("-", "torque: T_L constant; speed: T_L = k_load (omega_2 - omega_2_ref)",
                  dict(choices=("torque", "speed"))),
    "load_torque_nm": ("N m", "T_L (load_mode torque)", dict(lo=0.0)),
    "load_gain_nm_s_rad": ("N m s/rad", "k_load (load_mode speed)", dict(lo=0.0)),
    "load_speed_ref_rad_s": ("rad/s", "omega_2_ref (load_mode speed)", {}),
    "speed_quantum_rad_s": ("rad/s", "encoder resolution of both wheel speeds; 0: none", dict(lo=0.0)),
    "current_noise_a": ("A", "standard deviation of the noise on the measured i_d, i_q", dict(lo=0.0)),
    "slip_regularisation_m_s": ("m/s", "|v| below which the slip's denominator is held", _POSITIVE),
    "plant_step_s": ("s", "RK4 step (10 us: the current loop is fast)", _POSITIVE),
}
_SCALARS = tuple(f.name for f in fields(PMSMRigParams) if f.name != "adhesion")

PARAMETERS = (
    *(param(f"rig.{name}", getattr(_D, name), _MEANING[name][0], _MEANING[name][1], **_MEANING[name][2])
      for name in _SCALARS),
    param("rig.adhesion.mu_max", _D.adhesion.mu_max, "-", "mu_max of the rig's curve (59)", lo=0.0, lo_open=True),
    param("rig.adhesion.s_max", _D.adhesion.s_max, "-", "s_max of the rig's curve (59)", lo=0.0, lo_open=True),
    param("rig.adhesion.kappa", _D.adhesion.kappa, "-", "kappa of the rig's curve (59)", lo=0.0, lo_open=True),
)


def build_params(v: dict[str, Any]) -> PMSMRigParams:
    """PMSMRigParams from the flat scenario values (``rig.*``, defaults filled in)."""
    rig = {name: v[f"rig.{name}"] for name in _SCALARS}
    rig["pole_pairs"] = int(rig["pole_pairs"])
    return PMSMRigParams(**rig, adhesion=AdhesionCurve59(
        float(v["rig.adhesion.mu_max"]), float(v["rig.adhesion.s_max"]), float(v["rig.adhesion.kappa"])))


ENTRY = PlantEntry(
    name="pmsm_rig", plant_class=PMSMRig, group="rig", parameters=PARAMETERS, build_params=build_params,
    make=lambda params, sensors, seed: PMSMRig(params, seed=seed),
    wheel_radius_m=lambda params: params.driving_radius_m, config_prefix="rig", plots=("run", "rig"))
