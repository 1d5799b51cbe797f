# SPDX-License-Identifier: Apache-2.0
"""Where the real-time misses are: run the controller or the simulator node with timing probes
around what it does, and read the two processes' traces together.

    .venv/bin/python tests/bench/realtime_trace.py controller OUT.npz --ros-args ...   # the node's own arguments
    .venv/bin/python tests/bench/realtime_trace.py simulator OUT.npz --ros-args ...

The probes wrap methods of the real node classes in this process only (nothing in the package
changes): CLOCK_MONOTONIC (one clock for both processes) at the start and end of each call of
``ControllerNode.on_drive_state`` (stamp, take -> answer published), ``HotLoop.serve`` (the period
work; whether it polled the executor), ``HotLoop.wait_once``, ``ControllerNode.publish_diagnostics``,
``ControllerNode.on_tick`` and every garbage collection (gc.callbacks); in the simulator
``LoopStats.sample_published`` / ``command_received`` (per stamp: published, answered, in time or
not), ``SimulatorNode.advance``, ``publish_sample``. Per thread of the process at the end: the
involuntary context switches (/proc/self/task/*/status). :func:`account` reads a pair of traces
and says, per missed sample, what was late and what the controller process was doing.
"""

from __future__ import annotations

import functools
import gc
import os
import resource
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

_REC: dict[str, list[int]] = {}


def _rec(key: str, *values: int) -> None:
    for i, v in enumerate(values):
        _REC.setdefault(f"{key}.{i}", []).append(int(v))


def _timed(cls, name: str, key: str, extra=None) -> None:
    """Wrap ``cls.name``: record (start, end[, extra(self, args, result)...]) per call."""
    inner = getattr(cls, name)

    @functools.wraps(inner)
    def probe(self, *args):
        t0 = time.monotonic_ns()
        out = inner(self, *args)
        t1 = time.monotonic_ns()
        _rec(key, t0, t1, *(extra(self, args, out) if extra else ()))
        return out

    setattr(cls, name, probe)


def _gc_probe(phase, info) -> None:
    _rec(f"gc_{phase}", time.monotonic_ns(), info.get("generation", -1))


def _switches() -> None:
    for tid in os.listdir("/proc/self/task"):
        try:
            text = Path(f"/proc/self/task/{tid}/status").read_text()
            comm = Path(f"/proc/self/task/{tid}/comm").read_text().strip()
        except OSError:
            continue
        fields = dict(line.split(":", 1) for line in text.splitlines() if ":" in line)
        print(f"thread {tid} {comm}: {fields['nonvoluntary_ctxt_switches'].strip()} involuntary, "
              f"{fields['voluntary_ctxt_switches'].strip()} voluntary context switches", flush=True)


def _install_common() -> None:
    from railslip_msgs_py.ros import hot_path

    inner = hot_path.HotLoop.serve

    def serve(loop):  # (start, end, whether it polled the executor, callbacks served in all)
        t0 = time.monotonic_ns()
        polls = t0 >= loop._next_executor_ns
        inner(loop)
        _rec("serve", t0, time.monotonic_ns(), int(polls), loop.served)
        usage = resource.getrusage(resource.RUSAGE_SELF)  # page faults: what mlockall would spare
        _rec("faults", t0, usage.ru_minflt, usage.ru_majflt)

    hot_path.HotLoop.serve = serve
    _timed(hot_path.HotLoop, "wait_once", "wait", lambda loop, args, out: (int(out),))
    gc.callbacks.append(_gc_probe)


def run_controller(argv: list[str]) -> int:
    from railslip_control.ros import controller_node as M
    from railslip_msgs_py.contract import messages as C

    _install_common()
    inner = M.ControllerNode.on_drive_state

    def on_drive_state(self, msg):
        t0 = time.monotonic_ns()
        inner(self, msg)
        _rec("step", C.stamp_ns(msg), t0, time.monotonic_ns())

    M.ControllerNode.on_drive_state = on_drive_state
    _timed(M.ControllerNode, "publish_diagnostics", "diag")
    _timed(M.ControllerNode, "on_tick", "tick")
    sys.argv = ["controller_node", *argv]
    return M.main()


def run_simulator(argv: list[str]) -> int:
    from railslip_control.runtime import realtime as R
    from railslip_sim.ros import simulator_node as M

    _install_common()
    published, received = R.LoopStats.sample_published, R.LoopStats.command_received

    def sample_published(self, stamp_ns, wall_s):
        published(self, stamp_ns, wall_s)
        _rec("published", stamp_ns, int(wall_s * 1e9))

    def command_received(self, stamp_ns, wall_s):
        ok = received(self, stamp_ns, wall_s)
        _rec("received", stamp_ns, int(wall_s * 1e9), int(ok))
        return ok

    R.LoopStats.sample_published, R.LoopStats.command_received = sample_published, command_received
    _timed(M.SimulatorNode, "advance", "advance")
    _timed(M.SimulatorNode, "publish_sample", "publish")
    sys.argv = ["simulator_node", *argv]
    return M.main()


def _experiments() -> None:
    """Bench-only switches for A/B runs (environment): RAILSLIP_BENCH_MLOCK=1 locks the process's
    memory (mlockall current + future) before the node starts."""
    if os.environ.get("RAILSLIP_BENCH_MLOCK") == "1":
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        if libc.mlockall(1 | 2) != 0:  # MCL_CURRENT | MCL_FUTURE
            raise SystemExit(f"mlockall failed: {os.strerror(ctypes.get_errno())}")
        print("mlockall: current and future pages locked", flush=True)
    if os.environ.get("RAILSLIP_BENCH_MAIN_BOOST") == "1":  # the node's thread one FIFO priority above its middleware's
        from railslip_control.runtime import realtime as R

        inner = R.apply_scheduling

        def apply_scheduling(fifo_priority: int = 0, cpu: int = -1) -> list[str]:
            applied = inner(fifo_priority, cpu)
            if fifo_priority:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(fifo_priority + 1))
                applied.append(f"this thread at {fifo_priority + 1}")
            return applied

        R.apply_scheduling = apply_scheduling


def main() -> int:
    if len(sys.argv) < 3 or sys.argv[1] not in ("controller", "simulator"):  # before the probes go in
        usage = "usage: realtime_trace.py {controller,simulator} OUT.npz --ros-args ...  (the node's own arguments)"
        if len(sys.argv) > 1 and sys.argv[1] in ("-h", "--help"):
            print(f"{usage}\n\n{__doc__.strip()}")
            return 0
        print(f"error: {usage}", file=sys.stderr)
        return 2
    import numpy as np

    _experiments()

    role, out, argv = sys.argv[1], sys.argv[2], sys.argv[3:]
    try:
        return (run_controller if role == "controller" else run_simulator)(argv)
    finally:
        _switches()
        np.savez(out, **{k: np.asarray(v, np.int64) for k, v in _REC.items()})


# -- reading a pair of traces ---------------------------------------------------------------------
def _pairs(trace, key: str):
    import numpy as np

    if f"{key}.0" not in trace:
        return np.zeros((0, 2), np.int64)
    return np.stack([trace[f"{key}.0"], trace[f"{key}.1"]], axis=1)


def _overlaps(intervals, lo: int, hi: int) -> bool:
    import numpy as np

    if not len(intervals):
        return False
    i = np.searchsorted(intervals[:, 0], hi)  # intervals starting before hi
    return bool(i and np.any(intervals[:i, 1][-50:] > lo))


def account(sim_path: str, ctl_path: str, period_ns: int = 1_000_000, limit: int = 12) -> str:
    """The misses of one real-time run, from the simulator's and the controller's traces: lines of text."""
    import numpy as np

    sim, ctl = np.load(sim_path), np.load(ctl_path)
    pub = dict(zip(sim["published.0"].tolist(), sim["published.1"].tolist()))
    recv: dict[int, tuple[int, int]] = {}
    for stamp, wall, ok in zip(sim["received.0"].tolist(), sim["received.1"].tolist(), sim["received.2"].tolist()):
        recv.setdefault(stamp, (wall, ok))
    steps = {s: (t0, t1) for s, t0, t1 in zip(ctl["step.0"].tolist(), ctl["step.1"].tolist(), ctl["step.2"].tolist())}
    serve = _pairs(ctl, "serve")
    polls = serve[ctl["serve.2"] > 0] if len(serve) else serve  # the period work that polled the executor
    diag = _pairs(ctl, "diag")
    gc_t = ctl["gc_start.0"] if "gc_start.0" in ctl else np.zeros(0, np.int64)
    sim_adv = _pairs(sim, "advance")
    stamps = sorted(pub)
    kinds = {"never taken by the controller": 0, "taken late (hop to the controller > 0.8 ms)": 0,
             "controller slow (take -> answer > 0.5 ms)": 0, "answer late on the way back": 0,
             "answer taken after the next tick": 0}
    doing = {"executor poll": 0, "period work": 0, "diagnostics": 0, "GC": 0}
    base = {k: 0 for k in doing}
    lines, misses = [], []
    for name, trace in (("simulator", sim), ("controller", ctl)):
        if "faults.0" in trace and trace["faults.0"].size > 2:
            t, minor, major = trace["faults.0"], trace["faults.1"], trace["faults.2"]
            lines.append(f"  {name}: {int(minor[-1] - minor[1])} minor, {int(major[-1] - major[1])} major page faults "
                         f"in the loop's {(t[-1] - t[1]) / 1e9:.1f} s")
    for s in stamps:
        p = pub[s]
        window = (p - period_ns, p + period_ns)
        flags = {"executor poll": _overlaps(polls, *window), "period work": _overlaps(serve, *window),
                 "diagnostics": _overlaps(diag, *window),
                 "GC": bool(len(gc_t) and np.any((gc_t > window[0]) & (gc_t < window[1])))}
        for k, v in flags.items():
            base[k] += v
        r = recv.get(s)
        if r is not None and r[1]:
            continue
        misses.append(p)
        for k, v in flags.items():
            doing[k] += v
        st = steps.get(s)
        if st is None:
            kind = "never taken by the controller"
        elif st[0] - p > 0.8 * period_ns:
            kind = "taken late (hop to the controller > 0.8 ms)"
        elif st[1] - st[0] > 0.5 * period_ns:
            kind = "controller slow (take -> answer > 0.5 ms)"
        elif r is None:
            kind = "answer late on the way back"
        else:
            kind = "answer taken after the next tick"
        kinds[kind] += 1
        if len(lines) < limit:
            hop1 = f"{(st[0] - p) / 1e3:.0f}" if st else "-"
            work = f"{(st[1] - st[0]) / 1e3:.0f}" if st else "-"
            hop2 = f"{(r[0] - st[1]) / 1e3:.0f}" if (st and r) else "-"
            adv = _overlaps(sim_adv, p, p + period_ns)
            lines.append(f"  miss at t = {(p - pub[stamps[0]]) / 1e9:.3f} s (stamp {s / 1e6:.0f} ms): hop {hop1} us, "
                         f"controller {work} us, back {hop2} us{' (answered late)' if r else ' (no answer)'}; "
                         f"around it: {', '.join(k for k, v in flags.items() if v) or 'nothing of ours'}"
                         f"{', simulator advancing' if adv else ''}")
    n = len(stamps)
    head = [f"{len(misses)} of {n} samples missed ({100 * (1 - len(misses) / max(1, n)):.2f} % answered): "
            + ", ".join(f"{k} {v}" for k, v in kinds.items() if v)]
    head.append("  within +-1 ms of a miss / of any sample: " + ", ".join(
        f"{k} {doing[k]} of {len(misses)} / {100 * base[k] / max(1, n):.1f} %" for k in doing))
    if len(misses) > 1:
        gaps = np.diff(np.asarray(misses)) / 1e6
        head.append(f"  gaps between misses [ms]: min {gaps.min():.0f}, median {np.median(gaps):.0f}, "
                    f"max {gaps.max():.0f}; misses per second of the run: "
                    + " ".join(str(int(c)) for c in np.bincount(((np.asarray(misses) - pub[stamps[0]]) // 1_000_000_000)
                                                             .astype(int))))
        phase = ((np.asarray(misses) - pub[stamps[0]]) % 50_000_000) / 1e6
        head.append(f"  phase of the misses in the 50 ms executor period [ms]: "
                    f"{' '.join(f'{x:.0f}' for x in np.sort(phase)[:30])}")
    return "\n".join(head + lines)


if __name__ == "__main__":
    sys.exit(main())
