"""The controller's MoveTo action over DDS, in lockstep.

* success end to end: ``ptos move`` (the CLI, in process) on a recorded ``ptos run --mode
  lockstep`` (processes); its settling time and overshoot equal ``ptos analyze`` of the
  recorded bag (the same samples, the same metric), its peak speed (of v_hat) the
  analysis' (of the simulator's true speed) within 2 %;
* the action's wiring with an action client on the probe, controller and simulator in
  process (:mod:`loop_harness`): feedback every 20 ms of sample time, preemption by a new
  goal and by a set-point on the topic, cancel (brake to rest, hold, then the next goal is
  taken), refusal while not active, the end of a goal at deactivation;
* Ctrl-C / SIGTERM to a ``ptos move`` process cancels its goal.

The goal's rules (the result's figures, timeout, a fault named, invalid goals) are the pure
``test_drive_move``'s. Waits are on events (goal responses, results, messages seen), each
bounded.
"""

from __future__ import annotations

import json
import math
import time

import pytest
from ros_probe import MANAGED_LOCKSTEP, PTOS_CONFIG, Probe, expect_answers

from ptos_servo.cli.main import main
from ptos_servo.core.params import PtosParams
from ptos_servo.drive.move import ERROR_CANCELED, ERROR_NONE, ERROR_PREEMPTED, FEEDBACK_PERIOD
from ptos_servo.drive.state import stopping_distance
from ptos_servo.processes import ptos_argv

pytestmark = pytest.mark.ros

#: what `ptos run --mode lockstep --plant double_integrator` starts, in process
LOCKSTEP_DI = ("mode:=lockstep", "plant:=double_integrator", "lockstep_subscribers:=1",
               "lockstep_recorders:=0")
WAIT = 60.0  # s: bound of each wait on the loop (a loaded machine runs lockstep slowly)
#: a goal that is still running when the test acts on it: 900 rad at 20 rad/s is 45 s of
#: simulated time, tens of seconds of wall time even when lockstep runs fast (a 40 rad goal
#: was over before its feedback reached a test process starved by make test-stress, and a
#: probe starved by four CPU hogs saw its third feedback only after a 400 rad goal's 20 s),
#: with a timeout [s] beyond that (the default 10 s would end it first)
FAR, FAR_TIMEOUT = 900.0, 120.0  # inside the soft limits (+-1000 rad)
#: the speed limit of test_every_path's running goals [rad/s]: 900 rad at 5 rad/s is 180 s
#: of sample time. At 20 rad/s a probe lagging under make test-stress acted on a goal only
#: after it was over (settled at 900 rad before its cancel), and a goal preempted late left
#: a return move so long that the double integrator passed max_speed (1001 rad/s: an
#: "impossible encoder jump" fault); the return from where a 5 rad/s goal got is short
V_SLOW, SLOW_TIMEOUT = 5.0, 400.0


def ptos(capsys, *words: str) -> tuple[int, str, str]:
    """``ptos WORDS`` in this process: (exit status, stdout, stderr)."""
    status = main(list(words))
    out, err = capsys.readouterr()
    return status, out, err


def test_ptos_move_settles_with_the_metrics_of_ptos_analyze(processes, tmp_path, capsys) -> None:
    bag = tmp_path / "bag"
    run = processes.start("run", ptos_argv("run", "--mode", "lockstep", "--log-dir", str(tmp_path / "logs"),
                                           "--plant", "pmsm", "--record", str(bag)))
    status, out, err = ptos(capsys, "move", "6.283", "--json", "--wait", str(WAIT))
    assert status == 0, out + err
    result = json.loads(out)
    assert result["status"] == "succeeded" and result["success"] and result["error_code"] == ERROR_NONE
    assert "rad/s" in err  # the progress line
    processes.stop(run)  # SIGINT: the recorder closes the bag

    status, out, err = ptos(capsys, "analyze", str(bag), "--json")
    assert status == 0, err
    moves = json.loads(out)["moves"]
    assert len(moves) == 1, moves
    assert moves[0]["target"] == 6.283
    # the same samples and metric; the time origin is subtracted in two places, so the
    # figures agree to rounding (1 ulp seen, depending on the sample the goal lands on)
    assert result["settling_time"] == pytest.approx(moves[0]["settling_time"], rel=1e-12, abs=1e-12)
    assert result["overshoot"] == pytest.approx(moves[0]["overshoot"], rel=1e-12, abs=1e-12)
    assert result["peak_speed"] == pytest.approx(moves[0]["peak_speed"], rel=0.02)
    assert abs(result["final_position"] - 6.283) <= 0.02 * 6.283
    assert 0.08 < result["settling_time"] < 0.2  # the paper's 0.128 s for 2 pi (Fig. 9)


class Mover:
    """An action client of /controller/move_to on the probe's node (bounded waits)."""

    def __init__(self, probe: Probe) -> None:
        from ptos_msgs.action import MoveTo
        from rclpy.action import ActionClient

        self.probe, self.MoveTo = probe, MoveTo
        self.client = ActionClient(probe.node, MoveTo, "/controller/move_to")
        probe.spin_until(lambda: self.client.server_is_ready(), WAIT, "the move_to server")
        self.feedback: dict[bytes, list] = {}

    def send(self, target: float, **fields: float):
        """Send a goal; its accepted handle (feedback kept per goal)."""
        goal = self.MoveTo.Goal(target=target, **fields)
        store: list = []

        def keep(message) -> None:
            store.append(message.feedback)

        sent = self.client.send_goal_async(goal, feedback_callback=keep)
        self.probe.spin_until(sent.done, WAIT, "the goal response")
        handle = sent.result()
        assert handle.accepted
        self.feedback[bytes(handle.goal_id.uuid)] = store
        handle.result_future = handle.get_result_async()
        return handle

    def close(self) -> None:
        """Destroy the client (``destroy_node`` leaves an action client alive, and with it
        the probe node's DDS endpoints, for the life of the process)."""
        self.client.destroy()

    def fed(self, handle) -> list:
        return self.feedback[bytes(handle.goal_id.uuid)]

    def result(self, handle):
        self.probe.spin_until(handle.result_future.done, WAIT, "the goal's result")
        return handle.result_future.result()


def at_rest(probe: Probe, target: float) -> None:
    """Until controller_state shows the axis holding ``target`` [rad] at rest."""
    def resting() -> bool:
        last = probe.states[-1][1]
        return (last.setpoint == target and abs(last.velocity_estimate) < 0.05
                and abs(last.position - target) < 0.01)

    probe.spin_until(resting, WAIT, f"the axis at rest at {target} rad")


def test_preemption_and_cancel_of_the_action(loop) -> None:
    from action_msgs.msg import GoalStatus

    loop.controller("use_sim_time:=true")
    loop.simulator(*LOCKSTEP_DI)
    probe = Probe(loop.context, topics=("controller_state",))  # the one it follows
    mover = None
    try:
        mover = Mover(probe)
        probe.spin_until(lambda: len(probe.states) > 0, WAIT, "the loop running")

        # a new goal preempts the running one; the new one settles
        slow = mover.send(FAR, v_max=V_SLOW, timeout=SLOW_TIMEOUT)
        probe.spin_until(lambda: len(mover.fed(slow)) >= 5, WAIT, "feedback of the first goal")
        elapsed = [f.elapsed for f in mover.fed(slow)]
        # every 20 ms of sample time; a client starved of CPU may miss some (the feedback
        # topic keeps the last few): the gaps are whole periods
        gaps = [(b - a) / FEEDBACK_PERIOD for a, b in zip(elapsed, elapsed[1:])]
        assert all(g > 0.5 and abs(g - round(g)) < 1e-4 for g in gaps), elapsed
        back = mover.send(0.0)
        first = mover.result(slow)
        assert first.status == GoalStatus.STATUS_ABORTED
        assert first.result.error_code == ERROR_PREEMPTED
        assert first.result.error_message == "preempted by a new goal"
        assert 0.0 < first.result.final_position < FAR
        assert abs(max(abs(f.velocity_estimate) for f in mover.fed(slow)) - V_SLOW) < 1.0  # its v_max
        second = mover.result(back)
        assert second.status == GoalStatus.STATUS_SUCCEEDED and second.result.success
        assert math.isfinite(second.result.settling_time)

        # a set-point on the topic preempts
        slow = mover.send(FAR, v_max=V_SLOW, timeout=SLOW_TIMEOUT)
        probe.spin_until(lambda: len(mover.fed(slow)) >= 3, WAIT, "feedback")
        probe.publish_setpoint(5.0)
        topic = mover.result(slow)
        assert topic.status == GoalStatus.STATUS_ABORTED
        assert topic.result.error_code == ERROR_PREEMPTED and "topic" in topic.result.error_message
        at_rest(probe, 5.0)

        # cancel: brake to rest and hold (enabled), then the next goal is taken
        slow = mover.send(FAR, v_max=V_SLOW, timeout=SLOW_TIMEOUT)
        probe.spin_until(lambda: any(f.velocity_estimate > 0.75 * V_SLOW for f in mover.fed(slow)),
                         WAIT, "the axis at speed")
        canceling = slow.cancel_goal_async()
        probe.spin_until(canceling.done, WAIT, "the cancel response")
        canceled = mover.result(slow)
        assert canceled.status == GoalStatus.STATUS_CANCELED
        assert canceled.result.error_code == ERROR_CANCELED
        probe.spin_until(lambda: probe.states[-1][1].setpoint != FAR, WAIT, "the halt target")
        halt = probe.states[-1][1].setpoint  # the stopping point: a little beyond where it was
        braking = stopping_distance(canceled.result.peak_speed, PtosParams.from_yaml(PTOS_CONFIG))
        assert 0.0 < halt - canceled.result.final_position <= braking + 1e-9, (halt, canceled.result)
        at_rest(probe, halt)
        assert probe.states[-1][1].mode == 3  # MODE_HOLD: enabled, holding
        again = mover.result(mover.send(halt - 3.0))
        assert again.status == GoalStatus.STATUS_SUCCEEDED
    finally:
        if mover is not None:
            mover.close()
        probe.close()


def test_the_result_codes_are_the_messages() -> None:
    from ptos_msgs.action import MoveTo

    from ptos_servo.drive import move

    for name in ("NONE", "PREEMPTED", "CANCELED", "FAULT", "TIMEOUT", "INVALID", "NOT_ENABLED"):
        assert getattr(MoveTo.Result, f"ERROR_{name}") == getattr(move, f"ERROR_{name}"), name


@pytest.mark.parametrize("args", [["nan"], ["1.0", "--v-max", "-1"], ["1.0", "--band", "-0.1"],
                                  ["1.0", "--timeout", "nan"], ["1.0", "--ns", "a b"]])
def test_ptos_move_bad_input_is_one_line_and_exit_2(args, capsys) -> None:
    status, _, err = ptos(capsys, "move", *args)
    assert status == 2 and err.startswith("ptos: error:"), err
    assert len(err.strip().splitlines()) == 1


def test_ptos_move_without_a_server_fails_with_1(capsys) -> None:
    status, _, err = ptos(capsys, "move", "1.0", "--ns", "/nobody", "--wait", "1")
    assert status == 1, err
    assert "no action server /nobody/controller/move_to" in err


@pytest.mark.parametrize("signame", ["SIGINT", "SIGTERM"])
def test_ctrl_c_cancels_the_goal_of_ptos_move(loop, processes, signame) -> None:
    """SIGINT (also when inherited ignored, as by a script's background job) or SIGTERM to
    a ``ptos move`` process: the goal is canceled (the axis halts), exit status 1."""
    import signal

    probe = loop.probe
    loop.controller("use_sim_time:=true")
    loop.simulator(*LOCKSTEP_DI)
    # a goal still running when the signal comes (FAR; a 40 rad lockstep move was over before
    # the signal reached ptos move); started with SIGINT ignored, as `cmd &` in a script
    # starts it (tools/stress.sh did: Python then installs no KeyboardInterrupt of its own)
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        move = processes.start("move", ptos_argv("move", str(FAR), "--v-max", "20", "--timeout",
                                                 str(FAR_TIMEOUT), "--wait", str(WAIT)), capture=True)
    finally:
        signal.signal(signal.SIGINT, previous)
    # the goal's start: its target in controller_state
    probe.spin_until(lambda: move.popen.poll() is not None
                     or any(m.setpoint == FAR for _, m in probe.states[-50:]), WAIT, "the goal's start")
    assert move.popen.poll() is None, move.popen.communicate()
    move.popen.send_signal(getattr(signal, signame))
    out, err = move.popen.communicate(timeout=WAIT)
    assert move.popen.returncode == 1, out + err
    assert "canceled" in out, out


def test_goals_need_an_active_controller_and_end_when_it_deactivates(loop) -> None:
    """Lifecycle and action together: a goal to an unconfigured or inactive controller is
    refused (ERROR_NOT_ENABLED, nothing moves); deactivating ends a running goal with the
    reason before the quick stop."""
    from action_msgs.msg import GoalStatus

    from ptos_servo.drive.move import ERROR_NOT_ENABLED

    loop.controller("use_sim_time:=true", "autostart:=false")
    loop.simulator("plant:=double_integrator", "motor_state_rate:=500.0", *MANAGED_LOCKSTEP)
    probe = loop.probe
    mover = Mover(probe)
    try:
        probe.spin_until(lambda: len(probe.states) > 20 and len(probe.motor) > 20, WAIT,
                         "controller_state and motor_state while unconfigured")
        for transition in (None, "configure"):
            if transition is not None:
                assert probe.change_state(transition)
            refused = mover.result(mover.send(1.0))
            assert refused.status == GoalStatus.STATUS_ABORTED
            assert refused.result.error_code == ERROR_NOT_ENABLED
            assert "not active" in refused.result.error_message
        assert probe.commands == [] and {m.iq_ref for _, m in probe.motor} == {0.0}

        assert probe.change_state("activate")
        expect_answers(probe)
        probe.wait_holding(len(probe.states))
        slow = mover.send(FAR, v_max=20.0, timeout=FAR_TIMEOUT)
        probe.spin_until(lambda: len(mover.fed(slow)) >= 3, WAIT, "feedback")
        assert probe.change_state("deactivate")
        ended = mover.result(slow)
        assert ended.status == GoalStatus.STATUS_ABORTED
        assert ended.result.error_code == ERROR_PREEMPTED
        assert "deactivated" in ended.result.error_message
    finally:
        mover.close()


def test_a_destroyed_controller_leaves_no_action_endpoints(loop, ros_context) -> None:
    """``destroy_node`` takes the action server with it (rclpy's own leaves waitables alive,
    and a process that goes on, as one running nodes in process, would keep advertising
    ~/move_to): a participant that saw the action's topics sees them go (bounded wait)."""
    import rclpy

    watcher = rclpy.create_node("action_watcher", context=ros_context)  # another participant
    try:
        def action_topics() -> list[str]:
            return [t for t, _ in watcher.get_topic_names_and_types() if "/move_to/" in t]

        def wait(condition, what: str) -> None:
            deadline = time.monotonic() + WAIT
            while not condition():
                assert time.monotonic() < deadline, f"{what} within {WAIT} s: {action_topics()}"
                time.sleep(0.05)  # the graph cache fills from DDS discovery: polled

        controller = loop.controller()
        wait(lambda: len(action_topics()) >= 2, "the action's feedback and status topics")
        controller.close()
        wait(lambda: not action_topics(), "the action's topics gone")
    finally:
        watcher.destroy_node()
