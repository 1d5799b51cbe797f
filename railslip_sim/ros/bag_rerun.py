# SPDX-License-Identifier: Apache-2.0
"""Bags that need ROS serialisation: re-running a law on a recorded bag (``ros2 run railslip rerun``)
and writing an offline closed-loop run as a bag with the contract's topics. New messages are
serialised by rclpy exactly as the nodes publish them, which is why this lives under ros/; the
recorded sensor messages a re-run passes through are copied byte for byte."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from rclpy.serialization import serialize_message

from railslip_msgs_py.bag.mcap_bag import BagError, BagReader, BagWriter, decoder
from railslip_msgs_py.contract import messages as C
from railslip_msgs_py.contract import names as N
from railslip_sim.evaluation.bag_evaluation import SENSOR_TOPICS, one_topic_each


def rerun(path: str | Path, values: dict, out: str | Path | None = None) -> dict:
    """Feed the bag's sensor streams into the law ``values`` describe; optionally write a new bag.

    The inputs are the separate topics (wheel_speed, vehicle_velocity, motor_current, and
    vehicle_acceleration, desired_slip where recorded) and/or drive_state (each offered as the node
    offers it), plus traction_demand when ``demand.source`` is ``topic``; a bag without them is a
    BagError naming what it lacks. With ``torque_input: joint_effort`` T_N is wheel_speed's effort
    and motor_current is not an input, as in the node.

    The new bag holds the recorded sensor messages byte for byte (the recorded CDR, topic name,
    type and log time, copied, not decoded and re-serialised), plus the new torque_command and
    controller_state. Returns the new commands by stamp, the recorded ones (of the joint
    ``axle_joint``), and their largest difference."""
    from railslip_control.runtime.core import ControllerCore

    reader = BagReader(path)
    decode = decoder()
    samples, recorded, sensor_types, sensor_names = [], {}, {}, {}
    axle = values["axle_joint"]
    demand_topic = bool(values.get("demand.enabled")) and values.get("demand.source") == "topic"
    inputs = SENSOR_TOPICS + (N.DRIVE_STATE,) + ((N.TRACTION_DEMAND,) if demand_topic else ())
    for msg in reader:
        short = msg.topic.rsplit("/", 1)[-1]
        if (short == N.TORQUE_COMMAND or short in inputs) and msg.type != N.TOPIC_TYPES[short]:
            raise BagError(f"{msg.topic} is {msg.type} in the bag; the contract's {short} is "
                           f"{N.TOPIC_TYPES[short]} (docs/contract.md): not re-run")
        if short == N.TORQUE_COMMAND:
            try:
                command = C.torque_command_from_msg(decode(msg), axle)
            except C.ContractError:
                continue  # another axle's command
            recorded.setdefault(command.stamp_ns, command.value)
        elif short in inputs:
            decoded = decode(msg)
            # a drive_state carries the trigger (wheel speed): last within its stamp, as wheel_speed
            samples.append((C.stamp_ns(decoded), short in (N.WHEEL_SPEED, N.DRIVE_STATE), short, decoded, msg))
            sensor_types[short], sensor_names[short] = msg.type, msg.topic
    one_topic_each(path, (c.topic for c in reader.channels.values()), (N.TORQUE_COMMAND, *inputs))
    # torque_input joint_effort: T_N is wheel_speed's effort and motor_current is not an input, as in the node
    from_effort = values.get("torque_input") == "joint_effort"
    separate = (N.WHEEL_SPEED, N.VEHICLE_VELOCITY) + (() if from_effort else (N.MOTOR_CURRENT,))
    missing = [] if N.DRIVE_STATE in sensor_types else [t for t in separate if t not in sensor_types]
    if demand_topic and N.TRACTION_DEMAND not in sensor_types:
        missing.append(f"{N.TRACTION_DEMAND} (demand.source: topic)")
    if missing:
        have = ", ".join(sorted({c.topic.rsplit("/", 1)[-1] for c in reader.channels.values()})) or "none"
        raise BagError(f"the bag lacks {', '.join(missing)} (the controller's inputs: {', '.join(separate)}, "
                       f"or {N.DRIVE_STATE}); it has: {have}")
    core = ControllerCore({**values, "start_enabled": True})
    drive_decoder = C.DriveStateDecoder()
    wheel = C.wheel_speed_effort_from_msg if from_effort else C.wheel_speed_from_msg
    decoders = {N.WHEEL_SPEED: lambda m: wheel(m, axle),
                N.VEHICLE_VELOCITY: C.vehicle_velocity_from_msg, N.MOTOR_CURRENT: C.motor_current_from_msg,
                N.VEHICLE_ACCELERATION: C.vehicle_acceleration_from_msg, N.DESIRED_SLIP: C.desired_slip_from_msg,
                N.DRIVE_STATE: drive_decoder, N.TRACTION_DEMAND: lambda m: C.traction_demand_from_msg(m, axle)}
    writer = None
    trigger = N.WHEEL_SPEED if N.WHEEL_SPEED in sensor_names else N.DRIVE_STATE
    namespace = sensor_names[trigger].rsplit("/", 1)[0]
    outputs = {N.TORQUE_COMMAND: f"{namespace}/{N.TORQUE_COMMAND}", N.CONTROLLER_STATE: f"{namespace}/{N.CONTROLLER_STATE}"}
    if out is not None:
        writer = BagWriter(out)
        channels = {c.topic: c for c in reader.channels.values()}
        for short, name in sensor_names.items():
            offered = _offered_qos(channels[name])
            writer.add_topic(name, sensor_types[short], offered, channels[name].metadata.get("topic_type_hash", ""))
        for name in outputs.values():
            writer.add_topic(name, "sensor_msgs/msg/JointState", [])
    commands, rejected, contract_errors = {}, {}, {}
    # Sensor samples in stamp order, wheel speed last within a stamp: the order in which they were
    # taken. (A recorder receives different topics in no guaranteed order.)
    samples.sort(key=lambda item: (item[0], item[1]))
    for _, _, short, decoded, msg in samples:
        if writer is not None:  # the recorded bytes, as they were
            writer.write(msg.topic, msg.log_time_ns, msg.data)
        try:
            sample = decoders[short](decoded)
        except C.ContractError as exc:  # rejected as the node rejects it (a trigger: a ramp step), counted
            rejected.setdefault(short, f"{msg.topic} at {msg.log_time_ns} ns: {exc}")
            contract_errors[short] = contract_errors.get(short, 0) + 1
            steps = core.reject(short, "contract", C.stamp_ns(decoded))
        else:
            steps = core.offer_drive_state(sample) if short == N.DRIVE_STATE else core.offer(short, sample)
        for step in steps:
            commands[step.stamp_ns] = step.command_nm
            if writer is not None:
                writer.write(outputs[N.TORQUE_COMMAND], msg.log_time_ns, serialize_message(
                    C.torque_command_msg(step.stamp_ns, step.command_nm, axle)))
                writer.write(outputs[N.CONTROLLER_STATE], msg.log_time_ns, serialize_message(
                    C.named_vector_msg(step.stamp_ns, N.CONTROLLER_STATE_FIELDS, step.state)))
    if writer is not None:
        writer.close()
    common = sorted(set(commands) & set(recorded))
    diff = max((abs(commands[k] - recorded[k]) for k in common), default=float("nan"))
    return {"commands": commands, "recorded": recorded, "compared": len(common), "max_difference_nm": diff,
            "truncated": reader.truncated, "problem": reader.problem, "contract_errors": contract_errors,
            "first_contract_error": rejected}


def _offered_qos(channel) -> list[dict]:
    import yaml

    text = channel.metadata.get("offered_qos_profiles", "")
    return (yaml.safe_load(text) or []) if text else []


def write_run_bag(traces: dict[str, np.ndarray], path: str | Path, motor, axle: str = N.DEFAULT_AXLE,
                  measured: dict[str, np.ndarray] | None = None, bulk: bool = True) -> Path:
    """Write an offline closed-loop run as a bag with the contract's topics, as the simulator and
    controller nodes would have published them (log time = publish time = stamp).

    The sensor topics carry what the law was given (the runner's ``*_measured_*`` traces and
    ``s_d_rate_1_s``; the truth where a trace lacks them), so the bag is complete for every law:
    ``vehicle_acceleration`` for the slip-velocity laws (Theorems 4-6), ``desired_slip`` with
    ds_d/dt. ``measured`` may override wheel_speed_rad_s, velocity_m_s, accel_m_s2, torque_nm.

    ``bulk`` (default) serialises the steps in numpy from each topic's first rclpy-serialised
    message (:func:`_write_bulk`; the same bytes, checked on a spread of steps); False, or a layout
    the bulk path does not know, builds and serialises every message with rclpy."""

    measured = measured or {}
    n = traces["t_s"].size
    nan = np.full(n, np.nan)

    def sensor(name: str, trace: str, truth: str | None) -> np.ndarray:
        if name in measured:
            return measured[name]
        if trace in traces:
            return traces[trace]
        return traces[truth] if truth is not None else np.zeros(n)

    wheel = sensor("wheel_speed_rad_s", "wheel_speed_measured_rad_s", "wheel_speed_rad_s")
    velocity = sensor("velocity_m_s", "velocity_measured_m_s", "velocity_m_s")
    accel = sensor("accel_m_s2", "accel_measured_m_s2", None)
    torque = sensor("torque_nm", "torque_measured_nm", "torque_nm")
    s_d_rate = traces.get("s_d_rate_1_s", np.zeros(n))
    types = {N.WHEEL_SPEED: "sensor_msgs/msg/JointState", N.VEHICLE_VELOCITY: "geometry_msgs/msg/TwistStamped",
             N.VEHICLE_ACCELERATION: "geometry_msgs/msg/AccelStamped",
             N.MOTOR_CURRENT: "geometry_msgs/msg/Vector3Stamped", N.DESIRED_SLIP: "geometry_msgs/msg/Vector3Stamped",
             N.GROUND_TRUTH: "sensor_msgs/msg/JointState", N.TORQUE_COMMAND: "sensor_msgs/msg/JointState"}
    writer = BagWriter(path)
    for topic, type_name in types.items():
        writer.add_topic("/" + topic, type_name, [])
    if bulk and n > 0 and np.isfinite(traces["torque_command_nm"]).all():
        try:
            _write_bulk(writer, types, traces, motor, axle, wheel, velocity, accel, torque, s_d_rate)
            writer.close()
            return Path(path)
        except _NotBulk:
            writer.close()
            import shutil

            shutil.rmtree(path)  # start again message by message
            writer = BagWriter(path)
            for topic, type_name in types.items():
                writer.add_topic("/" + topic, type_name, [])
    for k, t_s in enumerate(traces["t_s"]):
        t = int(round(t_s * 1e9))
        i_q, i_d = motor.current_a(float(torque[k]))
        truth = [traces.get(f, nan)[k] for f in ("slip", "mu", "adhesion_force_n", "available_force_n",
                                                  "normal_force_n", "velocity_m_s", "wheel_speed_rad_s",
                                                  "torque_nm", "distance_m")]
        for topic, msg in (
                (N.VEHICLE_VELOCITY, C.vehicle_velocity_msg(t, float(velocity[k]))),
                (N.VEHICLE_ACCELERATION, C.vehicle_acceleration_msg(t, float(accel[k]))),
                (N.MOTOR_CURRENT, C.motor_current_msg(t, i_q, i_d)),
                (N.DESIRED_SLIP, C.desired_slip_msg(t, float(traces["s_d"][k]), float(s_d_rate[k]))),
                (N.GROUND_TRUTH, C.named_vector_msg(t, N.GROUND_TRUTH_FIELDS, truth)),
                (N.WHEEL_SPEED, C.wheel_speed_msg(t, {axle: float(wheel[k])})),
                (N.TORQUE_COMMAND, C.torque_command_msg(t, float(traces["torque_command_nm"][k]), axle))):
            writer.write("/" + topic, t, serialize_message(msg))
    writer.close()
    return Path(path)


class _NotBulk(Exception):
    """The bulk path's serialisation differs from rclpy's: write message by message."""


_TRUTH_FIELDS = ("slip", "mu", "adhesion_force_n", "available_force_n", "normal_force_n", "velocity_m_s",
                 "wheel_speed_rad_s", "torque_nm", "distance_m")
BULK_STEPS = 1 << 15  # steps serialised at once (memory: BULK_STEPS x 7 messages)


def _write_bulk(writer: BagWriter, types: dict, traces, motor, axle, wheel, velocity, accel, torque,
                s_d_rate) -> None:
    """write_run_bag's messages without a message object each: per topic, the first step's message is
    built by the contract's converter and serialised by rclpy, its fixed CDR layout derived
    (:func:`railslip_sim.evaluation.bulk_decode.layout_of`, checked against mcap_ros2's decoding),
    and every step's numeric fields written into copies of those bytes in numpy (alignment padding
    0; rclpy leaves whatever was in memory there). In every batch the first, last and a spread of
    other steps are checked against rclpy's serialisation of the converter's message (every byte but
    the padding equal) before the batch is written; a difference raises _NotBulk. The same messages
    as the per-message path (tests/unit/test_bag_rerun_bulk.py)."""
    from railslip_msgs_py.bag.mcap_bag import message_definition
    from railslip_sim.evaluation.bulk_decode import LayoutError, layout_of

    n = traces["t_s"].size
    nan = np.full(n, np.nan)
    t_ns = np.round(traces["t_s"] * 1e9).astype(np.int64)
    currents = np.array([motor.current_a(float(x)) for x in torque], dtype=np.float64).reshape(n, 2)  # (i_q, i_d)
    truth = np.stack([np.asarray(traces.get(f, nan), dtype=np.float64) for f in _TRUTH_FIELDS], axis=1)
    zeros = np.zeros(n)
    values = {  # topic: {numeric field of its layout: column}; the other fields as in the first message
        N.VEHICLE_VELOCITY: {"twist.linear.x": velocity},
        N.VEHICLE_ACCELERATION: {"accel.linear.x": accel},
        N.MOTOR_CURRENT: {"vector.x": currents[:, 1], "vector.y": currents[:, 0], "vector.z": zeros},
        N.DESIRED_SLIP: {"vector.x": traces["s_d"], "vector.y": s_d_rate, "vector.z": zeros},
        N.GROUND_TRUTH: {"position": truth},
        N.WHEEL_SPEED: {"velocity": wheel},
        N.TORQUE_COMMAND: {"effort": traces["torque_command_nm"]},
    }

    def message(topic: str, k: int):
        """The step's message as the per-message path builds it."""
        t = int(round(float(traces["t_s"][k]) * 1e9))
        if topic == N.VEHICLE_VELOCITY:
            return C.vehicle_velocity_msg(t, float(velocity[k]))
        if topic == N.VEHICLE_ACCELERATION:
            return C.vehicle_acceleration_msg(t, float(accel[k]))
        if topic == N.MOTOR_CURRENT:
            return C.motor_current_msg(t, *motor.current_a(float(torque[k])))
        if topic == N.DESIRED_SLIP:
            return C.desired_slip_msg(t, float(traces["s_d"][k]), float(s_d_rate[k]))
        if topic == N.GROUND_TRUTH:
            return C.named_vector_msg(t, N.GROUND_TRUTH_FIELDS, [traces.get(f, nan)[k] for f in _TRUTH_FIELDS])
        if topic == N.WHEEL_SPEED:
            return C.wheel_speed_msg(t, {axle: float(wheel[k])})
        return C.torque_command_msg(t, float(traces["torque_command_nm"][k]), axle)

    templates = {}
    for topic, type_name in types.items():
        first = serialize_message(message(topic, 0))
        try:
            layout = layout_of(type_name, message_definition(type_name), first)
        except LayoutError as exc:
            raise _NotBulk(str(exc)) from exc
        fields = {f.name: f for f in layout.numeric}
        if not {*values[topic], "header.stamp.sec", "header.stamp.nanosec"} <= set(fields):
            raise _NotBulk(f"{topic}: fields {sorted(fields)}")
        meaningful = np.zeros(len(first), dtype=bool)  # all but the alignment padding
        meaningful[:layout.length] = layout.constant_mask()
        for f in layout.numeric:
            meaningful[f.offset:f.offset + np.dtype(f.dtype).itemsize * f.count] = True
        template = np.frombuffer(first, dtype=np.uint8) * meaningful  # padding 0 (rclpy leaves what was in memory)
        templates[topic] = (template.astype(np.uint8), fields, meaningful)
    order = list(values)  # the per-message path's order of the topics within a step
    names = ["/" + topic for topic in order]
    for k0 in range(0, n, BULK_STEPS):
        k1 = min(n, k0 + BULK_STEPS)
        m = k1 - k0
        sec, nsec = np.divmod(t_ns[k0:k1], 1_000_000_000)
        rows = {}
        for topic in types:
            template, fields, _ = templates[topic]
            block = np.tile(template, (m, 1))
            for name, column in (("header.stamp.sec", sec), ("header.stamp.nanosec", nsec),
                                 *((k, v[k0:k1]) for k, v in values[topic].items())):
                f = fields[name]
                width = np.dtype(f.dtype).itemsize * f.count
                col = np.ascontiguousarray(np.asarray(column).astype(f.dtype).reshape(m, f.count))
                block[:, f.offset:f.offset + width] = col.view(np.uint8).reshape(m, width)
            rows[topic] = block
        for k in sorted({k0, k1 - 1, *range(k0, k1, max(1, m // 16))}):
            for topic in types:
                mask = templates[topic][2]
                want = np.frombuffer(serialize_message(message(topic, k)), dtype=np.uint8)
                if want.size != mask.size or not np.array_equal(rows[topic][k - k0][mask], want[mask]):
                    raise _NotBulk(f"{topic} step {k}: bytes differ from rclpy's")
        data = [[row.tobytes() for row in rows[topic]] for topic in order]
        write = writer.write
        for i, t in enumerate(t_ns[k0:k1].tolist()):
            for name, column in zip(names, data):
                write(name, t, column[i])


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


def rerun_main(argv: list[str] | None = None) -> int:
    from railslip_control.runtime.parameters import load_params_file, validate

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
    if result["truncated"]:
        print(f"warning: {args.bag} is truncated ({result['problem']}); re-ran the complete chunks", file=sys.stderr)
    for short, count in result["contract_errors"].items():
        print(f"warning: {count} {short} messages break the contract and were rejected, as the node rejects them "
              f"(the first: {result['first_contract_error'][short]})", file=sys.stderr)
    print(f"{len(result['commands'])} steps re-run; against {result['compared']} recorded commands the "
          f"largest difference is {result['max_difference_nm']:.3g} N m")
    if args.out is not None:
        print(f"new bag in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(rerun_main())
