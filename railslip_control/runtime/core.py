# SPDX-License-Identifier: Apache-2.0
"""The controller node's decisions, free of ROS: which samples to act on, with which inputs, what
to output, and what to do when the inputs stop. The node (live, over DDS) and the offline re-run
of a bag both drive this class, so a re-run reproduces what the node did.

One control step is a pipeline (each stage a method, so a stage can be added without touching
the others):

    inputs -> monitor (stamps, plausibility, staleness; supervision.input_monitor)
           -> estimator (``_estimate``: railslip_control.estimation) -> supervisor (hook: ``_supervise``)
           -> law (the paper's controller)     -> limits / ramp (``_limit``)

Feed decoded samples with :meth:`offer`; every control step comes back as a :class:`StepOutput` to
publish. :meth:`tick` is the watchdog, called by the node's timer. Rules (docs/fail_safe.md):

- Ramps (beyond the paper): while the law is not tracking (disabled, stale or rejected inputs,
  the watchdog, the velocity guard, a time-base resync) the command moves towards its target at
  most ``limits.torque_ramp_nm_s`` x dt per step. When the law takes over again (enable, recovery,
  a retune) it starts from the last command and is rate-limited the same way until it meets the
  law's own command (status ``ramping``; adaptation frozen meanwhile). The only unramped start is
  the very first command after configure: the law is in charge from its first sample, as in the
  offline loop (``start_enabled`` in lockstep).
- |command| <= ``limits.torque_max_nm`` always; a non-finite command or an arithmetic error of
  the law is never passed on: the law is restarted and the command ramps to 0.
- Watchdog: no accepted wheel-speed sample for ``watchdog_timeout_s``. In real time (no sim time)
  on the wall clock: the law is held and the command ramps to 0 over wall time, each command
  stamped with the node clock. Under sim time, first on the sim clock (the clock runs, the wheel
  speed does not): the same, in sim time. Second, on the wall clock (a frozen /clock, or lockstep
  that is merely slow): commands ramping to 0 are published but the law's state is not touched
  and they carry the stamp of the last answered sample, so a lockstep simulator never takes one
  for the answer to the sample in flight; when samples resume the law goes on as if nothing had
  happened (the plant in lockstep applies only the answers to its samples).
"""

from __future__ import annotations

import math
from collections import defaultdict, deque
from dataclasses import dataclass
from typing import Any

from railslip_control.laws.demand import demand_window
from railslip_control.supervision.vehicle import VEHICLE_CONTROLS, VehicleController
from railslip_control.runtime import parameters as P
from railslip_control.supervision.input_monitor import FUTURE, OUT_OF_ORDER, TOO_OLD, VALUE_REASONS, InputMonitor
from railslip_msgs_py.contract.names import (
    DESIRED_SLIP,
    DRIVE_STATE,
    MOTOR_CURRENT,
    STATUS_CODES,
    TRACTION_DEMAND,
    VEHICLE_ACCELERATION,
    VEHICLE_VELOCITY,
    WHEEL_SPEED,
)

TRACKING_STATUSES = ("tracking", "saturated")


def _within(ramp: tuple[float, float], demand: tuple[float, float]) -> tuple[float, float]:
    """The ramp-in window cut to the demand's; where they do not meet, the ramp's edge nearest
    the demand (the rate limit wins)."""
    lo, hi = max(ramp[0], demand[0]), min(ramp[1], demand[1])
    if lo <= hi:
        return lo, hi
    edge = ramp[0] if demand[1] < ramp[0] else ramp[1]
    return edge, edge
HEARTBEAT_NS = 1_000_000_000  # at 0 N m the watchdog repeats its command once a second
LATENCY_WINDOW_NS = 1_000_000_000  # latency p50/p99 over the last second of the node clock
TICK_NS = 10_000_000  # the node calls tick() every 10 ms of wall time
STALL_NS = 25_000_000  # a tick later than this after the previous one: the node was stalled
LATE_NS = STALL_NS - TICK_NS  # an accepted wheel-speed sample older than this on arrival came late


@dataclass(frozen=True)
class StepOutput:
    stamp_ns: int
    command_nm: float
    status: str
    state: tuple[float, ...]  # in CONTROLLER_STATE_FIELDS order
    step: bool = True  # False: a watchdog command, not the answer to a sample


class ControllerCore:
    def __init__(self, values: dict[str, Any], sim_time: bool = False) -> None:
        reasons = P.validate(values)
        if reasons:
            raise ValueError("invalid parameters: " + "; ".join(reasons))
        self.values = {**P.defaults(), **values}
        self.sim_time = bool(sim_time)
        self.law = P.make_law(self.values)
        # the limits the output stage enforces (|T| <= torque_max, the ramps): the newest accepted values',
        # from the update on, also in steps that never reach the law (a rejected trigger, the watchdog),
        # where law.limits are still the old ones until the law is retuned at its next step
        self.limits = self.law.limits
        self.estimator = P.make_estimator(self.values)
        self.supervisor = P.make_supervisor(self.values)
        self.requested_slip = math.nan  # s_d before the supervisor (desired_slip is the law's)
        self.current_map = P.current_map(self.values)
        self.period_ns = int(round(self.values["control_period_s"] * 1e9))
        # T_N from the drive's current (motor.*) or, torque_input joint_effort, from wheel_speed's effort
        self.torque_from_effort = self.values["torque_input"] == "joint_effort"
        required = [VEHICLE_VELOCITY] + ([] if self.torque_from_effort else [MOTOR_CURRENT])
        if self.law.uses_acceleration:
            required.append(VEHICLE_ACCELERATION)
        if self.values["require_desired_slip"]:
            required.append(DESIRED_SLIP)
        self.required = tuple(required)
        self.monitor = InputMonitor(self.required, 0, 0)
        self.monitor.optional = () if DESIRED_SLIP in self.required else (DESIRED_SLIP,)
        # the driver's demand from traction_demand: waited for while it follows the sampling clock
        # (as an optional desired_slip), stale after demand.stale_after_s (docs/four_axle.md)
        self.demand_topic = bool(self.values["demand.enabled"]) and self.values["demand.source"] == "topic"
        if self.demand_topic:
            self.monitor.optional += (TRACTION_DEMAND,)
        self._configure_monitor()
        self.enabled = bool(self.values["start_enabled"])
        self.pending = None
        self.last_step_ns: int | None = None
        self.applied_nm: float | None = None  # the last command the drive was told to apply
        self.status = "disabled"
        self.stale_reasons: list[str] = []
        self.steps = 0
        self.events: dict[str, int] = defaultdict(int)
        self.log: list[str] = []  # ERROR lines for the node's logger (drained by the node)
        self.notes: list[str] = []  # INFO lines for the node's logger, logged after the publish (drained by the node)
        self._ramp_in = False
        self._retune_pending = False
        self.vehicle: tuple[VehicleStage, int] | None = None  # (the stage over the node's cores, this joint)
        # watchdog
        self.last_trigger_wall_ns: int | None = None  # wall time of the last accepted wheel-speed sample
        self.last_trigger_ns: int | None = None  # its stamp
        self._reported_triggers = (0, 0)  # (accepted, rejected) wheel-speed samples at the last report
        self._last_output_wall_ns: int | None = None  # wall time of the last step answered
        self._last_output: tuple[int, bool] | None = None  # (stamp, was a step) of the last output
        self.watchdog_reason = ""
        self._wd_kind = ""  # "", "wall" (law held), "sim" (law held, sim time), "frozen" (law untouched)
        self._wd_on_wall = False
        self._wd_last_ns = 0
        self._wd_nm = 0.0
        self._wd_sent_zero_ns: int | None = None
        # latency of the answers (node clock)
        self.latency: deque[tuple[int, int]] = deque()
        self.stalls: deque[tuple[int, int]] = deque(maxlen=200)  # (end on the node clock, length) [ns]
        # accepted wheel-speed samples that arrived more than LATE_NS after their stamp (a transport
        # that re-sent them, a stalled gateway): (arrival on the node clock, stamp to arrival) [ns],
        # overlapping ones merged. They feed the wall watchdog on arrival, so a wall-time bound
        # judged from stamps has to know them (docs/fail_safe.md, "Latency and load")
        self.late_inputs: deque[tuple[int, int]] = deque(maxlen=200)
        self._last_tick_wall_ns: int | None = None
        self.missed_samples = 0
        self.samples_too_fast = 0
        self._too_fast_reported = 0

    def _ns(self, name: str) -> int:
        return int(round(float(self.values[name]) * 1e9))

    def _configure_monitor(self) -> None:
        v, m = self.values, self.monitor
        # dv/dt that the law does not take but the Kalman stage fuses: the reading of the trigger's stamp
        # is waited for (lockstep: deterministic whichever topic arrives first), a bad one never holds
        m.awaited = (VEHICLE_ACCELERATION,) if (
            VEHICLE_ACCELERATION not in self.required and v["estimator.type"] != "none"
            and float(v["estimator.accel_noise_m_s2"]) > 0.0) else ()
        m.stale_after_ns, m.sync_tolerance_ns = self._ns("stale_after_s"), self._ns("sync_tolerance_s")
        m.future_tolerance_ns, m.max_age_ns = self._ns("stamps.future_tolerance_s"), self._ns("stamps.max_age_s")
        m.resync_samples = int(v["stamps.resync_samples"])
        current = float(v["plausibility.current_max_a"])
        torque = float(v["plausibility.torque_max_nm"])
        m.limits = {WHEEL_SPEED: (float(v["plausibility.wheel_speed_max_rad_s"]),
                                  torque if self.torque_from_effort else 0.0),
                    TRACTION_DEMAND: (torque, 0.0),
                    VEHICLE_VELOCITY: (float(v["plausibility.velocity_max_m_s"]), 0.0),
                    VEHICLE_ACCELERATION: (float(v["plausibility.acceleration_max_m_s2"]), 0.0),
                    MOTOR_CURRENT: (current, current),
                    DESIRED_SLIP: (float(v["plausibility.desired_slip_max"]),
                                   float(v["plausibility.desired_slip_rate_max_1_s"]))}

    # -- parameters and enable ---------------------------------------------------------------
    def update(self, changes: dict[str, Any]) -> list[str]:
        """Validate a parameter update; apply it from the next step on, or change nothing."""
        reasons = P.validate_update(self.values, changes)
        if self.demand_topic != (bool(changes.get("demand.enabled", self.values["demand.enabled"]))
                                 and self.values["demand.source"] == "topic"):
            # the traction_demand input (the node's subscription, the monitor's optional input) is set up
            # from demand.enabled at configure: switched while running, the law would be limited by the
            # demand.torque_nm parameter instead of the topic's demand, or held when a topic it no longer
            # uses goes stale
            reasons.append("demand.enabled is fixed while running with demand.source topic (set it before "
                           "configure)")
        if not reasons:
            self.values.update(changes)
            self.limits = P.build_settings(self.values)[2]
            self._configure_monitor()  # the samples of the next step are judged by the new rules (plausibility)
            self._retune_pending = True
        return reasons

    def set_enabled(self, enabled: bool) -> None:
        """Enable: the law restarts (theta_f = 1, a = 1) and ramps in from the last command.
        Disable: the command ramps to 0 (steps and the watchdog's tick) and stays there."""
        if enabled and not self.enabled:
            self.law.reset()
            self.estimator.reset()
            self.supervisor.reset()
            self._ramp_in = self.applied_nm is not None
            self.events["enabled"] += 1
        self.enabled = enabled

    def force_zero(self) -> None:
        """The node has published 0 N m on its own (cleanup, shutdown): carry on from there."""
        self.applied_nm = 0.0
        self.law.command_nm = self.law.output_nm = 0.0

    # -- samples --------------------------------------------------------------------------------
    def reject(self, topic: str, reason: str, stamp_ns: int | None = None,
               now_ns: int | None = None) -> list[StepOutput]:
        """A message that could not even be decoded (the node's contract check: no joint of this
        core, empty or short arrays, a drive_state that breaks its layout). When it is a trigger
        (wheel_speed, drive_state) with a stamp (``stamp_ns``) that can be trusted, it is answered
        with a ramp step (``invalid_input``), as a trigger with a bad value is: the last torque is
        not held until the watchdog. Returns that step (or nothing)."""
        self.monitor.reject(topic, reason)
        if stamp_ns is None or topic not in (WHEEL_SPEED, DRIVE_STATE):
            return []
        return self._answer_rejected(WHEEL_SPEED, int(stamp_ns), reason, now_ns)

    def offer(self, topic: str, sample, now_ns: int | None = None, wall_ns: int | None = None) -> list[StepOutput]:
        """Take one decoded sample (``now_ns``: the node clock, ``wall_ns``: a steady clock; both
        optional); return the control steps it completed (0, 1 or 2)."""
        out = self._offer(topic, sample, now_ns, wall_ns)
        if out and wall_ns is not None:
            self._last_output_wall_ns = wall_ns
        return out

    def _offer(self, topic: str, sample, now_ns: int | None, wall_ns: int | None) -> list[StepOutput]:
        reason = self.monitor.offer(topic, sample, now_ns)
        if reason is not None:
            return self._answer_rejected(topic, sample.stamp_ns, reason, now_ns)
        if topic != WHEEL_SPEED:
            return self._try_step(force=False)
        if wall_ns is not None:
            self.last_trigger_wall_ns = wall_ns
        if now_ns is not None and now_ns - sample.stamp_ns > LATE_NS:
            self._note_late(sample.stamp_ns, now_ns)
        if self.last_trigger_ns is not None and 0 < sample.stamp_ns - self.last_trigger_ns < self.period_ns // 2:
            self.samples_too_fast += 1  # a flood: faster than the control period
        self.last_trigger_ns = sample.stamp_ns
        out = self._try_step(force=True) if self.pending is not None else []
        if self.last_step_ns is not None and sample.stamp_ns - self.last_step_ns > 3 * self.period_ns // 2:
            self.missed_samples += (sample.stamp_ns - self.last_step_ns) // self.period_ns - 1
        self.pending = sample
        return out + self._try_step(force=False)

    def _note_late(self, stamp_ns: int, now_ns: int) -> None:
        late = self.late_inputs
        if late and stamp_ns <= late[-1][0]:  # overlaps the last late interval: one interval
            end, length = late.pop()
            late.append((max(end, now_ns), max(end, now_ns) - min(end - length, stamp_ns)))
        else:
            late.append((now_ns, now_ns - stamp_ns))

    def offer_drive_state(self, drive, now_ns: int | None = None, wall_ns: int | None = None) -> list[StepOutput]:
        """Take one decoded drive_state (every input of one sample, one stamp): its entries are
        offered as the samples of the separate topics they stand for, the trigger last, so the
        step is taken with this message's inputs alone, exactly as from the separate topics."""
        for topic, sample in ((VEHICLE_VELOCITY, drive.vehicle_velocity), (MOTOR_CURRENT, drive.motor_current),
                              (VEHICLE_ACCELERATION, drive.vehicle_acceleration), (DESIRED_SLIP, drive.desired_slip)):
            if sample is not None:
                self.offer(topic, sample, now_ns, wall_ns)
        return self.offer(WHEEL_SPEED, drive.wheel_speed, now_ns, wall_ns)

    def _answer_rejected(self, topic, t_ns, reason, now_ns) -> list[StepOutput]:
        """A rejected wheel-speed sample is answered with a ramp towards 0 (a gateway gets its
        answer; nothing is held) when its stamp can be trusted: its value was bad (``invalid_input``)
        or it is the second or later of a run of increasing samples behind the time base (a
        gateway restart: ``resync``, until the new time base is taken). It never feeds the watchdog."""
        if topic != WHEEL_SPEED or self._wd_kind:
            return []
        if reason == OUT_OF_ORDER and self.monitor.chain_length(topic) >= 2:
            status = "resync"
            if self.status != "resync":
                self.log.append(f"{WHEEL_SPEED}: time base jumped back to {t_ns} ns (gateway restart?): torque "
                                f"ramps to 0; a new time base after {self.monitor.resync_samples} samples")
        elif reason in VALUE_REASONS and self.monitor.check_stamp(topic, t_ns, now_ns) is None and (
                self.last_step_ns is None or t_ns > self.last_step_ns):
            status = "invalid_input"
        else:
            return []
        dt_s = self._dt_s(t_ns)
        self.pending = None
        self.last_step_ns = self.monitor.last_step_ns = t_ns
        return [self._hold(t_ns, status, dt_s, math.nan)]

    def _dt_s(self, t_ns: int) -> float:
        """The step's dt: the stamp gap, at most 2 periods; one period for the first step and after
        a time base that jumped back."""
        gap = self.period_ns if self.last_step_ns is None else t_ns - self.last_step_ns
        return (min(gap, 2 * self.period_ns) if gap > 0 else self.period_ns) * 1e-9

    def _try_step(self, force: bool) -> list[StepOutput]:
        trigger = self.pending
        if trigger is None or not (force or self.monitor.ready(trigger.stamp_ns)):
            return []
        self.pending = None
        if self._retune_pending:
            self._retune()
        t_ns = trigger.stamp_ns
        dt_s = self._dt_s(t_ns)
        self.last_step_ns = self.monitor.last_step_ns = t_ns
        if self._wd_kind:
            self._watchdog_over()
        latest = self.monitor.latest
        if self.torque_from_effort:
            torque_nm = trigger.extra
        else:
            current = latest.get(MOTOR_CURRENT)
            torque_nm = self.current_map.torque_nm(current.value, current.extra) if current else math.nan
        if not self.enabled:
            return [self._hold(t_ns, "disabled", dt_s, torque_nm)]
        self.stale_reasons = self.monitor.stale(t_ns) + (self._demand_stale(t_ns) if self.demand_topic else []) + (
            self._desired_slip_stale(t_ns) if DESIRED_SLIP in self.monitor.optional else [])
        if self.stale_reasons:
            return [self._hold(t_ns, "stale_input", dt_s, torque_nm)]
        # an optional input (desired_slip, traction_demand) whose newest sample was rejected holds the
        # step as a required one does: the law never falls back to the s_d parameter (possibly of the
        # other sign: traction while braking) because the gateway's s_d was garbage
        rejected = self.monitor.rejected_inputs() + [t for t in self.monitor.optional if t in self.monitor.bad]
        if rejected:
            self.stale_reasons = [f"{t}: newest sample rejected" for t in rejected]
            return [self._hold(t_ns, "invalid_input", dt_s, torque_nm)]
        self._step_dt_s = dt_s
        try:
            inputs = self._supervise(self._estimate(trigger, latest, torque_nm, t_ns, dt_s))
        except ArithmeticError:  # an estimator driven out of range by finite but absurd readings
            self.events["estimator_restarted"] += 1
            return [self._hold(t_ns, "invalid_input", dt_s, torque_nm)]
        return [self._act(t_ns, dt_s, inputs, torque_nm)]

    def _retune(self) -> None:
        self._retune_pending = False
        # the adaptive laws keep theta_f, a and the filters; a baseline restarts from its command
        self.law.retune(*P.law_arguments(self.values))
        sup = self.supervisor
        front = sup.peak_seeker.settings if sup.peak_seeker is not None else P.peak_seeking_settings(
            {**self.values, "s_d_mode": "fixed"})
        hand_back = sup.hand_back_seeker.settings if sup.hand_back_seeker is not None else None
        wanted_hand_back = P.peak_seeking_settings({**self.values, "s_d_mode": "peak_seeking"}) if (
            hand_back is not None) else None
        if (P.supervisor_settings(self.values), P.peak_seeking_settings(self.values), wanted_hand_back) != (
                sup.settings, front, hand_back):
            self.supervisor = P.make_supervisor(self.values)
        else:  # its state kept, as the estimator's; but the model and the drive's limit are the new ones (the
            # landing prediction, the adhesion observers), as make_supervisor gives a node started with them
            model, gains, limits = P.build_settings(self.values)
            sup.model, sup.torque_max_nm = model, gains.gamma0 * limits.torque_max_nm
            for seeker in (sup.peak_seeker, sup.hand_back_seeker):
                if seeker is not None:
                    seeker.observer.model = model
        if P.estimator_settings(self.values) != self.estimator.settings:  # else keep its state
            self.estimator = P.make_estimator(self.values)
        else:
            self.estimator.model, self.estimator.limits = P.build_settings(self.values)[0::2]
        if self.vehicle is not None:  # the stage's limit and model (redistribution, caps, its supervisors)
            self.vehicle[0].retune(self.law)
        self._configure_monitor()
        self._ramp_in = self.applied_nm is not None
        self.events["retune"] += 1

    # -- pipeline stages ------------------------------------------------------------------------
    def _estimate(self, trigger, latest, torque_nm: float, t_ns: int, dt_s: float) -> dict[str, float]:
        """The law's inputs from the accepted samples: the estimation stage (pass-through unless
        estimator.type is kalman)."""
        s_d, s_d_rate = float(self.values["s_d"]), 0.0
        desired = latest.get(DESIRED_SLIP)
        if desired is not None:  # fresh: a step with a stale one (required or not) was held before it got here
            s_d, s_d_rate = desired.value, desired.extra
        accel = latest.get(VEHICLE_ACCELERATION)
        if accel is not None and VEHICLE_ACCELERATION not in self.required and (
                VEHICLE_ACCELERATION in self.monitor.bad or t_ns - accel.stamp_ns > self.monitor.stale_after_ns
                or accel.stamp_ns - t_ns > self.monitor.future_tolerance_ns):
            # not the law's input (a required one that is stale or rejected holds the step), but the Kalman
            # stage fuses it when estimator.accel_noise_m_s2 > 0: only a fresh, accepted reading, not the
            # last good one of a stream that stopped or went bad
            accel = None
        omega, v, accel_m_s2 = self.estimator.step(trigger.value, latest[VEHICLE_VELOCITY].value,
                                                   accel.value if accel else math.nan, torque_nm, dt_s)
        return {"omega_rad_s": omega, "v_m_s": v, "torque_nm": torque_nm, "omega_measured_rad_s": trigger.value,
                "s_d": s_d, "accel_m_s2": accel_m_s2, "s_d_rate_1_s": s_d_rate}

    def _supervise(self, inputs: dict[str, float]) -> dict[str, float]:
        """The re-adhesion supervisor (railslip_control.supervision.readhesion) shapes s_d from the
        estimated slip and slip rate; it hands s_d on unchanged unless ``supervisor.enabled``."""
        self.requested_slip = inputs["s_d"]
        s_d, s_d_rate = self.supervisor.step(self.estimator.slip, self.estimator.slip_rate_1_s, inputs["s_d"],
                                             inputs["s_d_rate_1_s"], self._step_dt_s,
                                             omega_rad_s=inputs["omega_rad_s"], torque_nm=inputs["torque_nm"])
        return {**inputs, "s_d": s_d, "s_d_rate_1_s": s_d_rate}

    def _act(self, t_ns: int, dt_s: float, x: dict[str, float], torque_nm: float) -> StepOutput:
        law = self.law
        ramp = law.limits.torque_ramp_nm_s * self._ramp_dt_s(t_ns, dt_s)
        previous = self.applied_nm
        ramp_in = self._ramp_in or (previous is not None and self.status not in TRACKING_STATUSES + ("ramping",))
        window = (previous - ramp, previous + ramp) if ramp_in else None
        plain = None
        if self.vehicle is not None:  # the vehicle stage: this joint's reference, demand and cap
            try:
                x, demand, plain = self.vehicle[0].axle(self.vehicle[1], t_ns, dt_s, x)
            except (ArithmeticError, ValueError) as exc:
                self.events["vehicle_stage_failed"] += 1
                self.log.append(f"vehicle stage failed at {t_ns} ns ({exc}): torque ramps to 0")
                return self._hold(t_ns, "invalid_input", dt_s, torque_nm)
        else:
            demand = self._demand_window(x["s_d"])
        if demand is not None:
            window = demand if window is None else _within(window, demand)
        law.command_window = window
        law.window_bound = False
        law.safety_wheel_speed_rad_s = x.get("omega_measured_rad_s")  # the braking safety watches the reading
        try:
            command = law.step(x["omega_rad_s"], x["v_m_s"], x["torque_nm"], x["s_d"], dt_s,
                               accel_m_s2=x["accel_m_s2"], s_d_rate_1_s=x["s_d_rate_1_s"])
            failed = not math.isfinite(command)
        except ArithmeticError:  # finite but absurd inputs the plausibility limits let through
            failed = True
            command = math.nan
        finally:
            law.command_window = None
            law.safety_wheel_speed_rad_s = None
        if failed:
            self.events["law_restarted"] += 1
            self.log.append(f"law {law.name} failed on finite inputs at {t_ns} ns: restarted, torque ramps to 0")
            law.reset()
            self.estimator.reset()
            self.supervisor.reset()
            law.command_nm = law.output_nm = previous if previous is not None else 0.0
            return self._hold(t_ns, "invalid_input", dt_s, torque_nm)
        status = law.status
        short = False
        if plain is not None:  # the demand rule's mode flag, as DemandRule.step keeps it
            rule = self.vehicle[0].controller.rules[self.vehicle[1]]
            rule.capped = demand != plain
            rule.record(law, command, plain[0] if x["s_d"] < 0.0 else plain[1])
            short = rule.limiting or rule.capped
        # bound by the demand (not the ramp): the demand is applied, the ramp-in is over
        demand_bound = demand is not None and law.window_bound and (
            abs(command - (demand[0] if x["s_d"] < 0.0 else demand[1])) <= 1e-9 * max(1.0, abs(command)))
        if ramp_in and law.window_bound and not demand_bound:
            status, self._ramp_in = "ramping", True
        else:
            self._ramp_in = False
        if status not in TRACKING_STATUSES and status != "ramping":
            status_limited = True  # a guard inside the law: it ramps at the same rate
        else:
            status_limited = ramp_in
        return self.output(t_ns, self._limit(command, self._ramp_dt_s(t_ns, dt_s), status_limited), status, torque_nm,
                           short=short)

    def _demand_window(self, s_d: float) -> tuple[float, float] | None:
        """The driver's demand as a command window (``demand.*``; railslip_control.laws.demand):
        the law is clipped to [-T_max, D] in traction, [D, T_max] in braking; None when off. D is
        ``demand.torque_nm`` or, ``demand.source: topic``, the newest accepted traction_demand
        (a step with a stale or rejected one is held before it gets here)."""
        if not self.values["demand.enabled"]:
            return None
        d = self.monitor.latest[TRACTION_DEMAND].value if self.demand_topic else float(self.values["demand.torque_nm"])
        return demand_window(d, self.law.limits.torque_max_nm, s_d < 0.0)

    def _desired_slip_stale(self, t_ns: int) -> list[str]:
        """An optional desired_slip that came and then went stale (older than stale_after_s against
        the trigger, or ahead of it by more than stamps.future_tolerance_s, as a required input): the
        step is held. The s_d parameter stands in only while no desired_slip ever came; before, a
        stream that stopped while braking (s_d -0.1) fell back to the parameter's +0.1 after
        stale_after_s: traction while braking (and so did one stamped 20-50 ms ahead of the trigger,
        required or not, until 2026-12-15)."""
        sample = self.monitor.latest.get(DESIRED_SLIP)
        if sample is None:
            return []
        age = t_ns - sample.stamp_ns
        if age > self.monitor.stale_after_ns:
            return [f"{DESIRED_SLIP}: {age / 1e6:.1f} ms old (the s_d parameter stands in only "
                    "while no desired_slip came)"]
        if -age > self.monitor.future_tolerance_ns:  # as a required input's rule (InputMonitor.stale)
            return [f"{DESIRED_SLIP}: {-age / 1e6:.1f} ms ahead of {WHEEL_SPEED}"]
        return []

    def _demand_stale(self, t_ns: int) -> list[str]:
        """Why the traction_demand cannot be used for the step at ``t_ns`` (none yet, older than
        demand.stale_after_s, or ahead of it by more than the future tolerance); empty when fresh."""
        sample = self.monitor.latest.get(TRACTION_DEMAND)
        if sample is None:
            return [f"{TRACTION_DEMAND}: no sample yet"]
        age = t_ns - sample.stamp_ns
        if age > self._ns("demand.stale_after_s"):
            return [f"{TRACTION_DEMAND}: {age / 1e6:.1f} ms old (> demand.stale_after_s)"]
        if -age > self.monitor.future_tolerance_ns:
            return [f"{TRACTION_DEMAND}: {-age / 1e6:.1f} ms ahead of wheel_speed"]
        return []

    def _hold(self, t_ns: int, status: str, dt_s: float, torque_nm: float) -> StepOutput:
        """Do not act on this step: the law is held (adaptation frozen, filters restart) and the
        command ramps to 0."""
        self.estimator.reset()
        self.supervisor.reset()
        self.law.hold(status, dt_s)
        return self.output(t_ns, self._limit(0.0, self._ramp_dt_s(t_ns, dt_s, toward_zero=True), True), status,
                           torque_nm)

    def _ramp_dt_s(self, t_ns: int, dt_s: float, toward_zero: bool = False) -> float:
        """The time a ramp may cover in this step: the stamp gap since the last command published
        (a gateway sees at most torque_ramp_nm_s x that gap), so that samples the node never saw
        (dropped under load, or a stalled process) do not slow a ramp to 0 down; away from 0 (a
        ramp-in) at most watchdog_timeout_s. After a watchdog command (node-clock stamp, the
        samples' clock in real time) never below 0; after a time base that jumped back, one period."""
        if self._last_output is None:
            return dt_s
        last_ns, was_step = self._last_output
        gap_s = (t_ns - last_ns) * 1e-9
        if gap_s <= 0.0:
            return dt_s if was_step else 0.0
        return gap_s if toward_zero else min(gap_s, float(self.values["watchdog_timeout_s"]))

    def _limit(self, command: float, dt_s: float, rate_limited: bool) -> float:
        """The last stage: |T| <= torque_max, and the rate limit while not tracking."""
        t_max = self.limits.torque_max_nm
        if not math.isfinite(command):
            command = 0.0
        previous = self.applied_nm
        if rate_limited and previous is not None:
            step = self.limits.torque_ramp_nm_s * dt_s
            command = min(max(command, previous - step), previous + step)
        return min(max(command, -t_max), t_max)

    def output(self, t_ns: int, command: float, status: str, torque_nm: float, step: bool = True,
               short: bool = False) -> StepOutput:
        law = self.law
        if step or self._wd_kind != "frozen":  # a frozen clock's watchdog leaves the loop's state alone
            self.applied_nm = command
            law.output_nm = command  # what the drive was told (a law's ramp starts there); its own command_nm stays
            self.status = status
            self._last_output = (t_ns, step)
            if self.vehicle is not None:  # for the next period's redistribution
                self.vehicle[0].commands_nm[self.vehicle[1]] = command
                self.vehicle[0].short[self.vehicle[1]] = short
        state = (law.s, law.s_d, law.error, law.t_nd, law.torque_error, *law.adaptive_state(),
                 torque_nm, command, float(STATUS_CODES.get(status, -1)), *self.estimator.state(),
                 self.requested_slip, self.supervisor.state_code, float(self.supervisor.trips))
        self.steps += step
        return StepOutput(t_ns, command, status, state, step)

    # -- the watchdog ---------------------------------------------------------------------------
    def tick(self, wall_ns: int, clock_ns: int | None) -> StepOutput | None:
        """Called by the node's timer (every 10 ms of wall time). Returns a watchdog command to
        publish, or None."""
        timeout_ns = self._ns("watchdog_timeout_s")
        if self._last_tick_wall_ns is not None and wall_ns - self._last_tick_wall_ns > STALL_NS:
            # the node could not run its timer (a stalled process, a backlog): say so, for the
            # judgement of any wall-time bound
            self.stalls.append((clock_ns if clock_ns is not None else wall_ns,
                                wall_ns - self._last_tick_wall_ns - TICK_NS))
        self._last_tick_wall_ns = wall_ns
        if self.last_trigger_wall_ns is None or (self.applied_nm is None):
            return None
        kind = ""
        if self.sim_time:
            if clock_ns is not None and self.last_trigger_ns is not None and clock_ns - self.last_trigger_ns > timeout_ns:
                kind = "sim"
            elif wall_ns - self.last_trigger_wall_ns > timeout_ns:
                kind = "frozen"
        elif wall_ns - self.last_trigger_wall_ns > timeout_ns:
            kind = "wall"
        if not kind:
            return None
        if kind != self._wd_kind:
            self._watchdog_start(kind, wall_ns, clock_ns, timeout_ns)
        # the ramp runs on the clock its commands are stamped with (the node clock), so that a
        # gateway sees at most torque_ramp_nm_s x (stamp gap); the wall clock only for a frozen one
        now = wall_ns if self._wd_on_wall else clock_ns
        since = max(now - self._wd_last_ns, 0)
        current = self._wd_nm if kind == "frozen" else self.applied_nm
        if current == 0.0 and self._wd_sent_zero_ns is not None and now - self._wd_sent_zero_ns < HEARTBEAT_NS:
            return None
        self._wd_last_ns = now
        elapsed_s = since * 1e-9
        step = self.limits.torque_ramp_nm_s * elapsed_s
        # towards 0 by the ramp, within the newest torque_max (a limit lowered while the samples are gone: at
        # once, as in a step): the output stage's own bound
        command = self._limit(min(max(0.0, current - step), current + step), 0.0, False)
        if kind == "frozen":
            self._wd_nm = command
            stamp = self.last_step_ns if clock_ns is None else min(clock_ns, self.last_step_ns)
        else:
            self.estimator.reset()
            self.supervisor.reset()
            self.law.hold("watchdog", elapsed_s)
            stamp = clock_ns if clock_ns is not None else (self.last_step_ns or 0)
        if command == 0.0 and (self._wd_sent_zero_ns is None or now - self._wd_sent_zero_ns >= HEARTBEAT_NS):
            if self._wd_sent_zero_ns is None:  # the ramp's end: when, on the wall clock, is in the log line's time
                self.notes.append(f"watchdog: 0 N m, {(wall_ns - self.last_trigger_wall_ns) * 1e-9:.3f} s of wall "
                                  f"time after the last {WHEEL_SPEED} sample")
            self._wd_sent_zero_ns = now
        return self.output(stamp, command, "watchdog", math.nan, step=False)

    def _watchdog_start(self, kind: str, wall_ns: int, clock_ns: int | None, timeout_ns: int) -> None:
        silent_ns = (clock_ns - self.last_trigger_ns) if kind == "sim" else wall_ns - self.last_trigger_wall_ns
        clock = {"sim": "sim time", "frozen": "wall time, sim clock frozen or lockstep slow", "wall": "wall time"}[kind]
        self.watchdog_reason = (f"no {WHEEL_SPEED} for {silent_ns * 1e-9:.2f} s of {clock} "
                                f"(> watchdog_timeout_s {timeout_ns * 1e-9:g} s): torque ramps to 0")
        self.log.append(self.watchdog_reason)
        self.events[f"watchdog.{kind}"] += 1
        self._wd_kind = kind
        # the ramp starts where the timeout ran out (late ticks ramp as far as they should), or at
        # the last answer to a rejected sample, which has ramped up to then
        self._wd_on_wall = kind == "frozen" or clock_ns is None
        if kind == "sim":
            self._wd_last_ns = max(self.last_trigger_ns + timeout_ns, self.last_step_ns)
        elif self._wd_on_wall:
            self._wd_last_ns = max(self.last_trigger_wall_ns + timeout_ns, self._last_output_wall_ns or 0)
        else:  # real time: the expiry on the node clock, counted from the last sample's stamp if
            # that is earlier (the node was late to take it), or the last answer's stamp if later
            expiry = min(self.last_trigger_wall_ns + (clock_ns - wall_ns), self.last_trigger_ns) + timeout_ns
            self._wd_last_ns = max(expiry, self.last_step_ns or 0)
        self._wd_nm = self.applied_nm
        self._wd_sent_zero_ns = None

    def _watchdog_over(self) -> None:
        """A sample was accepted again: the watchdog lets go (the law ramps in unless the watchdog
        only covered a frozen clock)."""
        if self._wd_kind != "frozen":
            self._ramp_in = True
        self._wd_kind, self.watchdog_reason = "", ""

    # -- reporting ------------------------------------------------------------------------------
    def note_published(self, out: StepOutput, now_ns: int) -> None:
        """The node published ``out`` at ``now_ns`` (node clock): the age of its trigger sample."""
        if not out.step:
            return
        lat = self.latency
        lat.append((now_ns, now_ns - out.stamp_ns))
        while lat and lat[0][0] < now_ns - LATENCY_WINDOW_NS:
            lat.popleft()

    def latency_percentiles_s(self, now_ns: int | None) -> tuple[float, float] | None:
        lat = self.latency
        if now_ns is not None:
            while lat and lat[0][0] < now_ns - LATENCY_WINDOW_NS:
                lat.popleft()
        if not lat:
            return None
        ages = sorted(a for _, a in lat)
        return ages[len(ages) // 2] * 1e-9, ages[min(len(ages) - 1, int(0.99 * len(ages)))] * 1e-9

    def diagnostics(self, now_ns: int | None) -> tuple[str, str, list[tuple[str, str]]]:
        """(level OK/WARN/ERROR, message saying why, key/value pairs) for /diagnostics."""
        status = self.status if self.enabled or self.status == "watchdog" else "disabled"
        problems = [self.watchdog_reason] if self.watchdog_reason else []
        if status in ("stale_input", "invalid_input"):
            problems += [f"{status}: {r}" for r in self.stale_reasons] or [status]
        if status == "resync":
            problems.append(f"{WHEEL_SPEED}: time base jumped back, resynchronising")
        warnings = []
        lat = self.latency_percentiles_s(now_ns)
        if lat is not None and lat[1] > float(self.values["latency_warn_s"]):
            warnings.append(f"latency p99 {lat[1] * 1e3:.1f} ms > latency_warn_s "
                            f"{float(self.values['latency_warn_s']) * 1e3:g} ms")
        if self.samples_too_fast > self._too_fast_reported:
            warnings.append(f"{self.samples_too_fast - self._too_fast_reported} {WHEEL_SPEED} samples closer than "
                            f"half a control period since the last report (a flood)")
            self._too_fast_reported = self.samples_too_fast
        rejected = self.monitor.rejected.get(WHEEL_SPEED, {})
        counts = (self.monitor.accepted.get(WHEEL_SPEED, 0), sum(rejected.values()))
        if counts[1] > self._reported_triggers[1] and counts[0] == self._reported_triggers[0]:
            # every wheel-speed sample since the last report was refused: nothing is answered and the
            # watchdog, armed by an accepted sample, may never act -- the gateway must hear why
            silent = (f"every {WHEEL_SPEED} sample since the last report rejected "
                      f"({', '.join(f'{r} {n}' for r, n in sorted(rejected.items()))} in all): no torque is computed")
            if rejected.get(TOO_OLD) or rejected.get(FUTURE):
                silent += ("; stamps far from this node's clock: stamp each sample with the controller's clock "
                           "(ROS time; use_sim_time true when a simulator publishes /clock)")
            (problems if self.enabled else warnings).append(silent)
        self._reported_triggers = counts
        if status not in TRACKING_STATUSES + ("disabled",):
            warnings.append(status)
        elif status == "saturated":
            warnings.append(status)
        if self.supervisor.state not in ("normal", "off"):  # the re-adhesion supervisor is acting
            warnings.append(f"re-adhesion: {self.supervisor.state} ({self.supervisor.reason})")
        if problems:
            level, message = "ERROR", "; ".join(problems + warnings)
        elif warnings:
            level, message = "WARN", "; ".join(warnings)
        else:
            level, message = "OK", status
        kv = [("enabled", str(self.enabled).lower()), ("status", status), ("steps", str(self.steps)),
              ("command_nm", f"{(self.applied_nm or 0.0):.1f}"), ("samples_missed", str(self.missed_samples)),
              ("samples_too_fast", str(self.samples_too_fast))]
        if lat is not None:
            kv += [("latency_p50_ms", f"{lat[0] * 1e3:.3f}"), ("latency_p99_ms", f"{lat[1] * 1e3:.3f}")]
        sup = self.supervisor  # the re-adhesion supervisor: its state, why it last tripped, how often
        kv += [("supervisor.state", sup.state), ("supervisor.reason", sup.reason or "-"),
               ("supervisor.trips", str(sup.trips))]
        recent = [st for st in self.stalls if now_ns is None or st[0] >= now_ns - 3 * LATENCY_WINDOW_NS]
        kv.append(("stalls", ";".join(f"{end}:{length}" for end, length in recent)))  # node clock [ns]
        recent = [st for st in self.late_inputs if now_ns is None or st[0] >= now_ns - 3 * LATENCY_WINDOW_NS]
        kv.append(("late_inputs", ";".join(f"{end}:{length}" for end, length in recent)))  # node clock [ns]
        for topic, reasons in sorted(self.monitor.rejected.items()):
            for reason, count in sorted(reasons.items()):
                kv.append((f"rejected.{topic}.{reason}", str(count)))
        for name, count in sorted({**self.events, **self.monitor.events}.items()):
            kv.append((f"events.{name}", str(count)))
        return level, message, kv


class VehicleStage:
    """The vehicle-level control of :mod:`railslip_control.supervision.vehicle` over a node's
    per-joint cores (``vehicle.control``, a preset of ``VEHICLE_CONTROLS``; beyond the paper): one
    :class:`~railslip_control.supervision.vehicle.VehicleController` whose laws are the cores' laws,
    driven in its three phases from the cores' steps, with the offline runner's arithmetic
    (``railslip_sim.scenarios.four_axle.run_four_axle``):

    - the first core to act on a sample stamp runs :meth:`VehicleController.begin` for the period:
      redistribution from the previous period's published commands and mode flags, the odometer
      x_1 += v dt (v: that core's vehicle velocity after the estimation stage, dt its stamp gap),
      the coordinator's caps from every joint's T_N of the sample (:meth:`observe_torques`);
    - each core acting on the sample takes its reference s_ref (margin, supervisor), its demand D
      (the driver's, after redistribution) and its cap (:meth:`axle`); its law runs under the
      window demand_window(D, T_max, braking, cap), cut to the core's ramp-in window as ever.

    Only a core that acts (inputs fresh and accepted, enabled, no watchdog) reaches the stage: a
    held joint ramps to 0 whatever the stage says, and counts as not short of its demand.
    The drivers' demands come from :meth:`observe_demands` (``demand.source: topic``, every
    joint's D of the newest traction_demand, taken by the node before any core sees it: a core
    may act on a sample before the others have their demand of it) or ``demand.torque_nm``."""

    def __init__(self, cores, values) -> None:
        self.cores = tuple(cores)
        n = len(self.cores)
        self.controller = VehicleController([c.law for c in self.cores], tuple(values["vehicle.axle_offsets_m"]),
                                            VEHICLE_CONTROLS[values["vehicle.control"]])
        self.torque_max_nm = self.controller.torque_max_nm
        self.demand_topic = self.cores[0].demand_topic
        self.stamp_ns: int | None = None
        self._torques_nm = [math.nan] * n
        self._torques_stamp_ns: int | None = None
        self._demands_nm = [0.0] * n
        self.commands_nm = [0.0] * n
        self.short = [False] * n
        for i, core in enumerate(self.cores):
            core.vehicle = (self, i)

    def retune(self, law) -> None:
        """A core's law was retuned (a live update, every core's alike): the stage takes its limit and model."""
        self.controller.retune(law)
        self.torque_max_nm = self.controller.torque_max_nm

    def observe_torques(self, stamp_ns: int, torques_nm) -> None:
        """Every joint's T_N of the wheel_speed sample at ``stamp_ns`` (NaN: a joint missing)."""
        self._torques_stamp_ns, self._torques_nm = stamp_ns, list(torques_nm)

    def observe_demands(self, demands_nm) -> None:
        """Every joint's D of the newest traction_demand (NaN: a joint missing); a non-finite or
        implausible one counts as 0 (its core holds that joint)."""
        limit = float(self.cores[0].values["plausibility.torque_max_nm"])
        self._demands_nm = [d if math.isfinite(d) and abs(d) <= limit else 0.0 for d in demands_nm]

    def axle(self, i: int, t_ns: int, dt_s: float, x: dict[str, float]):
        """Joint ``i`` acts on the sample at ``t_ns`` with the inputs ``x``: returns (x with s_d =
        its reference, the capped demand window, the plain demand window)."""
        ctrl = self.controller
        if self.stamp_ns != t_ns:
            self.stamp_ns = t_ns
            ctrl.finish(self.commands_nm, self.short)
            torques = self._torques_nm if self._torques_stamp_ns == t_ns else [math.nan] * len(self.cores)
            demands = self._demands_nm if self.demand_topic else [
                float(c.values["demand.torque_nm"]) for c in self.cores]
            ctrl.begin(x["v_m_s"], torques, list(demands), dt_s)
        s_ref, cap = ctrl.axle(i, x["omega_rad_s"], x["v_m_s"], x["torque_nm"], x["s_d"], dt_s)
        braking = s_ref < 0.0
        d = ctrl.demands_nm[i]
        return ({**x, "s_d": s_ref}, demand_window(d, self.torque_max_nm, braking, cap),
                demand_window(d, self.torque_max_nm, braking))
