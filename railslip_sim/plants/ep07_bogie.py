# SPDX-License-Identifier: Apache-2.0
"""The EP07 locomotive bogie of Sec. 3: single-mass, single-motor wheel-rail plant.

Datasheet
=========

Equations (the paper's (1)-(5))::

    J  dω/dt  = T_N - R F_a - T_f(ω)                      (1)
    M  dv/dt  = F_a - F_f(v)                               (2)
    F_a       = μ_a(s, v, t) N(t)                          (3)
    s         = (ω R - v) / v                              (4)
    τ  dT_N/dt = -T_N + γ T_z                              (5)   (τ = 0: T_N = γ T_z)
    dx/dt     = v                                          (distance, for stopping distances)

State ``x``

=====  ==========  =======  ====================================  ===========================
index  name        unit     meaning                               sign
=====  ==========  =======  ====================================  ===========================
0      omega       rad/s    wheel angular speed                   > 0 rolling forward
1      v           m/s      vehicle (bogie) velocity               > 0 forward
2      T_N         N m      motor torque at the wheel             > 0 drives the wheel forward
3      x           m        distance travelled                    grows moving forward
=====  ==========  =======  ====================================  ===========================

Input: ``T_z`` [N m], the torque command, held constant over each control period (ZOH).

Outputs (:class:`~railslip_sim.plants.protocol.Measurement`, what sensors give): wheel speed [rad/s], vehicle velocity [m/s],
vehicle acceleration [m/s^2], motor torque [N m] (the controller normally gets it from motor
current). Ground truth (:class:`~railslip_sim.plants.protocol.Truth`): true slip, μ_a, F_a, N, the available force
μ_max,true(v, t) N(t), T_f, F_f.

Signs: traction moving forward has T_N > 0, s > 0, F_a > 0; braking moving forward has T_N < 0,
s < 0, F_a < 0 (μ_a is odd in s, Sec. 2.1). Friction T_f and resistance F_f are odd functions
that oppose ω and v.

Sec. 3 data and the "about 20 %" plant/model mismatch (defaults of :class:`EP07BogieParams`):

- M = 20 000 kg, J = 60 kg m^2, R = 0.625 m (58).
- N(t) = N_0 (1 + 0.1 sin(2π f_N t)), N_0 = M g = 196 133 N (the axle load); f_N = 2 Hz is our
  choice (the paper gives none). Not modelled in the controller.
- μ_a: eq. (59), κ = 2, s_max = 0.096 (20 % below the controller's 0.12) and μ_max = 0.34
  (15 % below its 0.4). Optional speed dependence (``speed_dependence="curtius_kniffler"``):
  μ_max scaled by (7.5/(V+44) + 0.161)/(7.5/44 + 0.161), V in km/h, the Curtius-Kniffler
  adhesion limit, so that μ falls with speed as in the paper's Fig. 1.
  ``speed_dependence="polach_type"`` (beyond the paper, issue 14): μ_a(s) of (59) times a
  friction coefficient that falls with the slip velocity w = |s v|, as in Polach's model
  (O. Polach, "Creep forces in simulations of traction vehicles running on adhesion limit",
  Wear 258, 2005: μ = μ_0 ((1 - A) exp(-B w) + A)), with our own constants A =
  ``slip_velocity_floor`` (0.4) and B = ``slip_velocity_decay_s_m`` (0.5 s/m). The product's
  peak slip moves with speed (for μ_max 0.4, s_max 0.12: s* 0.104 at 5 m/s, 0.095 at 10 m/s,
  0.085 at 20 m/s) and so does its maximum; the truth's available force is that moving maximum
  (:meth:`EP07BogieParams.peak`, found numerically).
- T_f: 24 ω N m (20 % above the controller's 20 ω), as a look-up table.
- F_f: 1.2 (150 v + 6 v^2) N (20 % above the controller's), as a look-up table.
- τ = 0.3 s, γ = 1 (unknown to the controller).

Validity and numerics: forward and backward motion; slip uses max(|v|, v_reg) with
v_reg = 0.5 m/s in the denominator so that the plant stays defined through standstill (the
controller never acts below its own v_min). Fixed-step RK4 with step ``plant_step_s``
(default 0.1 ms, 10 per 1 ms control period). Deterministic: the only randomness is the sensor
noise, drawn from ``numpy.random.default_rng(seed)``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from railslip_control.checks import check_positive
from railslip_control.models.adhesion import AdhesionCurve59
from railslip_control.models.nominal_models import STANDARD_GRAVITY_M_S2
from railslip_sim.plants import compiled
from railslip_sim.plants.lookup_table import OddLookupTable
from railslip_msgs_py.contract.parameters import param
from railslip_sim.plants.protocol import IntegratedPlant, Measurement, PlantEntry, Truth
from railslip_sim.plants.sensors import SensorChain, SensorModel

__all__ = ["EP07Bogie", "EP07BogieParams", "Measurement", "RailChange", "SensorModel", "Truth", "ENTRY"]

NO_SPEED_DEPENDENCE = "none"
CURTIUS_KNIFFLER = "curtius_kniffler"
POLACH_TYPE = "polach_type"
SPEED_DEPENDENCES = (NO_SPEED_DEPENDENCE, CURTIUS_KNIFFLER, POLACH_TYPE)
_CK_AT_REST = 7.5 / 44.0 + 0.161


def curtius_kniffler_factor(v_m_s: float) -> float:
    """μ_max(v)/μ_max(0) of the Curtius-Kniffler adhesion limit [-] (1 at standstill)."""
    return (7.5 / (3.6 * abs(v_m_s) + 44.0) + 0.161) / _CK_AT_REST


# the default tables are the same for every plant (frozen, so one object serves them all): sampled once
# per process, not once per plant (a sweep builds a plant per case)
@functools.cache
def _friction_table() -> OddLookupTable:
    return OddLookupTable.sample(lambda w: 24.0 * w, x_max=400.0, n=81)


@functools.cache
def _resistance_table() -> OddLookupTable:
    return OddLookupTable.sample(lambda v: 1.2 * (150.0 * v + 6.0 * v * v), x_max=100.0, n=101)


@dataclass(frozen=True)
class RailChange:
    """From ``t_s`` on, the rail has adhesion ``curve`` (dry -> wet and back)."""

    t_s: float
    curve: AdhesionCurve59


@dataclass(frozen=True)
class EP07BogieParams:
    """Physical data of the plant (see the module datasheet). Derived values are properties."""

    mass_kg: float = 20_000.0
    wheel_inertia_kg_m2: float = 60.0
    wheel_radius_m: float = 0.625
    axle_load_n: float | None = None  # N_0; None -> M g
    normal_force_oscillation: float = 0.10  # relative amplitude of N(t) [-]
    normal_force_frequency_hz: float = 2.0
    torque_lag_s: float = 0.3  # τ of (5); 0 makes T_N = γ T_z
    torque_gain: float = 1.0  # γ of (5)
    adhesion: AdhesionCurve59 = field(default_factory=lambda: AdhesionCurve59(0.34, 0.096, 2.0))
    speed_dependence: str = NO_SPEED_DEPENDENCE
    slip_velocity_floor: float = 0.4  # A of the polach_type dependence [-], in [0, 1]
    slip_velocity_decay_s_m: float = 0.5  # B of the polach_type dependence [s/m]
    rail_changes: tuple[RailChange, ...] = ()
    friction: OddLookupTable = field(default_factory=_friction_table)  # T_f(ω) [N m]
    resistance: OddLookupTable = field(default_factory=_resistance_table)  # F_f(v) [N]
    slip_regularisation_m_s: float = 0.5
    plant_step_s: float = 1e-4

    def __post_init__(self) -> None:
        check_positive(self, ("mass_kg", "wheel_inertia_kg_m2", "wheel_radius_m", "torque_gain",
                              "slip_regularisation_m_s", "plant_step_s"))
        check_positive(self, ("normal_force_oscillation", "normal_force_frequency_hz", "torque_lag_s"),
                       allow_zero=True)
        if self.normal_force_oscillation >= 1.0:
            raise ValueError("EP07BogieParams.normal_force_oscillation must be < 1")
        if self.speed_dependence not in SPEED_DEPENDENCES:
            raise ValueError(
                f"EP07BogieParams.speed_dependence must be one of {', '.join(map(repr, SPEED_DEPENDENCES))}, "
                f"got {self.speed_dependence!r}")
        if not 0.0 <= self.slip_velocity_floor <= 1.0:
            raise ValueError("EP07BogieParams.slip_velocity_floor must be in [0, 1]")
        check_positive(self, ("slip_velocity_decay_s_m",), allow_zero=True)
        times = [c.t_s for c in self.rail_changes]
        if times != sorted(times):
            raise ValueError("EP07BogieParams.rail_changes must be in time order")

    @property
    def n0(self) -> float:
        """N_0 [N], the static normal force."""
        return self.axle_load_n if self.axle_load_n is not None else self.mass_kg * STANDARD_GRAVITY_M_S2

    def normal_force(self, t_s: float) -> float:
        """N(t) [N]."""
        return self.n0 * (1.0 + self.normal_force_oscillation
                          * math.sin(2.0 * math.pi * self.normal_force_frequency_hz * t_s))

    def curve_at(self, t_s: float) -> AdhesionCurve59:
        """The rail's adhesion curve at time t (after any rail changes)."""
        curve = self.adhesion
        for change in self.rail_changes:
            if change.t_s <= t_s:
                curve = change.curve
        return curve

    def speed_factor(self, v_m_s: float) -> float:
        """mu_max(v)/mu_max(0) of the Curtius-Kniffler dependence (1 for the others)."""
        if self.speed_dependence == CURTIUS_KNIFFLER:
            return curtius_kniffler_factor(v_m_s)
        return 1.0

    def mu(self, curve: AdhesionCurve59, s: float, v_m_s: float) -> float:
        """The rail's μ_a(s, v) [-]: (59) times the speed dependence (odd in s)."""
        if self.speed_dependence == POLACH_TYPE:
            a = self.slip_velocity_floor
            return curve.mu(s) * ((1.0 - a) * math.exp(-self.slip_velocity_decay_s_m * abs(s * v_m_s)) + a)
        return curve.mu(s) * self.speed_factor(v_m_s)

    def peak(self, curve: AdhesionCurve59, v_m_s: float) -> tuple[float, float]:
        """(slip at the maximum, the maximum) of μ_a(s, v) over s >= 0 at speed v: (s_max, μ_max
        factor) in closed form, numerically (golden section, to 1e-7 in s) for polach_type, whose
        peak lies in (0, s_max] because the factor falls with s."""
        if self.speed_dependence != POLACH_TYPE:
            return curve.s_max, curve.mu_max * self.speed_factor(v_m_s)
        lo, hi = 0.0, curve.s_max
        g = (math.sqrt(5.0) - 1.0) / 2.0
        a, b = hi - g * (hi - lo), lo + g * (hi - lo)
        fa, fb = self.mu(curve, a, v_m_s), self.mu(curve, b, v_m_s)
        while hi - lo > 1e-7:
            if fa < fb:
                lo, a, fa = a, b, fb
                b = lo + g * (hi - lo)
                fb = self.mu(curve, b, v_m_s)
            else:
                hi, b, fb = b, a, fa
                a = hi - g * (hi - lo)
                fa = self.mu(curve, a, v_m_s)
        s = 0.5 * (lo + hi)
        return s, self.mu(curve, s, v_m_s)

    def slip(self, omega_rad_s: float, v_m_s: float) -> float:
        """Eq. (4) with the standstill regularisation of the datasheet [-]."""
        den = v_m_s if abs(v_m_s) >= self.slip_regularisation_m_s else math.copysign(
            self.slip_regularisation_m_s, v_m_s)
        return (omega_rad_s * self.wheel_radius_m - v_m_s) / den


def ep07_rhs(t_s: float, x, t_z: float, p: tuple[EP07BogieParams, AdhesionCurve59]) -> tuple[float, ...]:
    """Right-hand side of (1), (2), (5) and dx/dt = v; ``p`` = (params, the rail's curve now)."""
    params, curve = p
    omega, v, t_n = x[0], x[1], x[2]
    f_a = params.mu(curve, params.slip(omega, v), v) * params.normal_force(t_s)
    d_omega = (t_n - params.wheel_radius_m * f_a - params.friction(omega)) / params.wheel_inertia_kg_m2
    d_v = (f_a - params.resistance(v)) / params.mass_kg
    d_tn = (params.torque_gain * t_z - t_n) / params.torque_lag_s if params.torque_lag_s > 0.0 else 0.0
    return d_omega, d_v, d_tn, v


class EP07Bogie(IntegratedPlant):
    """The EP07 bogie plant (see the module datasheet), a :class:`~railslip_sim.plants.protocol.Plant`.

    ``rhs`` is the pure right-hand side of (1)-(5) (:func:`ep07_rhs`); ``step`` (from
    :class:`~railslip_sim.plants.protocol.IntegratedPlant`) holds the torque command over a
    control period and integrates it with RK4.
    """

    rhs = staticmethod(ep07_rhs)

    def __init__(self, params: EP07BogieParams | None = None, sensors: SensorModel | None = None,
                 seed: int = 0, v0_m_s: float = 10.0, s0: float = 0.05) -> None:
        self.params = params or EP07BogieParams()
        self.sensors = sensors or SensorModel()
        self.seed = seed
        self.reset(v0_m_s=v0_m_s, s0=s0)

    def reset(self, v0_m_s: float = 10.0, s0: float = 0.05, torque_nm: float | None = None,
              seed: int | None = None) -> None:
        """Start at velocity v0 and slip s0; torque_nm None means torque equilibrium dω/dt = 0."""
        if not (math.isfinite(v0_m_s) and math.isfinite(s0)):
            raise ValueError("EP07Bogie.reset: v0_m_s and s0 must be finite")
        p = self.params
        if seed is not None:
            self.seed = seed
        self.rng = np.random.default_rng(self.seed)
        self.sensor_chain = SensorChain(self.sensors, self.seed)
        self.t_s = 0.0
        omega = v0_m_s * (1.0 + s0) / p.wheel_radius_m
        if torque_nm is None:
            f_a = self._mu(p.curve_at(0.0), p.slip(omega, v0_m_s), v0_m_s) * p.normal_force(0.0)
            torque_nm = p.wheel_radius_m * f_a + p.friction(omega)
        self.x = [omega, v0_m_s, float(torque_nm), 0.0]
        self._curve = p.curve_at(0.0)
        self.command_nm = float(torque_nm) / p.torque_gain

    def _mu(self, curve: AdhesionCurve59, s: float, v: float) -> float:
        return self.params.mu(curve, s, v)

    # (params, curve, compiled.ep07_pack(params, curve)) for compiled_rk4: keyed by both objects (held, so
    # their ids cannot be reused), as the rig's is by its params; by the curve alone, new params assigned to
    # the plant (dataclasses.replace of another mass) were integrated with the old ones' packed values
    _packed: tuple | None = None

    def _pack(self):
        params, curve = self.params, self._curve
        if self._packed is None or self._packed[0] is not params or self._packed[1] is not curve:
            self._packed = (params, curve, compiled.ep07_pack(params, curve))
        return self._packed[2]

    def compiled_rk4(self, u: float, h: float, n: int) -> list[float] | None:
        """:func:`~railslip_sim.plants.compiled.ep07_rk4`: ep07_rhs and rk4 compiled (same results)."""
        packed = self._pack()
        return None if packed is None else compiled.ep07_rk4(self.t_s, np.array(self.x), u, h, n, *packed).tolist()

    def compiled_derivatives(self, t_s: float, x, u: float) -> list[float] | None:
        packed = self._pack()
        return None if packed is None else compiled.ep07_derivatives(t_s, np.array(x), u, *packed).tolist()

    def rhs_params(self) -> tuple[EP07BogieParams, AdhesionCurve59]:
        return self.params, self._curve

    def before_step(self, torque_command_nm: float) -> None:
        """The rail's curve is taken at the start of each control period; with τ = 0, T_N = γ T_z."""
        p = self.params
        self._curve = p.curve_at(self.t_s)
        if p.torque_lag_s == 0.0:
            self.x[2] = p.torque_gain * torque_command_nm

    @property
    def velocity_m_s(self) -> float:
        return self.x[1]

    def accel(self) -> float:
        """True dv/dt [m/s^2] at the current state and command."""
        return self.derivatives(self.t_s, self.x, self.command_nm)[1]

    def measure(self) -> Measurement:
        """Sensor readings now (:mod:`railslip_sim.plants.sensors`, seeded by the plant's seed)."""
        omega_m, v_m, acc = self.sensor_chain.measure(self.rng, self.t_s, self.x[0], self.x[1], self.accel())
        t_n = self.x[2]
        return Measurement(self.t_s, omega_m, v_m, acc, t_n)

    def truth(self) -> Truth:
        """Ground truth now."""
        p = self.params
        omega, v = self.x[0], self.x[1]
        s = p.slip(omega, v)
        curve = p.curve_at(self.t_s)
        mu = p.mu(curve, s, v)
        n = p.normal_force(self.t_s)
        return Truth(
            t_s=self.t_s, wheel_speed_rad_s=omega, velocity_m_s=v, torque_nm=self.x[2], slip=s, mu=mu,
            adhesion_force_n=mu * n, normal_force_n=n,
            available_force_n=p.peak(curve, v)[1] * n, friction_torque_nm=p.friction(omega),
            resistance_force_n=p.resistance(v), distance_m=self.x[3])


def ideal_stopping_distance(plant_params: EP07BogieParams, v0: float, v_stop: float, dt: float = 1e-3) -> float:
    """Distance to slow from v0 to v_stop using mu_max,true(v, t) N(t) at every instant, plus the
    running resistance (no wheel dynamics: the brake force is exactly the available adhesion)."""
    p = plant_params
    v, x, t = abs(v0), 0.0, 0.0
    while v > v_stop:
        force = p.peak(p.curve_at(t), v)[1] * p.normal_force(t) + p.resistance(v)
        v -= force / p.mass_kg * dt
        x += v * dt
        t += dt
    return x


# -- the plant's scenario parameters (``plant.*``) and its registry entry --------------------------
_D = EP07BogieParams()
_FLOATS = ("mass_kg", "wheel_inertia_kg_m2", "wheel_radius_m", "normal_force_oscillation",
           "normal_force_frequency_hz", "torque_lag_s", "torque_gain", "slip_velocity_floor",
           "slip_velocity_decay_s_m")

PARAMETERS = (
    param("plant.mass_kg", _D.mass_kg, "kg", "M of (2), the bogie's mass", lo=0.0, lo_open=True),
    param("plant.wheel_inertia_kg_m2", _D.wheel_inertia_kg_m2, "kg m^2", "J of (1)", lo=0.0, lo_open=True),
    param("plant.wheel_radius_m", _D.wheel_radius_m, "m", "R of (1), (4)", lo=0.0, lo_open=True),
    param("plant.normal_force_oscillation", _D.normal_force_oscillation, "-",
          "relative amplitude a of N(t) = N_0 (1 + a sin(2 pi f_N t)), < 1", lo=0.0),
    param("plant.normal_force_frequency_hz", _D.normal_force_frequency_hz, "Hz", "f_N of N(t)", lo=0.0),
    param("plant.torque_lag_s", _D.torque_lag_s, "s", "tau of (5); 0: T_N = gamma T_z", lo=0.0),
    param("plant.torque_gain", _D.torque_gain, "-", "gamma of (5)", lo=0.0, lo_open=True),
    param("plant.axle_load_n", 0.0, "N", "N_0; 0 means M g", lo=0.0),
    param("plant.adhesion.mu_max", _D.adhesion.mu_max, "-", "the rail's true mu_max of (59)", lo=0.0, lo_open=True),
    param("plant.adhesion.s_max", _D.adhesion.s_max, "-", "the rail's true s_max of (59)", lo=0.0, lo_open=True),
    param("plant.adhesion.kappa", _D.adhesion.kappa, "-", "kappa of (59) (also for the rail changes)",
          lo=0.0, lo_open=True),
    param("plant.speed_dependence", NO_SPEED_DEPENDENCE, "-",
          "mu_max falling with speed (Curtius-Kniffler), mu falling with slip velocity (Polach-type) or neither",
          choices=SPEED_DEPENDENCES),
    param("plant.slip_velocity_floor", _D.slip_velocity_floor, "-",
          "A of polach_type: mu (59) x ((1 - A) exp(-B abs(s v)) + A), in [0, 1]", lo=0.0, hi=1.0),
    param("plant.slip_velocity_decay_s_m", _D.slip_velocity_decay_s_m, "s/m", "B of polach_type", lo=0.0),
    param("plant.rail_change_t_s", (), "s", "times of rail changes (dry -> wet ...); empty: none",
          lo=0.0, variable_length=True),
    param("plant.rail_change_mu_max", (), "-", "mu_max after each rail change (as long as rail_change_t_s)",
          lo=0.0, lo_open=True, variable_length=True),
    param("plant.rail_change_s_max", (), "-", "s_max after each rail change (as long as rail_change_t_s)",
          lo=0.0, lo_open=True, variable_length=True),
)


def build_params(v: dict[str, Any]) -> EP07BogieParams:
    """EP07BogieParams from the flat scenario values (``plant.*``, defaults filled in)."""
    times, mus, smaxs = (tuple(v[f"plant.rail_change_{k}"]) for k in ("t_s", "mu_max", "s_max"))
    if not len(times) == len(mus) == len(smaxs):
        raise ValueError("plant.rail_change_t_s, _mu_max and _s_max must have equal lengths")
    kappa = float(v["plant.adhesion.kappa"])
    return EP07BogieParams(
        **{name: float(v[f"plant.{name}"]) for name in _FLOATS},
        axle_load_n=float(v["plant.axle_load_n"]) or None,
        adhesion=AdhesionCurve59(float(v["plant.adhesion.mu_max"]), float(v["plant.adhesion.s_max"]), kappa),
        speed_dependence=str(v["plant.speed_dependence"]),
        rail_changes=tuple(RailChange(float(t), AdhesionCurve59(float(m), float(s), kappa))
                           for t, m, s in zip(times, mus, smaxs)),
    )


ENTRY = PlantEntry(
    name="ep07", plant_class=EP07Bogie, group="plant", parameters=PARAMETERS, build_params=build_params,
    make=lambda params, sensors, seed: EP07Bogie(params, sensors, seed=seed),
    make_at=lambda params, sensors, seed, v0_m_s, s0: EP07Bogie(params, sensors, seed=seed, v0_m_s=v0_m_s, s0=s0),
    wheel_radius_m=lambda params: params.wheel_radius_m, config_prefix="ep07", plots=("run", "estimation"),
    ideal_stopping_distance=ideal_stopping_distance)
