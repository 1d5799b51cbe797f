# SPDX-License-Identifier: Apache-2.0
"""Bulk decoding of bags against an independent per-message reader (rosbags), over generated
messages: every numeric field, stamp and name equal; a layout that changes, a truncated file and
compressed chunks handled as documented; traces in bulk equal to traces message by message."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.writer import CompressionType, Writer
from mcap_ros2._dynamic import serialize_dynamic
from rosbags.highlevel import AnyReader

from railslip_msgs_py.bag.mcap_bag import BagWriter, message_definition
from railslip_msgs_py.contract import names as N
from railslip_sim.evaluation.bag_evaluation import traces_from_bag, traces_in_bulk, traces_per_message
from railslip_sim.evaluation.bulk_decode import LayoutError, read_topics

JOINT_STATE, VECTOR3, TWIST = "sensor_msgs/msg/JointState", "geometry_msgs/msg/Vector3Stamped", \
    "geometry_msgs/msg/TwistStamped"
floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
names = st.lists(st.text(st.characters(min_codepoint=97, max_codepoint=122), min_size=1, max_size=12),
                 min_size=0, max_size=5, unique=True)


def encoder(type_name):
    return serialize_dynamic(type_name, message_definition(type_name))[type_name]


def header(stamp_ns):
    return {"stamp": {"sec": stamp_ns // 10**9, "nanosec": stamp_ns % 10**9}, "frame_id": "base_link"}


def write_bag(folder, topics, compression=None, chunk_size=4096):
    """topics: {topic: (type, [message dicts])}; messages interleaved in stamp order. Uncompressed:
    railslip's BagWriter (a rosbag2 folder); compressed: the plain mcap Writer (an .mcap file in
    the folder), which is how other tools write compressed bags."""
    items = [(i, topic, type_name, m) for topic, (type_name, msgs) in topics.items() for i, m in enumerate(msgs)]
    items.sort(key=lambda x: (x[0], x[1]))
    if compression is None:
        writer = BagWriter(folder, chunk_size=chunk_size)
        for topic, (type_name, _) in topics.items():
            writer.add_topic(topic, type_name, [])
        for i, topic, type_name, msg in items:
            writer.write(topic, i, encoder(type_name)(msg))
        writer.close()
        return folder
    folder.mkdir(parents=True)
    with open(folder / f"{folder.name}_0.mcap", "wb") as f:
        writer = Writer(f, chunk_size=chunk_size, compression=compression)
        writer.start(profile="ros2", library="test")
        channels = {}
        for topic, (type_name, _) in topics.items():
            schema = writer.register_schema(type_name, "ros2msg", message_definition(type_name).encode())
            channels[topic] = writer.register_channel(topic, "cdr", schema)
        for i, topic, type_name, msg in items:
            writer.add_message(channels[topic], i, encoder(type_name)(msg), i)
        writer.finish()
    return folder


def rosbags_messages(folder):
    out = {}
    with AnyReader([folder]) as reader:
        for conn, _, raw in reader.messages():
            out.setdefault(conn.topic.rsplit("/", 1)[-1], []).append(reader.deserialize(raw, conn.msgtype))
    return out


def same(a, b):
    return np.array_equal(np.asarray(a, dtype=float), np.asarray(b, dtype=float), equal_nan=True)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data(), n=st.integers(1, 40), joint_names=names)
def test_every_field_equals_the_independent_reader(tmp_path_factory, data, n, joint_names):
    k = len(joint_names)
    lengths = data.draw(st.tuples(st.integers(0, k), st.integers(0, k), st.integers(0, k)))
    stamps = sorted(data.draw(st.lists(st.integers(0, 2**40), min_size=n, max_size=n)))
    joints = [{"header": header(t), "name": joint_names,
               **{f: data.draw(st.lists(floats, min_size=m, max_size=m)) for f, m in
                  zip(("position", "velocity", "effort"), lengths)}} for t in stamps]
    vectors = [{"header": header(t), "vector": dict(zip("xyz", data.draw(st.tuples(floats, floats, floats))))}
               for t in stamps]
    folder = write_bag(tmp_path_factory.mktemp("bag") / "bag", {"/ns/joints": (JOINT_STATE, joints),
                                                                   "/vec": (VECTOR3, vectors)})
    arrays, types = read_topics(folder, ("joints", "vec"))
    assert types == {"joints": JOINT_STATE, "vec": VECTOR3}
    ref = rosbags_messages(folder)
    j = arrays["joints"]
    assert len(j) == n and j.constants["name"] == tuple(joint_names)
    assert np.array_equal(j.stamp_ns, [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in ref["joints"]])
    for f in ("position", "velocity", "effort"):
        assert j.fields[f].shape == (n, getattr(ref["joints"][0], f).size)
        assert same(j.fields[f], [getattr(m, f) for m in ref["joints"]])
    v = arrays["vec"]
    for axis in "xyz":
        assert same(v.fields[f"vector.{axis}"], [getattr(m.vector, axis) for m in ref["vec"]])


def test_only_the_topics_asked_for_are_decoded(tmp_path):
    msgs = [{"header": header(t), "twist": {"linear": {"x": t * 0.5}}} for t in range(5)]
    folder = write_bag(tmp_path / "bag", {"/a": (TWIST, msgs), "/b": (TWIST, msgs)})
    arrays, types = read_topics(folder, ("b", "missing"))
    assert set(arrays) == {"b"} and set(types) == {"a", "b"}
    assert same(arrays["b"].fields["twist.linear.x"], [t * 0.5 for t in range(5)])


def test_compressed_chunks_decode_the_same(tmp_path):
    msgs = [{"header": header(t), "name": ["axle_1"], "velocity": [math.sin(t)]} for t in range(500)]
    plain = read_topics(write_bag(tmp_path / "plain", {"/w": (JOINT_STATE, msgs)}), ("w",))[0]["w"]
    for compression in (CompressionType.ZSTD, CompressionType.LZ4):
        packed = read_topics(write_bag(tmp_path / compression.name, {"/w": (JOINT_STATE, msgs)}, compression),
                             ("w",))[0]["w"]
        assert same(packed.fields["velocity"], plain.fields["velocity"])
        assert np.array_equal(packed.log_time_ns, plain.log_time_ns)


def test_a_layout_that_changes_is_refused_and_evaluation_falls_back(tmp_path):
    joints = [{"header": header(t), "name": ["axle_1"] if t < 30 else ["axle_2"], "effort": [float(t)]}
              for t in range(60)]
    with pytest.raises(LayoutError, match="names, frame ids or lengths differ"):
        read_topics(write_bag(tmp_path / "names", {"/torque_command": (JOINT_STATE, joints)}), ("torque_command",))
    longer = [{"header": header(t), "name": ["axle_1"], "effort": [1.0] * (1 + t // 30)} for t in range(60)]
    with pytest.raises(LayoutError):
        read_topics(write_bag(tmp_path / "lengths", {"/torque_command": (JOINT_STATE, longer)}), ("torque_command",))


def _run_bag(folder, n=200, rename_at=None, duplicate_at=None):
    """A bag shaped like a recorded run: ground truth, commands, controller state, desired slip
    (pure encoders)."""
    truth, commands, desired, states = [], [], [], []
    c_mu = N.CONTROLLER_STATE_FIELDS.index("c_mu")
    for k in range(n):
        t = k * 1_000_000
        values = [0.1 + 1e-3 * math.sin(k), 0.3, 5e4 + k, 5.1e4, 1.9e5, 10.0 + 1e-3 * k, 17.0, 3e4, 0.01 * k]
        truth.append({"header": header(t), "name": list(N.GROUND_TRUTH_FIELDS), "position": values})
        joint = "axle_9" if rename_at is not None and k >= rename_at else "axle_1"
        commands.append({"header": header(t), "name": [joint] if joint == "axle_1" else ["axle_1", joint],
                         "effort": [1e3 * math.cos(k)] if joint == "axle_1" else [1e3 * math.cos(k), 0.0]})
        desired.append({"header": header(t), "vector": {"x": 0.1}})
        state = [0.0] * len(N.CONTROLLER_STATE_FIELDS)
        state[c_mu] = 1.0 + 1e-3 * k
        states.append({"header": header(t), "name": list(N.CONTROLLER_STATE_FIELDS), "position": state})
    if duplicate_at is not None:  # a second command and state for a stamp (a watchdog ramp, its state of
        # a later moment, stamped with an answered sample's stamp): the first one counts
        commands.insert(duplicate_at + 1, {**commands[duplicate_at], "effort": [-1.0]})
        later = list(states[duplicate_at]["position"])
        later[c_mu] = -1.0
        states.insert(duplicate_at + 1, {**states[duplicate_at], "position": later})
    return write_bag(folder, {"/ground_truth": (JOINT_STATE, truth), "/torque_command": (JOINT_STATE, commands),
                              "/controller_state": (JOINT_STATE, states), "/desired_slip": (VECTOR3, desired)})


def test_traces_in_bulk_equal_traces_message_by_message(tmp_path):
    folder = _run_bag(tmp_path / "run", duplicate_at=100)
    bulk, _ = traces_in_bulk(folder)
    slow, _ = traces_per_message(folder)
    assert bulk.keys() == slow.keys()
    for name in bulk:
        assert same(bulk[name], slow[name]), name
    assert bulk["torque_command_nm"][100] == 1e3 * math.cos(100)  # the first command of a stamp counts
    assert bulk["c_mu"][100] == 1.0 + 1e-3 * 100  # and the first state: the step's, not the watchdog's
    assert bulk["s_d"][0] == 0.1 and bulk["slip"][5] == 0.1 + 1e-3 * math.sin(5)
    changed = _run_bag(tmp_path / "changed", rename_at=100)  # joint list changes: the bulk path refuses
    with pytest.raises(LayoutError):
        traces_in_bulk(changed)
    traces, contents = traces_from_bag(changed)  # and evaluation still works, message by message
    assert traces["t_s"].size == 200 and contents.messages


def test_a_truncated_file_has_no_summary(tmp_path):
    folder = _run_bag(tmp_path / "run")
    data = (folder / "run_0.mcap").read_bytes()
    cut = tmp_path / "cut"
    cut.mkdir()
    (cut / "cut_0.mcap").write_bytes(data[: len(data) // 2])
    with pytest.raises(LayoutError, match="summary"):
        read_topics(cut, ("ground_truth",))
    traces, contents = traces_from_bag(cut)
    assert contents.truncated and 0 < traces["t_s"].size < 200
