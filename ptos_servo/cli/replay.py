"""``ptos replay BAG``: republish a bag's messages with their recorded timing.

``--remap FROM:=TO`` (repeatable) publishes a bag topic under another name (rcl's remapping,
local to the replayer: ``--remap /setpoint:=/axis2/setpoint``); ``--topics`` names the bag's
topics, ``--wait-subscribers`` the names published. ``--start-paused`` starts paused: the
services ``/ptos_replayer/resume`` (or ``toggle_paused``) start playback, ``pause`` stops
it again, ``is_paused`` asks (std_srvs/srv/Trigger; :mod:`ptos_servo.nodes.replayer`).
Before the first message the replayer waits (bounded, ``--wait-matched``, default 5 s)
until every publisher has matched a subscription, so that a subscriber discovered late does
not lose the first messages.
"""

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
    parser.add_argument("--remap", action="append", type=remap_rule, default=[],
                        metavar="FROM:=TO",
                        help="publish bag topic FROM as TO (repeatable), e.g. "
                             "/setpoint:=/axis2/setpoint")
    parser.add_argument("--start-paused", action="store_true",
                        help="start paused; the service ~/resume (std_srvs/Trigger, or "
                             "~/toggle_paused) starts playing")
    parser.add_argument("--to-end", action="store_true",
                        help="last as long as the whole bag (its last message of any topic), "
                             "not only until the last replayed message")
    parser.set_defaults(handler=run)


def remap_rule(word: str) -> str:
    """``FROM:=TO`` (two topic names) as given; ArgumentTypeError otherwise."""
    source, sep, target = word.partition(":=")
    if not sep or not source.strip() or not target.strip() or ":=" in target:
        raise argparse.ArgumentTypeError(f"{word!r} is not FROM:=TO")
    return word


def spin_in_background(node):
    """Spin ``node`` (its services) on a thread of its own; returns a function that stops
    the thread and releases the executor."""
    import threading

    from ptos_servo.nodes.runtime import make_executor, spin_until

    executor = make_executor("single")
    executor.add_node(node)
    done = threading.Event()
    thread = threading.Thread(target=spin_until, args=(executor, done.is_set, 0.05),
                              name="replayer services", daemon=True)
    thread.start()

    def stop() -> None:
        done.set()
        thread.join()
        executor.remove_node(node)
        executor.shutdown()

    return stop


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


def make_replayer(cls, reader, args: argparse.Namespace):
    """The replayer node of ``args``; a remapping rcl refuses is a one-line UserError."""
    from rclpy.impl.implementation_singleton import rclpy_implementation

    from ptos_servo.errors import UserError

    try:
        return cls(reader, args.topics, clock=args.clock > 0, remap=args.remap,
                   start_paused=args.start_paused)
    except rclpy_implementation.RCLError as exc:
        raise UserError(f"--remap {' '.join(args.remap)}: {' '.join(str(exc).split())}") from None


def run(args: argparse.Namespace) -> int:
    from ptos_servo.nodes.runtime import init_ros, stop_requested

    with stop_requested() as stop:  # first: a SIGINT from now on ends the replay cleanly
        from ptos_servo.bag.reader import BagReader

        reader = BagReader(args.bag)
        for problem in reader.warnings:
            print(f"ptos replay: warning: {problem}", flush=True)
        rclpy = init_ros()
        from ptos_servo.nodes.replayer import ReplayerNode

        try:
            node = make_replayer(ReplayerNode, reader, args)
        except BaseException:
            rclpy.try_shutdown()  # run as a function (cli.main.main) the process goes on
            raise
        stop_spinning = spin_in_background(node)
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
            if args.start_paused:
                print(f"ptos replay: paused; {node.get_fully_qualified_name()}/resume "
                      "starts playing", flush=True)
            begin = time.monotonic()
            stats = node.play(rate=args.rate, start_offset=args.start_offset, loop=args.loop,
                              clock_hz=args.clock, to_end=args.to_end, stop=stop)
            if not stop.is_set() and not node.wait_for_acked(timeout=args.wait):
                raise PtosError(f"subscribers did not acknowledge every message within {args.wait} s")
        finally:
            stop_spinning()
            node.destroy_node()
            rclpy.try_shutdown()
    import numpy as np

    late = np.percentile(stats.lateness, [50, 99]) * 1e3 if stats.lateness else [0.0, 0.0]
    print(f"ptos replay: published {stats.published} messages in {time.monotonic() - begin:.2f} s"
          f" (lateness p50 {late[0]:.3f} ms p99 {late[1]:.3f} ms, {stats.clock_ticks} /clock "
          "ticks)", flush=True)
    return 0
