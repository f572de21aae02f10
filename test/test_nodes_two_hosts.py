"""Issue 12.6: the controller and the motor side on two hosts, the loop closed over a link.

The hosts are two network namespaces joined by a veth pair (:mod:`netns_link`): each sees
only its loopback and its end of the pair, with a /30 of the test's own, so DDS traffic
between them crosses the pair or nothing. The controller runs in one; the simulator, a
recorder and ``ptos setpoint`` run in the other, with the discovery configuration of the
doc/multi-axis.md's "Two machines" section (ROS_STATIC_PEERS = the other host's address; UDPv4 only)
and its lockstep commands. Judged on behaviour from the simulator's side: the controller
answers every encoder sample of the simulator, a 2 pi set-point move settles as the offline
loop does (motor_state recorded in the simulator's namespace), and the pair carried at
least one packet per answered sample each way. Lockstep, because realtime on this loaded
2-core machine the move over the pair settled and then limit-cycled (the simulator at 350
samples a second, the controller answering 60 % of them): not the link's behaviour to judge.
Skipped with the reason where namespaces cannot be made.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Iterator

import netns_link
import numpy as np
import pytest
from ros_helpers import wait_for_line
from ros_probe import ptos_node_argv
from test_nodes_realtime import PLANT, offline_settling  # the offline 2 pi move on the PMSM

from ptos_servo.core.modes import Mode
from ptos_servo.processes import ProcessGroup, isolated_ros_environment, ptos_argv

pytestmark = pytest.mark.ros

TARGET = 2 * math.pi
#: simulated time of the run [s]: the set-point at t = 0 held this long (the 2 pi move
#: settles in 0.133 s)
HOLD = 0.4
#: the end of the run judged as "settled" [s]
TAIL = 0.1
FAULT = Mode.FAULT


def lockstep_commands(bag: Path) -> tuple[list[str], dict[str, list[str]]]:
    """(controller host's command, {name: command} of the motor host, in start order): a
    lockstep run of one set-point, the commands of doc/multi-axis.md's "Two machines" section (those
    ``ptos run --mode lockstep --setpoints "TARGET --hold HOLD" --record BAG`` starts on one)."""
    spacing = f"setpoint_period:={HOLD!r}"  # one set-point: its schedule's spacing is its hold
    controller = ptos_node_argv("controller", "use_sim_time:=true", spacing)
    motor = {
        "recorder": ptos_argv("record", str(bag), "--topics", "setpoint", "encoder",
                              "iq_command", "controller_state", "motor_state"),
        # the controller, the simulator and the recorder read the set-point
        "setpoint": ptos_argv("setpoint", repr(TARGET), "--hold", repr(HOLD), "--use-sim-time",
                              "--subscribers", "3"),
        # the clock starts once the controller and the recorder are discovered
        "simulator": ptos_node_argv("simulator", "mode:=lockstep", f"plant:={PLANT}", spacing,
                                    f"stop_time:={HOLD!r}", "lockstep_subscribers:=2",
                                    "lockstep_recorders:=1"),
    }
    return controller, motor


def new_link() -> netns_link.Link:
    """:func:`netns_link.create_link`, or the calling test skipped with the reason."""
    reason = netns_link.unavailable_reason()
    if reason is not None:
        pytest.skip(reason)
    try:
        return netns_link.create_link()
    except (netns_link.LinkError, OSError) as exc:
        pytest.skip(f"network namespaces cannot be made here: {exc}")


@pytest.fixture
def link() -> Iterator[netns_link.Link]:
    """Two fresh namespaces joined by a veth pair; deleted afterwards, also on failure."""
    made = new_link()
    try:
        yield made
    finally:
        left = netns_link.destroy_link(made)
        assert not left, f"left behind: {left}"


@pytest.fixture
def hosts(link: netns_link.Link, tmp_path: Path) -> Iterator[dict[str, ProcessGroup]]:
    """One ProcessGroup per host (its DDS environment: the other host as static peer); every
    child stopped before the link is deleted (this fixture ends first)."""
    base = isolated_ros_environment()
    groups = {
        host.namespace: ProcessGroup(log_dir=tmp_path / "logs" / host.namespace,
                                     env=netns_link.peer_environment(base, peer))
        for host, peer in ((link.a, link.b), (link.b, link.a))
    }
    try:
        yield groups
    finally:
        for group in groups.values():
            group.stop_all(timeout=3.0)


def _log(group: ProcessGroup) -> str:
    return "\n".join(f"--- {c.name}:\n{c.log_path.read_text(errors='replace')[-3000:]}"
                     for c in group.children if c.log_path is not None and c.log_path.exists())


def _wait_for_line(group: ProcessGroup, name: str, text: str, timeout: float) -> None:
    """Bounded wait until child ``name``'s log has a line starting with ``text``."""
    (child,) = [c for c in group.children if c.name == name]
    try:
        wait_for_line(child, lambda line: line.startswith(text), timeout, repr(text))
    except pytest.fail.Exception as failed:
        pytest.fail(f"{failed}:\n{_log(group)}")


def test_loop_closes_over_a_veth_link_between_two_namespaces(link, hosts, tmp_path) -> None:
    """Lockstep (deterministic whatever the machine's load): the simulator publishes each
    sample only once the controller answered the last, so the run exists only if the loop
    closes over the link; it must then answer every sample, settle like the offline loop
    (+-2 ms, as test_nodes_lockstep) and carry one packet per sample each way on the pair."""
    from ptos_servo.analysis.bag_fields import list_topics, open_bag, read_fields, require_topic
    from ptos_servo.cli.record import READY_LINE
    from ptos_servo.core.metrics import BAND, move_metrics

    controller_host, motor_host = link.a, link.b
    for host in link.hosts:  # nothing else reached: only the pair's /30
        assert sorted(host.interfaces()) == sorted(["lo", host.interface])
        assert all(route.startswith(f"{netns_link.SUBNET_PREFIX}.") and "/30" in route
                   for route in host.routes()), host.routes()
    ctl, sim = hosts[controller_host.namespace], hosts[motor_host.namespace]
    bag = tmp_path / "bag"
    controller, motor = lockstep_commands(bag)
    sim.start("recorder", motor_host.argv(motor["recorder"]))
    _wait_for_line(sim, "recorder", READY_LINE, 60.0)
    ctl.start("controller", controller_host.argv(controller))
    setpoint = sim.start("setpoint", motor_host.argv(motor["setpoint"]))
    sim.start("simulator", motor_host.argv(motor["simulator"]))
    try:  # the set-point driver ends when /clock reaches the end of its hold
        status = setpoint.popen.wait(timeout=240.0)
    except Exception:
        pytest.fail(f"ptos setpoint did not end:\n{_log(sim)}\n{_log(ctl)}")
    assert status == 0, f"{_log(sim)}\n{_log(ctl)}"
    recorder = next(c for c in sim.children if c.name == "recorder")
    assert sim.stop(recorder, timeout=10.0) == 0, _log(sim)
    received, sent = motor_host.packets()

    reader = open_bag(bag)
    names = {wanted: require_topic(bag, wanted, list_topics(reader))
             for wanted in ("encoder", "controller_state", "motor_state")}
    fields = read_fields(reader, {names["encoder"]: ["position[0]"],
                                  names["controller_state"]: ["setpoint", "position", "mode"],
                                  names["motor_state"]: ["angle"]})
    encoder, state, motor_state = (fields[names[w]]
                                   for w in ("encoder", "controller_state", "motor_state"))
    # the controller answered every sample of the simulator (controller_state stamp = the
    # encoder sample's), and every answer crossed the pair (>= 1 packet per sample each way)
    n = round(HOLD / 0.002)
    assert encoder.stamp.size >= n, (encoder.stamp.size, n)
    answered = np.intersect1d(state.stamp, encoder.stamp)
    assert answered.size >= encoder.stamp.size - 1, (answered.size, encoder.stamp.size)
    assert received >= answered.size and sent >= answered.size, (received, sent, answered.size)
    assert not (state.fields["mode"] == FAULT).any()
    # the move: the target from the first sample on, settling like the offline loop, and the
    # true angle (motor_state, recorded on the motor's host) inside the 2 % band at the end
    assert (state.fields["setpoint"] == TARGET).all()
    t = (state.stamp - state.stamp[0]) * 1e-9
    settling = move_metrics(t, state.fields["position"], TARGET, y0=0.0).settling_time
    reference = offline_settling(TARGET)
    angle = motor_state.fields["angle"]
    t_motor = (motor_state.stamp - state.stamp[0]) * 1e-9
    print(f"two hosts: {answered.size} samples answered over the link ({received} packets in, "
          f"{sent} out); settling {settling:.4f} s (offline {reference:.4f} s); final angle "
          f"{angle[-1]:.4f} rad")
    assert settling == pytest.approx(reference, abs=0.002)
    tail = t_motor >= t_motor[-1] - TAIL
    assert t_motor[-1] >= HOLD - 0.01 and tail.sum() >= 2
    assert np.all(np.abs(angle[tail] - TARGET) <= BAND * TARGET), angle[tail]


def test_destroy_link_removes_the_namespaces_the_pair_and_what_runs_inside() -> None:
    """The plumbing's own cleanup (what the fixture relies on, also after a failed test): a
    process left running in each namespace is killed, both namespaces and both veth ends go."""
    import subprocess

    made = new_link()
    left_running = []
    try:
        left_running = [subprocess.Popen(host.argv(["sleep", "600"]), start_new_session=True)
                        for host in made.hosts]
        assert made.a.interface in made.a.interfaces() and made.b.interface in made.b.interfaces()
    finally:
        assert netns_link.destroy_link(made) == []
    for process in left_running:
        assert process.wait(timeout=10.0) == -9  # SIGKILL by pid
    listed = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    assert all(host.namespace not in listed for host in made.hosts)
    for host in made.hosts:
        assert subprocess.run(["ip", "link", "show", "dev", host.interface],
                              capture_output=True).returncode != 0
