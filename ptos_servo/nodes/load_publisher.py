"""Load generator for recorder tests and benchmarks: K topics at a rate, plus bursts.

``python -m ptos_servo.nodes.load_publisher --topics 5 --rate 500 --duration 3 --burst 200``
publishes ``ptos_msgs/MotorState`` on ``/load_0`` ... ``/load_<K-1>`` every ``1/rate`` s, with
``angle`` = the message's sequence number on its topic and ``header.stamp`` = the send time, and
once, half-way, ``burst`` extra messages on every topic back to back. It waits until every
topic has ``--subscribers`` subscribers before starting, and prints the per-topic counts
as JSON (``{"published": {...}}``) at the end.

It ships in the package, not with the tests, because ``make bench`` starts it too
(``bench/bench_bag.py``: the recorder's throughput); no command of the product uses it.
"""

from __future__ import annotations

import argparse
import json
import sys
import time


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="load_publisher")
    parser.add_argument("--topics", type=int, default=5)
    parser.add_argument("--rate", type=float, default=500.0)
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("--burst", type=int, default=0)
    parser.add_argument("--depth", type=int, default=100, help="publisher history depth")
    parser.add_argument("--payload", type=int, default=0,
                        help="bytes of header.frame_id (to load in MB/s, not only msgs/s)")
    parser.add_argument("--subscribers", type=int, default=1)
    parser.add_argument("--wait", type=float, default=20.0, help="max wait for subscribers [s]")
    args = parser.parse_args(argv)

    import rclpy
    from rclpy.qos import QoSProfile

    from ptos_msgs.msg import MotorState

    rclpy.init()
    node = rclpy.create_node("ptos_load_publisher")
    publishers = [node.create_publisher(MotorState, f"/load_{k}", QoSProfile(depth=args.depth))
                  for k in range(args.topics)]
    deadline = time.monotonic() + args.wait
    while any(p.get_subscription_count() < args.subscribers for p in publishers):
        if time.monotonic() > deadline:
            print(json.dumps({"error": "no subscriber"}), flush=True)
            return 1
        time.sleep(0.05)
    time.sleep(0.2)  # matched on our side; let the other side finish matching too
    counts = [0] * args.topics
    message = MotorState()
    message.header.frame_id = "x" * args.payload

    def publish(k: int) -> None:
        message.angle = float(counts[k])
        message.header.stamp = node.get_clock().now().to_msg()
        publishers[k].publish(message)
        counts[k] += 1

    ticks = int(args.duration * args.rate)
    start = time.monotonic()
    for tick in range(ticks):
        delay = start + tick / args.rate - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        for k in range(args.topics):
            publish(k)
        if args.burst and tick == ticks // 2:
            for _ in range(args.burst):
                for k in range(args.topics):
                    publish(k)
    elapsed = time.monotonic() - start
    from rclpy.duration import Duration

    # reliable delivery of the last samples: until every subscriber acknowledged them (bounded)
    acked = all(p.wait_for_all_acked(Duration(seconds=args.wait)) for p in publishers)
    print(json.dumps({"published": {f"/load_{k}": c for k, c in enumerate(counts)},
                      "elapsed": elapsed, "acked": acked}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
