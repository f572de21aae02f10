"""Benchmark of bag recording and replay (a script, not a test).

1. BagWriter alone (no DDS): messages/s and MB/s for small and 1 KiB messages.
2. Recorder over DDS (``ptos record`` child + load publisher child, isolated domain): for each
   load, published vs recorded per topic (loss), recorded messages/s and MB/s.
3. Replay timing: a 500 Hz x 2 topic bag of 3 s replayed by ``ptos replay`` while a recorder
   records it; error of each arrival against the recorded schedule scaled by the rate, after
   removing the median (constant) latency (p50/p99/max), and the
   replayer's own publish lateness. Run: ``.venv/bin/python bench/bench_bag.py``.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ptos_servo.bag.reader import BagReader
from ptos_servo.bag.writer import BagWriter
from ptos_servo.cli.record import RecordProcess
from ptos_servo.processes import ProcessGroup, isolated_ros_environment, ptos_argv


def bench_writer(tmp: Path) -> None:
    for size in (100, 1024):
        payload = os.urandom(size)
        n = 50_000
        start = time.perf_counter()
        with BagWriter(tmp / f"w{size}") as writer:
            writer.add_topic("/x", "std_msgs/msg/String")
            for i in range(n):
                writer.write("/x", payload, i * 1000)
        elapsed = time.perf_counter() - start
        print(f"writer {size:5d} B: {n / elapsed:9.0f} msg/s {n * size / elapsed / 1e6:6.1f} MB/s")


def bench_recorder(tmp: Path, group: ProcessGroup) -> None:
    for topics, rate, payload, burst in ((5, 500, 0, 200), (5, 1000, 0, 200), (5, 500, 1000, 200),
                                         (5, 500, 10000, 0), (5, 500, 10000, 200)):
        out = tmp / f"rec_{topics}_{rate}_{payload}_{burst}"
        with RecordProcess(out, group=group) as recorder:
            recorder.wait_ready()
            publisher = group.start("load_publisher", [
                sys.executable, "-m", "ptos_servo.nodes.load_publisher", "--topics", str(topics),
                "--rate", str(rate), "--duration", "4", "--payload", str(payload),
                "--burst", str(burst)], capture=True).popen
            stdout, _ = publisher.communicate(timeout=120)
            result = json.loads(stdout.strip().splitlines()[-1])
        reader = BagReader(out)
        got = {t: reader.topics[t].message_count for t in result["published"]}
        lost = sum(result["published"].values()) - sum(got.values())
        raw = [m for m in reader.messages(topics=list(got))]
        span = (raw[-1].log_time - raw[0].log_time) * 1e-9
        mbytes = sum(len(m.data) for m in raw) / 1e6
        print(f"recorder {topics} x {rate:4d} Hz, {payload:5d} B payload, burst {burst:3d}/topic:"
              f" {len(raw) / span:7.0f}"
              f" msg/s {mbytes / span:6.2f} MB/s, lost {lost} of {sum(got.values()) + lost}")


def bench_replay(tmp: Path, group: ProcessGroup) -> None:
    source = tmp / "schedule"
    t0 = 10**12
    with BagWriter(source) as writer:
        writer.add_topic("/a", "std_msgs/msg/Float64")
        writer.add_topic("/b", "std_msgs/msg/Float64")
        for i in range(1500):
            for k, topic in enumerate(("/a", "/b")):
                writer.write(topic, bytes(4) + np.float64(i).tobytes(), t0 + i * 2_000_000 + k)
    for rate in (1.0, 2.0):
        out = tmp / f"replayed_{rate}"
        with RecordProcess(out, ["/a", "/b"], group=group) as recorder:
            recorder.wait_ready()
            replay = group.start("replay", ptos_argv("replay", str(source), "--rate", str(rate),
                                                     "--delay", "1.5"), capture=True).popen
            stdout, _ = replay.communicate(timeout=120)
        got = list(BagReader(out).messages())
        arrival = np.array([m.log_time for m in got], dtype=np.int64)
        schedule = t0 + np.array([i * 2_000_000 + k for i in range(1500) for k in (0, 1)])
        schedule = schedule[: len(arrival)]
        offset = (arrival - arrival[0]) - (schedule - schedule[0]) / rate
        error = np.abs(offset - np.median(offset)) * 1e-6  # ms, constant latency removed
        p50, p99, worst = np.percentile(error, [50, 99, 100])
        print(f"replay rate {rate}: {len(got)}/3000 received; arrival vs schedule p50 {p50:.3f}"
              f" ms p99 {p99:.3f} ms max {worst:.3f} ms; {stdout.strip().splitlines()[-1]}")


def main() -> int:
    env = isolated_ros_environment()
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    with tempfile.TemporaryDirectory() as name, ProcessGroup(env=env) as group:
        tmp = Path(name)
        bench_writer(tmp)
        bench_recorder(tmp, group)
        bench_replay(tmp, group)
    return 0


if __name__ == "__main__":
    sys.exit(main())
