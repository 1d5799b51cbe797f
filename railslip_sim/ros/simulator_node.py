# SPDX-License-Identifier: Apache-2.0
"""The plant simulator as a ROS 2 node: ``ros2 run railslip simulator``.

Stands in for the vehicle-bus gateway: it publishes the sensor topics of the contract
(:mod:`railslip_msgs_py.contract.messages`) from the plant (with the scenario's sensor model), /clock,
the desired slip of the scenario and the plant's ground truth, and applies the torque commands it
receives. The plant, its parameters and the scenario come from the same parameter file the offline
experiment reads (see :mod:`railslip_sim.scenarios.loader`); every parameter of the node is in
one table, :func:`railslip_sim.scenarios.loader.simulator_parameters` (docs/parameters.md: its
own, the run's and each registered plant's group), which drives the declarations, descriptors
and validation here. The plant is found by ``plant_type`` in the plant registry
(:mod:`railslip_sim.plants.registry`); what it publishes is its Measurement and Truth.

Stamps are t_k = k * control_period_s exactly (integer nanoseconds), on /clock too.

Real-time mode is a plant with its own clock: a loop on absolute wall-clock deadlines (period /
real_time_factor) advances the plant one control period per tick with the latest command and
publishes the sample; between ticks it waits for commands. A tick that comes late by whole periods
advances the plant by each missed period (a real plant does not wait) and publishes only the
current sample. At the end it logs one line (``realtime: ...``) with the share of samples answered
before the next tick, the sample -> command latency p50/p99, its own tick lateness and overruns,
and ``slip RMS error`` (truth vs s_d after 0.5 s) - :class:`railslip_control.runtime.realtime.LoopStats`.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from geometry_msgs.msg import AccelStamped, TwistStamped, Vector3Stamped
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from railslip_control.models.motor_torque import CurrentToTorque
from railslip_control.runtime.realtime import LoopStats, SchedulingError, apply_scheduling, hold_cpu_latency
from railslip_msgs_py.contract import messages as C
from railslip_msgs_py.ros.hot_path import (
    NO_TYPE_DESCRIPTION_SERVICE,
    HotCallbackGroup,
    HotLoop,
    input_subscription,
    quiet_publisher,
)
from railslip_control.paths import config_dir
from railslip_msgs_py.contract.parameters import BASE_PARAMS_FILE, validate
from railslip_msgs_py.ros.parameters import declare_base, declare_table, descriptor
from railslip_msgs_py.ros import node_main
from railslip_msgs_py.ros.node_main import run_node
from railslip_msgs_py.ros.qos import command_qos, output_qos, sample_qos
from railslip_sim.plants.registry import plant_entry
from railslip_sim.scenarios.loader import build_scenario, scenario_parameters, simulator_parameters


class SimulatorNode(Node):
    def __init__(self) -> None:
        # parameters are read once at start: no parameter services, no type-description service,
        # so that the 1 kHz loop waits on its one subscription (railslip_msgs_py.ros.hot_path)
        super().__init__("railslip_simulator", start_parameter_services=False,
                         parameter_overrides=NO_TYPE_DESCRIPTION_SERVICE)
        # the base file first (it may set plant_type), then plant_type: a module:name plant registers
        # itself on import, and then its group is declared with the rest of the table
        table = simulator_parameters()
        base = declare_base(self, next(s for s in table if s.name == BASE_PARAMS_FILE), config_dir())
        type_spec = next(s for s in table if s.name == "plant_type")
        plant_type = self.declare_parameter(
            "plant_type", base.get("plant_type", type_spec.default), descriptor(type_spec)).value
        try:
            plant_entry(plant_type)
        except ValueError as exc:
            raise SystemExit(f"invalid parameters: {exc}") from None
        specs = tuple(s for s in simulator_parameters() if s.name != "plant_type")
        values = {"plant_type": plant_type, **declare_table(self, specs, config_dir(), base=base)}
        reasons = validate(simulator_parameters(), values)
        if reasons:
            raise SystemExit("invalid parameters: " + "; ".join(reasons))
        scenario_names = {spec.name for spec in scenario_parameters()}  # with the plant registered just now
        scenario_values = {k: v for k, v in values.items() if k in scenario_names}
        try:
            self.cfg = build_scenario(scenario_values)
            self.motor = CurrentToTorque(
                motor_type=values["motor.type"], torque_constant_nm_a=values["motor.torque_constant_nm_a"],
                pole_pairs=values["motor.pole_pairs"], flux_linkage_wb=values["motor.flux_linkage_wb"],
                inductance_d_h=values["motor.inductance_d_h"], inductance_q_h=values["motor.inductance_q_h"],
                gear_ratio=values["motor.gear_ratio"], gear_efficiency=values["motor.gear_efficiency"])
        except ValueError as exc:
            raise SystemExit(f"invalid parameters: {exc}") from None
        self.values = values
        self.axle = values["axle_joint"]
        # N driven axles (the plant registry's entry): one joint each in wheel_speed / torque_command
        axles = self.cfg.entry.axles
        self.joints = ((self.axle,) if axles == 1 else
                       tuple(values["joints"]) or tuple(f"axle_{i + 1}" for i in range(axles)))
        if len(self.joints) != axles or len(set(self.joints)) != axles:
            raise SystemExit(f"invalid parameters: joints must name the {axles} axles of plant_type "
                             f"{plant_type!r} once each; got {list(self.joints)}")
        if axles > 1 and values["inputs"] != "separate":
            raise SystemExit(f"invalid parameters: inputs must be separate for {axles} axles "
                             f"(drive_state carries one axle); got {values['inputs']!r}")
        demand_t, demand_n = tuple(values["traction_demand_t_s"]), tuple(values["traction_demand_n"])
        if len(demand_t) != len(demand_n) or list(demand_t) != sorted(demand_t):
            raise SystemExit("invalid parameters: traction_demand_t_s (increasing) and traction_demand_n must have "
                             "equal lengths")
        self._demand = (demand_t, demand_n) if demand_t else None
        scenario = self.cfg.scenario
        self.period_ns = int(round(scenario.control_period_s * 1e9))
        self.n_steps = int(round(scenario.duration_s / scenario.control_period_s))
        try:
            self.plant = self.cfg.make_plant()
        except ValueError as exc:
            raise SystemExit(f"invalid parameters: {exc}") from None
        self.dropout_rng = np.random.default_rng(self.cfg.seed + 1)
        self.k = 0
        self.commands_nm = list(self.plant.command_nm) if axles > 1 else [self.plant.command_nm]  # ZOH until answered
        self._answers: dict[int, dict[str, float]] = {}  # N > 1, lockstep: the joints' commands by stamp
        self.awaiting = False
        self.started = False
        self.done = Future()
        self.commands_received = 0
        self.resent, self._sent_wall, self._in_flight = 0, time.monotonic(), []  # lockstep re-sends of the sample in flight
        self.started_wall = time.monotonic()
        self.started_cpu = time.process_time()
        self.last_command_wall = time.monotonic()

        qos = sample_qos()  # a recorder or evaluator that falls behind still gets every sample
        self.clock_pub = self._publisher(ClockMsg, C.CLOCK, qos)
        self.wheel_pub = self._publisher(JointState, C.WHEEL_SPEED, qos)
        self.velocity_pub = self._publisher(TwistStamped, C.VEHICLE_VELOCITY, qos)
        self.accel_pub = self._publisher(AccelStamped, C.VEHICLE_ACCELERATION, qos)
        self.current_pub = self._publisher(Vector3Stamped, C.MOTOR_CURRENT, qos)
        self.slip_pub = self._publisher(Vector3Stamped, C.DESIRED_SLIP, qos)
        self.truth_pub = self._publisher(JointState, C.GROUND_TRUTH, output_qos())
        self.demand_pub = self._publisher(JointState, C.TRACTION_DEMAND, qos) if self._demand else None
        self.separate = values["inputs"] in ("separate", "both")
        self.drive_pub = (self._publisher(JointState, C.DRIVE_STATE, qos)
                          if values["inputs"] in ("drive_state", "both") else None)
        truth_fields = C.ground_truth_fields(self.joints)
        self._truth_msg = C.named_vector_msg(0, truth_fields, (0.0,) * len(truth_fields))
        self._clock_msg = ClockMsg()
        self._drive_encoder = C.DriveStateEncoder()  # one drive_state message, refilled each sample
        self._all_sampled = (True, True, True)  # no sensor dropout: v, a, i every sample
        self._realtime = values["mode"] == "realtime"
        self._clock_every = int(values["clock_publish_every"])
        if self._clock_every < 1:
            raise SystemExit(f"clock_publish_every must be >= 1, got {self._clock_every}")
        self._index = {joint: i for i, joint in enumerate(self.joints)}
        self._applied_by_joint = [-1] * len(self.joints)
        # taken by the hot loop (railslip_msgs_py.ros.hot_path.HotLoop), which also calls
        # on_lockstep_tick every 10 ms: no executor on the 1 kHz path
        self.command_sub = self.create_subscription(
            JointState, C.TORQUE_COMMAND, self.on_torque_command, command_qos(), callback_group=HotCallbackGroup(),
            event_callbacks=input_subscription(self.get_logger(), C.TORQUE_COMMAND))
        if not float(values["real_time_factor"]) > 0.0:
            raise SystemExit(f"real_time_factor must be > 0, got {values['real_time_factor']!r}")
        self._catch_up = bool(values["realtime.catch_up"])
        self.stats = LoopStats(scenario.control_period_s / float(values["real_time_factor"]))
        self._slip_sq, self._slip_n = 0.0, 0
        try:
            applied = apply_scheduling(int(values["realtime.sched_fifo_priority"]), int(values["realtime.cpu"]))
            self._cpu_latency_fd = hold_cpu_latency(int(values["realtime.cpu_dma_latency_us"]))
            if self._cpu_latency_fd is not None:
                applied.append(f"CPU wake-up latency <= {values['realtime.cpu_dma_latency_us']} us (PM QoS)")
        except SchedulingError as exc:
            raise SystemExit(str(exc)) from None
        if applied:
            self.get_logger().info("scheduling: " + ", ".join(applied))
        self.get_logger().info(
            f"{values['mode']} {type(self.plant).__name__}, {scenario.duration_s:g} s at "
            f"{scenario.control_period_s * 1e3:g} ms")

    def _publisher(self, msg_type, topic: str, qos):
        return self.create_publisher(msg_type, topic, qos, event_callbacks=quiet_publisher())

    # -- one sample -----------------------------------------------------------------------------
    def publish_sample(self) -> None:
        """Sample k: /clock (every clock_publish_every), ground truth (when subscribed), the sensor
        topics, the trigger last. What nobody waits for (the real-time slip RMS account, the
        truth when nobody subscribes it) comes after the trigger: in lockstep the controller
        computes meanwhile, it is off the step's critical path."""
        t_ns = self.k * self.period_ns
        sent = self._in_flight = []  # what a lockstep re-send publishes again (on_lockstep_tick)
        self._sent_wall = time.monotonic()  # when the sample in flight went out (its answer's wait)
        if self.k % self._clock_every == 0:
            clock = self._clock_msg
            clock.clock.sec, clock.clock.nanosec = divmod(t_ns, 1_000_000_000)
            self.clock_pub.publish(clock)
            sent.append((self.clock_pub, clock))
        meas = self.plant.measure_axles()
        t_s = self.k * self.cfg.scenario.control_period_s
        s_d, s_d_rate = self.cfg.scenario.slip_profile(t_s)
        single = len(self.joints) == 1
        if not single:  # N axles: motor_current carries one drive's current; T_N goes in wheel_speed's effort
            i_q = i_d = 0.0
        elif meas.motor_current_a is not None:  # the plant measures its currents (the PMSM rig)
            i_q, i_d = meas.motor_current_a
        else:  # the drive's current that produces T_N through the motor map (the EP07 bogie)
            i_q, i_d = self.motor.current_a(meas.torque_nm[0])
        drop = self.values["sensors.dropout_probability"]
        sampled = self._all_sampled if drop == 0.0 else [self.dropout_rng.random() >= drop for _ in range(3)]  # v, a, i
        truth = None
        if self.truth_pub.get_subscription_count():  # nobody evaluating: not built, not sent
            truth = self.plant.truth_axles()
            self.truth_pub.publish(C.set_named_vector(self._truth_msg, t_ns, [
                *truth.slip, *truth.mu, *truth.adhesion_force_n, *truth.available_force_n, *truth.normal_force_n,
                truth.velocity_m_s, *truth.wheel_speed_rad_s, *truth.torque_nm, truth.distance_m]))
        if self.drive_pub is not None:  # the trigger of the step goes out last: ground truth is there first
            v, a, i_q_s, i_d_s = ((meas.velocity_m_s if sampled[0] else None), (meas.accel_m_s2 if sampled[1] else None),
                                  (i_q if sampled[2] else None), (i_d if sampled[2] else None))
            drive = self._drive_encoder(t_ns, meas.wheel_speed_rad_s[0], v, a, i_q_s, i_d_s, s_d, s_d_rate)
        if self.separate:
            for pub, msg, keep in ((self.velocity_pub, C.vehicle_velocity_msg(t_ns, meas.velocity_m_s), sampled[0]),
                                   (self.accel_pub, C.vehicle_acceleration_msg(t_ns, meas.accel_m_s2), sampled[1]),
                                   (self.current_pub, C.motor_current_msg(t_ns, i_q, i_d), sampled[2] and single)):
                if keep:
                    pub.publish(msg)
                    sent.append((pub, msg))
            msg = C.desired_slip_msg(t_ns, s_d, s_d_rate)
            self.slip_pub.publish(msg)
            sent.append((self.slip_pub, msg))
            if self.demand_pub is not None:
                f_d = float(np.interp(t_ns * 1e-9, *self._demand))
                d = f_d * self.cfg.wheel_radius_m / len(self.joints)
                msg = C.traction_demand_msg(t_ns, self.joints, [d] * len(self.joints))
                self.demand_pub.publish(msg)
                sent.append((self.demand_pub, msg))
            if single:
                msg = C.wheel_speed_msg(t_ns, {self.axle: meas.wheel_speed_rad_s[0]})
            else:
                msg = C.wheel_speeds_msg(t_ns, self.joints, meas.wheel_speed_rad_s, meas.torque_nm)
            self.wheel_pub.publish(msg)
            sent.append((self.wheel_pub, msg))
        if self.drive_pub is not None:
            self.drive_pub.publish(drive)
            sent.append((self.drive_pub, drive))
        if self._realtime and t_s >= 0.5:  # the metrics' transient; the account is real time's (finish)
            slip = (truth or self.plant.truth_axles()).slip
            self._slip_sq += sum((s - s_d) ** 2 for s in slip) / len(slip)
            self._slip_n += 1

    def advance(self) -> None:
        self.plant.step_axles(self.commands_nm, self.cfg.scenario.control_period_s)
        self.k += 1

    def log_progress(self) -> None:
        """Every tenth of the run, one line; called after the sample went out (a log line costs
        up to a millisecond here: not between a command and the next sample)."""
        if self.k % max(1, self.n_steps // 10) == 0:
            self.get_logger().info(f"t = {self.k * self.period_ns * 1e-9:.2f} s of "
                                   f"{self.cfg.scenario.duration_s:g} s, v = {self.plant.velocity_m_s:.2f} m/s")

    def finished(self) -> bool:
        stop = self.cfg.scenario.stop_below_m_s
        return self.k >= self.n_steps or (stop is not None and abs(self.plant.velocity_m_s) < stop)

    def finish(self) -> None:
        wall = time.monotonic() - self.started_wall
        cpu = time.process_time() - self.started_cpu
        self.get_logger().info(f"scenario done: {self.k} steps, {self.commands_received} commands received, "
                               f"{wall:.2f} s wall, {self.k / wall:.0f} steps/s, simulator CPU {cpu:.2f} s "
                               f"({cpu / max(1, self.k) * 1e6:.0f} us/step)"
                               + (f", {self.resent} samples re-sent (lockstep_timeout_s)" if self.resent else ""))
        rms = (self._slip_sq / self._slip_n) ** 0.5 if self._slip_n else float("nan")
        if self.values["mode"] == "realtime":
            self.get_logger().info(f"{self.stats.summary()}, slip RMS error {rms:.5f}")
        if not self.done.done():
            self.done.set_result(self.k)

    # -- callbacks ------------------------------------------------------------------------------
    def on_torque_command(self, msg: JointState) -> None:
        if len(self.joints) > 1:
            self._on_joint_commands(msg)
            return
        try:
            sample = C.torque_command_from_msg(msg, self.axle)
        except C.ContractError as exc:
            self.get_logger().warning(str(exc), throttle_duration_sec=1.0)
            return
        if not np.isfinite(sample.value):
            self.get_logger().error("non-finite torque command ignored", throttle_duration_sec=1.0)
            return
        self.commands_received += 1
        self.last_command_wall = time.monotonic()
        if self.values["mode"] == "lockstep":
            if not self.awaiting or sample.stamp_ns != self.k * self.period_ns:
                return  # not the answer to the sample in flight (a watchdog command, a late one)
            self.commands_nm[0] = sample.value
            self._answered()
        elif self.stats.command_received(sample.stamp_ns, self.last_command_wall) or sample.stamp_ns >= self._applied_ns:
            self.commands_nm[0], self._applied_ns = sample.value, sample.stamp_ns  # the latest command by stamp

    def _answered(self) -> None:
        """Lockstep: the sample in flight has its commands; advance and publish the next one."""
        self.awaiting = False
        self.advance()
        if self.finished():
            self.finish()
            return
        self.awaiting = True
        self.publish_sample()
        self.log_progress()

    def _on_joint_commands(self, msg: JointState) -> None:
        """N axles: a torque_command carries any of the joints (one message for all from an N-axle
        controller, one per axle from per-axle controllers); lockstep advances once every joint has
        answered the sample in flight, real time applies each joint's latest command by stamp."""
        try:
            row = C.torque_commands_from_msg(msg)
        except C.ContractError as exc:
            self.get_logger().warning(str(exc), throttle_duration_sec=1.0)
            return
        row = {j: t for j, t in row.items() if j in self._index}
        if not all(np.isfinite(t) for t in row.values()):
            self.get_logger().error("non-finite torque command ignored", throttle_duration_sec=1.0)
            return
        if not row:
            return
        stamp = C.stamp_ns(msg)
        self.commands_received += 1
        self.last_command_wall = time.monotonic()
        if self.values["mode"] == "lockstep":
            if not self.awaiting or stamp != self.k * self.period_ns:
                return  # not an answer to the sample in flight (a watchdog command, a late one)
            answers = C.merge_answers(self._answers.setdefault(stamp, {}), row)  # the first per joint
            if len(answers) < len(self.joints):
                return
            del self._answers[stamp]
            self.commands_nm = [answers[j] for j in self.joints]
            self._answered()
        else:
            self.stats.command_received(stamp, self.last_command_wall)
            for joint, torque in row.items():
                i = self._index[joint]
                if stamp >= self._applied_by_joint[i]:
                    self.commands_nm[i], self._applied_by_joint[i] = torque, stamp

    def on_lockstep_tick(self) -> None:
        if self.done.done():
            return
        if not self.started:
            if self.subscribers_present():
                self.started = True
                self.started_wall = time.monotonic()
                self.started_cpu = time.process_time()
                self.awaiting = True
                self.last_command_wall = time.monotonic()
                self.publish_sample()
            return
        now = time.monotonic()
        # how long the sample in flight (or its last re-send) has waited for its answer; not the
        # time since any command: a controller whose frozen-clock watchdog speaks (a ramp every
        # 10 ms, then 0 N m once a second, stamped with an earlier sample) answers nothing, and
        # counting those kept the re-send from ever coming (a lost sample waited for ever)
        silent, timeout = now - self._sent_wall, self.values["lockstep_timeout_s"]
        if self.awaiting and silent > timeout:
            # The sample in flight again, unchanged (same stamp, same values): a controller that
            # matched only after it went out (volatile: never delivered; the start waited for
            # wait_for_subscribers, which a recorder alone can meet) gets it now; one that has it
            # counts it as repeated and goes on. Without it lockstep waited for ever.
            self._sent_wall = now
            self.resent += 1
            for pub, msg in self._in_flight:
                pub.publish(msg)
            self.get_logger().warning(f"lockstep: no torque command for sample {self.k} for {silent:.1f} s: "
                                      "sample re-sent", throttle_duration_sec=5.0)

    _applied_ns = -1

    def run_realtime(self, hot: HotLoop) -> None:
        """The real-time loop (see the module docstring): returns when the scenario is done.
        Between ticks it waits on the command subscription alone (``hot``), with the next tick
        as the wait's deadline: a command is taken as it arrives, the tick is not delayed by one."""
        while not self.subscribers_present():
            hot.run_until(time.monotonic_ns() + 10_000_000)
        period_ns = int(round(self.stats.period_s * 1e9))
        self.started = True
        next_ns = time.monotonic_ns()
        self.started_wall = next_ns * 1e-9
        self.started_cpu = time.process_time()
        first = True  # sample 0 is the initial state
        while True:
            now_ns = time.monotonic_ns()
            missed = max(0, (now_ns - next_ns) // period_ns)  # whole periods late
            self.stats.tick((now_ns - next_ns) * 1e-9, missed)
            for _ in range(0 if first else 1 + (missed if self._catch_up else 0)):
                self.advance()
                if self.finished():
                    self.finish()
                    return
            first = False
            # catch_up: the grid stays (the plant ran through the missed periods); else the grid
            # starts again from now (sim time slowed by the stall), instead of sprinting through the
            # missed ticks back to back, faster than any controller answers
            next_ns = next_ns + period_ns * (1 + missed) if self._catch_up or not missed else now_ns + period_ns
            self.publish_sample()
            self.stats.sample_published(self.k * self.period_ns, time.monotonic())
            self.log_progress()
            hot.run_until(next_ns)  # serve commands until the next tick

    def flush(self, timeout_s: float = 10.0) -> None:
        """At the end of the scenario: wait (at most ``timeout_s`` in all) until every subscriber
        acknowledged the last samples, so that an evaluator or recorder on a loaded machine does not
        lose them when this process exits (the reliable writer dies with it). A reader that lost
        samples in the transport gets them again on the writer's next heartbeat (100 ms with
        config/dds/fastdds_profiles.xml, 3 s with Fast DDS's own default). What is not acknowledged
        by then is named in a warning, not dropped in silence."""
        deadline = time.monotonic() + timeout_s
        waiting = []
        for pub in (self.truth_pub, self.drive_pub, self.wheel_pub, self.velocity_pub, self.accel_pub,
                    self.current_pub, self.slip_pub, self.demand_pub, self.clock_pub):
            if pub is not None and pub.get_subscription_count():
                left = max(0.0, deadline - time.monotonic())
                if not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                    waiting.append(pub.topic_name)
        if waiting:
            self.get_logger().warning(
                f"exiting with samples not acknowledged after {timeout_s:g} s on {', '.join(waiting)}: "
                "a subscriber (recorder, evaluator) may miss the last of them")

    def subscribers_present(self) -> bool:
        """Both modes start once a controller subscribes to the sensor topics (and, if asked, an
        evaluator to ground_truth)."""
        current = (self.current_pub,) if len(self.joints) == 1 else ()  # N axles: T_N in wheel_speed's effort
        sensors = ((self.wheel_pub, self.velocity_pub, *current, self.slip_pub) if self.separate else ()) + (
            (self.drive_pub,) if self.drive_pub is not None else ()) + (
            (self.demand_pub,) if self.demand_pub is not None else ())
        need = int(self.values["wait_for_subscribers"])
        return (all(pub.get_subscription_count() >= need for pub in sensors)
                and self.truth_pub.get_subscription_count() >= int(self.values["wait_for_ground_truth_subscribers"])
                and self.clock_pub.get_subscription_count() >= int(self.values["wait_for_clock_subscribers"]))


def main(args: list[str] | None = None) -> int:
    node_main.init(ros_args_only="simulator", args=args)
    return run_node("railslip_simulator", SimulatorNode, spin=_run)


def _run(node: SimulatorNode) -> None:
    """Run the simulation as its mode says; flush the outputs when it has finished."""
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    lockstep = node.values["mode"] == "lockstep"
    hot = HotLoop(node, executor, lambda: (node.command_sub,), 0.01, on_period=node.on_lockstep_tick if lockstep else None)
    try:
        if not lockstep:
            node.run_realtime(hot)
        elif node.values["exit_when_done"]:
            hot.run(node.done)
        if not node.values["exit_when_done"]:
            hot.run(Future())  # until a signal
    finally:
        node.get_logger().info(hot.summary())
    if node.done.done():
        node.flush()


if __name__ == "__main__":
    sys.exit(main())
