"""The master's ``/diagnostics`` status and the drives' states as plain values (pure).

Levels (``diagnostic_msgs/DiagnosticStatus``): ERROR while a fault is latched (the message
names the drive and the code); WARN when more than ``LATE_WARN_FRACTION`` of the commands
are late, or a drive missed a TPDO in the last window; OK otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

from ptos_servo.canopen import profile as p
from ptos_servo.canopen.master import CanopenMaster
from ptos_servo.diagnostics import ERROR, LATE_WARN_FRACTION, OK, WARN, Status


@dataclass(frozen=True)
class DriveState:
    """One row of ``ptos_msgs/DriveStates``."""

    joint: str
    node_id: int
    statusword: int
    state: str
    mode: int
    emcy_code: int
    emcy_name: str
    fault: str


def drive_states(master: CanopenMaster) -> list[DriveState]:
    """Every drive's state, mode, last EMCY and latched fault."""
    return [DriveState(d.spec.joint, d.spec.node_id, d.statusword or 0, d.state, d.mode,
                       d.emcy_code, p.emcy_name(d.emcy_code) if d.emcy_code else "",
                       master.faults.of(d.spec.node_id))
            for d in master.drives.values()]


def summary(master: CanopenMaster) -> str:
    """One line of the run's cycle counts (logged when the bus closes)."""
    book = master.book
    share = book.answered_fraction
    missing = ", ".join(f"{j} {n}" for j, n in book.missing.items())
    return (f"{book.cycles} SYNCs sent ({master.sync.skipped} instants missed), {book.published} "
            f"samples published, commands: {book.on_time} on time ({share:.2%} of the samples), "
            f"{book.late} late, {book.unknown} answering no sample; TPDO missing: {missing}")


def master_status(master: CanopenMaster, started: bool) -> Status:
    """The status of the bus and its drives (module docstring)."""
    book = master.book
    commands = book.on_time + book.late + book.unknown
    values = [("cycles", str(book.cycles)), ("samples published", str(book.published)),
              ("commands on time", str(book.on_time)), ("commands late", str(book.late)),
              ("commands answering no sample", str(book.unknown)),
              ("commands clamped", str(master.clamped)), ("commands refused", str(master.refused))]
    for d in master.drives.values():
        rounding = d.setpoints.largest_rounding if d.setpoints is not None else 0.0
        values += [(f"{d.spec}: state", d.state), (f"{d.spec}: TPDO missing", str(book.missing[d.spec.joint])),
                   (f"{d.spec}: largest set-point rounding [A]", f"{rounding:.3g}")]
    faults = master.faults.describe()
    if faults:
        return Status(ERROR, f"FAULT: {faults}", tuple(values))
    warnings = []
    if commands and book.late > LATE_WARN_FRACTION * commands:
        warnings.append(f"{book.late} of {commands} commands late")
    if not started:
        warnings.append("bus not started (unconfigured)")
    if warnings:
        return Status(WARN, "; ".join(warnings), tuple(values))
    states = ", ".join(sorted({d.state for d in master.drives.values()}))
    return Status(OK, f"{len(master.drives)} drive(s): {states}", tuple(values))
