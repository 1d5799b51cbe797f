# SPDX-License-Identifier: Apache-2.0
"""The ros2_control side, free of ROS: joint states -> the contract's wheel speed and motor
current, torque commands -> the effort vector of a forward command controller.

ros2_control's ``joint_state_broadcaster`` publishes ``/joint_states`` (sensor_msgs/JointState:
every joint's position [rad], velocity [rad/s] and effort [N m]); an effort
``forward_command_controller`` (``effort_controllers/JointGroupEffortController``) takes
``~/commands`` as std_msgs/Float64MultiArray with one effort per configured joint, in the order of
its ``joints`` parameter. The adapter (:mod:`railslip_msgs_py.ros.ros2_control_adapter`) joins the
two with these functions and its parameter table below.

One controller serving every joint (``joints: [...]``, ``torque_input: joint_effort``) takes each
joint's motor torque T_N,i from ``wheel_speed``'s effort: with ``wheel_speed_effort: joint_effort``
the adapter puts the joint's effort state interface there (T_N at the wheel [N m]) and, with one
namespace for every joint, forwards that controller's one ``torque_command`` of all joints.
"""

from __future__ import annotations

import math
from typing import Any

from railslip_control.runtime.parameters import SPECS as CONTROLLER_SPECS
from railslip_control.runtime.parameters import ParamSpec
from railslip_msgs_py.contract.parameters import validate as validate_specs

ADAPTER_NODE = "railslip_ros2_control_adapter"


class JointStateError(ValueError):
    """A /joint_states message the adapter cannot use; the message says why."""


def _p(name, default, unit, description, choices=(), variable_length=False):
    return ParamSpec(name, default, unit, description, None, None, False, True, tuple(choices), variable_length)


ADAPTER_PARAMETERS: tuple[ParamSpec, ...] = (
    _p("joints", ("axle_1",), "-", "the driven axles' joint names, in the order of the forward command "
       "controller's joints parameter", variable_length=True),
    _p("vehicle_namespace", "", "-", "namespace of the shared wheel_speed topic ('' = the adapter's own)"),
    _p("axles.namespaces", ("",), "-", "namespace of each axle's motor_current and torque_command under "
       "vehicle_namespace; one per joint, distinct when there are several", variable_length=True),
    _p("command_topic", "/effort_controller/commands", "-", "the forward command controller's ~/commands"),
    _p("joint_states_topic", "/joint_states", "-", "joint_state_broadcaster's topic"),
    _p("publish_motor_current", True, "-", "publish motor_current from the joint effort through the motor map "
       "(the controller's motor.* parameters): the current that gives that torque (for an axle alone in its "
       "namespace: motor_current carries one drive's current)"),
    _p("wheel_speed_effort", "none", "-", "wheel_speed's effort[i] = T_N,i [N m], for one controller serving "
       "several joints (torque_input: joint_effort): none = not filled, joint_effort = the joint's effort state "
       "interface", choices=("none", "joint_effort")),
) + tuple(CONTROLLER_SPECS[name] for name in CONTROLLER_SPECS if name.startswith("motor."))

SPECS = {s.name: s for s in ADAPTER_PARAMETERS}


def defaults() -> dict[str, Any]:
    return {s.name: s.default for s in ADAPTER_PARAMETERS}


def _check(spec: ParamSpec, value: Any) -> str | None:
    """One value: lists of strings must be non-empty (entries may be ''), strings may be ''."""
    name = spec.name
    if isinstance(spec.default, tuple) and all(isinstance(d, str) for d in spec.default):
        if not isinstance(value, (list, tuple)) or not value or not all(isinstance(v, str) for v in value):
            return f"{name} must be a non-empty list of strings; got {value!r}"
        return None
    if isinstance(spec.default, str) and not spec.choices:
        return None if isinstance(value, str) else f"{name} must be a string; got {value!r}"
    return spec.validate(value)


def validate(values: dict[str, Any]) -> list[str]:
    reasons = validate_specs(SPECS, values, _check)
    merged = {**defaults(), **values}
    joints, namespaces = list(merged["joints"]), list(merged["axles.namespaces"])
    if len(set(joints)) != len(joints):
        reasons.append(f"joints has duplicates: {joints}")
    if len(namespaces) != 1 and len(namespaces) != len(joints):
        reasons.append("axles.namespaces needs one entry per joint, or one for every joint")
    shared = len(joints) > 1 and len(set(namespaces)) != len(joints)
    if shared and merged["wheel_speed_effort"] == "none":
        reasons.append("joints sharing a namespace share one controller (joints: [...], torque_input: joint_effort), "
                       "which needs T_N,i in wheel_speed's effort: set wheel_speed_effort to joint_effort, or give "
                       "each joint its own axles.namespaces entry (one controller per axle)")
    return reasons


def namespaces_of(values: dict[str, Any]) -> list[str]:
    """Each joint's namespace: ``axles.namespaces`` with one entry per joint, or its one entry for all."""
    joints, namespaces = list(values["joints"]), list(values["axles.namespaces"])
    return namespaces * len(joints) if len(namespaces) == 1 else namespaces


def wheel_speeds(names, velocities, efforts, joints, need_effort: bool = False
                 ) -> tuple[dict[str, float], dict[str, float], dict[str, str]]:
    """The driven joints' (velocity [rad/s], effort [N m]) from a JointState's arrays, in the order
    of ``joints``, and the joints left out with the reason. A joint whose velocity (or, with
    ``need_effort``, effort) is not finite is left out, the others are kept: one axle's bad sensor
    holds that axle alone. JointStateError (nothing usable) if a joint is missing or the arrays do not
    fit the names, or ``need_effort`` and the message has no effort. Without ``need_effort`` an
    empty effort array gives no efforts (the hardware does not report them)."""
    index = {name: i for i, name in enumerate(names)}
    if need_effort and len(efforts) != len(names):
        raise JointStateError(f"joint_states has {len(efforts)} efforts for {len(names)} names: wheel_speed_effort "
                              "joint_effort needs each joint's effort state interface")
    speed, effort, left_out = {}, {}, {}
    for joint in joints:
        i = index.get(joint)
        if i is None:
            raise JointStateError(f"joint_states has no joint {joint!r} (names: {list(names)})")
        if i >= len(velocities):
            raise JointStateError(f"joint_states: velocity has {len(velocities)} entries, {joint!r} is #{i}")
        v = float(velocities[i])
        e = float(efforts[i]) if len(efforts) == len(names) else None
        if not math.isfinite(v):
            left_out[joint] = f"velocity of {joint!r} is {v!r}"
        elif e is not None and not math.isfinite(e):
            left_out[joint] = f"effort of {joint!r} is {e!r}"
        else:
            speed[joint] = v
            if e is not None:
                effort[joint] = e
    return speed, effort, left_out


class EffortVector:
    """The forward command controller's effort vector: the latest torque per joint, 0 N m for a
    joint that has had none; a non-finite torque is refused (ValueError) and changes nothing."""

    def __init__(self, joints) -> None:
        self.joints = list(joints)
        self.efforts = [0.0] * len(self.joints)

    def update(self, joint: str, torque_nm: float) -> list[float]:
        if not math.isfinite(torque_nm):
            raise ValueError(f"refusing a non-finite torque {torque_nm!r} for {joint!r}")
        self.efforts[self.joints.index(joint)] = float(torque_nm)
        return list(self.efforts)

    def update_many(self, torques_nm: dict[str, float]) -> tuple[list[float], list[str]]:
        """Several joints at once (one torque_command of several joints): the finite torques of
        this vector's joints are taken; returns the vector and the joints refused (non-finite)."""
        refused = []
        for joint, torque in torques_nm.items():
            if joint not in self.joints:
                continue  # another controller's joint
            if math.isfinite(torque):
                self.efforts[self.joints.index(joint)] = float(torque)
            else:
                refused.append(joint)
        return list(self.efforts), refused

    def zero(self) -> list[float]:
        self.efforts = [0.0] * len(self.joints)
        return list(self.efforts)
