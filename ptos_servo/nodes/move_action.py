"""The ``~/move_to`` action server (ptos_msgs/action/MoveTo) of the controller node.

Wiring only: the goal's life is :class:`ptos_servo.drive.move.MoveTracker`'s, the motion the
:class:`~ptos_servo.drive.loop.ControlLoop`'s. The controller node calls two hooks:

* :meth:`MoveActionServer.output` after each published output (its stamp, LoopOutput): the
  running goal's tracker takes it (feedback every FEEDBACK_PERIOD of sample time, 50 Hz;
  the result when it ends), then a goal waiting to start is applied;
* :meth:`MoveActionServer.preempt` for each set-point taken from the ``setpoint`` topic: the
  running (and a waiting) goal is aborted, ERROR_PREEMPTED.

When a goal takes effect: an accepted goal waits until the output of the next sample has
been published; its target then goes to the loop (``ControlLoop.setpoint``, clamped to the
soft limits) and takes effect at the sample after, exactly as a topic set-point taken
before that sample would. The move (and its settling time) starts at that sample, the first
whose controller_state holds the target, as ``ptos analyze`` splits a recorded run. In
lockstep the trajectory from that sample on is deterministic, and so are the result's
metrics (equal to ``ptos analyze`` of the recorded run); which sample a goal lands on
depends, as for a set-point published without ``setpoint_period``, on when it arrives; with
the axis at rest before the goal the result does not (the move from rest is the same).

A goal's v_max (> 0) is applied with ``ControlLoop.configure`` (the node's PtosParams with
that v_max) together with its target and the node's own parameters are restored when the
goal ends (parameters set on the node during a goal apply at once, as always, and replace
the goal's v_max). A new goal preempts the running one (aborted: "preempted by a new goal");
cancel brakes the axis to rest on the PTOS braking curve and holds there (the target becomes
the stopping point y + sign(v_hat) f_p^-1(|v_hat|), :func:`~ptos_servo.drive.state.stopping_distance`,
as a drive's halt: the axis stays enabled and takes the next goal). The goal's timeout
aborts it and halts the axis the same way (it does not go on to the target at the node's
own v_max, which a goal's lower v_max had held back). A fault aborts (the fault named), so
does the drive's quick stop (SIGINT). A goal
whose fields are out of range is accepted and aborted at once with ERROR_INVALID and the
reason (a rejection carries none).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

from builtin_interfaces.msg import Time
from ptos_msgs.action import MoveTo
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.node import Node
from rclpy.task import Future

from ptos_servo.core.params import PtosParams
from ptos_servo.drive.loop import ControlLoop, LoopOutput
from ptos_servo.drive.move import (ERROR_CANCELED, ERROR_INVALID, ERROR_NONE, ERROR_NOT_ENABLED,
                                   ERROR_PREEMPTED, ERROR_TIMEOUT, MoveGoal, MoveResult,
                                   MoveTracker)
from ptos_servo.drive.state import DriveState, stopping_point
from ptos_servo.errors import PtosError
from ptos_servo.supervision import describe_faults

#: the action's name, relative to the controller node (e.g. /controller/move_to)
ACTION_NAME = "~/move_to"


class _Goal:
    """One accepted goal: its handle, the future its execute callback awaits, its tracker."""

    def __init__(self, handle: ServerGoalHandle) -> None:
        self.handle = handle
        self.done: Future = Future()
        self.tracker: MoveTracker | None = None

    def finish(self, result: MoveResult) -> None:
        if not self.done.done():
            self.done.set_result(result)


class MoveActionServer:
    """``~/move_to`` on ``node``; ``loop`` and ``params`` give the node's ControlLoop and its
    present PtosParams (called when needed: the node may replace them)."""

    def __init__(self, node: Node, loop: Callable[[], ControlLoop | None],
                 params: Callable[[], PtosParams]) -> None:
        self._node, self._loop, self._params = node, loop, params
        self._running: _Goal | None = None
        self._waiting: list[_Goal] = []
        self._limited = False  # a goal's v_max is in the loop
        self._server = ActionServer(
            node, MoveTo, ACTION_NAME, execute_callback=self._execute,
            goal_callback=lambda _request: GoalResponse.ACCEPT,
            cancel_callback=lambda _handle: CancelResponse.ACCEPT)

    def destroy(self) -> None:
        """Destroy the action server (``Node.destroy_node`` leaves waitables such as an
        action server alive, and with them the node's handle and its DDS endpoints)."""
        self._server.destroy()

    # --- action callbacks ------------------------------------------------------------------
    async def _execute(self, handle: ServerGoalHandle) -> MoveTo.Result:
        goal = _Goal(handle)
        self._waiting.append(goal)
        result: MoveResult = await goal.done
        if result.success:
            handle.succeed()
        elif result.error_code == ERROR_CANCELED and handle.is_cancel_requested:
            handle.canceled()
        else:
            handle.abort()
        return MoveTo.Result(**dataclasses.asdict(result))

    # --- hooks of the controller node ---------------------------------------------------------
    def output(self, stamp: Time, out: LoopOutput) -> None:
        """After each published output with its header stamp (nothing to do: returns at once)."""
        running = self._running
        if running is None and not self._waiting:
            return
        now = self._node.get_clock().now().nanoseconds * 1e-9
        return self._output(stamp.sec + stamp.nanosec * 1e-9, out, now)

    def _output(self, stamp: float, out: LoopOutput, now: float) -> None:
        """The output stamped ``stamp`` [s] at node-clock time ``now`` [s]."""
        running = self._running
        if running is not None and running.tracker is not None:
            tracker = running.tracker
            result = tracker.sample(out, stamp)
            if result is None and running.handle.is_cancel_requested:
                self._halt(out, now)
                result = tracker.end(ERROR_CANCELED, "canceled: braking to rest, holding")
            elif result is not None and result.error_code == ERROR_TIMEOUT:
                self._halt(out, now)  # not on to the target at the node's own v_max
            feedback = tracker.feedback(stamp)
            if feedback is not None and result is None:
                running.handle.publish_feedback(MoveTo.Feedback(**feedback._asdict()))
            if result is not None:
                self._end(running, result)
        if self._waiting:
            self._start_waiting(now)

    def preempt(self, reason: str = "preempted by a set-point on the topic") -> None:
        """A set-point from elsewhere took over: abort every goal (running or waiting)."""
        if self._running is not None:
            self._abort(self._running, ERROR_PREEMPTED, reason)
        for goal in self._waiting:
            self._abort(goal, ERROR_PREEMPTED, reason)
        self._waiting.clear()

    # --- goals ---------------------------------------------------------------------------
    def _start_waiting(self, now: float) -> None:
        *earlier, goal = self._waiting
        self._waiting.clear()
        for old in earlier:
            self._abort(old, ERROR_PREEMPTED, "preempted by a new goal")
        if self._running is not None:
            self._abort(self._running, ERROR_PREEMPTED, "preempted by a new goal")
        if goal.handle.is_cancel_requested:
            goal.finish(self._result(ERROR_CANCELED, "canceled before it started"))
            return
        request = goal.handle.request
        try:
            move = MoveGoal(target=request.target, v_max=request.v_max,
                            settle_band=request.settle_band, timeout=request.timeout)
            limited = (dataclasses.replace(self._params(), v_max=move.speed_limit)
                       if move.speed_limit is not None else None)
        except PtosError as exc:
            goal.finish(self._result(ERROR_INVALID, f"invalid goal: {exc}"))
            return
        loop = self._loop()
        if loop is None:
            goal.finish(self._result(ERROR_NOT_ENABLED, "the controller is not active "
                                     "(lifecycle: configure and activate it first)"))
            return
        if loop.state not in (DriveState.ENABLED, DriveState.NOT_READY):
            faults = f" ({describe_faults(loop.faults)})" if loop.faults else ""
            goal.finish(self._result(ERROR_NOT_ENABLED, "the drive cannot take a target in state "
                                     f"{loop.state.name}{faults}"))
            return
        if limited is not None:
            loop.configure(limited, None, now)
        elif self._limited:
            loop.configure(self._params(), None, now)
        self._limited = limited is not None
        target = loop.setpoint(move.target, now)
        assert target is not None  # ENABLED or NOT_READY and a finite target: taken
        goal.tracker = MoveTracker(move, target)
        self._running = goal
        self._node.get_logger().info(
            f"move_to {target} rad (v_max {move.speed_limit or 'of the controller'}, "
            f"timeout {move.time_limit} s)")

    def _halt(self, out: LoopOutput, now: float) -> None:
        """Brake to rest on the PTOS braking curve and hold there (cancel)."""
        v = out.v_hat if math.isfinite(out.v_hat) else 0.0
        loop = self._loop()
        if loop is not None and math.isfinite(out.position):
            loop.setpoint(stopping_point(out.position, v, self._params()), now)

    def _abort(self, goal: _Goal, code: int, message: str) -> None:
        tracker = goal.tracker
        self._end(goal, tracker.end(code, message) if tracker is not None
                  else self._result(code, message))

    def _end(self, goal: _Goal, result: MoveResult) -> None:
        if goal is self._running:
            self._running = None
            loop = self._loop()
            if self._limited and loop is not None:  # the node's own v_max again
                loop.configure(self._params(), None, 0.0)
            self._limited = False
        logger = self._node.get_logger()  # one severity per call site (rclpy's rule)
        if result.error_code == ERROR_NONE:
            logger.info(f"move_to: {result.error_message}")
        else:
            logger.warning(f"move_to: {result.error_message}")
        goal.finish(result)

    @staticmethod
    def _result(code: int, message: str) -> MoveResult:
        nan = math.nan
        return MoveResult(False, nan, nan, nan, nan, code, message)
