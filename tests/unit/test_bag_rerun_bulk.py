# SPDX-License-Identifier: Apache-2.0
"""write_run_bag's bulk serialisation (numpy from each topic's first rclpy-serialised message) writes
the same messages (topics, times, lengths, every field as rosbags decodes it) as building and
serialising every message with rclpy; a serialisation that differs from rclpy's falls back to the
per-message path; a run whose torque is not finite is refused as before."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

from railslip_control.runtime.parameters import current_map, load_params_file, make_estimator, make_law  # noqa: E402
from railslip_msgs_py.contract.messages import ContractError  # noqa: E402
from railslip_sim.ros import bag_rerun  # noqa: E402
from railslip_sim.scenarios.loader import load_scenario  # noqa: E402
from railslip_sim.scenarios.runner import run_closed_loop  # noqa: E402

CONFIG = Path(__file__).resolve().parents[2] / "config"


@pytest.fixture(scope="module")
def run():
    cfg = load_scenario(CONFIG / "ep07_sec3.yaml")
    values = load_params_file(CONFIG / "ep07_theorem3.yaml")
    traces = run_closed_loop(cfg.make_plant(), make_law(values), dataclasses.replace(cfg.scenario, duration_s=0.7),
                             estimator=make_estimator(values))
    return traces, current_map(values)


def messages(bag):
    from mcap.reader import make_reader

    with open(next(bag.glob("*.mcap")), "rb") as f:
        return [(c.topic, m.log_time, m.publish_time, m.data) for _, c, m in make_reader(f).iter_messages()]


def test_bulk_and_per_message_bags_hold_the_same_messages(run, tmp_path, monkeypatch):
    traces, motor = run
    monkeypatch.setattr(bag_rerun, "BULK_STEPS", 256)  # several batches, the last one short
    bulk = bag_rerun.write_run_bag(traces, tmp_path / "bulk" / "bag", motor)
    slow = bag_rerun.write_run_bag(traces, tmp_path / "slow" / "bag", motor, bulk=False)
    assert (bulk / "metadata.yaml").read_text() == (slow / "metadata.yaml").read_text()
    a, b = messages(bulk), messages(slow)
    assert len(a) == len(b) == 7 * traces["t_s"].size
    for (ta, la, pa, da), (tb, lb, pb, db) in zip(a, b):
        assert (ta, la, pa, len(da)) == (tb, lb, pb, len(db))
    decode = bag_rerun.decoder()  # mcap_ros2's (rosbags refuses rclpy's ground_truth padding either way)

    def decoded(bag):
        return [(m.topic, m.log_time_ns, repr(decode(m))) for m in bag_rerun.BagReader(bag)]
    assert decoded(bulk) == decoded(slow)  # every field, the NaN of the truth's missing mu included
    got = [decode(m).effort[0] for m in bag_rerun.BagReader(bulk) if m.topic == "/torque_command"]
    np.testing.assert_array_equal(got, traces["torque_command_nm"])


def test_a_difference_from_rclpy_falls_back_to_the_per_message_path(run, tmp_path, monkeypatch):
    traces, motor = run
    real = bag_rerun.serialize_message
    calls = {"n": 0}

    def drifting(msg):  # rclpy serialising differently once the templates are taken: the stamp's sec
        calls["n"] += 1
        data = real(msg)
        return data if calls["n"] <= 7 else data[:4] + bytes([data[4] ^ 1]) + data[5:]
    monkeypatch.setattr(bag_rerun, "serialize_message", drifting)
    bag = bag_rerun.write_run_bag(traces, tmp_path / "bag", motor)
    decode = bag_rerun.decoder()
    msgs = list(bag_rerun.BagReader(bag))
    assert len(msgs) == 7 * traces["t_s"].size
    stamps = [decode(m).header.stamp.sec * 10**9 + decode(m).header.stamp.nanosec for m in msgs[:50]]
    # every message is rclpy's (drifted) serialisation, written message by message: stamps off by 1 s
    assert all(s - m.log_time_ns in (10**9, -(10**9)) for s, m in zip(stamps, msgs[:50]))


def test_a_non_finite_torque_is_refused_as_before(run, tmp_path):
    traces, motor = run
    bad = {**traces, "torque_command_nm": traces["torque_command_nm"].copy()}
    bad["torque_command_nm"][5] = np.nan
    with pytest.raises(ContractError):
        bag_rerun.write_run_bag(bad, tmp_path / "bag", motor)
