# SPDX-License-Identifier: Apache-2.0
"""The floor of the 1 kHz real-time target: a bare ping-pong in the real-time arrangement.

Two processes, as the simulator's real-time mode and the controller: ``plant`` publishes one
``drive_state`` JointState per tick of an absolute 1 kHz wall-clock grid (and /clock every 10th,
as the lean configuration) and waits on the ``torque_command`` subscription alone until the next
tick (railslip_msgs_py.ros.hot_path.HotLoop.run_until, the simulator's wait); ``echo`` waits on
``drive_state`` (and /clock) alone and answers each sample at once with a ``torque_command``
stamped with the sample's stamp (and ``controller_state`` every 10th), nothing else: no decode,
no controller core, no watchdog tick. Same topics, message types, QoS and real-time options
(``--sched PRIORITY:CPU``, ``--dma US``: realtime.sched_fifo_priority, realtime.cpu,
realtime.cpu_dma_latency_us of the nodes) as the closed loop, and the plant scores the answers
with the simulator's own rule (:class:`railslip_control.runtime.realtime.LoopStats`: answered in
time = the command with the sample's stamp came before the next tick). Its ``realtime: ...``
line has the simulator's format, so bench_dds_lockstep.py reads both alike.

``timer``: no DDS, a thread with the same options sleeping to the 1 kHz grid; how late it wakes
is the kernel's and the VM's share of any miss (run one per CPU, at once).

``--trace PATH`` (plant, echo): per sample the CLOCK_MONOTONIC times (one clock for both
processes) of publish / take / answer / answer received, written at the end (.npz), for the
account of the misses (bench_dds_lockstep.py ``--realtime-trace``).

    PYTHONPATH=. .venv/bin/python tests/bench/realtime_floor.py echo --sched 50:1 --dma 0 &
    PYTHONPATH=. .venv/bin/python tests/bench/realtime_floor.py plant --samples 30000 --sched 50:0 --dma 0
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

STATE_EVERY = 10  # controller_state and /clock every 10th sample: the lean configuration


def _node(name: str, args):
    import rclpy

    from railslip_control.runtime.realtime import apply_scheduling, hold_cpu_latency
    from railslip_msgs_py.ros.hot_path import NO_TYPE_DESCRIPTION_SERVICE

    rclpy.init()
    # the nodes' way: no parameter services, no type-description service on the hot node
    node = rclpy.create_node(name, start_parameter_services=False, parameter_overrides=NO_TYPE_DESCRIPTION_SERVICE)
    prio, cpu = (int(x) for x in args.sched.split(":")) if args.sched else (0, -1)
    applied = apply_scheduling(prio, cpu)
    fd = hold_cpu_latency(args.dma)
    return node, applied, fd


def plant(args) -> int:
    import numpy as np
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from railslip_control.runtime.realtime import LoopStats
    from railslip_msgs_py.contract import messages as C
    from railslip_msgs_py.ros.hot_path import HotCallbackGroup, HotLoop, input_subscription, quiet_publisher
    from railslip_msgs_py.ros.qos import command_qos, control_qos

    node, applied, _fd = _node("floor_plant", args)
    period_ns = 1_000_000
    stats = LoopStats(period_ns * 1e-9)
    n = args.samples
    send_ns = np.zeros(n, np.int64)  # per sample k: publish called, returned (the simulator's publish time),
    pub_ns = np.zeros(n, np.int64)  # its answer received (0: none)
    recv_ns = np.zeros(n, np.int64)
    late_ns = np.zeros(n, np.int64)  # an answer that came after the next tick (stamp of a sample before)

    def on_command(msg) -> None:
        now = time.monotonic()
        stamp = C.stamp_ns(msg)
        k = stamp // period_ns
        if stats.command_received(stamp, now):
            recv_ns[k] = int(now * 1e9)
        elif 0 <= k < n and late_ns[k] == 0:
            late_ns[k] = int(now * 1e9)

    clock_pub = node.create_publisher(Clock, C.CLOCK, 10, event_callbacks=quiet_publisher())
    drive_pub = node.create_publisher(JointState, C.DRIVE_STATE, control_qos(), event_callbacks=quiet_publisher())
    sub = node.create_subscription(JointState, C.TORQUE_COMMAND, on_command, command_qos(),
                                   callback_group=HotCallbackGroup(),
                                   event_callbacks=input_subscription(node.get_logger(), C.TORQUE_COMMAND))
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    hot = HotLoop(node, executor, lambda: (sub,), 0.01)
    end = time.monotonic() + 20.0
    while not (drive_pub.get_subscription_count() and node.count_publishers(C.TORQUE_COMMAND)):
        hot.run_until(time.monotonic_ns() + 10_000_000)
        if time.monotonic() > end:
            print("RESULT discovery-timeout", flush=True)
            return 1
    hot.run_until(time.monotonic_ns() + 500_000_000)  # the echo's discovery settles
    encoder = C.DriveStateEncoder()
    clock = Clock()
    next_ns = time.monotonic_ns()
    for k in range(n):  # the simulator's run_realtime, without the plant
        now_ns = time.monotonic_ns()
        missed = max(0, (now_ns - next_ns) // period_ns)
        stats.tick((now_ns - next_ns) * 1e-9, missed)
        next_ns = next_ns + period_ns if not missed else now_ns + period_ns
        t_ns = k * period_ns
        if k % STATE_EVERY == 0:
            clock.clock.sec, clock.clock.nanosec = divmod(t_ns, 1_000_000_000)
            clock_pub.publish(clock)
        send_ns[k] = time.monotonic_ns()
        drive_pub.publish(encoder(t_ns, 100.0, 10.0, 0.1, 100.0, 0.0, 0.1, 0.0))
        wall = time.monotonic()
        pub_ns[k] = int(wall * 1e9)
        stats.sample_published(t_ns, wall)
        hot.run_until(next_ns)
    hot.run_until(time.monotonic_ns() + 20_000_000)  # a last answer in flight is counted late, as the simulator's
    print(f"floor plant: {', '.join(applied) or 'default scheduling'}", flush=True)
    print(f"{stats.summary()}, slip RMS error nan", flush=True)
    if args.trace:
        np.savez(args.trace, send_ns=send_ns, pub_ns=pub_ns, recv_ns=recv_ns, late_ns=late_ns)
    return 0


def echo(args) -> int:
    import numpy as np
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.task import Future
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from railslip_msgs_py.contract import messages as C
    from railslip_msgs_py.ros.hot_path import HotCallbackGroup, HotLoop, input_subscription, quiet_publisher
    from railslip_msgs_py.ros.qos import command_qos, control_qos, output_qos

    node, _applied, _fd = _node("floor_echo", args)
    stop = Future()
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.set_result(True))
    torque_pub = node.create_publisher(JointState, C.TORQUE_COMMAND, command_qos(), event_callbacks=quiet_publisher())
    state_pub = node.create_publisher(JointState, C.CONTROLLER_STATE, output_qos(), event_callbacks=quiet_publisher())
    torque = C.torque_command_msg(0, 0.0)
    state = C.named_vector_msg(0, C.CONTROLLER_STATE_FIELDS, (0.0,) * len(C.CONTROLLER_STATE_FIELDS))
    size = 1 << 17
    take_ns = np.zeros(size, np.int64)  # per sample k: taken, answered
    answer_ns = np.zeros(size, np.int64)
    count = [0]
    top = [0]  # 1 + the highest sample index taken (KEEP_LAST drops samples a stalled echo never took)

    def on_drive_state(msg) -> None:
        taken = time.monotonic_ns()
        stamp = C.stamp_ns(msg)
        torque_pub.publish(C.set_torque_command(torque, stamp, 1.0))
        k = stamp // 1_000_000
        if 0 <= k < size:
            take_ns[k], answer_ns[k] = taken, time.monotonic_ns()
            top[0] = max(top[0], k + 1)
        count[0] += 1
        if count[0] % STATE_EVERY == 0:
            state_pub.publish(C.set_stamp(state, stamp))

    group = HotCallbackGroup()
    sub = node.create_subscription(JointState, C.DRIVE_STATE, on_drive_state, control_qos(), callback_group=group,
                                   event_callbacks=input_subscription(node.get_logger(), C.DRIVE_STATE))
    node.create_subscription(Clock, C.CLOCK, lambda _m: None, 10)  # as the controller under use_sim_time
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        HotLoop(node, executor, lambda: (sub,), 0.01).run(stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    if args.trace:
        np.savez(args.trace, take_ns=take_ns[:top[0]], answer_ns=answer_ns[:top[0]])
    return 0


def timer(args) -> int:
    """The floor under the floor: no DDS at all. One thread with the same real-time options sleeps
    to an absolute 1 kHz grid (the plant's wait, as ``clock_nanosleep``) for ``--samples``
    periods and prints how late it woke: what the kernel and the VM give any 1 kHz loop here."""
    import numpy as np

    from railslip_control.runtime.realtime import apply_scheduling, hold_cpu_latency
    from railslip_msgs_py.ros.hot_path import TIMER_SLACK_NS, set_timer_slack_ns

    prio, cpu = (int(x) for x in args.sched.split(":")) if args.sched else (0, -1)
    applied = apply_scheduling(prio, cpu)
    _fd = hold_cpu_latency(args.dma)
    set_timer_slack_ns(TIMER_SLACK_NS)
    late_ns = np.zeros(args.samples, np.int64)
    next_ns = time.monotonic_ns() + 1_000_000
    for k in range(args.samples):
        left = next_ns - time.monotonic_ns()
        if left > 0:
            time.sleep(left * 1e-9)
        late_ns[k] = time.monotonic_ns() - next_ns
        next_ns += 1_000_000
    late = late_ns / 1e3
    print(f"timer floor: {', '.join(applied) or 'default scheduling'}; {args.samples} wake-ups, lateness p50 "
          f"{np.percentile(late, 50):.0f} us p99 {np.percentile(late, 99):.0f} us p99.9 {np.percentile(late, 99.9):.0f} us "
          f"max {late.max():.0f} us; later than 0.3 ms: {np.mean(late > 300) * 100:.2f} %, "
          f"later than 0.5 ms: {np.mean(late > 500) * 100:.2f} %", flush=True)
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("role", choices=("plant", "echo", "timer"))
    parser.add_argument("--samples", type=int, default=30_000, help="plant: samples at 1 kHz")
    parser.add_argument("--sched", default="", help="PRIORITY:CPU (SCHED_FIFO priority, 0 = off; CPU, -1 = off)")
    parser.add_argument("--dma", type=int, default=-1, help="CPU wake-up latency request [us] (-1 = off)")
    parser.add_argument("--trace", default="", help="write the per-sample times to this .npz at the end")
    args = parser.parse_args(argv)
    return {"plant": plant, "echo": echo, "timer": timer}[args.role](args)


if __name__ == "__main__":
    sys.exit(main())
