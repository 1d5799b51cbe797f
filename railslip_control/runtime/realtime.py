# SPDX-License-Identifier: Apache-2.0
"""What Linux offers a 1 kHz loop without root tricks, and the loop's own account of how it kept
time. Pure Python (no rclpy): the controller node and the simulator node both use it.

- :func:`apply_scheduling`: optional SCHED_FIFO priority and CPU affinity for this process. Both
  are off by default. SCHED_FIFO needs CAP_SYS_NICE or an ``rtprio`` limit
  (``/etc/security/limits.conf``: ``@realtime - rtprio 90``, then log in again as a member of
  the group); without it the kernel says EPERM and :class:`SchedulingError` says so, with the fix.
  CPU affinity needs no privilege; a CPU that does not exist or is not allowed is an error too.
- :func:`hold_cpu_latency`: optional PM QoS request (``/dev/cpu_dma_latency``) that keeps idle
  CPUs from halting while the node runs; off by default, needs write access to that file.
- :class:`LoopStats`: tick lateness against the ideal wall-clock grid, overruns (whole periods
  missed), and for every published sample whether its answer (the command with its stamp) came
  before the next tick, with the sample -> command latency (p50, p90, p99 and p99.9: at 1 kHz the
  tail is what misses the next tick). ``summary()`` is one line.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass, field

import numpy as np


class SchedulingError(RuntimeError):
    """The scheduling asked for cannot be had; the message says why and what to do."""


def _threads() -> list[int]:
    """The ids of this process's threads (Linux: /proc/self/task); [0] (the calling thread) elsewhere."""
    try:
        return sorted(int(t) for t in os.listdir("/proc/self/task"))
    except OSError:
        return [0]


def apply_scheduling(fifo_priority: int = 0, cpu: int = -1) -> list[str]:
    """Put this process under SCHED_FIFO at ``fifo_priority`` (1..99; 0 = leave it as it is) and
    pin it to CPU ``cpu`` (-1 = leave it). Returns what was applied, as text for the log.

    Linux schedules threads: both settings are applied to every thread the process has now (the
    middleware's receive and event threads exist once rclpy is initialised, and they wake the
    node's wait), and threads started later inherit them from their creator."""
    applied = []
    threads = _threads()
    if cpu >= 0:
        allowed = sorted(os.sched_getaffinity(0))
        if cpu not in allowed:
            raise SchedulingError(f"CPU affinity: CPU {cpu} is not one this process may run on "
                                  f"(allowed: {allowed}); use one of those or -1 (off)")
        for tid in threads:
            _for_thread(os.sched_setaffinity, tid, {cpu})
        applied.append(f"pinned to CPU {cpu} ({len(threads)} threads)")
    if fifo_priority:
        lo, hi = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)
        if not lo <= fifo_priority <= hi:
            raise SchedulingError(f"SCHED_FIFO priority must be in [{lo}, {hi}] (0 = off), got {fifo_priority}")
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(fifo_priority))
        except PermissionError:
            raise SchedulingError(
                f"SCHED_FIFO priority {fifo_priority} is not permitted for this user: it needs CAP_SYS_NICE "
                "(e.g. `setcap cap_sys_nice+ep` on the interpreter) or an rtprio limit "
                "(/etc/security/limits.conf: '@realtime - rtprio 90', then log in again in that group); "
                "`ulimit -r` shows the current limit. Run with priority 0 (the default) otherwise") from None
        for tid in threads:
            _for_thread(os.sched_setscheduler, tid, os.SCHED_FIFO, os.sched_param(fifo_priority))
        applied.append(f"SCHED_FIFO priority {fifo_priority} ({len(threads)} threads)")
    return applied


CPU_DMA_LATENCY = "/dev/cpu_dma_latency"  # Linux PM QoS: the CPU wake-up latency this process can take


def hold_cpu_latency(latency_us: int, path: str = CPU_DMA_LATENCY) -> int | None:
    """Ask Linux's PM QoS for at most ``latency_us`` of CPU wake-up latency (-1 = leave it; the
    request holds while the returned file descriptor is open: keep it for the process's life).
    With 0 the idle CPUs poll instead of entering a halt state; on a VM a halted vCPU takes
    0.1-0.2 ms to wake, which a 1 kHz loop that sleeps between samples pays twice a round trip
    (docs/benchmarks.md). Returns the descriptor, or None when off."""
    if latency_us < 0:
        return None
    try:
        fd = os.open(path, os.O_WRONLY)
    except PermissionError:
        raise SchedulingError(
            f"CPU wake-up latency {latency_us} us: {path} is not writable for this user; run as root or "
            f"give a group write access (udev rule: KERNEL==\"cpu_dma_latency\", GROUP=\"realtime\", "
            f"MODE=\"0660\"), or set realtime.cpu_dma_latency_us to -1 (the default)") from None
    except FileNotFoundError:
        raise SchedulingError(f"CPU wake-up latency {latency_us} us: {path} does not exist (Linux PM QoS "
                              "needed); set realtime.cpu_dma_latency_us to -1 (the default)") from None
    os.write(fd, struct.pack("i", int(latency_us)))
    return fd


def _for_thread(call, tid: int, *args) -> None:
    try:
        call(tid, *args)
    except ProcessLookupError:  # the thread ended meanwhile
        pass


@dataclass
class LoopStats:
    """The wall-clock account of a periodic loop that publishes a sample per tick and expects the
    command stamped with the sample's stamp before the next tick. Times in seconds (monotonic)."""

    period_s: float
    lateness_s: list[float] = field(default_factory=list)  # per tick: actual - ideal wall time
    overrun_periods: int = 0  # whole periods missed (the plant advanced without a published sample)
    latency_s: list[float] = field(default_factory=list)  # sample published -> its command received
    published: int = 0
    answered_in_time: int = 0
    answered_late: int = 0
    _in_flight_ns: int | None = None
    _published_at: float = 0.0

    def tick(self, lateness_s: float, missed_periods: int) -> None:
        self.lateness_s.append(lateness_s)
        self.overrun_periods += missed_periods

    def sample_published(self, stamp_ns: int, wall_s: float) -> None:
        self.published += 1
        self._in_flight_ns, self._published_at = stamp_ns, wall_s

    def command_received(self, stamp_ns: int, wall_s: float) -> bool:
        """True when this is the answer to the sample in flight (the one published last)."""
        if stamp_ns == self._in_flight_ns:
            self.answered_in_time += 1
            self.latency_s.append(wall_s - self._published_at)
            self._in_flight_ns = None
            return True
        self.answered_late += 1
        return False

    def figures(self) -> dict[str, float]:
        lat = np.asarray(self.latency_s) * 1e3
        late = np.asarray(self.lateness_s) * 1e3

        def pct(a, q):
            return float(np.percentile(a, q)) if a.size else float("nan")
        return {"published": self.published, "answered_pct": 100.0 * self.answered_in_time / max(1, self.published),
                "answered_late": self.answered_late, "latency_p50_ms": pct(lat, 50), "latency_p90_ms": pct(lat, 90),
                "latency_p99_ms": pct(lat, 99), "latency_p999_ms": pct(lat, 99.9),
                "lateness_p50_ms": pct(late, 50), "lateness_p99_ms": pct(late, 99),
                "lateness_max_ms": float(late.max()) if late.size else float("nan"),
                "overrun_periods": self.overrun_periods}

    def summary(self) -> str:
        f = self.figures()
        return (f"realtime: {f['published']} samples, answered in time {f['answered_pct']:.2f} % "
                f"({f['answered_late']} late answers), sample->command latency p50 {f['latency_p50_ms']:.3f} ms "
                f"p90 {f['latency_p90_ms']:.3f} ms p99 {f['latency_p99_ms']:.3f} ms p99.9 {f['latency_p999_ms']:.3f} ms, "
                f"tick lateness p50 {f['lateness_p50_ms']:.3f} ms "
                f"p99 {f['lateness_p99_ms']:.3f} ms max {f['lateness_max_ms']:.1f} ms, "
                f"overruns {f['overrun_periods']} periods")
