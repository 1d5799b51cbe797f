# SPDX-License-Identifier: Apache-2.0
"""Benchmark: the closed loop over DDS (controller and simulator nodes, two processes) beside the
ping-pongs that bound it, measured in one run; real time at 1 kHz with and without a CPU hog; and
lockstep determinism under random process stalls.

    .venv/bin/python tests/bench/bench_dds_lockstep.py [--quick] [--rounds N] [--only pingpong,lockstep,...]

Sections (each process has a timeout; a ping-pong round trip that gets no answer within 1 s is
counted as lost and the ping-pong gives up after 5):

- ``pingpong``: two processes, reliable, depth 10. The issue's baseline: the echo under rclpy's
  SingleThreadedExecutor (``spin()``), the ping in an ``rclpy.spin_once`` loop. ``float64``: one
  std_msgs/Float64 each way (the bare rclpy ping-pong). ``separate``, ``drive_state``, ``lean``: the
  messages one lockstep step of this benchmark moves (no evaluator, so no ground_truth):
  ``separate`` 6 from the simulator (/clock, 4 sensor topics, desired_slip) and 2 back
  (torque_command, controller_state); ``drive_state`` /clock + drive_state, 2 back; ``lean`` one
  JointState each way (drive_state, torque_command: /clock and controller_state every 10th step
  add 0.1 + 0.1). ``... hot``: both ends on railslip_msgs_py.ros.hot_path.HotLoop, as the nodes
  (the ceiling of that loop). ``events``: float64 with the echo under
  rclpy.experimental.EventsExecutor, 20 s timeout (it hung here: reported as such).
- ``lockstep``: the Sec. 3 run (5 000 steps), simulator + controller only, steps/s from the
  simulator's log: separate topics, drive_state, drive_state with /clock and controller_state
  every 10th sample (the lean configuration), and the same with the controller's ``hot_loop``
  false (rclpy's executor); each divided by the float64 ping-pong, by the ping-pong moving the
  same messages, and by the hot ping-pongs, all of the same round; CPU per step of both nodes.
- ``realtime``: the simulator's real-time mode at real_time_factor 1.0 (1 kHz): Sec. 3 (5 s) with
  the separate topics, drive_state and the lean configuration; 30 s of s_d switching between
  +0.1 and -0.1 (the speed stays in 10-32 m/s) with drive_state and lean, lean with a CPU hog
  (``python3 -c 'while True: pass'``), lean with both nodes under SCHED_FIFO 50
  (``realtime.sched_fifo_priority``; needs the privilege), with and without the hog. The
  simulator measures answered %, sample->command latency, its own tick lateness and the slip
  RMS error. Beside them the floor (tests/bench/realtime_floor.py): ``floor: bare ping-pong``,
  the same messages, QoS and real-time options in the same two-process arrangement with nothing
  but an echo, scored by the same rule; ``floor: timer alone``, no DDS, one thread per CPU
  sleeping to the 1 kHz grid. ``--realtime-repeat N`` interleaves N passes; ``--realtime-trace
  DIR`` runs the nodes under tests/bench/realtime_trace.py's probes and prints, per run, where
  each miss was lost and what ran around it.
- ``stalls``: N lockstep Sec. 3 runs (drive_state) while another thread stops the controller or
  the simulator at random for 50-500 ms (SIGSTOP/SIGCONT); each run's traces against the offline
  loop at 1e-9.

The machine is shared: absolute figures move with the load; the ratios are what to compare.
"""

from __future__ import annotations

import argparse
import os
import random
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path[:0] = [str(REPO), str(REPO / "tests"), str(REPO / "tests/bench")]

# -- ping-pongs -----------------------------------------------------------------------------------
_MESSAGES = """
from geometry_msgs.msg import AccelStamped, TwistStamped, Vector3Stamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from railslip_msgs_py.contract import messages as C

def joint(n):
    return C.named_vector_msg(0, tuple(f"f{i}" for i in range(n)), [0.0] * n)

SETS = {  # kind -> (ping messages, trigger last; pong messages, trigger first): what a lockstep step of
    # the benchmark moves (no evaluator runs, so the simulator sends no ground_truth)
    "float64": ([(Float64, "f64_ping", Float64())], [(Float64, "f64_pong", Float64())]),
    "separate": ([(Clock, "/clock", Clock()), (TwistStamped, "vehicle_velocity", C.vehicle_velocity_msg(0, 1.0)),
                  (AccelStamped, "vehicle_acceleration", C.vehicle_acceleration_msg(0, 1.0)),
                  (Vector3Stamped, "motor_current", C.motor_current_msg(0, 1.0)),
                  (Vector3Stamped, "desired_slip", C.desired_slip_msg(0, 0.1)),
                  (JointState, "wheel_speed", C.wheel_speed_msg(0, {"axle_1": 1.0}))],
                 [(JointState, "torque_command", C.torque_command_msg(0, 1.0)),
                  (JointState, "controller_state", joint(len(C.CONTROLLER_STATE_FIELDS)))]),
    "drive_state": ([(Clock, "/clock", Clock()),
                     (JointState, "drive_state", C.drive_state_msg(0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.1, 0.0))],
                    [(JointState, "torque_command", C.torque_command_msg(0, 1.0)),
                     (JointState, "controller_state", joint(len(C.CONTROLLER_STATE_FIELDS)))]),
    # /clock and controller_state every 10th step: one JointState each way (+ 0.1 + 0.1)
    "lean": ([(JointState, "drive_state", C.drive_state_msg(0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.1, 0.0))],
             [(JointState, "torque_command", C.torque_command_msg(0, 1.0))]),
}
SETS["events"] = SETS["float64"]

def schedule(role):  # RAILSLIP_BENCH_SCHED = "PRIORITY:PING_CPU:ECHO_CPU", as the nodes' realtime.* parameters
    import os
    spec = os.environ.get("RAILSLIP_BENCH_SCHED")
    if spec:
        from railslip_control.runtime.realtime import apply_scheduling
        prio, ping_cpu, echo_cpu = (int(x) for x in spec.split(":"))
        apply_scheduling(prio, ping_cpu if role == "ping" else echo_cpu)
"""

ECHO = _MESSAGES + """
import sys
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from railslip_msgs_py.ros.qos import control_qos

kind, hot = sys.argv[1], len(sys.argv) > 2 and sys.argv[2] == "hot"
ping, pong = SETS[kind]
rclpy.init()
node = rclpy.create_node("bench_echo")
schedule("echo")
pubs = [(node.create_publisher(t, name, control_qos()), msg) for t, name, msg in pong]

def on_trigger(_msg):
    for pub, msg in pubs:
        pub.publish(msg)

if hot:
    from rclpy.task import Future
    from railslip_msgs_py.ros.hot_path import HotCallbackGroup, HotLoop
    group = HotCallbackGroup()
subs = [node.create_subscription(t, name, on_trigger if i == len(ping) - 1 else (lambda m: None), control_qos(),
                                 callback_group=group if hot else None)
        for i, (t, name, _) in enumerate(ping)]
if hot:  # the echo on the controller's hot loop (railslip_msgs_py/ros/hot_path.py)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        HotLoop(node, executor, lambda: subs, 0.01).run(Future())
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    sys.exit(0)
if kind == "events":
    from rclpy.experimental import EventsExecutor
    executor = EventsExecutor()
else:
    executor = SingleThreadedExecutor()
executor.add_node(node)
try:
    executor.spin()
except (KeyboardInterrupt, ExternalShutdownException):
    pass
"""

PING = _MESSAGES + """
import sys, time
import rclpy
from railslip_msgs_py.ros.qos import control_qos

kind, n, hot = sys.argv[1], int(sys.argv[2]), sys.argv[3] == "hot"
ping, pong = SETS[kind]
rclpy.init()
node = rclpy.create_node("bench_ping")
schedule("ping")
pubs = [(node.create_publisher(t, name, control_qos()), msg) for t, name, msg in ping]
got = [0]

def on_answer(_msg):
    got[0] += 1

if hot:  # the simulator's way: a wait set of the answers alone (railslip_msgs_py/ros/hot_path.py)
    from rclpy.executors import SingleThreadedExecutor
    from railslip_msgs_py.ros.hot_path import HotCallbackGroup, HotLoop
    group = HotCallbackGroup()
subs = [node.create_subscription(t, name, on_answer if i == 0 else (lambda m: None), control_qos(),
                                 callback_group=group if hot else None) for i, (t, name, _) in enumerate(pong)]
if hot:
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    loop = HotLoop(node, executor, lambda: subs, 0.01)
    spin = lambda timeout_sec: loop.wait_once(int(timeout_sec * 1e9))
else:
    spin = lambda timeout_sec: rclpy.spin_once(node, timeout_sec=timeout_sec)
end = time.monotonic() + 20.0
while not all(p.get_subscription_count() for p, _ in pubs) or not all(node.count_publishers(nm) for _, nm, _ in pong):
    spin(0.05)
    if time.monotonic() > end:
        print("RESULT discovery-timeout"); sys.exit(1)
time.sleep(0.5)
lost = 0

latency_ns = []

def round_trip():
    global lost
    want = got[0] + 1
    start = time.perf_counter_ns()
    for pub, msg in pubs:
        pub.publish(msg)
    deadline = time.monotonic() + 1.0
    while got[0] < want:
        spin(0.1)
        if time.monotonic() > deadline:
            lost += 1
            got[0] = want  # a late answer would be counted for the next round trip
            return False
    latency_ns.append(time.perf_counter_ns() - start)
    return True

for _ in range(50):  # warm up
    round_trip()
    if lost >= 5:
        print("RESULT no-answers"); sys.exit(1)
latency_ns.clear()
t0 = time.perf_counter()
for _ in range(n):
    round_trip()
    if lost >= 5:
        print("RESULT no-answers"); sys.exit(1)
print(f"RESULT {n / (time.perf_counter() - t0):.1f} lost {lost}")
import numpy as np
lat = np.asarray(latency_ns) * 1e-6
print("LATENCY " + " ".join(f"{q:g}:{np.percentile(lat, q):.3f}" for q in (50, 90, 99, 99.9)) + f" max:{lat.max():.3f}")
"""


def _env(domain: int) -> dict:
    # RAILSLIP_BENCH_DISCOVERY_RANGE: another range for an A/B run (e.g. SUBNET with a UDP-only Fast DDS profile)
    return dict(os.environ, ROS_DOMAIN_ID=str(domain),
                ROS_AUTOMATIC_DISCOVERY_RANGE=os.environ.get("RAILSLIP_BENCH_DISCOVERY_RANGE", "LOCALHOST"),
                PYTHONPATH=str(REPO), PYTHONUNBUFFERED="1")


def _end(proc: subprocess.Popen, timeout_s: float = 5.0) -> str:
    """SIGINT, then SIGTERM, then SIGKILL: what it took to end the process."""
    import signal

    for sig, name in ((signal.SIGINT, "SIGINT"), (signal.SIGTERM, "SIGTERM")):
        if proc.poll() is not None:
            return "exited"
        proc.send_signal(sig)
        try:
            proc.wait(timeout_s)
            return f"ended by {name}"
        except subprocess.TimeoutExpired:
            continue
    proc.kill()
    proc.wait()
    return "needed SIGKILL"


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of a running process (/proc/PID/stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def wait_idle(pid: int, timeout_s: float = 60.0) -> tuple[float, float]:
    """Wait until a process that is starting up goes idle (< 10 % of a CPU over 0.5 s); return
    (its CPU seconds then, its idle CPU rate [CPU s per s]). CPU time, unlike wall time, hardly
    moves with the load others put on the machine: the per-step CPU figures are the steady ones."""
    end = time.monotonic() + timeout_s
    while True:
        a = cpu_s(pid)
        time.sleep(0.5)
        b = cpu_s(pid)
        if b - a < 0.05 or time.monotonic() > end:
            return b, (b - a) / 0.5


def ping_pong(kind: str, domain: int, n: int, timeout_s: float = 60.0,
              idle_timeout_s: float = 60.0, hot: bool = False, sched: str = "") -> tuple[float | None, float, str]:
    """(round trips/s or None, the echo's CPU us per round trip, note with the round-trip latency
    percentiles). ``hot``: both ends wait on a hot loop (railslip_msgs_py.ros.hot_path.HotLoop)
    instead of rclpy's executor. ``sched``: "PRIORITY:PING_CPU:ECHO_CPU", both ends' SCHED_FIFO
    priority and CPU (as the nodes' realtime.* parameters; "" = the default scheduling)."""
    env = _env(domain)
    if sched:
        env["RAILSLIP_BENCH_SCHED"] = sched
    echo = subprocess.Popen([sys.executable, "-c", ECHO, kind, "hot" if hot else "executor"], env=env,
                            stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    cpu = float("nan")
    try:
        c0, idle = wait_idle(echo.pid, idle_timeout_s)
        t0 = time.monotonic()
        out = subprocess.run([sys.executable, "-c", PING, kind, str(n), "hot" if hot else "executor"], env=env,
                             capture_output=True, text=True,
                             timeout=timeout_s).stdout
        if echo.poll() is None:
            cpu = (cpu_s(echo.pid) - c0 - idle * (time.monotonic() - t0)) / (n + 50) * 1e6
    except subprocess.TimeoutExpired:
        out = "RESULT timeout"
    finally:
        ended = _end(echo)
    match = re.search(r"RESULT ([\d.]+) lost (\d+)", out)
    if not match:
        reason = (re.search(r"RESULT (\S+)", out) or [None, "no output"])[1]
        return None, cpu, f"{reason}; echo {ended}"
    lat = re.search(r"LATENCY (.*)", out)
    dist = "round trip ms " + lat.group(1).replace(":", " ") if lat else "no latency"
    return float(match.group(1)), cpu, f"{match.group(2)} lost; echo {ended}; {dist}"


# -- the closed loop --------------------------------------------------------------------------
def _node(module: str, params: Path, *overrides: str, trace: Path | None = None) -> list[str]:
    """The node's command line; ``trace``: under tests/bench/realtime_trace.py's probes, writing there."""
    if trace is None:
        cmd = [sys.executable, "-m", module]
    else:
        role = "controller" if "controller" in module else "simulator"
        cmd = [sys.executable, str(REPO / "tests/bench/realtime_trace.py"), role, str(trace)]
    cmd += ["--ros-args", "--params-file", str(params)]
    for item in overrides:
        cmd += ["-p", item]
    return cmd


def closed_loop(domain: int, scenario: Path, inputs: str, mode: str = "lockstep", timeout_s: float = 300.0,
                controller: tuple[str, ...] = (), simulator: tuple[str, ...] = (),
                trace: Path | None = None) -> tuple[str, float]:
    """Run simulator + controller; return (the simulator's log, the controller's CPU seconds
    during the run less its idle rate). ``trace``: both nodes under realtime_trace.py's probes,
    their traces in ``trace``/sim.npz and ctl.npz (the controller's output in ctl.log)."""
    env = _env(domain)
    ctl_out = open(trace / "ctl.log", "w") if trace else subprocess.DEVNULL
    ctl = subprocess.Popen(_node("railslip_control.ros.controller_node", REPO / "config/ep07_theorem3.yaml",
                                 "start_enabled:=true", "use_sim_time:=true", "require_desired_slip:=true",
                                 f"input_topics:={inputs}", *controller, trace=trace and trace / "ctl.npz"),
                           env=env, stdout=ctl_out, stderr=subprocess.STDOUT if trace else subprocess.DEVNULL)
    cpu = float("nan")
    try:
        c0, idle = wait_idle(ctl.pid)
        t0 = time.monotonic()
        sim = subprocess.run(_node("railslip_sim.ros.simulator_node", scenario, f"mode:={mode}", f"inputs:={inputs}",
                                   *simulator, trace=trace and trace / "sim.npz"),
                             env=env, capture_output=True, text=True, timeout=timeout_s)
        if ctl.poll() is None:
            cpu = cpu_s(ctl.pid) - c0 - idle * (time.monotonic() - t0)
        return sim.stdout + sim.stderr, cpu
    except subprocess.TimeoutExpired as exc:
        return f"TIMEOUT after {timeout_s:g} s\n{exc.stdout or ''}", cpu
    finally:
        _end(ctl)
        if trace:
            ctl_out.close()


def floor_loop(domain: int, samples: int, plant_sched: str, echo_sched: str, dma: int, timeout_s: float = 120.0,
               trace: Path | None = None) -> str:
    """The bare ping-pong of the real-time arrangement (tests/bench/realtime_floor.py): the
    plant's log, whose ``realtime:`` line has the simulator's format and scoring rule.
    ``*_sched``: "PRIORITY:CPU" ("" = default scheduling); ``dma``: the wake-up latency request
    (-1 = off); ``trace``: per-sample times in ``trace``/floor_plant.npz, floor_echo.npz."""
    script = str(REPO / "tests/bench/realtime_floor.py")
    env = _env(domain)

    def opts(sched: str, role: str) -> list[str]:
        return (["--sched", sched] if sched else []) + ["--dma", str(dma)] + (
            ["--trace", str(trace / f"floor_{role}.npz")] if trace else [])

    echo = subprocess.Popen([sys.executable, script, "echo", *opts(echo_sched, "echo")], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_idle(echo.pid)
        out = subprocess.run([sys.executable, script, "plant", "--samples", str(samples), *opts(plant_sched, "plant")],
                             env=env, capture_output=True, text=True, timeout=timeout_s)
        return out.stdout + out.stderr
    except subprocess.TimeoutExpired as exc:
        return f"TIMEOUT after {timeout_s:g} s\n{exc.stdout or ''}"
    finally:
        _end(echo)


def timer_floor(samples: int, sched: tuple[str, str], dma: int, timeout_s: float = 120.0) -> list[str]:
    """realtime_floor.py ``timer`` on both CPUs at once (``sched``: "PRIORITY:CPU" for each): their lines."""
    script = str(REPO / "tests/bench/realtime_floor.py")
    procs = [subprocess.Popen([sys.executable, script, "timer", "--samples", str(samples), "--dma", str(dma)]
                              + (["--sched", s] if s else []), env=_env(0), stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True) for s in sched]
    out = []
    for proc in procs:
        try:
            out.append(proc.communicate(timeout=timeout_s)[0].strip())
        except subprocess.TimeoutExpired:
            proc.kill()
            out.append("timer floor: timeout")
    return out


def floor_account(trace: Path, period_ns: int = 1_000_000) -> str:
    """The floor's misses: per missed sample the hop to the echo, the echo's answer and the hop back."""
    import numpy as np

    plant, echo = np.load(trace / "floor_plant.npz"), np.load(trace / "floor_echo.npz")
    pub, recv, late = plant["pub_ns"], plant["recv_ns"], plant["late_ns"]
    take, answer = echo["take_ns"], echo["answer_ns"]
    take = np.pad(take, (0, max(0, pub.size - take.size)))[:pub.size]
    answer = np.pad(answer, (0, max(0, pub.size - answer.size)))[:pub.size]
    miss = np.flatnonzero(recv == 0)
    never = int(np.sum(take[miss] == 0))
    lines = [f"floor: {miss.size} of {pub.size} missed: {never} never taken by the echo, "
             f"{int(np.sum(late[miss] > 0))} answered late, {int(np.sum((late[miss] == 0) & (take[miss] > 0)))} "
             "taken but the answer never came"]
    ok = recv > 0
    for name, a, b in (("hop to the echo", pub, take), ("echo", take, answer), ("hop back", answer, recv)):
        d = (b[ok] - a[ok]) / 1e3
        dm = (np.where(late[miss] > 0, late[miss], 0) if name == "hop back" else b[miss]) - a[miss]
        dm = dm[(b[miss] > 0) if name != "hop back" else (late[miss] > 0) & (answer[miss] > 0)] / 1e3
        lines.append(f"  {name}: answered samples p50 {np.percentile(d, 50):.0f} us p99.9 {np.percentile(d, 99.9):.0f} us"
                     + (f"; missed samples median {np.median(dm):.0f} us max {dm.max():.0f} us" if dm.size else ""))
    if miss.size:
        lines.append("  missed at t [s]: " + " ".join(f"{(pub[k] - pub[0]) / 1e9:.3f}" for k in miss[:30]))
    return "\n".join(lines)


def simulator_cpu_us(log: str) -> float:
    match = re.search(r"simulator CPU [\d.]+ s \((\d+) us/step\)", log)
    return float(match.group(1)) if match else float("nan")


def steps_per_s(log: str) -> float | None:
    match = re.search(r"(\d+) steps/s", log)
    return float(match.group(1)) if match else None


_NUM = r"([\d.]+|nan)"
REALTIME = re.compile(rf"answered in time {_NUM} %.*latency p50 {_NUM} ms p90 {_NUM} ms p99 {_NUM} ms p99.9 {_NUM} ms, "
                      rf"tick lateness p50 {_NUM} ms p99 {_NUM} ms max {_NUM} ms, overruns (\d+) periods, "
                      rf"slip RMS error {_NUM}")


def realtime_figures(log: str) -> dict | None:
    match = REALTIME.search(log)
    if not match:
        return None
    keys = ("answered_pct", "latency_p50_ms", "latency_p90_ms", "latency_p99_ms", "latency_p999_ms",
            "lateness_p50_ms", "lateness_p99_ms",
            "lateness_max_ms", "overrun_periods", "slip_rms")
    return dict(zip(keys, map(float, match.groups())))


def scenario_file(tmp: Path, name: str, **extra) -> Path:
    import yaml

    doc = yaml.safe_load((REPO / "config/ep07_sec3.yaml").read_text())
    doc["/**"]["ros__parameters"].update(extra)
    path = tmp / f"{name}.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


# the lockstep rows: (name, inputs, the ping-pong moving the same messages, controller args, simulator args)
LEAN_CTL, LEAN_SIM = ("state_publish_every:=10",), ("clock_publish_every:=10",)  # the stamps carry the time
# both nodes under SCHED_FIFO 50, the controller on CPU 1 and the simulator on CPU 0 (realtime.*):
# each process's threads stay on their core (docs/benchmarks.md: the migrations cost the most)
FIFO_CTL, FIFO_SIM = ("realtime.sched_fifo_priority:=50", "realtime.cpu:=1"), ("realtime.sched_fifo_priority:=50",
                                                                              "realtime.cpu:=0")
PIN_CTL, PIN_SIM = ("realtime.cpu:=1",), ("realtime.cpu:=0",)
DMA = ("realtime.cpu_dma_latency_us:=0",)  # idle CPUs poll instead of halting (PM QoS; needs root or the file's group)
LOCKSTEP = (("separate topics", "separate", "separate", (), ()),
            ("drive_state", "drive_state", "drive_state", (), ()),
            ("drive_state, /clock + controller_state every 10th", "drive_state", "lean", LEAN_CTL, LEAN_SIM),
            ("... the same, controller hot_loop false", "drive_state", "lean", LEAN_CTL + ("hot_loop:=false",),
             LEAN_SIM),
            ("... lean, pinned (controller CPU 1, simulator CPU 0)", "drive_state", "lean", LEAN_CTL + PIN_CTL,
             LEAN_SIM + PIN_SIM),
            ("... lean, SCHED_FIFO 50 + pinned", "drive_state", "lean", LEAN_CTL + FIFO_CTL, LEAN_SIM + FIFO_SIM),
            ("... lean, SCHED_FIFO 50 + pinned + cpu_dma_latency 0", "drive_state", "lean", LEAN_CTL + FIFO_CTL + DMA,
             LEAN_SIM + FIFO_SIM + DMA))
# the ping-pongs: (name, message set, both ends on a hot loop)
# (name, message set, both ends on a hot loop, scheduling "PRIORITY:PING_CPU:ECHO_CPU")
PINGS = (("float64", "float64", False, ""), ("separate", "separate", False, ""),
         ("drive_state", "drive_state", False, ""), ("lean", "lean", False, ""), ("float64 hot", "float64", True, ""),
         ("lean hot", "lean", True, ""), ("lean hot FIFO+pinned", "lean", True, "50:0:1"))

SWITCHING_30S = {"duration_s": 30.0,
                 "slip_profile_t_s": [0.0, 6.0, 7.0, 11.0, 12.0, 18.0, 19.0, 23.0, 24.0, 30.0],
                 "slip_profile_s_d": [0.1, 0.1, -0.1, -0.1, 0.1, 0.1, -0.1, -0.1, 0.1, 0.1]}


def stalled_runs(runs: int, domains) -> list[tuple[bool, float, int]]:
    """(equal to offline at 1e-9, max |slip difference|, stalls) per run."""
    import numpy as np
    from cases import CONFIG, run_case
    from stalls import Staller

    from railslip_sim.ros.dds_experiment import run_ros

    offline, _, _ = run_case("theorem3")
    out = []
    for i in range(runs):
        staller = Staller(seed=1000 + i)
        with tempfile.TemporaryDirectory() as tmp:
            try:
                traces, _ = run_ros(CONFIG / "ep07_sec3.yaml", CONFIG / "ep07_theorem3.yaml", Path(tmp) / "run",
                                    record=False, inputs="drive_state", domain_id=next(domains),
                                    on_running=staller.start, timeout_s=300.0)
            except RuntimeError as exc:
                print(f"  run {i + 1}: failed: {exc}", flush=True)
                out.append((False, float("nan"), len(staller.stalls)))
                continue
            finally:
                staller.stop()
        same = traces["t_s"].size == offline["t_s"].size
        diff = float(np.max(np.abs(traces["slip"] - offline["slip"]))) if same else float("inf")
        torque = float(np.max(np.abs(traces["torque_command_nm"] - offline["torque_command_nm"]))) if same else 0.0
        out.append((same and diff <= 1e-9 and torque <= 1e-6, diff, len(staller.stalls)))
        sizes = "" if same else f" ({traces['t_s'].size} samples against the offline {offline['t_s'].size})"
        print(f"  run {i + 1}: {len(staller.stalls)} stalls ({sum(s for _, s in staller.stalls):.1f} s), "
              f"max |slip - offline| {diff:.2e}, max |torque - offline| {torque:.2e} N m{sizes}", flush=True)
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer round trips, 10 s real-time run, 3 stalled runs")
    parser.add_argument("--only", default="pingpong,lockstep,realtime,stalls")
    parser.add_argument("--rounds", type=int, default=None, help="ping-pong + lockstep rounds (default 3, quick 1)")
    parser.add_argument("--domains", default="51-60", help="ROS domains to use, FIRST-LAST")
    parser.add_argument("--realtime-rows", default="", help="only the real-time rows whose name holds one of these "
                        "comma-separated words (e.g. 'pinned,hog'; separated by '|' when a word holds a comma; "
                        "a word ending in '$': the name ends with it)")
    parser.add_argument("--realtime-repeat", type=int, default=1, help="run the real-time rows this many times, "
                        "interleaved (every other pass in reverse order)")
    parser.add_argument("--realtime-trace", default="", help="a folder: trace the real-time runs "
                        "(tests/bench/realtime_trace.py, realtime_floor.py --trace) and print where the misses are")
    parser.add_argument("--heartbeat-ms", type=int, default=0, help="every process of the run gets Fast DDS's writer "
                        "heartbeat at this period: a copy of config/dds/fastdds_profiles.xml with it (0: the shipped file)")
    args = parser.parse_args()
    if args.heartbeat_ms:
        from railslip_msgs_py.ros.qos import shipped_dds_profile

        sec, ms = divmod(args.heartbeat_ms, 1000)
        text = re.sub(r"<sec>\d+</sec>(\s*)<nanosec>\d+</nanosec>", rf"<sec>{sec}</sec>\g<1><nanosec>{ms * 1_000_000}</nanosec>",
                      shipped_dds_profile().read_text())
        profile = Path(tempfile.mkdtemp()) / f"heartbeat_{args.heartbeat_ms}ms.xml"
        profile.write_text(text)
        os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)  # before this process's own rclpy.init
        print(f"Fast DDS writer heartbeat {args.heartbeat_ms} ms ({profile})", flush=True)
    first, last = (int(x) for x in args.domains.split("-"))
    domains = iter([first + (i % (last - first + 1)) for i in range(10_000)])
    os.environ["RAILSLIP_TEST_DOMAINS"] = args.domains
    only = set(args.only.split(","))
    n = 1000 if args.quick else 3000
    load = os.getloadavg()
    print(f"load average at start: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} ({os.cpu_count()} CPUs)", flush=True)
    rounds = args.rounds or (1 if args.quick else 3)
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        if only & {"pingpong", "lockstep"}:
            # interleaved rounds: each lockstep figure is divided by the ping-pongs of its own round
            ratios: dict[str, list[float]] = {}
            for r in range(rounds):
                ping: dict[str, float | None] = {}
                echo_cpu: dict[str, float] = {}
                for name, kind, hot, sched in PINGS:
                    rate, echo_cpu[name], note = ping_pong(kind, next(domains), n, hot=hot, sched=sched)
                    ping[name] = rate
                    ratios.setdefault(f"ping-pong {name} round trips/s", []).append(rate or float("nan"))
                    print(f"[round {r + 1}] ping-pong {name:20s}: {rate or 0:8.0f} round trips/s, echo CPU "
                          f"{echo_cpu[name]:5.0f} us per round trip ({note})", flush=True)
                if "lockstep" not in only:
                    continue
                for name, inputs, same, ctl_args, sim_args in LOCKSTEP:
                    log, ctl_cpu = closed_loop(next(domains), REPO / "config/ep07_sec3.yaml", inputs,
                                               controller=ctl_args, simulator=sim_args)
                    rate = steps_per_s(log)
                    if rate is None:
                        print(f"[round {r + 1}] lockstep {name}: no result\n{log[-1500:]}", flush=True)
                        continue
                    ctl_us = ctl_cpu / 5000 * 1e6
                    row = {"steps/s": rate, "controller CPU us/step": ctl_us,
                           "simulator CPU us/step": simulator_cpu_us(log),
                           "/ float64 ping-pong": rate / (ping["float64"] or float("nan")),
                           f"/ {same} ping-pong (same messages)": rate / (ping[same] or float("nan")),
                           "/ float64 hot ping-pong": rate / (ping["float64 hot"] or float("nan")),
                           "controller CPU / echo CPU (same messages)": ctl_us / echo_cpu[same]}
                    if same == "lean":
                        row["/ lean hot ping-pong"] = rate / (ping["lean hot"] or float("nan"))
                        row["/ lean hot FIFO+pinned ping-pong"] = rate / (ping["lean hot FIFO+pinned"] or float("nan"))
                    for key, value in row.items():
                        ratios.setdefault(f"lockstep {name}: {key}", []).append(value)
                    print(f"[round {r + 1}] lockstep Sec. 3, {name}: " + ", ".join(
                        f"{key} {value:.2f}" if key.startswith("/") or "CPU /" in key else f"{key} {value:.0f}"
                        for key, value in row.items()), flush=True)
            if "pingpong" in only:
                rate, _, note = ping_pong("events", next(domains), 300, timeout_s=20.0, idle_timeout_s=5.0)
                print(f"ping-pong events (EventsExecutor echo): "
                      f"{'%.0f round trips/s' % rate if rate else 'no result'} ({note})", flush=True)
            for name, values in ratios.items():
                print(f"median of {len(values)} rounds, {name}: {statistics.median(values):.2f} "
                      f"(rounds: {', '.join(f'{v:.2f}' for v in values)})", flush=True)
        if "realtime" in only:
            long_run = scenario_file(tmp, "switching", **{**SWITCHING_30S, **({"duration_s": 10.0} if args.quick else {})})
            span = "10" if args.quick else "30"
            fifo = (("realtime.sched_fifo_priority:=50",), ("realtime.sched_fifo_priority:=50",))
            lean = (LEAN_CTL, LEAN_SIM)
            lean_fifo = (LEAN_CTL + fifo[0], LEAN_SIM + fifo[1])
            sec3 = REPO / "config/ep07_sec3.yaml"
            runs = [("Sec. 3 (5 s), separate topics", sec3, "separate", False, ((), ())),
                    ("Sec. 3 (5 s), drive_state", sec3, "drive_state", False, ((), ())),
                    ("Sec. 3 (5 s), drive_state, /clock + controller_state every 10th", sec3, "drive_state", False,
                     lean),
                    (f"switching s_d ({span} s), drive_state", long_run, "drive_state", False, ((), ())),
                    (f"switching s_d ({span} s), lean", long_run, "drive_state", False, lean),
                    (f"switching s_d ({span} s), lean, CPU hog", long_run, "drive_state", True, lean),
                    (f"switching s_d ({span} s), lean, SCHED_FIFO 50", long_run, "drive_state", False, lean_fifo),
                    (f"switching s_d ({span} s), lean, SCHED_FIFO 50, CPU hog", long_run, "drive_state", True,
                     lean_fifo),
                    (f"switching s_d ({span} s), lean, pinned", long_run, "drive_state", False,
                     (LEAN_CTL + PIN_CTL, LEAN_SIM + PIN_SIM)),
                    (f"switching s_d ({span} s), lean, SCHED_FIFO 50 + pinned", long_run, "drive_state", False,
                     (LEAN_CTL + FIFO_CTL, LEAN_SIM + FIFO_SIM)),
                    (f"switching s_d ({span} s), lean, SCHED_FIFO 50 + pinned, CPU hog", long_run, "drive_state",
                     True, (LEAN_CTL + FIFO_CTL, LEAN_SIM + FIFO_SIM)),
                    (f"switching s_d ({span} s), lean, cpu_dma_latency 0", long_run, "drive_state", False,
                     (LEAN_CTL + DMA, LEAN_SIM + DMA)),
                    (f"switching s_d ({span} s), lean, SCHED_FIFO 50 + pinned + cpu_dma_latency 0", long_run,
                     "drive_state", False, (LEAN_CTL + FIFO_CTL + DMA, LEAN_SIM + FIFO_SIM + DMA)),
                    (f"switching s_d ({span} s), lean, SCHED_FIFO 50 + pinned + cpu_dma_latency 0, CPU hog", long_run,
                     "drive_state", True, (LEAN_CTL + FIFO_CTL + DMA, LEAN_SIM + FIFO_SIM + DMA))]
            # the floor (tests/bench/realtime_floor.py): a bare ping-pong of the same messages in the same
            # arrangement, scored by the same rule; (plant "PRIORITY:CPU", echo "PRIORITY:CPU", dma)
            fifo_pin_dma, fifo_pin, default = ("50:0", "50:1", 0), ("50:0", "50:1", -1), ("", "", -1)
            runs += [(f"floor: bare ping-pong ({span} s), SCHED_FIFO 50 + pinned + cpu_dma_latency 0", None, "floor",
                      False, fifo_pin_dma),
                     (f"floor: bare ping-pong ({span} s), SCHED_FIFO 50 + pinned + cpu_dma_latency 0, CPU hog", None,
                      "floor", True, fifo_pin_dma),
                     (f"floor: bare ping-pong ({span} s), SCHED_FIFO 50 + pinned", None, "floor", False, fifo_pin),
                     (f"floor: bare ping-pong ({span} s), default scheduling", None, "floor", False, default)]
            runs += [(f"floor: timer alone, no DDS ({span} s, one per CPU), SCHED_FIFO 50 + pinned + "
                      "cpu_dma_latency 0", None, "timer", False, fifo_pin_dma),
                     (f"floor: timer alone, no DDS ({span} s, one per CPU), SCHED_FIFO 50 + pinned + "
                      "cpu_dma_latency 0, CPU hog", None, "timer", True, fifo_pin_dma)]
            if args.realtime_rows:
                keys = [k for k in args.realtime_rows.split("|" if "|" in args.realtime_rows else ",") if k]
                runs = [run for run in runs if any(run[0].endswith(key[:-1]) if key.endswith("$") else key in run[0]
                                                   for key in keys)]
            # --realtime-repeat N: the rows N times, interleaved, every other pass in reverse order
            runs = [run for i in range(args.realtime_repeat) for run in (runs if i % 2 == 0 else runs[::-1])]
            figures: dict[str, list[dict]] = {}
            for i, (name, scenario, inputs, hog, (ctl_args, sim_args, *dma)) in enumerate(runs):
                trace = None
                if args.realtime_trace:
                    trace = Path(args.realtime_trace) / f"run{i + 1:02d}"
                    trace.mkdir(parents=True, exist_ok=True)
                hog_proc = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if hog else None
                try:
                    if inputs == "timer":
                        for line in timer_floor(10_000 if args.quick else 30_000, (ctl_args, sim_args), dma[0]):
                            print(f"realtime 1 kHz, {name}: {line}", flush=True)
                        continue
                    if scenario is None:
                        log = floor_loop(next(domains), 10_000 if args.quick else 30_000, ctl_args, sim_args, dma[0],
                                         trace=trace)
                    else:
                        log, _ = closed_loop(next(domains), scenario, inputs, mode="realtime", controller=ctl_args,
                                             simulator=sim_args, trace=trace)
                finally:
                    if hog_proc is not None:
                        hog_proc.kill()
                        hog_proc.wait()
                fig = realtime_figures(log)
                if fig is None:
                    print(f"realtime {name}: no result\n{log[-1500:]}", flush=True)
                    continue
                figures.setdefault(name, []).append(fig)
                if trace is not None:
                    try:
                        from realtime_trace import account
                        print(floor_account(trace) if scenario is None else account(str(trace / "sim.npz"),
                                                                                    str(trace / "ctl.npz")), flush=True)
                    except (OSError, KeyError, ValueError) as exc:
                        print(f"  (no account of the misses: {exc})", flush=True)
                print(f"realtime 1 kHz, {name}: answered {fig['answered_pct']:.2f} %, sample->command p50 "
                      f"{fig['latency_p50_ms']:.2f} ms p90 {fig['latency_p90_ms']:.2f} ms p99 {fig['latency_p99_ms']:.2f} ms "
                      f"p99.9 {fig['latency_p999_ms']:.2f} ms, slip RMS error "
                      f"{fig['slip_rms']:.4f}; simulator tick lateness p50 {fig['lateness_p50_ms']:.2f} ms p99 "
                      f"{fig['lateness_p99_ms']:.2f} ms max {fig['lateness_max_ms']:.1f} ms, "
                      f"{fig['overrun_periods']:.0f} periods overrun (load {os.getloadavg()[0]:.2f})", flush=True)
            if args.realtime_repeat > 1:
                for name, figs in figures.items():
                    print(f"realtime {name}: answered " + ", ".join(f"{f['answered_pct']:.2f}" for f in figs)
                          + f" % in {len(figs)} runs (median {statistics.median(f['answered_pct'] for f in figs):.2f} %)",
                          flush=True)
        if "stalls" in only:
            runs = 3 if args.quick else 10
            print(f"lockstep under random SIGSTOP/SIGCONT stalls (50-500 ms), {runs} runs:", flush=True)
            results = stalled_runs(runs, domains)
            print(f"lockstep == offline (1e-9) under stalls: {sum(ok for ok, _, _ in results)} of {runs} runs, "
                  f"{sum(k for _, _, k in results)} stalls in all", flush=True)
    load = os.getloadavg()
    print(f"load average at end: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    return 0


if __name__ == "__main__":
    random.seed()
    sys.exit(main())
