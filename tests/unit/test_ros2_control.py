# SPDX-License-Identifier: Apache-2.0
"""The ros2_control adapter's pure part: its parameter rules and the joint-state mapping."""

from __future__ import annotations

import math

import pytest

from railslip_msgs_py.gateways import ros2_control as R

JOINTS = ["axle_1", "axle_2", "axle_3", "axle_4"]


def test_joints_sharing_a_namespace_need_the_effort_and_per_axle_wiring_is_unchanged():
    assert R.validate({"joints": JOINTS[:2], "axles.namespaces": JOINTS[:2]}) == []
    assert R.validate({}) == []  # the single-axle default
    reasons = R.validate({"joints": JOINTS, "axles.namespaces": [""]})
    assert len(reasons) == 1 and "set wheel_speed_effort to joint_effort" in reasons[0]
    assert R.validate({"joints": JOINTS, "axles.namespaces": [""], "wheel_speed_effort": "joint_effort"}) == []
    assert R.validate({"joints": JOINTS, "axles.namespaces": ["a", "b"], "wheel_speed_effort": "joint_effort"})
    assert R.validate({"wheel_speed_effort": "held"})
    assert R.namespaces_of({"joints": JOINTS, "axles.namespaces": [""]}) == [""] * 4


def test_a_bad_joint_is_left_out_alone_and_a_missing_effort_or_joint_gives_nothing():
    names, vel, eff = ["pivot"] + JOINTS, [0.0, 1.0, 2.0, math.nan, 4.0], [0.0, 10.0, math.inf, 30.0, 40.0]
    speed, effort, left_out = R.wheel_speeds(names, vel, eff, JOINTS, need_effort=True)
    assert speed == {"axle_1": 1.0, "axle_4": 4.0} and effort == {"axle_1": 10.0, "axle_4": 40.0}
    assert left_out == {"axle_2": "effort of 'axle_2' is inf", "axle_3": "velocity of 'axle_3' is nan"}
    with pytest.raises(R.JointStateError, match="effort state interface"):
        R.wheel_speeds(JOINTS, [1.0] * 4, [], JOINTS, need_effort=True)
    assert R.wheel_speeds(JOINTS, [1.0] * 4, [], JOINTS) == ({j: 1.0 for j in JOINTS}, {}, {})
    with pytest.raises(R.JointStateError, match="no joint 'axle_4'"):
        R.wheel_speeds(JOINTS[:3], [1.0] * 3, [1.0] * 3, JOINTS)
    vector = R.EffortVector(JOINTS)
    assert vector.update_many({"axle_2": 5.0, "axle_3": math.nan, "other": 9.0}) == ([0.0, 5.0, 0.0, 0.0], ["axle_3"])
