# SPDX-License-Identifier: Apache-2.0
"""The four-axle locomotive offline: four per-axle controllers under a driver's demand (issue 17).

Per control period k: measure the plant (:class:`~railslip_sim.plants.four_axle.FourAxleLocomotive`),
give each axle's law its own wheel speed and motor torque, the shared vehicle velocity and the
driver's demand through the :class:`~railslip_control.laws.demand.DemandRule`, hold the four
commands over the period (ZOH). The demand is a total tractive effort F_d(t) [N] (piecewise
linear, signed: braking < 0), shared equally: each axle's torque demand is D = F_d R / 4.

Scenarios (:data:`SCENARIOS`, docs/four_axle.md): full demand on dry rail, a 200 m wet patch met
at 15 m/s, part demand, braking. ``python -m railslip_sim.scenarios.four_axle --out DIR`` runs
them, prints the figures of issue 17 and writes the plots.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from railslip_control.supervision.vehicle import (  # noqa: F401 (VEHICLE_SUPERVISOR: named here as before)
    VEHICLE_CONTROLS,
    VEHICLE_SUPERVISOR,
    VehicleController,
    VehicleSettings,
)
from railslip_control.paths import config_dir
from railslip_control.runtime import parameters as P
from railslip_sim.plants.four_axle import AXLES, FourAxleLocomotive, FourAxleParams

CONTROLLER_CONFIG = "four_axle/controller.yaml"  # under config/
LOST_SLIP = 0.5  # |s| above this: the axle is lost (issue 17)


def controller_values(path: str | Path | None = None) -> dict:
    """The per-axle controller's full parameter set (config/four_axle/controller.yaml)."""
    return P.load_params_file(path or config_dir() / CONTROLLER_CONFIG)


@dataclass(frozen=True)
class FourAxleScenario:
    """One run of the four-axle vehicle."""

    name: str
    duration_s: float
    v0_m_s: float
    demand_points: tuple[tuple[float, float], ...]  # (t_s, F_d [N]) piecewise linear
    s_d: float = 0.1  # signed as the demand
    s0: float = 0.02
    control_period_s: float = 1e-3
    stop_below_m_s: float = 0.0
    plant: FourAxleParams = field(default_factory=FourAxleParams)
    controller_config: str = CONTROLLER_CONFIG  # under config/

    def demand_n(self, t_s: float) -> float:
        """F_d(t) [N]."""
        pts = self.demand_points
        if t_s <= pts[0][0]:
            return pts[0][1]
        for (t0, f0), (t1, f1) in zip(pts, pts[1:]):
            if t_s < t1:
                return f0 + (f1 - f0) * (t_s - t0) / (t1 - t0)
        return pts[-1][1]


# a 400 t train behind the 80 t locomotive; RK4 at 0.25 ms (the wheel modes stay well resolved above 3 m/s)
TRAIN = FourAxleParams(trailing_mass_kg=400_000.0, plant_step_s=2.5e-4)
FULL_N = 400_000.0  # above the ~270 kN the dry rail gives: the slip law limits every axle
PART_N = 130_000.0  # about half of the dry-rail limit: the demand is applied, no slip control
WET_PART_N = 200_000.0  # 75 % of the dry-rail limit: on the wet patch axle 1 cannot apply its share

SCENARIOS: dict[str, FourAxleScenario] = {
    "dry_full": FourAxleScenario("dry_full", 8.0, 10.0, ((0.0, FULL_N),), plant=TRAIN),
    "wet_patch": FourAxleScenario("wet_patch", 17.0, 15.0, ((0.0, FULL_N),),
                                  plant=replace(TRAIN, wet_start_m=20.0, wet_length_m=200.0)),
    "part_demand": FourAxleScenario("part_demand", 6.0, 10.0, ((0.0, 0.0), (1.0, PART_N)), plant=TRAIN),
    "braking": FourAxleScenario("braking", 6.0, 20.0, ((0.0, -FULL_N),), s_d=-0.1, s0=-0.02,
                                stop_below_m_s=3.0, plant=TRAIN),
    # the patch at a demand the dry rail gives but the wet rail does not give axle 1: redistribution's case
    "wet_patch_part": FourAxleScenario("wet_patch_part", 17.0, 15.0, ((0.0, WET_PART_N),),
                                       plant=replace(TRAIN, wet_start_m=20.0, wet_length_m=200.0)),
    # braking into the same patch (from 20 m/s; the wheels must never turn backwards: omega v >= 0)
    "braking_wet_patch": FourAxleScenario("braking_wet_patch", 6.0, 20.0, ((0.0, -FULL_N),), s_d=-0.1, s0=-0.02,
                                          stop_below_m_s=3.0,
                                          plant=replace(TRAIN, wet_start_m=20.0, wet_length_m=200.0)),
    # the same patch on a fast drive (tau = 0.05 s) with the drive-matched tau_0 (docs/adhesion_loss.md)
    "wet_patch_fast_drive": FourAxleScenario(
        "wet_patch_fast_drive", 17.0, 15.0, ((0.0, FULL_N),),
        plant=replace(TRAIN, wet_start_m=20.0, wet_length_m=200.0, torque_lag_s=0.05),
        controller_config="four_axle/controller_fast_drive.yaml"),
}

# The vehicle-level control (railslip_control/supervision/vehicle.py, docs/four_axle.md): the
# re-adhesion supervisor per axle (issue 14's defaults), its fast cut, the coordinator and the
# redistribution. "plain": the per-axle laws under the demand rule alone (the previous controller).
# the presets live beside the controller (the controller node's vehicle.control); named here as before
TRACE_AXLE_FIELDS = ("slip", "torque_nm", "torque_command_nm", "demand_nm", "law_nm", "limiting",
                     "adhesion_force_n", "normal_force_n", "available_force_n", "mu_max", "cap_nm",
                     "axle_demand_nm")
TRACE_FIELDS = ("t_s", "velocity_m_s", "distance_m", "tractive_effort_n", "ideal_tractive_effort_n",
                "demand_n")


def run_four_axle(scenario: FourAxleScenario, values: dict | None = None, hysteresis: float = 0.02,
                  vehicle: VehicleSettings | None = None, bound_axles=()):
    """Run the scenario with four fresh laws from ``values`` under the vehicle-level control
    ``vehicle`` (:mod:`railslip_control.supervision.vehicle`; None: the demand rule alone); return
    (traces, rules). Per-axle traces have shape (n, 4).

    ``bound_axles`` (0-based): the non-realisable bang-bang reference for these axles (the
    bound row of issue 14, :func:`railslip_sim.evaluation.adhesion_loss.run_row`): from the first
    control period whose start finds the axle on a rail of lower μ_max than the period before
    (the plant's truth), T_z = -sign(s_d) T_max until the slip has risen past s_d + 0.02 and is
    back at s_d, then the axle's law again (its filters restarted). The lowest peak slip any
    controller of this drive (lag, T_max) reaches from the same state at the edge."""
    values = values if values is not None else controller_values(config_dir() / scenario.controller_config)
    # the per-joint cores of the node run these stages; this runner hands the laws the readings and s_d itself,
    # so values asking for them would be run without them, silently
    unmodelled = [f"{name} {values[name]!r}" for name, plain in (
        ("estimator.type", "none"), ("supervisor.enabled", False), ("s_d_mode", "fixed")) if values[name] != plain]
    if unmodelled:
        raise ValueError(f"run_four_axle runs the laws without the estimation stage, the per-joint supervisor and "
                         f"the peak seeker (the vehicle-level control is `vehicle`): {', '.join(unmodelled)}")
    plant = FourAxleLocomotive(scenario.plant)
    plant.reset(scenario.v0_m_s, scenario.s0)
    laws = [P.make_law(values) for _ in range(AXLES)]
    ctrl = VehicleController(laws, scenario.plant.axle_offsets_m, vehicle, hysteresis,
                             scenario.plant.wheel_radius_m)
    rules = ctrl.rules
    bound = _BangBang(scenario, bound_axles, laws[0].limits.torque_max_nm)
    uses_accel = laws[0].uses_acceleration
    dt = scenario.control_period_s
    r = scenario.plant.wheel_radius_m
    n = int(round(scenario.duration_s / dt))
    rows = {k: np.full(n, np.nan) for k in TRACE_FIELDS}
    rows.update({k: np.full((n, AXLES), np.nan) for k in TRACE_AXLE_FIELDS})
    k = 0
    for k in range(n):
        meas = plant.measure()
        truth = plant.truth()
        if scenario.stop_below_m_s > 0.0 and abs(truth.velocity_m_s) < scenario.stop_below_m_s:
            break
        f_d = scenario.demand_n(meas.t_s)
        d = f_d * r / AXLES
        accel = meas.accel_m_s2 if uses_accel else 0.0
        cmd = ctrl.step(meas.wheel_speed_rad_s, meas.velocity_m_s, meas.torque_nm, d, scenario.s_d, dt,
                        accel_m_s2=accel)
        if bound_axles:
            cmd = bound.apply(plant, truth, cmd, laws)
        rows["t_s"][k] = truth.t_s
        rows["velocity_m_s"][k] = truth.velocity_m_s
        rows["distance_m"][k] = truth.distance_m
        rows["tractive_effort_n"][k] = truth.tractive_effort_n
        rows["ideal_tractive_effort_n"][k] = truth.ideal_tractive_effort_n
        rows["demand_n"][k] = f_d
        rows["slip"][k] = truth.slip
        rows["torque_nm"][k] = truth.torque_nm
        rows["torque_command_nm"][k] = cmd
        rows["demand_nm"][k] = d
        rows["law_nm"][k] = [rule.law_nm for rule in rules]
        rows["limiting"][k] = [1.0 if rule.limiting else 0.0 for rule in rules]
        rows["adhesion_force_n"][k] = truth.adhesion_force_n
        rows["normal_force_n"][k] = truth.normal_force_n
        rows["available_force_n"][k] = truth.available_force_n
        rows["mu_max"][k] = truth.mu_max
        rows["cap_nm"][k] = ctrl.caps
        rows["axle_demand_nm"][k] = ctrl.demands_nm
        plant.step(cmd, dt)
    else:
        k = n
    return {name: v[:k] for name, v in rows.items()}, rules


class _BangBang:
    """The bang-bang reference of :func:`run_four_axle` (``bound_axles``)."""

    def __init__(self, scenario: FourAxleScenario, axles, torque_max_nm: float) -> None:
        self.axles, self.s_d, self.t_max = tuple(axles), scenario.s_d, torque_max_nm
        self.prev = [None] * AXLES
        self.banging = [False] * AXLES
        self.past = [False] * AXLES

    def apply(self, plant: FourAxleLocomotive, truth, cmd, laws) -> list[float]:
        cmd = list(cmd)
        sign = 1.0 if self.s_d >= 0.0 else -1.0
        for i in self.axles:
            curve = plant.params.curve(i, plant.x[9])  # the rail of this period (plant.step's rule)
            if self.prev[i] is not None and curve.mu_max < self.prev[i].mu_max:
                self.banging[i], self.past[i] = True, False
            self.prev[i] = curve
            if not self.banging[i]:
                continue
            s = sign * truth.slip[i]
            self.past[i] = self.past[i] or s > abs(self.s_d) + 0.02
            if self.past[i] and s <= abs(self.s_d):
                self.banging[i] = False
                continue
            laws[i]._in_band = False  # restart the law's filters when the bang ends
            laws[i].command_nm = laws[i].output_nm = cmd[i] = -sign * self.t_max
        return cmd


def te_ratio(traces, mask=None) -> float:
    """∫ |Σ F_a,i| dt / ∫ Σ μ_max,i N_i dt over the run (or where ``mask`` is true) [-]."""
    te, ideal = np.abs(traces["tractive_effort_n"]), traces["ideal_tractive_effort_n"]
    if mask is not None:
        te, ideal = te[mask], ideal[mask]
    return float(te.sum() / ideal.sum()) if ideal.size else math.nan


def wet_mask(traces, plant: FourAxleParams):
    """True while any axle is on the contaminated stretch."""
    x = traces["distance_m"]
    on = np.zeros(x.shape, dtype=bool)
    for d in plant.axle_offsets_m:
        here = x - d
        on |= (here >= plant.wet_start_m) & (here < plant.wet_start_m + plant.wet_length_m)
    return on


def figures(scenario: FourAxleScenario, traces, rules) -> dict[str, float]:
    """The figures issue 17 asks for, for one run."""
    cmd, dem = traces["torque_command_nm"], traces["demand_nm"]
    nz = np.abs(dem) > 0.0
    peaks = np.nanmax(np.abs(traces["slip"]), axis=0)
    out = {
        "te_ratio": te_ratio(traces),
        "max_abs_slip": float(np.nanmax(np.abs(traces["slip"]))),
        "max_abs_slip_axle": "/".join(f"{p:.3f}" for p in peaks),
        "axles_lost": int(np.sum(np.nanmax(np.abs(traces["slip"]), axis=0) > LOST_SLIP)),
        "limiting_fraction": float(np.mean(traces["limiting"])),
        "mode_switches": int(sum(rule.switches for rule in rules)),
        "max_demand_error": float(np.max(np.abs(cmd[nz] - dem[nz]) / np.abs(dem[nz]))) if nz.any() else math.nan,
        "end_velocity_m_s": float(traces["velocity_m_s"][-1]),
        # omega v >= 0 <=> omega R / v = 1 + s >= 0: no wheel turned against the motion
        "min_omega_r_over_v": float(np.nanmin(1.0 + traces["slip"])),
    }
    if scenario.plant.wet_length_m > 0.0:
        wet = wet_mask(traces, scenario.plant)
        out["te_ratio_wet"] = te_ratio(traces, wet)
        # the effort delivered against the effort asked for while any axle is on the patch
        asked = np.abs(traces["demand_n"][wet]).sum()
        out["effort_vs_demand_wet"] = float(np.abs(traces["tractive_effort_n"][wet]).sum() / asked) if asked else math.nan
    return out


def plot_four_axle(name: str, traces, out_dir: str | Path) -> Path:
    """One PNG: the four slips, axle torques vs demand, total TE vs the ideal."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = traces["t_s"]
    fig, axes = plt.subplots(3, 1, figsize=(9, 10), sharex=True)
    for i in range(AXLES):
        axes[0].plot(t, traces["slip"][:, i], label=f"axle {i + 1}")
        axes[1].plot(t, traces["torque_nm"][:, i] / 1e3, label=f"T_N axle {i + 1}")
    axes[0].set_ylabel("slip s_i [-]")
    axes[0].legend(loc="best")
    axes[1].plot(t, traces["demand_nm"][:, 0] / 1e3, "k--", label="demand D")
    axes[1].set_ylabel("axle torque [kN m]")
    axes[1].legend(loc="best", fontsize=8)
    axes[2].plot(t, traces["tractive_effort_n"] / 1e3, label="Σ F_a,i")
    axes[2].plot(t, np.sign(traces["demand_n"]) * traces["ideal_tractive_effort_n"] / 1e3, "--",
                 label="ideal Σ μ_max,i N_i")
    axes[2].plot(t, traces["demand_n"] / 1e3, "k:", label="demand F_d")
    axes[2].set_ylabel("tractive effort [kN]")
    axes[2].set_xlabel("t [s]")
    axes[2].legend(loc="best")
    fig.suptitle(f"four-axle locomotive: {name}")
    fig.tight_layout()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"four_axle_{name}.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="", help="folder for the plots (none if empty)")
    ap.add_argument("--scenario", action="append", choices=tuple(SCENARIOS), help="run only these")
    ap.add_argument("--params-file", default=None, help="controller parameter file")
    ap.add_argument("--vehicle", action="append", choices=tuple(VEHICLE_CONTROLS),
                    help="vehicle-level control (default: plain and coordinated)")
    ap.add_argument("--bound", action="store_true",
                    help="also the bang-bang bound rows for axle 1 and axle 2 (scenarios with a wet patch)")
    args = ap.parse_args(argv)
    values = controller_values(args.params_file) if args.params_file else None
    for name in args.scenario or SCENARIOS:
        sc = SCENARIOS[name]
        rows = [(v, VEHICLE_CONTROLS[v], ()) for v in args.vehicle or ("plain", "coordinated")]
        if args.bound and sc.plant.wet_length_m > 0.0:
            rows += [("bound_axle_1", None, (0,)), ("bound_axle_2", None, (1,))]
        for label, vehicle, bound_axles in rows:
            t0 = time.perf_counter()
            traces, rules = run_four_axle(sc, values, vehicle=vehicle, bound_axles=bound_axles)
            figs = figures(sc, traces, rules)
            line = " ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in figs.items())
            print(f"{name} [{label}]: {line} wall_s={time.perf_counter() - t0:.1f}", flush=True)
            if args.out:
                plot_four_axle(f"{name}_{label}", traces, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
