# SPDX-License-Identifier: Apache-2.0
"""The closed loop over DDS: the controller node and the simulator node as two OS processes.

    ros2 run railslip closed_loop [--scenario config/ep07_sec3.yaml]
                                  [--controller config/ep07_theorem3.yaml]
                                  [--mode lockstep|realtime] [--out runs]

Starts ``railslip_control.ros.controller_node`` and ``railslip_sim.ros.simulator_node`` with the two
parameter files, watches the run from this process (progress on stderr), and when the scenario
ends writes ``<out>/<timestamp>_<law>_ros/`` with the metrics, traces, both parameter files,
both nodes' logs and the Figs. 4-7 style plots, and prints the metrics.

The processes get their own ROS domain (``--domain-id``, default ``ROS_DOMAIN_ID`` if set, else random in 20..99) and
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` so a run never talks to a real drive on the network.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

from railslip_control.paths import config_dir
from railslip_control.runtime.parameters import load_params_file
from railslip_sim.evaluation.metrics import run_metrics
from railslip_sim.evaluation.trace_assembly import TraceAssembler
from railslip_sim.scenarios.experiment import _progress_bar, new_run_dir, save_run
from railslip_sim.scenarios.loader import load_scenario
from railslip_sim.cli import file_errors_as_one_line


def node_command(module: str, params_file: Path, *overrides: str) -> list[str]:
    cmd = [sys.executable, "-m", module, "--ros-args", "--params-file", str(params_file)]
    for item in overrides:
        cmd += ["-p", item]
    return cmd


def default_domain_id() -> int:
    """The ROS domain a run uses when none is given: ``ROS_DOMAIN_ID`` if the environment sets it (so
    a user, or a test run confined to its own domains, keeps the nodes where it expects them), else a
    random one in 20..99 so that two runs on one machine rarely meet."""
    given = os.environ.get("ROS_DOMAIN_ID", "").strip()
    return int(given) if given.isdigit() else random.randint(20, 99)


def isolated_env(domain_id: int) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    repo = str(Path(__file__).resolve().parents[2])
    if (Path(repo) / "railslip_control").is_dir():  # running from a checkout
        env["PYTHONPATH"] = repo + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


class Monitor:
    """An rclpy node in this process that collects ground truth, controller state and commands."""

    def __init__(self) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import Vector3Stamped
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from sensor_msgs.msg import JointState

        from railslip_msgs_py.contract import messages as C
        from railslip_msgs_py.ros import node_main

        self.rclpy = rclpy
        node_main.init(signal_handler_options=SignalHandlerOptions.NO)  # main() owns SIGINT/SIGTERM
        self.node = rclpy.create_node("railslip_monitor")
        self.assembler = TraceAssembler()
        self.latest_ns = 0
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=ReliabilityPolicy.RELIABLE)
        a = self.assembler

        self.received = 0  # messages handled (drain() waits until they stop coming)

        def on_truth(msg):
            self.received += 1
            stamp = C.stamp_ns(msg)
            a.add_ground_truth(stamp, C.named_vector_from_msg(msg))
            self.latest_ns = max(self.latest_ns, stamp)

        self.node.create_subscription(JointState, C.GROUND_TRUTH, on_truth, qos)
        self.node.create_subscription(JointState, C.CONTROLLER_STATE, lambda m: a.add_controller_state(
            C.stamp_ns(m), C.named_vector_from_msg(m)), qos)
        self.node.create_subscription(JointState, C.TORQUE_COMMAND, lambda m: a.add_torque_command(
            C.stamp_ns(m), C.torque_command_from_msg(m).value), qos)
        self.node.create_subscription(Vector3Stamped, C.DESIRED_SLIP, lambda m: a.add_desired_slip(
            C.stamp_ns(m), C.desired_slip_from_msg(m).value), qos)
        drive_state = C.DriveStateDecoder()

        def on_drive_state(msg):
            desired = drive_state(msg).desired_slip
            if desired is not None:
                a.add_desired_slip(desired.stamp_ns, desired.value)

        self.node.create_subscription(JointState, C.DRIVE_STATE, on_drive_state, qos)
        self.readers: dict[str, dict[str, int]] = {}  # joint -> {output topic: readers its writer matched}
        self.node.create_subscription(DiagnosticArray, C.DIAGNOSTICS, lambda m: self.readers.update(C.output_readers(m)), 50)

    def wait_for_controller(self, proc: subprocess.Popen, timeout_s: float, listeners: int = 1) -> None:
        """Until the controller's outputs are discovered and its writers have matched ``listeners``
        readers (this monitor, the recorder), so that no early sample is missed: the controller says
        so in /diagnostics (``torque_command_readers``, ``controller_state_readers``); the graph here
        shows only that this side knows the writers."""
        from railslip_msgs_py.contract import messages as C

        n = self.node
        end = time.monotonic() + timeout_s
        while not (n.count_publishers(C.TORQUE_COMMAND) and n.count_publishers(C.CONTROLLER_STATE)
                   and any(min(r.get(C.TORQUE_COMMAND, 0), r.get(C.CONTROLLER_STATE, 0)) >= listeners
                           for r in self.readers.values())):
            if proc.poll() is not None:
                raise RuntimeError(f"the controller exited at start (code {proc.returncode})")
            if time.monotonic() > end:
                raise RuntimeError(f"the controller did not come up within {timeout_s:g} s")
            self.spin_for(0.05)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.rclpy.spin_once(self.node, timeout_sec=0.01)

    def drain(self, quiet_s: float = 0.3, timeout_s: float = 10.0) -> None:
        """After the simulator exited: take what is still queued here (this process may be far
        behind on a loaded machine) until no ground truth came for ``quiet_s``, at most ``timeout_s``."""
        end = time.monotonic() + timeout_s
        last, quiet_until = self.received, time.monotonic() + quiet_s
        while time.monotonic() < min(end, quiet_until):
            self.rclpy.spin_once(self.node, timeout_sec=0.01)
            if self.received != last:
                last, quiet_until = self.received, time.monotonic() + quiet_s

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def stop(proc: subprocess.Popen, timeout_s: float = 5.0) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


def run_ros(scenario_path: Path, controller_path: Path, run_dir: Path, mode: str = "lockstep",
            domain_id: int | None = None, timeout_s: float = 900.0, progress=None,
            controller_overrides: tuple[str, ...] = (), record: bool = True, transient_s: float = 0.5,
            inputs: str = "separate", simulator_overrides: tuple[str, ...] = (), on_running=None):
    """Run the closed loop over DDS; node logs go to run_dir, the bag (if ``record``) to
    run_dir/bag. ``inputs``: the controller's inputs come on the separate topics or in the one
    drive_state message per sample. ``on_running({"controller": proc, "simulator": proc})`` (and
    ``"recorder"`` if ``record``) is called once the node processes run (the benchmarks stall them from there). Returns
    (traces, metrics)."""
    if inputs not in ("separate", "drive_state"):
        raise ValueError(f"inputs must be 'separate' or 'drive_state', got {inputs!r}")
    cfg = load_scenario(scenario_path)
    load_params_file(controller_path)  # fail here, clearly, before starting anything
    domain_id = default_domain_id() if domain_id is None else domain_id
    env = isolated_env(domain_id)
    os.environ.update(ROS_DOMAIN_ID=env["ROS_DOMAIN_ID"],
                      ROS_AUTOMATIC_DISCOVERY_RANGE=env["ROS_AUTOMATIC_DISCOVERY_RANGE"])
    run_dir.mkdir(parents=True, exist_ok=True)
    monitor = Monitor()
    procs = []
    try:
        with open(run_dir / "controller.log", "w") as ctl_log, open(run_dir / "simulator.log", "w") as sim_log, \
                open(run_dir / "recorder.log", "w") as rec_log:
            listeners = 1
            if record:
                recorder = subprocess.Popen(
                    [sys.executable, "-m", "railslip_msgs_py.ros.recorder_node", "--ros-args", "-p",
                     f"output:={run_dir / 'bag'}"], env=env, stdout=rec_log, stderr=subprocess.STDOUT)
                procs.append(recorder)
                listeners = 2
            controller = subprocess.Popen(node_command(
                "railslip_control.ros.controller_node", controller_path, "start_enabled:=true", "use_sim_time:=true",
                "require_desired_slip:=true", f"input_topics:={inputs}",
                *controller_overrides), env=env, stdout=ctl_log, stderr=subprocess.STDOUT)
            procs.append(controller)
            monitor.wait_for_controller(controller, timeout_s=60.0, listeners=listeners)
            simulator = subprocess.Popen(node_command(
                "railslip_sim.ros.simulator_node", scenario_path, f"mode:={mode}",
                # this monitor subscribes drive_state too (the s_d it carries): counted, or the
                # simulator could start on the monitor's match alone and publish sample 0 before the
                # controller matched (volatile: never delivered, lockstep waits for ever; seen once)
                f"wait_for_subscribers:={listeners + (inputs == 'drive_state')}",
                f"wait_for_ground_truth_subscribers:={listeners}",
                f"wait_for_clock_subscribers:={listeners}", f"inputs:={inputs}", *simulator_overrides),
                env=env, stdout=sim_log, stderr=subprocess.STDOUT)
            procs.append(simulator)
            if on_running is not None:
                on_running({"controller": controller, "simulator": simulator, **({"recorder": procs[0]} if record else {})})
            started = time.monotonic()
            while simulator.poll() is None:
                monitor.spin_for(0.1)
                if progress is not None:
                    progress(min(1.0, monitor.latest_ns * 1e-9 / cfg.scenario.duration_s))
                if controller.poll() is not None:
                    raise RuntimeError(f"the controller exited early (code {controller.returncode}); "
                                       f"see {run_dir / 'controller.log'}")
                if time.monotonic() - started > timeout_s:
                    raise RuntimeError(f"the run did not finish in {timeout_s:g} s; see {run_dir}")
            if simulator.returncode != 0:
                raise RuntimeError(f"the simulator failed (code {simulator.returncode}); "
                                   f"see {run_dir / 'simulator.log'}")
            monitor.drain()  # the last messages in flight, and what this process has not taken yet
            if progress is not None:
                progress(1.0)
    finally:
        # the recorder drains for up to DRAIN_MAX_S after the signal: killed sooner, its bag had no
        # summary (a recorder stopped 75 % of the time under a CPU hog, seen in the tests)
        from railslip_msgs_py.ros.recorder_node import DRAIN_MAX_S

        for proc in reversed(procs):  # simulator, controller, then the recorder: it sees the last messages
            stop(proc, DRAIN_MAX_S + 5.0 if record and proc is procs[0] else 5.0)
        monitor.close()
    traces = monitor.assembler.traces()
    return traces, run_metrics(traces, transient_s)


@contextlib.contextmanager
def stop_signals_interrupt():
    """SIGINT and SIGTERM raise KeyboardInterrupt in this (the main) thread while the block runs, so a
    main job stops its nodes (each leaves with 0 N m) and says so; the previous handlers come back
    after. Both are set here, not left to whatever handler the process has at C level: rclpy's, if
    a node was made in this process before, may hand SIGINT on from another thread, and a wait in
    this thread then runs on (seen once in the test process: a 5 s sleep not interrupted)."""
    def on_signal(signum, frame):
        raise KeyboardInterrupt

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


@file_errors_as_one_line
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", type=Path, default=config_dir() / "ep07_sec3.yaml")
    parser.add_argument("--controller", type=Path, default=config_dir() / "ep07_theorem3.yaml")
    parser.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    parser.add_argument("--inputs", choices=("separate", "drive_state"), default="separate",
                        help="the controller's inputs: the separate topics or one drive_state message per sample")
    parser.add_argument("--out", type=Path, default=Path("runs"))
    parser.add_argument("--domain-id", type=int, default=None)
    parser.add_argument("--no-plots", action="store_true")
    args = parser.parse_args(argv)
    try:
        values = load_params_file(args.controller)
        load_scenario(args.scenario)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    run_dir = new_run_dir(args.out, f"{values['law']}_ros")
    started = time.perf_counter()

    try:
        with stop_signals_interrupt():
            traces, metrics = run_ros(args.scenario, args.controller, run_dir, args.mode, args.domain_id,
                                      progress=_progress_bar, inputs=args.inputs)
    except KeyboardInterrupt:
        # before: SIGINT gave a traceback, SIGTERM "error: failed to create timer: the given context is not valid"
        print(f"\ninterrupted: the nodes were stopped; the run is incomplete (its logs and bag so far in {run_dir})",
              file=sys.stderr)
        return 130
    except (RuntimeError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    wall = time.perf_counter() - started
    save_run(run_dir, traces, metrics, args.scenario, [args.controller], f"{values['law']} over DDS ({args.mode})",
             plots=not args.no_plots)
    print(f"law {values['law']}, scenario {args.scenario.name}, {args.mode} over DDS: "
          f"{traces['t_s'].size} steps in {wall:.1f} s")
    print(metrics.format())
    print(f"results in {run_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
