# SPDX-License-Identifier: Apache-2.0
"""Record railslip's topics into a rosbag2-compatible MCAP bag: ``ros2 run railslip recorder``.

    ros2 run railslip recorder --ros-args -p output:=runs/my_run/bag

Parameters: one table, :data:`railslip_msgs_py.bag.node_parameters.RECORDER_PARAMETERS`
(docs/parameters.md): ``output`` (the bag folder; must not exist or be empty), ``topics``
(default: every topic of the contract plus /clock and /diagnostics), ``chunk_size_bytes`` (64 KiB).

Like ``ros2 bag record``, it subscribes to a topic once a publisher of it is discovered, with
the publishers' type and the QoS rosbag2 requests for those offers
(:mod:`railslip_msgs_py.bag.qos_adaptation`: RELIABLE only if every publisher is reliable, else
BEST_EFFORT; TRANSIENT_LOCAL only if every publisher offers it; KEEP_ALL), and stores the
publishers' offered QoS and type hash in the bag. Messages are stored exactly as they arrive (CDR
bytes, ``raw`` subscriptions: no deserialisation) with log time = the receive time and publish
time = the publisher's source time, both from the RMW's message info (rclpy hands it to a
two-argument callback), as rosbag2's recorder does without use_sim_time.

SIGINT or SIGTERM stops recording new topics, takes what the DDS readers already hold (until
five 50 ms waits in a row bring nothing, at most 10 s), then finalises the file and writes
metadata.yaml. SIGKILL leaves an MCAP file whose
complete chunks stay readable. An unwritable path or a full disk stops the node with exit code 2
and a message that says so.
"""

from __future__ import annotations

import importlib
import signal
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from railslip_msgs_py.bag.mcap_bag import INFINITE_DURATION, BagError, BagWriter
from railslip_msgs_py.bag.node_parameters import DEFAULT_TOPICS, RECORDER_PARAMETERS  # noqa: F401
from railslip_msgs_py.bag.qos_adaptation import adapt_request_to_offers
from railslip_msgs_py.contract.parameters import validate
from railslip_msgs_py.ros import node_main
from railslip_msgs_py.ros.parameters import declare_table


def _duration(d) -> dict:
    ns = d.nanoseconds
    if ns >= 2**63 - 1:
        return dict(INFINITE_DURATION)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def qos_dict(q) -> dict:
    """An rclpy QoSProfile as rosbag2 (metadata version 9) writes one."""
    return {"history": q.history.name.lower(), "depth": int(q.depth),
            "reliability": q.reliability.name.lower(), "durability": q.durability.name.lower(),
            "deadline": _duration(q.deadline), "lifespan": _duration(q.lifespan),
            "liveliness": q.liveliness.name.lower(),
            "liveliness_lease_duration": _duration(q.liveliness_lease_duration),
            "avoid_ros_namespace_conventions": bool(q.avoid_ros_namespace_conventions)}


def message_class(type_name: str):
    package, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


class RecorderNode(Node):
    def __init__(self) -> None:
        super().__init__("railslip_recorder")
        values = declare_table(self, RECORDER_PARAMETERS)
        reasons = validate(RECORDER_PARAMETERS, values)
        if reasons:
            raise SystemExit("invalid parameters: " + "; ".join(reasons))
        output = values["output"] or f"bag_{time.strftime('%Y%m%d-%H%M%S')}"
        topics, chunk = values["topics"], values["chunk_size_bytes"]
        try:
            self.writer = BagWriter(output, chunk_size=int(chunk))
        except BagError as exc:
            raise SystemExit(str(exc)) from None
        self.wanted = {self._resolve(t): t for t in topics}
        self.subscriptions_by_topic = {}
        self.failed = ""
        self.draining = False  # after SIGINT/SIGTERM: no new subscriptions, only take what is there
        self.create_timer(0.05, self.discover)
        self.get_logger().info(f"recording {len(self.wanted)} topics into {self.writer.folder}")

    def _resolve(self, topic: str) -> str:
        if topic.startswith("/"):
            return topic
        ns = self.get_namespace().rstrip("/")
        return f"{ns}/{topic}"

    def discover(self) -> None:
        if self.draining:
            return
        for name in self.wanted:
            if name in self.subscriptions_by_topic or self.failed:
                continue
            infos = self.get_publishers_info_by_topic(name)
            if not infos:
                continue
            type_name = infos[0].topic_type
            offers = [qos_dict(i.qos_profile) for i in infos]
            request = adapt_request_to_offers(name, offers)
            for warning in request.warnings:
                self.get_logger().warning(warning)
            try:
                self.writer.add_topic(name, type_name, offers, str(infos[0].topic_type_hash))
            except BagError as exc:
                self._fail(str(exc))
                return
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_ALL,
                reliability=(ReliabilityPolicy.RELIABLE if request.reliability == "reliable"
                             else ReliabilityPolicy.BEST_EFFORT),
                durability=(DurabilityPolicy.TRANSIENT_LOCAL if request.durability == "transient_local"
                            else DurabilityPolicy.VOLATILE))
            self.subscriptions_by_topic[name] = self.create_subscription(
                message_class(type_name), name, self._writer_for(name), qos, raw=True)

    def _writer_for(self, name: str):
        write = self.writer.write

        def on_message(data: bytes, info: dict) -> None:
            if self.failed:
                return
            received = info["received_timestamp"] or time.time_ns()  # 0: the RMW does not fill it
            try:
                write(name, received, data, info["source_timestamp"] or received)
            except BagError as exc:
                self._fail(str(exc))
        return on_message

    def _fail(self, reason: str) -> None:
        self.failed = reason
        self.get_logger().error(f"recording stopped: {reason}")
        raise SystemExit(reason)

    def close(self) -> None:
        """Finish the file; reports on stderr (it also runs when the node failed, or on the way
        out of an exception)."""
        try:
            self.writer.close()
        except BagError as exc:
            print(f"railslip_recorder: {exc}", file=sys.stderr)
            self.failed = self.failed or str(exc)
            return
        counts = ", ".join(f"{t.name} {t.count}" for t in self.writer.topics.values())
        print(f"railslip_recorder: bag {self.writer.folder}: {self.writer.message_count} messages ({counts})",
              file=sys.stderr)


DRAIN_EMPTY_SPINS = 5  # after SIGINT/SIGTERM: stop draining after this many 50 ms waits in a row
DRAIN_MAX_S = 10.0  # took no message (counted in waits, not wall time: a stalled process
                    # still finds what is pending), or after this long in all


def main(args: list[str] | None = None) -> int:
    """Record until SIGINT/SIGTERM, then drain: take every message the DDS readers already hold
    (a publisher's acknowledged messages may still wait in the reader's history) before the
    bag is closed, so that what was delivered before the signal is in the bag."""
    node_main.init(ros_args_only="recorder", args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda number, frame: stop.append(number))
    node = None
    code = 0
    try:
        node = RecorderNode()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not stop:
            executor.spin_once(timeout_sec=0.05)
        node.draining = True
        empty, started = 0, time.monotonic()
        while empty < DRAIN_EMPTY_SPINS and time.monotonic() - started < DRAIN_MAX_S:
            count = node.writer.message_count
            executor.spin_once(timeout_sec=0.05)
            empty = empty + 1 if node.writer.message_count == count else 0
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SystemExit as exc:
        print(f"railslip_recorder: {exc}", file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            node.close()  # the bag first: nothing after this may cost the recording
            code = 2 if node.failed else code
            try:
                node.destroy_node()
                rclpy.try_shutdown()
            except Exception as exc:  # a second signal landing in rclpy's own teardown
                print(f"railslip_recorder: teardown after the bag was closed: {exc!r}", file=sys.stderr)
        else:
            rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
