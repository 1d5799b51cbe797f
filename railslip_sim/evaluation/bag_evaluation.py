# SPDX-License-Identifier: Apache-2.0
"""Recorded runs offline: evaluate a bag, and re-run any law on a bag's sensor streams.

    ros2 run railslip evaluate BAG [--out DIR] [--wheel-radius 0.625] [--axle axle_1]
    ros2 run railslip evaluate BAG BAG ... | FOLDER [--out DIR] [--scheduler ADDRESS | --workers N]
    ros2 run railslip rerun BAG --controller config/ep07_theorem3.yaml [--set gains.k=300] --out NEWBAG

Topics are matched by their last name segment (``/bogie1/wheel_speed`` is ``wheel_speed``), so
bags recorded in a namespace work; a bag with a topic it reads in two namespaces is a BagError naming both. Messages are decoded in bulk
(:mod:`railslip_sim.evaluation.bulk_decode`) where each topic has one layout, else one by one with
``mcap_ros2`` (no DDS involved). Several bags, or a folder of bags: one table, one Dask task per
bag (:mod:`railslip_sim.evaluation.fleet`).

Evaluate: the metrics of the closed-loop runner and the Figs. 4-7 style plots. With the
simulator's ``ground_truth`` topic the slip and forces are the plant's truth; a bag recorded on a
real vehicle has none, and then the slip is computed from ``wheel_speed`` and
``vehicle_velocity`` (or, from a run with ``inputs: drive_state``, its ``wheel_speed_rad_s`` and
``velocity_m_s`` entries) with the wheel radius (``--wheel-radius``) and the adhesion utilisation is
not available (NaN). A bag lacking what the evaluation needs gets an error naming the topic.

Re-run (the tuning loop): the recorded ``wheel_speed``, ``vehicle_velocity``, ``motor_current``,
``vehicle_acceleration`` and ``desired_slip`` samples, or the ``drive_state`` messages that carry
them in one (and ``traction_demand`` when the law takes its demand from the topic), in stamp order
(wheel speed last within a stamp, as a gateway or the simulator publishes them), go through the same
:class:`~railslip_control.runtime.core.ControllerCore` the node uses, with any law and
parameters. Open loop: the recorded plant does not answer the new commands. The result is a new
bag (the recorded sensor topics plus the new torque_command and controller_state) and the
comparison against the recorded commands.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from railslip_msgs_py.bag.mcap_bag import BagError, BagReader, decoder
from railslip_msgs_py.contract import names as N
from railslip_sim.evaluation.metrics import run_metrics
from railslip_sim.evaluation.trace_assembly import TraceAssembler
from railslip_sim.cli import file_errors_as_one_line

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
    left_out: dict[str, int] = field(default_factory=dict)  # short topic -> messages that broke the contract


def read_bag(path: str | Path, wanted: tuple[str, ...] | None = None) -> BagContents:
    reader = BagReader(path)
    decode = decoder()
    messages = []
    for msg in reader:
        short = _short(msg.topic)
        if wanted is None or short in wanted:
            messages.append((short, msg.log_time_ns, decode(msg)))
    full = reader.topics()
    if wanted is not None:
        one_topic_each(path, full, wanted)
    topics = {_short(t): ty for t, ty in full.items()}
    return BagContents(messages, topics, reader.truncated, reader.problem)


def one_topic_each(path, topics, used) -> None:
    """A BagError when two of the bag's ``topics`` (full names) that end in the same name of ``used``
    (``/bogie1/wheel_speed`` and ``/bogie2/wheel_speed``): topics are matched by their last name segment,
    and one evaluation or re-run is one controller's run; before, such a bag mixed the runs (message by
    message the last wheel speed and the first command of a stamp, in bulk one channel of each)."""
    seen: dict[str, list[str]] = {}
    for topic in dict.fromkeys(topics):
        if _short(topic) in used:
            seen.setdefault(_short(topic), []).append(topic)
    twice = {short: names for short, names in seen.items() if len(names) > 1}
    if twice:
        short, names = next(iter(twice.items()))
        raise BagError(f"{path}: {' and '.join(names)} are both {short} (topics are matched by their last name "
                       f"segment: a bag of one controller's run, one namespace)")


def _require(contents: BagContents, topics: tuple[str, ...], why: str) -> None:
    missing = [t for t in topics if t not in contents.topics]
    if missing:
        have = ", ".join(sorted(contents.topics)) or "none"
        raise BagError(f"the bag lacks {', '.join(missing)} ({why}); it has: {have}")


def _check_types(path, types: dict[str, str], used: tuple[str, ...]) -> None:
    """A contract topic the evaluation reads (``used``), recorded with another type: a clear error
    naming both (before: a KeyError or AttributeError traceback from the decoder, or a torque_command
    of another type silently left out)."""
    for short in used:
        if short in types and types[short] != N.TOPIC_TYPES[short]:
            raise BagError(f"{path}: {short} is {types[short]} in the bag; the contract's {short} is "
                           f"{N.TOPIC_TYPES[short]} (docs/contract.md)")


EVALUATED_TOPICS = (N.GROUND_TRUTH, N.CONTROLLER_STATE, N.TORQUE_COMMAND, N.DESIRED_SLIP, N.WHEEL_SPEED,
                    N.VEHICLE_VELOCITY)


def traces_from_bag(path: str | Path, wheel_radius_m: float = 0.625,
                    axle: str = N.DEFAULT_AXLE) -> tuple[dict[str, np.ndarray], BagContents]:
    """Traces for the metrics and plots from a recorded run (see the module docstring).

    ``wheel_speed`` and ``torque_command`` are decoded through the contract by joint name
    (``axle``, the controller's ``axle_joint``): a JointState with several axles gives this
    axle's entry, and commands for other axles are left out.

    Decoded in bulk (:mod:`railslip_sim.evaluation.bulk_decode`: only the topics the metrics need,
    numpy, no per-message objects) when the bag has a summary and each topic one layout; else
    message by message. Both give the same traces (tests/unit/test_bulk_decode.py)."""
    from railslip_sim.evaluation.bulk_decode import LayoutError

    try:
        return traces_in_bulk(path, wheel_radius_m, axle)
    except LayoutError:
        return traces_per_message(path, wheel_radius_m, axle)


def _no_command_for(path, axle: str, joints) -> str:
    return (f"{path}: no torque_command for joint {axle!r} (--axle); the recorded commands are for "
            f"{', '.join(map(str, joints)) or 'no named joint'}")


def _joint(arrays, field: str, axle: str) -> np.ndarray:
    names = list(arrays.constants.get("name", ()))
    if axle not in names:
        raise BagError(f"{arrays.topic} has no joint named {axle!r} (names: {names})")
    column = arrays.fields[field]
    if names.index(axle) >= column.shape[1]:
        raise BagError(f"{arrays.topic}: {field} has {column.shape[1]} entries, joint {axle!r} is #{names.index(axle)}")
    return column[:, names.index(axle)]


def _named_vector(arrays) -> dict[str, np.ndarray]:
    names = list(arrays.constants.get("name", ()))
    values = arrays.fields["position"]
    if len(names) != values.shape[1]:
        raise BagError(f"{arrays.topic}: named vector with {len(names)} names but {values.shape[1]} values")
    return {name: values[:, i] for i, name in enumerate(names)}


def traces_in_bulk(path: str | Path, wheel_radius_m: float = 0.625,
                   axle: str = N.DEFAULT_AXLE) -> tuple[dict[str, np.ndarray], BagContents]:
    """:func:`traces_from_bag` through the bulk decoder; LayoutError when it does not apply."""
    from railslip_sim.evaluation.bulk_decode import BulkBag
    from railslip_sim.evaluation.trace_assembly import Stream, assemble

    bag = BulkBag(path)
    one_topic_each(path, (c.topic for c in bag.summary.channels.values()), EVALUATED_TOPICS + (N.DRIVE_STATE,))
    types = bag.types
    needed = [N.CONTROLLER_STATE, N.TORQUE_COMMAND, N.DESIRED_SLIP]  # and only what the slip needs:
    from_drive = N.GROUND_TRUTH not in types and N.WHEEL_SPEED not in types and N.DRIVE_STATE in types
    needed += ([N.GROUND_TRUTH] if N.GROUND_TRUTH in types else
               [N.DRIVE_STATE] if from_drive else [N.WHEEL_SPEED, N.VEHICLE_VELOCITY])
    _check_types(path, types, tuple(needed))
    arrays = bag.read(needed)
    contents = BagContents([], types, False, "")
    _require(contents, (N.TORQUE_COMMAND,), "the commands to evaluate")
    if N.GROUND_TRUTH in types:
        gt = arrays[N.GROUND_TRUTH]
        truth = Stream(gt.stamp_ns, _named_vector(gt))
    else:
        if from_drive:  # one named vector per sample: the entries the separate topics would carry
            ds = arrays[N.DRIVE_STATE]
            entries = _named_vector(ds)
            if "velocity_m_s" not in entries:
                raise BagError(f"{path}: drive_state has no velocity_m_s entry (the slip, without ground_truth)")
            wheel = Stream(ds.stamp_ns, {"omega": entries["wheel_speed_rad_s"]})
            velocity = Stream(ds.stamp_ns, {"v": entries["velocity_m_s"]})
        else:
            _require(contents, (N.WHEEL_SPEED, N.VEHICLE_VELOCITY), "the slip, without ground_truth or drive_state")
            ws, vv = arrays[N.WHEEL_SPEED], arrays[N.VEHICLE_VELOCITY]
            wheel = Stream(ws.stamp_ns, {"omega": _joint(ws, "velocity", axle)})
            velocity = Stream(vv.stamp_ns, {"v": vv.fields["twist.linear.x"]})
        v, has = velocity.on(wheel.stamps_ns, "v")
        keep = has & (np.abs(np.where(has, v, 0.0)) > 1e-6)
        omega, v = wheel.columns["omega"][keep], v[keep]
        nan = np.full(omega.size, np.nan)
        truth = Stream(wheel.stamps_ns[keep], {"slip": omega * wheel_radius_m / v - 1.0, "velocity_m_s": v,
                                               "wheel_speed_rad_s": omega, "adhesion_force_n": nan,
                                               "available_force_n": nan})
    state = None
    if N.CONTROLLER_STATE in arrays:
        cs = arrays[N.CONTROLLER_STATE]
        state = Stream(cs.stamp_ns, _named_vector(cs), keep="first")
    tc = arrays[N.TORQUE_COMMAND]
    names = list(tc.constants.get("name", ()))
    if axle in names and names.index(axle) < tc.fields["effort"].shape[1]:
        command = Stream(tc.stamp_ns, {"torque_nm": _joint(tc, "effort", axle)}, keep="first")
    elif tc.stamp_ns.size:  # every command is for another axle (or has no effort for it): nothing to evaluate
        raise BagError(_no_command_for(path, axle, names))
    else:
        command = Stream(np.zeros(0, np.int64), {})
    desired = None
    if N.DESIRED_SLIP in arrays:
        ds = arrays[N.DESIRED_SLIP]
        desired = Stream(ds.stamp_ns, {"s_d": ds.fields["vector.x"]})
    try:
        traces = assemble(truth, state, command, desired)
    except ValueError as exc:
        raise BagError(f"{path}: {exc}") from None
    return traces, contents


def traces_per_message(path: str | Path, wheel_radius_m: float = 0.625,
                       axle: str = N.DEFAULT_AXLE) -> tuple[dict[str, np.ndarray], BagContents]:
    """:func:`traces_from_bag` message by message (any layout, truncated files too)."""
    from railslip_msgs_py.contract import messages as C

    contents = read_bag(path, (N.GROUND_TRUTH, N.CONTROLLER_STATE, N.TORQUE_COMMAND, N.DESIRED_SLIP,
                               N.WHEEL_SPEED, N.VEHICLE_VELOCITY, N.DRIVE_STATE))
    _require(contents, (N.TORQUE_COMMAND,), "the commands to evaluate")
    a = TraceAssembler()
    has_truth = N.GROUND_TRUTH in contents.topics
    from_drive = not has_truth and N.WHEEL_SPEED not in contents.topics and N.DRIVE_STATE in contents.topics
    _check_types(path, contents.topics, (N.CONTROLLER_STATE, N.TORQUE_COMMAND, N.DESIRED_SLIP) + (
        (N.GROUND_TRUTH,) if has_truth else (N.DRIVE_STATE,) if from_drive else (N.WHEEL_SPEED, N.VEHICLE_VELOCITY)))
    if not has_truth and not from_drive:
        _require(contents, (N.WHEEL_SPEED, N.VEHICLE_VELOCITY), "the slip, without ground_truth or drive_state")
    wheel, velocity = {}, {}
    commands, joints_seen = 0, set()
    for topic, _, msg in contents.messages:
        stamp = C.stamp_ns(msg)
        if topic == N.GROUND_TRUTH:
            a.add_ground_truth(stamp, C.named_vector_from_msg(msg))
        elif topic == N.CONTROLLER_STATE:
            a.add_controller_state(stamp, C.named_vector_from_msg(msg))
        elif topic == N.TORQUE_COMMAND:
            try:
                a.add_torque_command(stamp, C.torque_command_from_msg(msg, axle).value)
                commands += 1
            except C.ContractError:
                joints_seen.update(getattr(msg, "name", ()))
                continue  # another axle's command
        elif topic == N.DESIRED_SLIP:
            a.add_desired_slip(stamp, float(msg.vector.x))
        elif topic == N.WHEEL_SPEED:
            try:
                wheel[stamp] = C.wheel_speed_from_msg(msg, axle).value
            except C.ContractError:  # left out and counted (the controller rejected it too), not the whole bag
                contents.left_out[topic] = contents.left_out.get(topic, 0) + 1
        elif topic == N.VEHICLE_VELOCITY:
            velocity[stamp] = float(msg.twist.linear.x)
        elif topic == N.DRIVE_STATE and from_drive:
            entries = C.named_vector_from_msg(msg)
            wheel[stamp] = float(entries["wheel_speed_rad_s"])
            if "velocity_m_s" in entries:
                velocity[stamp] = float(entries["velocity_m_s"])
    if not commands and joints_seen:  # commands there, none for this axle: nothing to evaluate
        raise BagError(_no_command_for(path, axle, sorted(joints_seen)))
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


# -- command lines ------------------------------------------------------------------------------
@file_errors_as_one_line
def evaluate_main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Metrics and plots of a recorded railslip run; of many "
                                                 "(several bags, or a folder of bags) as one table, on Dask.")
    parser.add_argument("bags", type=Path, nargs="+", metavar="BAG", help="a bag, several, or folders of bags")
    parser.add_argument("--out", type=Path, default=None,
                        help="folder for metrics.json and plots (one bag) or evaluation.csv and report.md (many)")
    parser.add_argument("--wheel-radius", type=float, default=0.625, help="R [m], without ground_truth")
    parser.add_argument("--axle", default=N.DEFAULT_AXLE, help="the joint (axle_joint) to evaluate")
    engine = parser.add_mutually_exclusive_group()
    engine.add_argument("--scheduler", default=None, help="many bags: address of a running Dask scheduler")
    engine.add_argument("--workers", type=int, default=None, help="many bags: local cluster size (default: cores)")
    args = parser.parse_args(argv)
    if args.workers is not None and args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    if not args.wheel_radius > 0.0:  # the measured slip's R (without ground_truth); NaN refused too
        parser.error(f"--wheel-radius must be > 0 m, got {args.wheel_radius}")
    from railslip_sim.evaluation.fleet import is_bag

    if len(args.bags) > 1 or not is_bag(args.bags[0]):
        return _evaluate_fleet_main(args)
    args.bag = args.bags[0]
    try:
        traces, contents = traces_from_bag(args.bag, args.wheel_radius, args.axle)
        for topic, count in contents.left_out.items():
            print(f"warning: {count} {topic} messages break the contract (no joint {args.axle!r} or too few "
                  "entries): left out", file=sys.stderr)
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
        from railslip_sim.evaluation.plots import plot_run

        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "metrics.json").write_text(json.dumps(metrics.as_dict(), indent=2))
        plot_run(traces, args.out, title=str(args.bag))
        print(f"metrics and plots in {args.out}")
    return 0


def _evaluate_fleet_main(args) -> int:
    from railslip_sim.evaluation import fleet
    from railslip_sim.evaluation.engine import EngineError, progress_bar

    try:
        bags = fleet.find_bags(args.bags)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        rows = fleet.evaluate_fleet(bags, args.wheel_radius, args.axle, scheduler=args.scheduler, workers=args.workers,
                                    progress=progress_bar(f"evaluate {len(bags)} bags",
                                                          lambda o: not o.ok or o.value["status"] != "ok"))
    except EngineError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    table = fleet.markdown(rows)
    print(table)
    failed = sum(r["status"] != "ok" for r in rows)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        fleet.write_csv(rows, args.out / "evaluation.csv")
        (args.out / "report.md").write_text(f"# railslip fleet evaluation\n\n{len(rows)} bags, {failed} failed.\n\n"
                                            + table + "\n")
        print(f"table in {args.out / 'evaluation.csv'}")
    print(f"{len(rows)} bags evaluated, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(evaluate_main())
