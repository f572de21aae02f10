"""Bringing one CiA 402 drive up over SDO, step by step and bounded (pure).

:func:`start_up` runs, each step reported (``report``) as it starts:

 1. NMT pre-operational;
 2. 0x1000 device type: a CiA 402 device;
 3. 0x6502 supported drive modes: cyclic synchronous torque (CST);
 4. 0x6076 rated torque, and unless ``counts_per_rev`` is given 0x608F / 0x6091 (the
    units, :class:`~ptos_servo.canopen.units.DriveUnits`);
 5. TPDO1 = 0x6041 statusword + 0x6064 position actual + 0x6077 torque actual, (TPDO2 =
    0x606C velocity + 0x6061 mode display with ``map_velocity``), synchronous (every SYNC);
    RPDO1 = 0x6040 controlword + 0x6071 target torque, synchronous; the other PDOs off.
    python-canopen's PDO maps write them (``save``);
 6. 0x1006 cycle period = T; 0x1017 heartbeat producer; 0x1016:01 consumer of the master's
    heartbeat; 0x6007 abort connection option = 3 (quick stop); 0x6072 max torque from
    ``current_limit``;
 7. 0x6060 modes of operation = 10 (CST), confirmed in 0x6061 (polled, at most
    ``step_timeout``).

NMT OPERATIONAL and the CiA 402 state machine are the master's
(:mod:`~ptos_servo.canopen.master`). Every SDO waits at most ``sdo_timeout`` (python-canopen
asks once more). A drive that does not answer, refuses a value or a mode raises
:class:`StartupError`: one line naming the drive, the step's object and the SDO abort code;
nothing was enabled, so nothing moves.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Mapping

from canopen import RemoteNode
from canopen.pdo import PdoBase, PdoMap
from canopen.sdo import SdoAbortedError, SdoCommunicationError

from ptos_servo.canopen import profile as p
from ptos_servo.canopen.settings import DriveSpec, MasterSettings
from ptos_servo.canopen.units import DriveUnits, counts_per_rev_of
from ptos_servo.errors import PtosError

#: SDO abort "object does not exist": an optional object the drive lacks
ABORT_NO_OBJECT = 0x06020000
#: TPDO transmission type: synchronous, every SYNC
SYNCHRONOUS = 1


class StartupError(PtosError):
    """A drive could not be brought up (the message is one line naming drive and object)."""


@dataclass(frozen=True)
class DriveSetup:
    """What the start-up learned of a drive."""

    units: DriveUnits
    max_torque: int   # 0x6072 written [per mille]
    mode: int         # 0x6061 read


class _Steps:
    """SDO access with the step's name in every error."""

    def __init__(self, node: RemoteNode, spec: DriveSpec, report: Callable[[str], None]) -> None:
        self.node, self.spec, self.report = node, spec, report
        self.number = 0

    def step(self, what: str) -> None:
        self.number += 1
        self.report(f"{self.spec}: step {self.number}: {what}")

    def fail(self, what: str) -> StartupError:
        return StartupError(f"{self.spec}: {what}; not enabled, no motion")

    def _var(self, index: int, subindex: int | None):
        entry = self.node.sdo[index]
        return entry if subindex is None else entry[subindex]

    @staticmethod
    def _name(index: int, subindex: int | None) -> str:
        return f"0x{index:04X}" + ("" if subindex is None else f":{subindex:02X}")

    def read(self, index: int, subindex: int | None = None, what: str = "") -> int:
        name = self._name(index, subindex)
        try:
            return int(self._var(index, subindex).raw)
        except SdoAbortedError as err:
            raise self.fail(f"read {name} {what}: {p.describe_abort(err.code)}") from None
        except SdoCommunicationError as err:
            raise self.fail(f"read {name} {what}: no answer ({err})") from None

    def write(self, index: int, value: int, subindex: int | None = None, what: str = "",
              optional: bool = False) -> bool:
        """Write; False when ``optional`` and the drive lacks the object."""
        name = self._name(index, subindex)
        try:
            self._var(index, subindex).raw = value
            return True
        except SdoAbortedError as err:
            if optional and err.code == ABORT_NO_OBJECT:
                self.report(f"{self.spec}: {name} {what}: not present, skipped")
                return False
            raise self.fail(f"write {name} {what} = {value}: {p.describe_abort(err.code)}") from None
        except SdoCommunicationError as err:
            raise self.fail(f"write {name} {what} = {value}: no answer ({err})") from None

    def save(self, pdo, what: str) -> None:
        index = pdo.map_array.od.index
        try:
            pdo.save()
        except SdoAbortedError as err:
            objects = " + ".join(f"0x{v.index:04X}" for v in pdo.map) or "none"
            raise self.fail(f"{what} mapping 0x{index:04X} ({objects}) refused: "
                            f"{p.describe_abort(err.code)}") from None
        except SdoCommunicationError as err:
            raise self.fail(f"{what} mapping 0x{index:04X}: no answer ({err})") from None


def _map(pdo, objects: tuple[int, ...], trans_type: int | None) -> None:
    """Set a PDO map (python-canopen's PdoMap) to ``objects``; None: disabled."""
    pdo.clear()
    pdo.cob_id = pdo.predefined_cob_id
    pdo.rtr_allowed = False
    if trans_type is None:
        pdo.enabled = False
        pdo.trans_type = None
        return
    for index in objects:
        pdo.add_variable(index)
    pdo.trans_type = trans_type
    pdo.enabled = True


def tpdo_objects(settings: MasterSettings) -> list[tuple[int, ...]]:
    """The TPDOs' objects (TPDO1, TPDO2 ...)."""
    out: list[tuple[int, ...]] = [(p.STATUSWORD, p.POSITION_ACTUAL, p.TORQUE_ACTUAL)]
    if settings.map_velocity:
        out.append((p.VELOCITY_ACTUAL, p.MODES_DISPLAY))
    return out


RPDO_OBJECTS = (p.CONTROLWORD, p.TARGET_TORQUE)


def maps(pdos: PdoBase) -> Mapping[int, PdoMap]:
    """The PDO maps of a node's ``tpdo`` / ``rpdo`` by number (1, 2, ...)."""
    return pdos.map or {}


def start_up(node: RemoteNode, spec: DriveSpec, settings: MasterSettings,
             report: Callable[[str], None], sleep: Callable[[float], None] = time.sleep) -> DriveSetup:
    """Configure one drive (module docstring); raises :class:`StartupError`."""
    s = _Steps(node, spec, report)
    node.sdo.RESPONSE_TIMEOUT = settings.sdo_timeout
    s.step("NMT pre-operational")
    node.nmt.state = "PRE-OPERATIONAL"
    s.step("device type 0x1000")
    device_type = s.read(p.DEVICE_TYPE, what="(device type)")
    if device_type & 0xFFFF != p.PROFILE_402:
        raise s.fail(f"0x1000 device type 0x{device_type:08X} is not a CiA 402 drive")
    s.step("supported drive modes 0x6502")
    modes = s.read(p.SUPPORTED_MODES, what="(supported drive modes)")
    if not modes & p.MODE_CST_SUPPORTED:
        raise s.fail(f"0x6502 supported drive modes 0x{modes:08X}: no cyclic synchronous torque")
    s.step("units: rated torque 0x6076" + ("" if settings.counts_per_rev else
                                          ", encoder resolution 0x608F, gear ratio 0x6091"))
    rated_mnm = s.read(p.RATED_TORQUE, what="(motor rated torque)")
    if rated_mnm <= 0:
        raise s.fail(f"0x6076 motor rated torque = {rated_mnm} mN m: must be positive")
    counts = settings.counts_per_rev
    if not counts:
        counts = counts_per_rev_of(s.read(p.ENCODER_RESOLUTION, 1, "(encoder increments)"),
                                   s.read(p.ENCODER_RESOLUTION, 2, "(motor revolutions)"),
                                   s.read(p.GEAR_RATIO, 1, "(gear motor revolutions)"),
                                   s.read(p.GEAR_RATIO, 2, "(gear shaft revolutions)"))
    units = DriveUnits(counts, rated_mnm * 1e-3, settings.k_t)
    s.step("PDO mapping: TPDO " + " | ".join(" + ".join(f"0x{i:04X}" for i in objs)
                                              for objs in tpdo_objects(settings))
           + ", RPDO 0x6040 + 0x6071, synchronous")
    tpdos = tpdo_objects(settings)
    for number, pdo in maps(node.tpdo).items():
        _map(pdo, tpdos[number - 1] if number <= len(tpdos) else (),
             SYNCHRONOUS if number <= len(tpdos) else None)
        s.save(pdo, f"TPDO{number}")
    for number, pdo in maps(node.rpdo).items():
        _map(pdo, RPDO_OBJECTS, SYNCHRONOUS if number == 1 else None)
        s.save(pdo, f"RPDO{number}")
    s.step("cycle period 0x1006, heartbeat 0x1017 / 0x1016, abort connection 0x6007, "
           "max torque 0x6072")
    s.write(p.CYCLE_PERIOD, settings.period_us, what="(communication cycle period)", optional=True)
    s.write(p.PRODUCER_HEARTBEAT, round(settings.heartbeat_period * 1000), what="(producer heartbeat)")
    consumer = settings.master_node_id << 16 | round(settings.heartbeat_timeout * 1000)
    s.write(p.CONSUMER_HEARTBEAT, consumer, 1, "(consumer heartbeat of the master)")
    s.write(p.ABORT_CONNECTION, p.ABORT_QUICK_STOP, what="(abort connection option: quick stop)")
    try:
        max_torque = units.max_torque(settings.current_limit)
    except ValueError as err:
        raise s.fail(f"0x6072 max torque: {err}") from None
    s.write(p.MAX_TORQUE, max_torque, what="(max torque)")
    s.step("modes of operation 0x6060 = 10 (cyclic synchronous torque), checked in 0x6061")
    s.write(p.MODES_OF_OPERATION, p.MODE_CST, what="(modes of operation)")
    deadline = time.monotonic() + settings.step_timeout
    while (mode := s.read(p.MODES_DISPLAY, what="(modes of operation display)")) != p.MODE_CST:
        if time.monotonic() > deadline:
            raise s.fail(f"0x6061 modes of operation display = {mode} after {settings.step_timeout} s, "
                         f"not 10 (cyclic synchronous torque)")
        sleep(0.01)
    return DriveSetup(units, max_torque, mode)
