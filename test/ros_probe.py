"""The loop probe and node command lines of the node tests (helpers, not tests).

Both are the package's: :class:`ptos_servo.nodes.probe.LoopProbe` and
:func:`ptos_servo.processes.ptos_node_argv` (the paper's parameter files).
"""

from __future__ import annotations

import pytest

from ptos_servo.nodes.probe import LoopProbe as Probe
from ptos_servo.processes import ptos_node_argv
from ptos_servo.workspace import default_configs

PTOS_CONFIG, PMSM_CONFIG = default_configs()

#: controller parameters of realtime tests not about the encoder timeout or the following
#: error: a realtime loop of Python processes on this loaded 2-core machine stalls past the
#: default 20 ms now and then (100-500 ms seen at a load of 20), and the timeout or the
#: following error such a stall causes latches (issue 11)
SLACK = ("encoder_timeout:=0.5", "following_error_window:=.inf")


@pytest.fixture
def probe(ros_context):
    """A :class:`Probe` on the test's context, closed afterwards (import it into a test)."""
    p = Probe(ros_context)
    yield p
    p.close()


__all__ = ["PMSM_CONFIG", "PTOS_CONFIG", "SLACK", "Probe", "probe", "ptos_node_argv"]
