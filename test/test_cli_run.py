"""``ptos run``: the whole loop as separate processes, ended by its schedule or by Ctrl-C,
leaving no process behind; ``ptos setpoint`` argument checks."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.ros

PTOS = [sys.executable, "-m", "ptos_servo.cli.main"]


def children_of(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-eo", "pid,ppid,pgid,args"], capture_output=True, text=True).stdout
    rows = [line.split(None, 3) for line in out.splitlines()[1:]]
    return [int(r[0]) for r in rows if int(r[1]) == pid]


def _recorded(bag) -> dict[str, list[bytes]]:
    from ptos_servo.bag.reader import BagReader

    out: dict[str, list[bytes]] = {}
    for message in BagReader(bag).messages():
        out.setdefault(message.topic, []).append(message.data)
    return out


def test_lockstep_runs_record_identical_bags(tmp_path) -> None:
    """Two lockstep runs of a set-point sequence give byte-identical messages on every topic:
    each set-point takes effect at its simulated instant, and the run ends at the schedule's.
    The second is ``--managed``: ``ptos run`` configures and activates the controller itself
    (reported) before the other nodes start, and the loop is then exactly the autostarted one."""
    bags = []
    for name, extra in (("first", []), ("second", ["--managed"])):
        bag = tmp_path / name
        result = subprocess.run(
            [*PTOS, "run", *extra, "--mode", "lockstep", "--plant", "pmsm", "--record", str(bag),
             "--setpoints", "--sequence 0 3.1416 -3.1416 --hold 0.25",
             "--log-dir", str(tmp_path / f"{name}_logs")],
            capture_output=True, text=True, timeout=120)
        assert result.returncode == 0, result.stdout + result.stderr
        if extra:
            assert "ptos run: /controller: configure: unconfigured -> inactive" in result.stdout
            assert "ptos run: /controller: activate: inactive -> active" in result.stdout
        bags.append(_recorded(bag))
    first, second = bags
    controller = (tmp_path / "first_logs" / "controller.log").read_text()
    assert "target 3.1416 rad" in controller and "target -3.1416 rad" in controller
    assert "last command 0 A" in controller  # stopped with SIGINT, clean shutdown
    assert "lockstep: controller found" in (tmp_path / "first_logs" / "simulator.log").read_text()
    assert sorted(first) == ["/controller_state", "/encoder", "/iq_command", "/motor_state", "/setpoint"]
    assert len(first["/encoder"]) == round(3 * 0.25 / 0.002)  # stop_time = end of the schedule
    assert len(first["/setpoint"]) == 3
    # the recorder was subscribed before t = 0 (lockstep_recorders): every sample's answer
    for topic in ("/iq_command", "/controller_state"):
        assert len(first[topic]) >= len(first["/encoder"]), topic
    for topic in first:
        assert first[topic] == second[topic], topic


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@pytest.mark.realtime
@pytest.mark.parametrize("inherited", ["default", "ignored"])
def test_ctrl_c_stops_every_process(tmp_path, inherited) -> None:
    """SIGINT ends `ptos run` and every node it started, also when the launcher inherited
    SIGINT ignored (a job started in the background of a script: tools/stress.sh's tests)."""
    run = subprocess.Popen([*PTOS, "run", "--log-dir", str(tmp_path)], start_new_session=True,
                           preexec_fn=_ignore_sigint if inherited == "ignored" else None)
    try:
        deadline = time.monotonic() + 60
        while len(children_of(run.pid)) < 2:
            assert time.monotonic() < deadline and run.poll() is None, "nodes did not start"
            time.sleep(0.2)
        started = children_of(run.pid)
        time.sleep(1.0)
        os.kill(run.pid, signal.SIGINT)
        assert run.wait(timeout=30) == 130
        for pid in started:
            assert not os.path.exists(f"/proc/{pid}") or open(f"/proc/{pid}/stat").read().split()[2] == "Z"
    finally:
        if run.poll() is None:
            os.killpg(run.pid, signal.SIGKILL)


@pytest.mark.parametrize("args", [["setpoint", "nan"], ["setpoint", "--square", "1", "--cycles", "0"],
                                  ["run", "--record", "{existing}"],
                                  ["run", "--config", "{missing}"]])
def test_user_errors_are_one_line(args, tmp_path, capsys, monkeypatch) -> None:
    """Refused before any node starts (nothing runs, nothing is overwritten); in process."""
    from ptos_servo.cli.main import main

    (tmp_path / "existing").mkdir()
    monkeypatch.chdir(tmp_path)
    args = [a.format(existing=tmp_path / "existing", missing=tmp_path / "missing.yaml") for a in args]
    status = main(args)
    err = capsys.readouterr().err
    assert status == 2 and err.startswith("ptos: error:") and len(err.strip().splitlines()) == 1, err
    assert [p.name for p in tmp_path.iterdir()] == ["existing"] and not any((tmp_path / "existing").iterdir())


@pytest.mark.parametrize("spelling", ["double_integrator", "double-integrator"])
def test_plant_spellings_give_the_canonical_parameter(spelling) -> None:
    from ptos_servo.cli import run
    from ptos_servo.cli.main import build_parser

    args = build_parser().parse_args(["run", "--plant", spelling, "--mode", "lockstep"])
    simulator = dict(run.commands(args))["simulator"]
    assert "plant:=double_integrator" in simulator
    assert "lockstep_recorders:=0" in simulator


def test_a_recorded_lockstep_run_waits_for_the_recorder(tmp_path) -> None:
    from ptos_servo.cli import run
    from ptos_servo.cli.main import build_parser

    args = build_parser().parse_args(["run", "--mode", "lockstep", "--record", str(tmp_path / "b")])
    simulator = dict(run.commands(args))["simulator"]
    assert {"lockstep_subscribers:=2", "lockstep_recorders:=1"} <= set(simulator)


def _plan(*words: str) -> dict[str, list[str]]:
    from ptos_servo.cli import run
    from ptos_servo.cli.main import build_parser

    return dict(run.commands(build_parser().parse_args(["run", *words])))


def test_a_recorded_lockstep_run_ends_when_the_recorder_holds_its_samples(tmp_path) -> None:
    """The known end: 0.75 s at T = 2 ms is 375 samples, a MotorState every 5th, 3 set-points;
    no node waits for acknowledgements beyond its default (the recorder reports)."""
    plan = _plan("--mode", "lockstep", "--record", str(tmp_path / "b"),
                 "--setpoints", "--sequence 0 1 2 --hold 0.25")
    recorder = plan["recorder"]
    assert recorder[recorder.index("--expect") + 1:] == [
        "encoder=375", "iq_command=375", "controller_state=375", "motor_state=75", "setpoint=3"]
    assert not any("last_words_timeout" in w for w in plan["controller"] + plan["simulator"])
    assert plan["setpoint"][-2:] == ["--ack-timeout", "0.0"]


def test_a_recorded_realtime_run_ends_when_the_writers_are_acknowledged(tmp_path) -> None:
    from ptos_servo.cli.loop import LAST_WORDS_TIMEOUT

    plan = _plan("--record", str(tmp_path / "b"), "--setpoints", "--sequence 0 1 --hold 0.5")
    assert "--expect" not in plan["recorder"]
    for node in ("controller", "simulator"):
        assert f"last_words_timeout:={LAST_WORDS_TIMEOUT!r}" in plan[node]
    assert plan["setpoint"][-2:] == ["--ack-timeout", repr(LAST_WORDS_TIMEOUT)]
    canopen = _plan("--plant", "canopen", "--record", str(tmp_path / "c"),
                    "--setpoints", "--sequence 0 1 --hold 0.5")
    for node in ("controller", "canopen"):  # the CANopen master stands where the simulator does
        assert f"last_words_timeout:={LAST_WORDS_TIMEOUT!r}" in canopen[node]
    # the master first, brought up by ptos run: its drives enabled before the controller holds
    assert list(canopen) == ["recorder", "canopen", "controller", "setpoint"]
    assert "autostart:=false" in canopen["canopen"]
    unrecorded = _plan("--setpoints", "--sequence 0 1 --hold 0.5")
    assert not any("last_words_timeout" in w for w in unrecorded["controller"])
    assert unrecorded["setpoint"][-2:] == ["--ack-timeout", "0.0"]
