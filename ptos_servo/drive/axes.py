"""Several axes served by one controller process (pure, no rclpy).

A fieldbus master publishes one ``sensor_msgs/JointState`` of every drive's joint per cycle
(stamped at the SYNC it answers) and takes one ``ptos_msgs/CurrentCommands`` back. One
controller process then serves every axis: :class:`AxisGroup` holds one
:class:`~ptos_servo.drive.loop.ControlLoop` per joint -- the drive loop itself, not a copy --
each with its own set-point, state, latched faults and encoder supervision, and a
:class:`~ptos_servo.drive.joint.JointSelector` per joint (a message without a joint is no
sample of that axis: its encoder timeout counts on, the others are answered). One message
in gives one output per axis with a sample; a fault of one axis (0 A, latched until its own
reset) leaves the others as they were. The axes share the PTOS design and the supervision
parameters. Times [s], positions [rad], currents [A].
"""

from __future__ import annotations

import re
from typing import Callable, Sequence

from ptos_servo.core.params import PtosParams
from ptos_servo.drive.joint import JointSelector
from ptos_servo.drive.loop import ControlLoop
from ptos_servo.drive.ratelimit import Logger, NullLogger, RateLimitedLog
from ptos_servo.drive.state import LoopOutput
from ptos_servo.errors import ParameterError
from ptos_servo.supervision import SupervisionParams

#: A joint name must be a ROS name token: its topics are ``<joint>/setpoint`` and
#: ``<joint>/controller_state``.
JOINT_TOKEN = re.compile(r"[A-Za-z][A-Za-z0-9_]*")

#: (joint, output) of one cycle, in the order of the group's joints.
Outputs = list[tuple[str, LoopOutput]]


def check_joint_names(names: Sequence[str]) -> tuple[str, ...]:
    """The joints of a group: at least one, unique, each a ROS name token (ParameterError)."""
    joints = tuple(str(n) for n in names)
    if not joints:
        raise ParameterError("joint_names = []: at least one joint is needed")
    bad = [n for n in joints if not JOINT_TOKEN.fullmatch(n)]
    if bad:
        raise ParameterError(f"joint_names {bad}: each must be a ROS name token "
                             "(a letter, then letters, digits, underscores)")
    if len(set(joints)) != len(joints):
        raise ParameterError(f"joint_names {list(joints)}: each must be unique")
    return joints


class AxisGroup:
    """One :class:`ControlLoop` per joint of ``joints``.

    Args:
        joints: the joint names (:func:`check_joint_names`).
        params, supervision: the design and the safety parameters every axis uses.
        now: the start time [s].
        logger: a joint's logger (rclpy child loggers); default none.
    """

    def __init__(self, joints: Sequence[str], params: PtosParams, supervision: SupervisionParams,
                 now: float, logger: Callable[[str], Logger] | None = None) -> None:
        self.joints = check_joint_names(joints)
        make = logger or (lambda _joint: NullLogger())
        self.loops: dict[str, ControlLoop] = {}
        self._selectors: list[tuple[str, JointSelector, ControlLoop]] = []
        for joint in self.joints:
            log = make(joint)
            loop = ControlLoop(params, supervision, now, log)
            self.loops[joint] = loop
            self._selectors.append(
                (joint, JointSelector(joint, RateLimitedLog(log, supervision.log_interval)), loop))

    def on_message(self, names: Sequence[str], positions: Sequence[float], stamp: float,
                   now: float) -> Outputs:
        """One encoder message stamped ``stamp``, received at ``now`` [s]: each axis whose
        joint it carries steps its loop (:meth:`ControlLoop.on_sample`)."""
        out: Outputs = []
        for joint, selector, loop in self._selectors:
            y = selector.position(names, positions, now)
            if y is not None:
                out.append((joint, loop.on_sample(y, stamp, now)))
        return out

    def missing(self, joint: str) -> int:
        """Messages without ``joint`` since the start."""
        return next(s.missing for j, s, _ in self._selectors if j == joint)

    def watchdog(self, now: float) -> Outputs:
        """Every T: the outputs of the axes whose loop has one without a sample (the encoder
        timeout, NO_ENCODER, a quick stop's bound; :meth:`ControlLoop.watchdog`)."""
        out: Outputs = []
        for joint, _selector, loop in self._selectors:
            result = loop.watchdog(now)
            if result is not None:
                out.append((joint, result))
        return out

    def configure(self, params: PtosParams | None, supervision: SupervisionParams | None,
                  now: float) -> None:
        """New parameters for every axis between two cycles."""
        for loop in self.loops.values():
            loop.configure(params, supervision, now)

    def set_sources(self, count: int) -> None:
        """The publishers on the encoder topic (more than one is every axis' fault)."""
        for loop in self.loops.values():
            loop.set_sources(count)

    def quick_stop(self, now: float) -> float:
        """Brake every axis to rest (:meth:`ControlLoop.quick_stop`); the longest bound [s]."""
        return max(loop.quick_stop(now) for loop in self.loops.values())

    def stop_done(self) -> bool:
        """True when every axis is at 0 A after a quick stop."""
        return all(loop.stop_done() for loop in self.loops.values())

    def last_words(self, positions: dict[str, float]) -> Outputs:
        """The final outputs at shutdown: 0 A on every axis (``positions``: the last y)."""
        return [(joint, loop.last_words(positions.get(joint, float("nan"))))
                for joint, loop in self.loops.items()]
