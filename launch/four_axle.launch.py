# SPDX-License-Identifier: Apache-2.0
"""The four-axle locomotive's closed loop: ``ros2 launch railslip four_axle.launch.py``.

    ros2 launch railslip four_axle.launch.py layout:=n_axle \
        scenario_file:=.../four_axle/wet_patch.yaml params_file:=.../four_axle/controller.yaml \
        vehicle_control:=coordinated+lead_margin

The processes of ``ros2 run railslip closed_loop_four_axle`` (railslip_sim/ros/four_axle_experiment.py),
in lockstep on simulated time (docs/four_axle.md):

- the simulator on ``scenario_file`` (``plant_type: four_axle``): one ``wheel_speed`` JointState
  with the four joints (velocity = omega_i, effort = T_N,i), ``vehicle_velocity``,
  ``desired_slip``, the scenario's driver's demand on ``traction_demand``, /clock; it waits for
  every controller;
- ``layout:=n_axle`` (default): one lifecycle controller ``railslip_controller`` serving
  ``joints: [axle_1 .. axle_4]``, one torque_command with four joints per sample;
  ``layout:=per_axle``: four lifecycle controllers ``<namespace>/axle_<k>/railslip_controller``
  with one joint each, reading the vehicle's topics and answering on the vehicle's
  ``torque_command`` (``SHARED_TOPICS`` remapped to ``<namespace>/``).

``vehicle_control`` sets the controller's ``vehicle.control`` (default ``plain``: per-axle laws under
the demand rule; ``coordinated+lead_margin`` is the vehicle-level control that keeps every axle on
the wet patch, docs/four_axle.md); it spans the joints of one node, so it needs ``layout:=n_axle``.

Every controller runs ``torque_input: joint_effort``, ``demand.enabled``, ``demand.source: topic``,
``use_sim_time``; its own ``autostart`` is false and launch requests ``configure`` and, once
``inactive``, ``activate``.

Checked by parsing in tests/packaging (``launch`` is not installable here; see docs/launch.md).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.events import matches_action
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import LifecycleNode, Node
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState
from launch_ros.substitutions import FindPackageShare
from lifecycle_msgs.msg import Transition

JOINTS = ("axle_1", "axle_2", "axle_3", "axle_4")
SHARED_TOPICS = ("wheel_speed", "vehicle_velocity", "vehicle_acceleration", "desired_slip", "traction_demand",
                 "torque_command")


def _nodes(context):
    layout = LaunchConfiguration("layout").perform(context)
    if layout not in ("n_axle", "per_axle"):
        raise ValueError(f"layout must be n_axle or per_axle, got {layout!r}")
    vehicle_control = LaunchConfiguration("vehicle_control").perform(context)
    if vehicle_control != "plain" and layout != "n_axle":
        raise ValueError(f"vehicle_control:={vehicle_control} spans the joints of one node: it needs layout:=n_axle")
    base = LaunchConfiguration("namespace").perform(context).strip("/")
    vehicle = f"/{base}" if base else ""
    groups = [list(JOINTS)] if layout == "n_axle" else [[joint] for joint in JOINTS]
    actions = []
    for joints in groups:
        node = LifecycleNode(
            package="railslip", executable="controller", name="railslip_controller",
            namespace=vehicle if layout == "n_axle" else f"{vehicle}/{joints[0]}",
            parameters=[LaunchConfiguration("params_file").perform(context),
                        {"joints": joints, "torque_input": "joint_effort", "demand.enabled": True,
                         "demand.source": "topic", "vehicle.control": vehicle_control, "start_enabled": True, "use_sim_time": True,
                         "autostart": False}],  # launch drives the lifecycle
            remappings=[] if layout == "n_axle" else [(t, f"{vehicle}/{t}") for t in SHARED_TOPICS],
            output="screen")
        actions += [
            RegisterEventHandler(OnStateTransition(
                target_lifecycle_node=node, start_state="configuring", goal_state="inactive",
                entities=[EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(node),
                                                      transition_id=Transition.TRANSITION_ACTIVATE))])),
            node,
            EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(node),
                                        transition_id=Transition.TRANSITION_CONFIGURE)),
        ]
    readers = len(groups)
    actions.append(Node(
        package="railslip", executable="simulator", name="railslip_simulator", namespace=vehicle,
        parameters=[LaunchConfiguration("scenario_file").perform(context),
                    {"mode": "lockstep", "wait_for_subscribers": readers, "wait_for_clock_subscribers": readers}],
        output="screen"))
    return actions


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        DeclareLaunchArgument("layout", default_value="n_axle",
                              description="n_axle: one controller for the four joints; per_axle: one per axle"),
        DeclareLaunchArgument("namespace", default_value="", description="namespace of the vehicle"),
        DeclareLaunchArgument("vehicle_control", default_value="plain",
                              description="vehicle.control of the controller: plain, coordinated, "
                                          "coordinated+lead_margin, ... (n_axle only)"),
        DeclareLaunchArgument(
            "params_file",
            default_value=PathJoinSubstitution([FindPackageShare("railslip"), "config", "four_axle", "controller.yaml"]),
            description="controller parameter file, shared by every axle"),
        DeclareLaunchArgument(
            "scenario_file",
            default_value=PathJoinSubstitution([FindPackageShare("railslip"), "config", "four_axle", "dry_full.yaml"]),
            description="four-axle scenario (simulator) parameter file"),
        OpaqueFunction(function=_nodes),
    ])
