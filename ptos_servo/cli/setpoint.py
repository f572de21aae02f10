"""``ptos setpoint``: publish set-points on ``setpoint`` (std_msgs/Float64 [rad]).

    ptos setpoint 3.1416                                  one target
    ptos setpoint --sequence 0 3.14 0 --hold 0.5          targets held 0.5 s each
    ptos setpoint --square 6.283 --period 1.0 --cycles 3  the paper's square wave

Waits (bounded by ``--wait``) until a subscriber (the controller) is there, then publishes
each target on schedule on the node clock (``--use-sim-time`` follows /clock, so a lockstep
run gets its set-points on simulated time) and exits after the last hold.

``--wait-controller`` (realtime ``ptos run``): the schedule starts only once the controller
answers encoder samples (its controller_state), and each hold counts from when the
controller reports the target in use, so a late loop start or a stall of a loaded machine
neither swallows a move nor shortens its hold (:mod:`ptos_servo.nodes.controller_watch`).
"""

from __future__ import annotations

import argparse

from ptos_servo.cli.arguments import add_start_gate

#: Longest wait for the controller to report a published target in use [s]
#: (``--wait-controller``); a drive in FAULT ignores set-points: then a warning, and the hold.
IN_USE_WAIT = 2.0


def register(subparsers) -> None:
    parser = subparsers.add_parser("setpoint", help="publish position set-points [rad]",
                                   description=__doc__,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    shape = parser.add_mutually_exclusive_group(required=True)
    shape.add_argument("target", nargs="?", type=float, help="one target [rad]")
    shape.add_argument("--sequence", nargs="+", type=float, metavar="R", help="targets [rad]")
    shape.add_argument("--square", type=float, metavar="AMPLITUDE", help="square-wave amplitude [rad]")
    parser.add_argument("--hold", type=float, default=1.0, help="hold per target (and of a single target) [s] (default 1)")
    parser.add_argument("--period", type=float, default=1.0, help="square-wave period [s]")
    parser.add_argument("--cycles", type=int, default=1, help="square-wave cycles")
    parser.add_argument("--offset", type=float, default=0.0, help="square-wave low level [rad]")
    parser.add_argument("--use-sim-time", action="store_true", help="schedule on /clock time")
    parser.add_argument("--ns", metavar="NAMESPACE",
                        help="the axis's namespace, e.g. /axis2 (publishes /axis2/setpoint; "
                             "the same as --ros-args -r __ns:=/axis2)")
    parser.add_argument("--subscribers", type=int, default=1, metavar="N",
                        help="start once N subscribers are matched (default 1: the controller; "
                             "a lockstep run adds the simulator and a recorder)")
    add_start_gate(parser,
                   subscribers_help="then start only once each TOPIC has N subscribers in the "
                                    "graph, e.g. a recorder's: controller_state=1",
                   controller_help="start once the controller answers encoder samples; hold "
                                   "each target from when the controller reports it in use",
                   wait_help="longest wait for a subscriber (and the controller) [s] (default 30)")
    parser.add_argument("--ack-timeout", type=float, default=1.0, metavar="S",
                        help="at the end, wait at most S for every subscriber's acknowledgement "
                             "of the set-points (a recorder's lost one is sent again at the "
                             "next heartbeat, every 3 s) [s] (default 1; 0: no wait)")
    parser.set_defaults(handler=run)


def schedule_of(args: argparse.Namespace):
    from ptos_servo import setpoints

    if args.square is not None:
        return setpoints.square(args.square, args.period, args.cycles, args.offset)
    if args.sequence is not None:
        return setpoints.sequence(args.sequence, args.hold)
    return setpoints.sequence([args.target], args.hold)


def namespace_arguments(namespace: str | None) -> list[str]:
    """ROS arguments placing the node in ``namespace`` (``axis2`` or ``/axis2``; none: [])."""
    if not namespace:
        return []
    return ["-r", f"__ns:=/{namespace.strip('/')}"]


def run(args: argparse.Namespace) -> int:
    import rclpy
    from rclpy.duration import Duration
    from rclpy.parameter import Parameter
    from rclpy.time import Time
    from std_msgs.msg import Float64

    from ptos_servo.errors import PtosError
    from ptos_servo.nodes.qos import wait_all_acked

    schedule = schedule_of(args)
    ros_args = [*namespace_arguments(args.ns), *args.ros_args]
    rclpy.init(args=["ptos", "--ros-args", *ros_args] if ros_args else None)
    try:
        node = rclpy.create_node("setpoint", parameter_overrides=[
            Parameter("use_sim_time", value=bool(args.use_sim_time))])
        publisher = node.create_publisher(Float64, "setpoint", 10)
        wall = rclpy.clock.Clock()
        give_up = wall.now() + Duration(seconds=args.wait)
        if args.subscribers < 1:
            raise PtosError(f"--subscribers {args.subscribers}: must be at least 1")
        while publisher.get_subscription_count() < args.subscribers:
            if wall.now() > give_up:
                raise PtosError(f"no subscriber on {publisher.topic_name} after {args.wait} s")
            rclpy.spin_once(node, timeout_sec=0.05)
        wanted = {node.resolve_topic_name(t): n for t, n in args.wait_subscribers}
        while short := [f"{t}: {node.count_subscribers(t)} of {n}" for t, n in wanted.items()
                        if node.count_subscribers(t) < n]:
            if wall.now() > give_up:
                raise PtosError(f"subscribers missing after {args.wait} s ({', '.join(short)})")
            rclpy.spin_once(node, timeout_sec=0.05)
        watch = None
        if args.wait_controller:
            from ptos_servo.nodes.controller_watch import ControllerWatch, answering

            watch = ControllerWatch(node)
            left = max(0.0, (give_up - wall.now()).nanoseconds * 1e-9)
            if not watch.wait(answering, left):
                raise PtosError(f"the controller answered no encoder sample within {args.wait} s "
                                f"({watch.describe()})")
        clock = node.get_clock()
        # on simulated time the schedule counts from the simulation's t = 0, so a lockstep
        # run gets each set-point at the same simulated instant every time
        start = Time(clock_type=clock.clock_type) if args.use_sim_time else clock.now()
        # each event is due its schedule spacing after the anchor: the start, or with
        # --wait-controller the instant the controller was seen using the previous target
        # (a stall of this process or of the controller then lengthens a hold, never
        # shortens one)
        anchor, anchor_offset = start, 0.0
        for offset, target in schedule.events:
            while clock.now() < anchor + Duration(seconds=offset - anchor_offset):
                rclpy.spin_once(node, timeout_sec=0.002)
            before = None if watch is None else watch.poll()
            publisher.publish(Float64(data=target))
            node.get_logger().info(f"set-point {target} rad")
            if watch is not None:
                await_in_use(watch, target, before, node.get_logger())
                anchor, anchor_offset = clock.now(), offset
        while clock.now() < anchor + Duration(seconds=schedule.end - anchor_offset):
            rclpy.spin_once(node, timeout_sec=0.002)
        wait_all_acked((publisher,), args.ack_timeout)
        if watch is not None:
            watch.close()
        node.destroy_node()
        return 0
    finally:
        rclpy.try_shutdown()


def await_in_use(watch, target: float, before, logger) -> None:
    """Wait (at most IN_USE_WAIT) until the controller reports ``target`` [rad], just
    published, in use (``before``: its state when publishing); a warning when it does not."""
    from ptos_servo.nodes.controller_watch import in_use

    r_before = None if before is None else before.setpoint
    if not watch.wait(lambda state: in_use(state, target, r_before), IN_USE_WAIT):
        logger.warning(f"the controller did not take set-point {target} rad within "
                       f"{IN_USE_WAIT} s ({watch.describe()})")
