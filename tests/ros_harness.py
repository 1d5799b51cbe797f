# SPDX-License-Identifier: Apache-2.0
"""Real ROS 2 for the end-to-end tests: node processes started as users start them, and an rclpy
node in the test process that plays the vehicle-bus gateway (publishes the sensor topics by the
contract, listens to the controller's outputs). Each harness has its own ROS domain, on
localhost only."""

from __future__ import annotations

import itertools
import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import rclpy
from cases import REPO
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped, TwistStamped, Vector3Stamped
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from railslip_msgs_py.contract import messages as C
from railslip_msgs_py.ros.qos import control_qos

# RAILSLIP_TEST_DOMAINS="FIRST-LAST" confines the tests to those ROS domains, so that two test runs on
# one machine (two clones, a CI run beside a developer's) never share a domain.
_FIRST, _LAST = (int(x) for x in os.environ.get("RAILSLIP_TEST_DOMAINS", "1-101").split("-"))
_DOMAINS = itertools.count(random.randint(0, _LAST - _FIRST))


def next_domain_id() -> int:
    """A ROS domain no earlier test of this session used (within 1..101, the safe range on Linux)."""
    return _FIRST + next(_DOMAINS) % (_LAST - _FIRST + 1)


LISTEN = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000, reliability=ReliabilityPolicy.RELIABLE)


class RosHarness:
    def __init__(self, log_dir: Path, ground_truth: bool = False) -> None:
        self.log_dir = log_dir
        self.domain_id = next_domain_id()
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        os.environ["ROS_DOMAIN_ID"] = str(self.domain_id)
        rclpy.init(domain_id=self.domain_id)
        self.node = rclpy.create_node("test_gateway")
        self.procs: list[subprocess.Popen] = []
        self.commands: list[tuple[float, int, float]] = []  # (wall time, stamp_ns, torque)
        self.states: list[dict] = []
        self.truth: list[tuple[int, dict]] = []
        self.diagnostics: list = []
        # The gateway's stamps: the controller judges them against its own clock (ROS time), so
        # sample k*1 ms is stamped stamp_base_ns + k*1 ms; what is recorded has the base taken off.
        self.stamp_base_ns = time.time_ns() // 1_000_000 * 1_000_000
        n = self.node
        qos = control_qos()
        self.wheel = n.create_publisher(JointState, C.WHEEL_SPEED, qos)
        self.velocity = n.create_publisher(TwistStamped, C.VEHICLE_VELOCITY, qos)
        self.accel = n.create_publisher(AccelStamped, C.VEHICLE_ACCELERATION, qos)
        self.current = n.create_publisher(Vector3Stamped, C.MOTOR_CURRENT, qos)
        n.create_subscription(JointState, C.TORQUE_COMMAND, lambda m: self.commands.append(
            (time.monotonic(), C.stamp_ns(m) - self.stamp_base_ns, C.torque_command_from_msg(m).value)), LISTEN)
        n.create_subscription(JointState, C.CONTROLLER_STATE, lambda m: self.states.append(
            {"stamp_ns": C.stamp_ns(m) - self.stamp_base_ns, **C.named_vector_from_msg(m)}), LISTEN)
        if ground_truth:
            n.create_subscription(JointState, C.GROUND_TRUTH, lambda m: self.truth.append(
                (C.stamp_ns(m), C.named_vector_from_msg(m))), LISTEN)
        n.create_subscription(DiagnosticArray, C.DIAGNOSTICS, lambda m: self.diagnostics.extend(m.status), 100)

    # -- processes --------------------------------------------------------------------------
    def start(self, module: str, params_file: Path, *overrides: str, ros_args: tuple[str, ...] = ()) -> subprocess.Popen:
        """Start ``module`` with ``--ros-args [ros_args] --params-file params_file -p override...``."""
        cmd = [sys.executable, "-m", module, "--ros-args", *ros_args, "--params-file", str(params_file)]
        for item in overrides:
            cmd += ["-p", item]
        env = dict(os.environ, PYTHONPATH=str(REPO), PYTHONUNBUFFERED="1")
        log = open(self.log_dir / f"{module.rsplit('.', 1)[-1]}_{len(self.procs)}.log", "w")
        proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)
        proc.log_path = log.name
        self.procs.append(proc)
        return proc

    def log(self, proc) -> str:
        return Path(proc.log_path).read_text()

    def log_times(self, proc, text: str) -> list[float]:
        """The times (the node's wall clock, rcutils' console format ``[LEVEL] [seconds] [name]: message``,
        the clock of time.time()) of ``proc``'s log lines whose message holds ``text``."""
        return [float(m.group(1)) for m in re.finditer(r"^\[\w+\] \[(\d+\.\d+)\] \[[^\]]*\]: (.*)$",
                                                         self.log(proc), re.M) if text in m.group(2)]

    def wait_for_controller(self, timeout_s: float = 30.0) -> None:
        self.spin_until(lambda: self.node.count_subscribers(C.WHEEL_SPEED) > 0
                        and self.node.count_publishers(C.TORQUE_COMMAND) > 0, timeout_s, "controller up")
        self.spin_until(lambda: self.wheel.get_subscription_count() > 0
                        and self.current.get_subscription_count() > 0
                        and self.velocity.get_subscription_count() > 0, timeout_s, "controller matched")

    # -- spinning ---------------------------------------------------------------------------
    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(self.node, timeout_sec=0.005)

    def spin_until(self, condition, timeout_s: float, what: str) -> None:
        end = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > end:
                logs = "\n".join(f"--- {p.args[2]}\n{self.log(p)[-2000:]}" for p in self.procs)
                raise AssertionError(f"timed out waiting for {what}\n{logs}")
            rclpy.spin_once(self.node, timeout_sec=0.005)

    # -- the gateway ------------------------------------------------------------------------
    def publish_sample(self, t_ns: int, omega: float = 17.6, v: float = 10.0, i_q: float = 760.0,
                       accel: float = 3.0, skip: tuple[str, ...] = ()) -> None:
        t_ns = self.stamp(t_ns)
        if C.VEHICLE_VELOCITY not in skip:
            self.velocity.publish(C.vehicle_velocity_msg(t_ns, v))
        if C.MOTOR_CURRENT not in skip:
            self.current.publish(C.motor_current_msg(t_ns, i_q))
        if C.VEHICLE_ACCELERATION not in skip:
            self.accel.publish(C.vehicle_acceleration_msg(t_ns, accel))
        if C.WHEEL_SPEED not in skip:
            self.wheel.publish(C.wheel_speed_msg(t_ns, {C.DEFAULT_AXLE: omega}))

    def stamp(self, t_ns: int) -> int:
        """The stamp of the gateway's sample at t_ns after its base (near the node's clock)."""
        return self.stamp_base_ns + int(t_ns)

    # -- services ---------------------------------------------------------------------------
    def _call(self, srv_type, name: str, request, timeout_s: float = 10.0, attempt_s: float = 2.0,
              answered_without_reply=None):
        """Call a service; send the request again every ``attempt_s`` until a reply comes.

        A reply can be lost to a discovery race that nothing repairs: rmw_fastrtps's server sends
        its response only if it has matched this client's response reader within 100 ms ("failed
        to send response (timeout): client will not receive response"; seen once under load 8),
        and ``service_is_ready()`` sees only this side's matching. Every request sent through here
        is idempotent (a get, a describe, a set to the same values, enable with its data); for one
        that is not (a lifecycle transition), ``answered_without_reply()`` is asked after a lost
        reply and returns the reply to take instead (the transition did take place) or None
        (send again)."""
        client = self.node.create_client(srv_type, name)
        try:
            self.spin_until(lambda: client.service_is_ready(), timeout_s, f"service {name}")
            end = time.monotonic() + timeout_s
            while True:
                future = client.call_async(request)
                deadline = min(end, time.monotonic() + attempt_s)
                while not future.done() and time.monotonic() < deadline:
                    rclpy.spin_once(self.node, timeout_sec=0.005)
                if future.done():
                    return future.result()
                client.remove_pending_request(future)
                if time.monotonic() > end:
                    raise AssertionError(f"no reply of {name} in {timeout_s} s")
                if answered_without_reply is not None and (reply := answered_without_reply()) is not None:
                    return reply
        finally:
            self.node.destroy_client(client)

    def set_parameters(self, values: dict):
        request = SetParameters.Request()
        request.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        return self._call(SetParameters, "/railslip_controller/set_parameters", request).results

    def get_parameter(self, name: str, node: str = "/railslip_controller"):
        request = GetParameters.Request(names=[name])
        value = self._call(GetParameters, f"{node}/get_parameters", request).values[0]
        return Parameter.from_parameter_msg(ParameterMsg(name=name, value=value)).value

    def enable(self, on: bool = True):
        return self._call(SetBool, "/railslip_controller/enable", SetBool.Request(data=on))

    # -- teardown ---------------------------------------------------------------------------
    def close(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(5)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
        self.node.destroy_node()
        rclpy.try_shutdown()
