# SPDX-License-Identifier: Apache-2.0
"""ros2_control adapter: ``ros2 run railslip ros2_control_adapter``.

Reads joint_state_broadcaster's ``/joint_states`` and publishes the contract's ``wheel_speed``
(one JointState with the driven joints, stamped as the joint states were; with
``wheel_speed_effort: joint_effort`` its effort[i] = the joint's effort, T_N,i, for one controller
serving every joint) and, with ``publish_motor_current``, each axle's ``motor_current`` (the
current that gives the joint's effort through the motor map; for an axle alone in its
namespace). A joint with a non-finite value is left out of that message, the others published.
Every ``torque_command`` (one per axle, or one with the joints sharing a namespace) goes to an
effort forward command controller as std_msgs/Float64MultiArray on ``command_topic``, one effort
per joint in the order of ``joints`` (0 N m for a joint with no command yet). On shutdown it sends 0 N m for every
joint. vehicle_velocity (and acceleration) do not come from ros2_control: another gateway or a
sensor driver publishes them. Parameters: :mod:`railslip_msgs_py.gateways.ros2_control`.
"""

from __future__ import annotations

import signal
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from railslip_control.runtime.parameters import current_map
from railslip_msgs_py.contract import messages as C
from railslip_msgs_py.gateways import ros2_control as R
from railslip_msgs_py.ros.qos import control_qos, sample_qos
from railslip_msgs_py.ros import node_main
from railslip_msgs_py.ros.node_main import run_node
from railslip_msgs_py.ros.parameters import declare_values


def _topic(namespace: str, name: str) -> str:
    namespace = namespace.strip("/")
    return f"/{namespace}/{name}" if namespace else name


class Ros2ControlAdapter(Node):
    def __init__(self, **node_kwargs) -> None:
        super().__init__(R.ADAPTER_NODE, **node_kwargs)
        values = declare_values(self, R.ADAPTER_PARAMETERS, R.validate)
        self.joints = list(values["joints"])
        namespaces = R.namespaces_of(values)
        self.need_effort = values["wheel_speed_effort"] == "joint_effort"
        self.motor = current_map({**{k: v for k, v in values.items() if k.startswith("motor.")}})
        self.publish_current = bool(values["publish_motor_current"])
        self.efforts = R.EffortVector(self.joints)
        self.rejected: dict[str, int] = {}
        self.forwarded = 0
        vehicle = values["vehicle_namespace"].strip("/")
        qos, out = control_qos(), sample_qos()  # readers' and writers' history (qos.sample_qos)
        self.wheel_pub = self.create_publisher(JointState, _topic(vehicle, C.WHEEL_SPEED), out)
        self.current_pubs = {}
        groups: dict[str, list[str]] = {}
        for joint, ns in zip(self.joints, namespaces):
            groups.setdefault(ns, []).append(joint)
        for ns, joints in groups.items():
            axle_ns = f"{vehicle}/{ns}".strip("/")
            if len(joints) == 1:  # one controller per axle: its motor_current and torque_command
                self.current_pubs[joints[0]] = self.create_publisher(Vector3Stamped, _topic(axle_ns, C.MOTOR_CURRENT),
                                                                     out)
                self.create_subscription(JointState, _topic(axle_ns, C.TORQUE_COMMAND), self._on_torque(joints[0]),
                                         qos)
            else:  # one controller serving these joints: one torque_command with all of them
                self.create_subscription(JointState, _topic(axle_ns, C.TORQUE_COMMAND), self._on_torques(joints), qos)
        self.command_pub = self.create_publisher(Float64MultiArray, values["command_topic"], 10)
        self.create_subscription(JointState, values["joint_states_topic"], self.on_joint_states, 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, C.DIAGNOSTICS, 10)
        self.create_timer(1.0, self.publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"joints {self.joints}: {values['joint_states_topic']} -> wheel_speed, "
                               f"torque_command -> {values['command_topic']}")

    def _count(self, reason: str) -> None:
        self.rejected[reason] = self.rejected.get(reason, 0) + 1

    def on_joint_states(self, msg: JointState) -> None:
        try:
            speeds, efforts, left_out = R.wheel_speeds(msg.name, msg.velocity, msg.effort, self.joints,
                                                       self.need_effort)
        except R.JointStateError as exc:
            self._count("joint_states")
            self.get_logger().warning(str(exc), throttle_duration_sec=1.0)
            return
        for joint, why in left_out.items():  # that axle alone is held by its controller (stale)
            self._count(f"joint_states.{joint}")
            self.get_logger().warning(f"{why}: {joint} left out of wheel_speed", throttle_duration_sec=1.0)
        if not speeds:
            return
        stamp = C.stamp_ns(msg)
        if self.publish_current:  # before wheel_speed, which triggers the controller's step
            for joint, effort in efforts.items():
                if joint in self.current_pubs:
                    i_q, i_d = self.motor.current_a(effort)
                    self.current_pubs[joint].publish(C.motor_current_msg(stamp, i_q, i_d))
        joints = list(speeds)
        self.wheel_pub.publish(C.wheel_speeds_msg(stamp, joints, [speeds[j] for j in joints],
                                                  [efforts[j] for j in joints] if self.need_effort else None))

    def _on_torque(self, joint: str):
        def callback(msg: JointState) -> None:
            try:
                sample = C.torque_command_from_msg(msg, joint)
                data = self.efforts.update(joint, sample.value)
            except (C.ContractError, ValueError) as exc:
                self._count("torque_command")
                self.get_logger().warning(str(exc), throttle_duration_sec=1.0)
                return
            self.command_pub.publish(Float64MultiArray(data=data))
            self.forwarded += 1
        return callback

    def _on_torques(self, joints: list[str]):
        def callback(msg: JointState) -> None:
            try:
                commands = C.torque_commands_from_msg(msg)
            except C.ContractError as exc:
                self._count("torque_command")
                self.get_logger().warning(str(exc), throttle_duration_sec=1.0)
                return
            ours = {j: t for j, t in commands.items() if j in joints}
            data, refused = self.efforts.update_many(ours)
            for joint in refused:
                self._count(f"torque_command.{joint}")
                self.get_logger().warning(f"refusing a non-finite torque for {joint!r}", throttle_duration_sec=1.0)
            if len(refused) < len(ours):
                self.command_pub.publish(Float64MultiArray(data=data))
                self.forwarded += 1
        return callback

    def publish_diagnostics(self) -> None:
        status = DiagnosticStatus(name=R.ADAPTER_NODE, hardware_id="ros2_control")
        status.level = DiagnosticStatus.WARN if self.rejected else DiagnosticStatus.OK
        status.message = ("rejected: " + ", ".join(f"{k} {n}" for k, n in sorted(self.rejected.items()))
                          if self.rejected else "ok")
        status.values = [KeyValue(key="forwarded", value=str(self.forwarded))] + [
            KeyValue(key=f"rejected.{k}", value=str(n)) for k, n in sorted(self.rejected.items())]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(msg)

    def publish_zero(self) -> None:
        self.command_pub.publish(Float64MultiArray(data=self.efforts.zero()))


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main(args: list[str] | None = None) -> int:
    # SIGINT/SIGTERM as KeyboardInterrupt with the context still up, so that the last 0 N m goes out
    node_main.init(ros_args_only="ros2_control_adapter", args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    return run_node(R.ADAPTER_NODE, Ros2ControlAdapter, close=_leave_with_zero)


def _leave_with_zero(node: Ros2ControlAdapter) -> None:
    node.publish_zero()
    time.sleep(0.1)  # let the reliable writer hand it over before the node goes


if __name__ == "__main__":
    sys.exit(main())
