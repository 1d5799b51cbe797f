# SPDX-License-Identifier: Apache-2.0
"""Offline runs written as bags, evaluated and re-run: the bag carries every input of every law
(vehicle_acceleration for the slip-velocity laws, desired_slip with ds_d/dt, the sensor readings
with their noise), re-runs copy the recorded sensor bytes, and evaluation reads joints by name."""

import numpy as np
import pytest
from cases import CONFIG, run_case

from railslip_control.runtime.parameters import current_map, load_params_file
from railslip_msgs_py.bag.mcap_bag import BagReader, BagWriter
from railslip_msgs_py.contract import messages as C
from railslip_sim.evaluation.bag_evaluation import SENSOR_TOPICS, traces_from_bag
from railslip_sim.ros.bag_rerun import rerun, write_run_bag

# 1 s of Sec. 3 with sensor noise (0.01 % of v, 0.01 m/s^2 on dv/dt) and a ramp of s_d
# (ds_d/dt = 0.04 1/s): the re-run must get the noisy readings and the rate the law got, or its
# commands differ. (More noise saturates the command most of the time, which would make
# "the commands match" a weak check.)
SCENARIO = "ep07_sec3.yaml"
OVERRIDES = {"duration_s": 1.0, "slip_profile_t_s": [0.0, 1.0], "slip_profile_s_d": [0.08, 0.12],
             "sensors.velocity_noise_relative": 1e-4, "sensors.accel_noise_m_s2": 0.01}


@pytest.fixture(scope="module", params=["theorem6", "theorem3"])
def offline_bag(request, tmp_path_factory):
    law = request.param
    traces, _, _ = run_case(law, SCENARIO, scenario_overrides=OVERRIDES)
    values = load_params_file(CONFIG / f"ep07_{law}.yaml")
    bag = write_run_bag(traces, tmp_path_factory.mktemp(law) / "bag", current_map(values))
    return law, values, traces, bag


def test_offline_bag_has_every_input_of_every_law(offline_bag):
    _, _, traces, bag = offline_bag
    reader = BagReader(bag)
    counts = {}
    for m in reader:
        counts[m.topic] = counts.get(m.topic, 0) + 1
    for topic in SENSOR_TOPICS:
        assert counts.get("/" + topic) == traces["t_s"].size, topic


def test_rerun_of_an_offline_bag_reproduces_the_law(offline_bag, tmp_path):
    """Theorem 6 (slip velocity, needs dv/dt) and Theorem 3 re-run on the offline bag through the
    node's ControllerCore: the commands of the offline run, not 0 N m."""
    law, values, traces, bag = offline_bag
    result = rerun(bag, values, tmp_path / "rerun")
    n = traces["t_s"].size
    assert result["compared"] == n
    commands = np.array([result["commands"][k] for k in sorted(result["commands"])])
    assert np.median(np.abs(commands)) > 1e4  # a real torque, not the 0 N m guard
    assert np.mean(np.abs(commands) < values["limits.torque_max_nm"]) > 0.8  # mostly not at the limit
    assert np.any(traces["velocity_measured_m_s"] != traces["velocity_m_s"])  # noisy readings, not the truth
    assert result["max_difference_nm"] <= 1e-6, (law, result["max_difference_nm"])


def test_rerun_copies_the_recorded_sensor_bytes(offline_bag, tmp_path):
    """Recorded bytes pass through untouched, even where re-serialising would change them: here
    the CDR of every wheel_speed message is padded to 4 bytes with the pad count in the
    encapsulation options, as some DDS implementations send it."""
    _, values, _, bag = offline_bag
    padded = tmp_path / "padded"
    writer = BagWriter(padded)
    reader = BagReader(bag)
    messages = list(reader)
    for topic, (channel, schema) in reader.scan_channels().items():
        writer.add_topic(topic, schema.name, [])
    original = {}
    for m in messages:
        data = m.data
        if m.topic == "/wheel_speed":
            pad = -len(data) % 4 or 4
            data = data[:3] + bytes([pad]) + data[4:] + bytes(pad)
        original.setdefault(m.topic, []).append(data)
        writer.write(m.topic, m.log_time_ns, data)
    writer.close()
    result = rerun(padded, values, tmp_path / "out")
    assert result["max_difference_nm"] <= 1e-6
    copied = {}
    for m in BagReader(tmp_path / "out"):
        copied.setdefault(m.topic, []).append(m.data)
    for topic in SENSOR_TOPICS:
        assert copied["/" + topic] == original["/" + topic], topic


def test_evaluate_reads_the_axle_by_joint_name(offline_bag, tmp_path):
    """A wheel_speed JointState with two axles (ours second) and commands of both axles: the
    evaluation finds axle_1's entries by name, as the controller does."""
    _, _, traces, bag = offline_bag
    two = tmp_path / "two_axles"
    writer = BagWriter(two)
    reader = BagReader(bag)
    messages = list(reader)
    for topic, (_, schema) in reader.scan_channels().items():
        if topic != "/ground_truth":  # a vehicle's bag: slip from wheel speed and velocity
            writer.add_topic(topic, schema.name, [])
    from rclpy.serialization import serialize_message

    from railslip_msgs_py.bag.mcap_bag import decoder

    decode = decoder()
    for m in messages:
        if m.topic == "/ground_truth":
            continue
        data = m.data
        if m.topic == "/wheel_speed":
            own = C.wheel_speed_from_msg(decode(m))
            data = serialize_message(C.wheel_speed_msg(own.stamp_ns, {"axle_2": 1.0, "axle_1": own.value}))
        if m.topic == "/torque_command":
            other = C.torque_command_msg(C.stamp_ns(decode(m)), -1.0, "axle_2")
            writer.write(m.topic, m.log_time_ns, serialize_message(other))
        writer.write(m.topic, m.log_time_ns, data)
    writer.close()
    single, _ = traces_from_bag(bag)
    both, _ = traces_from_bag(two, wheel_radius_m=0.625)
    np.testing.assert_array_equal(both["torque_command_nm"], traces["torque_command_nm"])
    measured_slip = traces["wheel_speed_measured_rad_s"] * 0.625 / traces["velocity_measured_m_s"] - 1.0
    np.testing.assert_allclose(both["slip"], measured_slip, rtol=0, atol=1e-12)
    assert single["torque_command_nm"].size == both["torque_command_nm"].size


def _as_drive_state_bag(bag, out, keep_truth: bool = True):
    """The offline bag with its five sensor topics folded into one drive_state per sample (what
    the simulator publishes with ``inputs: drive_state``), everything else copied."""
    from rclpy.serialization import serialize_message

    from railslip_msgs_py.bag.mcap_bag import decoder

    decode = decoder()
    reader = BagReader(bag)
    writer = BagWriter(out)
    for topic, (_, schema) in reader.scan_channels().items():
        if topic.lstrip("/") not in SENSOR_TOPICS and (keep_truth or topic != "/ground_truth"):
            writer.add_topic(topic, schema.name, [])
    writer.add_topic("/drive_state", "sensor_msgs/msg/JointState", [])
    readers = {"wheel_speed": C.wheel_speed_from_msg, "vehicle_velocity": C.vehicle_velocity_from_msg,
               "vehicle_acceleration": C.vehicle_acceleration_from_msg,
               "motor_current": C.motor_current_from_msg, "desired_slip": C.desired_slip_from_msg}
    by_stamp, log_time = {}, {}
    for m in reader:
        short = m.topic.lstrip("/")
        if short in readers:
            sample = readers[short](decode(m))
            by_stamp.setdefault(sample.stamp_ns, {})[short] = sample
            log_time[sample.stamp_ns] = max(log_time.get(sample.stamp_ns, 0), m.log_time_ns)
        elif keep_truth or m.topic != "/ground_truth":
            writer.write(m.topic, m.log_time_ns, m.data)
    for t, s in sorted(by_stamp.items()):
        msg = C.drive_state_msg(t, s["wheel_speed"].value, s["vehicle_velocity"].value,
                                s["vehicle_acceleration"].value, s["motor_current"].value,
                                s["motor_current"].extra, s["desired_slip"].value, s["desired_slip"].extra)
        writer.write("/drive_state", log_time[t], serialize_message(msg))
    writer.close()
    return out


def test_rerun_of_a_drive_state_bag_reproduces_the_law(offline_bag, tmp_path):
    """A run with ``inputs: drive_state`` records its inputs on drive_state alone (the recorder's
    default topics hold it): the re-run feeds them as the node does and gets the same commands."""
    law, values, traces, bag = offline_bag
    drive_bag = _as_drive_state_bag(bag, tmp_path / "drive")
    result = rerun(drive_bag, values, tmp_path / "rerun")
    assert result["compared"] == traces["t_s"].size
    assert result["max_difference_nm"] <= 1e-6, (law, result["max_difference_nm"])
    copied = {m.topic for m in BagReader(tmp_path / "rerun")}
    assert "/drive_state" in copied and "/wheel_speed" not in copied


def test_evaluate_reads_the_measured_slip_from_drive_state(offline_bag, tmp_path):
    """Without ground_truth the slip is the measured one (4), here from drive_state's entries."""
    _, _, traces, bag = offline_bag
    drive_bag = _as_drive_state_bag(bag, tmp_path / "drive", keep_truth=False)
    evaluated, _ = traces_from_bag(drive_bag)
    measured_slip = traces["wheel_speed_measured_rad_s"] * 0.625 / traces["velocity_measured_m_s"] - 1.0
    np.testing.assert_allclose(evaluated["slip"], measured_slip, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(evaluated["torque_command_nm"], traces["torque_command_nm"])


def test_rerun_names_the_inputs_a_bag_lacks(offline_bag, tmp_path):
    from railslip_msgs_py.bag.mcap_bag import BagError

    _, values, _, bag = offline_bag
    empty = tmp_path / "no_inputs"
    writer = BagWriter(empty)
    reader = BagReader(bag)
    for topic, (_, schema) in reader.scan_channels().items():
        if topic.lstrip("/") not in SENSOR_TOPICS:
            writer.add_topic(topic, schema.name, [])
    for m in reader:
        if m.topic.lstrip("/") not in SENSOR_TOPICS:
            writer.write(m.topic, m.log_time_ns, m.data)
    writer.close()
    with pytest.raises(BagError, match="lacks wheel_speed, vehicle_velocity, motor_current.*drive_state"):
        rerun(empty, values, None)
    with pytest.raises(BagError, match="traction_demand"):  # the demand the law was limited by
        rerun(bag, {**values, "demand.enabled": True, "demand.source": "topic"}, None)
