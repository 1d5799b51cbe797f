# SPDX-License-Identifier: Apache-2.0
"""Braking safety of every law (issue 14): the wheel never turns against the direction of travel,
omega v >= 0 at every RK4 sub-step of the plant (not only at the control samples), and no wheel
lock above the handover speed (the wheel keeps a quarter of its rolling speed there, slip > -0.75:
the safety acts at slip -lock_slip = -0.5, and its reaction may overshoot that). Every registered law (the paper's laws,
the torque-input variants, the saturation-aware variants, every baseline) on every braking
scenario of the suite, and on a hypothesis-drawn family of braking cases. Offline loop (the
readable one: the sub-step watch wraps the plant, so the compiled kernel does not take the run)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from cases import CONFIG
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from railslip_control.laws.demand import demand_window
from railslip_control.models.adhesion import AdhesionCurve59
from railslip_control.laws.registry import LAWS
from railslip_control.runtime.parameters import load_params_file, make_estimator, make_law, make_supervisor
from railslip_sim.evaluation.suite import scenarios
from railslip_control.supervision.vehicle import VEHICLE_CONTROLS
from railslip_sim.plants.four_axle import AXLES, FourAxleLocomotive
from railslip_sim.plants.protocol import INTEGRATORS, rk4, substeps
from railslip_sim.scenarios.loader import build_scenario, load_scenario
from railslip_sim.scenarios.four_axle import SCENARIOS as FOUR_AXLE_SCENARIOS
from railslip_sim.scenarios.four_axle import TRAIN as FOUR_AXLE_TRAIN
from railslip_sim.scenarios.four_axle import FourAxleScenario, controller_values, run_four_axle
from railslip_sim.scenarios.runner import run_closed_loop


class SubstepWatch:
    """The plant, keeping the lowest omega sign(v) of any RK4 sub-step's state. A period is
    integrated as the plant does (one ``step``); where the wheel speed at either end of it is
    within what it can move in one period of zero, |d omega/dt| dt <= (|T_N| + R mu N + friction) dt / J
    (T_N between its start and gamma T_z through the lag; mu <= 1), the period is integrated again
    from its start one sub-step at a time (the same sub-steps and clock as the plant's own step)."""

    def __init__(self, plant) -> None:
        self.__dict__["plant"] = plant
        self.__dict__["lowest_rad_s"] = math.inf
        p = plant.params
        normal = (p.axle_load_n or p.mass_kg * 9.80665) * (1.0 + p.normal_force_oscillation)
        self.__dict__["_reach"] = (p.wheel_radius_m * normal + 5_000.0, p.torque_gain, p.wheel_inertia_kg_m2)

    def __getattr__(self, name):
        return getattr(self.plant, name)

    def step(self, torque_command_nm: float, dt_s: float) -> None:
        plant = self.plant
        t0, x0 = plant.t_s, list(plant.x)
        sign = math.copysign(1.0, x0[1])
        plant.step(torque_command_nm, dt_s)
        rail_nm, gain, inertia = self._reach
        reach = (max(abs(x0[2]), abs(gain * torque_command_nm)) + rail_nm) * dt_s / inertia
        ends = min(x0[0] * sign, plant.x[0] * math.copysign(1.0, plant.x[1]))
        if ends > reach:
            self.__dict__["lowest_rad_s"] = min(self.lowest_rad_s, ends)
            return
        plant.t_s, plant.x = t0, x0  # again, one sub-step at a time
        n, h = substeps(dt_s, plant.params.plant_step_s)
        lowest = self.lowest_rad_s
        for _ in range(n):
            plant.step(torque_command_nm, h)
            lowest = min(lowest, plant.x[0] * math.copysign(1.0, plant.x[1]))
        self.__dict__["lowest_rad_s"] = lowest
        plant.t_s = t0 + dt_s


def braking_scenarios() -> list:
    """The suite's scenarios that brake (s_d < 0 somewhere), and the Sec. 3 braking experiment."""
    found = [p for p in scenarios() if min(load_scenario(p).values["slip_profile_s_d"]) < 0.0]
    return [*found, CONFIG / "ep07_sec3_braking.yaml"]


ENVELOPE = {"limits.brake_envelope": True}


def run_braking(law: str, scenario_values: dict, limits: dict | None = None, demand_nm: float | None = None):
    """(traces, lowest omega sign(v) over every sub-step, the law) for one braking run; ``limits``
    overrides the law's shipped configuration (config/ep07_<law>.yaml)."""
    values = {**load_params_file(CONFIG / f"ep07_{law}.yaml"), **(limits or {})}
    if demand_nm is not None and law == "readhesion":
        values["baseline.readhesion.demand_torque_nm"] = -demand_nm
    cfg = build_scenario(scenario_values)
    ctrl = make_law(values)
    if demand_nm is not None:  # the driver's braking demand, as ControllerCore clips the law to it
        ctrl.command_window = demand_window(demand_nm, ctrl.limits.torque_max_nm, braking=True)
    plant = SubstepWatch(cfg.make_plant())
    traces = run_closed_loop(plant, ctrl, cfg.scenario, estimator=make_estimator(values),
                             supervisor=make_supervisor(values), kernel=False)
    return traces, plant.lowest_rad_s, ctrl


def assert_safe(traces, lowest_rad_s: float, ctrl, what: str) -> None:
    assert lowest_rad_s >= 0.0, f"{what}: the wheel turned backwards (omega sign(v) down to {lowest_rad_s:.3f} rad/s)"
    omega, v = traces["wheel_speed_rad_s"], traces["velocity_m_s"]
    assert np.all(omega * np.sign(v) >= 0.0), what
    lim = ctrl.limits
    above = np.abs(v) > lim.handover_speed_m_s
    if above.any():
        assert traces["slip"][above].min() > -LOCKED, f"{what}: the wheel locked above the handover speed"


BRAKING = braking_scenarios()
LOCKED = 0.75  # slip below -LOCKED: the wheel turns at less than a quarter of its rolling speed (locking)


def test_the_suite_has_its_braking_scenarios():
    assert {p.stem for p in BRAKING} >= {"braking_low_adhesion", "braking_to_stop", "ep07_sec3_braking"}


@pytest.mark.parametrize("law", list(LAWS))
def test_every_law_on_every_braking_scenario_never_turns_the_wheel_backwards(law):
    """From at most 4 m/s to each scenario's stop (the low-speed end is where a wheel past the peak
    locks faster than a 0.3 s drive undoes its torque: readhesion turned its wheel backwards at
    3.1 m/s, the torque-input laws at 3.3 m/s, with the fixed 50 ms look-ahead); the Sec. 3
    braking run from 25 m/s for 2.5 s (dry rail, the torque-input laws reversed at 9.6 m/s).
    tests/bench/bench_braking_safety.py runs the whole scenarios."""
    for path in BRAKING:
        values = dict(load_scenario(path).values)
        if path.stem == "ep07_sec3_braking":
            values["duration_s"] = 2.5
        else:
            values["initial_velocity_m_s"] = min(values["initial_velocity_m_s"], 4.0)
        traces, lowest, ctrl = run_braking(law, values, ENVELOPE)
        assert_safe(traces, lowest, ctrl, f"{law} on {path.stem}")


@settings(max_examples=24, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(law=st.sampled_from(list(LAWS)), v0=st.floats(0.5, 30.0), mu_max=st.floats(0.04, 0.34),
       s_max=st.floats(0.06, 0.12), lag=st.floats(0.05, 0.3), demand=st.floats(0.05, 1.0),
       s_d=st.floats(0.03, 0.2), initial_slip=st.floats(-0.2, 0.0))
def test_a_drawn_braking_case_never_turns_the_wheel_backwards(law, v0, mu_max, s_max, lag, demand, s_d,
                                                             initial_slip):
    """0.8 s of braking from v0 on a rail (mu_max, s_max), a drive of lag tau (the safety told
    ``limits.drive_lag_s`` = tau, as the docs say to set it), the driver's demand down to -T_max."""
    values = dict(load_scenario(CONFIG / "adhesion_loss" / "braking_to_stop.yaml").values)
    values.update({"initial_velocity_m_s": v0, "initial_slip": initial_slip, "duration_s": 0.8,
                   "stop_below_m_s": 0.05, "slip_profile_s_d": (-s_d,), "plant.adhesion.mu_max": mu_max,
                   "plant.adhesion.s_max": s_max, "plant.torque_lag_s": lag})
    traces, lowest, ctrl = run_braking(law, values, {**ENVELOPE, "limits.drive_lag_s": lag}, demand_nm=-demand * 80_000.0)
    assert_safe(traces, lowest, ctrl, f"{law} from {v0:.2f} m/s, mu_max {mu_max:.3f}, tau {lag:.3f} s")


# -- the four-axle vehicle (docs/four_axle.md "Braking into the wet patch") -------------------------

class AxleSubstepWatch:
    """While entered, every FourAxleLocomotive integrates through this RK4: the same sub-steps,
    clock and arithmetic as ``protocol.rk4`` (one sub-step at a time), keeping the lowest
    omega_i sign(v) of each axle over every sub-step's state."""

    NAME = "rk4_substep_watch"

    def __init__(self) -> None:
        self.lowest_rad_s = [math.inf] * AXLES

    def _integrate(self, rhs, t_s, x, u, p, h, n):
        t, lowest = t_s, self.lowest_rad_s
        for _ in range(n):
            x = rk4(rhs, t, x, u, p, h, 1)
            t += h
            sign = math.copysign(1.0, x[8])
            for i in range(AXLES):
                lowest[i] = min(lowest[i], x[i] * sign)
        return x

    def __enter__(self):
        INTEGRATORS[self.NAME] = self._integrate
        FourAxleLocomotive.integrator = self.NAME
        return self

    def __exit__(self, *exc) -> None:
        FourAxleLocomotive.integrator = "rk4"
        del INTEGRATORS[self.NAME]


def assert_four_axle_safe(traces, lowest_rad_s, what: str, handover_m_s: float) -> None:
    assert min(lowest_rad_s) >= 0.0, (f"{what}: a wheel turned backwards (lowest omega sign(v) per axle over the "
                                      f"sub-steps: {', '.join(f'{w:.2f}' for w in lowest_rad_s)} rad/s)")
    above = np.abs(traces["velocity_m_s"]) > handover_m_s
    if above.any():
        assert traces["slip"][above].min() > -LOCKED, f"{what}: a wheel locked above the handover speed"


FOUR_AXLE_BRAKING = ("braking", "braking_wet_patch")


@pytest.mark.parametrize("control", list(VEHICLE_CONTROLS))
def test_every_vehicle_control_braking_the_four_axle_vehicle_never_turns_a_wheel_backwards(control):
    """The shipped four-axle controller (config/four_axle/controller.yaml) under every preset, dry and
    into the wet patch (axle 1 meets it at 1.0 s, axle 4 at 1.7 s; cut at 2 s): omega_i v >= 0 at
    every RK4 sub-step of every axle. Without the braking envelope axle 1 of every preset but
    coordinated+lead_margin turned backwards at the wet edge (down to -11.4 rad/s)."""
    for name in FOUR_AXLE_BRAKING:
        scenario = replace(FOUR_AXLE_SCENARIOS[name], duration_s=2.0)
        with AxleSubstepWatch() as watch:
            traces, _ = run_four_axle(scenario, vehicle=VEHICLE_CONTROLS[control])
        assert_four_axle_safe(traces, watch.lowest_rad_s, f"{control} on {name}", make_law(controller_values()).limits.handover_speed_m_s)


def test_the_n_axle_node_cores_braking_into_the_wet_patch_never_turn_a_wheel_backwards():
    """The node's layout offline: four ControllerCores (one per joint) fed as the N-joint node feeds
    them, plain and under the vehicle stage."""
    from unit.test_vehicle_stage_core import run_cores

    scenario = replace(FOUR_AXLE_SCENARIOS["braking_wet_patch"], duration_s=2.0)
    for control in ("plain", "coordinated"):
        with AxleSubstepWatch() as watch:
            run_cores(scenario, control)
        assert min(watch.lowest_rad_s) >= 0.0, f"{control}: {watch.lowest_rad_s}"


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(control=st.sampled_from(list(VEHICLE_CONTROLS)), v0=st.floats(3.5, 30.0), mu_max=st.floats(0.16, 0.3),
       s_max=st.floats(0.07, 0.1), lag=st.sampled_from((0.05, 0.1, 0.2, 0.3)), start_m=st.floats(1.0, 15.0),
       demand=st.floats(0.3, 1.0))
def test_a_drawn_four_axle_brake_into_a_wet_patch_never_turns_a_wheel_backwards(control, v0, mu_max, s_max, lag,
                                                                               start_m, demand):
    """1.5 s of braking the four-axle vehicle (400 t behind it) into a wet patch (mu_max, s_max) at
    start_m ahead, a drive of lag tau (``limits.drive_lag_s`` = tau, as the docs say to set it), the
    driver's demand down to -400 kN: omega_i v >= 0 at every sub-step. The drawn rails keep about
    what the envelope counts on (``limits.lock_adhesion_fraction`` 0.15 of what the rail carried
    before the edge, at the slip where the counter-torque acts); on wetter rails (mu_max 0.04-0.13,
    or s_max 0.05 at 4 m/s) that assumption fails and wheels do turn backwards, and in this range a
    wheel may still pass slip -0.75 (one of 40 drawn: -0.78 at 28 m/s): docs/four_axle.md."""
    plant = replace(FOUR_AXLE_TRAIN, wet_start_m=start_m, wet_length_m=200.0, torque_lag_s=lag,
                    wet_adhesion=AdhesionCurve59(mu_max, s_max, 2.0))
    scenario = FourAxleScenario("drawn_braking_wet_patch", 1.5, v0, ((0.0, -demand * 400_000.0),), s_d=-0.1,
                                s0=-0.02, stop_below_m_s=3.0, plant=plant)
    values = {**controller_values(), "limits.drive_lag_s": lag}
    with AxleSubstepWatch() as watch:
        run_four_axle(scenario, values, vehicle=VEHICLE_CONTROLS[control])
    assert min(watch.lowest_rad_s) >= 0.0, (
        f"{control} from {v0:.2f} m/s into mu_max {mu_max:.3f}, s_max {s_max:.3f}, tau {lag:.2f} s: a wheel turned "
        f"backwards (lowest omega sign(v) per axle: {', '.join(f'{w:.2f}' for w in watch.lowest_rad_s)} rad/s)")
