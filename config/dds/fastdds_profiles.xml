<?xml version="1.0" encoding="UTF-8"?>
<!-- SPDX-License-Identifier: Apache-2.0
     railslip's Fast DDS defaults (rmw_fastrtps_cpp, the Jazzy default RMW), used by every railslip
     node unless FASTRTPS_DEFAULT_PROFILES_FILE or FASTDDS_DEFAULT_PROFILES_FILE names another file
     (railslip_msgs_py/ros/qos.py, use_shipped_dds_profile; docs/contract.md, "QoS").

     One setting: a reliable writer's periodic heartbeat every 100 ms instead of Fast DDS's 3 s.
     A reader that was stopped (a recorder on a loaded machine) loses samples in the transport and
     asks for them again only when a heartbeat comes; with 3 s, a recorder stalled three times in a
     1 s run still waited for its gaps when the simulator exited, and 682 of 1 000
     vehicle_acceleration samples never reached the bag (tests/dds/test_bags.py,
     test_a_recorder_that_falls_behind_loses_nothing: 2 of 6 runs failed under a CPU hog, 0 of 6
     with this file). The ROS QoS of each topic (history, depth, reliability, durability) still
     comes from the node: this file sets no QoS policy. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="railslip_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
