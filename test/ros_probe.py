"""The loop probe and node command lines of the node tests (helpers, not tests).

Both are the package's: :class:`ptos_servo.nodes.probe.LoopProbe` and
:func:`ptos_servo.processes.ptos_node_argv` (the paper's parameter files).
"""

from __future__ import annotations

import numpy as np
import pytest

from ptos_servo.nodes.probe import LoopProbe as Probe
from ptos_servo.processes import ptos_node_argv
from ptos_servo.workspace import default_configs

PTOS_CONFIG, PMSM_CONFIG = default_configs()

#: controller parameters of realtime tests not about the encoder timeout or the following
#: error: a realtime loop of Python processes on this loaded 2-core machine stalls past the
#: default 20 ms now and then (100-500 ms seen at a load of 20), and the timeout or the
#: following error such a stall causes latches (issue 11); the sample-rate check is off too
#: (a loop starved for long enough runs its encoder slower than 1/T: test_drive_sample_rate
#: holds the check)
SLACK = ("encoder_timeout:=0.5", "following_error_window:=.inf", "sample_rate_tolerance:=.inf")

#: A realtime run counts as on time when at most LATE_SHARE of its sample intervals exceed
#: ON_TIME_INTERVAL T, none exceeds LONGEST [s] and at most LATE_SHARE of its commands left
#: the controller later than LATE [s] after their sample (the writers' own timestamps, one
#: clock; the /diagnostics rule for late commands). Only then are its settling times the
#: loop's, not the machine's: a loaded machine's stalls are extra loop delays (0.22-0.68 s
#: seen for a 0.133 s move; on CI one stall of 370 ms among 1.9 % long intervals gave 1.61 s,
#: hence LONGEST: a 0.133 s move's settling time within 10 % tolerates a stall of ~10 ms).
ON_TIME_INTERVAL = 1.5
LONGEST = 0.010
LATE = 0.002
LATE_SHARE = 0.02


def loop_timing(sample_times, command_delays, T: float = 0.002) -> tuple[bool, str]:
    """(on time, a description) of a realtime run from its encoder sample times [s] and the
    delays [s] from each sample to the command answering it (see ON_TIME_INTERVAL): no
    samples (NaN largest interval) is not on time."""
    intervals = np.diff(np.asarray(sample_times, dtype=float))
    delays = np.asarray(command_delays, dtype=float)
    long_share = float(np.mean(intervals > ON_TIME_INTERVAL * T)) if intervals.size else 1.0
    late_share = float(np.mean(delays > LATE)) if delays.size else 1.0
    largest = float(intervals.max()) if intervals.size else float("nan")
    on_time = long_share <= LATE_SHARE and late_share <= LATE_SHARE and largest <= LONGEST
    return on_time, (f"{100 * long_share:.1f} % of sample intervals over {ON_TIME_INTERVAL} T "
                     f"(largest {largest * 1e3:.2f} ms), {100 * late_share:.1f} % of commands over "
                     f"{LATE * 1e3:.0f} ms late")


#: Lockstep tests of a managed controller start the simulator with LOCKSTEP_IDLE_TIMEOUT, so
#: that the samples an unconfigured or never-activated controller leaves unanswered (no
#: command before the servo is on) pass quickly; from the first activation on the controller
#: answers every sample (0 A while inactive), and once the activation's response is in
#: :func:`expect_answers` raises the wait to LOCKSTEP_ANSWER_TIMEOUT, so that an answer late
#: on a loaded machine is waited for instead of becoming a 0 A step (the run stays
#: deterministic). Raised before it, the simulator would wait that long for the sample in
#: flight at the activation, which the controller took while inactive [s of wall time]
LOCKSTEP_IDLE_TIMEOUT, LOCKSTEP_ANSWER_TIMEOUT = 0.02, 10.0
#: the simulator's arguments of such a test
MANAGED_LOCKSTEP = ("mode:=lockstep", f"lockstep_timeout:={LOCKSTEP_IDLE_TIMEOUT}")


def set_lockstep_timeout(probe: Probe, seconds: float, simulator: str = "simulator") -> None:
    """The lockstep simulator's ``lockstep_timeout`` [s], set over its parameter service."""
    results = probe.set_parameters(simulator, lockstep_timeout=seconds)
    assert all(r.successful for r in results), [r.reason for r in results]


def expect_answers(probe: Probe, simulator: str = "simulator") -> None:
    """From now on the controller answers every sample: the simulator waits for each answer
    up to LOCKSTEP_ANSWER_TIMEOUT."""
    set_lockstep_timeout(probe, LOCKSTEP_ANSWER_TIMEOUT, simulator)


@pytest.fixture
def probe(ros_context):
    """A :class:`Probe` on the test's context, closed afterwards (import it into a test)."""
    p = Probe(ros_context)
    yield p
    p.close()


__all__ = ["LOCKSTEP_ANSWER_TIMEOUT", "LOCKSTEP_IDLE_TIMEOUT", "MANAGED_LOCKSTEP", "PMSM_CONFIG",
           "PTOS_CONFIG", "SLACK", "Probe", "expect_answers", "loop_timing", "probe",
           "ptos_node_argv", "set_lockstep_timeout"]
