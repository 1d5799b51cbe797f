# SPDX-License-Identifier: Apache-2.0
"""The Fast DDS profile every railslip node points its RMW at (railslip_msgs_py/ros/qos.py):
shipped and well formed, and never in the way of a profile or an RMW the user chose."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from railslip_msgs_py.ros.qos import shipped_dds_profile, use_shipped_dds_profile

NS = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"


def test_the_shipped_profile_sets_a_100_ms_heartbeat_on_every_writer_and_no_qos():
    root = ET.parse(shipped_dds_profile()).getroot()
    writers = root.findall(f"{NS}profiles/{NS}data_writer")
    assert [w.get("is_default_profile") for w in writers] == ["true"]
    period = writers[0].find(f"{NS}times/{NS}heartbeatPeriod")
    assert (int(period.find(f"{NS}sec").text), int(period.find(f"{NS}nanosec").text)) == (0, 100_000_000)
    assert writers[0].find(f"{NS}qos") is None  # the QoS of every topic stays the node's


@pytest.mark.parametrize("rmw", ["", "rmw_fastrtps_cpp", "rmw_fastrtps_dynamic_cpp"])
def test_fast_dds_gets_the_shipped_profile_when_none_is_named(rmw):
    env = {"RMW_IMPLEMENTATION": rmw} if rmw else {}
    assert use_shipped_dds_profile(env) == shipped_dds_profile()
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(shipped_dds_profile())


@pytest.mark.parametrize("env", [
    {"FASTRTPS_DEFAULT_PROFILES_FILE": "/etc/mine.xml"},
    {"FASTDDS_DEFAULT_PROFILES_FILE": "/etc/mine.xml"},
    {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"},
    {"RMW_IMPLEMENTATION": "rmw_zenoh_cpp"},
])
def test_a_profile_or_rmw_the_user_chose_is_left_alone(env):
    before = dict(env)
    assert use_shipped_dds_profile(env) is None
    assert env == before
