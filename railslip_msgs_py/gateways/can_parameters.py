# SPDX-License-Identifier: Apache-2.0
"""The CAN gateway's parameters, declared once: name, default, unit, meaning, range.

This table drives the node's ROS declarations and validation, the shipped parameter file
(config/can/can_gateway.yaml) and the table in docs/gateways.md (``python -m
railslip_msgs_py.gateways.can_parameters`` prints it), as the controller's table in
:mod:`railslip_control.runtime.parameters` does for the controller.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from railslip_control.runtime.parameters import SPECS as CONTROLLER_SPECS
from railslip_control.runtime.parameters import ParamSpec, current_map, flatten_params
from railslip_msgs_py.contract.parameters import validate as validate_specs

CAN_GATEWAY_NODE = "railslip_can_gateway"


def _p(name, default, unit, description, lo=None, hi=None, lo_open=False, choices=(), variable_length=False):
    return ParamSpec(name, default, unit, description, lo, hi, lo_open, True, tuple(choices), variable_length)


# Every gateway parameter is read-only: the bus, the DBC and the map are fixed while it runs.
CAN_GATEWAY_PARAMETERS: tuple[ParamSpec, ...] = (
    _p("dbc_file", "traction_drive.dbc", "-", "DBC file; a bare name is looked up in the package's config/can/"),
    _p("bus.interface", "virtual", "-", "python-can interface: socketcan on a vehicle, virtual for tests",
       choices=("socketcan", "virtual", "pcan", "kvaser", "vector", "slcan", "udp_multicast")),
    _p("bus.channel", "railslip", "-", "python-can channel (can0, vcan0; any name on the virtual bus)"),
    _p("bus.bitrate", 500000, "bit/s", "nominal bitrate (interfaces that set it; socketcan takes it from ip link)",
       lo=10000, hi=1000000),
    _p("vehicle_namespace", "", "-", "namespace of the shared topics wheel_speed (one JointState, every axle's "
       "joint), vehicle_velocity, vehicle_acceleration, desired_slip ('' = the gateway's own)"),
    _p("axles.joints", ("axle_1",), "-", "JointState names of the driven axles, one controller each",
       variable_length=True),
    _p("axles.namespaces", ("",), "-", "namespace of each axle's motor_current and torque_command, under "
       "vehicle_namespace (launch/axles.launch.py: axle_1, axle_2, ...); distinct when there are several",
       variable_length=True),
    _p("axles.dbc_index", (1,), "-", "which DBC axle ({n} in the map) each joint is", lo=1, hi=64,
       variable_length=True),
    _p("map.wheel_speed_rad_s", "Axle{n}_Feedback.WheelSpeed", "-", "DBC Message.Signal of wheel_speed [rad/s]"),
    _p("map.motor_current_q_a", "Axle{n}_Feedback.CurrentQ", "-", "signal of motor_current y = i_q [A]"),
    _p("map.motor_current_d_a", "Axle{n}_Status.CurrentD", "-", "signal of motor_current x = i_d [A] "
       "('' = 0; from another frame than i_q: its latest valid value)"),
    _p("map.drive_status", "Axle{n}_Status.DriveStatus", "-", "drive state (reported in /diagnostics; '' = none)"),
    _p("map.motor_torque_nm", "", "-", "signal of the drive's reported motor torque T_N at the wheel [N m], in the "
       "wheel speed's frame (wheel_speed_effort: signal; '' = the drive reports none, the shipped DBC)"),
    _p("map.torque_command_nm", "Axle{n}_Command.TorqueCommand", "-", "signal the torque_command effort [N m] goes to"),
    _p("map.vehicle_velocity_m_s", "VehicleReference.VehicleSpeed", "-", "signal of vehicle_velocity [m/s]"),
    _p("map.vehicle_acceleration_m_s2", "VehicleReference.VehicleAccel", "-",
       "signal of vehicle_acceleration [m/s^2] ('' = not published)"),
    _p("map.desired_slip", "SlipSetpoint.DesiredSlip", "-", "signal of desired_slip x = s_d ('' = not published: "
       "the controller uses its s_d parameter)"),
    _p("map.desired_slip_rate_1_s", "SlipSetpoint.DesiredSlipRate", "-", "signal of desired_slip y = ds_d/dt [1/s]"),
    _p("map.bus_time_us", "Sync.BusTime", "-", "signal of the sender's clock [us] (stamp_source sync/bus_time)"),
    _p("e2e.alive_signal", "Alive", "-", "name of the 4-bit alive counter signal in every mapped frame"),
    _p("e2e.checksum_signal", "Checksum", "-", "name of the CRC-8 signal (last byte) in every mapped frame"),
    _p("e2e.checksum", "crc8_j1850", "-", "end-to-end check of received frames and protection of sent ones",
       choices=("crc8_j1850", "none")),
    _p("stamp_source", "sync", "-", "stamp of published samples: sync = receive time of the cycle's Sync frame, "
       "frame = each frame's receive time (both converted to the node clock), bus_time = the Sync frame's "
       "bus time (the sender's clock; simulators, HIL)", choices=("sync", "frame", "bus_time")),
    _p("publish_clock", False, "-", "publish /clock from the bus time (lockstep with a drive simulator; "
       "needs stamp_source bus_time)"),
    _p("command_rate_hz", 0.0, "Hz", "0: send a command frame per torque_command; > 0: send the latest "
       "cyclically at this rate", lo=0.0, hi=10000.0),
    _p("command_timeout_s", 0.05, "s", "cyclic sending stops when the latest torque_command is older than this "
       "(the drive's own watchdog then acts)", lo=0.0, lo_open=True, hi=10.0),
    _p("missing_after_cycles", 3.0, "-", "a mapped frame not seen for this many DBC cycle times is missing",
       lo=1.0, hi=1000.0),
    _p("reconnect.initial_s", 0.1, "s", "first reconnect delay after bus-off / an error frame (doubles)",
       lo=0.0, lo_open=True, hi=60.0),
    _p("reconnect.max_s", 5.0, "s", "longest reconnect delay", lo=0.0, lo_open=True, hi=600.0),
    _p("diagnostics_period_s", 1.0, "s", "period of the /diagnostics status", lo=0.01, hi=60.0),
    _p("sensor_qos_reliability", "reliable", "-", "QoS reliability of the published sensor topics",
       choices=("reliable", "best_effort")),
    _p("wheel_speed_effort", "none", "-", "wheel_speed's effort[i] = T_N,i [N m], for one controller serving "
       "several axles (joints: [...], torque_input: joint_effort): none = not filled (one controller per axle), "
       "motor_map = from each axle's i_q, i_d through motor.* (the controller's map), signal = "
       "map.motor_torque_nm", choices=("none", "motor_map", "signal")),
# the motor map (wheel_speed_effort: motor_map): the controller's own specs, so both read the same values
) + tuple(CONTROLLER_SPECS[name] for name in CONTROLLER_SPECS if name.startswith("motor."))

SPECS = {spec.name: spec for spec in CAN_GATEWAY_PARAMETERS}
PATTERN_FIELDS = tuple(s.name[len("map."):] for s in CAN_GATEWAY_PARAMETERS if s.name.startswith("map."))


def defaults() -> dict[str, Any]:
    return {spec.name: spec.default for spec in CAN_GATEWAY_PARAMETERS}


def _check(spec: ParamSpec, value: Any) -> str | None:
    """One value: the table's rule for numbers and choices; strings and lists of strings may be ''."""
    name = spec.name
    if spec.choices or isinstance(spec.default, (bool, int, float)) or name == "axles.dbc_index":
        return spec.validate(value)
    if isinstance(spec.default, tuple):  # lists of strings
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            return f"{name} must be a list of strings; got {value!r}"
    elif not isinstance(value, str):
        return f"{name} must be a string; got {value!r}"
    return None


def validate(values: dict[str, Any]) -> list[str]:
    reasons = validate_specs(SPECS, values, _check)
    merged = {**defaults(), **values}
    if merged["publish_clock"] and merged["stamp_source"] != "bus_time":
        reasons.append("publish_clock needs stamp_source bus_time")
    if merged["reconnect.initial_s"] > merged["reconnect.max_s"]:
        reasons.append("reconnect.initial_s must be <= reconnect.max_s")
    if merged["wheel_speed_effort"] == "signal" and not merged["map.motor_torque_nm"]:
        reasons.append("wheel_speed_effort signal needs map.motor_torque_nm (the drive's torque signal)")
    return reasons


def motor_map(values: dict[str, Any]):
    """The current-to-torque map of the gateway's motor.* values (the controller's map, one copy:
    :func:`railslip_control.runtime.parameters.current_map`)."""
    return current_map(values)


def load_gateway_params(path, node: str = CAN_GATEWAY_NODE) -> dict[str, Any]:
    """Read and validate the values a parameter file gives ``railslip_can_gateway`` (keys matched as
    rcl matches them: :mod:`railslip_msgs_py.contract.parameters`); full set returned."""
    from railslip_msgs_py.contract.parameters import read_params_files

    values = read_params_files(Path(path), node=node)
    reasons = validate(values)
    if reasons:
        raise ValueError(f"{path}: " + "; ".join(reasons))
    return {**defaults(), **values}


def patterns(values: dict[str, Any]) -> dict[str, str]:
    return {f: values[f"map.{f}"] for f in PATTERN_FIELDS}


def markdown_table() -> str:
    rows = ["| name | default | unit | range | meaning |", "|---|---|---|---|---|"]
    for s in CAN_GATEWAY_PARAMETERS:
        if s.choices:
            rng = "one of: " + ", ".join(s.choices)
        elif isinstance(s.default, (bool, str)) or (isinstance(s.default, tuple) and s.lo is None):
            rng = "any"
        else:
            lo = "" if s.lo is None else (f"> {s.lo:g}" if s.lo_open else f">= {s.lo:g}")
            hi = "" if s.hi is None else f"<= {s.hi:g}"
            rng = ", ".join(x for x in (lo, hi) if x) or "any"
        default = list(s.default) if isinstance(s.default, tuple) else s.default
        if isinstance(default, bool):
            default = str(default).lower()
        rows.append(f"| `{s.name}` | {default!s} | {s.unit} | {rng} | {s.description} |")
    return "\n".join(rows)


def params_file_text() -> str:
    """The shipped config/can/can_gateway.yaml: every parameter at its default, with its meaning."""
    lines = ["# The CAN gateway's parameters at their defaults (generated from",
             "# railslip_msgs_py/gateways/can_parameters.py; tests/contract/test_gateways_docs.py checks it).",
             "#   ros2 run railslip can_gateway --ros-args --params-file config/can/can_gateway.yaml",
             "/**:", "  ros__parameters:"]
    opened: list[str] = []
    for s in CAN_GATEWAY_PARAMETERS:
        value = s.default
        if isinstance(value, bool):
            text = str(value).lower()
        elif isinstance(value, tuple):
            text = "[" + ", ".join(f'"{v}"' if isinstance(v, str) else str(v) for v in value) + "]"
        elif isinstance(value, str):
            text = f'"{value}"'
        else:
            text = repr(value)
        unit = f" [{s.unit}]" if s.unit != "-" else ""
        *groups, leaf = s.name.split(".")
        for depth, group in enumerate(groups):  # nested groups, opened when they change
            if tuple(groups[:depth + 1]) != tuple(opened[:depth + 1]):
                lines.append("    " + "  " * depth + f"{group}:")
        opened = groups
        indent = "    " + "  " * len(groups)
        lines.append(f"{indent}# {s.description}{unit}")
        lines.append(f"{indent}{leaf}: {text}")
    return "\n".join(lines) + "\n"


__all__ = ["CAN_GATEWAY_NODE", "CAN_GATEWAY_PARAMETERS", "defaults", "flatten_params", "load_gateway_params",
           "markdown_table", "motor_map", "params_file_text", "patterns", "validate"]

if __name__ == "__main__":
    import sys

    print(params_file_text() if sys.argv[1:] == ["--params-file"] else markdown_table() + "\n", end="")
