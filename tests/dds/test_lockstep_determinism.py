# SPDX-License-Identifier: Apache-2.0
"""Lockstep over DDS is the offline loop, whatever the load: with the bundled drive_state topic,
while the node processes are stalled at random (SIGSTOP/SIGCONT 50-500 ms, as a loaded machine
stalls them), and with a desired-slip profile taken at the trigger's stamp in every step."""

import re

import numpy as np
import pytest
import yaml
from cases import CONFIG, run_case
from ros_harness import next_domain_id
from stalls import Staller

from railslip_sim.ros.dds_experiment import run_ros

DURATION_S = 1.0
STEPS = int(DURATION_S * 1000)


def scenario(tmp_path, **extra):
    doc = yaml.safe_load((CONFIG / "ep07_sec3.yaml").read_text())
    doc["/**"]["ros__parameters"].update(duration_s=DURATION_S, **extra)
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def assert_equals_offline(traces, **scenario_overrides):
    offline, _, _ = run_case("theorem3", scenario_overrides={"duration_s": DURATION_S, **scenario_overrides})
    assert traces["t_s"].size == offline["t_s"].size == STEPS
    np.testing.assert_allclose(traces["slip"], offline["slip"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(traces["torque_command_nm"], offline["torque_command_nm"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(traces["c_mu"], offline["c_mu"], rtol=0, atol=1e-9)


def hot_loop_taken(run_dir, node: str) -> int:
    """How many messages the node's hot loop took (its last log line; railslip_msgs_py/ros/hot_path.py)."""
    match = re.search(r"hot loop: (\d+) messages taken", (run_dir / f"{node}.log").read_text())
    return int(match.group(1)) if match else -1


@pytest.mark.parametrize("hot_loop", [True, False])
def test_lockstep_with_the_drive_state_topic_equals_offline(tmp_path, hot_loop):
    """On the hot loop (the default: both nodes wait on their 1 kHz subscription alone, the
    controller serves its services and watchdog between samples) and on rclpy's executor
    (``hot_loop: false``): every sample answered, the same traces as the offline loop. (Once the
    run waited for ever on sample 0: the simulator had started on the monitor's drive_state match
    alone; run_ros now counts the monitor, dds_experiment.py.)"""
    traces, _ = run_ros(scenario(tmp_path), CONFIG / "ep07_theorem3.yaml", tmp_path / "run", record=False,
                        inputs="drive_state", domain_id=next_domain_id(),
                        controller_overrides=(f"hot_loop:={str(hot_loop).lower()}",))
    assert_equals_offline(traces)
    # the simulator's hot loop took every answer (STEPS, and the watchdog's, if any); the
    # controller's took every drive_state (and the /clock samples), or none on the executor
    assert hot_loop_taken(tmp_path / "run", "simulator") >= STEPS
    taken = hot_loop_taken(tmp_path / "run", "controller")
    assert taken >= STEPS if hot_loop else taken == -1


def test_lockstep_equals_offline_while_the_nodes_are_stalled(tmp_path):
    """Before the sim-time watchdog, a stall over 0.1 s of either process made the wall-clock
    watchdog hold the law (command filter restarted): torque kN m apart from the offline loop.
    With it, the ramps it publishes while the simulator is stopped overwrote the answer in a
    KEEP_LAST 10 history (the simulator applied a ramp, or waited for ever): torque_command now
    has a deep history (railslip_msgs_py/ros/qos.py, COMMAND_DEPTH)."""
    staller = Staller(seed=12)
    try:
        traces, _ = run_ros(scenario(tmp_path), CONFIG / "ep07_theorem3.yaml", tmp_path / "run", record=False,
                            inputs="drive_state", domain_id=next_domain_id(), on_running=staller.start)
    finally:
        staller.stop()
    assert len(staller.stalls) >= 3, staller.stalls
    assert {name for name, _ in staller.stalls} == {"controller", "simulator"}
    assert max(seconds for _, seconds in staller.stalls) > 0.1  # longer than the watchdog timeout
    assert_equals_offline(traces)


def test_desired_slip_profile_is_used_at_the_triggers_stamp_in_every_step(tmp_path):
    """An optional desired_slip (require_desired_slip false, the s_d parameter as fallback) that
    comes with every sample on its own topic: every step uses the sample with the trigger's stamp,
    never the previous one (before the rule, 21-29 % of the steps did). In drive_state it comes in
    the trigger's own message."""
    profile = {"slip_profile_t_s": [0.0, 0.4, 0.7, 1.0], "slip_profile_s_d": [0.06, 0.1, 0.08, 0.12]}
    traces, _ = run_ros(scenario(tmp_path, **profile), CONFIG / "ep07_theorem3.yaml", tmp_path / "run",
                        record=False, inputs="separate", controller_overrides=("require_desired_slip:=false",),
                        domain_id=next_domain_id())
    assert traces["t_s"].size == STEPS
    # the profile as the simulator published it (s_d from desired_slip / drive_state, per stamp)
    used, published = traces["controller_s_d"], traces["s_d"]
    assert np.all(np.isfinite(published)) and np.ptp(published) > 0.05
    np.testing.assert_array_equal(used, published)
    assert_equals_offline(traces, **{k: tuple(v) for k, v in profile.items()})
