"""``ptos run``: simulator + controller (+ set-point driver, + recorder) as separate processes.

    ptos run                                          realtime PMSM loop until Ctrl-C
    ptos run --mode lockstep --setpoints "--square 6.283 --period 1 --cycles 3"
    ptos run --plant double_integrator --duration 5 --record runs/square
    ptos run --replay-setpoints runs/square --record runs/square_again
    ptos run --axes 2 --mode lockstep --setpoints "1.0" --record runs/two

Each node runs in its own session (:class:`~ptos_servo.processes.ProcessGroup`); Ctrl-C or
SIGTERM stops every process started (SIGINT, then SIGTERM, then SIGKILL), as does the end
of the set-point schedule, ``--duration``, or any node exiting on its own.
Start order: recorder, controller, set-point driver, simulator (``--plant canopen``: the
CANopen master first, brought up by ``ptos run`` -- configure, activate, reported -- so its
drives are OPERATION ENABLED and its samples steady before the controller starts holding
them: the master's start-up is no gap the controller's encoder timeout sees) -- in lockstep the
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
import os
import select
import signal
import time
from pathlib import Path

from ptos_servo.cli.arguments import PLANT_CHOICES, plant_argument
from ptos_servo.cli.axes import axes_commands
from ptos_servo.cli.loop import (CANOPEN, LAST_WORDS_TIMEOUT, RECORD_TOPICS, REPLAY_TOPICS,
                                 expect_words, loop_commands, plant_topics, recorded_counts)
from ptos_servo.errors import UserError
from ptos_servo.workspace import default_configs

#: Processes whose end (status 0) ends the run.
DRIVERS = ("setpoint", "replay")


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
    parser.add_argument("--plant", type=plant_argument, choices=(*PLANT_CHOICES, CANOPEN),
                        default="pmsm",
                        help="simulated plant (double-integrator is accepted too); canopen: the "
                             "CANopen master with an emulated CiA 402 drive around the PMSM "
                             "(config/canopen.yaml; realtime)")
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
        if args.plant == CANOPEN:
            raise UserError("--plant canopen: one loop (several drives: node_ids on one master)")
        return axes_commands(args, files)
    setpoints = args.setpoints or []
    if len(setpoints) > 1:
        raise UserError("--setpoints: once (more than once only with --axes N: one per axis)")
    replay = args.replay_setpoints is not None
    out: list[tuple[str, list[str]]] = []
    if args.record is not None:
        topics = plant_topics(RECORD_TOPICS, args.plant)
        extra_topics = [t for t in args.replay_topics if replay and t not in topics]
        expect = recorded_counts(args, files, setpoints[0] if setpoints else None)
        out.append(("recorder", ["record", str(args.record), "--topics", *topics, *extra_topics,
                                 *expect_words(expect)]))
    return out + loop_commands(args, files, setpoints[0] if setpoints else None,
                               recording=args.record is not None)


def role(name: str) -> str:
    """A process's role: its name without its axis (``axis2.controller`` -> ``controller``)."""
    return name.rsplit(".", 1)[-1]


#: How long the end of a recorded lockstep run waits for the recorder to hold every sample
#: the loop published [s]. A reliable reader hands samples over in order, so a recorder that
#: lost one (it stalled until its shared-memory port of 512 messages overflowed) holds every
#: later one back until the writer sends it again, at the writer's next heartbeat (Fast DDS:
#: every 3 s); the writers live on until then. A bound, not a wait: the recorder reports at
#: once when nothing was lost.
RECORDED_TIMEOUT = 10.0


def recorder_holds_all(notify: int, timeout: float = RECORDED_TIMEOUT) -> bool:
    """Wait until the recorder reports on the pipe ``notify`` (read end) that the bag holds
    its expected messages (``ptos record --expect``), at most ``timeout`` [s]; False if it did
    not (it ended, or time ran out)."""
    ready, _, _ = select.select([notify], [], [], timeout)
    return bool(ready) and os.read(notify, 64).startswith(b"complete")


def wait_for_end(group, children: dict, duration: float | None, notify: int | None = None) -> int:
    """Watch the run's processes (not the motor's safety: that is :mod:`ptos_servo.supervision`)
    until every set-point driver (or replay) has finished (then, with ``notify``, until the
    recorder holds the loop's samples, :func:`recorder_holds_all`), ``duration`` [s] has
    passed, or a node exited on its own; return the run's exit status."""
    deadline = None if duration is None else time.monotonic() + duration
    drivers = [child for name, child in children.items() if role(name) in DRIVERS]
    while deadline is None or time.monotonic() < deadline:
        ended = [c for c in group.children if not c.running]
        done = [c for c in ended if c in drivers and c.popen.returncode == 0]
        if ended and done == ended:
            if drivers and len(done) == len(drivers):
                if notify is not None and not recorder_holds_all(notify):
                    print(f"ptos run: the recorder did not report every sample of the loop "
                          f"within {RECORDED_TIMEOUT} s", flush=True)
                return 0
        elif ended:
            for child in ended:
                if child not in done:
                    print(f"ptos run: {child.name} exited with status {child.popen.returncode}")
            return 1
        time.sleep(0.05)
    return 0


#: How long a node may take to stop after each signal (SIGINT, then SIGTERM, then SIGKILL)
#: [s]: its controlled stop and last words (at most LAST_WORDS_TIMEOUT) and a margin.
STOP_TIMEOUT = LAST_WORDS_TIMEOUT + 5.0


#: The transitions ``--managed`` drives, in order, and the longest wait for each [s].
BRING_UP = ("configure", "activate")
TRANSITION_TIMEOUT = 60.0


def controller_node(name: str) -> str:
    """The node name of the controller process ``name`` (``axis2.controller`` ->
    ``/axis2/controller``, ``controller`` -> ``/controller``)."""
    axis, _, _ = name.rpartition(".")
    return f"/{axis}/controller" if axis else "/controller"


def bring_up(child, node: str = "/controller") -> bool:
    """Configure and activate the lifecycle node ``node`` of the process ``child`` just
    started (each transition reported on the console): the controller with ``--managed``,
    the CANopen master always; False when one failed or the process exited."""
    from ptos_servo.nodes.lifecycle_client import drive

    ok = drive(node, BRING_UP, lambda line: print(f"ptos run: {line}", flush=True),
               TRANSITION_TIMEOUT)
    if not ok or not child.running:
        print(f"ptos run: {node} did not come up; stopping", flush=True)
        return False
    return True


#: The CANopen master's node (``--plant canopen``).
CANOPEN_NODE = "/canopen_master"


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
            notify = None  # read end of the recorder's report (a lockstep run's known end)
            try:
                for name, argv in plan:
                    passed: tuple[int, ...] = ()
                    if role(name) == "recorder" and "--expect" in argv:
                        notify, report = os.pipe()
                        argv, passed = [*argv, "--notify-fd", str(report)], (report,)
                    children[name] = group.start(name, ptos_argv(*argv), pass_fds=passed)
                    for fd in passed:
                        os.close(fd)  # the recorder's copy is the one that reports
                    if (role(name) == "controller" and args.managed
                            and not bring_up(children[name], controller_node(name))):
                        return 1
                    if role(name) == CANOPEN and not bring_up(children[name], CANOPEN_NODE):
                        return 1
                status = wait_for_end(group, children, args.duration, notify)
            finally:
                # inputs first, then the controller (its last command, 0 A, reaches the
                # motor), then the simulator; the recorder last: it sees the whole shutdown
                for stopping in (*DRIVERS, "controller", "simulator", CANOPEN, "recorder"):
                    for name, child in children.items():
                        if role(name) == stopping:
                            group.stop(child, STOP_TIMEOUT)
                if notify is not None:
                    os.close(notify)
    except KeyboardInterrupt:
        status = 130
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return status
