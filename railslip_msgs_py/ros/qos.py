# SPDX-License-Identifier: Apache-2.0
"""The QoS of the contract's control-loop topics (the one part of the contract that needs rclpy), and
the one Fast DDS default railslip's nodes change (:func:`use_shipped_dds_profile`)."""

from __future__ import annotations

import os
from pathlib import Path

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# -- QoS --------------------------------------------------------------------------------------
CONTROL_DEPTH = 10
# torque_command keeps a deep history on the controller's writer and on the lockstep simulator's
# reader: while a reader is stalled (a loaded machine stops processes for 0.1-0.6 s) the
# controller's watchdog publishes a ramp every 10 ms; with KEEP_LAST 10 those overwrote the answer
# to the sample in flight before the stalled reader took it, and lockstep deadlocked or diverged.
# 1000 = 10 s of ramps. Depth is not part of QoS matching: a gateway may subscribe with any depth.
COMMAND_DEPTH = 1000
# ground_truth and controller_state (what an evaluator or recorder judges a run by) keep the same
# deep writer history: an evaluator that is stalled for up to a second (the DDS tests' own process,
# when the nodes run under SCHED_FIFO) then still gets every sample instead of losing the ones
# its KEEP_LAST 10 writer overwrote meanwhile
OUTPUT_DEPTH = 1000


def control_qos(reliability: str = "reliable", depth: int = CONTROL_DEPTH) -> QoSProfile:
    """QoS of every control-loop topic: KEEP_LAST 10, VOLATILE, RELIABLE (default) or
    BEST_EFFORT. A RELIABLE subscription does not match a BEST_EFFORT publisher: a gateway that
    publishes best effort must have the controller started with sensor_qos_reliability:=best_effort."""
    if reliability not in ("reliable", "best_effort"):
        raise ValueError(f"reliability must be 'reliable' or 'best_effort', got {reliability!r}")
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth, durability=DurabilityPolicy.VOLATILE,
        reliability=ReliabilityPolicy.RELIABLE if reliability == "reliable" else ReliabilityPolicy.BEST_EFFORT)


def command_qos() -> QoSProfile:
    """torque_command: the control QoS with a history of COMMAND_DEPTH (see there)."""
    return control_qos(depth=COMMAND_DEPTH)


def sample_qos(reliability: str = "reliable") -> QoSProfile:
    """What a plant, the simulator or a gateway publishes the loop's samples with (wheel_speed,
    vehicle_velocity, ..., drive_state, /clock): the control QoS with a writer history of
    OUTPUT_DEPTH. The controller paces lockstep, not a recorder: a recorder stalled for more than
    10 samples lost the oldest from a history of 10 (15 of 2 000 wheel_speed samples under a CPU hog
    at load 9), and a reader's KEEP_ALL cannot bring back what the writer has dropped. Readers keep
    their own depth (the controller's is 10)."""
    return control_qos(reliability, depth=OUTPUT_DEPTH)


def output_qos() -> QoSProfile:
    """ground_truth, controller_state: the control QoS with a history of OUTPUT_DEPTH (see there)."""
    return control_qos(depth=OUTPUT_DEPTH)


# -- the RMW's own defaults ----------------------------------------------------------------------
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def shipped_dds_profile() -> Path:
    """config/dds/fastdds_profiles.xml: a reliable writer's heartbeat every 100 ms, not 3 s (the
    file says why)."""
    from railslip_control.paths import config_dir

    return config_dir() / "dds" / "fastdds_profiles.xml"


def use_shipped_dds_profile(env=None) -> Path | None:
    """Before ``rclpy.init``: point Fast DDS at :func:`shipped_dds_profile` unless the user named a
    profile file of their own (either variable) or chose another RMW (``RMW_IMPLEMENTATION`` not
    rmw_fastrtps_*). Returns the file now in use through ``env`` (default ``os.environ``), or None
    if it was left alone. A process's DDS participant reads the variable when it is created: a
    child process inherits it."""
    env = os.environ if env is None else env
    rmw = env.get("RMW_IMPLEMENTATION", "")
    if any(env.get(name) for name in PROFILE_VARIABLES) or (rmw and not rmw.startswith("rmw_fastrtps")):
        return None
    path = shipped_dds_profile()
    env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(path)
    return path
