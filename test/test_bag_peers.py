"""Bags written by rosbag2 itself (../shared/peer-bags): read and decoded like ours."""

from __future__ import annotations


import pytest

from ptos_servo.bag.decode import MessageDecoder
from ptos_servo.bag.playback import playback_schedule
from ptos_servo.bag.reader import BagReader
from ros_helpers import peer_bags

# the peer-bags README's inventory: bag -> {topic: count}
EXPECTED = {
    "only_topics.mcap": {"/parameter_events": 7, "/rosout": 0, "/events/write_split": 0},
    "cdr_test": {"/test_topic": 3, "/array_topic": 4},
    "talker": {"/topic": 10, "/rosout": 10, "/parameter_events": 0},
    "wbag": {name * 3: n for name, n in zip("ABCDEFGH", (804, 742, 742, 753, 804, 772, 731, 726))},
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_peer_bag_reads_and_decodes(name: str) -> None:
    reader = BagReader(peer_bags() / name)
    assert reader.warnings == []
    messages = list(reader.messages())
    counts = {topic: sum(m.topic == topic for m in messages) for topic in reader.topics}
    assert counts == EXPECTED[name]
    assert {t: info.message_count for t, info in reader.topics.items()} == EXPECTED[name]
    times = [m.log_time for m in messages]
    assert times == sorted(times) and times[0] == reader.start_time
    installed, from_schema = MessageDecoder(reader), MessageDecoder(reader, prefer_schema=True)
    for message in messages:
        ours, theirs = installed(message), from_schema(message)
        for field in ours.get_fields_and_field_types():
            a, b = getattr(ours, field), getattr(theirs, field)
            if isinstance(a, (str, int, float, bool)):
                assert a == b, (name, message.topic, field)


def test_peer_bag_details() -> None:
    wbag = BagReader(peer_bags() / "wbag")
    assert len(wbag.scans) == 5 and wbag.metadata.version == 4
    assert wbag.start_time == 1000  # metadata.yaml says 2623: the files are the authority
    assert MessageDecoder(wbag)(next(wbag.messages(topics=["AAA"]))).data.startswith("Hello")
    cdr = BagReader(peer_bags() / "cdr_test")
    qos = cdr.topics["/array_topic"].offered_qos_profiles[0]
    assert (qos.depth, qos.reliability, qos.durability) == (4, "reliable", "transient_local")
    single = BagReader(peer_bags() / "only_topics.mcap")
    assert single.metadata.ros_distro == "rolling"
    assert single.topics["/parameter_events"].type_description_hash.startswith("RIHS01_")


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_peer_bag_playback_schedule(name: str) -> None:
    reader = BagReader(peer_bags() / name)
    events = list(playback_schedule(reader, rate=2.0))
    assert len(events) == sum(EXPECTED[name].values())
    assert all(e.at == (e.message.log_time - reader.start_time) / 2 * 1e-9 for e in events)
