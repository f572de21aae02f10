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
from ptos_servo.errors import UserError
from ptos_servo.nodes import lifecycle_client, runtime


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
    monkeypatch.setattr(runtime, "time", clock)
    monkeypatch.setattr(lifecycle_client, "time", clock)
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
    answered = runtime.answered(executor, send, wait=60.0)
    assert answered is not None and answered.result() == "result"
    assert len(executor.sent) == 3


def test_an_interrupted_wait_for_the_result_is_none(executor) -> None:
    send = sender(executor, [("lost", None), ("lost", None)])
    calls = []

    def interrupted() -> bool:
        calls.append(1)
        return len(calls) > 3

    assert runtime.answered(executor, send, wait=60.0, interrupted=interrupted) is None
    assert len(executor.sent) == 1


# --- the lifecycle client -------------------------------------------------------------------
class Service:
    """A service client stand-in: ``answer(request)`` gives (response, delay [s] or None)."""

    def __init__(self, clock: Clock, name: str, answer) -> None:
        self.clock, self.srv_name, self.answer, self.requests = clock, name, answer, 0

    def service_is_ready(self) -> bool:
        return True

    def call_async(self, request) -> Answer:
        self.requests += 1
        response, delay = self.answer(request)
        return Answer(response, delay, self.clock, self.clock.now)


class ManagedNode:
    """A managed node's lifecycle services, its state a label; ``change`` scripts the
    change_state calls: (made: whether the transition is made, delay of the response)."""

    def __init__(self, clock: Clock, state: str, change: list[tuple[bool, float | None]]) -> None:
        from lifecycle_msgs.srv import ChangeState, GetState

        self.clock, self.state, self.script = clock, state, list(change)

        def change_state(request):
            made, delay = self.script.pop(0)
            if made:
                self.state = lifecycle_client.DESTINATIONS[request.transition.label]
            return ChangeState.Response(success=made), delay

        def get_state(_request):
            from lifecycle_msgs.msg import State

            return GetState.Response(current_state=State(label=self.state)), 0.2

        self.services = {"change_state": change_state, "get_state": get_state,
                         "get_available_transitions": lambda _r: (None, None)}

    def create_client(self, _kind, name: str) -> Service:
        return Service(self.clock, name, self.services[name.rsplit("/", 1)[1]])


def lifecycle(executor: Executor, state: str, change: list[tuple[bool, float | None]]):
    node = ManagedNode(executor.clock, state, change)
    client = lifecycle_client.LifecycleClient("/controller", 60.0, node=node, executor=executor)
    return node, client


def test_a_change_whose_response_was_lost_is_found_in_the_state(executor) -> None:
    node, client = lifecycle(executor, "inactive", [(True, None)])
    assert client.change("activate")
    assert node.state == "active" and client._change.requests == 1


def test_a_change_request_lost_is_sent_again(executor) -> None:
    node, client = lifecycle(executor, "inactive", [(False, None), (True, 0.3)])
    assert client.change("activate")
    assert node.state == "active" and client._change.requests == 2


def test_a_repeat_refused_because_the_first_was_taken_late_counts_as_made(executor) -> None:
    node, client = lifecycle(executor, "inactive", [(False, None), (False, 0.3)])
    # the first request is taken only after the state was asked (the node was busy)
    client._get.answer = _late_activation(node, client._get.answer)
    assert client.change("activate")
    assert client._change.requests == 2


def _late_activation(node: ManagedNode, get_state):
    asked = []

    def answer(request):
        if asked:
            node.state = "active"
        asked.append(1)
        return get_state(request)

    return answer


def test_a_refused_change_is_false(executor) -> None:
    node, client = lifecycle(executor, "unconfigured", [(False, 0.1)])
    assert not client.change("activate")
    assert node.state == "unconfigured" and client._change.requests == 1


def test_no_response_at_all_is_a_clear_error(executor) -> None:
    _node, client = lifecycle(executor, "inactive", [(False, None)] * 20)
    with pytest.raises(UserError, match="no response within 60.0 s"):
        client.change("activate")


def test_get_state_is_sent_again_when_its_response_is_lost(executor) -> None:
    node, client = lifecycle(executor, "active", [])
    answers = iter([None, 0.2])
    get_state = client._get.answer
    client._get.answer = lambda r: (get_state(r)[0], next(answers))
    assert client.state() == "active" and client._get.requests == 2


def test_a_change_found_made_only_at_the_deadline_counts_as_made(executor) -> None:
    """Every response lost and the state still the old one at each resend, the destination
    reached by the end: the change was made (the state is asked once more at the deadline)."""
    node, client = lifecycle(executor, "inactive", [(False, None)] * 20)
    get_state, asked = client._get.answer, []

    def answer(request):
        asked.append(1)
        if executor.clock.now >= 59.0:
            node.state = "active"
        return get_state(request)

    client._get.answer = answer
    assert client.change("activate")
    assert client._change.requests == 12 and len(asked) == 12  # at 0, 5, ... 55 s; then asked
