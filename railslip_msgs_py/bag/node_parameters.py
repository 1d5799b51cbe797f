# SPDX-License-Identifier: Apache-2.0
"""The parameter tables of the recorder and the player (docs/parameters.md shows them).

Pure (no rclpy), so that the docs and the tests read them without a ROS graph; the nodes
(:mod:`railslip_msgs_py.ros.recorder_node`, :mod:`railslip_msgs_py.ros.player_node`) declare,
validate and parse from them.
"""

from __future__ import annotations

from railslip_msgs_py.contract import names as N
from railslip_msgs_py.contract.parameters import ParamSpec, param

# every topic of the contract (names.TOPICS): a run's inputs in either form (the separate topics or
# drive_state), the driver's demand, the outputs, the plant's truth, so evaluate and rerun find them
DEFAULT_TOPICS = (N.WHEEL_SPEED, N.VEHICLE_VELOCITY, N.VEHICLE_ACCELERATION, N.MOTOR_CURRENT, N.DESIRED_SLIP,
                  N.DRIVE_STATE, N.TRACTION_DEMAND, N.TORQUE_COMMAND, N.CONTROLLER_STATE, N.GROUND_TRUTH,
                  N.CLOCK, N.DIAGNOSTICS)

# ROS parameters of ``ros2 run railslip recorder``
RECORDER_PARAMETERS: tuple[ParamSpec, ...] = (
    param("output", "", "-", "the bag folder (must not exist or be empty); empty: bag_<local time> in the "
          "working directory", read_only=True),
    param("topics", DEFAULT_TOPICS, "-", "topics to record (relative names are in the node's namespace)",
          read_only=True, variable_length=True, element_type=str),
    param("chunk_size_bytes", 64 * 1024, "B", "MCAP chunk size: a killed recorder loses at most the open chunk",
          lo=1024, hi=2**30, read_only=True),
)

# Command-line options of ``ros2 run railslip play BAG`` (``--rate``, ``--exclude``, ``--start-delay``,
# ``--wait-for``: the name with ``_`` as ``-`` and without a trailing ``_s``)
PLAYER_OPTIONS: tuple[ParamSpec, ...] = (
    param("rate", 1.0, "-", "playback speed factor (log-time differences are divided by it)",
          lo=0.0, lo_open=True, hi=1000.0),
    param("exclude", (), "-", "topics not to play (full or last name: torque_command)", variable_length=True,
          element_type=str),
    param("start_delay_s", 1.0, "s", "wait this long for discovery before the first message", lo=0.0, hi=3600.0),
    param("wait_for", (), "-", "topics that must have a subscriber before the first message",
          variable_length=True, element_type=str),
)


def option_flag(spec: ParamSpec) -> str:
    """``start_delay_s`` -> ``--start-delay``."""
    return "--" + spec.name.removesuffix("_s").replace("_", "-")
