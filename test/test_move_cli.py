"""``ptos move``'s requests without DDS: a request whose answer is lost is sent again.

rmw_fastrtps drops a service response when the server has not matched the client's
response reader 100 ms after the request came (ros2/rmw_fastrtps#842); a freshly started
``ptos move`` met it once under load (the goal "not accepted" after 60 s). The client
sends again after ``RESEND`` s without an answer. Here an executor stand-in on a virtual
clock delivers the answers a script gives, each after its delay.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any

import pytest

from ptos_servo.cli import move
from ptos_servo.nodes import runtime


class Clock:
    """Virtual wall time [s]: what ``time.monotonic`` returns to spin_until and move."""

    def __init__(self) -> None:
        self.now = 0.0

    def monotonic(self) -> float:
        return self.now


@dataclass
class Answer:
    """A Future stand-in: done ``delay`` [s] of virtual time after it was sent (None: never)."""

    value: Any
    delay: float | None
    clock: Clock
    sent_at: float = 0.0

    def done(self) -> bool:
        return self.delay is not None and self.clock.now - self.sent_at >= self.delay

    def result(self) -> Any:
        return self.value if self.done() else None


@dataclass
class Executor:
    """Each spin lets the virtual time run for the spin's timeout."""

    clock: Clock
    sent: list[Answer] = field(default_factory=list)

    def spin_once(self, timeout_sec: float) -> None:
        self.clock.now += timeout_sec


@dataclass
class Handle:
    """A ClientGoalHandle stand-in."""

    name: str
    accepted: bool = True


def sender(executor: Executor, script: list[tuple[Any, float | None]]):
    """send(): the next request of ``script`` ((answer, its delay [s] or None), ...)."""
    queue = list(script)

    def send() -> Answer:
        value, delay = queue.pop(0)
        answer = Answer(value, delay, executor.clock, executor.clock.now)
        executor.sent.append(answer)
        return answer

    return send


@pytest.fixture
def executor(monkeypatch) -> Executor:
    clock = Clock()
    monkeypatch.setattr(move, "time", clock)
    monkeypatch.setattr(runtime, "time", clock)
    return Executor(clock)


def test_a_goal_whose_answer_was_lost_is_sent_again(executor, capsys) -> None:
    send = sender(executor, [(Handle("first"), None), (Handle("second"), 0.3)])
    handle = move._accepted_goal(executor, send, wait=60.0, stop=threading.Event())
    assert handle.name == "second"
    assert len(executor.sent) == 2
    assert "sending it again" in capsys.readouterr().err


def test_the_newest_accepted_goal_is_followed_when_an_older_answer_was_only_late(executor) -> None:
    # the first answer comes (6 s) after the second goal was sent (5 s), the second's later
    # (8 s): the newer goal preempts the older on the server
    send = sender(executor, [(Handle("first"), 6.0), (Handle("second"), 3.0)])
    handle = move._accepted_goal(executor, send, wait=60.0, stop=threading.Event())
    assert handle.name == "second"


def test_a_rejected_newer_goal_leaves_the_accepted_older_one(executor) -> None:
    send = sender(executor, [(Handle("first"), 6.0), (Handle("second", accepted=False), 3.0)])
    handle = move._accepted_goal(executor, send, wait=60.0, stop=threading.Event())
    assert handle.name == "first"


def test_a_late_older_answer_is_taken_when_the_newer_goal_stays_unanswered(executor) -> None:
    send = sender(executor, [(Handle("first"), 6.0), (Handle("second"), None)])
    handle = move._accepted_goal(executor, send, wait=60.0, stop=threading.Event())
    assert handle.name == "first"
    assert executor.clock.now == pytest.approx(11.0, abs=0.1)  # waited RESEND for the newer one


def test_no_answer_within_the_wait_is_none(executor) -> None:
    send = sender(executor, [(Handle(str(i)), None) for i in range(100)])
    assert move._accepted_goal(executor, send, wait=12.0, stop=threading.Event()) is None
    assert len(executor.sent) == 3  # at 0, 5 and 10 s


def test_no_goal_is_sent_again_after_a_stop(executor) -> None:
    stop = threading.Event()
    stop.set()
    send = sender(executor, [(Handle("first"), None), (Handle("second"), 0.3)])
    assert move._accepted_goal(executor, send, wait=60.0, stop=stop) is None
    assert len(executor.sent) == 1


def test_a_result_request_is_sent_again_until_answered(executor) -> None:
    send = sender(executor, [("lost", None), ("lost", None), ("result", 1.0)])
    answered = move._answer(executor, send, wait=60.0)
    assert answered is not None and answered.result() == "result"
    assert len(executor.sent) == 3


def test_an_interrupted_wait_for_the_result_is_none(executor) -> None:
    send = sender(executor, [("lost", None), ("lost", None)])
    calls = []

    def interrupted() -> bool:
        calls.append(1)
        return len(calls) > 3

    assert move._answer(executor, send, wait=60.0, interrupted=interrupted) is None
    assert len(executor.sent) == 1
