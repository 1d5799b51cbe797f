# SPDX-License-Identifier: Apache-2.0
"""The four-axle locomotive's closed loop over DDS: the product's nodes, ``ros2 run railslip closed_loop_four_axle``.

    ros2 run railslip closed_loop_four_axle [--scenario config/four_axle/dry_full.yaml]
        [--controller config/four_axle/controller.yaml] [--layout n_axle|per_axle] [--out runs]
        [--vehicle plain|coordinated|coordinated+lead_margin|...]

Starts the simulator node (``railslip_sim.ros.simulator_node``, ``plant_type: four_axle``:
wheel_speed with four joints, velocity = omega_i, effort = T_N,i; the driver's demand of the
scenario on ``traction_demand``; lockstep on /clock) and the lifecycle controller node
(``railslip_control.ros.controller_node`` with ``torque_input: joint_effort``, ``demand.enabled``,
``demand.source: topic``): one node with ``joints: [axle_1 .. axle_4]`` (``n_axle``) or four
nodes in the namespaces /axle_i with one joint each reading the vehicle's topics (``per_axle``),
as ``launch/four_axle.launch.py`` starts them. This process watches ground_truth (the N-axle
layout ``axle_i/<field>``), torque_command and traction_demand, and when the scenario ends
writes ``<out>/<timestamp>_four_axle_<layout>/`` with the traces (``traces.npz``), the plot of
:func:`railslip_sim.scenarios.four_axle.plot_four_axle` (the four slips, axle torques vs demand,
total tractive effort vs the ideal sum mu_max,i N_i) and ``figures.txt``, and prints the figures
(TE / ideal over the run and through a wet stretch, max |s|, axles lost, demand error).

``--vehicle``: the N-axle node's ``vehicle.control`` (a preset of
``railslip_control.supervision.vehicle.VEHICLE_CONTROLS``, ``vehicle.axle_offsets_m`` from the
scenario's plant; ``n_axle`` only: the stage spans the joints of one node); default ``plain``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from railslip_control.paths import config_dir
from railslip_control.runtime.parameters import load_params_file
from railslip_control.supervision.vehicle import VEHICLE_CONTROLS
from railslip_msgs_py.contract.names import TORQUE_COMMAND
from railslip_sim.ros.dds_experiment import default_domain_id, isolated_env, node_command, stop, stop_signals_interrupt
from railslip_sim.scenarios.loader import load_scenario
from railslip_sim.cli import file_errors_as_one_line

LAYOUTS = ("n_axle", "per_axle")
VEHICLE_TOPICS = ("wheel_speed", "vehicle_velocity", "vehicle_acceleration", "desired_slip", "traction_demand",
                  "torque_command")  # per_axle: each axle's controller reads / answers on the vehicle's topics
CONTROLLER_OVERRIDES = ("start_enabled:=true", "use_sim_time:=true", "torque_input:=joint_effort",
                        "demand.enabled:=true", "demand.source:=topic")


def controller_commands(controller_path: Path, joints: tuple[str, ...], layout: str,
                        *overrides: str) -> list[list[str]]:
    """The controller process(es) of ``layout`` (one N-axle node, or one node per axle)."""
    if layout not in LAYOUTS:
        raise ValueError(f"layout must be one of {LAYOUTS}, got {layout!r}")
    groups = [list(joints)] if layout == "n_axle" else [[j] for j in joints]
    cmds = []
    for group in groups:
        cmd = node_command("railslip_control.ros.controller_node", controller_path, *CONTROLLER_OVERRIDES,
                           f"joints:={group}", *overrides)
        if layout == "per_axle":
            cmd += ["-r", f"__ns:=/{group[0]}", *(a for t in VEHICLE_TOPICS for a in ("-r", f"{t}:=/{t}"))]
        cmds.append(cmd)
    return cmds


class FourAxleMonitor:
    """An rclpy node in this process: ground truth, commands and demand by stamp."""

    def __init__(self, joints: tuple[str, ...]) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from sensor_msgs.msg import JointState

        from railslip_msgs_py.contract import messages as C
        from railslip_msgs_py.ros import node_main

        self.rclpy, self.joints = rclpy, joints
        node_main.init(signal_handler_options=SignalHandlerOptions.NO)  # the job's own handling of Ctrl-C
        self.node = rclpy.create_node("railslip_four_axle_monitor")
        self.truth: dict[int, dict[str, float]] = {}
        self.commands: dict[int, dict[str, float]] = {}
        self.demand: dict[int, dict[str, float]] = {}
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=ReliabilityPolicy.RELIABLE)

        def by_joint(store):
            def callback(msg):  # the first value per stamp and joint: the answer to the sample, not a
                C.merge_answers(store.setdefault(C.stamp_ns(msg), {}),  # watchdog ramp or the exit's 0 N m
                                dict(zip(msg.name, (float(e) for e in msg.effort))))  # stamped with it
            return callback

        self._truth_args = (JointState, "/" + C.GROUND_TRUTH, lambda m: self.truth.__setitem__(
            C.stamp_ns(m), C.named_vector_from_msg(m)), qos)
        self.truth_sub = None  # opened by open_truth(), once the other two have matched their publishers
        self.commands_sub = self.node.create_subscription(JointState, "/" + C.TORQUE_COMMAND,
                                                          by_joint(self.commands), qos)
        self.demand_sub = self.node.create_subscription(JointState, "/" + C.TRACTION_DEMAND, by_joint(self.demand), qos)
        self.readers: dict[str, dict[str, int]] = {}  # joint -> {output topic: readers its writer matched}
        self.node.create_subscription(DiagnosticArray, C.DIAGNOSTICS,
                                      lambda m: self.readers.update(C.output_readers(m)), 50)

    def commands_delivered(self, readers: int) -> bool:
        """Every joint's controller reports (/diagnostics) that its torque_command writer has matched
        ``readers`` readers (this node's and the simulator's): only then does it deliver to this node.
        Its reader knowing the writer is not enough; a writer matches a reader on its own side, later
        under load (the first 4-16 of 200 commands were lost here with two CPU hogs, before this wait)."""
        return all(self.readers.get(j, {}).get(TORQUE_COMMAND, 0) >= readers for j in self.joints)

    def open_truth(self) -> None:
        """The ground-truth subscription, whose match starts the simulator (wait_for_ground_truth_subscribers).
        Opened only once this node's torque_command and traction_demand readers know their writers
        (the simulator's demand, every controller's command) and every controller's command writer
        knows this node's reader (commands_delivered): the simulator, started on a match, ran a whole
        0.2 s case while this node still dropped the controllers' first answers (1 of 200 stamps
        collected, once under load). The simulator announced its demand writer before its truth
        writer, so it has matched this node's demand reader before the truth reader."""
        self.truth_sub = self.node.create_subscription(*self._truth_args)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.rclpy.spin_once(self.node, timeout_sec=0.01)

    def traces(self) -> dict[str, np.ndarray]:
        """The run in the offline runner's trace layout (railslip_sim.scenarios.four_axle): one row per
        sample with ground truth, command and demand; per-axle arrays (n, N)."""
        stamps = sorted(k for k in self.truth if k in self.commands
                        and all(j in self.commands[k] for j in self.joints))
        js = self.joints

        def axle(field):
            return np.array([[self.truth[k][f"{j}/{field}"] for j in js] for k in stamps]).reshape(len(stamps), len(js))
        out = {"t_s": np.array(stamps, dtype=float) * 1e-9,
               "velocity_m_s": np.array([self.truth[k]["velocity_m_s"] for k in stamps]),
               "distance_m": np.array([self.truth[k]["distance_m"] for k in stamps])}
        for field in ("slip", "mu", "adhesion_force_n", "available_force_n", "normal_force_n", "torque_nm"):
            out[field] = axle(field)
        out["torque_command_nm"] = np.array([[self.commands[k][j] for j in js] for k in stamps])
        out["demand_nm"] = np.array([[self.demand.get(k, {}).get(j, np.nan) for j in js] for k in stamps])
        out["tractive_effort_n"] = out["adhesion_force_n"].sum(axis=1)
        out["ideal_tractive_effort_n"] = out["available_force_n"].sum(axis=1)
        out["demand_n"] = out["demand_nm"].sum(axis=1) / float(self.wheel_radius_m)
        return out

    wheel_radius_m = 0.625

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def figures(traces, cfg) -> dict[str, float]:
    """TE / ideal (over the run and through a wet stretch), max |s|, axles lost (|s| > 0.5), the
    largest relative gap between command and demand where the command is the demand's."""
    from railslip_sim.scenarios import four_axle as F

    out = {"te_ratio": F.te_ratio(traces), "max_abs_slip": float(np.max(np.abs(traces["slip"]))),
           "axles_lost": int(np.sum(np.max(np.abs(traces["slip"]), axis=0) > F.LOST_SLIP)),
           "steps": int(traces["t_s"].size)}
    if cfg.plant.wet_length_m > 0.0:
        out["te_ratio_wet"] = F.te_ratio(traces, F.wet_mask(traces, cfg.plant))
    return out


def run_four_axle_ros(scenario_path: Path, controller_path: Path, run_dir: Path, layout: str = "n_axle",
                      domain_id: int | None = None, timeout_s: float = 1800.0,
                      controller_overrides: tuple[str, ...] = (), vehicle: str = "plain"):
    """Run the four-axle closed loop over DDS (module docstring); node logs go to run_dir.
    Returns (traces, figures, wall seconds of the lockstep run)."""
    cfg = load_scenario(scenario_path)
    if cfg.entry.axles < 2:
        raise ValueError(f"{scenario_path}: plant_type {cfg.entry.name!r} has one axle (use closed_loop)")
    load_params_file(controller_path)  # fail here, clearly, before starting anything
    if vehicle != "plain":
        if layout != "n_axle":
            raise ValueError(f"--vehicle {vehicle}: the vehicle stage spans the joints of one node (layout n_axle)")
        offsets = ", ".join(repr(float(d)) for d in cfg.plant.axle_offsets_m)
        controller_overrides = (*controller_overrides, f"vehicle.control:={vehicle}",
                                f"vehicle.axle_offsets_m:=[{offsets}]")
    joints = tuple(cfg.values.get("joints") or ()) or tuple(f"axle_{i + 1}" for i in range(cfg.entry.axles))
    env = isolated_env(default_domain_id() if domain_id is None else domain_id)
    import os

    os.environ.update(ROS_DOMAIN_ID=env["ROS_DOMAIN_ID"], ROS_AUTOMATIC_DISCOVERY_RANGE=env["ROS_AUTOMATIC_DISCOVERY_RANGE"])
    run_dir.mkdir(parents=True, exist_ok=True)
    monitor = FourAxleMonitor(joints)
    monitor.wheel_radius_m = cfg.wheel_radius_m
    procs = []
    try:
        readers = 1 if layout == "n_axle" else len(joints)
        for i, cmd in enumerate(controller_commands(controller_path, joints, layout, *controller_overrides)):
            log = open(run_dir / f"controller_{i}.log", "w")
            procs.append(subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT))
        sim_log = open(run_dir / "simulator.log", "w")
        simulator = subprocess.Popen(node_command(
            "railslip_sim.ros.simulator_node", scenario_path, "mode:=lockstep", f"wait_for_subscribers:={readers}",
            "wait_for_ground_truth_subscribers:=1", f"wait_for_clock_subscribers:={readers}"),
            env=env, stdout=sim_log, stderr=subprocess.STDOUT)
        procs.insert(0, simulator)
        started = time.monotonic()
        while (monitor.demand_sub.get_publisher_count() < 1 or monitor.commands_sub.get_publisher_count() < len(procs) - 1
               or not monitor.commands_delivered(readers=2)):
            monitor.spin_for(0.02)
            if simulator.poll() is not None or time.monotonic() - started > timeout_s:
                raise RuntimeError(f"the simulator and controllers did not come up; see {run_dir}")
        monitor.open_truth()
        while simulator.poll() is None:
            monitor.spin_for(0.1)
            for proc in procs[1:]:
                if proc.poll() is not None:
                    raise RuntimeError(f"a controller exited early (code {proc.returncode}); see {run_dir}")
            if time.monotonic() - started > timeout_s:
                raise RuntimeError(f"the run did not finish in {timeout_s:g} s; see {run_dir}")
        if simulator.returncode != 0:
            raise RuntimeError(f"the simulator failed (code {simulator.returncode}); see {run_dir / 'simulator.log'}")
        monitor.spin_for(0.3)
    finally:
        for proc in procs:
            stop(proc)
        monitor.close()
    traces = monitor.traces()
    wall = _wall_s(run_dir / "simulator.log")
    return traces, figures(traces, cfg), wall


def _wall_s(log: Path) -> float:
    """The lockstep run's wall time from the simulator's 'scenario done' line (nan if absent)."""
    for line in log.read_text().splitlines():
        if "scenario done:" in line and " s wall" in line:
            return float(line.split(" s wall")[0].rsplit(" ", 1)[-1])
    return float("nan")


@file_errors_as_one_line
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(config_dir() / "four_axle" / "dry_full.yaml"))
    ap.add_argument("--controller", default=str(config_dir() / "four_axle" / "controller.yaml"))
    ap.add_argument("--layout", choices=LAYOUTS, default="n_axle")
    ap.add_argument("--out", default="runs")
    ap.add_argument("--domain-id", type=int, default=None)
    ap.add_argument("--vehicle", choices=tuple(VEHICLE_CONTROLS), default="plain",
                    help="the N-axle node's vehicle.control (docs/four_axle.md)")
    args = ap.parse_args(argv)
    from railslip_sim.scenarios import four_axle as F

    name = Path(args.scenario).stem
    label = args.layout if args.vehicle == "plain" else f"{args.layout}_{args.vehicle}"
    run_dir = Path(args.out) / f"{time.strftime('%Y%m%d_%H%M%S')}_four_axle_{name}_{label}"
    try:
        with stop_signals_interrupt():
            traces, figs, wall = run_four_axle_ros(Path(args.scenario), Path(args.controller), run_dir, args.layout,
                                                   args.domain_id, vehicle=args.vehicle)
    except KeyboardInterrupt:
        print(f"\ninterrupted: the nodes were stopped; the run is incomplete (its logs in {run_dir})", file=sys.stderr)
        return 130
    except (RuntimeError, ValueError) as exc:
        print(f"closed_loop_four_axle: {exc}", file=sys.stderr)
        return 1
    np.savez(run_dir / "traces.npz", **traces)
    F.plot_four_axle(f"{name} over DDS ({label})", traces, run_dir)
    line = " ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in figs.items())
    (run_dir / "figures.txt").write_text(line + f" wall_s={wall:.1f}\n")
    print(f"{name} ({label}, over DDS): {line} wall_s={wall:.1f} -> {run_dir}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
