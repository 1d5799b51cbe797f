# SPDX-License-Identifier: Apache-2.0
"""The bag format against rosbag2's jazzy sources (no DDS): the MCAP metadata record, channel
metadata, metadata.yaml's fields, and the recorder's QoS request (docs/bags.md cites the files)."""

import yaml
from hypothesis import given
from hypothesis import strategies as st

from railslip_msgs_py.bag.mcap_bag import BagWriter
from railslip_msgs_py.bag.qos_adaptation import adapt_request_to_offers

# YAML::convert<rosbag2_storage::BagMetadata>::encode, rosbag2_storage/include/rosbag2_storage/yaml.hpp (jazzy)
BAG_METADATA_FIELDS = ["version", "storage_identifier", "duration", "starting_time", "message_count",
                       "topics_with_message_count", "compression_format", "compression_mode",
                       "relative_file_paths", "files", "custom_data", "ros_distro"]
QOS = {"history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile",
       "deadline": {"sec": 9223372036, "nsec": 854775807}, "lifespan": {"sec": 9223372036, "nsec": 854775807},
       "liveliness": "automatic", "liveliness_lease_duration": {"sec": 9223372036, "nsec": 854775807},
       "avoid_ros_namespace_conventions": False}
CLOCK_CDR = b"\x00\x01\x00\x00" + bytes(8)  # rosgraph_msgs/Clock, t = 0
# rosgraph_msgs/msg/Clock's type hash in Jazzy (rosbags checks it against its own type store)
CLOCK_HASH = "RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564"


def _bag(tmp_path):
    writer = BagWriter(tmp_path / "bag")
    writer.add_topic("/clock", "rosgraph_msgs/msg/Clock", [QOS], CLOCK_HASH)
    writer.write("/clock", 2_000, CLOCK_CDR, publish_time_ns=1_500)
    writer.write("/clock", 5_000, CLOCK_CDR, publish_time_ns=4_000)
    writer.close()
    return tmp_path / "bag"


def test_mcap_metadata_record_is_what_jazzy_writes_and_reads(tmp_path):
    """rosbag2_storage_mcap (jazzy) writes Metadata "rosbag2" = {serialized_metadata: YAML of
    BagMetadata} and reads it back with YAML::convert<BagMetadata>::decode, which wants
    ``version`` at the top: a ``rosbag2_bagfile_information:`` wrapper makes it fail."""
    from mcap.reader import make_reader

    bag = _bag(tmp_path)
    with open(bag / "bag_0.mcap", "rb") as f:
        reader = make_reader(f)
        records = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        assert reader.get_header().profile == "ros2"
        (channel,) = reader.get_summary().channels.values()
        messages = [(m.log_time, m.publish_time, m.sequence) for _, _, m in reader.iter_messages()]
    (record,) = records
    assert set(record.metadata) == {"serialized_metadata"}
    inner = yaml.safe_load(record.metadata["serialized_metadata"])
    assert list(inner) == BAG_METADATA_FIELDS
    assert inner["version"] == 9 and inner["ros_distro"] == "jazzy" and inner["storage_identifier"] == "mcap"
    assert inner["message_count"] == 2 and inner["duration"] == {"nanoseconds": 3_000}
    assert inner["starting_time"] == {"nanoseconds_since_epoch": 2_000}
    outer = yaml.safe_load((bag / "metadata.yaml").read_text())
    assert list(outer) == ["rosbag2_bagfile_information"] and outer["rosbag2_bagfile_information"] == inner
    (topic,) = inner["topics_with_message_count"]
    assert list(topic["topic_metadata"]) == ["name", "type", "serialization_format", "offered_qos_profiles",
                                             "type_description_hash"]
    assert list(inner["files"][0]) == ["path", "starting_time", "duration", "message_count"]
    # channel metadata: the two keys create_topic() sets, the QoS as a YAML list of version-9 mappings
    assert channel.message_encoding == "cdr" and set(channel.metadata) == {"offered_qos_profiles", "topic_type_hash"}
    assert yaml.safe_load(channel.metadata["offered_qos_profiles"]) == [QOS]
    assert channel.metadata["topic_type_hash"] == CLOCK_HASH
    # messages: log time = receive time, publish time = the sender's, sequence 0 as rosbag2 writes
    assert messages == [(2_000, 1_500, 0), (5_000, 4_000, 0)]


def test_rosbags_reads_the_folder(tmp_path):
    from rosbags.highlevel import AnyReader

    with AnyReader([_bag(tmp_path)]) as reader:
        assert [c.msgcount for c in reader.connections] == [2]
        assert [t for _, t, _ in reader.messages()] == [2_000, 5_000]


def _offer(reliability="reliable", durability="volatile"):
    return {**QOS, "reliability": reliability, "durability": durability}


def test_qos_request_as_rosbag2_adapts_it():
    """Rosbag2QoS::adapt_request_to_offers (rosbag2_storage/src/rosbag2_storage/qos.cpp, jazzy)."""
    all_reliable = adapt_request_to_offers("/t", [_offer(), _offer()])
    assert (all_reliable.reliability, all_reliable.durability, all_reliable.warnings) == ("reliable", "volatile", ())
    mixed = adapt_request_to_offers("/t", [_offer("reliable"), _offer("best_effort")])
    assert mixed.reliability == "best_effort" and "some, but not all" in mixed.warnings[0]
    assert adapt_request_to_offers("/t", [_offer("best_effort")]).reliability == "best_effort"
    latched = adapt_request_to_offers("/t", [_offer(durability="transient_local")] * 2)
    assert latched.durability == "transient_local" and latched.warnings == ()
    half = adapt_request_to_offers("/t", [_offer(durability="transient_local"), _offer()])
    assert half.durability == "volatile" and "transient_local" in half.warnings[0]
    assert adapt_request_to_offers("/t", []).reliability == "reliable"  # Rosbag2QoS{} default


@given(st.lists(st.tuples(st.sampled_from(["reliable", "best_effort"]),
                          st.sampled_from(["volatile", "transient_local"])), min_size=1, max_size=6))
def test_qos_request_matches_every_offer(offers):
    """A request matches an offer when it asks no more than the offer gives (reliable needs a
    reliable offer, transient_local a transient_local one); the request asks the most that still
    matches all."""
    request = adapt_request_to_offers("/t", [_offer(r, d) for r, d in offers])
    assert request.reliability == ("reliable" if all(r == "reliable" for r, _ in offers) else "best_effort")
    assert request.durability == ("transient_local" if all(d == "transient_local" for _, d in offers)
                                  else "volatile")


def test_the_decoder_decodes_each_message_with_its_own_schema(tmp_path):
    """Two channels whose schemas share a name but not a definition (a bag merged from two versions of a
    message): decoder() gives each message its own schema's fields. It once kept one decoder per schema name,
    so the second channel's messages were read with the first one's definition."""
    from mcap.writer import Writer
    from mcap_ros2._dynamic import serialize_dynamic

    from railslip_msgs_py.bag.mcap_bag import BagReader, decoder

    old, new = "float64 x\n", "int32 flag\nfloat64 x\n"
    path = tmp_path / "two_versions.mcap"
    with open(path, "wb") as f:
        writer = Writer(f)
        writer.start(profile="ros2", library="test")
        for i, (topic, text, msg) in enumerate((("/a", old, {"x": 1.5}), ("/b", new, {"flag": 7, "x": 2.5}))):
            schema = writer.register_schema("test_msgs/msg/Reading", "ros2msg", text.encode())
            channel = writer.register_channel(topic, "cdr", schema)
            writer.add_message(channel, i, serialize_dynamic("test_msgs/msg/Reading", text)["test_msgs/msg/Reading"](msg), i)
        writer.finish()
    decode = decoder()
    got = {m.topic: decode(m) for m in BagReader(path)}
    assert got["/a"].x == 1.5
    assert (got["/b"].flag, got["/b"].x) == (7, 2.5)
