# SPDX-License-Identifier: Apache-2.0
"""A Bo'Bo' locomotive (the EP07 the package is named after): one vehicle mass, four driven axles.

Beyond the paper (which models one bogie as one mass and one wheel, Sec. 3): the same wheel-rail
equations (1)-(5) written once per axle, all four axles driving one vehicle mass, with the axle
loads shifted by the tractive effort and a contaminated stretch of rail that the leading axles
clean for the ones behind (issue 17).

Datasheet
=========

Axles are numbered i = 1..4 from the front (axle 1 leads when moving forward). Equations::

    J_i  dω_i/dt   = T_N,i - R F_a,i - T_f(ω_i)                              (1) per axle
    M_e  dv/dt     = Σ_i F_a,i - F_f(v) - F_t(v) - (M_l + M_t) g sin(atan(grade))   (2) shared
    F_a,i          = μ_i(s_i, x - d_i) N_i(t)                                (3) per axle
    s_i            = (ω_i R - v) / v                                         (4) per axle
    τ_i  dT_N,i/dt = -T_N,i + γ T_z,i                                        (5) per axle
    τ_p  dP_b/dt   = -P_b + (F_a of bogie b's two axles)                     pitch lag, b = front, rear
    dx/dt          = v

    M_e = M_l + M_t (locomotive + trailing load; the wheels' rotating mass is in J_i).

Load transfer (our model, static pitch equilibrium behind a first-order lag τ_p; the paper has
none): the total tractive effort P = P_front + P_rear pulls at the coupling (height h_c above the
rail) and pitches the body: the front bogie loses P h_c / L and the rear bogie gains it (L the
bogie-centre spacing), shared equally by its two axles. Each bogie's own effort P_b, passed to the
body at the traction-rod height h_p, pitches the bogie: its leading axle loses P_b h_p / a and its
trailing axle gains it (a the axle base)::

    N_1 = N_0,1 - P h_c / (2 L) - P_f h_p / a        N_2 = N_0,2 - P h_c / (2 L) + P_f h_p / a
    N_3 = N_0,3 + P h_c / (2 L) - P_r h_p / a        N_4 = N_0,4 + P h_c / (2 L) + P_r h_p / a

times (1 + ε sin(2π f t + i π/2)) for the optional track oscillation ε. Braking (P < 0) loads the
leading axles instead. Σ N_i = Σ N_0,i always.

Rail: every axle has its own dry curve (59) ``adhesion[i]``. A contaminated stretch
[wet_start_m, wet_start_m + wet_length_m) of track has the curve ``wet_adhesion`` for the first
axle over it; each axle that passes removes the fraction (1 - ``cleaning_remaining``) of what is
left, so axle i (i - 1 axles ahead of it) sees μ_max and s_max interpolated between wet and dry
with weight ρ^(i-1) on the wet value (ρ = ``cleaning_remaining``; 1: no cleaning, 0: the first
axle cleans the rail completely). Axle i sits d_i behind axle 1 (d = 0, a, L, L + a).

State ``x`` (list of 12)

=====  ============  =====  ========================================  ==========================
index  name          unit   meaning                                   sign
=====  ============  =====  ========================================  ==========================
0-3    omega_i       rad/s  wheel angular speed of axle i             > 0 rolling forward
4-7    T_N,i         N m    motor torque at the wheel of axle i       > 0 drives forward
8      v             m/s    vehicle velocity                          > 0 forward
9      x             m      position of axle 1 along the track        grows moving forward
10-11  P_f, P_r      N      lagged tractive effort of each bogie      > 0 traction
=====  ============  =====  ========================================  ==========================

Input: ``T_z`` [N m], a sequence of four torque commands (axle 1 first), held over each control
period (ZOH). Outputs: :class:`FourAxleMeasurement` (ideal sensors: wheel speeds, v, dv/dt, the
motor torques) and :class:`FourAxleTruth` (slips, μ, F_a, N, the available force μ_max,i N_i and
their sums: the total tractive effort Σ F_a,i against the ideal Σ μ_max,i N_i).

Defaults (:class:`FourAxleParams`): EP07 data as in Sec. 3 per axle (J = 60 kg m^2, R = 0.625 m,
τ = 0.3 s, γ = 1, μ_max = 0.34, s_max = 0.096, κ = 2, T_f = 24 ω), locomotive mass 80 t (four
20 t axle loads, so each axle carries what the paper's bogie model carries), resistance F_f four
times the bogie's, no trailing load, level track; the geometry (a = 2.7 m, L = 10.5 m, h_c =
1.06 m the UIC coupling height, h_p = 0.45 m, τ_p = 0.05 s) and the cleaning ρ = 0.5 are our
choices; the wet rail (μ_max 0.20, s_max 0.08) is config/ep07_dry_to_wet.yaml's. Trailing load resistance F_t = M_t g c_r + c_a v^2.

Validity and numerics: forward motion (the slip uses max(|v|, v_reg), as the bogie plant);
fixed-step RK4 with step ``plant_step_s`` (default 0.1 ms; the stepping of
:class:`~railslip_sim.plants.protocol.IntegratedPlant`, the command a 4-tuple); no randomness (ideal sensors), so the
same inputs give the same run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from railslip_control.checks import check_positive
from railslip_control.models.adhesion import AdhesionCurve59
from railslip_control.models.nominal_models import STANDARD_GRAVITY_M_S2
from railslip_msgs_py.contract.parameters import param
from railslip_sim.plants.lookup_table import OddLookupTable
from railslip_sim.plants.protocol import (
    INTEGRATORS,
    AxlesMeasurement,
    AxlesTruth,
    EffortTotals,
    IntegratedPlant,
    PlantEntry,
    substeps,
)
from railslip_sim.plants.sensors import SensorModel

__all__ = ["AXLES", "ENTRY", "FourAxleLocomotive", "FourAxleMeasurement", "FourAxleParams", "FourAxleTruth"]

AXLES = 4
_DRY = AdhesionCurve59(0.34, 0.096, 2.0)


def _friction_table() -> OddLookupTable:
    return OddLookupTable.sample(lambda w: 24.0 * w, x_max=400.0, n=81)


def _resistance_table() -> OddLookupTable:
    return OddLookupTable.sample(lambda v: 4.0 * 1.2 * (150.0 * v + 6.0 * v * v), x_max=100.0, n=101)


def _four(value) -> tuple:
    return tuple(value) if isinstance(value, (tuple, list)) else (value,) * AXLES


@dataclass(frozen=True)
class FourAxleParams:
    """Physical data of the four-axle plant (see the module datasheet). Per-axle fields take one
    value for all axles or a tuple of four (axle 1 first)."""

    locomotive_mass_kg: float = 80_000.0
    trailing_mass_kg: float = 0.0
    grade: float = 0.0  # rise over run [-], > 0 uphill
    wheel_inertia_kg_m2: float | tuple[float, ...] = 60.0
    wheel_radius_m: float = 0.625
    torque_lag_s: float | tuple[float, ...] = 0.3
    torque_gain: float = 1.0
    axle_load_n: float | tuple[float, ...] | None = None  # N_0,i; None -> locomotive weight / 4
    adhesion: AdhesionCurve59 | tuple[AdhesionCurve59, ...] = _DRY
    axle_base_m: float = 2.7  # a
    bogie_centres_m: float = 10.5  # L
    coupling_height_m: float = 1.06  # h_c
    traction_rod_height_m: float = 0.45  # h_p
    pitch_lag_s: float = 0.05  # τ_p
    normal_force_oscillation: float = 0.0  # ε [-]
    normal_force_frequency_hz: float = 2.0
    wet_start_m: float = 0.0
    wet_length_m: float = 0.0  # 0: no contaminated stretch
    wet_adhesion: AdhesionCurve59 = field(default_factory=lambda: AdhesionCurve59(0.20, 0.08, 2.0))
    cleaning_remaining: float = 0.5  # ρ
    trailing_rolling_coeff: float = 0.0015  # c_r [-]
    trailing_aero_n_s2_m2: float = 5.0  # c_a
    friction: OddLookupTable = field(default_factory=_friction_table)  # T_f(ω) [N m], per axle
    resistance: OddLookupTable = field(default_factory=_resistance_table)  # F_f(v) [N], locomotive
    slip_regularisation_m_s: float = 0.5
    plant_step_s: float = 1e-4

    def __post_init__(self) -> None:
        for name in ("wheel_inertia_kg_m2", "torque_lag_s", "adhesion"):
            object.__setattr__(self, name, _four(getattr(self, name)))
        if self.axle_load_n is not None:
            object.__setattr__(self, "axle_load_n", tuple(float(n) for n in _four(self.axle_load_n)))
        for name in ("wheel_inertia_kg_m2", "torque_lag_s", "adhesion") + (
                ("axle_load_n",) if self.axle_load_n is not None else ()):
            if len(getattr(self, name)) != AXLES:
                raise ValueError(f"FourAxleParams.{name} needs one value or {AXLES}")
        check_positive(self, ("locomotive_mass_kg", "wheel_radius_m", "torque_gain", "axle_base_m",
                              "bogie_centres_m", "slip_regularisation_m_s", "plant_step_s",
                              "normal_force_frequency_hz", "pitch_lag_s"))
        check_positive(self, ("trailing_mass_kg", "coupling_height_m", "traction_rod_height_m",
                              "normal_force_oscillation", "wet_length_m", "cleaning_remaining",
                              "trailing_rolling_coeff", "trailing_aero_n_s2_m2"), allow_zero=True)
        if not all(j > 0.0 and math.isfinite(j) for j in self.wheel_inertia_kg_m2):
            raise ValueError("FourAxleParams.wheel_inertia_kg_m2 must be > 0")
        if not all(t >= 0.0 and math.isfinite(t) for t in self.torque_lag_s):
            raise ValueError("FourAxleParams.torque_lag_s must be >= 0")
        if self.axle_load_n is not None and not all(n > 0.0 and math.isfinite(n) for n in self.axle_load_n):
            raise ValueError("FourAxleParams.axle_load_n must be > 0")
        if not self.cleaning_remaining <= 1.0:
            raise ValueError("FourAxleParams.cleaning_remaining must be in [0, 1]")
        if not self.normal_force_oscillation < 1.0:
            raise ValueError("FourAxleParams.normal_force_oscillation must be < 1")
        if not math.isfinite(self.grade) or not math.isfinite(self.wet_start_m):
            raise ValueError("FourAxleParams.grade and wet_start_m must be finite")
        if self.bogie_centres_m <= self.axle_base_m:
            raise ValueError("FourAxleParams.bogie_centres_m must exceed axle_base_m")

    @property
    def total_mass_kg(self) -> float:
        """M_e = M_l + M_t [kg]."""
        return self.locomotive_mass_kg + self.trailing_mass_kg

    @property
    def static_loads_n(self) -> tuple[float, ...]:
        """N_0,i [N]."""
        if self.axle_load_n is not None:
            return self.axle_load_n
        return (self.locomotive_mass_kg * STANDARD_GRAVITY_M_S2 / AXLES,) * AXLES

    @property
    def axle_offsets_m(self) -> tuple[float, float, float, float]:
        """d_i: how far axle i is behind axle 1 [m]."""
        a, big_l = self.axle_base_m, self.bogie_centres_m
        return (0.0, a, big_l, big_l + a)

    def normal_forces(self, t_s: float, p_front_n: float, p_rear_n: float) -> tuple[float, ...]:
        """N_i(t) [N] from the lagged bogie efforts (datasheet)."""
        body = (p_front_n + p_rear_n) * self.coupling_height_m / (2.0 * self.bogie_centres_m)
        kf = p_front_n * self.traction_rod_height_m / self.axle_base_m
        kr = p_rear_n * self.traction_rod_height_m / self.axle_base_m
        n0 = self.static_loads_n
        shift = (-body - kf, -body + kf, body - kr, body + kr)
        eps = self.normal_force_oscillation
        out = []
        for i in range(AXLES):
            osc = 1.0 + eps * math.sin(2.0 * math.pi * self.normal_force_frequency_hz * t_s + 0.5 * math.pi * i) \
                if eps > 0.0 else 1.0
            out.append(max(0.0, (n0[i] + shift[i]) * osc))
        return tuple(out)

    def curve(self, axle: int, x_axle1_m: float) -> AdhesionCurve59:
        """The adhesion curve axle ``axle`` (0-based) meets with axle 1 at ``x_axle1_m``."""
        dry = self.adhesion[axle]
        if self.wet_length_m <= 0.0:
            return dry
        here = x_axle1_m - self.axle_offsets_m[axle]
        if not self.wet_start_m <= here < self.wet_start_m + self.wet_length_m:
            return dry
        w = self.cleaning_remaining ** axle
        wet = self.wet_adhesion
        return AdhesionCurve59(w * wet.mu_max + (1.0 - w) * dry.mu_max, w * wet.s_max + (1.0 - w) * dry.s_max,
                               dry.kappa)

    def slip(self, omega_rad_s: float, v_m_s: float) -> float:
        """Eq. (4) with the standstill regularisation [-]."""
        den = v_m_s if abs(v_m_s) >= self.slip_regularisation_m_s else math.copysign(
            self.slip_regularisation_m_s, v_m_s)
        return (omega_rad_s * self.wheel_radius_m - v_m_s) / den

    def trailing_resistance(self, v_m_s: float) -> float:
        """F_t(v) [N], odd in v."""
        if self.trailing_mass_kg == 0.0:
            return 0.0
        sign = 1.0 if v_m_s > 0.0 else -1.0 if v_m_s < 0.0 else 0.0
        return sign * (self.trailing_mass_kg * STANDARD_GRAVITY_M_S2 * self.trailing_rolling_coeff
                       + self.trailing_aero_n_s2_m2 * v_m_s * v_m_s)

    @property
    def grade_force_n(self) -> float:
        """(M_l + M_t) g sin(atan(grade)) [N]."""
        return self.total_mass_kg * STANDARD_GRAVITY_M_S2 * math.sin(math.atan(self.grade))


@dataclass(frozen=True)
class FourAxleMeasurement:
    """One sample of the (ideal) sensors."""

    t_s: float
    wheel_speed_rad_s: tuple[float, ...]
    velocity_m_s: float
    accel_m_s2: float
    torque_nm: tuple[float, ...]


@dataclass(frozen=True)
class FourAxleTruth(EffortTotals):
    """The plant's ground truth at one instant (per-axle tuples, axle 1 first)."""

    t_s: float
    velocity_m_s: float
    distance_m: float
    wheel_speed_rad_s: tuple[float, ...]
    torque_nm: tuple[float, ...]
    slip: tuple[float, ...]
    mu: tuple[float, ...]
    mu_max: tuple[float, ...]
    adhesion_force_n: tuple[float, ...]
    normal_force_n: tuple[float, ...]
    available_force_n: tuple[float, ...]  # μ_max,i N_i



class FourAxleLocomotive(IntegratedPlant):
    """The four-axle plant (see the module datasheet): :class:`IntegratedPlant`'s stepping (RK4,
    fixed sub-steps) with a command of four torques instead of one."""

    axles = AXLES

    def __init__(self, params: FourAxleParams | None = None, seed: int = 0) -> None:
        self.params = params or FourAxleParams()
        self.seed = seed  # no randomness: kept for the plant interface
        self.reset()

    def reset(self, v0_m_s: float = 10.0, s0: float = 0.0, torque_nm=None, seed: int | None = None) -> None:
        """Start at v0 with every axle at slip s0; torque_nm None means each wheel in torque
        equilibrium (dω_i/dt = 0) with the bogie efforts and loads at their steady values."""
        if not (math.isfinite(v0_m_s) and math.isfinite(s0)):
            raise ValueError("FourAxleLocomotive.reset: v0_m_s and s0 must be finite")
        p = self.params
        if seed is not None:
            self.seed = seed
        self.t_s = 0.0
        omega = v0_m_s * (1.0 + s0) / p.wheel_radius_m
        s = p.slip(omega, v0_m_s)
        p_f = p_r = 0.0
        for _ in range(50):  # fixed point of the load transfer (it contracts: h/a, h_c/L < 1)
            n = p.normal_forces(0.0, p_f, p_r)
            f = [p.curve(i, 0.0).mu(s) * n[i] for i in range(AXLES)]
            p_f, p_r = f[0] + f[1], f[2] + f[3]
        if torque_nm is None:
            torques = [p.wheel_radius_m * f[i] + p.friction(omega) for i in range(AXLES)]
        else:
            torques = [float(t) for t in _four(torque_nm)]
        self.x = [omega] * AXLES + torques + [v0_m_s, 0.0, p_f, p_r]
        self.command_nm = tuple(t / p.torque_gain for t in torques)
        self._curves = tuple(p.curve(i, 0.0) for i in range(AXLES))

    def rhs_params(self):
        """(params, the four rail curves met at the start of the step)."""
        return self.params, self._curves

    @staticmethod
    def rhs(t_s: float, x, t_z, pc) -> list[float]:
        """Right-hand side (datasheet); ``pc`` = (params, curves)."""
        p, curves = pc
        v = x[8]
        n = p.normal_forces(t_s, x[10], x[11])
        r = p.wheel_radius_m
        out = [0.0] * 12
        f_a = [0.0] * AXLES
        for i in range(AXLES):
            omega = x[i]
            f = curves[i].mu(p.slip(omega, v)) * n[i]
            f_a[i] = f
            out[i] = (x[4 + i] - r * f - p.friction(omega)) / p.wheel_inertia_kg_m2[i]
            lag = p.torque_lag_s[i]
            out[4 + i] = (p.torque_gain * t_z[i] - x[4 + i]) / lag if lag > 0.0 else 0.0
        out[8] = (sum(f_a) - p.resistance(v) - p.trailing_resistance(v) - p.grade_force_n) / p.total_mass_kg
        out[9] = v
        out[10] = (f_a[0] + f_a[1] - x[10]) / p.pitch_lag_s
        out[11] = (f_a[2] + f_a[3] - x[11]) / p.pitch_lag_s
        return out

    def step(self, torque_command_nm, dt_s: float) -> None:
        """Hold the four commands T_z,i [N m] for dt_s seconds (ZOH) and integrate with the named
        integrator. The rail curves each axle meets are taken at the start of the period."""
        try:
            cmd = tuple(float(t) for t in torque_command_nm)
        except TypeError:
            cmd = ()
        if len(cmd) != AXLES or not all(math.isfinite(t) for t in cmd):
            raise ValueError(f"FourAxleLocomotive.step: need {AXLES} finite torque commands, got {torque_command_nm!r}")
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"FourAxleLocomotive.step: dt_s must be finite and > 0, got {dt_s!r}")
        p = self.params
        self.command_nm = cmd
        self._curves = tuple(p.curve(i, self.x[9]) for i in range(AXLES))
        x = list(self.x)
        for i in range(AXLES):
            if p.torque_lag_s[i] == 0.0:
                x[4 + i] = p.torque_gain * cmd[i]
        n, h = substeps(dt_s, p.plant_step_s)
        self.x = INTEGRATORS[self.integrator](self.rhs, self.t_s, x, cmd, self.rhs_params(), h, n)
        self.t_s += dt_s

    def _forces(self, t_s: float, x: list[float]):
        p = self.params
        n = p.normal_forces(t_s, x[10], x[11])
        s = [p.slip(x[i], x[8]) for i in range(AXLES)]
        mu = [self._curves[i].mu(s[i]) for i in range(AXLES)]
        return [mu[i] * n[i] for i in range(AXLES)], n, s, mu

    @property
    def velocity_m_s(self) -> float:
        return self.x[8]

    def accel(self) -> float:
        """True dv/dt [m/s^2] now."""
        return self.derivatives(self.t_s, self.x, self.command_nm)[8]

    def measure(self) -> FourAxleMeasurement:
        x = self.x
        return FourAxleMeasurement(self.t_s, tuple(x[0:4]), x[8], self.accel(), tuple(x[4:8]))

    def truth(self) -> FourAxleTruth:
        p = self.params
        x = self.x
        curves = tuple(p.curve(i, x[9]) for i in range(AXLES))
        saved, self._curves = self._curves, curves
        f, n, s, mu = self._forces(self.t_s, x)
        self._curves = saved
        mu_max = tuple(c.mu_max for c in curves)
        return FourAxleTruth(
            t_s=self.t_s, velocity_m_s=x[8], distance_m=x[9], wheel_speed_rad_s=tuple(x[0:4]),
            torque_nm=tuple(x[4:8]), slip=tuple(s), mu=tuple(mu), mu_max=mu_max, adhesion_force_n=tuple(f),
            normal_force_n=tuple(n), available_force_n=tuple(m * ni for m, ni in zip(mu_max, n)))

    # -- the plant protocol's N-axle view (railslip_sim.plants.protocol), what the simulator node reads
    def step_axles(self, commands_nm, dt_s: float) -> None:
        """:meth:`step`: the command is one torque per axle already."""
        self.step(commands_nm, dt_s)

    def measure_axles(self) -> AxlesMeasurement:
        m = self.measure()
        return AxlesMeasurement(m.t_s, m.wheel_speed_rad_s, m.velocity_m_s, m.accel_m_s2, m.torque_nm)

    def truth_axles(self) -> AxlesTruth:
        t = self.truth()
        return AxlesTruth(t.t_s, t.slip, t.mu, t.adhesion_force_n, t.available_force_n, t.normal_force_n,
                          t.velocity_m_s, t.wheel_speed_rad_s, t.torque_nm, t.distance_m)


# -- the registry entry (``plant_type: four_axle``) and its scenario parameters (``loco.*``) -------
_D = FourAxleParams()
_SCALARS = ("locomotive_mass_kg", "trailing_mass_kg", "grade", "wheel_radius_m", "torque_gain", "axle_base_m",
            "bogie_centres_m", "coupling_height_m", "traction_rod_height_m", "pitch_lag_s",
            "normal_force_oscillation", "normal_force_frequency_hz", "wet_start_m", "wet_length_m",
            "cleaning_remaining", "trailing_rolling_coeff", "trailing_aero_n_s2_m2", "plant_step_s")
_PER_AXLE = ("wheel_inertia_kg_m2", "torque_lag_s", "axle_load_n")

PARAMETERS = (
    param("loco.locomotive_mass_kg", _D.locomotive_mass_kg, "kg", "M_l, the locomotive", lo=0.0, lo_open=True),
    param("loco.trailing_mass_kg", _D.trailing_mass_kg, "kg", "M_t, the trailing load (0: light engine)", lo=0.0),
    param("loco.grade", _D.grade, "-", "rise over run, > 0 uphill"),
    param("loco.wheel_inertia_kg_m2", (60.0,), "kg m^2", "J_i of (1): one value for every axle or four",
          lo=0.0, lo_open=True, variable_length=True),
    param("loco.wheel_radius_m", _D.wheel_radius_m, "m", "R of (1), (4)", lo=0.0, lo_open=True),
    param("loco.torque_lag_s", (0.3,), "s", "tau_i of (5): one value or four (0: T_N = gamma T_z)", lo=0.0,
          variable_length=True),
    param("loco.torque_gain", _D.torque_gain, "-", "gamma of (5)", lo=0.0, lo_open=True),
    param("loco.axle_load_n", (0.0,), "N", "N_0,i: one value or four; 0: the locomotive's weight / 4", lo=0.0,
          variable_length=True),
    param("loco.adhesion.mu_max", _DRY.mu_max, "-", "the dry rail's mu_max of (59), every axle", lo=0.0, lo_open=True),
    param("loco.adhesion.s_max", _DRY.s_max, "-", "the dry rail's s_max of (59)", lo=0.0, lo_open=True),
    param("loco.adhesion.kappa", _DRY.kappa, "-", "kappa of (59) (dry and wet)", lo=0.0, lo_open=True),
    param("loco.axle_base_m", _D.axle_base_m, "m", "a, axle base of a bogie", lo=0.0, lo_open=True),
    param("loco.bogie_centres_m", _D.bogie_centres_m, "m", "L, bogie-centre spacing (> a)", lo=0.0, lo_open=True),
    param("loco.coupling_height_m", _D.coupling_height_m, "m", "h_c, coupling height (body pitch)", lo=0.0),
    param("loco.traction_rod_height_m", _D.traction_rod_height_m, "m", "h_p, traction-rod height (bogie pitch)",
          lo=0.0),
    param("loco.pitch_lag_s", _D.pitch_lag_s, "s", "tau_p, lag of the load transfer", lo=0.0, lo_open=True),
    param("loco.normal_force_oscillation", _D.normal_force_oscillation, "-", "epsilon of the track oscillation, < 1",
          lo=0.0),
    param("loco.normal_force_frequency_hz", _D.normal_force_frequency_hz, "Hz", "its frequency", lo=0.0, lo_open=True),
    param("loco.wet_start_m", _D.wet_start_m, "m", "start of the contaminated stretch (axle 1's position)"),
    param("loco.wet_length_m", _D.wet_length_m, "m", "its length (0: none)", lo=0.0),
    param("loco.wet_adhesion.mu_max", _D.wet_adhesion.mu_max, "-", "mu_max of (59) on it, for the first axle",
          lo=0.0, lo_open=True),
    param("loco.wet_adhesion.s_max", _D.wet_adhesion.s_max, "-", "s_max of (59) on it", lo=0.0, lo_open=True),
    param("loco.cleaning_remaining", _D.cleaning_remaining, "-", "rho: the share of the contamination each passing "
          "axle leaves (1: no cleaning)", lo=0.0, hi=1.0),
    param("loco.trailing_rolling_coeff", _D.trailing_rolling_coeff, "-", "c_r of F_t", lo=0.0),
    param("loco.trailing_aero_n_s2_m2", _D.trailing_aero_n_s2_m2, "N s^2/m^2", "c_a of F_t", lo=0.0),
    param("loco.plant_step_s", _D.plant_step_s, "s", "RK4 step", lo=0.0, lo_open=True, hi=0.01),
)


def build_params(v: dict[str, Any]) -> FourAxleParams:
    """FourAxleParams from the flat scenario values (``loco.*``, defaults filled in)."""
    def per_axle(name):
        value = tuple(float(x) for x in v[f"loco.{name}"])
        if len(value) not in (1, AXLES):
            raise ValueError(f"loco.{name} needs one value or {AXLES}, got {len(value)}")
        return value[0] if len(value) == 1 else value
    loads = per_axle("axle_load_n")
    kappa = float(v["loco.adhesion.kappa"])
    return FourAxleParams(
        **{name: float(v[f"loco.{name}"]) for name in _SCALARS},
        wheel_inertia_kg_m2=per_axle("wheel_inertia_kg_m2"), torque_lag_s=per_axle("torque_lag_s"),
        axle_load_n=None if loads == 0.0 else loads,
        adhesion=AdhesionCurve59(float(v["loco.adhesion.mu_max"]), float(v["loco.adhesion.s_max"]), kappa),
        wet_adhesion=AdhesionCurve59(float(v["loco.wet_adhesion.mu_max"]), float(v["loco.wet_adhesion.s_max"]), kappa))


def _make(params: FourAxleParams, sensors: SensorModel, seed: int) -> FourAxleLocomotive:
    if sensors != SensorModel():
        raise ValueError("plant_type four_axle has ideal sensors: leave sensors.* at 0")
    return FourAxleLocomotive(params, seed=seed)


ENTRY = PlantEntry(
    name="four_axle", plant_class=FourAxleLocomotive, group="loco", parameters=PARAMETERS, build_params=build_params,
    make=_make, wheel_radius_m=lambda params: params.wheel_radius_m, config_prefix="four_axle/controller",
    plots=(), axles=AXLES)
