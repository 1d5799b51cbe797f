# SPDX-License-Identifier: Apache-2.0
"""The four-axle locomotive over DDS in lockstep, in two node layouts (issue 17, docs/four_axle.md).

Processes (real rclpy nodes, one process each):

- a measuring simulator (``railslip_four_axle_simulator``, this module): the four-axle plant of a
  scenario of :mod:`railslip_sim.scenarios.four_axle`; per step k it publishes /clock, one
  ``wheel_speed`` JointState with the four joints (velocity = ω_i [rad/s], effort = T_N,i [N m],
  the contract's ``torque_input: joint_effort`` form), ``vehicle_velocity`` and the driver's
  ``traction_demand`` (effort = D per joint [N m]), all stamped k x period; it waits until every
  joint has answered that stamp on ``torque_command``, steps the plant, and saves the commands and
  slips (the offline runner's arrays, for the comparison);
- the controller: the product's lifecycle node ``railslip_control.ros.controller_node`` (one
  ControllerCore per joint: input monitor, watchdog, ramps, lifecycle), with
  ``config/four_axle/controller.yaml``, ``torque_input: joint_effort``, ``demand.enabled: true``,
  ``demand.source: topic``, ``use_sim_time: true``.

Layouts (``--layout``):

- ``n_axle``: one controller node, ``joints: [axle_1, .., axle_4]``: per step one /wheel_speed,
  /vehicle_velocity, /traction_demand, /clock in, one /torque_command (four joints) and one
  /controller_state (four joints' states) out;
- ``per_axle``: four controller nodes, namespaces /axle_i, ``joints: [axle_i]``, each reading the
  vehicle's shared topics (remapped to /) and answering on the shared /torque_command with its own
  joint: four torque_command and four controller_state messages per step.

    python -m railslip_sim.ros.four_axle_lockstep --layout n_axle --steps 2000 --scenario dry_full
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

NS = 1_000_000_000
JOINTS = tuple(f"axle_{i + 1}" for i in range(4))
SHARED_TOPICS = ("wheel_speed", "vehicle_velocity", "traction_demand", "torque_command")


def simulator_main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--layout", choices=("n_axle", "per_axle"), required=True)
    ap.add_argument("--scenario", default="dry_full")
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--out", required=True, help=".npz with the commands, slips and the wall time")
    ap.add_argument("--timeout-s", type=float, default=30.0)
    args = ap.parse_args(argv)

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import TwistStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from railslip_msgs_py.contract import messages as C
    from railslip_msgs_py.ros import node_main
    from railslip_msgs_py.ros.qos import command_qos, sample_qos
    from railslip_sim.plants.four_axle import FourAxleLocomotive
    from railslip_sim.scenarios import four_axle as F

    sc = F.SCENARIOS[args.scenario]
    plant = FourAxleLocomotive(sc.plant)
    plant.reset(sc.v0_m_s, sc.s0)
    period_ns = int(round(sc.control_period_s * NS))
    readers = 4 if args.layout == "per_axle" else 1
    node_main.init()
    node = rclpy.create_node("railslip_four_axle_simulator")
    answers: dict[int, dict[str, float]] = {}

    def on_command(msg) -> None:
        try:
            row = C.torque_commands_from_msg(msg)
        except C.ContractError:
            return
        C.merge_answers(answers.setdefault(C.stamp_ns(msg), {}), row)  # the first command per joint

    wheel_pub = node.create_publisher(JointState, "/wheel_speed", sample_qos())
    vel_pub = node.create_publisher(TwistStamped, "/vehicle_velocity", sample_qos())
    demand_pub = node.create_publisher(JointState, "/traction_demand", sample_qos())
    clock_pub = node.create_publisher(Clock, "/clock", 10)
    sub = node.create_subscription(JointState, "/torque_command", on_command, command_qos())
    matched: dict[str, dict[str, int]] = {}  # every joint's command writer has matched this reader
    node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: matched.update(C.output_readers(m)), 50)
    deadline = time.monotonic() + args.timeout_s
    while (any(p.get_subscription_count() < readers for p in (wheel_pub, vel_pub, demand_pub, clock_pub))
           or sub.get_publisher_count() < readers
           or any(matched.get(j, {}).get(C.TORQUE_COMMAND, 0) < 1 for j in JOINTS)):
        if time.monotonic() > deadline:
            print("four_axle_lockstep: the controllers did not appear", file=sys.stderr)
            return 2
        rclpy.spin_once(node, timeout_sec=0.05)
    commands = np.full((args.steps, 4), np.nan)
    slips = np.full((args.steps, 4), np.nan)
    clock = Clock()
    r = sc.plant.wheel_radius_m
    t0 = time.perf_counter()
    for k in range(args.steps):
        stamp = (k + 1) * period_ns  # stamp 0 would read as "no stamp"
        meas = plant.measure()
        slips[k] = plant.truth().slip
        clock.clock.sec, clock.clock.nanosec = divmod(stamp, NS)
        clock_pub.publish(clock)
        vel_pub.publish(C.vehicle_velocity_msg(stamp, meas.velocity_m_s))
        demand_pub.publish(C.traction_demand_msg(stamp, JOINTS, [sc.demand_n(meas.t_s) * r / 4] * 4))
        wheel_pub.publish(C.wheel_speeds_msg(stamp, JOINTS, meas.wheel_speed_rad_s, meas.torque_nm))
        while len(answers.get(stamp, ())) < 4:
            if time.monotonic() > deadline + args.timeout_s:
                print(f"four_axle_lockstep: no answer for step {k}", file=sys.stderr)
                return 3
            rclpy.spin_once(node, timeout_sec=0.05)
        row = answers.pop(stamp)
        for old in [s for s in answers if s < stamp]:
            del answers[old]  # watchdog commands (stamped with an earlier sample)
        cmd = [row[j] for j in JOINTS]
        commands[k] = cmd
        plant.step(cmd, sc.control_period_s)
    wall = time.perf_counter() - t0
    np.savez(args.out, commands=commands, slips=slips, wall_s=wall, steps=args.steps)
    print(f"{args.layout}: {args.steps} steps in {wall:.2f} s: {args.steps / wall:.0f} steps/s", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def _env(domain_id: int) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    root = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    return env


def run_layout(layout: str, scenario: str, steps: int, out: Path, domain_id: int,
               timeout_s: float = 60.0, state_every: int = 1) -> dict:
    """Start the controller process(es) and the simulator, wait for the run; return the npz data
    (``state_every``: the controllers' ``state_publish_every``)."""
    from railslip_sim.scenarios import four_axle as F

    sc = F.SCENARIOS[scenario]
    root = Path(__file__).resolve().parents[2]
    params = ["--params-file", str(root / "config" / sc.controller_config),
              "-p", "use_sim_time:=true", "-p", "start_enabled:=true", "-p", "torque_input:=joint_effort",
              "-p", "demand.enabled:=true", "-p", "demand.source:=topic", "-p", f"s_d:={sc.s_d}",
              "-p", f"state_publish_every:={state_every}"]
    node = [sys.executable, "-m", "railslip_control.ros.controller_node"]
    me = [sys.executable, "-m", "railslip_sim.ros.four_axle_lockstep"]
    env = _env(domain_id)
    procs = []
    log = open(out.with_suffix(".log"), "w")
    try:
        joints_lists = [list(JOINTS)] if layout == "n_axle" else [[j] for j in JOINTS]
        for joints in joints_lists:
            ns = [] if layout == "n_axle" else ["-r", f"__ns:=/{joints[0]}",
                                                 *(a for t in SHARED_TOPICS for a in ("-r", f"{t}:=/{t}"))]
            procs.append(subprocess.Popen(
                node + ["--ros-args", *ns, *params, "-p", f"joints:={joints}"],
                env=env, stdout=log, stderr=subprocess.STDOUT))
        sim = subprocess.run(me + ["simulator", "--layout", layout, "--scenario", scenario, "--steps", str(steps),
                                   "--out", str(out), "--timeout-s", str(timeout_s)],
                             env=env, capture_output=True, text=True, timeout=3 * timeout_s + steps * 0.05)
        if sim.returncode != 0:
            raise RuntimeError(f"simulator exit {sim.returncode}: {sim.stderr[-2000:]}")
    finally:
        for p in procs:
            p.send_signal(signal.SIGINT)
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        log.close()
    data = np.load(out)
    return {k: data[k] for k in data.files}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "simulator":
        return simulator_main(argv[1:])
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layout", choices=("n_axle", "per_axle"), action="append")
    ap.add_argument("--scenario", default="dry_full")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--domain-id", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "91")))
    ap.add_argument("--out-dir", default="/tmp")
    args = ap.parse_args(argv)
    for layout in args.layout or ("n_axle", "per_axle"):
        data = run_layout(layout, args.scenario, args.steps, Path(args.out_dir) / f"four_axle_{layout}.npz",
                          args.domain_id)
        print(f"{layout}: {args.steps / float(data['wall_s']):.0f} steps/s over DDS "
              f"({args.steps} steps, {float(data['wall_s']):.2f} s)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
