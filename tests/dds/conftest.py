# SPDX-License-Identifier: Apache-2.0
"""The DDS tier's own processes (this one, and what it starts: tests/dds/fault_gateway.py, the
harness's publishers) use the Fast DDS defaults every railslip node uses
(railslip_msgs_py/ros/qos.py, use_shipped_dds_profile), set before any participant exists."""

from railslip_msgs_py.ros.qos import use_shipped_dds_profile

use_shipped_dds_profile()
