# SPDX-License-Identifier: Apache-2.0
"""Play a recorded bag into a ROS graph: ``ros2 run railslip play BAG [--rate 2.0] [--exclude ...]``.

Publishes every message of the bag (the recorded CDR bytes, unchanged) on its topic, at the
recorded pace (log-time differences divided by ``--rate``), with each topic's QoS taken from the
recorded offered_qos_profiles (reliability and durability; KEEP_LAST 100). Options: one table,
:data:`railslip_msgs_py.bag.node_parameters.PLAYER_OPTIONS` (docs/parameters.md). A recorded /clock is
played like any topic, so nodes with use_sim_time follow the recorded time. To run a controller
against recorded sensor data, exclude its outputs: ``--exclude torque_command controller_state``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import rclpy
import yaml
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args

from railslip_msgs_py.bag.mcap_bag import BagError, BagReader
from railslip_msgs_py.bag.node_parameters import PLAYER_OPTIONS, option_flag
from railslip_msgs_py.contract.names import TOPICS
from railslip_msgs_py.contract.parameters import validate
from railslip_msgs_py.ros import node_main
from railslip_msgs_py.ros.recorder_node import message_class


def _qos(channel_metadata: dict) -> QoSProfile:
    profiles = yaml.safe_load(channel_metadata.get("offered_qos_profiles") or "[]") or []
    first = profiles[0] if profiles else {}
    reliability = (ReliabilityPolicy.BEST_EFFORT if first.get("reliability") == "best_effort"
                   else ReliabilityPolicy.RELIABLE)
    durability = (DurabilityPolicy.TRANSIENT_LOCAL if first.get("durability") == "transient_local"
                  else DurabilityPolicy.VOLATILE)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=reliability, durability=durability)


def play(bag: Path, rate: float = 1.0, exclude: tuple[str, ...] = (), start_delay_s: float = 1.0,
         wait_for: tuple[str, ...] = ()) -> int:
    """Publish the bag; return the number of messages published. Before the first message: every
    topic's publisher is created, then ``start_delay_s`` for discovery, and until each topic in
    ``wait_for`` has a subscriber."""
    if not rate > 0.0:
        raise BagError(f"--rate must be > 0, got {rate}")
    reader = BagReader(bag)
    channels = reader.scan_channels()
    contract = {t.rsplit("/", 1)[-1] for t in TOPICS}
    for flag, names in (("--exclude", exclude), ("--wait-for", wait_for)):
        # a misspelt --exclude torque_command would put the recorded torque on a live graph; a topic
        # of the contract the bag lacks is nothing to exclude (an offline bag has no controller_state)
        unknown = [n for n in names if not any(t == n or t.rsplit("/", 1)[-1] == n for t in channels)
                   and (flag == "--wait-for" or n.rsplit("/", 1)[-1] not in contract)]
        if unknown:
            raise BagError(f"{flag} {' '.join(unknown)}: no such topic in {bag} (topics: {', '.join(sorted(channels))})")
    node = rclpy.create_node("railslip_player")

    def skipped(topic: str) -> bool:
        return topic in exclude or topic.rsplit("/", 1)[-1] in exclude

    publishers = {topic: node.create_publisher(message_class(schema.name), topic, _qos(dict(channel.metadata)))
                  for topic, (channel, schema) in channels.items() if not skipped(topic)}
    waited = [p for t, p in publishers.items() if t in wait_for or t.rsplit("/", 1)[-1] in wait_for]
    published = 0
    try:
        deadline = time.monotonic() + start_delay_s
        while time.monotonic() < deadline or any(p.get_subscription_count() == 0 for p in waited):
            rclpy.spin_once(node, timeout_sec=0.01)
        first_log = started = None
        for msg in reader:
            pub = publishers.get(msg.topic)
            if pub is None:
                continue
            if first_log is None:
                first_log, started = msg.log_time_ns, time.monotonic()
            due = started + (msg.log_time_ns - first_log) * 1e-9 / rate
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            pub.publish(msg.data)
            published += 1
        if reader.truncated:
            node.get_logger().warning(f"{bag} is truncated ({reader.problem}); played the complete chunks")
    finally:
        node.destroy_node()
    return published


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv if argv is None else argv
    parser = argparse.ArgumentParser(description="Play a railslip bag into the ROS graph.")
    parser.add_argument("bag", type=Path)
    for spec in PLAYER_OPTIONS:  # the options, from the player's table
        unit = f" [{spec.unit}]" if spec.unit != "-" else ""
        if isinstance(spec.default, tuple):
            parser.add_argument(option_flag(spec), dest=spec.name, nargs="*", default=list(spec.default),
                                help=spec.description)
        else:
            parser.add_argument(option_flag(spec), dest=spec.name, type=type(spec.default), default=spec.default,
                                help=f"{spec.description}{unit} (default {spec.default})")
    args = parser.parse_args(remove_ros_args(argv)[1:])
    reasons = validate(PLAYER_OPTIONS, {spec.name: getattr(args, spec.name) for spec in PLAYER_OPTIONS})
    if reasons:
        parser.error("; ".join(reasons))
    node_main.init(args=argv)
    try:
        count = play(args.bag, args.rate, tuple(args.exclude), args.start_delay_s, tuple(args.wait_for))
        print(f"played {count} messages from {args.bag}")
        return 0
    except BagError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
