# SPDX-License-Identifier: Apache-2.0
"""Evaluating an hour of 1 kHz data: ``evaluate`` (bulk decoding) against reading every message raw.

    .venv/bin/python tests/bench/bench_evaluate.py [--minutes 60] [--dir /tmp/railslip_bench] [--delete]

The bag is real, not scaled: ``--minutes`` of 1 kHz data written by the offline runner in one run
(what ``python -m railslip_sim.scenarios.experiment --bag`` does: ``run_files``, i.e. the compiled
closed-loop kernel with the shipped Theorem 3 pipeline, then ``write_run_bag`` through the
project's BagWriter, one message per topic and step, serialised as rclpy serialises them), a heavy train accelerating at s_d = 0.1 (see
``scenario_file``). ``--run-minutes 1`` instead repeats a 1 min run 60 times with its log times and
header stamps shifted on (``repeated_bag``, the figure of an earlier round). Bags are written once
under ``--dir`` and reused (~3-4 GB per hour; check the free space; never commit them;
``--delete`` removes them at the end).

Then, in this one run, on that bag:
- ``evaluate``: ``traces_from_bag`` + ``run_metrics``, the path ``ros2 run railslip evaluate`` takes;
- reading every message raw (no deserialisation) with rosbags ``AnyReader``, mcap's
  ``StreamReader`` and mcap's ``make_reader(...).iter_messages()``: what any evaluation that looks
  at every message costs at least;
- on a 1 min runner bag: the bulk path against the message-by-message evaluation;
- ``--make-reader``: also mcap's ``make_reader`` (the slowest of the three, ~10 min per hour here).
The machine is shared: absolute times are noisy; the ratios of this one run are the figures.
"""

from __future__ import annotations

import argparse
import os
import struct
import sys
import time
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))


def scenario_file(minutes: float, folder: Path) -> Path:
    """The Sec. 3 plant and law at s_d = 0.1 for the whole run, with the mass of a heavy train on
    the one driven axle (5 000 t, the EP07's axle load N = 196.2 kN): the train gains ~0.01 m/s per
    second, so an hour stays inside the speed band (10 -> 48 m/s) and the slip is held throughout (RMS
    slip error 0.00024 over the hour). Theorem 3 of config/ep07_theorem3.yaml on the readings
    (estimator.type none): the shipped Kalman stage's model has the 20 t bogie's mass, and with the
    5 000 t train its predicted v is so wrong that the wheel spins (slip 0.5-1.9 for the hour)."""
    doc = yaml.safe_load((REPO / "config" / "ep07_sec3.yaml").read_text())
    p = doc["/**"]["ros__parameters"]  # its base_params_file is looked up in the config folder
    p["duration_s"] = 60.0 * minutes
    p.setdefault("plant", {}).update(mass_kg=5.0e6, axle_load_n=196200.0)
    path = folder / f"bench_{minutes:g}min.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def runner_bag(minutes: float, folder: Path) -> Path:
    """``minutes`` of the offline runner's bag, written once and reused: the run of
    ``experiment.run_files`` (the compiled closed-loop kernel with the shipped Theorem 3 pipeline) and
    ``write_run_bag`` through the project's BagWriter, what ``experiment --bag`` does (without its
    traces.npz and plots), with the estimation stage off (see scenario_file)."""
    from railslip_control.paths import config_dir
    from railslip_control.runtime.parameters import current_map, load_params_file
    from railslip_sim.ros.bag_rerun import write_run_bag
    from railslip_sim.scenarios.experiment import run_files

    target = folder / f"runner_{minutes:g}min"
    bag = target / "bag"
    if (bag / "metadata.yaml").is_file():
        return bag
    folder.mkdir(parents=True, exist_ok=True)
    scenario = scenario_file(minutes, folder)
    controller = config_dir() / "ep07_theorem3.yaml"
    raw = folder / "estimator_none.yaml"  # see scenario_file: the law on the readings
    raw.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"estimator": {"type": "none"}}}}))
    started = time.perf_counter()
    traces, _, _, _ = run_files(scenario, [controller, raw],
                                say=lambda path: print(f"offline loop: {path}", file=sys.stderr))
    ran = time.perf_counter() - started
    target.mkdir(parents=True, exist_ok=True)
    write_run_bag(traces, bag, current_map(load_params_file(controller, raw)))
    print(f"wrote {bag} ({minutes:g} min of 1 kHz data): the run {ran:.0f} s, the bag "
          f"{time.perf_counter() - started - ran:.0f} s", file=sys.stderr)
    return bag


def repeated_bag(source: Path, times: int, folder: Path) -> Path:
    """The runner's bag ``times`` over in one bag: every message as the runner wrote it (rclpy's
    bytes), its log time and header.stamp (bytes 4-12 of every stamped message's CDR) shifted by
    one source span per repetition, so the stamps run on without a gap or a repeat."""
    from mcap.reader import make_reader

    from railslip_msgs_py.bag.mcap_bag import BagWriter

    bag = folder / f"{source.parent.name}_x{times}" / "bag"
    if (bag / "metadata.yaml").is_file():
        return bag
    started = time.perf_counter()
    with open(next(source.glob("*.mcap")), "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        messages = [(channel.topic, summary.schemas[channel.schema_id].name, m.log_time, m.data)
                    for _, channel, m in reader.iter_messages()]
    span = max(m[2] for m in messages) - min(m[2] for m in messages) + 1_000_000  # + one control period
    writer = BagWriter(bag)
    for topic, type_name in dict.fromkeys((m[0], m[1]) for m in messages):
        writer.add_topic(topic, type_name, [])
    for topic, _, log_ns, data in messages[:100]:
        sec, nsec = struct.unpack_from("<iI", data, 4)
        assert sec * 10**9 + nsec == log_ns, f"{topic}: bytes 4-12 are not the header stamp"
    for k in range(times):
        shift = k * span
        for topic, _, log_ns, data in messages:
            t = log_ns + shift
            writer.write(topic, t, data[:4] + struct.pack("<iI", t // 10**9, t % 10**9) + data[12:])
    writer.close()
    print(f"wrote {bag} ({times} x {source}) in {time.perf_counter() - started:.0f} s", file=sys.stderr)
    return bag


def timed(fn):
    started = time.perf_counter()
    value = fn()
    return time.perf_counter() - started, value


def raw_rosbags(bag: Path) -> int:
    from rosbags.highlevel import AnyReader

    n = 0
    with AnyReader([bag]) as reader:
        for _ in reader.messages():
            n += 1
    return n


def raw_mcap_stream(bag: Path) -> int:
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    n = 0
    with open(next(bag.glob("*.mcap")), "rb") as f:
        for record in StreamReader(f).records:
            n += isinstance(record, Message)
    return n


def raw_mcap_reader(bag: Path) -> int:
    from mcap.reader import make_reader

    n = 0
    with open(next(bag.glob("*.mcap")), "rb") as f:
        for _ in make_reader(f).iter_messages():
            n += 1
    return n


def evaluate(bag: Path, per_message: bool = False):
    from railslip_sim.evaluation.bag_evaluation import traces_from_bag, traces_per_message
    from railslip_sim.evaluation.metrics import run_metrics

    traces, _ = (traces_per_message if per_message else traces_from_bag)(bag)
    return run_metrics(traces), traces["t_s"].size


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=int, default=60, help="length of the evaluated bag")
    parser.add_argument("--run-minutes", type=float, default=None,
                        help="length of the runner's run the bag repeats (default --minutes: one run, no repetition)")
    parser.add_argument("--dir", type=Path, default=Path(os.environ.get("RAILSLIP_BENCH_DIR", "/tmp/railslip_bench")))
    parser.add_argument("--make-reader", action="store_true", help="also time mcap's make_reader (the slowest)")
    parser.add_argument("--delete", action="store_true", help="delete the bags written under --dir at the end")
    args = parser.parse_args()
    run_minutes = args.minutes if args.run_minutes is None else args.run_minutes
    source = runner_bag(run_minutes, args.dir)
    times = round(args.minutes / run_minutes)
    bag = source if times == 1 else repeated_bag(source, times, args.dir)
    size = sum(p.stat().st_size for p in bag.iterdir())
    hours = args.minutes / 60.0
    print(f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())} (2 cores)")
    print(f"bag: {bag}, {size / 1e9:.2f} GB, {args.minutes:g} min of 1 kHz data"
          + (f" ({times} x the runner's {run_minutes:g} min)" if times > 1 else " in one run of the offline runner"))
    small = runner_bag(1.0, args.dir)
    t_small, _ = timed(lambda: evaluate(small))  # also warms the imports
    t_small, _ = timed(lambda: evaluate(small))
    t_slow, _ = timed(lambda: evaluate(small, per_message=True))
    print(f"on a 1 min runner bag: bulk {t_small:.2f} s, message by message {t_slow:.2f} s "
          f"({t_slow / t_small:.1f} x the bulk path)")
    wall, (metrics, steps) = timed(lambda: evaluate(bag))
    print(f"evaluate (bulk)        : {wall:7.1f} s for {steps} steps -> {wall / hours:6.1f} s per hour "
          f"(target <= 120 s); RMS slip error {metrics.rms_slip_error:.5f}")
    readers = [("rosbags AnyReader raw", raw_rosbags), ("mcap StreamReader raw", raw_mcap_stream)]
    if args.make_reader:
        readers.append(("mcap make_reader raw", raw_mcap_reader))
    for name, fn in readers:
        t, n = timed(lambda fn=fn: fn(bag))
        print(f"{name:<23}: {t:7.1f} s for {n} messages -> evaluate takes {wall / t:.3f} x this")
    print(f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())} (2 cores)")
    if args.delete:
        import shutil

        for path in {source.parent, bag.parent, small.parent}:
            shutil.rmtree(path, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
