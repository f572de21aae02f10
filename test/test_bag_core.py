"""Bag core: our writer's output read by rosbags and by mcap + mcap_ros2, metadata, schemas."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

import numpy as np

from bag_fixtures import T0, QOS_LATCHED, QOS_RELIABLE, TOPICS, Written, write_reference_bag
from ptos_servo.bag import schema
from ptos_servo.bag.decode import MessageDecoder, read_topic_arrays
from ptos_servo.bag.metadata import BagMetadata, qos_from_yaml, read_metadata
from ptos_servo.bag.reader import BagReader
from ptos_servo.errors import BagError


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> Written:
    return write_reference_bag(tmp_path_factory.mktemp("bags") / "ref")


def fields_equal(ours: object, theirs: object, path: str = "") -> None:
    """Compare a ROS message (rclpy class) with a decoded one field by field."""
    for name in ours.get_fields_and_field_types():  # type: ignore[attr-defined]
        a, b = getattr(ours, name), getattr(theirs, name)
        if hasattr(a, "get_fields_and_field_types"):
            fields_equal(a, b, f"{path}{name}.")
        elif isinstance(a, float):
            assert a == b or (math.isnan(a) and math.isnan(b)), f"{path}{name}"
        else:
            assert list(a) == list(b) if hasattr(a, "__len__") and not isinstance(a, str) \
                else a == b, f"{path}{name}: {a!r} != {b!r}"


def test_rosbags_reads_our_bag(written: Written) -> None:
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(written.path) as reader:
        types: dict = {}
        for connection in reader.connections:  # register ptos_msgs from the bag's own schema
            for name, text in schema.split_definition(connection.msgdef.data).items():
                types.update(get_types_from_msg(text, name or connection.msgtype))
        store.register(types)
        got = [(c.topic, t, store.deserialize_cdr(raw, c.msgtype))
               for c, t, raw in reader.messages()]
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert len(got) == len(written.records) == 5 * 200 - 180
    for (topic, log_time, _, message), (topic2, time2, decoded) in zip(written.records, got):
        assert (topic, log_time) == (topic2, time2)
        fields_equal(message, decoded)
    latched = qos["/setpoint"][0]
    assert latched.depth == 1 and latched.durability.name == "TRANSIENT_LOCAL"
    assert qos["/setpoint"][0].deadline.sec == 2 and qos["/setpoint"][0].deadline.nsec == 5e8
    assert len(qos["/joints"]) == 2


def test_mcap_ros2_reads_our_bag(written: Written) -> None:
    got = []
    for path in sorted(written.path.glob("*.mcap")):
        with open(path, "rb") as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            header = reader.get_header()
            assert header.profile == "ros2"
            for schema_, channel, message, decoded in reader.iter_decoded_messages():
                assert schema_.encoding == "ros2msg" and channel.message_encoding == "cdr"
                got.append((channel.topic, message.log_time, message.publish_time, decoded))
    assert [g[:3] for g in got] == [r[:3] for r in written.records]
    for record, decoded in zip(written.records, got):
        fields_equal(record[3], decoded[3])


def test_our_reader_order_filter_and_both_decoders(written: Written) -> None:
    reader = BagReader(written.path)
    raw = list(reader.messages())
    assert [(m.topic, m.log_time, m.publish_time) for m in raw] == \
        [r[:3] for r in written.records]
    assert [m.data for m in raw] == written.data
    notes = list(reader.messages(topics=["/note"]))
    assert len(notes) == 20 and {m.type for m in notes} == {"std_msgs/msg/String"}
    window = list(reader.messages(start=raw[10].log_time, end=raw[20].log_time))
    assert window == raw[10:20]
    for prefer_schema in (False, True):
        decode = MessageDecoder(reader, prefer_schema=prefer_schema)
        for message, record in zip(raw[:60], written.records[:60]):
            fields_equal(record[3], decode(message))


def test_read_topic_arrays(written: Written) -> None:
    arrays = read_topic_arrays(written.path, "/controller_state",
                               ["position", "mode", "header.stamp"])
    expected = [r for r in written.records if r[0] == "/controller_state"]
    assert arrays["position"].shape == (200,)
    assert list(arrays["position"]) == [r[3].position for r in expected]
    assert list(arrays["mode"]) == [i % 5 for i in range(200)]
    assert list(arrays["header.stamp"]) == [T0 + i * 2_000_000 for i in range(200)]
    assert list(arrays["log_time"]) == [r[1] for r in expected]
    assert arrays["log_time"].dtype == np.int64
    joints = read_topic_arrays(written.path, "/joints", ["position[1]", "name[0]", "velocity[0]"])
    assert list(joints["velocity[0]"]) == [float(i) for i in range(200)]
    assert set(joints["name[0]"]) == {"a"} and joints["position[1]"].dtype == np.float64
    with pytest.raises(BagError, match="no field 'position\[5\]'"):
        read_topic_arrays(written.path, "/joints", ["position[5]"])
    with pytest.raises(BagError, match="no topic /nope"):
        read_topic_arrays(written.path, "/nope", ["x"])


def test_metadata_consistent_with_files(written: Written) -> None:
    meta = read_metadata(written.path)
    assert meta.version == 9 and meta.ros_distro == "jazzy" and meta.storage_identifier == "mcap"
    times = [r[1] for r in written.records]
    assert meta.message_count == len(times)
    assert meta.starting_time == min(times) and meta.duration == max(times) - min(times)
    counts = {t.name: t.message_count for t in meta.topics}
    assert counts == {t: sum(r[0] == t for r in written.records) for t in TOPICS}
    assert meta.relative_file_paths == ["ref_0.mcap"] and meta.files[0].message_count == len(times)
    document = yaml.safe_load((written.path / "metadata.yaml").read_text())
    raw = document["rosbag2_bagfile_information"]
    assert set(raw) == {"version", "storage_identifier", "duration", "starting_time",
                        "message_count", "topics_with_message_count", "compression_format",
                        "compression_mode", "relative_file_paths", "files", "custom_data",
                        "ros_distro"}
    setpoint = meta.topic("/setpoint")
    assert setpoint.offered_qos_profiles == (QOS_LATCHED,)
    assert meta.topic("/joints").offered_qos_profiles == (QOS_RELIABLE, QOS_RELIABLE)
    with open(written.path / "ref_0.mcap", "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        records = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
    for channel in summary.channels.values():
        topic = meta.topic(channel.topic)
        assert qos_from_yaml(channel.metadata["offered_qos_profiles"]) == \
            topic.offered_qos_profiles
        assert channel.metadata["topic_type_hash"] == topic.type_description_hash
        assert topic.type_description_hash == schema.type_hash(topic.type)
        assert topic.type_description_hash.startswith("RIHS01_")
    assert summary.chunk_indexes and all(c.compression == "zstd" for c in summary.chunk_indexes)
    embedded = BagMetadata.from_dict(yaml.safe_load(records[0].metadata["serialized_metadata"]))
    assert embedded == meta


def test_schema_is_rosbag2_concatenated_form() -> None:
    text = schema.full_definition("ptos_msgs/msg/CurrentCommand")
    header = schema.msg_text("std_msgs/msg/Header")
    time_ = schema.msg_text("builtin_interfaces/msg/Time")
    separator = "=" * 80
    assert text == (schema.msg_text("ptos_msgs/msg/CurrentCommand")
                    + f"\n{separator}\nMSG: std_msgs/Header\n" + header
                    + f"\n{separator}\nMSG: builtin_interfaces/Time\n" + time_)
    # each dependency once, even when reached twice (JointState: Header -> Time only once)
    assert schema.full_definition("sensor_msgs/msg/JointState").count("MSG: ") == 2


def test_schema_identical_to_rosbag2s(tmp_path: Path) -> None:
    from ros_helpers import peer_bags

    with open(peer_bags() / "only_topics.mcap", "rb") as stream:
        schemas = make_reader(stream).get_summary().schemas.values()
        stored = {s.name: s.data.decode() for s in schemas}
    # rosbag2 (rolling, 2023) wrote these; the same parts in the same order, same texts except
    # builtin_interfaces/Time, whose comments were edited between that release and Jazzy's
    for name in ("rcl_interfaces/msg/ParameterEvent", "rcl_interfaces/msg/Log"):
        theirs = schema.split_definition(stored[name])
        ours = schema.split_definition(schema.full_definition(name))
        assert list(ours) == list(theirs)
        assert {k: v for k, v in ours.items() if k != "builtin_interfaces/msg/Time"} == \
            {k: v for k, v in theirs.items() if k != "builtin_interfaces/msg/Time"}
    assert list(schema.split_definition(stored["rcl_interfaces/msg/ParameterEvent"])) == [
        "", "builtin_interfaces/msg/Time", "rcl_interfaces/msg/Parameter",
        "rcl_interfaces/msg/ParameterValue"]


def test_unknown_type_for_writer_is_a_bag_error(tmp_path: Path) -> None:
    from ptos_servo.bag.errors import UnknownTypeError
    from ptos_servo.bag.writer import BagWriter

    with BagWriter(tmp_path / "b") as writer, pytest.raises(UnknownTypeError, match="nope_msgs"):
        writer.add_topic("/x", "nope_msgs/msg/Thing")


def test_split_by_size_and_duration(tmp_path: Path) -> None:
    by_size = write_reference_bag(tmp_path / "size", n=2000, max_bag_size=60_000,
                                  chunk_size=16_000)
    by_time = write_reference_bag(tmp_path / "time", n=2000, max_bag_duration=1.0)
    for written, minimum in ((by_size, 3), (by_time, 4)):
        meta = read_metadata(written.path)
        files = sorted(p.name for p in written.path.glob("*.mcap"))
        assert len(files) >= minimum and set(meta.relative_file_paths) == set(files)
        assert meta.relative_file_paths[0].endswith("_0.mcap")
        assert sum(f.message_count for f in meta.files) == meta.message_count == \
            len(written.records)
        got = list(BagReader(written.path).messages())
        assert [(m.topic, m.log_time) for m in got] == [r[:2] for r in written.records]
    # 2000 ticks of 2 ms = 4 s, split each second of log time -> 4 files
    durations = [f.duration for f in read_metadata(by_time.path).files]
    assert len(durations) == 4 and all(d < 1e9 for d in durations)
