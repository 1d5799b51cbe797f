# SPDX-License-Identifier: Apache-2.0
"""Vehicle-level traction control over the per-axle laws of a multi-axle locomotive (issue 17).

Beyond the paper (one bogie, one wheel). What a locomotive's traction control does besides each
axle's slip law, written as pure pieces with explicit state and a plain ``dt_s``:

1. **Macro-slip detection per axle**: the re-adhesion supervisor
   (:class:`~railslip_control.supervision.readhesion.ReadhesionSupervisor`) on each axle's slip
   and slip rate. A trip is the event the other pieces act on; whether the supervisor also
   shapes the law's reference is its own ``enabled`` setting.
2. **Fast cut** (:class:`FastCut`, per axle): on a trip (the supervisor's, or its own: the slip
   growing faster than ``trip_rate_1_s`` for ``persistence_s``, which comes long before the slip
   is past the reference when the axle ran below it at part demand) the command goes to -sign(s_d) T_max at
   once (through the demand rule's cap, :mod:`railslip_control.laws.demand`) until the wheel
   decelerates against the vehicle (slip rate below ``-release_rate_1_s`` signed by s_d, or no
   slip left in the direction of s_d); then the cap is set to the torque T_N reached and rises at
   ``release_rate_nm_s``, so the law takes over through min(T_law, cap) without a jump of the
   applied torque. The realisable counterpart of the bang-bang bound (issue 14), which cuts from
   the first period on the bad rail: the fast cut starts when the detection trips.
3. **Coordinator** (:class:`AxleCoordinator`): the trailing axles learn from the leading ones.
   When axle i trips at odometer position x_1 (axle 1's position, integrated from the vehicle
   velocity), the spot is at track position p = x_1 - d_i (d_i: how far axle i runs behind axle
   1), provided axle i had held its slip within ``steady_band`` of its reference for ``steady_s``
   up to its latest departure from that band before the trip (a trip out of a transient, e.g. every axle at once at a start under full
   demand, is no news of the rail). Axle j > i reaches p after t_go,j = (p - (x_1 - d_j)) / v. From t_go,j <= ``lead_s`` on it
   is told to arrive with at most the target torque T_a,j = ``arrive_fraction`` x |T_N,j| (latched
   when the warning starts), with the closed-form command of a first-order drive of lag τ
   (``drive_lag_s``, the controller's nominal τ_0), recomputed every period from the measured T_N::

       u_j = (T_a,j - |T_N,j| e^(-t_go,j/τ)) / (1 - e^(-t_go,j/τ))      (clipped to [-T_max, T_a,j])

   i.e. the command that brings T_N from its present value to T_a,j exactly at the spot if the
   drive were the nominal first-order lag; a slower drive is caught up with by the recomputation.
   Past the spot the cap stays at T_a,j for ``hold_m``, then rises at ``release_rate_nm_s`` until
   it no longer binds. The cap enters the demand rule like the fast cut's (min of the two).
4. **Redistribution** (:func:`redistribute`): the demand an axle cannot apply (its law limits it,
   or a cap does) is handed to the axles that apply their demand in full, shared equally and up
   to T_max each, so the total effort holds while some axle is short of adhesion. Computed from
   the previous period's commands (causal, no algebraic loop).

Everything works on magnitudes in the direction of s_d (traction and braking alike) and for
forward travel (v > 0: axle 1 leads); for v <= 0 the coordinator gives no caps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from railslip_control.checks import check_positive
from railslip_control.laws.demand import DemandRule
from railslip_control.supervision.readhesion import ReadhesionSupervisor, SupervisorSettings

__all__ = ["VEHICLE_CONTROLS", "VEHICLE_SUPERVISOR", "AxleCoordinator", "CoordinatorSettings", "FastCut",
           "FastCutSettings", "VehicleController", "VehicleSettings", "arrival_command", "redistribute", "time_to_go"]


# -- the coordinator -------------------------------------------------------------------------------
@dataclass(frozen=True)
class CoordinatorSettings:
    """See the module docstring, item 3. Times in s, distances in m, torques in N m."""

    lead_s: float = 0.3
    arrive_fraction: float = 0.6
    drive_lag_s: float = 0.2
    hold_m: float = 1.0
    release_rate_nm_s: float = 100_000.0
    merge_m: float = 5.0  # a report within this of a known spot is the same spot
    steady_s: float = 0.3  # a trip is news of the rail only after the axle held |s - s_ref| < steady_band this long
    steady_band: float = 0.02

    def __post_init__(self) -> None:
        check_positive(self, ("lead_s", "arrive_fraction", "drive_lag_s", "release_rate_nm_s"))
        check_positive(self, ("hold_m", "merge_m", "steady_s", "steady_band"), allow_zero=True)
        if self.arrive_fraction > 1.0:
            raise ValueError("CoordinatorSettings.arrive_fraction must be <= 1")


def time_to_go(spot_m: float, x1_m: float, offset_m: float, v_m_s: float) -> float:
    """t_go = (p - (x_1 - d_j)) / v [s]: when axle j (d_j behind axle 1) reaches the spot p."""
    return (spot_m - (x1_m - offset_m)) / v_m_s


def arrival_command(target_nm: float, torque_nm: float, t_go_s: float, lag_s: float,
                    torque_max_nm: float) -> float:
    """The magnitude command u that brings a first-order drive (lag ``lag_s``) from |T_N| =
    ``torque_nm`` to ``target_nm`` in ``t_go_s`` (module docstring, item 3), clipped to
    [-T_max, target]; at or past the spot (t_go <= 0) it is the target."""
    if t_go_s <= 0.0:
        return target_nm
    decay = math.exp(-t_go_s / lag_s)
    u = (target_nm - torque_nm * decay) / (1.0 - decay)
    return max(-torque_max_nm, min(target_nm, u))


class AxleCoordinator:
    """The trailing axles learn from the leading ones (module docstring, item 3).

    ``report(axle, x1_m)`` registers a trip of ``axle`` (0-based) with axle 1 at ``x1_m``;
    ``step(x1_m, v_m_s, torques_nm, dt_s)`` returns one cap per axle (a magnitude in the direction
    of s_d; ``inf`` where none binds). ``spots`` lists (p, reporting axle); ``warned[j]`` the spot
    axle j is acting on (None when free).
    """

    def __init__(self, offsets_m, settings: CoordinatorSettings, torque_max_nm: float) -> None:
        self.offsets_m = tuple(float(d) for d in offsets_m)
        if any(b < a for a, b in zip(self.offsets_m, self.offsets_m[1:])):
            raise ValueError("AxleCoordinator: offsets_m must grow from the leading axle back")
        self.settings = settings
        self.torque_max_nm = torque_max_nm
        n = len(self.offsets_m)
        self.spots: list[tuple[float, int]] = []
        self.warned: list[float | None] = [None] * n
        self._target = [math.nan] * n
        self._release = [math.inf] * n
        self.warnings = 0

    def report(self, axle: int, x1_m: float) -> None:
        p = x1_m - self.offsets_m[axle]
        for q, who in self.spots:
            if abs(q - p) <= self.settings.merge_m and who <= axle:
                return  # a spot already known from this axle or one ahead of it
        self.spots.append((p, axle))

    def step(self, x1_m: float, v_m_s: float, torques_nm, dt_s: float) -> list[float]:
        st = self.settings
        caps = [math.inf] * len(self.offsets_m)
        if not (math.isfinite(x1_m) and math.isfinite(v_m_s)):
            return caps
        for j, d in enumerate(self.offsets_m):
            torque = abs(torques_nm[j]) if math.isfinite(torques_nm[j]) else 0.0
            spot = self.warned[j]
            if spot is None and v_m_s > 0.0:
                ahead = [p for p, who in self.spots if who < j and 0.0 < time_to_go(p, x1_m, d, v_m_s) <= st.lead_s]
                if ahead:
                    spot = self.warned[j] = min(ahead)
                    self._target[j] = st.arrive_fraction * torque
                    self._release[j] = math.inf
                    self.warnings += 1
            if spot is None:
                continue
            past_m = (x1_m - d) - spot
            if past_m < st.hold_m:
                t_go = time_to_go(spot, x1_m, d, v_m_s) if v_m_s > 0.0 else 0.0
                caps[j] = arrival_command(self._target[j], torque, t_go, st.drive_lag_s, self.torque_max_nm)
                continue
            if not math.isfinite(self._release[j]):
                self._release[j] = self._target[j]
            self._release[j] += st.release_rate_nm_s * dt_s
            if self._release[j] >= self.torque_max_nm:
                self.warned[j], self._release[j] = None, math.inf
            else:
                caps[j] = self._release[j]
        behind = x1_m - self.offsets_m[-1] - st.hold_m - 1.0
        self.spots = [(p, who) for p, who in self.spots if p >= behind or any(w == p for w in self.warned)]
        return caps


# -- the fast cut ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FastCutSettings:
    """See the module docstring, item 2."""

    trip_rate_1_s: float = 2.0  # the slip grows faster than this (signed by s_d) ...
    persistence_s: float = 0.003  # ... for this long on end: cut (besides the supervisor's trips)
    release_rate_1_s: float = 0.5  # the wheel decelerates against the vehicle faster than this: stop cutting
    release_rate_nm_s: float = 200_000.0  # then the cap rises at this rate from the T_N reached

    def __post_init__(self) -> None:
        check_positive(self, ("trip_rate_1_s", "release_rate_1_s", "release_rate_nm_s"))
        check_positive(self, ("persistence_s",), allow_zero=True)


class FastCut:
    """Per axle: ``trip()`` starts a cut; ``step(s, s_rate, s_ref, torque_nm, dt_s)`` returns the
    cap (magnitude in the direction of s_d; -T_max while cutting, inf when free). ``cutting``,
    ``cuts`` describe it."""

    def __init__(self, settings: FastCutSettings, torque_max_nm: float) -> None:
        self.settings = settings
        self.torque_max_nm = torque_max_nm
        self.cutting = False
        self.cuts = 0
        self._cap = math.inf
        self._suspect_s = 0.0

    def trip(self) -> None:
        if not self.cutting:
            self.cuts += 1
        self.cutting = True

    def step(self, s: float, s_rate_1_s: float, s_ref: float, torque_nm: float, dt_s: float) -> float:
        """``s``, ``s_rate_1_s``, ``s_ref`` signed as s_d is, ``torque_nm`` the measured T_N."""
        sign = 1.0 if s_ref >= 0.0 else -1.0
        st = self.settings
        if math.isfinite(s_rate_1_s) and sign * s_rate_1_s > st.trip_rate_1_s:
            self._suspect_s += dt_s
            if self._suspect_s >= st.persistence_s - 1e-12:
                self.trip()
        else:
            self._suspect_s = 0.0
        if self.cutting:
            done = sign * s_rate_1_s < -st.release_rate_1_s or sign * s <= 0.0
            if not done:
                return -self.torque_max_nm
            self.cutting = False
            self._cap = sign * torque_nm if math.isfinite(torque_nm) else 0.0
            return self._cap
        if math.isfinite(self._cap):
            self._cap += self.settings.release_rate_nm_s * dt_s
            if self._cap >= self.torque_max_nm:
                self._cap = math.inf
        return self._cap


# -- redistribution ------------------------------------------------------------------------------------
def redistribute(demands_nm, applied_nm, short, torque_max_nm: float) -> list[float]:
    """Module docstring, item 4: axle i with ``short[i]`` true could not apply its demand; its
    shortfall max(0, |D_i| - |T_i|) (``applied_nm``: last period's command) is shared equally by
    the axles that are not short, each up to T_max. Magnitudes keep the demands' signs; returns
    the new demands. Nothing moves when every axle (or none) is short."""
    n = len(demands_nm)
    free = [i for i in range(n) if not short[i]]
    if not free or len(free) == n:
        return [float(d) for d in demands_nm]
    gap = sum(max(0.0, abs(demands_nm[i]) - abs(applied_nm[i])) for i in range(n) if short[i])
    extra = gap / len(free)
    out = [float(d) for d in demands_nm]
    for i in free:
        sign = 1.0 if demands_nm[i] >= 0.0 else -1.0
        out[i] = sign * min(torque_max_nm, abs(demands_nm[i]) + extra)
    return out


# -- the composition ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class VehicleSettings:
    """Which of the module docstring's pieces run. ``supervisor``: the per-axle re-adhesion
    supervisor's settings (its ``enabled`` says whether it shapes the reference; detection runs
    whenever ``fast_cut`` or ``coordinator`` is set); None with neither: the plain demand rule."""

    supervisor: SupervisorSettings | None = None
    fast_cut: FastCutSettings | None = None
    coordinator: CoordinatorSettings | None = None
    redistribute: bool = False
    slip_scale: tuple[float, ...] | None = None  # s_d,i = slip_scale[i] s_d (None: all 1)
    braking_slip_scale: tuple[float, ...] | None = None  # the same for s_d < 0 (None: slip_scale)

    def __post_init__(self) -> None:
        for name in ("slip_scale", "braking_slip_scale"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, tuple(float(x) for x in getattr(self, name)))
                check_positive(self, (name,))


class VehicleController:
    """N per-axle laws under the driver's demand with the vehicle-level pieces of the module
    docstring. ``step(omegas, v, torques, demand_nm, s_d, dt_s, accel)`` returns the N commands
    T_z,i; after a step ``caps``, ``demands_nm`` (after redistribution), ``references`` and
    ``x1_m`` (the odometer) describe it. With default :class:`VehicleSettings` it is exactly N
    :class:`~railslip_control.laws.demand.DemandRule` steps."""

    def __init__(self, laws, offsets_m, settings: VehicleSettings | None = None, hysteresis: float = 0.02,
                 wheel_radius_m: float | None = None) -> None:
        self.laws = list(laws)
        n = len(self.laws)
        if len(tuple(offsets_m)) != n:
            raise ValueError("VehicleController: one offset per law")
        self.settings = st = settings or VehicleSettings()
        self.rules = [DemandRule(hysteresis) for _ in range(n)]
        t_max = self.laws[0].limits.torque_max_nm
        self.torque_max_nm = t_max
        self._radius_from_law = not wheel_radius_m
        self.wheel_radius_m = wheel_radius_m or self.laws[0].model.wheel_radius_m
        detect = st.fast_cut is not None or st.coordinator is not None
        sup = st.supervisor
        self._shape = sup is not None and sup.enabled  # the supervisor shapes the law's reference
        if detect:  # detection runs on the supervisor's trip rule whether or not it shapes
            sup = replace(sup, enabled=True) if sup is not None else SupervisorSettings(enabled=True)
        self.supervisors = [ReadhesionSupervisor(sup, model=self.laws[0].model, torque_max_nm=t_max)
                            for _ in range(n)] if sup is not None else None
        self.cuts = [FastCut(st.fast_cut, t_max) for _ in range(n)] if st.fast_cut is not None else None
        self.coordinator = AxleCoordinator(offsets_m, st.coordinator, t_max) if st.coordinator is not None else None
        self.x1_m = 0.0
        self._slip_prev = [math.nan] * n
        self._cmd_prev = [0.0] * n
        self._short = [False] * n
        self.caps = [math.inf] * n
        self.demands_nm = [0.0] * n
        self.references = [math.nan] * n
        self.trips = [0] * n
        self.reports = [0] * n
        self._steady = [0.0] * n
        self._held = [0.0] * n

    def retune(self, law) -> None:
        """The laws were retuned (a live update: ``law`` is one of them, all alike): take the torque limit and
        the model from it again, as a controller built on them now has them; every state is kept."""
        t_max = law.limits.torque_max_nm
        self.torque_max_nm = t_max
        if self._radius_from_law:
            self.wheel_radius_m = law.model.wheel_radius_m
        for sup in self.supervisors or ():
            sup.model, sup.torque_max_nm = law.model, t_max
        for cut in self.cuts or ():
            cut.torque_max_nm = t_max
        if self.coordinator is not None:
            self.coordinator.torque_max_nm = t_max

    def step(self, omegas_rad_s, v_m_s: float, torques_nm, demand_nm, s_d: float, dt_s: float,
             accel_m_s2: float = 0.0) -> list[float]:
        """``demand_nm``: one torque demand D per axle (signed as s_d), or one for all. The three
        phases :meth:`begin`, :meth:`axle` (+ the demand rule) and :meth:`finish` in a row (the
        controller node calls them from its per-joint cores)."""
        self.begin(v_m_s, torques_nm, demand_nm, dt_s)
        out = []
        for i, law in enumerate(self.laws):
            s_ref, cap = self.axle(i, omegas_rad_s[i], v_m_s, torques_nm[i], s_d, dt_s)
            out.append(self.rules[i].step(law, self.demands_nm[i], omegas_rad_s[i], v_m_s, torques_nm[i], s_ref,
                                          dt_s, accel_m_s2=accel_m_s2, cap_nm=cap))
        self.finish(out, [rule.limiting or rule.capped for rule in self.rules])
        return out

    def begin(self, v_m_s: float, torques_nm, demand_nm, dt_s: float) -> None:
        """The vehicle-level part of a period, before any axle's law: redistribution (from the
        previous period's commands), the odometer x_1 += v dt, the coordinator's caps (every
        axle's measured T_N)."""
        n = len(self.laws)
        demands = list(demand_nm) if isinstance(demand_nm, (list, tuple)) else [demand_nm] * n
        if self.settings.redistribute:
            demands = redistribute(demands, self._cmd_prev, self._short, self.torque_max_nm)
        self.demands_nm = demands
        if math.isfinite(v_m_s) and math.isfinite(dt_s):
            self.x1_m += v_m_s * dt_s
        self.caps = self.coordinator.step(self.x1_m, v_m_s, torques_nm, dt_s) if self.coordinator else [math.inf] * n

    def axle(self, i: int, omega_rad_s: float, v_m_s: float, torque_nm: float, s_d: float,
             dt_s: float) -> tuple[float, float]:
        """Axle ``i``'s part of the period (after :meth:`begin`): its slip reference (the margin,
        the supervisor's shaping) and its cap (coordinator, fast cut); returns (s_ref, cap_nm)."""
        n = len(self.laws)
        scale = self.settings.slip_scale
        if s_d < 0.0 and self.settings.braking_slip_scale is not None:
            scale = self.settings.braking_slip_scale
        if scale is not None and len(scale) != n:
            raise ValueError(f"VehicleSettings.slip_scale: need {n} values, got {len(scale)}")
        caps = self.caps
        s_d_i = s_d * scale[i] if scale is not None else s_d
        s_ref = s_d_i
        if self.supervisors is not None:
            r = self.wheel_radius_m
            v_min = self.laws[0].limits.v_min_m_s
            s = (omega_rad_s * r - v_m_s) / v_m_s if abs(v_m_s) > v_min else math.nan
            rate = (s - self._slip_prev[i]) / dt_s if math.isfinite(self._slip_prev[i]) else 0.0
            self._slip_prev[i] = s
            sup = self.supervisors[i]
            before = sup.trips
            ref, _ = sup.step(s, rate, s_d_i, 0.0, dt_s)
            tripped = sup.trips > before
            if self._shape:
                s_ref = ref
            cs = self.settings.coordinator
            if cs is not None:  # how long the slip held the band up to its latest departure from it
                if abs(s - s_ref) < cs.steady_band:
                    self._steady[i] += dt_s
                    self._held[i] = self._steady[i]
                else:
                    self._steady[i] = 0.0
            if tripped:
                self.trips[i] += 1
                if cs is not None and self._held[i] >= cs.steady_s - 1e-12:
                    self.reports[i] += 1
                    self.coordinator.report(i, self.x1_m)
                if self.cuts is not None:
                    self.cuts[i].trip()
            if self.cuts is not None:
                caps[i] = min(caps[i], self.cuts[i].step(s, rate, ref, torque_nm, dt_s))
        self.references[i] = s_ref
        return s_ref, caps[i]

    def finish(self, commands_nm, short) -> None:
        """After every axle: the commands T_z,i and which axles fell short of their demand (mode
        flag or cap), for the next period's redistribution."""
        self._cmd_prev = list(commands_nm)
        self._short = list(short)


# -- presets (docs/four_axle.md; the controller node's ``vehicle.control``) -----------------------------
VEHICLE_SUPERVISOR = SupervisorSettings(enabled=True)
VEHICLE_CONTROLS: dict[str, VehicleSettings | None] = {
    "plain": None,
    "supervisor": VehicleSettings(supervisor=VEHICLE_SUPERVISOR),
    "supervisor+cut": VehicleSettings(supervisor=VEHICLE_SUPERVISOR, fast_cut=FastCutSettings()),
    "supervisor+coordinator": VehicleSettings(supervisor=VEHICLE_SUPERVISOR, coordinator=CoordinatorSettings()),
    "coordinated": VehicleSettings(supervisor=VEHICLE_SUPERVISOR, fast_cut=FastCutSettings(),
                                   coordinator=CoordinatorSettings(), redistribute=True),
    # the leading axle runs on the rising side (s_d,1 = 0.62 s_d in traction, 0.5 s_d in braking, where
    # it carries the most load): the margin its bound needs at tau = 0.3 s (docs/four_axle.md)
    "coordinated+lead_margin": VehicleSettings(supervisor=VEHICLE_SUPERVISOR, fast_cut=FastCutSettings(),
                                               coordinator=CoordinatorSettings(), redistribute=True,
                                               slip_scale=(0.62, 1.0, 1.0, 1.0),
                                               braking_slip_scale=(0.5, 1.0, 1.0, 1.0)),
}
