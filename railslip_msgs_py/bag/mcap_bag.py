# SPDX-License-Identifier: Apache-2.0
"""rosbag2-compatible bags: a folder with ``metadata.yaml`` (version 9, what Jazzy writes) and one
MCAP file (profile ``ros2``, schemas ``ros2msg``, messages ``cdr``), written with the ``mcap``
library and read back with it. No rclpy here: the recorder node hands in serialized messages
and the QoS it discovered.

What the MCAP file holds, as rosbag2's MCAP storage plugin (jazzy,
``rosbag2_storage_mcap/src/mcap_storage.cpp``) writes it:
- header profile ``ros2``;
- one Schema per type: name ``pkg/msg/Type``, encoding ``ros2msg``, data the full message
  definition (the type's .msg text, then for each nested type a line of 80 ``=``, ``MSG:
  pkg/Type`` and its .msg text), the .msg files coming from the packages' share directories;
- one Channel per topic: encoding ``cdr``, metadata ``offered_qos_profiles`` (YAML list of the
  publishers' QoS, as ``serialize_rclcpp_qos_vector`` writes it) and ``topic_type_hash`` (RIHS01_...);
- Messages with log_time = the receive time and publish_time = the publisher's source time
  [ns since the Unix epoch] (what the recorder hands in), sequence 0 (rosbag2 writes 0);
- a Metadata record ``rosbag2`` holding one key, ``serialized_metadata``: the bag metadata as
  ``YAML::convert<BagMetadata>::encode`` writes it (``rosbag2_storage/yaml.hpp``), i.e. the
  *content* of metadata.yaml's ``rosbag2_bagfile_information`` mapping, not wrapped in that key,
  with ``ros_distro`` inside (the separate ``ROS_DISTRO`` key is what pre-Jazzy writers used;
  Jazzy reads it only as a fallback). ``ros2 bag info FILE.mcap`` and ``ros2 bag reindex`` read
  this record. rosbag2 writes it at open and again at close; railslip writes it once, at close.

metadata.yaml is ``rosbag2_bagfile_information:`` + that mapping, with the fields of metadata
version 9 in the order yaml.hpp encodes them (version, storage_identifier, duration,
starting_time, message_count, topics_with_message_count, compression_format, compression_mode,
relative_file_paths, files, custom_data, ros_distro). docs/bags.md lists what was compared.

Files are written in chunks (``chunk_size``, default 64 KiB, not compressed); the writer flushes
each finished chunk to the OS, so a recorder killed with SIGKILL leaves a file whose complete
chunks :class:`BagReader` still reads (it reports the file as truncated). ``ros2 bag reindex``
rebuilds metadata.yaml for such a file on a full ROS install.
"""

from __future__ import annotations

import errno
import re
import sys
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from struct import error as struct_error
from typing import Iterator

import yaml
from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

ROSBAG2_VERSION = 9
ROS_DISTRO = "jazzy"
METADATA_RECORD = "rosbag2"  # the MCAP Metadata record's name, as rosbag2_storage_mcap writes it
DEFINITION_SEPARATOR = "=" * 80 + "\n"
_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
               "int32", "uint32", "int64", "uint64", "string", "wstring"}
_FIELD_TYPE = re.compile(r"^\s*([A-Za-z0-9_/]+)(?:\[[^\]]*\])?\s+\S", re.M)
INFINITE_DURATION = {"sec": 9223372036, "nsec": 854775807}  # RMW_DURATION_INFINITE


class BagError(RuntimeError):
    """A bag cannot be written or read; the message says why and what to do."""


def _share_directory(package: str) -> Path:
    """share/<package> from the ament index (AMENT_PREFIX_PATH on a ROS install), else from this
    Python's prefix (the PyPI wheels install share/ into the venv without setting the variable)."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        return Path(get_package_share_directory(package))
    except (PackageNotFoundError, OSError):
        local = Path(sys.prefix) / "share" / package
        if local.is_dir():
            return local
        raise BagError(f"no message package {package!r} in the ament index or under {sys.prefix}") from None


def message_definition(type_name: str) -> str:
    """The ros2msg full text of ``pkg/msg/Type`` (dependencies in sorted order, depth first,
    each once, as rosbag2 writes them)."""
    seen: set[str] = set()

    def load(name: str) -> tuple[str, str]:
        match = re.fullmatch(r"([A-Za-z0-9_]+)/(?:msg/)?([A-Za-z0-9_]+)", name)
        if not match:
            raise BagError(f"not a message type name: {name!r}")
        package, base = match.groups()
        path = _share_directory(package) / "msg" / f"{base}.msg"
        try:
            return package, path.read_text()
        except OSError:
            raise BagError(f"no definition for {name} at {path}") from None

    def expand(name: str) -> str:
        package, text = load(name)
        deps = set()
        for field_type in _FIELD_TYPE.findall(text):
            if field_type in _PRIMITIVES:
                continue
            deps.add(field_type if "/" in field_type else f"{package}/{field_type}")
        out = text
        for dep in sorted(deps):
            if dep not in seen:
                seen.add(dep)
                out += "\n" + DEFINITION_SEPARATOR + f"MSG: {dep}\n" + expand(dep)
        return out

    return expand(type_name)


def qos_profiles_yaml(profiles: list[dict]) -> str:
    """offered_qos_profiles as rosbag2 (metadata version 9) writes it: a YAML list of mappings
    with history/reliability/durability/liveliness as strings and durations as {sec, nsec}."""
    return yaml.safe_dump(profiles, default_flow_style=False, sort_keys=False)


@dataclass
class _Topic:
    name: str
    type: str
    channel_id: int
    offered_qos: list[dict]
    type_hash: str
    count: int = 0


class BagWriter:
    """Write a bag folder. ``add_topic`` once per topic, then ``write`` serialized messages;
    ``close`` finishes the MCAP file and writes metadata.yaml."""

    def __init__(self, folder: str | Path, chunk_size: int = 64 * 1024) -> None:
        self.folder = Path(folder)
        if self.folder.exists() and any(self.folder.iterdir()):
            raise BagError(f"{self.folder} exists and is not empty: refusing to overwrite a recording")
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            self.mcap_path = self.folder / f"{self.folder.name}_0.mcap"
            self._file = open(self.mcap_path, "wb")
        except OSError as exc:
            raise BagError(f"cannot write a bag at {self.folder}: {exc.strerror}") from None
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.NONE)
        self._schemas: dict[str, int] = {}
        self.topics: dict[str, _Topic] = {}
        self.start_ns: int | None = None
        self.end_ns = 0
        self.closed = False
        self._guard(lambda: self._writer.start(profile="ros2", library="railslip"))

    def _failure(self, exc: OSError) -> BagError:
        reason = "the disk is full" if exc.errno == errno.ENOSPC else exc.strerror
        return BagError(f"writing {self.mcap_path} failed: {reason}; the complete chunks written so far "
                        f"stay readable")

    def _guard(self, action):
        try:
            return action()
        except OSError as exc:
            raise self._failure(exc) from None

    def add_topic(self, name: str, type_name: str, offered_qos: list[dict], type_hash: str = "") -> None:
        if name in self.topics:
            return
        if type_name not in self._schemas:
            data = message_definition(type_name).encode()
            self._schemas[type_name] = self._guard(
                lambda: self._writer.register_schema(name=type_name, encoding="ros2msg", data=data))
        channel_id = self._guard(lambda: self._writer.register_channel(
            topic=name, message_encoding="cdr", schema_id=self._schemas[type_name],
            metadata={"offered_qos_profiles": qos_profiles_yaml(offered_qos), "topic_type_hash": type_hash}))
        self.topics[name] = _Topic(name, type_name, channel_id, offered_qos, type_hash)

    def write(self, topic: str, log_time_ns: int, data: bytes, publish_time_ns: int | None = None) -> None:
        t = self.topics[topic]
        try:  # the recorder's hot path: no closure per message
            self._writer.add_message(t.channel_id, log_time_ns, data,
                                     log_time_ns if publish_time_ns is None else publish_time_ns, 0)
        except OSError as exc:
            raise self._failure(exc) from None
        t.count += 1
        if self.start_ns is None or log_time_ns < self.start_ns:
            self.start_ns = log_time_ns
        self.end_ns = max(self.end_ns, log_time_ns)

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())

    def metadata(self) -> dict:
        """metadata.yaml's content: ``{"rosbag2_bagfile_information": bag_metadata()}``."""
        return {"rosbag2_bagfile_information": self.bag_metadata()}

    def bag_metadata(self) -> dict:
        """The BagMetadata mapping, fields in rosbag2's encode order (metadata version 9)."""
        start = self.start_ns or 0
        duration = max(0, self.end_ns - start) if self.start_ns is not None else 0
        topics = [{
            "topic_metadata": {
                "name": t.name, "type": t.type, "serialization_format": "cdr",
                "offered_qos_profiles": t.offered_qos, "type_description_hash": t.type_hash},
            "message_count": t.count} for t in self.topics.values()]
        return {
            "version": ROSBAG2_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": self.message_count,
            "topics_with_message_count": topics,
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.mcap_path.name],
            "files": [{"path": self.mcap_path.name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration}, "message_count": self.message_count}],
            "custom_data": {},
            "ros_distro": ROS_DISTRO,
        }

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        bag = self.bag_metadata()
        record = yaml.safe_dump(bag, default_flow_style=False, sort_keys=False)
        text = yaml.safe_dump({"rosbag2_bagfile_information": bag}, default_flow_style=False, sort_keys=False)
        try:
            self._guard(lambda: self._writer.add_metadata(METADATA_RECORD, {"serialized_metadata": record}))
            self._guard(self._writer.finish)
        finally:
            try:
                self._file.close()
            except OSError:
                pass  # the error that matters was raised above (a full disk fails the flush too)
        try:
            (self.folder / "metadata.yaml").write_text(text)
        except OSError as exc:
            raise BagError(f"cannot write {self.folder / 'metadata.yaml'}: {exc.strerror}") from None


@dataclass(frozen=True)
class BagMessage:
    topic: str
    schema: Schema  # schema.name is the type, pkg/msg/Type
    log_time_ns: int
    data: bytes

    @property
    def type(self) -> str:
        return self.schema.name


class BagReader:
    """Read a bag folder (or a single .mcap file) record by record, tolerating a truncated tail.

    After iterating, ``truncated`` tells whether the file ended before its footer (a recorder
    killed with SIGKILL, a copy cut short) and ``problem`` says what was found there.
    """

    def __init__(self, path: str | Path) -> None:
        path = Path(path)
        if path.is_dir():
            files = sorted(path.glob("*.mcap"))
            if not files:
                raise BagError(f"{path} holds no .mcap file: not a bag folder")
            self.mcap_path = files[0]
        elif path.is_file():
            self.mcap_path = path
        else:
            raise BagError(f"no bag at {path}")
        self.truncated = False
        self.problem = ""
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}

    def __iter__(self) -> Iterator[BagMessage]:
        self.truncated, self.problem = False, ""
        with open(self.mcap_path, "rb") as stream:
            try:
                for record in StreamReader(stream).records:
                    if isinstance(record, Schema):
                        self.schemas[record.id] = record
                    elif isinstance(record, Channel):
                        self.channels[record.id] = record
                    elif isinstance(record, Message):
                        channel = self.channels[record.channel_id]
                        yield BagMessage(channel.topic, self.schemas[channel.schema_id],
                                         record.log_time, record.data)
            except (McapError, EOFError, ValueError, KeyError, struct_error) as exc:
                self.truncated = True
                self.problem = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__

    def scan_channels(self) -> dict[str, tuple[Channel, Schema]]:
        """topic -> (channel, schema) of every channel in the file, without decoding messages."""
        for _ in self:
            pass
        return {c.topic: (c, self.schemas[c.schema_id]) for c in self.channels.values()}

    def topics(self) -> dict[str, str]:
        """topic -> type, of the channels read so far (iterate first)."""
        return {c.topic: self.schemas[c.schema_id].name for c in self.channels.values()}


def decoder():
    """A function BagMessage -> decoded message object, via mcap_ros2 (no rclpy)."""
    from mcap_ros2.decoder import DecoderFactory

    factory = DecoderFactory()
    cache: dict[str, object] = {}

    def decode(msg: BagMessage):
        key = (msg.schema.name, msg.schema.encoding, msg.schema.data)  # a name alone: one version's decoder for all
        fn = cache.get(key)
        if fn is None:
            fn = cache[key] = factory.decoder_for("cdr", msg.schema)
        return fn(msg.data)

    return decode


def count_by_topic(path: str | Path) -> dict[str, int]:
    counts: dict[str, int] = defaultdict(int)
    for msg in BagReader(path):
        counts[msg.topic] += 1
    return dict(counts)
