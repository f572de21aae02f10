"""``ptos replay BAG``: republish a bag's messages with their recorded timing."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from ptos_servo.cli.arguments import add_start_gate
from ptos_servo.errors import PtosError


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("replay", help="republish a bag (directory, split or .mcap)")
    parser.add_argument("bag", type=Path, help="bag directory or .mcap file")
    parser.add_argument("--rate", type=float, default=1.0, help="time scale (2 = twice as fast)")
    parser.add_argument("--loop", action="store_true", help="replay again and again")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC", help="topics to replay (all)")
    parser.add_argument("--start-offset", type=float, default=0.0, metavar="S",
                        help="skip the first S seconds of the bag")
    parser.add_argument("--clock", nargs="?", type=float, const=40.0, default=0.0, metavar="HZ",
                        help="publish /clock with the bag time at HZ (default 40, as ros2 bag)")
    parser.add_argument("--delay", type=float, default=0.0, metavar="S",
                        help="wait S seconds more before playing [0]")
    parser.add_argument("--wait-matched", type=float, default=5.0, metavar="S",
                        help="first wait until every publisher matched a subscription, at most "
                             "S s, then play anyway with a warning (default 5; 0: do not wait)")
    add_start_gate(parser,
                   subscribers_help="then start only once each TOPIC has N subscribers (matched "
                                    "by a replayed topic's publisher, else in the graph), e.g. "
                                    "setpoint=2",
                   controller_help="then start only once the controller answers encoder samples "
                                   "(its controller_state): a live loop replayed into",
                   wait_help="longest wait for --wait-subscribers (and --wait-controller), and "
                             "at the end for reliable subscribers to acknowledge every message "
                             "[s] (default 30)")
    parser.add_argument("--to-end", action="store_true",
                        help="last as long as the whole bag (its last message of any topic), "
                             "not only until the last replayed message")
    parser.set_defaults(handler=run)


def wait_for_controller(node, timeout: float, stop) -> None:
    """Until the controller answers encoder samples (:mod:`ptos_servo.nodes.controller_watch`);
    PtosError after ``timeout`` [s] (not when ``stop`` is set)."""
    from ptos_servo.nodes.controller_watch import ControllerWatch, answering

    watch = ControllerWatch(node)
    try:
        if not watch.wait(answering, timeout, stop) and not stop.is_set():
            raise PtosError(f"the controller answered no encoder sample within {timeout} s "
                            f"({watch.describe()})")
    finally:
        watch.close()


def run(args: argparse.Namespace) -> int:
    from ptos_servo.nodes.runtime import init_ros, stop_requested

    with stop_requested() as stop:  # first: a SIGINT from now on ends the replay cleanly
        from ptos_servo.bag.reader import BagReader

        reader = BagReader(args.bag)
        for problem in reader.warnings:
            print(f"ptos replay: warning: {problem}", flush=True)
        rclpy = init_ros()
        from ptos_servo.nodes.replayer import ReplayerNode

        node = ReplayerNode(reader, args.topics, clock=args.clock > 0)
        try:
            unmatched = node.wait_for_matched(args.wait_matched, stop) if args.wait_matched > 0 else []
            if unmatched:
                print(f"ptos replay: warning: no subscriber matched after {args.wait_matched} s: "
                      f"{', '.join(unmatched)}", flush=True)
            if args.delay > 0:
                stop.wait(args.delay)
            node.wait_for_subscribers(dict(args.wait_subscribers), args.wait, stop)
            if args.wait_controller:
                wait_for_controller(node, args.wait, stop)
            begin = time.monotonic()
            stats = node.play(rate=args.rate, start_offset=args.start_offset, loop=args.loop,
                              clock_hz=args.clock, to_end=args.to_end, stop=stop)
            if not stop.is_set() and not node.wait_for_acked(timeout=args.wait):
                raise PtosError(f"subscribers did not acknowledge every message within {args.wait} s")
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    import numpy as np

    late = np.percentile(stats.lateness, [50, 99]) * 1e3 if stats.lateness else [0.0, 0.0]
    print(f"ptos replay: published {stats.published} messages in {time.monotonic() - begin:.2f} s"
          f" (lateness p50 {late[0]:.3f} ms p99 {late[1]:.3f} ms, {stats.clock_ticks} /clock "
          "ticks)", flush=True)
    return 0
