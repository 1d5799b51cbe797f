# SPDX-License-Identifier: Apache-2.0
"""Topic names and the layouts of the named vectors: the part of the contract that needs no ROS
import, shared by the nodes, the controller core and the bag tools."""

WHEEL_SPEED = "wheel_speed"  # sensor_msgs/JointState, velocity [rad/s] per driven axle
VEHICLE_VELOCITY = "vehicle_velocity"  # geometry_msgs/TwistStamped, twist.linear.x [m/s]
VEHICLE_ACCELERATION = "vehicle_acceleration"  # geometry_msgs/AccelStamped, accel.linear.x [m/s^2]
MOTOR_CURRENT = "motor_current"  # geometry_msgs/Vector3Stamped, x = i_d [A], y = i_q [A]
DESIRED_SLIP = "desired_slip"  # geometry_msgs/Vector3Stamped, x = s_d [-], y = ds_d/dt [1/s]
DRIVE_STATE = "drive_state"  # sensor_msgs/JointState named vector, DRIVE_STATE_FIELDS: every input in one
TORQUE_COMMAND = "torque_command"  # sensor_msgs/JointState, effort [N m] per driven axle
TRACTION_DEMAND = "traction_demand"  # sensor_msgs/JointState, effort = the driver's torque demand [N m] per axle
CONTROLLER_STATE = "controller_state"  # sensor_msgs/JointState named vector, CONTROLLER_STATE_FIELDS
GROUND_TRUTH = "ground_truth"  # sensor_msgs/JointState named vector, GROUND_TRUTH_FIELDS
CLOCK = "/clock"  # rosgraph_msgs/Clock (simulator, lockstep and real time)
DIAGNOSTICS = "/diagnostics"  # diagnostic_msgs/DiagnosticArray
# every topic above (the recorder's defaults and security/policy.xml are checked against it)
TOPICS = (WHEEL_SPEED, VEHICLE_VELOCITY, VEHICLE_ACCELERATION, MOTOR_CURRENT, DESIRED_SLIP, DRIVE_STATE,
          TORQUE_COMMAND, TRACTION_DEMAND, CONTROLLER_STATE, GROUND_TRUTH, CLOCK, DIAGNOSTICS)
# the ROS type of every topic above, as a bag names it (pkg/msg/Type)
TOPIC_TYPES = {
    WHEEL_SPEED: "sensor_msgs/msg/JointState", VEHICLE_VELOCITY: "geometry_msgs/msg/TwistStamped",
    VEHICLE_ACCELERATION: "geometry_msgs/msg/AccelStamped", MOTOR_CURRENT: "geometry_msgs/msg/Vector3Stamped",
    DESIRED_SLIP: "geometry_msgs/msg/Vector3Stamped", DRIVE_STATE: "sensor_msgs/msg/JointState",
    TORQUE_COMMAND: "sensor_msgs/msg/JointState", TRACTION_DEMAND: "sensor_msgs/msg/JointState",
    CONTROLLER_STATE: "sensor_msgs/msg/JointState", GROUND_TRUTH: "sensor_msgs/msg/JointState",
    CLOCK: "rosgraph_msgs/msg/Clock", DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
}

DEFAULT_AXLE = "axle_1"
BASE_FRAME = "base_link"

CONTROLLER_STATE_FIELDS = (
    "slip", "desired_slip", "tracking_error", "t_nd_nm", "torque_error_nm", "filter_state_nm",
    "c_mu", "c_f1", "c_f2", "a_1", "a_2", "torque_nm", "torque_command_nm", "status_code",
    # the estimation stage (railslip_control.estimation.kalman): what the law was handed
    "est_wheel_speed_rad_s", "est_velocity_m_s", "est_accel_m_s2", "est_slip", "est_slip_rate_1_s",
    "est_adhesion_force_n", "est_status",
    # the re-adhesion supervisor (railslip_control.supervision.readhesion): s_d as requested (desired_slip
    # is what the law tracked), its state (0 off, 1 normal, 2 recovering, 3 holding, 4 ramping, 5 seeking:
    # readhesion.STATE_CODES), trips
    "requested_slip", "supervisor_state", "supervisor_trips",
)
GROUND_TRUTH_FIELDS = (
    "slip", "mu", "adhesion_force_n", "available_force_n", "normal_force_n", "velocity_m_s",
    "wheel_speed_rad_s", "torque_nm", "distance_m",
)
VEHICLE_FIELDS = ("velocity_m_s", "distance_m")  # one value per vehicle; the others are per axle


def joint_fields(fields: tuple[str, ...], joints: tuple[str, ...], shared: tuple[str, ...] = ()) -> tuple[str, ...]:
    """A named vector's names for several joints: ``<joint>/<field>`` per joint for each per-axle
    field (``shared`` ones once, unprefixed); one joint: ``fields`` unchanged (the single-axle layout)."""
    if len(joints) == 1:
        return tuple(fields)
    return tuple(name for f in fields for name in ((f,) if f in shared else (f"{j}/{f}" for j in joints)))
# drive_state: one stamped message per sample carrying every input of the separate topics above
# (name = entry names, position = values; an entry left out was not sampled this period). Entry ->
# the separate topic whose sample it stands for (the controller's bookkeeping, rejections and
# staleness use those topic names).
DRIVE_STATE_FIELDS = (
    "wheel_speed_rad_s", "velocity_m_s", "accel_m_s2", "current_d_a", "current_q_a",
    "desired_slip", "desired_slip_rate_1_s",
)
DRIVE_STATE_REQUIRED = ("wheel_speed_rad_s",)  # the trigger: a drive_state without it is a contract error
DRIVE_STATE_TOPIC_OF = {
    "wheel_speed_rad_s": WHEEL_SPEED, "velocity_m_s": VEHICLE_VELOCITY, "accel_m_s2": VEHICLE_ACCELERATION,
    "current_d_a": MOTOR_CURRENT, "current_q_a": MOTOR_CURRENT,
    "desired_slip": DESIRED_SLIP, "desired_slip_rate_1_s": DESIRED_SLIP,
}

# status_code in controller_state
STATUS_CODES = {"disabled": 0, "tracking": 1, "saturated": 2, "below_band": 3, "above_band": 4,
                "invalid_input": 5, "stale_input": 6, "watchdog": 7, "ramping": 8, "resync": 9}
