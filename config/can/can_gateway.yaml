# The CAN gateway's parameters at their defaults (generated from
# railslip_msgs_py/gateways/can_parameters.py; tests/contract/test_gateways_docs.py checks it).
#   ros2 run railslip can_gateway --ros-args --params-file config/can/can_gateway.yaml
/**:
  ros__parameters:
    # DBC file; a bare name is looked up in the package's config/can/
    dbc_file: "traction_drive.dbc"
    bus:
      # python-can interface: socketcan on a vehicle, virtual for tests
      interface: "virtual"
      # python-can channel (can0, vcan0; any name on the virtual bus)
      channel: "railslip"
      # nominal bitrate (interfaces that set it; socketcan takes it from ip link) [bit/s]
      bitrate: 500000
    # namespace of the shared topics wheel_speed (one JointState, every axle's joint), vehicle_velocity, vehicle_acceleration, desired_slip ('' = the gateway's own)
    vehicle_namespace: ""
    axles:
      # JointState names of the driven axles, one controller each
      joints: ["axle_1"]
      # namespace of each axle's motor_current and torque_command, under vehicle_namespace (launch/axles.launch.py: axle_1, axle_2, ...); distinct when there are several
      namespaces: [""]
      # which DBC axle ({n} in the map) each joint is
      dbc_index: [1]
    map:
      # DBC Message.Signal of wheel_speed [rad/s]
      wheel_speed_rad_s: "Axle{n}_Feedback.WheelSpeed"
      # signal of motor_current y = i_q [A]
      motor_current_q_a: "Axle{n}_Feedback.CurrentQ"
      # signal of motor_current x = i_d [A] ('' = 0; from another frame than i_q: its latest valid value)
      motor_current_d_a: "Axle{n}_Status.CurrentD"
      # drive state (reported in /diagnostics; '' = none)
      drive_status: "Axle{n}_Status.DriveStatus"
      # signal of the drive's reported motor torque T_N at the wheel [N m], in the wheel speed's frame (wheel_speed_effort: signal; '' = the drive reports none, the shipped DBC)
      motor_torque_nm: ""
      # signal the torque_command effort [N m] goes to
      torque_command_nm: "Axle{n}_Command.TorqueCommand"
      # signal of vehicle_velocity [m/s]
      vehicle_velocity_m_s: "VehicleReference.VehicleSpeed"
      # signal of vehicle_acceleration [m/s^2] ('' = not published)
      vehicle_acceleration_m_s2: "VehicleReference.VehicleAccel"
      # signal of desired_slip x = s_d ('' = not published: the controller uses its s_d parameter)
      desired_slip: "SlipSetpoint.DesiredSlip"
      # signal of desired_slip y = ds_d/dt [1/s]
      desired_slip_rate_1_s: "SlipSetpoint.DesiredSlipRate"
      # signal of the sender's clock [us] (stamp_source sync/bus_time)
      bus_time_us: "Sync.BusTime"
    e2e:
      # name of the 4-bit alive counter signal in every mapped frame
      alive_signal: "Alive"
      # name of the CRC-8 signal (last byte) in every mapped frame
      checksum_signal: "Checksum"
      # end-to-end check of received frames and protection of sent ones
      checksum: "crc8_j1850"
    # stamp of published samples: sync = receive time of the cycle's Sync frame, frame = each frame's receive time (both converted to the node clock), bus_time = the Sync frame's bus time (the sender's clock; simulators, HIL)
    stamp_source: "sync"
    # publish /clock from the bus time (lockstep with a drive simulator; needs stamp_source bus_time)
    publish_clock: false
    # 0: send a command frame per torque_command; > 0: send the latest cyclically at this rate [Hz]
    command_rate_hz: 0.0
    # cyclic sending stops when the latest torque_command is older than this (the drive's own watchdog then acts) [s]
    command_timeout_s: 0.05
    # a mapped frame not seen for this many DBC cycle times is missing
    missing_after_cycles: 3.0
    reconnect:
      # first reconnect delay after bus-off / an error frame (doubles) [s]
      initial_s: 0.1
      # longest reconnect delay [s]
      max_s: 5.0
    # period of the /diagnostics status [s]
    diagnostics_period_s: 1.0
    # QoS reliability of the published sensor topics
    sensor_qos_reliability: "reliable"
    # wheel_speed's effort[i] = T_N,i [N m], for one controller serving several axles (joints: [...], torque_input: joint_effort): none = not filled (one controller per axle), motor_map = from each axle's i_q, i_d through motor.* (the controller's map), signal = map.motor_torque_nm
    wheel_speed_effort: "none"
    motor:
      # current-to-torque map (linear: DC/k_t, pmsm: dq torque)
      type: "linear"
      # k_t at the motor shaft (linear) [N m/A]
      torque_constant_nm_a: 12.0
      # p (pmsm)
      pole_pairs: 4
      # psi (pmsm) [Wb]
      flux_linkage_wb: 0.1
      # L_d (pmsm) [H]
      inductance_d_h: 0.001
      # L_q (pmsm) [H]
      inductance_q_h: 0.001
      # motor turns per wheel turn
      gear_ratio: 4.388888888888889
      # torque efficiency of the gear
      gear_efficiency: 1.0
