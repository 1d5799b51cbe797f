# SPDX-License-Identifier: Apache-2.0
"""The railslip message contract over standard ROS 2 interfaces (common_interfaces only).

Everything a vehicle-bus gateway needs is here and in docs/contract.md: topic names (relative,
so a namespace or a remap places them), types, fields, units, signs; the QoS is in
railslip_msgs_py/ros/qos.py. The conversions are pure
functions on message objects and plain numbers; they hold no control logic.

Conventions
-----------
- Stamps: ``header.stamp`` is the time the sample was taken (sensor) or the time of the sample
  the command was computed from (command), in the node's ROS time (sim time under
  ``use_sim_time``). Integers of nanoseconds in code (``stamp_ns``).
- Signs: forward motion v > 0; wheel speed > 0 rolling forward; torque > 0 drives forward
  (traction forward, braking backward); slip s = (omega R - v)/v, > 0 in traction.
- Named vectors (drive state, controller state, ground truth): ``sensor_msgs/JointState`` with ``name`` the
  variable names in the fixed order given below and ``position`` their values (``velocity`` and
  ``effort`` empty). The names say the unit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from geometry_msgs.msg import AccelStamped, TwistStamped, Vector3Stamped
from sensor_msgs.msg import JointState

from railslip_msgs_py.contract.names import (  # noqa: F401  (re-exported: the contract's names)
    BASE_FRAME,
    CLOCK,
    CONTROLLER_STATE,
    CONTROLLER_STATE_FIELDS,
    DEFAULT_AXLE,
    DESIRED_SLIP,
    DIAGNOSTICS,
    DRIVE_STATE,
    DRIVE_STATE_FIELDS,
    DRIVE_STATE_REQUIRED,
    GROUND_TRUTH,
    GROUND_TRUTH_FIELDS,
    joint_fields,
    MOTOR_CURRENT,
    STATUS_CODES,
    TORQUE_COMMAND,
    TRACTION_DEMAND,
    VEHICLE_ACCELERATION,
    VEHICLE_FIELDS,
    VEHICLE_VELOCITY,
    WHEEL_SPEED,
)


# -- stamps -----------------------------------------------------------------------------------
def stamp_ns(msg) -> int:
    """header.stamp of a stamped message as integer nanoseconds."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def set_stamp(msg, t_ns: int, frame_id: str = BASE_FRAME):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(t_ns), 1_000_000_000)
    msg.header.frame_id = frame_id
    return msg


class ContractError(ValueError):
    """A message that does not follow the contract (missing joint, wrong array length...)."""


@dataclass(frozen=True)
class Sample:
    """One decoded input: value(s) and the stamp [ns]."""

    stamp_ns: int
    value: float
    extra: float = 0.0  # second field where the contract has one (i_d, ds_d/dt)


# -- conversions: wheel speed -----------------------------------------------------------------
def wheel_speed_msg(t_ns: int, speeds_rad_s: dict[str, float]) -> JointState:
    msg = set_stamp(JointState(), t_ns)
    msg.name = list(speeds_rad_s)
    msg.velocity = [float(v) for v in speeds_rad_s.values()]
    return msg


def wheel_speed_from_msg(msg: JointState, axle: str = DEFAULT_AXLE) -> Sample:
    """The driven axle's wheel speed [rad/s]; the joint is found by name."""
    return _joint_sample(msg, axle, "wheel_speed", "velocity")


def wheel_speed_effort_from_msg(msg: JointState, axle: str = DEFAULT_AXLE) -> Sample:
    """Sample(value = the axle's wheel speed [rad/s], extra = its motor torque T_N [N m] from
    ``effort``): the ``torque_input: joint_effort`` form, where the drive reports T_N per joint."""
    speed = _joint_sample(msg, axle, "wheel_speed", "velocity")
    return Sample(speed.stamp_ns, speed.value, _joint_sample(msg, axle, "wheel_speed", "effort").value)


def wheel_speeds_msg(t_ns: int, joints, speeds_rad_s, torques_nm=None) -> JointState:
    """wheel_speed for several joints: velocity[i] = omega_i [rad/s] and, when ``torques_nm`` is
    given, effort[i] = T_N,i [N m] (the joint_effort form)."""
    msg = set_stamp(JointState(), t_ns)
    msg.name = list(joints)
    msg.velocity = [float(v) for v in speeds_rad_s]
    if torques_nm is not None:
        msg.effort = [float(t) for t in torques_nm]
    return msg


def _joint_sample(msg: JointState, axle: str, topic: str, field: str) -> Sample:
    """The entry of ``msg.<field>`` for the joint named ``axle`` (a ContractError when there is none)."""
    try:
        index = list(msg.name).index(axle)
    except ValueError:
        raise ContractError(f"{topic} has no joint named {axle!r} (names: {list(msg.name)})") from None
    values = getattr(msg, field)
    if index >= len(values):
        raise ContractError(f"{topic}: {field} has {len(values)} entries, joint {axle!r} is #{index}")
    if len(values) != len(msg.name):  # sensor_msgs/JointState: every array as long as name, or empty
        raise ContractError(f"{topic}: {field} has {len(values)} entries for {len(msg.name)} names "
                            "(sensor_msgs/JointState: the same size as name, or empty)")
    return Sample(stamp_ns(msg), float(values[index]))


# -- vehicle velocity and acceleration --------------------------------------------------------
def vehicle_velocity_msg(t_ns: int, v_m_s: float) -> TwistStamped:
    msg = set_stamp(TwistStamped(), t_ns)
    msg.twist.linear.x = float(v_m_s)
    return msg


def vehicle_velocity_from_msg(msg: TwistStamped) -> Sample:
    return Sample(stamp_ns(msg), float(msg.twist.linear.x))


def vehicle_acceleration_msg(t_ns: int, a_m_s2: float) -> AccelStamped:
    msg = set_stamp(AccelStamped(), t_ns)
    msg.accel.linear.x = float(a_m_s2)
    return msg


def vehicle_acceleration_from_msg(msg: AccelStamped) -> Sample:
    return Sample(stamp_ns(msg), float(msg.accel.linear.x))


# -- motor current ----------------------------------------------------------------------------
def motor_current_msg(t_ns: int, i_q_a: float, i_d_a: float = 0.0) -> Vector3Stamped:
    """x = i_d [A] (d axis, flux-producing), y = i_q [A] (q axis, torque-producing), z = 0.
    A DC or generic drive puts its torque-producing (armature) current in y and 0 in x."""
    msg = set_stamp(Vector3Stamped(), t_ns)
    msg.vector.x, msg.vector.y, msg.vector.z = float(i_d_a), float(i_q_a), 0.0
    return msg


def motor_current_from_msg(msg: Vector3Stamped) -> Sample:
    """Sample(value = i_q [A], extra = i_d [A])."""
    return Sample(stamp_ns(msg), float(msg.vector.y), float(msg.vector.x))


# -- desired slip -----------------------------------------------------------------------------
def desired_slip_msg(t_ns: int, s_d: float, s_d_rate_1_s: float = 0.0) -> Vector3Stamped:
    msg = set_stamp(Vector3Stamped(), t_ns)
    msg.vector.x, msg.vector.y, msg.vector.z = float(s_d), float(s_d_rate_1_s), 0.0
    return msg


def desired_slip_from_msg(msg: Vector3Stamped) -> Sample:
    """Sample(value = s_d [-], extra = ds_d/dt [1/s])."""
    return Sample(stamp_ns(msg), float(msg.vector.x), float(msg.vector.y))


# -- torque command ---------------------------------------------------------------------------
def torque_command_msg(t_ns: int, torque_nm: float, axle: str = DEFAULT_AXLE) -> JointState:
    """effort = [T_z] in N m at the wheel for the named axle; position/velocity empty."""
    if not math.isfinite(torque_nm):
        raise ContractError(f"refusing to build a torque command from {torque_nm!r}")
    msg = set_stamp(JointState(), t_ns)
    msg.name = [axle]
    msg.effort = [float(torque_nm)]
    return msg


def torque_command_from_msg(msg: JointState, axle: str = DEFAULT_AXLE) -> Sample:
    return _joint_sample(msg, axle, "torque_command", "effort")


def torque_commands_msg(t_ns: int, joints, torques_nm) -> JointState:
    """torque_command for several joints: effort[i] = T_z of ``joints[i]`` [N m]; refuses non-finite."""
    efforts = [float(t) for t in torques_nm]
    if not all(math.isfinite(t) for t in efforts):
        raise ContractError(f"refusing to build a torque command from {efforts!r}")
    msg = set_stamp(JointState(), t_ns)
    msg.name = list(joints)
    msg.effort = efforts
    return msg


def torque_commands_from_msg(msg: JointState) -> dict[str, float]:
    """{joint: T_z [N m]} of a torque_command with any number of joints."""
    if len(msg.effort) != len(msg.name):
        raise ContractError(f"torque_command: {len(msg.name)} names but {len(msg.effort)} efforts")
    return dict(zip(msg.name, (float(t) for t in msg.effort)))


def merge_answers(answers: dict[str, float], row: dict[str, float]) -> dict[str, float]:
    """Add one torque_command's joints to the answers to one sample (lockstep, several joints):
    the first command of a joint stamped with the sample is its answer. A controller that has
    answered and waits for the other joints' controllers sends its (frozen-clock) watchdog ramps
    with the stamp of its last answered sample, i.e. this one; they must not replace the answer."""
    for joint, torque in row.items():
        answers.setdefault(joint, torque)
    return answers


# -- the controller's /diagnostics -----------------------------------------------------------
OUTPUT_READER_KEYS = {"torque_command_readers": TORQUE_COMMAND, "controller_state_readers": CONTROLLER_STATE}


def output_readers(msg) -> dict[str, dict[str, int]]:
    """{joint: {topic: readers}} from a controller's DiagnosticArray: how many readers the node's
    torque_command and controller_state writers have matched (a writer delivers only to a reader it
    has matched; a reader may know the writer before). Statuses of other nodes are left out."""
    out: dict[str, dict[str, int]] = {}
    for status in msg.status:
        counts = {OUTPUT_READER_KEYS[kv.key]: int(kv.value) for kv in status.values if kv.key in OUTPUT_READER_KEYS}
        if status.name.startswith("railslip_controller") and counts:
            out[status.hardware_id] = counts
    return out


# -- the driver's demand ----------------------------------------------------------------------
def traction_demand_msg(t_ns: int, joints, torques_nm) -> JointState:
    """traction_demand: effort[i] = the driver's torque demand D for ``joints[i]`` [N m] at the
    wheel, signed as the torque (braking < 0)."""
    msg = set_stamp(JointState(), t_ns)
    msg.name = list(joints)
    msg.effort = [float(t) for t in torques_nm]
    return msg


def traction_demand_from_msg(msg: JointState, axle: str = DEFAULT_AXLE) -> Sample:
    """The demand D [N m] for the joint named ``axle``."""
    return _joint_sample(msg, axle, TRACTION_DEMAND, "effort")


def ground_truth_fields(joints) -> tuple[str, ...]:
    """ground_truth's names for ``joints``: GROUND_TRUTH_FIELDS for one (the single-axle layout),
    ``<joint>/<field>`` for the per-axle fields and velocity_m_s, distance_m once for several."""
    return joint_fields(GROUND_TRUTH_FIELDS, tuple(joints), VEHICLE_FIELDS)


# -- named vectors ----------------------------------------------------------------------------
def named_vector_msg(t_ns: int, fields: tuple[str, ...], values) -> JointState:
    msg = set_stamp(JointState(), t_ns)
    msg.name = list(fields)
    msg.position = [float(v) for v in values]
    return msg


def named_vector_from_msg(msg: JointState) -> dict[str, float]:
    if len(msg.name) != len(msg.position):
        raise ContractError(f"named vector: {len(msg.name)} names but {len(msg.position)} values")
    return dict(zip(msg.name, (float(v) for v in msg.position)))


def set_named_vector(msg: JointState, t_ns: int, values) -> JointState:
    """Refill a named vector built by :func:`named_vector_msg` (same names) for a new stamp: the
    hot path reuses one message instead of building one per step."""
    set_stamp(msg, t_ns)
    msg.position = values if isinstance(values, list) else [float(v) for v in values]
    return msg


def set_torque_command(msg: JointState, t_ns: int, torque_nm: float) -> JointState:
    """Refill a message built by :func:`torque_command_msg` (same axle) for a new stamp."""
    if not math.isfinite(torque_nm):
        raise ContractError(f"refusing to build a torque command from {torque_nm!r}")
    set_stamp(msg, t_ns)
    msg.effort = [float(torque_nm)]
    return msg


# -- drive state: every input in one message --------------------------------------------------
def drive_state_msg(t_ns: int, wheel_speed_rad_s: float, velocity_m_s: float | None = None,
                    accel_m_s2: float | None = None, current_q_a: float | None = None,
                    current_d_a: float | None = None, desired_slip: float | None = None,
                    desired_slip_rate_1_s: float | None = None) -> JointState:
    """One sample of every input: ``name`` = the entries given (None = not sampled this period,
    left out), ``position`` = their values in DRIVE_STATE_FIELDS order. A current given as i_q
    alone has i_d = 0; a desired slip alone has rate 0."""
    if current_q_a is not None and current_d_a is None:
        current_d_a = 0.0
    if desired_slip is not None and desired_slip_rate_1_s is None:
        desired_slip_rate_1_s = 0.0
    given = {"wheel_speed_rad_s": wheel_speed_rad_s, "velocity_m_s": velocity_m_s, "accel_m_s2": accel_m_s2,
             "current_d_a": current_d_a, "current_q_a": current_q_a, "desired_slip": desired_slip,
             "desired_slip_rate_1_s": desired_slip_rate_1_s}
    names = [f for f in DRIVE_STATE_FIELDS if given[f] is not None]
    return named_vector_msg(t_ns, tuple(names), [given[f] for f in names])


class DriveStateEncoder:
    """:func:`drive_state_msg` for a publisher that sends one sample a period: the message of the
    previous call is refilled (stamp and values) while the same entries are given, instead of
    building a JointState and its list of names each period (a new message when the layout
    changes, e.g. a sensor sample dropped). The message returned is valid until the next call:
    publish it before calling again (rclpy's publish converts it at once)."""

    def __init__(self) -> None:
        self._msg: JointState | None = None
        self._given: tuple[bool, ...] = ()

    def __call__(self, t_ns: int, wheel_speed_rad_s: float, velocity_m_s: float | None = None,
                 accel_m_s2: float | None = None, current_q_a: float | None = None,
                 current_d_a: float | None = None, desired_slip: float | None = None,
                 desired_slip_rate_1_s: float | None = None) -> JointState:
        if current_q_a is not None and current_d_a is None:
            current_d_a = 0.0
        if desired_slip is not None and desired_slip_rate_1_s is None:
            desired_slip_rate_1_s = 0.0
        entries = (wheel_speed_rad_s, velocity_m_s, accel_m_s2, current_d_a, current_q_a, desired_slip,
                   desired_slip_rate_1_s)  # DRIVE_STATE_FIELDS order
        given = tuple(e is not None for e in entries)
        values = [float(e) for e in entries if e is not None]
        if given != self._given or self._msg is None:
            self._msg = named_vector_msg(t_ns, tuple(f for f, g in zip(DRIVE_STATE_FIELDS, given) if g), values)
            self._given = given
            return self._msg
        msg = self._msg
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(t_ns), 1_000_000_000)
        msg.position = values
        return msg


@dataclass(frozen=True)
class DriveState:
    """A decoded drive_state: the Samples it stands for (None where the entry was left out), each
    stamped with the message's stamp, in the shapes the separate topics decode to."""

    stamp_ns: int
    wheel_speed: Sample
    vehicle_velocity: Sample | None
    vehicle_acceleration: Sample | None
    motor_current: Sample | None  # value = i_q [A], extra = i_d [A]
    desired_slip: Sample | None  # value = s_d [-], extra = ds_d/dt [1/s]


class DriveStateDecoder:
    """drive_state -> :class:`DriveState`. Entries are found by name; the name -> index layout is
    worked out once per distinct ``name`` list (a gateway sends the same layout every period), not
    per message. Unknown names are a contract error (a typo must not silently drop an input)."""

    def __init__(self) -> None:
        self._names: list[str] | None = None
        self._index: tuple[int, ...] = ()

    def _layout(self, names: list[str]) -> tuple[int, ...]:
        unknown = [n for n in names if n not in DRIVE_STATE_FIELDS]
        if unknown:
            raise ContractError(f"drive_state: unknown entries {unknown} (known: {list(DRIVE_STATE_FIELDS)})")
        if len(set(names)) != len(names):
            raise ContractError(f"drive_state: repeated entries in {names}")
        missing = [n for n in DRIVE_STATE_REQUIRED if n not in names]
        if missing:
            raise ContractError(f"drive_state: no {missing[0]!r} entry (the sampling trigger)")
        if ("current_q_a" in names) != ("current_d_a" in names):
            raise ContractError("drive_state: current_d_a and current_q_a come together")
        if ("desired_slip" in names) != ("desired_slip_rate_1_s" in names):
            raise ContractError("drive_state: desired_slip and desired_slip_rate_1_s come together")
        return tuple(names.index(f) if f in names else -1 for f in DRIVE_STATE_FIELDS)

    def __call__(self, msg: JointState) -> DriveState:
        names = msg.name
        if names != self._names:
            self._index = self._layout(list(names))
            self._names = list(names)
        values = msg.position
        if len(values) != len(names):
            raise ContractError(f"drive_state: {len(names)} names but {len(values)} values")
        t = stamp_ns(msg)
        w, v, a, i_d, i_q, s_d, s_r = self._index

        def sample(i, j=-1):
            return None if i < 0 else Sample(t, float(values[i]), float(values[j]) if j >= 0 else 0.0)
        return DriveState(t, Sample(t, float(values[w])), sample(v), sample(a), sample(i_q, i_d), sample(s_d, s_r))
