# SPDX-License-Identifier: Apache-2.0
"""The controller's N-axle inputs without ROS (issue 17, docs/four_axle.md, docs/contract.md):
the motor torque from wheel_speed's effort (``torque_input: joint_effort``), the stamped driver's
demand on ``traction_demand`` (``demand.source: topic``) and what a stale or rejected demand
does, the per-joint fail-safe rule (one ControllerCore per joint: a bad input of one axle holds
that axle alone, a bad vehicle input holds every axle), and the parameter cross-checks."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from railslip_control.runtime import parameters as P
from railslip_control.runtime.core import ControllerCore
from railslip_msgs_py.contract.messages import Sample
from railslip_msgs_py.contract.names import TRACTION_DEMAND, VEHICLE_VELOCITY, WHEEL_SPEED

MS = 1_000_000
RAMP_NM = P.defaults()["limits.torque_ramp_nm_s"] * 1e-3  # per 1 ms step
OMEGA, V, T_N = 17.6, 10.0, 30_000.0  # slip 0.1: the law asks for far more than the demands below
JOINTS = ("axle_1", "axle_2", "axle_3", "axle_4")


def demand_core(**extra) -> ControllerCore:
    return ControllerCore({**P.defaults(), "start_enabled": True, "torque_input": "joint_effort",
                           "demand.enabled": True, "demand.source": "topic", "joints": JOINTS, **extra})


def feed(core, k, demand_nm=10_000.0, omega=OMEGA, v=V, torque_nm=T_N, skip=()):
    t = k * MS
    out = []
    if VEHICLE_VELOCITY not in skip:
        out += core.offer(VEHICLE_VELOCITY, Sample(t, v))
    if TRACTION_DEMAND not in skip:
        out += core.offer(TRACTION_DEMAND, Sample(t, demand_nm))
    return out + core.offer(WHEEL_SPEED, Sample(t, omega, torque_nm))


def test_the_stamped_demand_is_applied_and_a_stale_demand_ramps_the_axle_to_zero():
    core = demand_core()
    outs = [o for k in range(1, 101) for o in feed(core, k)]
    assert [o.command_nm for o in outs] == [10_000.0] * 100 and outs[-1].status == "saturated"
    # the demand follows the topic at once (no retune): a new value is applied from its stamp on
    outs = [o for k in range(101, 111) for o in feed(core, k, demand_nm=8_000.0)]
    assert [o.command_nm for o in outs] == [8_000.0] * 10
    # the driver's controller falls silent: for demand.stale_after_s (0.5 s) the last demand
    # holds, then the axle ramps to 0 (traction cut off), never beyond the ramp rate
    outs = [o for k in range(111, 1200) for o in feed(core, k, skip=(TRACTION_DEMAND,))]
    stale_at = next(i for i, o in enumerate(outs) if o.status == "stale_input")
    assert stale_at + 111 == 611  # the first step more than 500 ms after the last demand (k = 110)
    assert all(o.command_nm == 8_000.0 for o in outs[:stale_at])
    ramp = [o.command_nm for o in outs[stale_at:]]
    assert all(0.0 <= b <= a and a - b <= RAMP_NM + 1e-9 for a, b in zip([8_000.0] + ramp, ramp))
    assert ramp[-1] == 0.0 and all(o.status == "stale_input" for o in outs[stale_at:])
    level, message, _ = core.diagnostics(None)
    assert level == "ERROR" and "traction_demand" in message
    # the demand comes back: the command ramps in from 0 (bumpless) up to the new demand
    outs = [o for k in range(1200, 1400) for o in feed(core, k, demand_nm=10_000.0)]
    cmds = [0.0] + [o.command_nm for o in outs]
    assert all(abs(b - a) <= RAMP_NM + 1e-9 for a, b in zip(cmds, cmds[1:]))
    assert outs[0].status == "ramping" and cmds[-1] == 10_000.0 and outs[-1].status == "saturated"


def test_no_demand_yet_holds_the_axle_at_zero():
    core = demand_core()
    outs = [o for k in range(1, 20) for o in feed(core, k, skip=(TRACTION_DEMAND,))]
    assert all(o.command_nm == 0.0 and o.status == "stale_input" for o in outs)


@settings(max_examples=60, deadline=None)
@given(bad=st.sampled_from([math.nan, math.inf, -math.inf, 1e9]), at=st.integers(2, 40))
def test_a_rejected_demand_is_never_applied_and_the_axle_ramps(bad, at):
    core = demand_core()
    outs = [o for k in range(1, at) for o in feed(core, k)]
    # the step waits for a demand of its stamp (it follows the sampling clock) and is taken,
    # held, when the next wheel speed comes (as for any input rejected in its step)
    assert feed(core, at, demand_nm=bad) == []
    held = feed(core, at + 1, skip=(TRACTION_DEMAND,))[:1]
    assert len(held) == 1 and held[0].stamp_ns == at * MS and held[0].status == "invalid_input"
    assert abs(held[0].command_nm - outs[-1].command_nm) <= RAMP_NM + 1e-9 and held[0].command_nm < 10_000.0
    reason = "implausible" if math.isfinite(bad) else "non_finite"
    assert core.monitor.rejected[TRACTION_DEMAND][reason] == 1
    assert math.isfinite(held[0].command_nm)


def test_joint_effort_is_the_motor_torque_and_a_non_finite_one_holds_the_axle():
    core = demand_core(**{"demand.enabled": False})
    outs = [o for k in range(1, 30) for o in feed(core, k)]
    assert all(o.state[11] == T_N for o in outs)  # torque_nm in CONTROLLER_STATE_FIELDS
    held = feed(core, 30, torque_nm=math.nan)
    assert held[0].status == "invalid_input" and math.isfinite(held[0].command_nm)
    assert core.monitor.rejected[WHEEL_SPEED]["non_finite"] == 1
    assert "motor_current" not in core.required  # T_N comes with the wheel speed


def test_one_bad_axle_is_held_alone_and_a_bad_vehicle_input_holds_every_axle():
    """The per-joint rule: one ControllerCore per joint, so a rejected wheel speed (or torque, or
    demand) of axle 2 ramps axle 2 to 0 while axles 1, 3, 4 keep the demand; the vehicle velocity
    is every axle's input, so a bad one holds all four."""
    cores = [demand_core() for _ in JOINTS]
    for k in range(1, 50):
        for core in cores:
            feed(core, k)
    outs = []
    for k in range(50, 150):
        row = []
        for i, core in enumerate(cores):
            row += feed(core, k, omega=math.nan if i == 1 else OMEGA)
        outs.append(row)
    assert all(row[1].status == "invalid_input" for row in outs)
    assert outs[-1][1].command_nm == 0.0
    assert all(row[i].command_nm == 10_000.0 for row in outs for i in (0, 2, 3))
    # NaN vehicle velocities with good wheel speeds: every axle is held and ramps down (each
    # step waits for a velocity of its stamp and is taken, held, when the next wheel speed comes)
    for i, core in enumerate(cores):
        held = [o for k in range(150, 170) for o in feed(core, k, v=math.nan, omega=math.nan if i == 1 else OMEGA)]
        assert len(held) == (20 if i == 1 else 19) and all(o.status == "invalid_input" for o in held)
        cmds = [o.command_nm for o in held]
        assert cmds == ([0.0] * 20 if i == 1 else [10_000.0 - RAMP_NM * (n + 1) for n in range(19)])


@pytest.mark.parametrize("extra, words", [
    ({"torque_input": "motor_current"}, "torque_input must be joint_effort"),
    ({"input_topics": "drive_state"}, "input_topics must be separate"),
    ({"joints": ("axle_1", "axle_1")}, "must not repeat"),
])
def test_several_joints_need_joint_effort_and_separate_topics(extra, words):
    values = {**P.defaults(), "joints": JOINTS, "torque_input": "joint_effort", **extra}
    reasons = P.validate(values)
    assert any(words in r for r in reasons), reasons
    with pytest.raises(ValueError, match=words):
        ControllerCore(values)
    assert not P.validate({**P.defaults(), "joints": JOINTS, "torque_input": "joint_effort"})


def test_a_joints_first_command_for_a_sample_is_its_answer():
    """Lockstep with per-axle controllers: axle_1 answers sample k, then (still waiting for the
    others, its wall-clock watchdog running) ramps with the stamp of its last answered sample, k;
    the simulator steps with axle_1's answer, not the ramp (seen over DDS under load: axle 1 got
    62.5 -> 44.8 kN m instead of the law's -80 kN m, and the run left the offline one)."""
    from railslip_msgs_py.contract.messages import merge_answers

    answers = merge_answers({}, {"axle_1": -80_000.0})
    merge_answers(answers, {"axle_1": 44_845.1})  # the watchdog's ramp, same stamp
    merge_answers(answers, {"axle_2": 62_500.0, "axle_3": 62_500.0})
    merge_answers(answers, {"axle_4": 62_500.0, "axle_1": 0.0})
    assert answers == {"axle_1": -80_000.0, "axle_2": 62_500.0, "axle_3": 62_500.0, "axle_4": 62_500.0}


@pytest.mark.parametrize("enabled", [False, True])
def test_demand_enabled_cannot_be_switched_while_running_with_the_topic_demand(enabled):
    """demand.source topic: the traction_demand input is set up from demand.enabled at configure (the node's
    subscription, the monitor's optional input), so a live switch is refused. Before, switching it on made
    the law obey the demand.torque_nm parameter (0 N m: the 80 kN m command ramped down although the topic
    asked for 30 kN m), switching it off left the steps held whenever the topic it no longer used went
    stale. With demand.source parameter it may be switched."""
    core = ControllerCore({**P.defaults(), "start_enabled": True, "demand.source": "topic", "demand.enabled": enabled})
    reasons = core.update({"demand.enabled": not enabled})
    assert reasons and "demand.enabled" in reasons[0] and core.values["demand.enabled"] is enabled
    assert not core.update({"demand.enabled": enabled, "demand.torque_nm": 1000.0})  # unchanged: accepted
    plain = ControllerCore({**P.defaults(), "start_enabled": True, "demand.enabled": enabled})
    assert not plain.update({"demand.enabled": not enabled})


def test_drive_state_with_joint_effort_is_refused_instead_of_a_zero_motor_torque():
    """drive_state carries the motor currents but no motor torque, and torque_input joint_effort takes T_N
    from wheel_speed's effort: together the law got T_N = 0 N m in every step (the drive_state's trigger
    has no effort), silently. The parameter set is refused, naming both."""
    values = {**P.defaults(), "start_enabled": True, "input_topics": "drive_state", "torque_input": "joint_effort"}
    reasons = P.validate(values)
    assert reasons and "drive_state" in reasons[0] and "joint_effort" in reasons[0]
    with pytest.raises(ValueError, match="drive_state"):
        ControllerCore(values)
    assert not P.validate({**values, "torque_input": "motor_current"})
