# SPDX-License-Identifier: Apache-2.0
"""Recording, reading back, evaluating, re-running and playing bags, with real processes and two
independent readers (rosbags, and the mcap library's own reader)."""

import os
import re
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from cases import CONFIG, REPO
from ros_harness import LISTEN, RosHarness, next_domain_id
from stalls import Staller

from railslip_control.runtime.parameters import load_params_file
from railslip_msgs_py.bag.mcap_bag import BagError, BagReader, BagWriter, count_by_topic, decoder
from railslip_msgs_py.contract import messages as C
from railslip_sim.evaluation.bag_evaluation import evaluate_main, traces_from_bag
from railslip_sim.evaluation.metrics import run_metrics
from railslip_sim.ros.bag_rerun import rerun, rerun_main
from railslip_sim.ros.dds_experiment import run_ros

STEPS = 2000
SIM_TOPICS = ("/wheel_speed", "/vehicle_velocity", "/vehicle_acceleration", "/motor_current", "/desired_slip",
              "/ground_truth", "/clock")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A 2 s Sec. 3 run over DDS with the recorder on: (run folder, live traces, live metrics)."""
    tmp = tmp_path_factory.mktemp("recorded")
    doc = yaml.safe_load((CONFIG / "ep07_sec3.yaml").read_text())
    doc["/**"]["ros__parameters"]["duration_s"] = STEPS / 1000
    scenario = tmp / "scenario.yaml"
    scenario.write_text(yaml.safe_dump(doc))
    run_dir = tmp / "run"
    traces, metrics = run_ros(scenario, CONFIG / "ep07_theorem3.yaml", run_dir, domain_id=next_domain_id())
    return run_dir, traces, metrics


def test_bag_folder_and_metadata_as_jazzy_writes_them(recorded):
    run_dir, _, _ = recorded
    bag = run_dir / "bag"
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap" and meta["ros_distro"] == "jazzy"
    assert meta["relative_file_paths"] == ["bag_0.mcap"] and (bag / "bag_0.mcap").is_file()
    assert meta["files"][0]["path"] == "bag_0.mcap" and meta["files"][0]["message_count"] == meta["message_count"]
    assert meta["duration"]["nanoseconds"] > 0 and meta["starting_time"]["nanoseconds_since_epoch"] > 1.7e18
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert set(SIM_TOPICS) | {"/torque_command", "/controller_state", "/diagnostics"} <= set(topics)
    assert sum(t["message_count"] for t in topics.values()) == meta["message_count"]
    for name, entry in topics.items():
        tm = entry["topic_metadata"]
        assert tm["serialization_format"] == "cdr" and re.fullmatch(r"\w+/msg/\w+", tm["type"])
        assert tm["type_description_hash"].startswith("RIHS01_")
        (qos,) = tm["offered_qos_profiles"]  # one publisher each
        assert qos["reliability"] in ("reliable", "best_effort") and qos["durability"] == "volatile"
        assert set(qos) == {"history", "depth", "reliability", "durability", "deadline", "lifespan",
                            "liveliness", "liveliness_lease_duration", "avoid_ros_namespace_conventions"}
        assert qos["deadline"] == {"sec": 9223372036, "nsec": 854775807}  # infinite, as rosbag2 writes it


def test_every_published_message_is_in_the_bag(recorded):
    """Full rate, nothing lost: every simulator topic has exactly one message per step, and the
    controller answered every step (plus its watchdog ramp after the simulator ended)."""
    run_dir, _, _ = recorded
    counts = count_by_topic(run_dir / "bag")
    for topic in SIM_TOPICS:
        assert counts[topic] == STEPS, topic
    reader = BagReader(run_dir / "bag")
    decode = decoder()
    stamps = {C.stamp_ns(decode(m)) for m in reader if m.topic == "/torque_command"}
    assert {k * 1_000_000 for k in range(STEPS)} <= stamps
    assert not reader.truncated


def test_rosbags_reads_the_bag_and_decodes_what_was_published(recorded):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    run_dir, traces, _ = recorded
    with AnyReader([run_dir / "bag"], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert conns["/ground_truth"].msgtype == "sensor_msgs/msg/JointState"
        assert conns["/motor_current"].msgtype == "geometry_msgs/msg/Vector3Stamped"
        assert conns["/ground_truth"].msgcount == STEPS
        slips = {}
        for conn, _, raw in reader.messages(connections=[conns["/ground_truth"]]):
            msg = reader.deserialize(raw, conn.msgtype)
            slips[msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec] = msg.position[list(msg.name).index("slip")]
    live = dict(zip(np.round(traces["t_s"] * 1e9).astype(int), traces["slip"]))
    assert len(slips) == STEPS and all(slips[k] == live[k] for k in slips)


def test_mcap_reader_sees_the_ros2_profile_schemas_and_qos(recorded):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    run_dir, traces, _ = recorded
    with open(run_dir / "bag" / "bag_0.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert all(s.encoding == "ros2msg" for s in summary.schemas.values())
        assert all(c.message_encoding == "cdr" and "offered_qos_profiles" in c.metadata
                   and c.metadata["topic_type_hash"].startswith("RIHS01_") for c in summary.channels.values())
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        assert set(meta["rosbag2"]) == {"serialized_metadata"}
        assert yaml.safe_load(meta["rosbag2"]["serialized_metadata"])["ros_distro"] == "jazzy"
        commands = [(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, m.effort[0])
                    for _, _, _, m in reader.iter_decoded_messages(topics=["/torque_command"], log_time_order=True)]
    # The answer to sample k is the first command stamped k ms. A stall of the lockstep loop
    # (> watchdog_timeout_s of wall time between two samples) makes the controller publish
    # watchdog commands that repeat the stamp of the last answered sample (core.tick, "frozen"),
    # and it ramps after the simulator ends: those are extra messages with old stamps, never a
    # new stamp, so they cannot be taken for an answer -- nor shift the answers here.
    answers: dict[int, float] = {}
    for stamp_ns, torque_nm in commands:
        answers.setdefault(stamp_ns, torque_nm)
    assert set(answers) == {k * 1_000_000 for k in range(STEPS)}
    np.testing.assert_array_equal([answers[k * 1_000_000] for k in range(STEPS)], traces["torque_command_nm"])


def test_evaluate_a_recorded_run_gives_the_live_metrics(recorded, tmp_path, capsys):
    run_dir, _, live = recorded
    traces, contents = traces_from_bag(run_dir / "bag")
    offline = run_metrics(traces)
    assert offline.rms_slip_error == live.rms_slip_error
    assert offline.adhesion_utilisation == live.adhesion_utilisation
    assert offline.torque_total_variation_nm == pytest.approx(live.torque_total_variation_nm, rel=1e-12)
    assert evaluate_main([str(run_dir / "bag"), "--out", str(tmp_path / "eval")]) == 0
    assert (tmp_path / "eval" / "fig5_slip.png").is_file() and (tmp_path / "eval" / "metrics.json").is_file()
    assert "adhesion utilisation" in capsys.readouterr().out


def test_rerun_reproduces_the_recorded_commands_and_writes_a_bag(recorded, tmp_path):
    run_dir, _, _ = recorded
    values = load_params_file(CONFIG / "ep07_theorem3.yaml")
    same = rerun(run_dir / "bag", values, tmp_path / "rerun")
    assert same["compared"] == STEPS and same["max_difference_nm"] <= 1e-6
    from rosbags.highlevel import AnyReader

    with AnyReader([tmp_path / "rerun"]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts["/torque_command"] == STEPS and counts["/wheel_speed"] == STEPS
    retuned = rerun(run_dir / "bag", {**values, "gains.k": 200.0})
    assert retuned["max_difference_nm"] > 100.0
    assert rerun_main([str(run_dir / "bag"), "--controller", str(CONFIG / "ep07_theorem3.yaml"),
                       "--set", "gains.k=-1.0"]) == 2


def test_a_recorded_drive_state_run_is_in_the_bag_and_re_runs(tmp_path):
    """The main job with ``inputs: drive_state`` and the recorder (its default topics): the run
    starts (before, the recorder did not subscribe drive_state, the simulator waited for its third
    subscriber for ever), the bag holds every drive_state, and the re-run reproduces the commands."""
    doc = yaml.safe_load((CONFIG / "ep07_sec3.yaml").read_text())
    doc["/**"]["ros__parameters"]["duration_s"] = 0.6  # past the metrics' 0.5 s transient
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(yaml.safe_dump(doc))
    run_dir = tmp_path / "run"
    run_ros(scenario, CONFIG / "ep07_theorem3.yaml", run_dir, domain_id=next_domain_id(), inputs="drive_state",
            timeout_s=120.0)
    counts = count_by_topic(run_dir / "bag")
    assert counts["/drive_state"] == 600 and "/wheel_speed" not in counts, counts
    result = rerun(run_dir / "bag", load_params_file(CONFIG / "ep07_theorem3.yaml"))
    assert result["compared"] == 600 and result["max_difference_nm"] <= 1e-6


def test_missing_topics_and_truncated_files_give_clear_errors(recorded, tmp_path, capsys):
    run_dir, _, _ = recorded
    only_clock = tmp_path / "only_clock"
    writer = BagWriter(only_clock)
    writer.add_topic("/clock", "rosgraph_msgs/msg/Clock", [])
    writer.write("/clock", 1, b"\x00\x01\x00\x00" + bytes(8))
    writer.close()
    with pytest.raises(BagError, match="lacks torque_command"):
        traces_from_bag(only_clock)
    with pytest.raises(BagError, match="lacks wheel_speed, vehicle_velocity, motor_current"):
        rerun(only_clock, load_params_file(CONFIG / "ep07_theorem3.yaml"))
    assert evaluate_main([str(only_clock)]) == 2
    assert "lacks torque_command" in capsys.readouterr().err
    # cut the recorded file in the middle: the complete chunks are still evaluated, with a warning
    cut = tmp_path / "cut"
    cut.mkdir()
    data = (run_dir / "bag" / "bag_0.mcap").read_bytes()
    (cut / "cut_0.mcap").write_bytes(data[: len(data) // 2])
    reader = BagReader(cut)
    n = sum(1 for _ in reader)
    assert reader.truncated and 0 < n < sum(count_by_topic(run_dir / "bag").values())
    assert evaluate_main([str(cut)]) == 0
    assert "truncated" in capsys.readouterr().err
    (cut / "cut_0.mcap").write_bytes(data[:5])
    assert evaluate_main([str(cut)]) == 2
    with pytest.raises(BagError, match="no bag at"):
        BagReader(tmp_path / "nowhere")


# -- the recorder process on its own --------------------------------------------------------------
@pytest.fixture
def ros(tmp_path):
    harness = RosHarness(tmp_path)
    yield harness
    harness.close()


def _start_recorder(ros, out: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(REPO), PYTHONUNBUFFERED="1")
    log = open(ros.log_dir / f"recorder_{out.name}.log", "w")
    proc = subprocess.Popen([os.sys.executable, "-m", "railslip_msgs_py.ros.recorder_node", "--ros-args", "-p",
                             f"output:={out}"], env=env, stdout=log, stderr=subprocess.STDOUT)
    proc.log_path = log.name
    ros.procs.append(proc)
    ros.spin_until(lambda: ros.wheel.get_subscription_count() > 0, 30.0, "the recorder subscribed")
    return proc


def _publish(ros, n: int, start: int = 0, rate_hz: float = 2000.0) -> None:
    """n wheel-speed messages at about rate_hz (the closed loop's message rate is ~4500/s over all
    topics), from a KEEP_ALL publisher so that none is dropped at the source: what is missing
    afterwards was lost by the recorder."""
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    if not hasattr(ros, "bulk"):
        ros.bulk = ros.node.create_publisher(JointState, C.WHEEL_SPEED, QoSProfile(
            history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE))
        ros.spin_until(lambda: ros.bulk.get_subscription_count() > 0, 30.0, "recorder matched")
    t0 = time.monotonic()
    for k in range(start, start + n):
        ros.bulk.publish(C.wheel_speed_msg(k * 1_000_000, {C.DEFAULT_AXLE: 17.6 + 1e-3 * k}))
        if k % 20 == 0:
            ros.spin_for(max(0.0, t0 + (k - start) / rate_hz - time.monotonic()))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_recorder_finalises_on_sigint_and_sigterm(ros, tmp_path, sig):
    out = tmp_path / "bag"
    rec = _start_recorder(ros, out)
    _publish(ros, 3000)
    # every message acknowledged by the recorder's reader (judged by DDS, not by a wall-clock
    # wait): the recorder drains its readers after the signal, so all 3000 must be in the bag
    from rclpy.duration import Duration

    assert ros.bulk.wait_for_all_acked(Duration(seconds=60))
    rec.send_signal(sig)
    assert rec.wait(20) == 0, ros.log(rec)
    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    assert counts["/wheel_speed"] == 3000 and meta["message_count"] == sum(counts.values()), counts
    reader = BagReader(out)
    assert sum(1 for m in reader if m.topic == "/wheel_speed") == 3000 and not reader.truncated


def test_recorder_killed_with_sigkill_leaves_readable_chunks(ros, tmp_path):
    out = tmp_path / "bag"
    rec = _start_recorder(ros, out)
    _publish(ros, 10000)
    from rclpy.duration import Duration

    # Every message acknowledged by the recorder's reader (judged by DDS), then the recorder's
    # complete chunks in the file are counted until they hold all but (at most) the last 64 KiB
    # chunk's ~800 messages. (A wall-clock "file size unchanged for 1 s" stood here before: a
    # stalled recorder looked finished, and was killed with 1976 of 10000 written.) The 60 s is a
    # timeout, not the property: a recorder that loses or never flushes messages never gets there.
    assert ros.bulk.wait_for_all_acked(Duration(seconds=60))
    deadline = time.monotonic() + 60.0
    before = 0
    while before < 10000 - 1000 and time.monotonic() < deadline:
        ros.spin_for(0.2)
        try:
            before = sum(1 for _ in BagReader(out))
        except BagError:  # not even a first record in the file yet
            before = 0
    rec.send_signal(signal.SIGKILL)
    rec.wait(10)
    assert not (out / "metadata.yaml").exists()
    reader = BagReader(out)
    decode = decoder()
    stamps = [C.stamp_ns(decode(m)) for m in reader]
    assert reader.truncated
    # every complete chunk survived the kill (nothing readable before it is lost), and they hold
    # all but (at most) the last chunk: the messages in order, none missing
    assert 10000 - 1000 <= before <= len(stamps) < 10000, (before, len(stamps))
    assert stamps == [k * 1_000_000 for k in range(len(stamps))]


def test_recorder_unwritable_path_and_full_disk(ros, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    env = dict(os.environ, PYTHONPATH=str(REPO))
    bad = subprocess.run([os.sys.executable, "-m", "railslip_msgs_py.ros.recorder_node", "--ros-args", "-p",
                          f"output:={blocker / 'bag'}"], env=env, capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "cannot write a bag" in bad.stderr
    tiny = tmp_path / "tiny"
    tiny.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(tiny)], check=True)
    try:
        rec = _start_recorder(ros, tiny / "bag")
        _publish(ros, 8000)  # ~600 kB into 256 kB
        assert rec.wait(30) == 2
        log = ros.log(rec)
        assert "the disk is full" in log and "complete chunks written so far stay readable" in log
        assert sum(1 for _ in BagReader(tiny / "bag")) > 0
    finally:
        subprocess.run(["umount", str(tiny)], check=True)


# Played beside wheel_speed they would be 8 more messages per step, ~18,000/s at 2x: more than a
# Python player keeps up with on a loaded 2-core machine (measured with a CPU hog: median slope
# 1.37, a steady lag, not a stall). The pace is judged on wheel_speed alone, so they are left out.
OTHER_SAMPLED_TOPICS = ("torque_command", "controller_state", "vehicle_velocity", "vehicle_acceleration",
                        "motor_current", "desired_slip", "ground_truth", "clock")


def test_play_publishes_with_original_timing(recorded, ros):
    """Play the recorded run at 2x into this graph: every wheel-speed sample arrives, in order, and
    at the recorded pace / 2. The pace is judged on the wheel-speed messages themselves (their
    log times in the bag, not the bag's whole span, which holds diagnostics from before the run)
    by the median slope of arrival time over recorded time across pairs half the run apart: a
    stall of the player or of this process (0.1-0.6 s here) delays a window of messages and moves
    fewer than half of the pairs, so the median stays the player's pace. Slack 20 %."""
    run_dir, _, _ = recorded
    rate = 2.0
    got = []
    ros.node.create_subscription(type(C.wheel_speed_msg(0, {})), C.WHEEL_SPEED,
                                 lambda m: got.append((time.monotonic(), C.stamp_ns(m))), LISTEN)
    recorded_s = {C.stamp_ns(decoder()(m)): m.log_time_ns * 1e-9 for m in BagReader(run_dir / "bag")
                  if m.topic == "/wheel_speed"}
    env = dict(os.environ, PYTHONPATH=str(REPO))
    player = subprocess.Popen([os.sys.executable, "-m", "railslip_msgs_py.ros.player_node", str(run_dir / "bag"),
                               "--rate", str(rate), "--exclude", *OTHER_SAMPLED_TOPICS,
                               "--wait-for", "wheel_speed"], env=env, stdout=subprocess.PIPE, text=True)
    try:
        ros.spin_until(lambda: len(got) >= STEPS, 120.0, "all wheel-speed samples played")
        assert player.wait(30) == 0
    finally:
        player.kill()
    assert [s for _, s in got] == [k * 1_000_000 for k in range(STEPS)]
    arrival = np.array([t for t, _ in got])
    due = np.array([recorded_s[s] for _, s in got]) / rate
    half = STEPS // 2
    slopes = (arrival[half:] - arrival[:half]) / (due[half:] - due[:half])
    assert np.median(slopes) == pytest.approx(1.0, rel=0.2)


def test_recorder_records_a_best_effort_publisher_beside_a_reliable_one(ros, tmp_path):
    """Two publishers on one topic, one reliable and one best effort: as rosbag2 does
    (Rosbag2QoS::adapt_request_to_offers), the recorder requests best effort, which matches both,
    and warns. A reliable request would not match the best-effort publisher at all."""
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    reliable = ros.node.create_publisher(Vector3Stamped, C.DESIRED_SLIP, QoSProfile(
        depth=100, reliability=ReliabilityPolicy.RELIABLE))
    best_effort = ros.node.create_publisher(Vector3Stamped, C.DESIRED_SLIP, QoSProfile(
        depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    out = tmp_path / "bag"
    rec = _start_recorder(ros, out)
    ros.spin_until(lambda: reliable.get_subscription_count() > 0, 30.0, "the recorder subscribed to desired_slip")
    for k in range(400):  # 2 s at ~200 Hz: the first few may go out before the match completes
        reliable.publish(C.desired_slip_msg(k * 1_000_000, 0.1))
        best_effort.publish(C.desired_slip_msg(k * 1_000_000, 0.2))
        ros.spin_for(0.005)
    ros.spin_for(0.5)
    rec.send_signal(signal.SIGINT)
    assert rec.wait(20) == 0, ros.log(rec)
    decode = decoder()
    values = [decode(m).vector.x for m in BagReader(out) if m.topic == "/" + C.DESIRED_SLIP]
    assert values.count(0.2) > 0 and values.count(0.1) > 0, (values.count(0.1), values.count(0.2))
    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    (topic,) = [t for t in meta["topics_with_message_count"] if t["topic_metadata"]["name"] == "/desired_slip"]
    offered = sorted(q["reliability"] for q in topic["topic_metadata"]["offered_qos_profiles"])
    assert offered == ["best_effort", "reliable"]
    assert "some, but not all, publishers on /desired_slip offer reliable" in ros.log(rec)


def test_recorded_publish_time_is_the_senders_and_log_time_the_receivers(recorded):
    """As rosbag2's recorder writes them (recorder.cpp: received_timestamp, source_timestamp from
    the RMW's message info): the source time is taken before the message is received."""
    from mcap.reader import make_reader

    run_dir, _, _ = recorded
    with open(run_dir / "bag" / "bag_0.mcap", "rb") as f:
        times = [(m.publish_time, m.log_time) for _, _, m in make_reader(f).iter_messages()]
    assert times and all(1.7e18 < p < r < p + 10**10 for p, r in times)


def test_a_recorder_that_falls_behind_loses_nothing(tmp_path):
    """The recorder stopped for 0.3 s again and again while the run goes on (lockstep is paced
    by the controller, not by the recorder): every sample is still in the bag. With a writer
    history of 10 on the sample topics a recorder more than 10 samples behind lost the oldest
    (15 of 2 000 wheel_speed samples once under a CPU hog at load 9); they are written with
    qos.sample_qos now, and the simulator waits for every topic's acknowledgements before it exits."""
    doc = yaml.safe_load((CONFIG / "ep07_sec3.yaml").read_text())
    steps = 1000
    doc["/**"]["ros__parameters"]["duration_s"] = steps / 1000
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(yaml.safe_dump(doc))
    procs = {}

    def stall_the_recorder(running):
        procs.update(running)
        staller.start({"recorder": running["recorder"]})

    staller = Staller(seed=3, stall_s=(0.3, 0.3), gap_s=(0.1, 0.1), first_after_s=0.0)
    try:
        run_ros(scenario, CONFIG / "ep07_theorem3.yaml", tmp_path / "run", domain_id=next_domain_id(),
                on_running=stall_the_recorder)
    finally:
        staller.stop()
    assert len(staller.stalls) >= 3 and set(procs) == {"controller", "simulator", "recorder"}
    counts = count_by_topic(tmp_path / "run" / "bag")
    assert {topic: counts[topic] for topic in SIM_TOPICS} == {topic: steps for topic in SIM_TOPICS}
