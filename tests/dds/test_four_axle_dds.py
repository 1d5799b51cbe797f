# SPDX-License-Identifier: Apache-2.0
"""The four-axle locomotive in lockstep over DDS, in both node layouts (one controller serving four
axles; four controllers in their own namespaces): the slips and commands are the offline runner's."""

import math
import signal

import numpy as np
import pytest
from cases import CONFIG
from ros_harness import LISTEN, RosHarness, next_domain_id
from sensor_msgs.msg import JointState

from railslip_msgs_py.contract import messages as C
from railslip_msgs_py.ros.qos import control_qos

from railslip_sim.ros.four_axle_lockstep import JOINTS, run_layout
from railslip_sim.scenarios import four_axle as F

STEPS = 150


@pytest.fixture(scope="module")
def offline():
    from dataclasses import replace

    traces, _ = F.run_four_axle(replace(F.SCENARIOS["dry_full"], duration_s=STEPS * 1e-3))
    return traces


@pytest.mark.parametrize("layout", ["n_axle", "per_axle"])
def test_four_axle_lockstep_over_dds_equals_offline(tmp_path, offline, layout):
    data = run_layout(layout, "dry_full", STEPS, tmp_path / f"{layout}.npz", next_domain_id())
    np.testing.assert_allclose(data["slips"], offline["slip"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(data["commands"], offline["torque_command_nm"], rtol=0, atol=1e-9)
    assert np.all(np.isfinite(data["commands"]))


def test_n_axle_node_holds_the_bad_axle_alone_never_publishes_non_finite_and_leaves_with_zero(tmp_path):
    """The product's controller node with four joints over DDS: one torque_command with four
    joints per sample; a NaN wheel speed of axle_2 ramps axle_2 alone to 0 N m (status
    invalid_input in controller_state) while the others keep the driver's demand; every published
    effort is finite; SIGINT leaves with one 0 N m command for every joint. Judged by stamps; the
    wall-clock watchdog at its longest, 1 s (this machine stalls a process for up to 0.6 s under
    load, and a stall of the test's gateway beyond the timeout would rightly ramp every axle)."""
    ros = RosHarness(tmp_path)
    try:
        for sub in [s for s in ros.node.subscriptions if s.topic_name.endswith(C.TORQUE_COMMAND)]:
            ros.node.destroy_subscription(sub)  # the harness's reads axle_1 alone; a watchdog may send axle_2 alone
        joints = list(JOINTS)
        answers: dict[int, dict[str, float]] = {}
        states: dict[int, dict[str, float]] = {}
        messages = []
        ros.node.create_subscription(JointState, C.TORQUE_COMMAND, lambda m: (
            messages.append(m), answers.setdefault(C.stamp_ns(m), {}).update(C.torque_commands_from_msg(m))), LISTEN)
        ros.node.create_subscription(JointState, C.CONTROLLER_STATE, lambda m: states.__setitem__(
            C.stamp_ns(m), C.named_vector_from_msg(m)), LISTEN)
        demand_pub = ros.node.create_publisher(JointState, C.TRACTION_DEMAND, control_qos())
        ctl = ros.start("railslip_control.ros.controller_node", CONFIG / "four_axle" / "controller.yaml",
                        "start_enabled:=true", "torque_input:=joint_effort", "demand.enabled:=true",
                        "demand.source:=topic", f"joints:={joints}", "watchdog_timeout_s:=1.0",
                        "stamps.max_age_s:=60.0", "limits.torque_ramp_nm_s:=1000000.0")
        ros.spin_until(lambda: ros.wheel.get_subscription_count() > 0 and demand_pub.get_subscription_count() > 0
                       and ros.velocity.get_subscription_count() > 0
                       and ros.node.count_publishers(C.TORQUE_COMMAND) > 0, 30.0, "controller matched")
        demand = 10_000.0

        def sample(k, bad=()):
            t = ros.stamp(k * 1_000_000)
            ros.velocity.publish(C.vehicle_velocity_msg(t, 10.0))
            demand_pub.publish(C.traction_demand_msg(t, joints, [demand] * 4))
            speeds = [math.nan if j in bad else 17.6 for j in joints]
            ros.wheel.publish(C.wheel_speeds_msg(t, joints, speeds, [30_000.0] * 4))
            ros.spin_until(lambda: len(answers.get(t, ())) == 4, 10.0, f"the answer to sample {k}")
            return answers[t]

        k = 1
        while not all(v == demand for v in sample(k).values()):  # discovery of every endpoint, settling
            k += 1
            assert k < 2000, "the node never applied the demand"
        good = [sample(k + n) for n in range(1, 21)]
        assert all(row == dict.fromkeys(joints, demand) for row in good)
        k += 21
        held = [sample(k + n, bad=("axle_2",)) for n in range(30)]
        ramp = [row["axle_2"] for row in held]
        assert all(0.0 <= b <= a and a - b <= 1000.0 + 1e-6 for a, b in zip([demand] + ramp, ramp))
        assert ramp[-1] == 0.0
        assert all(row[j] == demand for row in held for j in ("axle_1", "axle_3", "axle_4"))
        last = ros.stamp((k + 29) * 1_000_000)
        ros.spin_until(lambda: last in states, 10.0, "controller_state of the last sample")
        assert states[last]["axle_2/status_code"] == C.STATUS_CODES["invalid_input"]
        assert states[last]["axle_1/status_code"] == C.STATUS_CODES["saturated"]
        assert all(math.isfinite(e) for m in messages for e in m.effort)
        n_before = len(messages)
        ctl.send_signal(signal.SIGINT)
        assert ctl.wait(timeout=20) == 0
        ros.spin_until(lambda: len(messages) > n_before and list(messages[-1].name) == joints
                       and list(messages[-1].effort) == [0.0] * 4, 10.0, "the last 0 N m on every joint")
    finally:
        ros.close()


def test_closed_loop_four_axle_main_job_over_dds_equals_offline(tmp_path):
    """The main job on the product's nodes: the simulator node with plant_type four_axle (one
    wheel_speed with four joints, the scenario's traction_demand) and the lifecycle controller
    serving the four joints; the slips, commands and demands it collects are the offline runner's,
    and it writes the traces, the plot and the figures. (The per_axle layout runs the same
    simulator code: every torque_command is merged by joint name.)"""
    from dataclasses import replace

    from railslip_sim.ros import four_axle_experiment as X

    scenario = tmp_path / "short.yaml"
    scenario.write_text("/**:\n  ros__parameters:\n    base_params_file: four_axle/dry_full.yaml\n"
                        "    duration_s: 0.2\n")
    import os

    os.environ["ROS_DOMAIN_ID"] = str(next_domain_id())
    assert X.main(["--scenario", str(scenario), "--layout", "n_axle", "--out", str(tmp_path / "runs")]) == 0
    (run_dir,) = (tmp_path / "runs").iterdir()
    assert (run_dir / "four_axle_short over DDS (n_axle).png").stat().st_size > 10_000
    assert "axles_lost=0" in (run_dir / "figures.txt").read_text()
    data = np.load(run_dir / "traces.npz")
    offline, _ = F.run_four_axle(replace(F.SCENARIOS["dry_full"], duration_s=0.2))
    assert data["t_s"].size == offline["t_s"].size == 200
    np.testing.assert_allclose(data["slip"], offline["slip"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(data["torque_command_nm"], offline["torque_command_nm"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(data["demand_nm"], offline["demand_nm"], rtol=0, atol=1e-9)


def test_main_job_with_the_vehicle_stage_over_dds_equals_offline_through_the_wet_edge(tmp_path):
    """``--vehicle coordinated+lead_margin``: the N-axle node runs the vehicle-level control
    (``vehicle.control``) over its four cores; through the wet edge (1.7 s: axle 1 meets the patch
    at 1.31 s, axle 2 at 1.49 s) its commands and the slips are the offline runner's with the same
    preset, by stamp and count, and no axle is lost (with ``plain`` axle 1 is: the offline test)."""
    import os
    from dataclasses import replace

    from railslip_control.supervision.vehicle import VEHICLE_CONTROLS
    from railslip_sim.ros import four_axle_experiment as X

    scenario = tmp_path / "edge.yaml"
    scenario.write_text("/**:\n  ros__parameters:\n    base_params_file: four_axle/wet_patch.yaml\n"
                        "    duration_s: 1.7\n")
    os.environ["ROS_DOMAIN_ID"] = str(next_domain_id())
    preset = "coordinated+lead_margin"
    assert X.main(["--scenario", str(scenario), "--vehicle", preset, "--out", str(tmp_path / "runs")]) == 0
    (run_dir,) = (tmp_path / "runs").iterdir()
    assert "axles_lost=0" in (run_dir / "figures.txt").read_text()
    data = np.load(run_dir / "traces.npz")
    offline, _ = F.run_four_axle(replace(F.SCENARIOS["wet_patch"], duration_s=1.7), vehicle=VEHICLE_CONTROLS[preset])
    assert data["t_s"].size == offline["t_s"].size == 1700
    np.testing.assert_allclose(data["slip"], offline["slip"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(data["torque_command_nm"], offline["torque_command_nm"], rtol=0, atol=1e-9)
    assert np.max(np.abs(data["slip"])) < F.LOST_SLIP
