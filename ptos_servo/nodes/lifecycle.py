"""The controller's lifecycle transitions: a mixin of
:class:`~ptos_servo.nodes.controller.ControllerNode`, wiring only.

What each lifecycle state lets out is :class:`~ptos_servo.drive.lifecycle.LifecycleGate`'s
(pure); the drive states are :class:`~ptos_servo.drive.loop.ControlLoop`'s. Here:

* configure -- validate the parameters (:meth:`DataclassParameters.validate`), build the
  loop (the observer designed); invalid: FAILURE with one error line, stays unconfigured;
* activate -- servo on, holding the present position: a disabled loop is reset (it holds
  its next sample), a loop without a sample yet is built anew (its first sample enables
  and holds it, as at an unmanaged start); refused with a latched fault or a persisting
  cause;
* deactivate -- the quick stop run inside the transition (:meth:`DriveLifecycle._brake`):
  the transition completes once the axis is at rest and at 0 A (bounded);
* cleanup -- drop the loop; shutdown -- brake if active, then 0 A last; error -- 0 A,
  unconfigured.

rclpy runs a transition inside the service callback, so while the quick stop brakes the
executor runs nothing else: the samples are taken from the encoder reader here and
answered, and the watchdog runs every T, as the executor would. In lockstep the node
clock (from /clock, an executor callback) stands still meanwhile; the stop then ends at
rest, by the samples' stamps, or at the wall bound of :meth:`request_stop`.
"""

from __future__ import annotations

import functools
import time
import traceback
from typing import Any, Callable, Protocol

from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn

from ptos_servo.drive.lifecycle import LifecycleGate, Phase, activation_refusal
from ptos_servo.drive.loop import ControlLoop
from ptos_servo.drive.ratelimit import DeferredLogger
from ptos_servo.errors import ParameterError
from ptos_servo.supervision import describe_faults

_SUCCESS, _FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE

#: poll interval of the encoder reader while a transition brakes [s]
BRAKE_POLL = 0.0005


class ControllerNode(Protocol):
    """What the transitions use of the controller node (the mixin's self type)."""

    _loop: ControlLoop | None
    _ptos: Any  # DataclassParameters[PtosParams]
    _safety: Any
    _input: Any
    _gate: LifecycleGate
    _sources: int
    _sample_triggered: bool
    _move: Any  # MoveActionServer: goals end when the servo goes off
    _loop_log: DeferredLogger  # the loop's lines, written after a sample's command

    def get_logger(self) -> Any: ...
    def _now(self) -> float: ...
    def _new_loop(self) -> ControlLoop: ...
    def _entered(self, phase: Phase, what: str) -> TransitionCallbackReturn: ...
    def _brake(self) -> None: ...
    def _drain_encoder(self) -> None: ...
    def _on_watchdog(self) -> None: ...
    def _on_timer(self) -> None: ...
    def _last_words(self) -> None: ...
    def request_stop(self) -> float: ...


def _logged(callback: Callable) -> Callable:
    """Log a transition's exception with its traceback (rclpy turns it into ERROR, then
    calls on_error, without saying why)."""
    @functools.wraps(callback)
    def run(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            return callback(self, state)
        except Exception:
            self.get_logger().error(f"lifecycle: {callback.__name__} raised:\n{traceback.format_exc()}")
            raise
    return run


class DriveLifecycle:
    """The transition callbacks of the controller (``rclpy.lifecycle`` calls them)."""

    _loop: ControlLoop | None

    def _new_loop(self: ControllerNode) -> ControlLoop:
        loop = ControlLoop(self._ptos.value, self._safety.value, self._now(), self._loop_log)
        loop.set_sources(self._sources)
        return loop

    def _entered(self: ControllerNode, phase: Phase, what: str) -> TransitionCallbackReturn:
        self._gate.move_to(phase)
        self.get_logger().info(f"lifecycle: {what} -> {phase.name.lower()}")
        return _SUCCESS

    @_logged
    def on_configure(self: ControllerNode, state: LifecycleState) -> TransitionCallbackReturn:
        """Validate the parameters and build the loop (the observer designed); invalid
        parameters: FAILURE (stays unconfigured), one error line naming them."""
        try:
            params = self._ptos.validate()
            self._safety.validate()
            self._input.validate()
        except ParameterError as err:
            self.get_logger().error(f"lifecycle: configure failed, staying unconfigured: {err}")
            return _FAILURE
        self._loop = self._new_loop()
        self.get_logger().info(
            f"PTOS controller: T = {params.T} s, trigger = {self._safety.value.trigger}, "
            f"k1 = {params.k1:.4g}, k2 = {params.k2:.4g}, J_p = {params.J_p:.4g}, v_max = {params.v_max}")
        return self._entered(Phase.INACTIVE, "configured")

    @_logged
    def on_activate(self: ControllerNode, state: LifecycleState) -> TransitionCallbackReturn:
        """Servo on, holding the present position (the next sample's) until a set-point;
        refused (FAILURE) with a latched fault or while a fault cause persists."""
        loop, now = self._loop, self._now()
        assert loop is not None
        refusal = activation_refusal(loop.state, describe_faults(loop.faults))
        if refusal is None and not loop.has_sample:
            self._loop = self._new_loop()  # no sample yet: the first one enables and holds
        elif refusal is None:
            accepted, reason = loop.reset_fault(now)
            refusal = None if accepted else reason
        if refusal is not None:
            self.get_logger().error(f"lifecycle: activate refused, staying inactive: {refusal}")
            return _FAILURE
        return self._entered(Phase.ACTIVE, "servo on, holding the present position")

    @_logged
    def on_deactivate(self: ControllerNode, state: LifecycleState) -> TransitionCallbackReturn:
        """Quick stop (brake to rest under control), then 0 A; done when at rest."""
        self._move.preempt("the controller was deactivated")
        self._brake()
        return self._entered(Phase.INACTIVE, "quick stop done, 0 A")

    @_logged
    def on_cleanup(self: ControllerNode, state: LifecycleState) -> TransitionCallbackReturn:
        """Drop the loop (parameters may then change freely, validated at configure)."""
        self._move.preempt("the controller was cleaned up")
        self._loop = None
        return self._entered(Phase.UNCONFIGURED, "cleaned up")

    @_logged
    def on_shutdown(self: ControllerNode, state: LifecycleState) -> TransitionCallbackReturn:
        """From any state: a quick stop if active, then the last words (0 A)."""
        self._move.preempt("the controller is shutting down")
        if self._gate.drives:
            self._brake()
        self._last_words()
        self._loop = None
        return self._entered(Phase.FINALIZED, "shut down")

    def on_error(self: ControllerNode, state: LifecycleState) -> TransitionCallbackReturn:
        """A transition raised: 0 A, back to unconfigured."""
        self.get_logger().error(f"lifecycle: error in a transition from {state.label}: 0 A, unconfigured")
        self._move.preempt("the controller failed a transition")
        self._gate.move_to(Phase.UNCONFIGURED)
        self._loop = None
        return _SUCCESS

    def _brake(self: ControllerNode) -> None:
        """The quick stop, run here (the transition completes once the axis is at rest):
        samples taken from the encoder reader and answered, the watchdog every T, until
        the loop is at 0 A or the stop's bound passed (then 0 A at once)."""
        loop = self._loop
        if loop is None:
            return
        deadline = time.monotonic() + self.request_stop()
        period, tick = self._ptos.value.T, time.monotonic()
        while not loop.stop_done() and time.monotonic() < deadline:
            self._drain_encoder()
            if time.monotonic() >= tick:
                (self._on_watchdog if self._sample_triggered else self._on_timer)()
                tick += period
            time.sleep(BRAKE_POLL)
        if not loop.stop_done():
            self.get_logger().warning("quick stop: bound passed before rest: 0 A")
        loop.disable(self._now())
