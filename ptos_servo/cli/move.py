"""``ptos move``: move the axis with the controller's MoveTo action and print the result.

    ptos move 6.283                       to 2 pi rad, the controller's v_max, the 2 % band
    ptos move 0 --v-max 50 --band 0.01    at most 50 rad/s, settled within +-0.01 rad
    ptos move 3.14 --ns /axis1 --json     the axis /axis1 (its /axis1/controller/move_to)

A progress line (position, error, velocity estimate, mode, elapsed) on stderr while the
axis moves; the result on stdout (``--json``: one JSON object, NaN as null). Ctrl-C cancels
the goal (the axis brakes to rest and holds), as does SIGTERM. A request left unanswered
for 5 s is sent again (a service response can be lost while discovery is incomplete).
Exit status: 0 settled, 1 aborted, canceled or no action server, 2 bad input.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any, Callable

from ptos_servo.nodes.runtime import RESEND, answered, resend_until_answered, spin_until

#: extra wall time [s] the client waits for the result beyond the goal's timeout (a lockstep
#: run's simulated time may be slower than the wall clock: the timeout counts 3 times)
RESULT_SLACK = 10.0
#: wall time [s] the client waits for the cancel response, then for the result, after Ctrl-C
CANCEL_WAIT = 5.0


def register(subparsers) -> None:
    parser = subparsers.add_parser("move", help="move the axis (MoveTo action) and report the move",
                                   description=__doc__,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("target", type=float, help="position to move to [rad]")
    parser.add_argument("--v-max", type=float, default=0.0, metavar="V",
                        help="speed limit of this move [rad/s] (default: the controller's)")
    parser.add_argument("--band", type=float, default=0.0, metavar="B",
                        help="settling band half-width [rad] (default: 2 %% of the move)")
    parser.add_argument("--timeout", type=float, default=0.0, metavar="S",
                        help="abort when not settled S seconds after the start "
                             "(default: the controller's, 10 s)")
    parser.add_argument("--ns", default="", metavar="NS",
                        help="namespace of the axis, e.g. /axis1 (default: none)")
    parser.add_argument("--wait", type=float, default=30.0, metavar="S",
                        help="longest wait for the action server [s] (default 30)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.set_defaults(handler=run)


def action_name(ns: str) -> str:
    """The controller's MoveTo action under namespace ``ns`` ('' or '/axis1')."""
    from ptos_servo.errors import UserError

    ns = ns.strip()
    if ns and not all(part.replace("_", "a").isalnum() for part in ns.strip("/").split("/")):
        raise UserError(f"--ns {ns!r}: not a ROS namespace")
    prefix = "/" + ns.strip("/") if ns.strip("/") else ""
    return f"{prefix}/controller/move_to"


def result_dict(result: Any, status: str) -> dict[str, Any]:
    """The MoveTo result as a JSON-ready dict (NaN as None) with the goal's final status."""
    keys = ("success", "final_position", "settling_time", "overshoot", "peak_speed",
            "error_code", "error_message")
    out: dict[str, Any] = {"status": status}
    for key in keys:
        value = getattr(result, key)
        out[key] = None if isinstance(value, float) and not math.isfinite(value) else value
    return out


def describe(result: Any) -> str:
    """One line about the result."""
    if result.success:
        return (f"settled at {result.final_position:.6g} rad in {result.settling_time:.4f} s "
                f"(overshoot {result.overshoot:.3g} %, peak speed {result.peak_speed:.4g} rad/s)")
    return f"move_to failed ({result.error_message}); position {result.final_position:.6g} rad"


def run(args: argparse.Namespace) -> int:
    from ptos_servo.drive.move import MoveGoal

    goal = MoveGoal(target=args.target, v_max=args.v_max, settle_band=args.band,
                    timeout=args.timeout)  # ParameterError: one line, exit 2
    name = action_name(args.ns)

    from ptos_servo.nodes.runtime import init_ros, stop_requested

    rclpy = init_ros(args.ros_args)  # no rclpy signal handlers: Ctrl-C cancels the goal
    # the handlers set explicitly: a process started in the background of a script inherits
    # SIGINT ignored (POSIX), and Python then installs no KeyboardInterrupt of its own
    with stop_requested() as stop:
        return _move(rclpy, args, goal, name, stop)


def _move(rclpy: Any, args: argparse.Namespace, goal: Any, name: str, stop: Any) -> int:
    """Send ``goal`` to the action ``name``, wait for its result (cancel it once ``stop`` is
    set: SIGINT/SIGTERM), print it; the exit status."""
    from action_msgs.msg import GoalStatus
    from ptos_msgs.action import MoveTo
    from rclpy.action import ActionClient
    from rclpy.executors import SingleThreadedExecutor

    try:
        node = rclpy.create_node("move")
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        client = ActionClient(node, MoveTo, name)
        spin_until(executor, lambda: client.server_is_ready() or stop.is_set(), period=0.05,
                   timeout=args.wait)
        if stop.is_set():
            print("ptos move: interrupted before the goal was sent", file=sys.stderr)
            return 1
        if not client.server_is_ready():
            print(f"ptos move: no action server {name} after {args.wait} s", file=sys.stderr)
            return 1

        def progress(message) -> None:
            f = message.feedback
            print(f"\r{f.position:12.6f} rad  error {f.error:+.6f} rad  v_hat {f.velocity_estimate:+9.3f} "
                  f"rad/s  mode {f.mode}  {f.elapsed:6.3f} s", end="", file=sys.stderr, flush=True)

        request = MoveTo.Goal(target=goal.target, v_max=goal.v_max, settle_band=goal.settle_band,
                              timeout=goal.timeout)
        handle = _accepted_goal(executor, lambda: client.send_goal_async(
            request, feedback_callback=progress), args.wait, stop)
        if handle is None or not handle.accepted:
            print(f"ptos move: the goal was not accepted by {name}", file=sys.stderr)
            return 1
        done = answered(executor, handle.get_result_async, 3 * goal.time_limit + RESULT_SLACK,
                       stop.is_set)
        if done is None and stop.is_set():
            answered(executor, handle.cancel_goal_async, CANCEL_WAIT)
            done = answered(executor, handle.get_result_async, CANCEL_WAIT)
        print(file=sys.stderr)
        answer = done.result() if done is not None else None
        if answer is None:
            print(f"ptos move: no result from {name}", file=sys.stderr)
            return 1
        status = {GoalStatus.STATUS_SUCCEEDED: "succeeded", GoalStatus.STATUS_ABORTED: "aborted",
                  GoalStatus.STATUS_CANCELED: "canceled"}.get(answer.status, str(answer.status))
        result = answer.result
        print(json.dumps(result_dict(result, status)) if args.json else describe(result))
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        return 0 if result.success and answer.status == GoalStatus.STATUS_SUCCEEDED else 1
    finally:
        rclpy.try_shutdown()


def _accepted_goal(executor: Any, send: Callable[[], Any], wait: float, stop: Any) -> Any | None:
    """Send the goal with ``send()`` until the server answers (a new goal id every RESEND s,
    within ``wait`` [s]; none after ``stop`` is set); the handle of the newest goal answered
    (a newer accepted goal preempts an older one), None when none was. Sending a goal again
    is safe: one whose acceptance was not delivered never runs (rclpy's server starts a goal
    only after its response went out); result and cancel requests are idempotent."""
    def again() -> bool:
        if stop.is_set():
            return False
        print(f"ptos move: no answer to the goal in {RESEND} s; sending it again", file=sys.stderr)
        return True

    sent = resend_until_answered(executor, send, wait, again=again)
    if sent and not sent[-1].done():  # an older goal answered: the newest may still come
        spin_until(executor, sent[-1].done, period=0.05, timeout=RESEND)
    handles = [f.result() for f in sent if f.done() and f.result() is not None]
    accepted = [h for h in handles if h.accepted]
    return (accepted or handles or [None])[-1]
