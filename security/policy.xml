<?xml version="1.0" encoding="UTF-8"?>
<!-- SPDX-License-Identifier: Apache-2.0
     SROS2 access-control policy for railslip (sros2 policy format 0.2.0). UNTESTED here: the
     Fast DDS in the PyPI wheels is built without the DDS security plugins; docs/security.md has
     the commands for a full ROS 2 Jazzy install.

     The rule that matters: only the controller's enclave may publish torque_command and serve
     the controller's parameter, lifecycle and enable services. Generated DDS permissions deny
     whatever is not allowed; the explicit DENY rules below also make that rule visible and
     survive a copy-paste ALLOW elsewhere (DDS evaluates deny rules first).
     Topic and service names are relative to the profile's namespace (ns="/"); for one
     controller per axle (launch/axles.launch.py) copy the controller profile once per
     namespace (ns="/axle_1", ...). -->
<policy version="0.2.0">
  <enclaves>
    <enclave path="/railslip/controller">
      <profiles>
        <profile ns="/" node="railslip_controller">
          <topics publish="ALLOW">
            <topic>torque_command</topic>
            <topic>controller_state</topic>
            <topic>/diagnostics</topic>
            <topic>rosout</topic>
            <topic>/parameter_events</topic>
            <topic>~/transition_event</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>wheel_speed</topic>
            <topic>vehicle_velocity</topic>
            <topic>vehicle_acceleration</topic>
            <topic>motor_current</topic>
            <topic>desired_slip</topic>
            <topic>drive_state</topic>
            <topic>traction_demand</topic>
            <topic>/clock</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
            <service>~/enable</service>
            <service>~/change_state</service>
            <service>~/get_state</service>
            <service>~/get_available_states</service>
            <service>~/get_available_transitions</service>
            <service>~/get_transition_graph</service>
          </services>
        </profile>
      </profiles>
    </enclave>

    <!-- the plant side: the simulator, or on a vehicle the CAN gateway / ros2_control adapter -->
    <enclave path="/railslip/simulator">
      <profiles>
        <profile ns="/" node="railslip_simulator">
          <topics publish="ALLOW">
            <topic>wheel_speed</topic>
            <topic>vehicle_velocity</topic>
            <topic>vehicle_acceleration</topic>
            <topic>motor_current</topic>
            <topic>desired_slip</topic>
            <topic>drive_state</topic>
            <topic>traction_demand</topic>
            <topic>ground_truth</topic>
            <topic>/clock</topic>
            <topic>rosout</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>torque_command</topic>
          </topics>
          <topics publish="DENY">
            <topic>torque_command</topic>
          </topics>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/railslip/gateway">
      <profiles>
        <profile ns="/" node="railslip_can_gateway">
          <topics publish="ALLOW">
            <topic>wheel_speed</topic>
            <topic>vehicle_velocity</topic>
            <topic>vehicle_acceleration</topic>
            <topic>motor_current</topic>
            <topic>desired_slip</topic>
            <topic>/clock</topic>
            <topic>/diagnostics</topic>
            <topic>rosout</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>torque_command</topic>
          </topics>
          <topics publish="DENY">
            <topic>torque_command</topic>
          </topics>
        </profile>
        <profile ns="/" node="railslip_ros2_control_adapter">
          <topics publish="ALLOW">
            <topic>wheel_speed</topic>
            <topic>motor_current</topic>
            <topic>/diagnostics</topic>
            <topic>rosout</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>torque_command</topic>
          </topics>
          <topics publish="DENY">
            <topic>torque_command</topic>
          </topics>
        </profile>
      </profiles>
    </enclave>

    <!-- recording and replay: read everything, never command -->
    <enclave path="/railslip/recorder">
      <profiles>
        <profile ns="/" node="railslip_recorder">
          <topics subscribe="ALLOW">
            <topic>wheel_speed</topic>
            <topic>vehicle_velocity</topic>
            <topic>vehicle_acceleration</topic>
            <topic>motor_current</topic>
            <topic>desired_slip</topic>
            <topic>drive_state</topic>
            <topic>traction_demand</topic>
            <topic>torque_command</topic>
            <topic>controller_state</topic>
            <topic>ground_truth</topic>
            <topic>/clock</topic>
            <topic>/diagnostics</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>rosout</topic>
          </topics>
          <topics publish="DENY">
            <topic>torque_command</topic>
          </topics>
        </profile>
      </profiles>
    </enclave>

    <!-- an operator's tools (ros2 param, ros2 lifecycle, ros2 service call ~/enable): may call the
         controller's services, may not serve them and may not command torque -->
    <enclave path="/railslip/operator">
      <profiles>
        <profile ns="/" node="railslip_operator">
          <services request="ALLOW">
            <service>/railslip_controller/describe_parameters</service>
            <service>/railslip_controller/get_parameter_types</service>
            <service>/railslip_controller/get_parameters</service>
            <service>/railslip_controller/list_parameters</service>
            <service>/railslip_controller/set_parameters</service>
            <service>/railslip_controller/set_parameters_atomically</service>
            <service>/railslip_controller/enable</service>
            <service>/railslip_controller/change_state</service>
            <service>/railslip_controller/get_state</service>
          </services>
          <services reply="DENY">
            <service>/railslip_controller/describe_parameters</service>
            <service>/railslip_controller/get_parameter_types</service>
            <service>/railslip_controller/get_parameters</service>
            <service>/railslip_controller/list_parameters</service>
            <service>/railslip_controller/set_parameters</service>
            <service>/railslip_controller/set_parameters_atomically</service>
            <service>/railslip_controller/enable</service>
            <service>/railslip_controller/change_state</service>
            <service>/railslip_controller/get_state</service>
          </services>
          <topics publish="DENY">
            <topic>/torque_command</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>rosout</topic>
          </topics>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
