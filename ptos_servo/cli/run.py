"""``ptos run``: simulator + controller (+ set-point driver, + recorder) as separate processes.

    ptos run                                          realtime PMSM loop until Ctrl-C
    ptos run --mode lockstep --setpoints "--square 6.283 --period 1 --cycles 3"
    ptos run --plant double_integrator --duration 5 --record runs/square
    ptos run --replay-setpoints runs/square --record runs/square_again
    ptos run --axes 2 --mode lockstep --setpoints "1.0" --record runs/two

Each node runs in its own session (:class:`~ptos_servo.processes.ProcessGroup`); Ctrl-C or
SIGTERM stops every process started (SIGINT, then SIGTERM, then SIGKILL), as does the end
of the set-point schedule, ``--duration``, or any node exiting on its own.
Start order: recorder, controller, set-point driver, simulator -- in lockstep the
simulator starts the clock only once the controller is there, so the first set-point is
in place before the first sample. In realtime the set-point driver starts its schedule once
the controller answers encoder samples, and holds each target from when the controller
reports it in use (``ptos setpoint --wait-controller``): on a loaded machine the loop may
start seconds after the controller subscribed, and a stalled controller takes a set-point
late; a schedule on wall time alone could then go by without a move, or the run end inside
its last move. With ``--record`` it also waits until the recorder subscribes every topic.

Parameter files: without ``--config`` the paper's (config/ptos_paper.yaml,
config/pmsm_60cb020c.yaml) and, when the plant is the PMSM (the default), the controller's
model of that drive, config/ptos_pmsm_drive.yaml (current-loop lag tau_i, current deficit
kappa_i, encoder resolution: with them the speed stage keeps every v_max on the PMSM);
the double integrator is the paper's model and gets the paper's controller alone. With
``--config`` the files given and nothing else.

``--managed`` starts the controller unconfigured (``autostart:=false``) and drives its
lifecycle itself: right after starting it, ``configure`` then ``activate`` through the
controller's lifecycle services (each transition reported on the console), before the
set-point driver and the simulator start, so no set-point finds it inactive; a failed
transition ends the run (status 1). Stopping stays the signal's: SIGINT makes the
controller brake to rest under control, then 0 A (its lifecycle shutdown).

``--axes N`` starts N such loops in the namespaces /axis1 ... /axisN (one recorder for all;
``--setpoints`` once for every axis or once per axis; in lockstep each axis on its own
``<ns>/clock``): :mod:`ptos_servo.cli.axes`.

``--replay-setpoints BAG`` drives the loop (realtime) with a recorded run's set-points (and
``--replay-topics load_torque``) instead: ``ptos replay`` republishes them with their
recorded timing from the first one on, once the controller, the simulator and the recorder
are subscribed and the controller answers encoder samples, and lasts as long as the
recorded run; the run ends with it.
"""

from __future__ import annotations

import argparse
import shlex
import signal
import time
from pathlib import Path

from ptos_servo.cli.arguments import PLANT_CHOICES, plant_argument
from ptos_servo.errors import UserError
from ptos_servo.workspace import default_configs

#: Topics a run records with ``--record``.
RECORD_TOPICS = ("setpoint", "encoder", "iq_command", "controller_state", "motor_state")
#: Topics ``--replay-topics`` can replay into the loop: inputs, not signals the loop makes.
REPLAY_TOPICS = ("setpoint", "load_torque")
#: Processes whose end (status 0) ends the run.
DRIVERS = ("setpoint", "replay")
#: Topics the loop itself publishes (the controller and the simulator), and per topic its
#: subscribers in the loop besides a recorder (the controller reads setpoint and encoder,
#: the simulator iq_command and load_torque).
LOOP_TOPICS = ("encoder", "iq_command", "controller_state", "motor_state")
LOOP_READERS = {"setpoint": 1, "encoder": 1, "iq_command": 1, "controller_state": 0,
                "motor_state": 0, "load_torque": 1}


def register(subparsers) -> None:
    parser = subparsers.add_parser("run", help="run simulator + controller (+ set-points) together",
                                   description=__doc__,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", action="append", type=Path, metavar="FILE",
                        help="ROS 2 parameter file for both nodes (repeatable; given: these "
                             "files only. Default: config/ptos_paper.yaml and "
                             "config/pmsm_60cb020c.yaml, and with --plant pmsm the "
                             "controller's drive model config/ptos_pmsm_drive.yaml)")
    parser.add_argument("--mode", choices=("realtime", "lockstep"), default="realtime")
    parser.add_argument("--plant", type=plant_argument, choices=PLANT_CHOICES, default="pmsm",
                        help="simulated plant (double-integrator is accepted too)")
    parser.add_argument("--setpoints", metavar="ARGS", action="append",
                        help='arguments of "ptos setpoint", e.g. "--sequence 0 3.14 0 --hold 0.5"; '
                             "the run ends after the schedule. With --axes N: once (every axis) "
                             "or N times (axis 1, 2, ... in order)")
    parser.add_argument("--axes", type=int, metavar="N",
                        help="N namespaced loops /axis1 ... /axisN, each with its own controller, "
                             "simulator (and set-point driver); one recorder for all. Lockstep: "
                             "each axis has its own clock, <ns>/clock (see cli/axes.py)")
    parser.add_argument("--replay-setpoints", type=Path, metavar="BAG",
                        help="realtime: replay BAG's set-points (and --replay-topics) into the "
                             "loop with their recorded timing; the run ends with the replay")
    parser.add_argument("--replay-topics", nargs="+", choices=REPLAY_TOPICS,
                        default=["setpoint"], metavar="TOPIC",
                        help="topics --replay-setpoints replays: setpoint, load_torque "
                             "(default: setpoint)")
    parser.add_argument("--duration", type=float, help="stop after this many seconds of wall time")
    parser.add_argument("--record", type=Path, metavar="OUT",
                        help="record the run's topics with `ptos record OUT` (needs the record command)")
    parser.add_argument("--log-dir", type=Path, help="write each process's output to DIR/<name>.log")
    parser.add_argument("--managed", action="store_true",
                        help="start the controller unconfigured and drive its lifecycle "
                             "(configure, activate; reported) before the other nodes start")
    parser.set_defaults(handler=run)


def commands(args: argparse.Namespace) -> list[tuple[str, list[str]]]:
    """(name, ptos arguments) of every process, in start order. With ``--axes`` the names
    are ``axisK.<role>`` (``axis2.controller``; :mod:`ptos_servo.cli.axes`)."""
    configs = args.config or default_configs(args.plant)
    missing = [str(path) for path in configs if not Path(path).is_file()]
    if missing:
        raise UserError(f"no such parameter file: {', '.join(missing)}")
    from ptos_servo.cli.nodecommand import check_parameter_files

    check_parameter_files(configs)  # malformed YAML: one line before any process starts
    files = [word for path in configs for word in ("--config", str(path))]
    if args.record is not None and args.record.exists():
        raise UserError(f"--record {args.record}: exists already (a bag is never overwritten)")
    if args.axes is not None:
        from ptos_servo.cli.axes import axes_commands

        return axes_commands(args, files)
    setpoints = args.setpoints or []
    if len(setpoints) > 1:
        raise UserError("--setpoints: once (more than once only with --axes N: one per axis)")
    replay = args.replay_setpoints is not None
    out: list[tuple[str, list[str]]] = []
    if args.record is not None:
        extra_topics = [t for t in args.replay_topics if replay and t not in RECORD_TOPICS]
        out.append(("recorder", ["record", str(args.record), "--topics", *RECORD_TOPICS,
                                 *extra_topics]))
    return out + loop_commands(args, files, setpoints[0] if setpoints else None,
                               recording=args.record is not None)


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
    simulator = ["simulator", *files, "--ros-args", "-p", f"mode:={args.mode}",
                 "-p", f"plant:={args.plant}"]
    if setpoints:
        words = shlex.split(setpoints)
        # the controller and the recorder; the schedule on the controller's progress
        extra = ["--subscribers", str(1 + recording), "--wait-controller"]
        if recording:
            extra += ["--wait-subscribers", *(f"{t}={n}" for t, n in recorder_counts().items())]
        if lockstep:  # every set-point at its exact simulated instant, the run ends with them
            schedule = setpoint_schedule(words)
            extra = ["--use-sim-time", "--subscribers", str(2 + recording)]
            spacing = f"setpoint_period:={schedule_spacing(schedule)!r}"
            controller += ["-p", spacing]  # the controller's sample waits for it too
            simulator += ["-p", spacing, "-p", f"stop_time:={schedule.end!r}"]
        out.append(("setpoint", ["setpoint", *words, *extra]))
    if lockstep:
        simulator += ["-p", f"lockstep_subscribers:={1 + recording}",
                      "-p", f"lockstep_recorders:={int(recording)}"]
    out.append(("simulator", simulator))
    if replay:
        out.append(("replay", replay_command(args.replay_setpoints, args.replay_topics,
                                             recording)))
    return out


def recorder_counts() -> dict[str, int]:
    """Subscribers of each topic the loop publishes once the recorder records it too: its
    loop readers and the recorder. A realtime driver waits for them before its first
    set-point, as the recorder subscribes a topic only once it discovers a publisher (under
    load that can be seconds after the loop and the set-points start: a bag without the
    run's first move)."""
    return {t: LOOP_READERS[t] + 1 for t in LOOP_TOPICS}


def replay_command(bag: Path, topics: list[str], recording: bool) -> list[str]:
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
        subscribers |= recorder_counts()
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


def role(name: str) -> str:
    """A process's role: its name without its axis (``axis2.controller`` -> ``controller``)."""
    return name.rsplit(".", 1)[-1]


#: How long a run's nodes go on after its last set-point [s], for the last samples to reach
#: the recorder.
END_GRACE = 0.2
#: The same for a recorded run [s]: a reliable reader hands samples over in order, so a
#: recorder that lost one (it stalled until its shared-memory port of 512 messages
#: overflowed) holds every later one back until the writer sends it again, after the
#: writer's next heartbeat (Fast DDS: every 3 s); a writer that ends before then takes the
#: rest with it (on CI a two-axis lockstep bag kept 133 of one axis's 401 controller_state,
#: its controller stopped 2.3 s after the loss). One heartbeat period and a margin.
RECORDER_GRACE = 3.5


def wait_for_end(group, children: dict, duration: float | None,
                 grace: float = END_GRACE) -> int:
    """Watch the run's processes (not the motor's safety: that is :mod:`ptos_servo.supervision`)
    until every set-point driver (or replay) has finished (then ``grace`` [s] more),
    ``duration`` [s] has passed, or a node exited on its own; return the run's exit status."""
    deadline = None if duration is None else time.monotonic() + duration
    drivers = [child for name, child in children.items() if role(name) in DRIVERS]
    while deadline is None or time.monotonic() < deadline:
        ended = [c for c in group.children if not c.running]
        done = [c for c in ended if c in drivers and c.popen.returncode == 0]
        if ended and done == ended:
            if drivers and len(done) == len(drivers):
                time.sleep(grace)  # let the last samples reach the recorder
                return 0
        elif ended:
            for child in ended:
                if child not in done:
                    print(f"ptos run: {child.name} exited with status {child.popen.returncode}")
            return 1
        time.sleep(0.05)
    return 0


#: The transitions ``--managed`` drives, in order, and the longest wait for each [s].
BRING_UP = ("configure", "activate")
TRANSITION_TIMEOUT = 60.0


def controller_node(name: str) -> str:
    """The node name of the controller process ``name`` (``axis2.controller`` ->
    ``/axis2/controller``, ``controller`` -> ``/controller``)."""
    axis, _, _ = name.rpartition(".")
    return f"/{axis}/controller" if axis else "/controller"


def bring_up(controller, node: str = "/controller") -> bool:
    """``--managed``: configure and activate the controller ``node`` just started (each
    transition reported on the console); False when one failed or the controller exited."""
    from ptos_servo.nodes.lifecycle_client import drive

    ok = drive(node, BRING_UP, lambda line: print(f"ptos run: {line}", flush=True),
               TRANSITION_TIMEOUT)
    if not ok or not controller.running:
        print("ptos run: the controller did not come up; stopping", flush=True)
        return False
    return True


def run(args: argparse.Namespace) -> int:
    from ptos_servo.processes import ProcessGroup, ptos_argv

    plan = commands(args)

    def terminate(_signum: int, _frame: object) -> None:
        raise KeyboardInterrupt

    # SIGINT explicitly too: a process started in the background of a script inherits it
    # ignored (POSIX), and Python then installs no KeyboardInterrupt handler of its own
    previous = {sig: signal.signal(sig, terminate) for sig in (signal.SIGINT, signal.SIGTERM)}
    status = 0
    try:
        with ProcessGroup(log_dir=args.log_dir) as group:
            children = {}
            try:
                for name, argv in plan:
                    children[name] = group.start(name, ptos_argv(*argv))
                    if (role(name) == "controller" and args.managed
                            and not bring_up(children[name], controller_node(name))):
                        return 1
                status = wait_for_end(group, children, args.duration,
                                      RECORDER_GRACE if args.record is not None else END_GRACE)
            finally:
                # inputs first, then the controller (its last command, 0 A, reaches the
                # motor), then the simulator; the recorder last: it sees the whole shutdown
                for stopping in (*DRIVERS, "controller", "simulator", "recorder"):
                    for name, child in children.items():
                        if role(name) == stopping:
                            group.stop(child)
    except KeyboardInterrupt:
        status = 130
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return status
