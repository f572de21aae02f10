"""Recorder and replay over DDS (child processes, isolated domain, all killed at the end)."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from ptos_servo.bag import schema
from ptos_servo.bag.decode import MessageDecoder, read_topic_arrays
from ptos_servo.bag.metadata import qos_from_yaml, read_metadata
from ptos_servo.bag.reader import BagReader, BagWarning
from ptos_servo.bag.writer import BagWriter
from ptos_servo.cli.record import RecordProcess
import cli_helpers
from ros_helpers import Processes, peer_bags, processes, ros_env  # noqa: F401 - fixtures

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]
LOAD_TOPICS = [f"/load_{k}" for k in range(5)]


def publish_load(processes: Processes, *args: str) -> dict[str, int]:
    publisher = processes.python("ptos_servo.nodes.load_publisher", *args)
    out, err = publisher.communicate(timeout=60)
    assert publisher.returncode == 0, out + err
    result = json.loads(out.strip().splitlines()[-1])
    assert result["acked"], "the recorder did not acknowledge every message"
    return result["published"]


def test_recorder_loses_nothing_at_500hz_with_bursts(tmp_path: Path, processes: Processes,
                                                     ros_env: dict[str, str]) -> None:
    """5 topics at 500 Hz with 300-message bursts, published with the loop's history depth."""
    from ptos_servo.nodes.qos import LOOP_DEPTH

    out = tmp_path / "run"
    with RecordProcess(out, env=ros_env) as recorder:  # every topic, discovered as they appear
        recorder.wait_ready()
        published = publish_load(processes, "--topics", "5", "--rate", "500", "--duration",
                                 "3", "--burst", "300", "--depth", str(LOOP_DEPTH))
        status = recorder.stop()
    assert status == 0, "\n".join(recorder.lines)
    assert published == {t: 1800 for t in LOAD_TOPICS}
    reader = BagReader(out)
    meta = read_metadata(out)
    for topic in LOAD_TOPICS:
        arrays = read_topic_arrays(reader, topic, ["angle", "header.stamp"])
        assert list(arrays["angle"]) == list(range(1800)), topic  # every one, in order
        assert meta.topic(topic).message_count == 1800
        latency = (arrays["log_time"] - arrays["publish_time"]) * 1e-9
        # behaviour, not speed: the recorder keeps up (well within a fraction of a second)
        assert np.all(latency >= 0) and np.median(latency) < 0.25
        assert np.all(arrays["publish_time"] - arrays["header.stamp"] >= 0)
    info = meta.topic("/load_0")
    assert info.type_description_hash == schema.type_hash("ptos_msgs/msg/MotorState")
    assert info.offered_qos_profiles[0].reliability == "reliable"
    for scan in reader.scans:
        for channel in scan.channels.values():
            assert qos_from_yaml(channel.metadata["offered_qos_profiles"]) == \
                meta.topic(channel.topic).offered_qos_profiles


def test_recorder_killed_by_sigkill_then_reindexed(tmp_path: Path, processes: Processes,
                                                   ros_env: dict[str, str]) -> None:
    from rosbags.rosbag2 import Reader

    out = tmp_path / "killed"
    recorder = RecordProcess(out, LOAD_TOPICS, env=ros_env)
    try:
        recorder.wait_ready()
        bag_file = out / "killed_0.mcap"
        header_only = bag_file.stat().st_size  # the header is flushed when the file opens
        # a history of the whole run (2000 a topic): what this test checks is the kill, not
        # the throughput of a stalled recorder (the test above), so nothing is overwritten
        publish_load(processes, "--rate", "500", "--duration", "4", "--depth", "2000")
        # every message is delivered (acknowledged); kill once a chunk reached the disk: a
        # loaded recorder's writer thread may still be compressing the first one (bounded)
        deadline = time.monotonic() + 30
        while bag_file.stat().st_size == header_only and time.monotonic() < deadline:
            time.sleep(0.05)
        recorder.process.send_signal(signal.SIGKILL)
        assert recorder.process.wait(30) == -9
    finally:
        recorder.stop()
    with pytest.warns(BagWarning):
        reader = BagReader(out)
    counts = {}
    for topic in LOAD_TOPICS:
        angles = read_topic_arrays(reader, topic, ["angle"])["angle"]
        assert list(angles) == list(range(len(angles)))  # a gap-free prefix
        counts[topic] = len(angles)
    assert sum(counts.values()) > 2000  # at least one complete 768 KiB chunk
    fixed = cli_helpers.ptos("bag", "reindex", str(out))  # in process
    assert fixed.returncode == 0, fixed.stderr
    with Reader(out) as bag:
        assert {c.topic: c.msgcount for c in bag.connections} == counts


def test_replay_timing_rate_topics_offset_and_clock(tmp_path: Path, processes: Processes,
                                                    ros_env: dict[str, str]) -> None:
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    rng = np.random.default_rng(3)
    t0 = 1_000_000_000_000
    log_times = t0 + np.cumsum(rng.integers(2_000_000, 12_000_000, size=150))
    with BagWriter(tmp_path / "src") as writer:
        for name in ("/a", "/b", "/c"):
            writer.add_topic(name, "std_msgs/msg/Float64")
        for i, log_time in enumerate(log_times):
            writer.write(("/a", "/b", "/c")[i % 3], serialize_message(Float64(data=float(i))),
                         int(log_time))
    offset = 0.25
    with RecordProcess(tmp_path / "got", ["/a", "/b", "/c", "/clock"], env=ros_env) as rec:
        rec.wait_ready()
        # bounded wait until the recorder's subscriptions are matched by the replayer's
        replay = processes.ptos("replay", str(tmp_path / "src"), "--rate", "2", "--clock",
                                "--topics", "/a", "/b", "--start-offset", str(offset),
                                "--wait-subscribers", "/a=1", "/b=1", "/clock=1")
        out, err = replay.communicate(timeout=60)
        assert replay.returncode == 0, out + err
    begin = log_times[0] + offset * 1e9
    expected = [(i, t) for i, t in enumerate(log_times) if i % 3 != 2 and t >= begin]
    got = BagReader(tmp_path / "got")
    decode = MessageDecoder(got)
    received = list(got.messages(topics=["/a", "/b"]))
    assert [decode(m).data for m in received] == [float(i) for i, _ in expected]
    assert "/c" not in got.topics or got.topics["/c"].message_count == 0
    arrival = np.array([m.log_time for m in received], dtype=np.int64)
    schedule = np.array([t for _, t in expected], dtype=np.int64)
    offset = ((arrival - arrival[0]) - (schedule - schedule[0]) / 2) * 1e-9
    error = np.abs(offset - np.median(offset))  # constant latency removed
    # behaviour, not speed: the rate-2 schedule is kept over the whole replay (arrival time
    # against half the recorded time has slope 1, by a fit that a stalled message does not
    # move: a stall of the replayer delays messages, never the schedule) and no message is
    # far off it; the bound on a single message covers a scheduler stall of a busy machine
    from scipy.stats import theilslopes

    slope = theilslopes((arrival - arrival[0]) * 1e-9, (schedule - schedule[0]) * 0.5e-9)[0]
    assert slope == pytest.approx(1.0, abs=0.03)
    assert np.median(error) < 0.020 and np.max(error) < 0.250
    clock = got.messages(topics=["/clock"])
    stamps = np.array([decode(m).clock.sec * 10**9 + decode(m).clock.nanosec for m in clock])
    span = (schedule[-1] - begin) / 2 * 1e-9  # wall seconds of the replay
    assert len(stamps) >= 0.7 * 40 * span and np.all(np.diff(stamps) > 0)
    assert begin <= stamps[0] and stamps[-1] <= schedule[-1]
    assert np.median(np.diff(stamps)) == pytest.approx(2 * 25_000_000, rel=0.2)  # bag ns/tick


def test_replay_of_rosbag2_bags_recorded_again(tmp_path: Path, processes: Processes,
                                               ros_env: dict[str, str]) -> None:
    bags = peer_bags()
    replayed = {"talker": ["/topic"], "cdr_test": ["/test_topic", "/array_topic"],
                "wbag": [n * 3 for n in "ABCDEFGH"], "only_topics.mcap": ["/parameter_events"]}
    with RecordProcess(tmp_path / "again", env=ros_env) as recorder:
        recorder.wait_ready()
        for name, topics in replayed.items():
            # the recorder subscribes to what it discovers: start once the replayer's
            # publishers matched its subscriptions (bounded)
            graph_names = [t if t.startswith("/") else f"/{t}" for t in topics]
            replay = cli_helpers.ptos("replay", str(bags / name), "--rate", "5",  # in process
                                      "--topics", *topics, "--wait-subscribers",
                                      *[f"{t}=1" for t in graph_names])
            assert replay.returncode == 0, replay.stdout + replay.stderr
    again = BagReader(tmp_path / "again")
    decode_again = MessageDecoder(again)
    for name, topics in replayed.items():
        source = BagReader(bags / name)
        decode = MessageDecoder(source)
        for topic in topics:
            want = [str(decode(m)) for m in source.messages(topics=[topic])]
            name_in_graph = topic if topic.startswith("/") else f"/{topic}"
            have = [str(decode_again(m)) for m in again.messages(topics=[name_in_graph])]
            if topic == "/parameter_events":  # nodes of this test publish there too
                have = [h for h in have if "introspection_client" in h]
            assert have == want, (name, topic)


def test_record_cli_errors_are_one_line(tmp_path: Path) -> None:
    (tmp_path / "exists").mkdir()
    record = cli_helpers.ptos("record", str(tmp_path / "exists"))
    assert record.returncode == 2 and record.stderr.strip().startswith("ptos: error:")
    assert "already exists" in record.stderr and len(record.stderr.strip().splitlines()) == 1
    replay = cli_helpers.ptos("replay", str(peer_bags() / "talker"), "--topics", "/nope")
    assert replay.returncode == 2 and "has no topic /nope" in replay.stderr
    assert len(replay.stderr.strip().splitlines()) == 1
    rate = cli_helpers.ptos("replay", str(peer_bags() / "talker"), "--rate", "0", "--delay", "0")
    assert rate.returncode == 2 and "rate = 0.0" in rate.stderr and len(rate.stderr.strip().splitlines()) == 1


def test_in_process_recorder(tmp_path: Path, processes: Processes,
                             ros_env: dict[str, str]) -> None:
    import threading

    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from ptos_servo.nodes.recorder import open_recorder

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        executor = SingleThreadedExecutor(context=context)
        # a relative name resolves against the namespace, as publishers' names do
        node = open_recorder(str(tmp_path / "inproc"), ["load_0"], context=context)
        executor.add_node(node)
        spinning = threading.Thread(target=executor.spin, daemon=True)
        spinning.start()
        published = publish_load(processes, "--topics", "1", "--rate", "200", "--duration", "1")
        meta = node.close()
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    assert meta.topic("/load_0").message_count == published["/load_0"] == 200
