# SPDX-License-Identifier: Apache-2.0
"""The message contract: conversions round-trip, wrong messages give clear errors, QoS as stated,
and no module below the nodes imports rclpy."""

import math
import re
import subprocess
import sys

import pytest
from cases import REPO
from rclpy.qos import ReliabilityPolicy

from railslip_control.models.motor_torque import CurrentToTorque
from railslip_control.supervision.input_monitor import NON_FINITE, OUT_OF_ORDER, REPEATED, InputMonitor
from railslip_msgs_py.contract import messages as C
from railslip_msgs_py.ros.qos import control_qos


def test_topic_names_are_relative_except_clock_and_diagnostics():
    for name in (C.WHEEL_SPEED, C.VEHICLE_VELOCITY, C.VEHICLE_ACCELERATION, C.MOTOR_CURRENT,
                 C.DESIRED_SLIP, C.TORQUE_COMMAND, C.CONTROLLER_STATE, C.GROUND_TRUTH):
        assert not name.startswith("/") and re.fullmatch(r"[a-z_]+", name)
    assert C.CLOCK == "/clock" and C.DIAGNOSTICS == "/diagnostics"


def test_round_trips_with_stamps():
    t = 12_345_678_901
    assert C.wheel_speed_from_msg(C.wheel_speed_msg(t, {"axle_2": 3.0, "axle_1": 17.6})) == C.Sample(t, 17.6)
    assert C.vehicle_velocity_from_msg(C.vehicle_velocity_msg(t, 10.0)) == C.Sample(t, 10.0)
    assert C.vehicle_acceleration_from_msg(C.vehicle_acceleration_msg(t, 3.1)) == C.Sample(t, 3.1)
    assert C.motor_current_from_msg(C.motor_current_msg(t, i_q_a=750.0, i_d_a=-20.0)) == C.Sample(t, 750.0, -20.0)
    assert C.desired_slip_from_msg(C.desired_slip_msg(t, -0.1, 0.5)) == C.Sample(t, -0.1, 0.5)
    cmd = C.torque_command_msg(t, -4.2e4)
    assert list(cmd.name) == ["axle_1"] and list(cmd.effort) == [-4.2e4] and not cmd.position
    assert C.torque_command_from_msg(cmd) == C.Sample(t, -4.2e4)
    assert cmd.header.stamp.sec == 12 and cmd.header.stamp.nanosec == 345_678_901
    vec = C.named_vector_msg(t, ("slip", "mu"), (0.1, 0.3))
    assert C.named_vector_from_msg(vec) == {"slip": 0.1, "mu": 0.3}


def test_current_is_not_where_torque_is_expected():
    msg = C.motor_current_msg(0, i_q_a=750.0)
    assert type(msg).__name__ == "Vector3Stamped"  # no `effort` field to be mistaken for torque
    assert msg.vector.y == 750.0 and msg.vector.x == 0.0 and msg.vector.z == 0.0


def test_contract_errors():
    with pytest.raises(C.ContractError, match="no joint named 'axle_1'"):
        C.wheel_speed_from_msg(C.wheel_speed_msg(0, {"axle_9": 1.0}))
    msg = C.wheel_speed_msg(0, {"axle_1": 1.0})
    msg.velocity = []
    with pytest.raises(C.ContractError, match="velocity has 0 entries"):
        C.wheel_speed_from_msg(msg)
    # arrays of another length than name (sensor_msgs/JointState: the same size, or empty): which
    # value is whose cannot be known; before, a velocity [17.6, 3.0] for one name was taken as axle_1's
    msg.velocity = [17.6, 3.0]
    with pytest.raises(C.ContractError, match="velocity has 2 entries for 1 names"):
        C.wheel_speed_from_msg(msg)
    two = C.wheel_speeds_msg(0, ["axle_1", "axle_2"], [17.6, 17.5], [1000.0, 1000.0])
    two.effort = [1000.0]
    assert C.wheel_speed_from_msg(two, "axle_2").value == 17.5  # effort not read: only velocity counts
    with pytest.raises(C.ContractError, match="effort has 1 entries for 2 names"):
        C.wheel_speed_effort_from_msg(two, "axle_1")
    with pytest.raises(C.ContractError, match="refusing"):
        C.torque_command_msg(0, math.nan)


def test_output_readers_from_a_controllers_diagnostics():
    """The per-joint reader counts of the controller's own writers; other nodes' statuses and a
    status without the counts are left out."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    def status(name, joint, **values):
        return DiagnosticStatus(name=name, hardware_id=joint,
                                values=[KeyValue(key=k, value=v) for k, v in values.items()])

    msg = DiagnosticArray(status=[
        status("railslip_controller: theorem3", "axle_1", lifecycle="active", torque_command_readers="2",
               controller_state_readers="1"),
        status("railslip_controller", "axle_2", lifecycle="unconfigured", torque_command_readers="0",
               controller_state_readers="0"),
        status("railslip_can_gateway", "axle_1", torque_command_readers="7"),
        status("railslip_controller: pi", "axle_3", lifecycle="active")])
    assert C.output_readers(msg) == {"axle_1": {C.TORQUE_COMMAND: 2, C.CONTROLLER_STATE: 1},
                                     "axle_2": {C.TORQUE_COMMAND: 0, C.CONTROLLER_STATE: 0}}


def test_qos():
    assert control_qos().reliability == ReliabilityPolicy.RELIABLE
    assert control_qos("best_effort").reliability == ReliabilityPolicy.BEST_EFFORT
    assert control_qos().depth == 10
    with pytest.raises(ValueError, match="reliability"):
        control_qos("sometimes")


def test_current_to_torque_maps():
    dc = CurrentToTorque("linear", torque_constant_nm_a=12.0, gear_ratio=79 / 18)
    assert dc.torque_nm(1000.0) == pytest.approx(12.0 * 1000.0 * 79 / 18)
    assert dc.torque_nm(*dc.current_a(40_000.0)) == pytest.approx(40_000.0)
    pmsm = CurrentToTorque("pmsm", pole_pairs=4, flux_linkage_wb=0.1, inductance_d_h=2e-3,
                           inductance_q_h=3e-3, gear_ratio=2.0)
    # 2 * 1.5 * 4 * (0.1 * 10 + (0.002 - 0.003) * (-5) * 10) = 12 * (1 + 0.05)
    assert pmsm.torque_nm(10.0, -5.0) == pytest.approx(12.0 * 1.05)
    with pytest.raises(ValueError, match="motor.type"):
        CurrentToTorque("steam")


def test_input_monitor_rules():
    mon = InputMonitor(("vehicle_velocity", "motor_current"), stale_after_ns=20_000_000, sync_tolerance_ns=0)
    assert mon.offer("vehicle_velocity", C.Sample(1_000_000, math.nan)) == NON_FINITE
    assert mon.offer("vehicle_velocity", C.Sample(1_000_000, 10.0)) is None
    assert mon.offer("vehicle_velocity", C.Sample(1_000_000, 10.0)) == REPEATED
    assert mon.offer("vehicle_velocity", C.Sample(500_000, 10.0)) == OUT_OF_ORDER
    assert mon.rejected["vehicle_velocity"] == {NON_FINITE: 1, REPEATED: 1, OUT_OF_ORDER: 1}
    assert not mon.ready(1_000_000)  # motor_current missing
    assert mon.stale(1_000_000) == ["motor_current: no sample yet"]
    mon.offer("motor_current", C.Sample(1_000_000, 700.0, 0.0))
    assert mon.ready(1_000_000) and not mon.ready(2_000_000)
    assert mon.stale(21_000_000) == []
    assert mon.stale(21_000_001) == ["vehicle_velocity: 20.0 ms old", "motor_current: 20.0 ms old"]


def test_every_process_starts_rclpy_through_node_main_init():
    """rclpy is started in one place, railslip_msgs_py.ros.node_main.init, which sets railslip's
    Fast DDS profile first (a 100 ms writer heartbeat: docs/contract.md): a node that called
    rclpy.init itself would run on Fast DDS's 3 s and lose a stalled recorder's samples again."""
    starts = [(path.relative_to(REPO).as_posix(), i + 1)
              for package in ("railslip_control", "railslip_sim", "railslip_msgs_py")
              for path in sorted((REPO / package).rglob("*.py"))
              for i, line in enumerate(path.read_text().splitlines())
              if re.search(r"\brclpy\.init\(", line) and not line.lstrip().startswith(("#", '"""', "``"))]
    assert [path for path, _line in starts] == ["railslip_msgs_py/ros/node_main.py"], starts


def test_no_rclpy_outside_the_ros_rooms():
    """Laws, plants, estimators, evaluation and the bag format are pure: only modules in a */ros/
    subpackage import rclpy (or a module that does). Checked by importing every other module in a
    fresh interpreter and looking at sys.modules, so an indirect import is caught as well."""
    pure = sorted(
        ".".join(path.relative_to(REPO).with_suffix("").parts)
        for package in ("railslip_control", "railslip_sim", "railslip_msgs_py")
        for path in (REPO / package).rglob("*.py")
        if "ros" not in path.relative_to(REPO).parts and path.name != "__init__.py")
    assert len(pure) > 20
    probe = ("import importlib, sys\n"
             "bad = []\n"
             f"for name in {pure!r}:\n"
             "    importlib.import_module(name)\n"
             "    if any(m == 'rclpy' or m.startswith('rclpy.') for m in sys.modules):\n"
             "        bad.append(name); break\n"
             "print(bad)\n")
    out = subprocess.run([sys.executable, "-c", probe], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]", f"imports rclpy outside */ros/: {out.stdout}"
    for name in pure:
        text = (REPO / (name.replace(".", "/") + ".py")).read_text()
        assert not re.search(r"^\s*(import rclpy|from rclpy)", text, re.M), f"{name} imports rclpy"
