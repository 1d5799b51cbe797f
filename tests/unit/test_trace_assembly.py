# SPDX-License-Identifier: Apache-2.0
"""Traces joined on stamps (railslip_sim.evaluation.trace_assembly): a frozen-clock watchdog of the
controller (lockstep merely slow) publishes its ramp with the stamp of an answered sample, or an
earlier one when the node clock is behind the samples, and with the state of a later moment. The
trace at that stamp is the step's, in the live assembler and from a bag alike."""

from __future__ import annotations

from railslip_control.runtime import parameters as P
from railslip_control.runtime.core import ControllerCore
from railslip_msgs_py.contract.messages import Sample
from railslip_msgs_py.contract.names import (
    CONTROLLER_STATE_FIELDS,
    MOTOR_CURRENT,
    VEHICLE_ACCELERATION,
    VEHICLE_VELOCITY,
    WHEEL_SPEED,
)
from railslip_sim.evaluation.trace_assembly import TraceAssembler

MS = 1_000_000


def _feed(core, k):
    t = k * MS
    out = []
    for topic, sample in ((VEHICLE_VELOCITY, Sample(t, 10.0 + 1e-3 * k)), (MOTOR_CURRENT, Sample(t, 760.0, 0.0)),
                          (VEHICLE_ACCELERATION, Sample(t, 3.0))):
        out += core.offer(topic, sample, t, t)
    return out + core.offer(WHEEL_SPEED, Sample(t, 17.6 + 2e-3 * k), t, t)


def test_a_frozen_clock_watchdog_state_does_not_replace_the_step_state_of_its_stamp():
    core = ControllerCore({**P.defaults(), "start_enabled": True}, sim_time=True)
    outputs = [o for k in range(1, 151) for o in _feed(core, k)]
    # 0.2 s of wall time without a sample while the node clock (/clock) is ten samples behind
    watchdog = core.tick(150 * MS + 200 * MS, 140 * MS)
    assert watchdog is not None and watchdog.status == "watchdog" and not watchdog.step
    step_140 = next(o for o in outputs if o.stamp_ns == 140 * MS)
    assert watchdog.stamp_ns == step_140.stamp_ns  # the stamp of an earlier step, already in the trace
    slip = CONTROLLER_STATE_FIELDS.index("slip")
    assert watchdog.state[slip] != step_140.state[slip]  # the state of step 150, not of step 140

    assembler = TraceAssembler()
    for o in outputs + [watchdog]:  # publication order
        assembler.add_controller_state(o.stamp_ns, dict(zip(CONTROLLER_STATE_FIELDS, o.state)))
        assembler.add_torque_command(o.stamp_ns, o.command_nm)
    for o in outputs:
        assembler.add_ground_truth(o.stamp_ns, {"slip": 0.1})
    traces = assembler.traces()
    i = int(traces["t_s"].searchsorted(0.140 - 1e-12))
    assert traces["controller_slip"][i] == step_140.state[slip]
    assert traces["torque_command_nm"][i] == step_140.command_nm
