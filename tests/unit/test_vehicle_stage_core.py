# SPDX-License-Identifier: Apache-2.0
"""The vehicle-level control in the controller core (``vehicle.control``, docs/four_axle.md): four
ControllerCores under one VehicleStage, fed the four-axle plant's samples as the N-joint node feeds
them, give the offline runner's commands (``run_four_axle(..., vehicle=VEHICLE_CONTROLS[...])``)
through the wet edge; ``plain`` is the stage-free node; a rejected input still ramps its joint to 0."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from railslip_control.runtime import parameters as P
from railslip_control.runtime.core import ControllerCore, VehicleStage
from railslip_control.supervision.vehicle import VEHICLE_CONTROLS
from railslip_msgs_py.contract.messages import Sample
from railslip_msgs_py.contract.names import DESIRED_SLIP, TRACTION_DEMAND, VEHICLE_VELOCITY, WHEEL_SPEED
from railslip_sim.plants.four_axle import AXLES, FourAxleLocomotive
from railslip_sim.scenarios import four_axle as F

JOINTS = tuple(f"axle_{i + 1}" for i in range(AXLES))
WET_EDGE = replace(F.SCENARIOS["wet_patch"], duration_s=1.7)  # axle 1 meets the patch at 1.31 s, axle 2 at 1.49 s


def node_cores(control: str, **extra):
    values = {**F.controller_values(), "start_enabled": True, "torque_input": "joint_effort", "demand.enabled": True,
              "demand.source": "topic", "joints": JOINTS, "vehicle.control": control, **extra}
    cores = [ControllerCore(values) for _ in JOINTS]
    stage = VehicleStage(cores, cores[0].values) if control != "plain" else None
    return cores, stage


def run_cores(scenario, control: str, bad_from_k: int | None = None):
    """The node's order: the vehicle inputs, the demand (observed whole, then offered per joint),
    the wheel speeds (observed whole, then per joint)."""
    cores, stage = node_cores(control)
    plant = FourAxleLocomotive(scenario.plant)
    plant.reset(scenario.v0_m_s, scenario.s0)
    dt, r = scenario.control_period_s, scenario.plant.wheel_radius_m
    n = int(round(scenario.duration_s / dt))
    commands, statuses = np.full((n, AXLES), np.nan), []
    for k in range(n):
        meas = plant.measure()
        t_ns = k * 1_000_000
        d = scenario.demand_n(meas.t_s) * r / AXLES
        omegas = list(meas.wheel_speed_rad_s)
        if bad_from_k is not None and k >= bad_from_k:
            omegas[1] = math.nan
        for core in cores:
            core.offer(VEHICLE_VELOCITY, Sample(t_ns, meas.velocity_m_s))
            core.offer(DESIRED_SLIP, Sample(t_ns, scenario.s_d, 0.0))
        if stage is not None:
            stage.observe_demands([d] * AXLES)
        for core in cores:
            core.offer(TRACTION_DEMAND, Sample(t_ns, d))
        if stage is not None:
            stage.observe_torques(t_ns, meas.torque_nm)
        outs = [core.offer(WHEEL_SPEED, Sample(t_ns, omegas[i], meas.torque_nm[i])) for i, core in enumerate(cores)]
        for i, out in enumerate(outs):
            (o,) = [o for o in out if o.stamp_ns == t_ns]
            commands[k, i] = o.command_nm
        statuses.append([o[-1].status for o in outs])
        plant.step(list(commands[k]), dt)
    return commands, statuses


def test_the_cores_under_the_vehicle_stage_equal_the_offline_runner_through_the_wet_edge():
    control = "coordinated+lead_margin"
    offline, _ = F.run_four_axle(WET_EDGE, vehicle=VEHICLE_CONTROLS[control])
    commands, _ = run_cores(WET_EDGE, control)
    np.testing.assert_allclose(commands, offline["torque_command_nm"], rtol=0, atol=1e-9)
    assert np.all(np.max(np.abs(offline["slip"]), axis=0) < F.LOST_SLIP)
    # the stage acted: the plain cores (vehicle.control plain, today's node) give other commands
    plain, _ = F.run_four_axle(WET_EDGE)
    assert np.max(np.abs(plain["torque_command_nm"] - commands)) > 1_000.0


def test_a_rejected_wheel_speed_ramps_its_joint_to_zero_whatever_the_stage_says():
    sc = replace(F.SCENARIOS["dry_full"], duration_s=0.4)
    commands, statuses = run_cores(sc, "coordinated+lead_margin", bad_from_k=200)
    ramp = P.defaults()["limits.torque_ramp_nm_s"] * 1e-3
    held = commands[200:, 1]
    assert all(s[1] == "invalid_input" for s in statuses[200:])
    assert np.all(np.diff(np.abs(np.concatenate(([commands[199, 1]], held)))) <= 1e-9)
    assert np.all(np.abs(np.diff(np.concatenate(([commands[199, 1]], held)))) <= ramp + 1e-6)
    assert held[-1] == 0.0 or abs(held[-1]) < abs(commands[199, 1])
    assert all(s[0] != "invalid_input" for s in statuses[200:])


@pytest.mark.parametrize(("extra", "words"), [
    ({"joints": ("axle_1",)}, "several joints"),
    ({"demand.enabled": False}, "demand.enabled"),
    ({"vehicle.axle_offsets_m": (0.0, 2.7, 10.5)}, "one offset per joint"),
    ({"vehicle.axle_offsets_m": (0.0, 10.5, 2.7, 13.2)}, "grow"),
])
def test_vehicle_control_is_refused_where_it_cannot_run(extra, words):
    values = {**P.defaults(), "torque_input": "joint_effort", "demand.enabled": True, "joints": JOINTS,
              "vehicle.control": "coordinated+lead_margin", **extra}
    assert any(words in r for r in P.validate(values)), P.validate(values)
    assert not any(words in r for r in P.validate({**values, "vehicle.control": "plain"}))


def test_a_live_update_of_the_limit_and_the_model_reaches_the_vehicle_stage():
    """A live update (every core's, as the node applies it) of limits.torque_max_nm and model.wheel_radius_m:
    the vehicle stage's redistribution, demand windows, coordinator, fast cuts and its supervisors take the
    new limit and radius, as a stage built on the updated cores has them; its state is kept. Before, they
    kept the limit and model of the start (a raised limit was never redistributed, a lowered one
    redistributed beyond what the laws may give)."""
    cores, stage = node_cores("coordinated+lead_margin")
    sc = replace(F.SCENARIOS["dry_full"], duration_s=0.05)
    plant = FourAxleLocomotive(sc.plant)
    plant.reset(sc.v0_m_s, sc.s0)
    changes = {"limits.torque_max_nm": 40_000.0, "model.wheel_radius_m": 0.6}
    for k in range(50):
        if k == 20:
            assert not any(core.update(changes) for core in cores)
        meas = plant.measure()
        t_ns, d = k * 1_000_000, sc.demand_n(meas.t_s) * sc.plant.wheel_radius_m / AXLES
        for core in cores:
            core.offer(VEHICLE_VELOCITY, Sample(t_ns, meas.velocity_m_s))
            core.offer(DESIRED_SLIP, Sample(t_ns, sc.s_d, 0.0))
        stage.observe_demands([d] * AXLES)
        for core in cores:
            core.offer(TRACTION_DEMAND, Sample(t_ns, d))
        stage.observe_torques(t_ns, meas.torque_nm)
        outs = [core.offer(WHEEL_SPEED, Sample(t_ns, meas.wheel_speed_rad_s[i], meas.torque_nm[i]))
                for i, core in enumerate(cores)]
        plant.step([out[-1].command_nm for out in outs], sc.control_period_s)
    _, fresh = node_cores("coordinated+lead_margin", **changes)
    got, want = stage.controller, fresh.controller
    assert stage.torque_max_nm == fresh.torque_max_nm == got.torque_max_nm == want.torque_max_nm == 40_000.0
    assert got.wheel_radius_m == want.wheel_radius_m == 0.6
    assert got.coordinator.torque_max_nm == want.coordinator.torque_max_nm
    assert [c.torque_max_nm for c in got.cuts] == [c.torque_max_nm for c in want.cuts]
    assert [(s.model, s.torque_max_nm) for s in got.supervisors] == [(s.model, s.torque_max_nm)
                                                                      for s in want.supervisors]
    assert got.x1_m > 0.4  # the state was kept (the odometer ran on through the update)
