# SPDX-License-Identifier: Apache-2.0
"""Scheduling options of the 1 kHz nodes (off by default, a clear error when not permitted) and the
real-time loop's own account (railslip_control/runtime/realtime.py)."""

import os
import resource
import subprocess
import sys

import pytest
from cases import REPO

from railslip_control.runtime.realtime import LoopStats, SchedulingError, apply_scheduling


def test_off_by_default_changes_nothing():
    before = (os.sched_getscheduler(0), os.sched_getaffinity(0))
    assert apply_scheduling() == []
    assert (os.sched_getscheduler(0), os.sched_getaffinity(0)) == before


def test_a_cpu_this_process_may_not_use_is_an_error_naming_the_allowed_ones():
    with pytest.raises(SchedulingError, match=r"CPU 4096 is not one this process may run on \(allowed: \["):
        apply_scheduling(cpu=4096)


def test_a_priority_out_of_range_is_an_error():
    with pytest.raises(SchedulingError, match=r"priority must be in \[1, 99\]"):
        apply_scheduling(fifo_priority=100)


UNPRIVILEGED = """
import os, sys
from railslip_control.runtime.realtime import SchedulingError, apply_scheduling
if os.geteuid() == 0:
    os.setuid(65534)  # nobody: no CAP_SYS_NICE, rtprio limit 0
try:
    apply_scheduling(fifo_priority=10)
except SchedulingError as exc:
    print(exc)
    sys.exit(3)
"""


def test_sched_fifo_without_the_privilege_says_why_and_how_to_get_it():
    if os.geteuid() != 0 and resource.getrlimit(resource.RLIMIT_RTPRIO)[0] >= 10:
        assert apply_scheduling(fifo_priority=10)[0].startswith("SCHED_FIFO priority 10")  # this user may
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        return
    proc = subprocess.run([sys.executable, "-c", UNPRIVILEGED], capture_output=True, text=True,
                          env=dict(os.environ, PYTHONPATH=str(REPO)), timeout=60)
    assert proc.returncode == 3, proc.stderr
    assert "SCHED_FIFO priority 10 is not permitted" in proc.stdout and "CAP_SYS_NICE" in proc.stdout
    assert "rtprio" in proc.stdout and "priority 0 (the default)" in proc.stdout


def test_loop_stats_count_answers_by_stamp():
    stats = LoopStats(period_s=1e-3)
    for k in range(10):
        stats.tick(lateness_s=1e-4 * k, missed_periods=0)
        stats.sample_published(k * 1_000_000, wall_s=k * 1e-3)
        if k % 5 != 4:  # every fifth answer comes after the next sample was published
            assert stats.command_received(k * 1_000_000, wall_s=k * 1e-3 + 2e-4)
    assert not stats.command_received(4_000_000, wall_s=0.0051)  # late: not the sample in flight
    stats.tick(lateness_s=2.5e-3, missed_periods=2)
    f = stats.figures()
    assert f["published"] == 10 and f["answered_pct"] == 80.0 and f["answered_late"] == 1
    assert f["latency_p50_ms"] == pytest.approx(0.2) and f["overrun_periods"] == 2
    assert f["lateness_max_ms"] == pytest.approx(2.5)
    assert "answered in time 80.00 %" in stats.summary()


def test_loop_stats_latency_tail():
    """p90 and p99.9 of the sample -> command latency: 1 000 answers, 0.1 ms each but the last two
    (5 ms and 9 ms): the p99.9 sees the tail that p99 hides (numpy's linear interpolation)."""
    stats = LoopStats(period_s=1e-3)
    for k in range(1000):
        stats.sample_published(k * 1_000_000, wall_s=k * 1e-3)
        stats.command_received(k * 1_000_000, wall_s=k * 1e-3 + (9e-3 if k == 999 else 5e-3 if k == 998 else 1e-4))
    f = stats.figures()
    assert f["latency_p90_ms"] == pytest.approx(0.1) and f["latency_p99_ms"] == pytest.approx(0.1)
    # rank 0.999 * 999 = 998.001: 5 ms + 0.001 * (9 - 5) ms
    assert f["latency_p999_ms"] == pytest.approx(5.004)
    assert "p90 0.100 ms p99 0.100 ms p99.9 5.004 ms" in stats.summary()


PINNED = """
import os, sys, threading, time
from railslip_control.runtime.realtime import apply_scheduling
started = threading.Event()
threading.Thread(target=lambda: (started.set(), time.sleep(30)), daemon=True).start()  # as the DDS threads
started.wait()
print(apply_scheduling(cpu=0) + (apply_scheduling(fifo_priority=1) if os.geteuid() == 0 else []))
for tid in os.listdir("/proc/self/task"):
    tid = int(tid)
    print(tid, sorted(os.sched_getaffinity(tid)), os.sched_getscheduler(tid))
"""


def test_scheduling_applies_to_every_thread_the_process_has():
    """Linux schedules threads: the middleware's threads, started by rclpy.init before the node
    applies its options, wake the node's wait, so they are pinned (and FIFO) too, not the
    calling thread alone. In a child process: this one keeps its scheduling."""
    proc = subprocess.run([sys.executable, "-c", PINNED], capture_output=True, text=True,
                          env=dict(os.environ, PYTHONPATH=str(REPO)), timeout=60)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    threads = [line.split(" ", 1) for line in lines[1:]]
    assert len(threads) >= 2 and f"pinned to CPU 0 ({len(threads)} threads)" in lines[0]
    fifo = os.geteuid() == 0
    for _, rest in threads:
        assert rest.startswith("[0]"), lines
        assert rest.endswith(str(os.SCHED_FIFO) if fifo else str(os.SCHED_OTHER)), lines


def test_the_hot_loop_asks_for_1_us_timer_slack():
    """The hot loop's waits end at their deadlines (the simulator's tick): Linux's default 50 us
    slack for a normal thread is cut to 1 us (prctl, no privilege), read back by PR_GET_TIMERSLACK.
    In a thread of its own: the test process keeps its slack."""
    import ctypes
    import threading

    from railslip_msgs_py.ros.hot_path import TIMER_SLACK_NS, set_timer_slack_ns

    libc = ctypes.CDLL(None, use_errno=True)
    seen = {}

    def probe():
        # a thread inherits its creator's slack, and an earlier test in this process may have cut
        # the main thread's: start from Linux's default 50 us explicitly (PR_SET_TIMERSLACK)
        libc.prctl(29, 50_000, 0, 0, 0)
        seen["before"] = libc.prctl(30, 0, 0, 0, 0)  # PR_GET_TIMERSLACK
        seen["set"] = set_timer_slack_ns(TIMER_SLACK_NS)
        seen["after"] = libc.prctl(30, 0, 0, 0, 0)

    thread = threading.Thread(target=probe)
    thread.start()
    thread.join()
    assert seen == {"before": 50_000, "set": True, "after": 1_000}


def test_cpu_latency_request_writes_the_int32_and_holds_it_open(tmp_path, monkeypatch):
    """realtime.cpu_dma_latency_us: -1 asks nothing; N writes N as a native int32 to the PM QoS
    file (here a stand-in file: the kernel's takes the same write) and keeps the descriptor;
    no write access or no such file is a SchedulingError that says what to do."""
    import struct

    from railslip_control.runtime.realtime import hold_cpu_latency

    assert hold_cpu_latency(-1, str(tmp_path / "never_opened")) is None
    target = tmp_path / "cpu_dma_latency"
    target.write_bytes(b"")
    fd = hold_cpu_latency(0, str(target))
    try:
        assert fd is not None and struct.unpack("i", target.read_bytes()) == (0,)
    finally:
        os.close(fd)
    with pytest.raises(SchedulingError, match="does not exist"):
        hold_cpu_latency(0, str(tmp_path / "missing"))

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(os, "open", refuse)
    with pytest.raises(SchedulingError, match=r"not writable.*udev.*-1 \(the default\)"):
        hold_cpu_latency(0, str(target))
