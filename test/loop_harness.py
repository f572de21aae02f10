"""The in-process loop of the DDS tests: controller, simulator and probe on one rclpy context.

One context is one DDS participant, so its nodes discover each other at once (no wait for
discovery, no cold Python process per node). Each node is spun by its own
SingleThreadedExecutor in a background thread (:class:`NodeThread`), as a ``ptos``
process spins it: a node that blocks in a callback (the controller's quick stop in a
lifecycle transition, its lockstep wait for a due set-point) does not hold the others up.
The probe is spun by the test itself (its waits: :class:`~ptos_servo.nodes.probe.LoopProbe`).

:class:`Loop` is a test module's (fixture ``module_loop``; a test takes ``loop``): the context and the probe live
for the module, the nodes of a test are started by it and stopped when it ends, and
:meth:`Loop.reset` brings the probe back to its start (nothing received, no second
encoder source) between tests. The run's isolation is ``conftest.py``'s (its own
ROS_DOMAIN_ID, localhost discovery).

A module's context outlives its tests: a process SIGKILLed while it exists stays known to it
until the process's DDS lease expires (Fast DDS: 20 s), and a transient-local reader of a
later test may be handed that dead writer's last samples. A module kills its processes
before its first in-process test (or keeps them in a module of its own).

``interrupt()`` is what SIGINT does to a ``ptos controller``/``simulator`` process
(:func:`ptos_servo.nodes.runtime.spin_node`): the node's controlled stop (the controller's
quick stop), its ``shutdown()`` (last words), then it is destroyed. The nodes' log lines go
to this process's stderr (``capfd`` reads them).
"""

from __future__ import annotations

import sys
import threading
from typing import Any, Iterator, Sequence

import pytest

from ptos_servo.nodes.probe import LoopProbe
from ptos_servo.workspace import default_configs

#: a thread switch every 0.5 ms instead of Python's 5 ms: three nodes of one lockstep loop
#: hand each sample from thread to thread
SWITCH_INTERVAL = 0.0005


def ros_args(params: Sequence[str], configs: Sequence[Any] | None = None,
             extra: Sequence[str] = ()) -> list[str]:
    """The node's ``cli_args``: the parameter files (default the paper's, as
    :func:`~ptos_servo.processes.ptos_node_argv`), the ``name:=value`` overrides and
    ``extra`` ROS arguments (e.g. ``-r encoder:=/joint_states``)."""
    files = default_configs() if configs is None else configs
    return ["--ros-args", *(w for f in files for w in ("--params-file", str(f))),
            *(w for p in params for w in ("-p", p)), *extra]


class NodeThread:
    """A node spun by its own SingleThreadedExecutor in a background thread."""

    def __init__(self, node: Any) -> None:
        from rclpy.executors import SingleThreadedExecutor

        self.node = node
        self.executor = SingleThreadedExecutor(context=node.context)
        self.executor.add_node(node)
        self._stop = threading.Event()
        self.closed = False
        self._thread = threading.Thread(target=self._spin, name=node.get_name(), daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.02)

    def _halt(self) -> None:
        self._stop.set()
        self._thread.join(timeout=30.0)
        assert not self._thread.is_alive(), f"{self.node.get_name()}'s executor did not stop"

    def interrupt(self) -> None:
        """As SIGINT to the node's ``ptos`` process: controlled stop, shutdown, destroyed."""
        from ptos_servo.nodes.runtime import _controlled_stop

        self._halt()
        _controlled_stop(self.node, self.executor, lambda: True)
        self.node.shutdown()
        self.close()

    def close(self) -> None:
        """Stop spinning and destroy the node (without its last words)."""
        if self.closed:
            return
        self._halt()
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.closed = True


class Loop:
    """A module's rclpy context and probe, and the nodes its tests start (see the module)."""

    def __init__(self, topics: Sequence[str] | None = None) -> None:
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self._topics = tuple(topics) if topics is not None else None
        self.probe = self._new_probe()
        self.nodes: list[NodeThread] = []

    def _new_probe(self) -> LoopProbe:
        if self._topics is None:
            return LoopProbe(self.context)
        return LoopProbe(self.context, topics=self._topics)

    def start(self, node: Any) -> NodeThread:
        spun = NodeThread(node)
        self.nodes.append(spun)
        return spun

    def controller(self, *params: str, configs: Sequence[Any] | None = None,
                   extra: Sequence[str] = ()) -> NodeThread:
        """A :class:`~ptos_servo.nodes.controller.ControllerNode` with ``params``
        (``name:=value``), as ``ptos controller --config CONFIGS --ros-args -p PARAMS EXTRA``."""
        from ptos_servo.nodes.controller import ControllerNode

        return self.start(ControllerNode(context=self.context, cli_args=ros_args(params, configs, extra)))

    def simulator(self, *params: str, configs: Sequence[Any] | None = None,
                  extra: Sequence[str] = ()) -> NodeThread:
        """A :class:`~ptos_servo.nodes.simulator.SimulatorNode` with ``params``."""
        from ptos_servo.nodes.simulator import SimulatorNode

        return self.start(SimulatorNode(context=self.context, cli_args=ros_args(params, configs, extra)))

    def reset(self) -> None:
        """Every node of the test destroyed (simulator before controller: the controller's
        writers go last, as when its process ends), a fresh probe."""
        for spun in reversed(self.nodes):
            spun.close()
        self.nodes.clear()
        self.probe.close()
        self.probe = self._new_probe()

    def close(self) -> None:
        self.reset()
        self.probe.close()
        self.context.try_shutdown()


@pytest.fixture(scope="module")
def module_loop() -> Iterator[Loop]:
    """The module's :class:`Loop`; its nodes stop and its probe starts afresh after each test
    (the ``probe`` of a test using it is ``loop.probe``)."""
    previous = sys.getswitchinterval()
    sys.setswitchinterval(SWITCH_INTERVAL)
    shared = Loop()
    try:
        yield shared
    finally:
        shared.close()
        sys.setswitchinterval(previous)


@pytest.fixture
def loop(module_loop: Loop) -> Iterator[Loop]:
    """The module's loop for one test: reset after it, pass or fail."""
    try:
        yield module_loop
    finally:
        module_loop.reset()
