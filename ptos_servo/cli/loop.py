"""The processes of one loop of ``ptos run``: controller, set-point driver, simulator (or the
CANopen master with its emulated drive, ``--plant canopen``), replay.

:func:`loop_commands` builds the ``ptos`` arguments of each (start order) from the run's
options; :mod:`ptos_servo.cli.run` starts them (one loop) and :mod:`ptos_servo.cli.axes`
starts one per namespace. The topics a recorder records and the subscriptions the drivers
wait for before their first set-point (:func:`recorder_counts`) are defined here.
"""

from __future__ import annotations

import argparse
import os
import shlex
from pathlib import Path

from ptos_servo.errors import UserError

#: Topics a run records with ``--record``.
RECORD_TOPICS = ("setpoint", "encoder", "iq_command", "controller_state", "motor_state")
#: Topics ``--replay-topics`` can replay into the loop: inputs, not signals the loop makes.
REPLAY_TOPICS = ("setpoint", "load_torque")
#: Topics the loop itself publishes (the controller and the simulator), and per topic its
#: subscribers in the loop besides a recorder (the controller reads setpoint and encoder,
#: the simulator iq_command and load_torque).
LOOP_TOPICS = ("encoder", "iq_command", "controller_state", "motor_state")
LOOP_READERS = {"setpoint": 1, "encoder": 1, "iq_command": 1, "controller_state": 0,
                "motor_state": 0, "load_torque": 1, "drive_states": 0}
#: How long the last words of the controller and of the simulator (or the CANopen master)
#: wait for every subscriber's acknowledgement in a recorded run whose end is not known
#: beforehand (realtime) [s]: a reader acknowledges at the writer's heartbeat (Fast DDS:
#: every 3 s) and asks there for what it lost; after a stall a recorder catching up may
#: take a second heartbeat (5.8 s seen here once after a 2000-sample burst).
LAST_WORDS_TIMEOUT = 8.0
#: The plant of ``--plant canopen``: the CANopen master node with an emulated CiA 402 drive
#: around the PMSM, in its process on python-can's virtual bus (config/canopen.yaml); it
#: publishes the drives' states (``drive_states``) where the simulator publishes motor_state.
CANOPEN = "canopen"


def plant_topics(topics: tuple[str, ...], plant: str) -> tuple[str, ...]:
    """``topics`` of the loop with ``plant``: drive_states for motor_state with CANopen."""
    if plant != CANOPEN:
        return topics
    return tuple("drive_states" if t == "motor_state" else t for t in topics)


def loop_commands(args: argparse.Namespace, files: list[str], setpoints: str | None,
                  recording: bool) -> list[tuple[str, list[str]]]:
    """(role, ptos arguments) of one loop: controller, set-point driver (``setpoints``, the
    words of ``ptos setpoint``), simulator, replay; ``recording``: a recorder records it
    (the drivers and the lockstep simulator wait for its subscriptions)."""
    lockstep = args.mode == "lockstep"
    replay = args.replay_setpoints is not None
    if replay and (lockstep or setpoints):
        raise UserError("--replay-setpoints: realtime only (recorded timing is wall time), "
                        "and not with --setpoints")
    out: list[tuple[str, list[str]]] = []
    controller = ["controller", *files, "--ros-args", "-p",
                  f"use_sim_time:={'true' if lockstep else 'false'}"]
    if getattr(args, "managed", False):
        controller += ["-p", "autostart:=false"]
    out.append(("controller", controller))
    canopen = args.plant == CANOPEN
    if canopen and lockstep:
        raise UserError("--plant canopen: realtime only (the bus's SYNC is the clock)")
    simulator = ["simulator", *files, "--ros-args", "-p", f"mode:={args.mode}",
                 "-p", f"plant:={args.plant}"]
    if canopen:  # a virtual bus of this run's own; brought up by ptos run before the controller
        simulator = ["canopen", *files, "--ros-args", "-p", f"can_channel:=ptos-run-{os.getpid()}",
                     "-p", "autostart:=false"]
    if setpoints:
        words = shlex.split(setpoints)
        # the controller confirms each target in use; a recorder's acknowledgement is waited
        # for in a recorded realtime run (a lockstep run's recorder reports its samples)
        ack = LAST_WORDS_TIMEOUT if recording and not lockstep else 0.0
        # the controller and the recorder; the schedule on the controller's progress
        extra = ["--subscribers", str(1 + recording), "--wait-controller"]
        if recording:
            extra += ["--wait-subscribers",
                      *(f"{t}={n}" for t, n in recorder_counts(args.plant).items())]
        if lockstep:  # every set-point at its exact simulated instant, the run ends with them
            schedule = setpoint_schedule(words)
            extra = ["--use-sim-time", "--subscribers", str(2 + recording)]
            spacing = f"setpoint_period:={schedule_spacing(schedule)!r}"
            controller += ["-p", spacing]  # the controller's sample waits for it too
            simulator += ["-p", spacing, "-p", f"stop_time:={schedule.end!r}"]
        out.append(("setpoint", ["setpoint", *words, *extra, "--ack-timeout", repr(ack)]))
    if recording and not (lockstep and setpoints):
        # no known end: the writers' last words wait for the recorder's acknowledgement
        for node in (controller, simulator):  # the simulator or the CANopen master
            node += ["-p", f"last_words_timeout:={LAST_WORDS_TIMEOUT!r}"]
    if lockstep:
        simulator += ["-p", f"lockstep_subscribers:={1 + recording}",
                      "-p", f"lockstep_recorders:={int(recording)}"]
    if canopen:  # first: its drives OPERATION ENABLED, samples steady, before the controller
        out.insert(0, (CANOPEN, simulator))
    else:
        out.append(("simulator", simulator))
    if replay:
        out.append(("replay", replay_command(args.replay_setpoints, args.replay_topics,
                                             recording, args.plant)))
    return out


def recorder_counts(plant: str = "pmsm") -> dict[str, int]:
    """Subscribers of each topic the loop publishes once the recorder records it too: its
    loop readers and the recorder. A realtime driver waits for them before its first
    set-point, as the recorder subscribes a topic only once it discovers a publisher (under
    load that can be seconds after the loop and the set-points start: a bag without the
    run's first move)."""
    return {t: LOOP_READERS[t] + 1 for t in plant_topics(LOOP_TOPICS, plant)}


def replay_command(bag: Path, topics: list[str], recording: bool, plant: str = "pmsm") -> list[str]:
    """``ptos replay`` arguments that drive the live loop with ``topics`` of ``bag``.

    Playback starts at the first replayed message (the recorded run's start-up is skipped),
    once the controller (``setpoint``), the simulator (``load_torque``) and the recorder (every
    topic, :func:`recorder_counts`) are subscribed and the controller answers encoder samples
    (``--wait-controller``), and lasts until the bag's last message is due (``--to-end``).
    """
    import math

    from ptos_servo.bag.reader import BagReader

    reader = BagReader(bag)
    names = [f"/{t}" for t in topics]
    first = next(reader.messages(topics=names), None)
    if first is None:
        raise UserError(f"--replay-setpoints {bag}: no messages on {', '.join(names)}")
    offset = math.floor((first.log_time - reader.start_time) / 1e6) / 1e3  # [s], to the ms below
    subscribers = {t: 1 + (recording and t in topics) for t in REPLAY_TOPICS}
    if recording:
        subscribers |= recorder_counts(plant)
    return ["replay", str(bag), "--topics", *names, "--start-offset", repr(offset),
            "--delay", "0", "--to-end", "--wait-controller",
            "--wait-subscribers", *(f"{t}={n}" for t, n in subscribers.items())]


def setpoint_schedule(words: list[str]):
    """The :class:`~ptos_servo.setpoints.Schedule` that ``ptos setpoint WORDS`` would play."""
    from ptos_servo.cli import setpoint

    parser = argparse.ArgumentParser(prog="ptos run --setpoints", exit_on_error=False)
    setpoint.register(parser.add_subparsers())
    try:
        parsed = parser.parse_args(["setpoint", *words])
    except (argparse.ArgumentError, SystemExit) as exc:
        raise UserError(f"--setpoints {' '.join(words)!r}: not valid `ptos setpoint` arguments") from exc
    return setpoint.schedule_of(parsed)


def schedule_spacing(schedule) -> float:
    """The spacing [s] of a schedule's events (all at multiples of it from t = 0)."""
    times = [t for t, _ in schedule.events]
    spacing = times[1] - times[0] if len(times) > 1 else schedule.end
    if times[0] != 0.0 or any(abs(t / spacing - round(t / spacing)) > 1e-9 for t in times):
        raise UserError("--setpoints: lockstep needs set-points at multiples of one spacing from t = 0")
    return spacing


def recorded_counts(args: argparse.Namespace, files: list[str], setpoints: str | None) -> dict[str, int]:
    """The messages per topic a recorder holds once a lockstep loop driven by the set-points
    ``setpoints`` has ended (empty in realtime or without set-points: no known end). The
    loop publishes K samples (:meth:`~ptos_sim.stepping.LockstepSchedule.samples`, the
    simulator's ``period`` from the parameter files), a MotorState with every
    ``motor_state_every``-th, the controller answers each (iq_command, controller_state;
    its last words come after), and the driver publishes every event of its schedule."""
    if args.mode != "lockstep" or not setpoints:
        return {}
    from dataclasses import fields

    from ptos_servo.paramfile import load_parameter_file, merge_parameters, node_parameters
    from ptos_sim.stepping import LockstepSchedule, SimulatorSettings

    schedule = setpoint_schedule(shlex.split(setpoints))
    values: dict[str, object] = {}
    for path in files[1::2]:  # --config PATH pairs
        merge_parameters(values, node_parameters(load_parameter_file(path), "simulator") or {})
    names = {f.name for f in fields(SimulatorSettings)} - {"mode", "stop_time"}
    settings = SimulatorSettings(**{k: v for k, v in values.items() if k in names},  # type: ignore[arg-type]
                                 mode="lockstep", stop_time=schedule.end)
    samples = LockstepSchedule(settings).samples()
    return {"encoder": samples, "iq_command": samples, "controller_state": samples,
            "motor_state": -(-samples // settings.motor_state_every),
            "setpoint": len(schedule.events)}


def expect_words(counts: dict[str, int]) -> list[str]:
    """``ptos record`` arguments that report once the bag holds ``counts`` (none: none)."""
    return ["--expect", *(f"{topic}={n}" for topic, n in counts.items())] if counts else []
