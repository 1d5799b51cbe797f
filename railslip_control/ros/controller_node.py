# SPDX-License-Identifier: Apache-2.0
"""The slip controller as a ROS 2 managed (lifecycle) node: ``ros2 run railslip controller``.

Thin adapter: it converts messages by the contract (:mod:`railslip_msgs_py.contract.messages`),
hands them with the node's clock to :class:`~railslip_control.runtime.core.ControllerCore` (which
makes every decision: which samples to act on, ramps, the watchdog; the offline re-run of a bag
uses the same class) and publishes what it returns. The parameter declarations, the lifecycle,
the enable service, /diagnostics and the shutdown path live here. docs/fail_safe.md states the
rules; this module only wires them.

Lifecycle (rclpy.lifecycle; the standard ``~/change_state`` / ``~/get_state`` services):
- unconfigured: parameters declared, nothing subscribed, nothing published.
- configure: validates the parameters and builds the law and the core; subscribes the inputs.
  Fails (stays unconfigured, the reason in the log) on an invalid parameter set.
- inactive: every wheel-speed sample is answered with 0 N m (status ``disabled``), after a ramp
  down from the last command.
- activate: enables the law; the command ramps from the last command at ``limits.torque_ramp_nm_s``
  to the law's (bumpless).
- deactivate: back to inactive: the command ramps to 0 and stays at 0 N m.
- cleanup / shutdown: one 0 N m command, inputs unsubscribed.
With ``autostart: true`` (default) the node configures itself at start and activates when
``start_enabled`` is true, as the unmanaged node did. ``~/enable`` (std_srvs/SetBool) is kept as an
alias: true = activate, false = deactivate.

Several axles (``joints: [axle_1, .., axle_N]``; empty: the one ``axle_joint``, the single-axle
node as before): one ControllerCore per joint under the one lifecycle, one ``wheel_speed``
JointState in (each core takes its joint by name, with ``torque_input: joint_effort`` its motor
torque from ``effort``) and one ``torque_command`` JointState out per sample with every joint that
answered it; the vehicle's inputs go to every core. A bad input of one joint holds that joint
alone (docs/contract.md, "Several axles"). The driver's demand comes from ``demand.torque_nm`` or,
``demand.source: topic``, from ``traction_demand`` (effort per joint).

Signals: SIGINT and SIGTERM publish one last 0 N m command (stamped with the node clock, every
joint) while the ROS context is still up, wait for it to be acknowledged, and exit 0.
"""

from __future__ import annotations

import math
import signal
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped, TwistStamped, Vector3Stamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from railslip_control.paths import config_dir
from railslip_control.runtime import parameters as P
from railslip_control.runtime.core import ControllerCore, VehicleStage
from railslip_control.runtime.realtime import SchedulingError, apply_scheduling, hold_cpu_latency
from railslip_msgs_py.contract import messages as C
from railslip_msgs_py.ros.hot_path import (
    NO_TYPE_DESCRIPTION_SERVICE,
    HotCallbackGroup,
    HotLoop,
    input_subscription,
    quiet_publisher,
)
from railslip_msgs_py.ros.parameters import declare_table
from railslip_msgs_py.ros import node_main
from railslip_msgs_py.ros.qos import command_qos, control_qos, output_qos

TICK_S = 0.01  # the watchdog's tick on the steady clock [s]
ACK_TIMEOUT_S = 0.5  # how long the last 0 N m waits for the subscribers' acknowledgement [s]


class ControllerNode(LifecycleNode):
    def __init__(self) -> None:
        # few waitables on the 1 kHz path (railslip_msgs_py/ros/hot_path.py): no type-description
        # service, no QoS event handlers on the publishers, one (incompatible QoS) on each input
        super().__init__("railslip_controller", parameter_overrides=NO_TYPE_DESCRIPTION_SERVICE)
        self._guard_change_state()
        # the table's declarations; a base_params_file's values are the defaults (docs/parameters.md)
        self.values = declare_table(self, P.CONTROLLER_PARAMETERS, config_dir())
        # the joints this node serves (one ControllerCore each); one: the single-axle node as it was
        self.joints: tuple[str, ...] = tuple(self.values["joints"]) or (self.values["axle_joint"],)
        self.axle = self.joints[0]
        self.single = len(self.joints) == 1
        self.core: ControllerCore | None = None  # the first joint's core
        self.cores: tuple[ControllerCore, ...] = ()
        self.vehicle: VehicleStage | None = None  # vehicle.control over the cores (several joints)
        self.lifecycle = "unconfigured"
        self.config_error = ""
        self._subscriptions_in: list = []
        self._resolved: dict[str, str] = {}
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._clock_handle = self.get_clock().handle  # the node clock (ROS time; sim time follows use_sim_time)
        try:
            applied = apply_scheduling(int(self.values["realtime.sched_fifo_priority"]), int(self.values["realtime.cpu"]))
            self._cpu_latency_fd = hold_cpu_latency(int(self.values["realtime.cpu_dma_latency_us"]))
            if self._cpu_latency_fd is not None:
                applied.append(f"CPU wake-up latency <= {self.values['realtime.cpu_dma_latency_us']} us (PM QoS)")
        except SchedulingError as exc:
            raise SystemExit(str(exc)) from None
        if applied:
            self.get_logger().info("scheduling: " + ", ".join(applied))
        quiet = quiet_publisher
        # a reader matched or lost on an output: /diagnostics at once (its `<topic>_readers`), so a
        # gateway or recorder knows this node's writer will deliver to it before the first sample
        on_match = PublisherEventCallbacks(matched=lambda _info: self.publish_diagnostics(), use_default_callbacks=False)
        self.torque_pub = self.create_publisher(JointState, C.TORQUE_COMMAND, command_qos(), event_callbacks=on_match)
        self.state_pub = self.create_publisher(JointState, C.CONTROLLER_STATE, output_qos(), event_callbacks=on_match)
        self.diag_pub = self.create_publisher(DiagnosticArray, C.DIAGNOSTICS, 10, event_callbacks=quiet())
        # the hot path reuses its two outgoing messages (no per-step message or list of names built)
        self._torque_msg = C.torque_command_msg(0, 0.0, self.axle)
        self._state_msg = C.named_vector_msg(0, C.CONTROLLER_STATE_FIELDS, (0.0,) * len(C.CONTROLLER_STATE_FIELDS))
        self._state_every = int(self.values["state_publish_every"])
        self._last_status = None
        # several joints: controller_state is one named vector, <joint>/<field> (names.joint_fields)
        names = C.joint_fields(C.CONTROLLER_STATE_FIELDS, self.joints)
        self._joints_state_msg = C.named_vector_msg(0, names, (0.0,) * len(names))  # reused, as _state_msg
        self._states = [(float("nan"),) * len(C.CONTROLLER_STATE_FIELDS) for _ in self.joints]
        self._last_statuses: list[str | None] = [None] * len(self.joints)
        self.create_service(SetBool, "~/enable", self.on_enable)
        self.add_on_set_parameters_callback(self.on_set_parameters)
        # the hot loop (main) calls on_tick itself between samples; the executor's timer otherwise
        self.hot_loop = bool(self.values["hot_loop"])
        self._input_group = HotCallbackGroup() if self.hot_loop else None
        if not self.hot_loop:
            self.create_timer(TICK_S, self.on_tick, clock=self._steady)
        self.create_timer(1.0, self.publish_diagnostics, clock=self._steady)

    # -- clocks -----------------------------------------------------------------------------------
    def clock_ns(self) -> int | None:
        """The node's ROS time [ns] (sim time under use_sim_time), None while a sim clock has not
        started (no /clock yet): then no stamp is judged against it."""
        handle = self._clock_handle  # the node clock's rcl clock: no rclpy Time object per call (twice a sample)
        with handle:
            now = handle.get_now().nanoseconds
        return None if now == 0 else now

    def wall_ns(self) -> int:
        # the steady clock (rcutils' steady time is CLOCK_MONOTONIC, as time.monotonic_ns, without an
        # rclpy Time object per call: this runs several times a sample)
        return time.monotonic_ns()

    # -- lifecycle --------------------------------------------------------------------------------
    def on_configure(self, state) -> TransitionCallbackReturn:
        try:
            sim_time = bool(self.get_parameter("use_sim_time").value)
            self.cores = tuple(ControllerCore({**self.values, "start_enabled": False}, sim_time=sim_time)
                               for _ in self.joints)
            # vehicle.control: the vehicle-level stage over the cores (docs/four_axle.md); plain: none
            self.vehicle = VehicleStage(self.cores, self.values) if self.values["vehicle.control"] != "plain" else None
        except ValueError as exc:
            self.config_error = str(exc)
            self.get_logger().error(f"configure failed: {exc}")
            return TransitionCallbackReturn.FAILURE
        self.core = self.cores[0]
        self.config_error = ""
        qos = control_qos(self.values["sensor_qos_reliability"])
        axle = self.axle
        inputs = []  # (type, topic, decode, per joint: decode(msg, joint))
        if self.values["input_topics"] == "drive_state":
            self._drive_decoder = C.DriveStateDecoder()
            self._subscriptions_in.append(self.create_subscription(
                JointState, C.DRIVE_STATE, self.on_drive_state, qos, callback_group=self._input_group,
                event_callbacks=input_subscription(self.get_logger(), C.DRIVE_STATE)))
        elif self.single:
            wheel = C.wheel_speed_effort_from_msg if self.core.torque_from_effort else C.wheel_speed_from_msg
            inputs += [(JointState, C.WHEEL_SPEED, lambda m: wheel(m, axle), False),
                       (TwistStamped, C.VEHICLE_VELOCITY, C.vehicle_velocity_from_msg, False)]
            if not self.core.torque_from_effort:
                inputs.append((Vector3Stamped, C.MOTOR_CURRENT, C.motor_current_from_msg, False))
            inputs += [(AccelStamped, C.VEHICLE_ACCELERATION, C.vehicle_acceleration_from_msg, False),
                       (Vector3Stamped, C.DESIRED_SLIP, C.desired_slip_from_msg, False)]
        else:  # several joints: T_N from wheel_speed's effort (parameters.validate makes sure)
            inputs += [(JointState, C.WHEEL_SPEED, C.wheel_speed_effort_from_msg, True),
                       (TwistStamped, C.VEHICLE_VELOCITY, C.vehicle_velocity_from_msg, False),
                       (AccelStamped, C.VEHICLE_ACCELERATION, C.vehicle_acceleration_from_msg, False),
                       (Vector3Stamped, C.DESIRED_SLIP, C.desired_slip_from_msg, False)]
        if self.core.demand_topic:
            if self.single:
                inputs.append((JointState, C.TRACTION_DEMAND, lambda m: C.traction_demand_from_msg(m, axle), False))
            else:
                inputs.append((JointState, C.TRACTION_DEMAND, C.traction_demand_from_msg, True))
        self._resolved = {}  # topic -> its resolved name (namespace, remaps): whose publishers are counted
        for msg_type, topic, decode, per_joint in inputs:
            callback = self._input(topic, decode) if self.single else self._joints_input(topic, decode, per_joint)
            sub = self.create_subscription(msg_type, topic, callback, qos, callback_group=self._input_group,
                                           event_callbacks=input_subscription(self.get_logger(), topic))
            self._subscriptions_in.append(sub)
            self._resolved[topic] = sub.topic_name
        self.lifecycle = "inactive"
        demand = f", {C.TRACTION_DEMAND}" if self.core.demand_topic else ""
        self.get_logger().info(f"configured: law {self.core.law.name}, joints {', '.join(self.joints)}, inputs "
                               f"{', '.join((C.WHEEL_SPEED,) + self.core.required)}{demand}")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state) -> TransitionCallbackReturn:
        for core in self.cores:
            core.set_enabled(True)
        self.lifecycle = "active"
        self.get_logger().info("active: torque from the law, ramped in from the last command")
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        for core in self.cores:
            core.set_enabled(False)
        self.lifecycle = "inactive"
        self.get_logger().info("inactive: torque command ramps to 0 N m")
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        self._release("unconfigured")
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        self._release("finalized")
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state) -> TransitionCallbackReturn:
        self._release("unconfigured")
        return TransitionCallbackReturn.SUCCESS

    def _release(self, label: str) -> None:
        """Leave with 0 N m: publish it, drop the inputs and the core."""
        self.publish_zero(label)
        for sub in self._subscriptions_in:
            self.destroy_subscription(sub)
        self._subscriptions_in = []
        self.core = None
        self.cores = ()
        self.vehicle = None
        self.lifecycle = label

    # -- inputs -----------------------------------------------------------------------------------
    def _input(self, topic, decode):
        def callback(msg) -> None:
            core = self.core
            if core is None:
                return
            try:
                sample = decode(msg)
            except C.ContractError as exc:
                self.get_logger().warning(str(exc), throttle_duration_sec=1.0)
                for out in core.reject(topic, "contract", C.stamp_ns(msg), self.clock_ns()):
                    self._publish(out)  # a trigger with a good stamp: a ramp step, nothing held
                return
            if topic == C.WHEEL_SPEED and core.steps == 0:
                self._announce_desired_slip()
            for out in core.offer(topic, sample, now_ns=self.clock_ns(), wall_ns=self.wall_ns()):
                self._publish(out)
        return callback

    def _joints_input(self, topic, decode, per_joint: bool):
        """The callback of an input for several joints: a per-joint input (wheel_speed,
        traction_demand) is decoded for each joint by name (a joint missing from the message is a
        contract error of that joint's core alone), a vehicle input once for every core; the steps
        the cores complete go out as one torque_command (:meth:`_publish_joints`)."""
        joints = self.joints

        def callback(msg) -> None:
            cores = self.cores
            if not cores:
                return
            shared = None
            if not per_joint:
                try:
                    shared = decode(msg)
                except C.ContractError as exc:
                    for core in cores:
                        core.reject(topic, "contract")
                    self.get_logger().warning(str(exc), throttle_duration_sec=1.0)
                    return
            now, wall = self.clock_ns(), self.wall_ns()
            outs = []
            samples = []
            if per_joint:  # every joint decoded before any core acts: the vehicle stage sees the whole sample
                for i, core in enumerate(cores):
                    try:
                        samples.append(decode(msg, joints[i]))
                    except C.ContractError as exc:
                        samples.append(None)
                        outs += [(i, out) for out in core.reject(topic, "contract", C.stamp_ns(msg), now)]
                        self.get_logger().warning(str(exc), throttle_duration_sec=1.0)
                if self.vehicle is not None:
                    if topic == C.WHEEL_SPEED:
                        self.vehicle.observe_torques(C.stamp_ns(msg), [s.extra if s is not None else math.nan
                                                                       for s in samples])
                    elif topic == C.TRACTION_DEMAND:
                        self.vehicle.observe_demands([s.value if s is not None else math.nan for s in samples])
            for i, core in enumerate(cores):
                if per_joint:
                    sample = samples[i]
                    if sample is None:
                        continue
                else:
                    sample = shared
                if topic == C.WHEEL_SPEED and core.steps == 0:
                    self._announce_desired_slip()
                outs += [(i, out) for out in core.offer(topic, sample, now_ns=now, wall_ns=wall)]
            if outs:
                self._publish_joints(outs)
        return callback

    def _announce_desired_slip(self) -> None:
        """Tell the monitor which optional inputs (desired_slip; traction_demand with
        ``demand.source: topic``) and awaited ones (a fused vehicle_acceleration) have a publisher, so
        that they are waited for from the very first step (input_monitor: the optional-input rule)."""
        announced = {t for t in self.core.monitor.optional + self.core.monitor.awaited
                     if t in self._resolved and self.count_publishers(self._resolved[t])} if self.cores else set()
        for core in self.cores:
            core.monitor.announced = announced

    def on_drive_state(self, msg: JointState) -> None:
        core = self.core
        if core is None:
            return
        try:
            drive = self._drive_decoder(msg)
        except C.ContractError as exc:
            self.get_logger().warning(str(exc), throttle_duration_sec=1.0)
            for out in core.reject(C.DRIVE_STATE, "contract", C.stamp_ns(msg), self.clock_ns()):
                self._publish(out)  # a good stamp: a ramp step, nothing held
            return
        for out in core.offer_drive_state(drive, now_ns=self.clock_ns(), wall_ns=self.wall_ns()):
            self._publish(out)

    def _publish(self, out) -> None:
        self.torque_pub.publish(C.set_torque_command(self._torque_msg, out.stamp_ns, out.command_nm))
        core = self.core
        if core.steps % self._state_every == 0 or out.status != self._last_status or not out.step:
            self.state_pub.publish(C.set_named_vector(self._state_msg, out.stamp_ns, out.state))
        self._last_status = out.status
        if out.step:
            now = self.clock_ns()
            if now is not None:
                core.note_published(out, now)

    def _publish_joints(self, outs) -> None:
        """Several joints: the outputs ``(joint index, StepOutput)`` of one callback, one
        torque_command per stamp with the joints that answered it (in lockstep every core answers
        the sample in the same callback: one message with every joint), and controller_state with
        every joint's latest state."""
        groups: dict[int, list] = {}
        for i, out in outs:
            groups.setdefault(out.stamp_ns, []).append((i, out))
        now = self.clock_ns()
        for stamp, group in groups.items():
            self.torque_pub.publish(C.torque_commands_msg(
                stamp, [self.joints[i] for i, _ in group], [out.command_nm for _, out in group]))
            publish_state = False
            for i, out in group:
                self._states[i] = out.state
                publish_state |= (self.cores[i].steps % self._state_every == 0
                                  or out.status != self._last_statuses[i] or not out.step)
                self._last_statuses[i] = out.status
                if out.step and now is not None:
                    self.cores[i].note_published(out, now)
            if publish_state:
                states = self._states
                self.state_pub.publish(C.set_named_vector(
                    self._joints_state_msg, stamp, [float(state[f]) for f in range(len(C.CONTROLLER_STATE_FIELDS))
                                               for state in states]))

    # -- watchdog, enable, parameters, diagnostics ------------------------------------------------
    def on_tick(self) -> None:
        if self.core is None:
            return
        core = self.core
        if any(t not in core.monitor.latest for t in core.monitor.optional + core.monitor.awaited):
            self._announce_desired_slip()
        wall, now = self.wall_ns(), self.clock_ns()
        outs = [(i, out) for i, c in enumerate(self.cores) if (out := c.tick(wall, now)) is not None]
        if outs:
            if self.single:
                self._publish(outs[0][1])
            else:
                self._publish_joints(outs)
        for joint, c in zip(self.joints, self.cores):
            for line in c.log:
                self.get_logger().error(line if self.single else f"{joint}: {line}")
            c.log.clear()
            for line in c.notes:  # after the publish: the line's time is when the command left the node
                self.get_logger().info(line if self.single else f"{joint}: {line}")
            c.notes.clear()

    def _guard_change_state(self) -> None:
        """~/change_state with a transition the current state does not have (configure while
        active, an unknown id) is refused with success false and a log line. rclpy 7.1.6's
        LifecycleNode raises RCLError out of the service callback there ("Transition is not
        registered"), which ended the spin: the node crashed holding its last torque (ros2cli's
        ``ros2 lifecycle set`` checks first; launch event handlers and other clients do not)."""
        service = self._service_change_state
        inner = service.callback

        def change_state(request, response):
            try:
                return inner(request, response)
            except _rclpy.RCLError as exc:
                response.success = False
                self.get_logger().error(
                    f"lifecycle: transition id {request.transition.id} label {request.transition.label!r} refused "
                    f"in state {self.lifecycle}: {str(exc).split(', at ')[0]}")
                return response
        service.callback = change_state

    def on_enable(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        want = bool(request.data)
        if want and self.lifecycle == "inactive":
            self.trigger_activate()
        elif not want and self.lifecycle == "active":
            self.trigger_deactivate()
        response.success = (self.lifecycle == "active") == want
        response.message = {"active": "enabled: torque from the law, ramped in",
                            "inactive": "disabled: torque command ramps to 0 N m"}.get(
            self.lifecycle, f"lifecycle state {self.lifecycle}: configure first")
        self.get_logger().info(response.message)
        return response

    def on_set_parameters(self, params) -> SetParametersResult:
        changes = {p.name: _plain(p.value) for p in params}
        if "use_sim_time" in changes:  # rclpy's own parameter: its time source switches the node clock
            if self.cores:
                return SetParametersResult(successful=False, reason=(
                    "use_sim_time is fixed while the node is configured: its watchdog, stamp rules and ramps "
                    "follow the clock chosen at configure (set it at start, -p use_sim_time:=true, or clean "
                    "up, set it and configure again)"))
            del changes["use_sim_time"]
        reasons = P.validate_update(self.values, changes) if changes else []
        for core in self.cores:  # the same check in each core: all take the update or none
            reasons = reasons or core.update(changes)
        if reasons:
            return SetParametersResult(successful=False, reason="; ".join(reasons))
        self.values.update(changes)
        if "state_publish_every" in changes:  # the node's own (read per step): accepted, so in force from now
            self._state_every = int(changes["state_publish_every"])
        return SetParametersResult(successful=True)

    def publish_diagnostics(self) -> None:
        """One DiagnosticStatus per joint (``hardware_id`` = the joint), in one DiagnosticArray."""
        statuses = []
        for i, joint in enumerate(self.joints):
            status = DiagnosticStatus(name="railslip_controller", hardware_id=joint)
            kv = [KeyValue(key="lifecycle", value=self.lifecycle),  # readers this node's writers have matched
                  KeyValue(key="torque_command_readers", value=str(self.torque_pub.get_subscription_count())),
                  KeyValue(key="controller_state_readers", value=str(self.state_pub.get_subscription_count()))]
            if not self.cores:
                status.level = DiagnosticStatus.ERROR if self.config_error else DiagnosticStatus.WARN
                status.message = self.config_error or f"{self.lifecycle}: not configured"
            else:
                core = self.cores[i]
                status.name = f"railslip_controller: {core.law.name}"
                level, status.message, values = core.diagnostics(self.clock_ns())
                status.level = {"OK": DiagnosticStatus.OK, "WARN": DiagnosticStatus.WARN,
                                "ERROR": DiagnosticStatus.ERROR}[level]
                kv += [KeyValue(key=k, value=v) for k, v in values]
            status.values = kv
            statuses.append(status)
        msg = DiagnosticArray(status=statuses)
        msg.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(msg)

    def publish_zero(self, why: str) -> None:
        """0 N m now, stamped with the node clock, and wait (bounded) until it is acknowledged."""
        stamp = self.get_clock().now().nanoseconds
        self.torque_pub.publish(C.torque_command_msg(stamp, 0.0, self.axle) if self.single
                                else C.torque_commands_msg(stamp, self.joints, [0.0] * len(self.joints)))
        for core in self.cores:
            core.force_zero()
        self.torque_pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))
        self.get_logger().info(f"{why}: 0 N m published")


def _plain(value):
    """Parameter values as the table's types (arrays as tuples)."""
    return tuple(value) if isinstance(value, (list, tuple)) or hasattr(value, "tolist") else value


class _Stop(Exception):
    pass


def main(args: list[str] | None = None) -> int:
    # rclpy's own handlers would shut the context down before we can send the last 0 N m:
    # install ours, which only end the spin; the context goes down after the last command.
    node_main.init(ros_args_only="controller", args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = Future()

    def on_signal(signum, frame) -> None:
        stop.set_result(signal.Signals(signum).name)

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    node, code = None, 0
    try:
        node = ControllerNode()
        if node.values["autostart"]:
            node.trigger_configure()
            if node.lifecycle != "inactive":
                raise SystemExit(node.config_error or "configure failed")
            if node.values["start_enabled"]:
                node.trigger_activate()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        if node.hot_loop:  # the inputs on their own wait set, the rest between samples (hot_path.HotLoop)
            hot = HotLoop(node, executor, lambda: node._subscriptions_in, TICK_S, on_period=node.on_tick)
            try:
                hot.run(stop)
            finally:
                node.get_logger().info(hot.summary())
        else:
            executor.spin_until_future_complete(stop)
        why = stop.result() if stop.done() else "shutdown"
    except (KeyboardInterrupt, ExternalShutdownException):
        why = "interrupted"
    except Exception as exc:  # a bug must not leave the drive with the last torque: 0 N m, then exit 1
        if node is None:
            raise
        import traceback

        node.get_logger().fatal(f"unexpected error, leaving with 0 N m: {exc!r}\n{traceback.format_exc()}")
        why, code = f"error {type(exc).__name__}", 1
    except SystemExit as exc:
        print(f"railslip_controller: {exc}", file=sys.stderr)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        return 2
    try:
        if node is not None and rclpy.ok():
            if node.lifecycle in ("unconfigured", "inactive", "active"):
                node.trigger_shutdown()  # on_shutdown publishes the last 0 N m
            else:
                node.publish_zero(why)
            node.get_logger().info(f"{why}: leaving")
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)
    return code


if __name__ == "__main__":
    sys.exit(main())
