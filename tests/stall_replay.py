# SPDX-License-Identifier: Apache-2.0
"""A stall of the controller in a real-time closed loop, offline and deterministic (no DDS): the
EP07 plant of config/ep07_sec3.yaml runs on with the last command it was given while a
ControllerCore with config/ep07_theorem3.yaml gets no samples, as the real-time simulator
(``mode: realtime``, ``real_time_factor``) runs on while a loaded machine stalls the controller
node. tests/unit/test_stall_recovery.py and tests/bench/stall_recovery.py use it.

Per control period k (1 ms of sim time, ``1 ms / real_time_factor`` of wall time): the plant's
sample goes to the core (every input at the stamp k ms, the trigger last, node clock = the stamp:
sim time), the node's 10 ms timer calls ``tick(wall, clock)`` for every tick due, and the last
command out (a step's or the watchdog's) is held over the period. The stall, from ``stall_at_s``
for ``stall_ms`` of sim time, is one of (``mode``):

- ``watchdog``: no sample reaches the core (its input path stalled) while its timer runs: the wall
  clock's watchdog (``frozen``: law untouched) and then the sim clock's (law held) ramp the command;
- ``stale``: vehicle_velocity stops (the others come): the steps are held (``stale_input``);
- ``frozen``: the whole process stops (no sample, no tick); then its overdue tick and the samples.

Afterwards the core ramps back in to the law (status ``ramping``), as in the real-time runs of
docs/contract.md that lost the slip.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from railslip_control.runtime import parameters as P
from railslip_control.runtime.core import TRACKING_STATUSES, ControllerCore
from railslip_msgs_py.contract.messages import Sample
from railslip_msgs_py.contract.names import (
    DESIRED_SLIP,
    MOTOR_CURRENT,
    VEHICLE_ACCELERATION,
    VEHICLE_VELOCITY,
    WHEEL_SPEED,
)
from railslip_sim.scenarios.loader import load_scenario

CONFIG = Path(__file__).resolve().parents[1] / "config"
MS = 1_000_000
TICK_NS = 10 * MS
MODES = ("watchdog", "stale", "frozen")


@dataclass
class StallRun:
    t_s: list = field(default_factory=list)
    slip: list = field(default_factory=list)
    s_d: list = field(default_factory=list)
    applied_nm: list = field(default_factory=list)  # the command held over the period
    law_nm: list = field(default_factory=list)  # the law's own command (after the core's window)
    torque_nm: list = field(default_factory=list)  # T_N
    status: list = field(default_factory=list)
    # every command published, in order: (wall ns, stamp ns, command, status)
    published: list = field(default_factory=list)
    core: ControllerCore | None = None

    def rms(self, from_s: float = 0.5, to_s: float = math.inf) -> float:
        e = [(s - d) ** 2 for t, s, d in zip(self.t_s, self.slip, self.s_d) if from_s <= t < to_s]
        return math.sqrt(sum(e) / len(e))

    def settled_s(self, after_s: float, band: float = 0.01) -> float:
        """The time after which |slip - s_d| stays within ``band`` (after ``after_s``; inf: never)."""
        last = after_s
        for t, s, d in zip(self.t_s, self.slip, self.s_d):
            if t >= after_s and abs(s - d) > band:
                last = t + 1e-3
        return math.inf if last >= self.t_s[-1] else last


def run_stall(stall_at_s: float | None = 1.0, stall_ms: int = 150, mode: str = "watchdog",
              real_time_factor: float = 0.2, duration_s: float | None = None) -> StallRun:
    if mode not in MODES:
        raise ValueError(f"mode must be one of {', '.join(MODES)}; got {mode!r}")
    values = P.load_params_file(CONFIG / "ep07_theorem3.yaml")
    cfg = load_scenario(CONFIG / "ep07_sec3.yaml")
    plant = cfg.make_plant()
    core = ControllerCore({**values, "start_enabled": True}, sim_time=True)  # as the main job starts it
    motor = P.current_map(values)
    dt = cfg.scenario.control_period_s
    n = int(round((duration_s or cfg.scenario.duration_s) / dt))
    period_ns = int(round(dt * 1e9))
    wall_per_k = int(round(period_ns / real_time_factor))
    k0 = n if stall_at_s is None else int(round(stall_at_s / dt))
    k1 = k0 + int(round(stall_ms * 1e-3 / dt))
    run = StallRun(core=core)
    command, next_tick = 0.0, 0
    for k in range(n):
        meas, truth = plant.measure(), plant.truth()
        t, wall = k * period_ns, k * wall_per_k
        s_d, s_d_rate = cfg.scenario.slip_profile(meas.t_s)
        stalled = k0 <= k < k1
        outs = []
        if stalled and mode == "frozen":
            next_tick = max(next_tick, wall)  # the timer does not run; overdue when the process resumes
        else:
            if k == k1 and mode == "frozen":  # the overdue tick first, then the sample
                for out in filter(None, [core.tick(wall, t)]):
                    outs.append((wall, out))
                next_tick = wall + TICK_NS
            if not (stalled and mode == "watchdog"):
                i_q, i_d = motor.current_a(meas.torque_nm)
                samples = [(VEHICLE_ACCELERATION, Sample(t, meas.accel_m_s2)), (MOTOR_CURRENT, Sample(t, i_q, i_d)),
                           (DESIRED_SLIP, Sample(t, s_d, s_d_rate)), (WHEEL_SPEED, Sample(t, meas.wheel_speed_rad_s))]
                if not (stalled and mode == "stale"):
                    samples.insert(0, (VEHICLE_VELOCITY, Sample(t, meas.velocity_m_s)))
                for topic, sample in samples:
                    outs += [(wall, o) for o in core.offer(topic, sample, now_ns=t, wall_ns=wall)]
            while next_tick <= wall:
                out = core.tick(next_tick, t)
                if out is not None:
                    outs.append((next_tick, out))
                next_tick += TICK_NS
        for at, out in outs:
            command = out.command_nm
            run.published.append((at, out.stamp_ns, out.command_nm, out.status))
        run.t_s.append(truth.t_s)
        run.slip.append(truth.slip)
        run.s_d.append(s_d)
        run.applied_nm.append(command)
        run.law_nm.append(core.law.command_nm)
        run.torque_nm.append(truth.torque_nm)
        run.status.append(core.status)
        plant.step(command, dt)
    return run


def ramp_violations(run: StallRun, ramp_nm_s: float) -> list[tuple]:
    """Consecutive published commands, not both tracking, further apart than the ramp allows over
    the larger of their stamp gap and their wall-time gap (the watchdog ramps on the wall clock)."""
    bad = []
    for a, b in zip(run.published, run.published[1:]):
        if a[3] in TRACKING_STATUSES and b[3] in TRACKING_STATUSES:
            continue
        gap_s = max(b[0] - a[0], b[1] - a[1], MS) * 1e-9
        if abs(b[2] - a[2]) > ramp_nm_s * gap_s + 1e-6:
            bad.append((a, b))
    return bad
