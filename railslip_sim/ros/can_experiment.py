# SPDX-License-Identifier: Apache-2.0
"""The closed loop over CAN: plant <-> CAN <-> gateway <-> DDS <-> controller.

    ros2 run railslip closed_loop_can [--scenario config/ep07_sec3.yaml]
                                      [--controller config/ep07_theorem3.yaml] [--axles 1]
                                      [--layout per_axle|n_axle] [--compare-dds]

The drive ECU simulator (:class:`railslip_sim.gateways.can_drive_ecu.DriveEcu`, lockstep) and the
CAN gateway node (:mod:`railslip_msgs_py.ros.can_gateway_node`, ``stamp_source: bus_time``,
``publish_clock: true``) share one python-can ``virtual`` bus in this process (the virtual bus is
in-process); the controllers run as their own OS processes (``use_sim_time``; layout ``per_axle``:
one per axle in ``/axle_<k>`` with the shared topics remapped to ``/``, as launch/axles.launch.py
does; layout ``n_axle``: one controller with ``joints: [axle_1 .. axle_N]`` and ``torque_input:
joint_effort``, the gateway filling wheel_speed's effort through the motor map) and talk to the
gateway over DDS. The ground truth is taken from the ECU's plant of axle 1, the
controller state and torque commands from DDS; the metrics are those of the DDS-only run
(:mod:`railslip_sim.ros.dds_experiment`), which ``--compare-dds`` runs beside it.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import yaml

from railslip_control.paths import config_dir
from railslip_control.runtime.parameters import CONTROLLER_NODE
from railslip_msgs_py.contract.parameters import BASE_PARAMS_FILE, read_params_files
from railslip_msgs_py.contract.names import GROUND_TRUTH_FIELDS
from railslip_sim.evaluation.metrics import run_metrics
from railslip_sim.evaluation.trace_assembly import TraceAssembler
from railslip_sim.gateways.can_drive_ecu import DriveEcu
from railslip_sim.ros.dds_experiment import default_domain_id, isolated_env, node_command, stop
from railslip_sim.scenarios.loader import build_scenario, load_scenario

SHARED = ("wheel_speed", "vehicle_velocity", "vehicle_acceleration", "desired_slip")
# In lockstep the loop waits for the controller; a 0.1 s watchdog acts on the machine's stalls
# (0.1-0.6 s under load): before the controller's sim-time watchdog it held the law mid-run and the
# run lost its determinism. At its maximum, 1 s, it outlasts the stalls seen here.
LOCKSTEP_WATCHDOG_S = 1.0  # the parameter's maximum


def namespaced_params_file(controller_path: Path, out: Path) -> Path:
    """The values the controller file gives the node (its base file's included) under ``/**:``, so that
    namespaced controllers read all of them (the shipped files are ``/**:`` already)."""
    section = read_params_files(controller_path, node=CONTROLLER_NODE, base_dir=config_dir())
    section.pop(BASE_PARAMS_FILE, None)
    section = {k: list(v) if isinstance(v, tuple) else v for k, v in section.items()}
    out.write_text(yaml.safe_dump({"/**": {"ros__parameters": section}}))
    return out


def run_can(scenario_path: Path, controller_path: Path, log_dir: Path, n_axles: int = 1,
            domain_id: int | None = None, duration_s: float | None = None, timeout_s: float = 600.0,
            transient_s: float = 0.5, controller_overrides: tuple[str, ...] = (), layout: str = "per_axle"):
    """Run the loop over the virtual CAN bus; returns (traces, metrics, stats). The traces are axle 1's."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    import can
    from railslip_msgs_py.contract import messages as C
    from railslip_msgs_py.ros.can_gateway_node import CanGatewayNode

    cfg = load_scenario(scenario_path)
    if duration_s is not None:
        cfg = build_scenario({**cfg.values, "duration_s": float(duration_s)})
    domain_id = default_domain_id() if domain_id is None else domain_id
    env = isolated_env(domain_id)
    log_dir.mkdir(parents=True, exist_ok=True)
    params = namespaced_params_file(controller_path, log_dir / "controller_params.yaml")
    if layout not in ("per_axle", "n_axle"):
        raise ValueError(f"layout must be per_axle or n_axle, got {layout!r}")
    joints = [f"axle_{k}" for k in range(1, n_axles + 1)]
    n_axle = layout == "n_axle"
    namespaces = joints if n_axles > 1 and not n_axle else [""]
    if n_axle:  # one controller, every joint: T_N,i from wheel_speed's effort
        nodes = [("", [f"joints:=[{', '.join(joints)}]", "torque_input:=joint_effort"])]
    else:
        nodes = [(ns, [f"axle_joint:={joint}"]) for joint, ns in zip(joints, namespaces)]
    channel = f"railslip_can_{os.getpid()}_{domain_id}"
    from railslip_msgs_py.ros import node_main

    node_main.init(domain_id=domain_id)
    procs: list[subprocess.Popen] = []
    logs = []
    gateway = monitor = ecu_bus = None
    assembler = TraceAssembler()
    failure: list[BaseException] = []
    try:
        for k, (ns, which) in enumerate(nodes):
            cmd = node_command("railslip_control.ros.controller_node", params, "start_enabled:=true",
                               "use_sim_time:=true", "require_desired_slip:=true", *which,
                               f"watchdog_timeout_s:={LOCKSTEP_WATCHDOG_S}", *controller_overrides)
            if ns:
                cmd += ["-r", f"__ns:=/{ns}"] + [x for t in SHARED for x in ("-r", f"{t}:=/{t}")]
            log = open(log_dir / f"controller_{ns or k + 1}.log", "w")
            logs.append(log)
            procs.append(subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT))
        gateway = CanGatewayNode(parameter_overrides=[
            Parameter("bus.interface", value="virtual"), Parameter("bus.channel", value=channel),
            Parameter("axles.joints", value=joints), Parameter("axles.namespaces", value=namespaces),
            Parameter("axles.dbc_index", value=list(range(1, n_axles + 1))),
            Parameter("stamp_source", value="bus_time"), Parameter("publish_clock", value=True),
            Parameter("wheel_speed_effort", value="motor_map" if n_axle else "none"),
            Parameter("missing_after_cycles", value=200.0)])  # lockstep runs slower than the DBC cycle
        monitor = rclpy.create_node("railslip_can_monitor")
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        listen = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=ReliabilityPolicy.RELIABLE)
        first = f"/{namespaces[0]}/" if namespaces[0] else ""
        prefix = f"{joints[0]}/" if n_axle else ""  # the N-joint node's state: <joint>/<field>

        def on_state(m) -> None:
            values = C.named_vector_from_msg(m)
            if prefix:
                values = {k[len(prefix):]: v for k, v in values.items() if k.startswith(prefix)}
            assembler.add_controller_state(C.stamp_ns(m), values)
        monitor.create_subscription(JointState, first + C.CONTROLLER_STATE, on_state, listen)
        monitor.create_subscription(JointState, first + C.TORQUE_COMMAND, lambda m: assembler.add_torque_command(
            C.stamp_ns(m), C.torque_command_from_msg(m, joints[0]).value), listen)
        executor = SingleThreadedExecutor()
        executor.add_node(gateway)
        executor.add_node(monitor)

        def ready() -> bool:
            return (gateway.wheel_pub.get_subscription_count() >= len(nodes)
                    and gateway.clock_pub.get_subscription_count() >= len(nodes)
                    and all(gateway.count_publishers(f"/{ns}/{C.TORQUE_COMMAND}" if ns else C.TORQUE_COMMAND) >= 1
                            for ns in namespaces)
                    and monitor.count_publishers(first + C.CONTROLLER_STATE) >= 1)

        end = time.monotonic() + 60.0
        while not ready():
            for proc in procs:
                if proc.poll() is not None:
                    raise RuntimeError(f"a controller exited at start (code {proc.returncode}); see {log_dir}")
            if time.monotonic() > end:
                raise RuntimeError(f"the controllers did not come up within 60 s; see {log_dir}")
            executor.spin_once(timeout_sec=0.05)
        time.sleep(0.3)  # let the matched subscriptions settle before the first frame

        applied: list[list[float]] = []  # the commands the ECU applied, per cycle and axle

        def on_cycle(k, t_ns, truths, commands):
            if k:
                applied.append(list(commands))
            t = truths[0]
            assembler.add_ground_truth(t_ns, {f: getattr(t, f) for f in GROUND_TRUTH_FIELDS})
            assembler.add_desired_slip(t_ns, cfg.scenario.slip_profile(k * cfg.scenario.control_period_s)[0])

        ecu_bus = can.Bus(interface="virtual", channel=channel)
        ecu = DriveEcu(cfg, ecu_bus, n_axles, mode="lockstep", on_cycle=on_cycle, lockstep_timeout_s=20.0)

        def run_ecu():
            try:
                ecu.run()
            except BaseException as exc:  # noqa: BLE001 - reported by the main thread
                failure.append(exc)

        thread = threading.Thread(target=run_ecu, name="drive_ecu", daemon=True)
        started = time.monotonic()
        thread.start()
        while thread.is_alive():
            executor.spin_once(timeout_sec=0.01)
            if time.monotonic() - started > timeout_s:
                ecu.stop()
                raise RuntimeError(f"the CAN loop did not finish in {timeout_s:g} s")
            for proc in procs:
                if proc.poll() is not None:
                    ecu.stop()
                    raise RuntimeError(f"a controller exited early (code {proc.returncode}); see {log_dir}")
        wall = time.monotonic() - started
        end = time.monotonic() + 0.3
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        if failure:
            raise RuntimeError(f"drive ECU: {failure[0]}")
        stats = {"cycles": ecu.k, "wall_s": wall, "cycles_per_s": ecu.k / wall if wall else 0.0,
                 "frames_sent_by_ecu": ecu.frames_sent, "ecu_rejected": dict(ecu.rejected),
                 "ecu_accepted": list(ecu.accepted), "ecu_other_cycle": list(ecu.other_cycle), "gateway_not_published": dict(gateway.not_published),
                 "ecu_clipped": dict(ecu.clipped), "gateway_rejected": gateway.codec.rejected_total(),
                 "gateway_frames": gateway.frames_handled,
                 "gateway_us_per_frame": 1e6 * gateway.frame_handler_s / max(1, gateway.frames_handled),
                 "commands_sent": list(gateway.sent), "ecu_commands": applied}
    finally:
        for proc in procs:
            stop(proc)
        for log in logs:
            log.close()
        if gateway is not None:
            gateway.close()
            gateway.destroy_node()
        if monitor is not None:
            monitor.destroy_node()
        if ecu_bus is not None:
            ecu_bus.shutdown()
        rclpy.try_shutdown()
    traces = assembler.traces()
    return traces, run_metrics(traces, transient_s), stats


def compare(a, b) -> dict[str, float]:
    """Relative differences |a - b| / |b| of the scalar metrics (b the reference)."""
    out = {}
    for name in ("rms_slip_error", "max_slip_error", "adhesion_utilisation", "torque_total_variation_nm"):
        x, y = getattr(a, name), getattr(b, name)
        out[name] = abs(x - y) / abs(y) if y else abs(x - y)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", type=Path, default=config_dir() / "ep07_sec3.yaml")
    parser.add_argument("--controller", type=Path, default=config_dir() / "ep07_theorem3.yaml")
    parser.add_argument("--axles", type=int, default=1)
    parser.add_argument("--layout", choices=("per_axle", "n_axle"), default="per_axle",
                        help="one controller per axle, or one controller serving every axle (torque_input "
                             "joint_effort, the gateway's wheel_speed_effort motor_map)")
    parser.add_argument("--duration", type=float, default=None, help="override the scenario's duration_s")
    parser.add_argument("--domain-id", type=int, default=None)
    parser.add_argument("--compare-dds", action="store_true", help="also run the DDS-only lockstep loop")
    args = parser.parse_args(argv)
    if args.axles < 1:
        parser.error(f"--axles must be >= 1, got {args.axles}")
    with tempfile.TemporaryDirectory() as tmp:
        try:
            traces, metrics, stats = run_can(args.scenario, args.controller, Path(tmp) / "can", args.axles,
                                             args.domain_id, args.duration, layout=args.layout)
        except (RuntimeError, ValueError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 1
        print(f"over CAN ({args.axles} axle(s), {args.layout}): {stats['cycles']} cycles in {stats['wall_s']:.1f} s "
              f"({stats['cycles_per_s']:.0f} cycles/s), gateway {stats['gateway_us_per_frame']:.0f} us/frame, "
              f"rejected {stats['gateway_rejected']}")
        print(metrics.format())
        if args.compare_dds:
            from railslip_sim.ros.dds_experiment import run_ros

            scenario = args.scenario
            if args.duration is not None:
                doc = yaml.safe_load(args.scenario.read_text())
                next(iter(doc.values()))["ros__parameters"]["duration_s"] = args.duration  # the file's one section
                scenario = Path(tmp) / "scenario.yaml"
                scenario.write_text(yaml.safe_dump(doc))
            _, dds = run_ros(scenario, args.controller, Path(tmp) / "dds", record=False,
                             domain_id=None if args.domain_id is None else args.domain_id + 1)
            print("over DDS only (lockstep simulator node):")
            print(dds.format())
            for name, rel in compare(metrics, dds).items():
                print(f"difference {name:<28}: {100.0 * rel:.4f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
