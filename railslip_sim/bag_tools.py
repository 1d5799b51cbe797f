"""Recorded runs offline: evaluate a bag, and re-run any law on a bag's sensor streams.

    ros2 run railslip evaluate BAG [--out DIR] [--wheel-radius 0.625]
    ros2 run railslip rerun BAG --controller config/ep07_theorem3.yaml [--set gains.k=300] --out NEWBAG

Topics are matched by their last name segment (``/bogie1/wheel_speed`` is ``wheel_speed``), so
bags recorded in a namespace work. Messages are decoded with ``mcap_ros2`` (no DDS involved).

Evaluate: the metrics of the closed-loop runner and the Figs. 4-7 style plots. With the
simulator's ``ground_truth`` topic the slip and forces are the plant's truth; a bag recorded on a
real vehicle has none, and then the slip is computed from ``wheel_speed`` and
``vehicle_velocity`` with the wheel radius (``--wheel-radius``) and the adhesion utilisation is
not available (NaN). A bag lacking what the evaluation needs gets an error naming the topic.

Re-run (the tuning loop): the recorded ``wheel_speed``, ``vehicle_velocity``, ``motor_current``,
``vehicle_acceleration`` and ``desired_slip`` samples, in stamp order (wheel speed last within a
stamp, as a gateway or the simulator publishes them), go through the same
:class:`~railslip_control.controller_core.ControllerCore` the node uses, with any law and
parameters. Open loop: the recorded plant does not answer the new commands. The result is a new
bag (the recorded sensor topics plus the new torque_command and controller_state) and the
comparison against the recorded commands.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from railslip_msgs_py import names as N
from railslip_msgs_py.bag import BagError, BagReader, decoder
from railslip_sim.metrics import run_metrics
from railslip_sim.trace_assembly import TraceAssembler

SENSOR_TOPICS = (N.WHEEL_SPEED, N.VEHICLE_VELOCITY, N.MOTOR_CURRENT, N.VEHICLE_ACCELERATION, N.DESIRED_SLIP)


def _short(topic: str) -> str:
    return topic.rsplit("/", 1)[-1]


@dataclass
class BagContents:
    """Decoded messages of the topics railslip knows, in file order, and how the read went."""

    messages: list[tuple[str, int, object]]  # (short topic, log time ns, decoded message)
    topics: dict[str, str]  # short topic -> type
    truncated: bool
    problem: str


def read_bag(path: str | Path, wanted: tuple[str, ...] | None = None) -> BagContents:
    reader = BagReader(path)
    decode = decoder()
    messages = []
    for msg in reader:
        short = _short(msg.topic)
        if wanted is None or short in wanted:
            messages.append((short, msg.log_time_ns, decode(msg)))
    topics = {_short(t): ty for t, ty in reader.topics().items()}
    return BagContents(messages, topics, reader.truncated, reader.problem)


def _require(contents: BagContents, topics: tuple[str, ...], why: str) -> None:
    missing = [t for t in topics if t not in contents.topics]
    if missing:
        have = ", ".join(sorted(contents.topics)) or "none"
        raise BagError(f"the bag lacks {', '.join(missing)} ({why}); it has: {have}")


def traces_from_bag(path: str | Path, wheel_radius_m: float = 0.625) -> tuple[dict[str, np.ndarray], BagContents]:
    """Traces for the metrics and plots from a recorded run (see the module docstring)."""
    from railslip_msgs_py import contract as C

    contents = read_bag(path, (N.GROUND_TRUTH, N.CONTROLLER_STATE, N.TORQUE_COMMAND, N.DESIRED_SLIP,
                               N.WHEEL_SPEED, N.VEHICLE_VELOCITY))
    _require(contents, (N.TORQUE_COMMAND,), "the commands to evaluate")
    a = TraceAssembler()
    has_truth = N.GROUND_TRUTH in contents.topics
    if not has_truth:
        _require(contents, (N.WHEEL_SPEED, N.VEHICLE_VELOCITY), "the slip, without ground_truth")
    wheel, velocity = {}, {}
    for topic, _, msg in contents.messages:
        stamp = C.stamp_ns(msg)
        if topic == N.GROUND_TRUTH:
            a.add_ground_truth(stamp, C.named_vector_from_msg(msg))
        elif topic == N.CONTROLLER_STATE:
            a.add_controller_state(stamp, C.named_vector_from_msg(msg))
        elif topic == N.TORQUE_COMMAND:
            a.add_torque_command(stamp, float(msg.effort[0]))
        elif topic == N.DESIRED_SLIP:
            a.add_desired_slip(stamp, float(msg.vector.x))
        elif topic == N.WHEEL_SPEED and msg.velocity:
            wheel[stamp] = float(msg.velocity[0])
        elif topic == N.VEHICLE_VELOCITY:
            velocity[stamp] = float(msg.twist.linear.x)
    if not has_truth:  # measured slip (4); forces unknown
        for stamp, omega in wheel.items():
            v = velocity.get(stamp)
            if v is not None and abs(v) > 1e-6:
                a.add_ground_truth(stamp, {"slip": omega * wheel_radius_m / v - 1.0, "velocity_m_s": v,
                                           "wheel_speed_rad_s": omega, "adhesion_force_n": np.nan,
                                           "available_force_n": np.nan})
    try:
        traces = a.traces()
    except ValueError as exc:
        raise BagError(f"{path}: {exc}") from None
    return traces, contents


def rerun(path: str | Path, values: dict, out: str | Path | None = None) -> dict:
    """Feed the bag's sensor streams into the law ``values`` describe; optionally write a new bag.

    Returns the new commands by stamp, the recorded ones, and their largest difference."""
    from rclpy.serialization import serialize_message

    from railslip_control.controller_core import ControllerCore
    from railslip_msgs_py import contract as C
    from railslip_msgs_py.bag import BagWriter
    from railslip_msgs_py.recorder_node import message_class

    contents = read_bag(path, SENSOR_TOPICS + (N.TORQUE_COMMAND,))
    _require(contents, (N.WHEEL_SPEED, N.VEHICLE_VELOCITY, N.MOTOR_CURRENT), "the controller's inputs")
    core = ControllerCore({**values, "start_enabled": True})
    axle = values["axle_joint"]
    decoders = {N.WHEEL_SPEED: lambda m: C.wheel_speed_from_msg(m, axle),
                N.VEHICLE_VELOCITY: C.vehicle_velocity_from_msg, N.MOTOR_CURRENT: C.motor_current_from_msg,
                N.VEHICLE_ACCELERATION: C.vehicle_acceleration_from_msg, N.DESIRED_SLIP: C.desired_slip_from_msg}
    writer = None
    if out is not None:
        writer = BagWriter(out)
        for topic in SENSOR_TOPICS + (N.TORQUE_COMMAND, N.CONTROLLER_STATE):
            if topic in contents.topics or topic in (N.TORQUE_COMMAND, N.CONTROLLER_STATE):
                writer.add_topic("/" + topic, "sensor_msgs/msg/JointState" if topic in (
                    N.TORQUE_COMMAND, N.CONTROLLER_STATE) else contents.topics[topic], [])
    recorded, commands = {}, {}
    # Sensor samples in stamp order, wheel speed last within a stamp: the order in which they were
    # taken. (A recorder receives different topics in no guaranteed order.)
    ordered = sorted(contents.messages, key=lambda item: (C.stamp_ns(item[2]), item[0] == N.WHEEL_SPEED))
    for topic, log_ns, msg in ordered:
        if topic == N.TORQUE_COMMAND:
            recorded.setdefault(C.stamp_ns(msg), float(msg.effort[0]))
            continue
        if writer is not None:  # re-serialise the decoded sample as rclpy would
            writer.write("/" + topic, log_ns, serialize_message(_to_ros(msg, message_class(contents.topics[topic]))))
        for step in core.offer(topic, decoders[topic](msg)):
            commands[step.stamp_ns] = step.command_nm
            if writer is not None:
                writer.write("/" + N.TORQUE_COMMAND, log_ns, serialize_message(
                    C.torque_command_msg(step.stamp_ns, step.command_nm, axle)))
                writer.write("/" + N.CONTROLLER_STATE, log_ns, serialize_message(
                    C.named_vector_msg(step.stamp_ns, N.CONTROLLER_STATE_FIELDS, step.state)))
    if writer is not None:
        writer.close()
    common = sorted(set(commands) & set(recorded))
    diff = max((abs(commands[k] - recorded[k]) for k in common), default=float("nan"))
    return {"commands": commands, "recorded": recorded, "compared": len(common), "max_difference_nm": diff,
            "truncated": contents.truncated}


def write_run_bag(traces: dict[str, np.ndarray], path: str | Path, motor, axle: str = N.DEFAULT_AXLE,
                  measured: dict[str, np.ndarray] | None = None) -> Path:
    """Write an offline closed-loop run as a bag with the contract's topics, as the simulator and
    controller nodes would have published them (log time = stamp). ``measured`` may give the
    sensor readings (wheel_speed_rad_s, velocity_m_s, accel_m_s2) when they differ from the truth."""
    from rclpy.serialization import serialize_message

    from railslip_msgs_py import contract as C
    from railslip_msgs_py.bag import BagWriter

    measured = measured or {}
    writer = BagWriter(path)
    types = {N.WHEEL_SPEED: "sensor_msgs/msg/JointState", N.VEHICLE_VELOCITY: "geometry_msgs/msg/TwistStamped",
             N.MOTOR_CURRENT: "geometry_msgs/msg/Vector3Stamped", N.DESIRED_SLIP: "geometry_msgs/msg/Vector3Stamped",
             N.GROUND_TRUTH: "sensor_msgs/msg/JointState", N.TORQUE_COMMAND: "sensor_msgs/msg/JointState"}
    for topic, type_name in types.items():
        writer.add_topic("/" + topic, type_name, [])
    wheel = measured.get("wheel_speed_rad_s", traces["wheel_speed_rad_s"])
    velocity = measured.get("velocity_m_s", traces["velocity_m_s"])
    nan = np.full(traces["t_s"].size, np.nan)
    for k, t_s in enumerate(traces["t_s"]):
        t = int(round(t_s * 1e9))
        i_q, i_d = motor.current_a(float(traces["torque_nm"][k]))
        truth = [traces.get(f, nan)[k] for f in ("slip", "mu", "adhesion_force_n", "available_force_n",
                                                  "normal_force_n", "velocity_m_s", "wheel_speed_rad_s",
                                                  "torque_nm", "distance_m")]
        for topic, msg in (
                (N.VEHICLE_VELOCITY, C.vehicle_velocity_msg(t, float(velocity[k]))),
                (N.MOTOR_CURRENT, C.motor_current_msg(t, i_q, i_d)),
                (N.DESIRED_SLIP, C.desired_slip_msg(t, float(traces["s_d"][k]))),
                (N.GROUND_TRUTH, C.named_vector_msg(t, N.GROUND_TRUTH_FIELDS, truth)),
                (N.WHEEL_SPEED, C.wheel_speed_msg(t, {axle: float(wheel[k])})),
                (N.TORQUE_COMMAND, C.torque_command_msg(t, float(traces["torque_command_nm"][k]), axle))):
            writer.write("/" + topic, t, serialize_message(msg))
    writer.close()
    return Path(path)


def _to_ros(decoded, cls):
    """A decoded (mcap_ros2) message as the rclpy message class, field by field."""
    out = cls()
    for name in cls.get_fields_and_field_types():
        value = getattr(decoded, name)
        current = getattr(out, name)
        if hasattr(current, "get_fields_and_field_types"):
            value = _to_ros(value, type(current))
        elif isinstance(value, (list, tuple)) and value and hasattr(value[0], "__slots__"):
            raise BagError(f"nested message arrays are not supported in re-run ({cls.__name__}.{name})")
        setattr(out, name, value)
    return out


# -- command lines ------------------------------------------------------------------------------
def _parse_set(items: list[str]) -> dict:
    import yaml

    out = {}
    for item in items:
        if "=" not in item:
            raise BagError(f"--set wants NAME=VALUE, got {item!r}")
        name, raw = item.split("=", 1)
        value = yaml.safe_load(raw)
        out[name] = tuple(value) if isinstance(value, list) else value
    return out


def evaluate_main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Metrics and plots of a recorded railslip run.")
    parser.add_argument("bag", type=Path)
    parser.add_argument("--out", type=Path, default=None, help="folder for metrics.json and plots")
    parser.add_argument("--wheel-radius", type=float, default=0.625, help="R [m], without ground_truth")
    args = parser.parse_args(argv)
    try:
        traces, contents = traces_from_bag(args.bag, args.wheel_radius)
        metrics = run_metrics(traces)
    except (BagError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if contents.truncated:
        print(f"warning: {args.bag} is truncated ({contents.problem}); evaluated the complete chunks",
              file=sys.stderr)
    print(f"{args.bag}: {traces['t_s'].size} steps")
    print(metrics.format())
    if args.out is not None:
        from railslip_sim.plots import plot_run

        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "metrics.json").write_text(json.dumps(metrics.as_dict(), indent=2))
        plot_run(traces, args.out, title=str(args.bag))
        print(f"metrics and plots in {args.out}")
    return 0


def rerun_main(argv: list[str] | None = None) -> int:
    from railslip_control.parameters import load_params_file, validate

    parser = argparse.ArgumentParser(description="Re-run a law on a bag's recorded sensor streams.")
    parser.add_argument("bag", type=Path)
    parser.add_argument("--controller", type=Path, required=True, help="controller parameter file")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    parser.add_argument("--out", type=Path, default=None, help="write the result as a new bag here")
    args = parser.parse_args(argv)
    try:
        values = load_params_file(args.controller)
        changes = _parse_set(args.set)
        reasons = validate({**values, **changes})
        if reasons:
            raise BagError("; ".join(reasons))
        result = rerun(args.bag, {**values, **changes}, args.out)
    except (BagError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"{len(result['commands'])} steps re-run; against {result['compared']} recorded commands the "
          f"largest difference is {result['max_difference_nm']:.3g} N m")
    if args.out is not None:
        print(f"new bag in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(evaluate_main())
