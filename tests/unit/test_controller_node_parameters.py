# SPDX-License-Identifier: Apache-2.0
"""Live parameter updates the controller node itself reads (not its cores): an accepted update is in
force from then on. Before, state_publish_every was read once at start, so an accepted live update
(10 -> 1 for a recording that needs the state of every step) changed nothing."""

from __future__ import annotations

import os
import random
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

REPO = Path(__file__).resolve().parents[2]

CHILD = """
import rclpy
from rclpy.parameter import Parameter
from railslip_control.ros.controller_node import ControllerNode
rclpy.init(args=["--ros-args", "-p", "autostart:=false", "-p", "hot_loop:=false", "-p", "state_publish_every:=10"])
node = ControllerNode()
before = node._state_every
ok = node.on_set_parameters([Parameter("state_publish_every", value=1)]).successful
refused = node.on_set_parameters([Parameter("state_publish_every", value=0)]).successful
print(before, ok, refused, node._state_every)
node.destroy_node()
rclpy.shutdown()
"""


def test_a_live_update_of_state_publish_every_is_in_force():
    first, last = (int(x) for x in os.environ.get("RAILSLIP_TEST_DOMAINS", "1-101").split("-"))
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_DOMAIN_ID=str(random.randint(first, last)))
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, timeout=120,
                         check=True)
    assert out.stdout.split()[-4:] == ["10", "True", "False", "1"], out.stdout + out.stderr


CHILD_SIM_TIME = """
import rclpy
from rclpy.parameter import Parameter
from railslip_control.ros.controller_node import ControllerNode
rclpy.init(args=["--ros-args", "-p", "autostart:=false", "-p", "hot_loop:=false"])
node = ControllerNode()
unconfigured = node.set_parameters([Parameter("use_sim_time", value=True)])[0]
sim = node.get_parameter("use_sim_time").value and node.get_clock().ros_time_is_active
node.trigger_configure()
configured = node.set_parameters([Parameter("use_sim_time", value=False)])[0]
print(unconfigured.successful, sim, node.lifecycle, configured.successful, node.get_parameter("use_sim_time").value)
print(configured.reason)
node.destroy_node()
rclpy.shutdown()
"""


def test_use_sim_time_is_set_before_configure_and_refused_with_its_reason_after():
    """rclpy's use_sim_time: before, the node refused it as an 'unknown parameter' in any state. Before
    configure it is taken (the node clock follows /clock); once configured it is refused, saying why."""
    first, last = (int(x) for x in os.environ.get("RAILSLIP_TEST_DOMAINS", "1-101").split("-"))
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_DOMAIN_ID=str(random.randint(first, last)))
    out = subprocess.run([sys.executable, "-c", CHILD_SIM_TIME], env=env, capture_output=True, text=True,
                         timeout=120, check=True)
    lines = out.stdout.strip().splitlines()
    assert lines[-2].split() == ["True", "True", "inactive", "False", "True"], out.stdout + out.stderr
    assert lines[-1].startswith("use_sim_time is fixed while the node is configured"), out.stdout
