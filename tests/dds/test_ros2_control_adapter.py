# SPDX-License-Identifier: Apache-2.0
"""The ros2_control adapter as a real process, with stand-in publishers for what ros2_control
would publish (joint_state_broadcaster's /joint_states) and listen to (an effort forward command
controller's ~/commands): ros2_control is not installable here."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time

import rclpy
from cases import REPO
from geometry_msgs.msg import Vector3Stamped
from ros_harness import LISTEN, next_domain_id
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from railslip_control.runtime.parameters import EP07_MOTOR
from railslip_msgs_py.contract import messages as C


class AdapterRun:
    """The adapter as its own process with these ``-p`` parameters, and a stand-in node for
    ros2_control in this process."""

    def __init__(self, tmp_path, *params: str) -> None:
        domain = next_domain_id()
        env = dict(os.environ, PYTHONPATH=str(REPO), PYTHONUNBUFFERED="1", ROS_DOMAIN_ID=str(domain),
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        self.log_path = tmp_path / "adapter.log"
        self.log = open(self.log_path, "w")
        self.proc = subprocess.Popen([sys.executable, "-m", "railslip_msgs_py.ros.ros2_control_adapter", "--ros-args",
                                      *[x for item in params for x in ("-p", item)]],
                                     env=env, stdout=self.log, stderr=subprocess.STDOUT)
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        rclpy.init(domain_id=domain)
        self.node = rclpy.create_node("stand_in_ros2_control")

    def spin_until(self, cond, what: str, timeout_s: float = 20.0) -> None:
        end = time.monotonic() + timeout_s
        while not cond():
            assert self.proc.poll() is None, self.log_path.read_text()
            assert time.monotonic() < end, f"timed out: {what}\n" + self.log_path.read_text()
            rclpy.spin_once(self.node, timeout_sec=0.01)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.node.destroy_node()
        rclpy.try_shutdown()
        self.log.close()


def warm_up(node, joint_states, torque_pubs, got, joints) -> None:
    """Wait until the adapter's own writers have matched this node's readers: a publisher seen from
    here may not yet see our subscription (discovery runs per direction), and what it sent meanwhile
    is lost. Sends harmless samples (finite joint states, 0 N m commands, the adapter's start values)
    until each kind comes back, then forgets them."""
    def spin(seconds: float, until=lambda: False) -> None:
        stop = time.monotonic() + seconds
        while not until() and time.monotonic() < stop:
            rclpy.spin_once(node, timeout_sec=0.01)

    def ping(publish, key: str) -> None:
        end = time.monotonic() + 20.0
        while not got[key]:
            assert time.monotonic() < end, f"no {key} back from the adapter"
            publish()
            spin(0.2, lambda: bool(got[key]))

    def joint_state() -> None:
        js = C.set_stamp(JointState(), 1_000_000_000)
        js.name, js.velocity, js.effort = list(joints), [1.0] * len(joints), [0.0] * len(joints)
        joint_states.publish(js)

    ping(joint_state, "wheel")
    for pub, names in torque_pubs:
        ping(lambda: pub.publish(C.torque_commands_msg(1_000_000_000, names, [0.0] * len(names))), "commands")
    spin(0.3)  # the pings' stragglers
    for v in got.values():
        v.clear()


def test_joint_states_become_wheel_speed_and_torque_commands_an_effort_vector(tmp_path):
    run = AdapterRun(tmp_path, "joints:=[axle_1, axle_2]", "axles.namespaces:=[axle_1, axle_2]",
                     "command_topic:=/effort_controller/commands")
    proc, node, spin_until = run.proc, run.node, run.spin_until
    got = {"wheel": [], "current_1": [], "commands": []}
    try:
        joint_states = node.create_publisher(JointState, "/joint_states", 10)
        torque = {j: node.create_publisher(JointState, f"/{j}/{C.TORQUE_COMMAND}", 10) for j in ("axle_1", "axle_2")}
        node.create_subscription(JointState, C.WHEEL_SPEED, got["wheel"].append, LISTEN)
        node.create_subscription(Vector3Stamped, f"/axle_1/{C.MOTOR_CURRENT}", got["current_1"].append, LISTEN)
        node.create_subscription(Float64MultiArray, "/effort_controller/commands", got["commands"].append, LISTEN)

        spin_until(lambda: joint_states.get_subscription_count() and all(p.get_subscription_count()
                                                                         for p in torque.values())
                   and node.count_publishers("/effort_controller/commands"), "adapter up")
        warm_up(node, joint_states, [(torque["axle_1"], ["axle_1"])], got, ["axle_1", "axle_2"])
        # joint_state_broadcaster lists every joint, in its own order, with effort
        js = C.set_stamp(JointState(), 1_234_000_000)
        js.name, js.velocity, js.effort = ["bogie_pivot", "axle_2", "axle_1"], [0.0, 17.5, 17.6], [0.0, 2e4, 3e4]
        joint_states.publish(js)
        spin_until(lambda: got["wheel"] and got["current_1"], "wheel_speed")
        ws = got["wheel"][0]
        assert C.stamp_ns(ws) == 1_234_000_000 and list(ws.name) == ["axle_1", "axle_2"]
        assert list(ws.velocity) == [17.6, 17.5]
        assert C.motor_current_from_msg(got["current_1"][0]).value == EP07_MOTOR.current_a(3e4)[0]
        # a joint missing: nothing published; a non-finite velocity: that joint left out, the other published
        bad = C.set_stamp(JointState(), 1_235_000_000)
        bad.name, bad.velocity = ["axle_1"], [17.6]
        joint_states.publish(bad)
        nan = C.set_stamp(JointState(), 1_236_000_000)
        nan.name, nan.velocity = ["axle_1", "axle_2"], [math.nan, 17.0]
        joint_states.publish(nan)
        # the torque commands: one effort vector in the joints' order, 0 for a joint with none yet
        torque["axle_2"].publish(C.torque_command_msg(1_234_000_000, 1500.0, "axle_2"))
        spin_until(lambda: len(got["commands"]) >= 1, "first effort vector")
        assert list(got["commands"][0].data) == [0.0, 1500.0]
        torque["axle_1"].publish(C.torque_command_msg(1_234_000_000, -250.5, "axle_1"))
        spin_until(lambda: len(got["commands"]) >= 2, "second effort vector")
        assert list(got["commands"][1].data) == [-250.5, 1500.0]
        wrong = C.torque_command_msg(1_234_000_000, 99.0, "axle_9")  # no axle_1 in it: refused
        torque["axle_1"].publish(wrong)
        time.sleep(0.3)
        rclpy.spin_once(node, timeout_sec=0.05)
        assert len(got["wheel"]) == 2 and len(got["commands"]) == 2
        assert list(got["wheel"][1].name) == ["axle_2"] and list(got["wheel"][1].velocity) == [17.0]
        assert C.stamp_ns(got["wheel"][1]) == 1_236_000_000
        proc.send_signal(signal.SIGINT)  # leaves with 0 N m on every joint
        spin_until(lambda: len(got["commands"]) >= 3, "the last effort vector")
        assert list(got["commands"][-1].data) == [0.0, 0.0]
        assert proc.wait(10) == 0
        assert "joint_states has no joint 'axle_2'" in (tmp_path / "adapter.log").read_text()
    finally:
        run.close()


def test_one_controller_for_every_joint_gets_the_joint_efforts_and_its_one_command_becomes_one_vector(tmp_path):
    """wheel_speed_effort joint_effort with one namespace for four joints (the N-joint controller,
    torque_input joint_effort): wheel_speed's effort[i] is joint i's effort state interface; a joint
    with a non-finite effort is left out of that sample (never sent with an earlier one), the others
    go on; joint states without efforts give nothing; no motor_current (one drive's current). The
    controller's one torque_command of all joints -> one effort vector; one of some joints (a
    watchdog ramp) updates those; a non-finite entry is refused alone; leaving sends zeros."""
    joints = [f"axle_{k}" for k in range(1, 5)]
    run = AdapterRun(tmp_path, f"joints:=[{', '.join(joints)}]", "axles.namespaces:=['']",
                     "wheel_speed_effort:=joint_effort")
    proc, node, spin_until = run.proc, run.node, run.spin_until
    got = {"wheel": [], "current": [], "commands": []}
    try:
        joint_states = node.create_publisher(JointState, "/joint_states", 10)
        torque = node.create_publisher(JointState, C.TORQUE_COMMAND, 10)
        node.create_subscription(JointState, C.WHEEL_SPEED, got["wheel"].append, LISTEN)
        node.create_subscription(Vector3Stamped, C.MOTOR_CURRENT, got["current"].append, LISTEN)
        node.create_subscription(Float64MultiArray, "/effort_controller/commands", got["commands"].append, LISTEN)

        spin_until(lambda: joint_states.get_subscription_count() and torque.get_subscription_count()
                   and node.count_publishers("/effort_controller/commands")
                   and node.count_publishers(C.WHEEL_SPEED), "adapter up")
        warm_up(node, joint_states, [(torque, joints)], got, joints)
        assert node.count_publishers(C.MOTOR_CURRENT) == 0
        js = C.set_stamp(JointState(), 2_000_000_000)
        js.name = ["bogie_pivot"] + joints[::-1]
        js.velocity, js.effort = [0.0, 17.4, 17.3, 17.2, 17.1], [5.0, 4e4, 3e4, 2e4, 1e4]
        joint_states.publish(js)
        nan = C.set_stamp(JointState(), 2_001_000_000)
        nan.name, nan.velocity, nan.effort = joints, [17.1, 17.2, 17.3, 17.4], [1.1e4, math.nan, 3.1e4, 4.1e4]
        joint_states.publish(nan)
        none = C.set_stamp(JointState(), 2_002_000_000)  # no effort state interface: nothing usable
        none.name, none.velocity = joints, [17.1, 17.2, 17.3, 17.4]
        joint_states.publish(none)
        spin_until(lambda: len(got["wheel"]) >= 2, "wheel_speed")
        first, second = got["wheel"][:2]
        assert C.stamp_ns(first) == 2_000_000_000 and list(first.name) == joints
        assert list(first.velocity) == [17.1, 17.2, 17.3, 17.4] and list(first.effort) == [1e4, 2e4, 3e4, 4e4]
        assert [C.wheel_speed_effort_from_msg(first, j).extra for j in joints] == [1e4, 2e4, 3e4, 4e4]
        assert list(second.name) == ["axle_1", "axle_3", "axle_4"] and list(second.effort) == [1.1e4, 3.1e4, 4.1e4]
        pub = torque.publish
        pub(C.torque_commands_msg(2_000_000_000, joints, [100.0, 200.0, 300.0, 400.0]))
        spin_until(lambda: len(got["commands"]) >= 1, "first effort vector")
        pub(C.torque_commands_msg(2_001_000_000, ["axle_4", "axle_2"], [40.0, 20.0]))
        spin_until(lambda: len(got["commands"]) >= 2, "second effort vector")
        bad = C.torque_commands_msg(2_002_000_000, ["axle_1", "axle_3"], [1.0, 3.0])
        bad.effort = [1.0, math.inf]
        pub(bad)
        spin_until(lambda: len(got["commands"]) >= 3, "third effort vector")
        assert [list(m.data) for m in got["commands"]] == [[100.0, 200.0, 300.0, 400.0], [100.0, 20.0, 300.0, 40.0],
                                                            [1.0, 20.0, 300.0, 40.0]]
        time.sleep(0.3)
        rclpy.spin_once(node, timeout_sec=0.05)
        assert len(got["wheel"]) == 2 and got["current"] == []
        proc.send_signal(signal.SIGINT)
        spin_until(lambda: len(got["commands"]) >= 4, "the last effort vector")
        assert list(got["commands"][-1].data) == [0.0] * 4
        assert proc.wait(10) == 0
        text = (tmp_path / "adapter.log").read_text()
        assert "effort of 'axle_2' is nan: axle_2 left out of wheel_speed" in text
        assert "needs each joint's effort state interface" in text
    finally:
        run.close()
