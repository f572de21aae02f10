"""The loop probe and node command lines of the node tests (helpers, not tests).

Both are the package's: :class:`ptos_servo.nodes.probe.LoopProbe` and
:func:`ptos_servo.processes.ptos_node_argv` (the paper's parameter files).
"""

from __future__ import annotations

from ptos_servo.nodes.probe import LoopProbe as Probe
from ptos_servo.processes import ptos_node_argv
from ptos_servo.workspace import default_configs

PTOS_CONFIG, PMSM_CONFIG = default_configs()

__all__ = ["PMSM_CONFIG", "PTOS_CONFIG", "Probe", "ptos_node_argv"]
