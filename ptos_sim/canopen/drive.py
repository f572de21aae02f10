"""An emulated CiA 402 servo drive in cyclic synchronous torque mode around the PMSM (pure).

:class:`EmulatedDrive` is a python-canopen ``LocalNode`` whose object dictionary is
``cia402_drive.eds``; SDO, NMT, PDO, EMCY and the heartbeat producer are the library's.
The drive itself adds what a drive does:

* **the PDO mapping as the master configures it**: mapping entries are checked when written
  (an object the EDS does not mark mappable, or of the wrong direction, is refused with SDO
  abort 0x06040041); at NMT OPERATIONAL the drive loads the mapping from its dictionary;
* **SYNC-driven cycle** (:meth:`EmulatedDrive.on_sync`), at SYNC k (t_k its instant, T = 0x1006):
  take the synchronous RPDO received since SYNC k-1 (controlword to the state machine, target
  torque 0x6071), send the TPDOs with the sample of t_k (0x6041, 0x6064 = the encoder
  counter, 0x606C, 0x6077, 0x6061), then run the PMSM with its current loops over
  [t_k, t_{k+1}] with the reference i_q* = 0x6071 (clamped to 0x6072) when OPERATION ENABLED,
  the quick-stop brake in QUICK STOP ACTIVE, 0 A otherwise. A torque set-point received
  before SYNC k so acts over the period after it: one period after the sample it answers.
  A SYNC later than T after the previous one: first the motor over the time in between,
  with the reference it had (the motor runs in real time, the SYNCs tell the instants);
* **CiA 402 states** (:class:`~ptos_sim.canopen.device.DeviceStateMachine`), mode 0x6060:
  only 10 (CST) is accepted (anything else: SDO abort 0x06090030); 0x6061 shows it;
* **heartbeat consumer** (0x1016): the master's heartbeat watched with python-canopen's
  ``NmtMaster`` (its reception and time stamp); lost for longer than the consumer time ->
  EMCY 0x8130 and the abort-connection reaction 0x6007 (0 none, 1 fault, 2 disable voltage,
  3 quick stop). :meth:`EmulatedDrive.watch` checks it; when the SYNCs stop (none for
  :data:`SYNC_LOST_PERIODS` periods) the drive withholds the target torque and runs its
  motor on its own clock, so a quick stop brakes the rotor to rest with no master;
* **quick stop brake**: i_q* = clamp(-omega / (b tau), +-limit) (b = k_t / J; tau =
  :data:`BRAKE_TIME`: at the current limit from speed, then an exponential decay), until
  |omega| < :data:`REST_SPEED` with |i_q| < :data:`REST_CURRENT`, then SWITCH ON DISABLED
  (quick stop option 2);
* **injectable faults** (:meth:`EmulatedDrive.inject`): over-current (EMCY 0x2310), encoder
  (0x7305), safe torque off (0x9000), DC-link under-voltage (0x3220): EMCY, error register
  0x1001, error code 0x603F, FAULT REACTION ACTIVE -> FAULT (statusword bit 3), torque off;
  ``disable``: the drive drops to SWITCH ON DISABLED by itself, with no fault.

Units: the drive's own (:class:`~ptos_servo.canopen.units.DriveUnits`): increments of its
encoder (0x608F), per mille of its rated torque 0x6076.
"""

from __future__ import annotations

import struct
import threading
import time
from typing import Callable

import canopen
from canopen.nmt import NmtMaster
from canopen.sdo import SdoAbortedError

from ptos_servo.canopen import profile as p
from ptos_servo.canopen.startup import maps
from ptos_servo.canopen.units import DriveUnits
from ptos_sim.canopen import EDS_PATH
from ptos_sim.canopen.device import DeviceStateMachine
from ptos_sim.params import PmsmConfig
from ptos_sim.pmsm import PmsmPlant

#: below this speed [rad/s], with the current below REST_CURRENT [A], a quick stop is over
REST_SPEED = 0.05
REST_CURRENT = 0.005
#: braked to rest: the speed [rad/s] a quick stop ends below (its check is REST_SPEED before
#: its last period; the current loop's decay in that period leaves a few hundredths more)
AT_REST = 2 * REST_SPEED
#: time constant of the quick stop's speed decay once below the current limit [s] (five
#: periods: above the current loop's lag of ~2 ms, so the brake does not overshoot through 0)
BRAKE_TIME = 0.01
#: the drive runs its motor on its own clock when no SYNC came for this many periods
SYNC_LOST_PERIODS = 10
#: longest gap between two SYNCs [s] the drive catches up on at a SYNC (longer: its own
#: clock ran the motor meanwhile)
CATCH_UP = 0.05
#: period [s] used until the master writes 0x1006
DEFAULT_PERIOD = 0.002
#: rated torque of the emulated motor [N m]: the 60CB020C's 0.9 A rated current x k_t
DEFAULT_RATED_TORQUE = 0.641

#: injectable faults -> their EMCY code
FAULTS = {"over_current": p.EMCY_OVER_CURRENT, "encoder": p.EMCY_ENCODER,
          "sto": p.EMCY_STO, "under_voltage": p.EMCY_UNDER_VOLTAGE}
#: error register 0x1001 bits: generic, current, voltage, temperature, communication
_REGISTER = {0x2: 0x03, 0x3: 0x05, 0x4: 0x09, 0x8: 0x11}

ABORT_CANNOT_MAP = 0x06040041
ABORT_VALUE_RANGE = 0x06090030


class EmulatedDrive:
    """One emulated CiA 402 drive (node ``node_id``) with its PMSM.

    Args:
        node_id: CANopen node id 1 ... 127.
        config: the motor, current loops and encoder (the PMSM plant).
        rated_torque: 0x6076 [N m].
        clock: wall time [s] (the heartbeat and its time stamps: ``time.time``).
        wall_time: the motor follows the SYNCs' time stamps (a SYNC later than T after
            the previous one: the motor ran the extra time with the reference it had);
            False: exactly T per SYNC (a test's SYNCs, sent at any pace).
    """

    def __init__(self, node_id: int, config: PmsmConfig | None = None, *,
                 rated_torque: float = DEFAULT_RATED_TORQUE,
                 clock: Callable[[], float] = time.time, wall_time: bool = True) -> None:
        self.config = config or PmsmConfig()
        self.node = canopen.LocalNode(node_id, str(EDS_PATH))
        self.plant = PmsmPlant(self.config)
        self.plant.reset()
        self.units = DriveUnits(float(self.config.encoder.counts_per_rev), rated_torque,
                                self.config.motor.k_t)
        self.device = DeviceStateMachine()
        self.clock = clock
        self.wall_time = wall_time
        self.lock = threading.RLock()
        self.mode = 0
        self.target = 0          # 0x6071 taken at the last SYNC [per mille]
        self.iq_ref = 0.0        # the reference the current loops follow now [A]
        self.error_code = 0
        self.syncs = 0
        self.emcy_sent: list[int] = []
        self._period = DEFAULT_PERIOD
        self._last_sync: float | None = None
        self._plant_at: float | None = None  # wall time the plant's state is of
        self._master: NmtMaster | None = None
        self._consumer_time = 0.0  # [s]; 0: not watching
        self.heartbeat_lost = False
        store = self.node.set_data
        store(p.RATED_TORQUE, 0, struct.pack("<I", round(rated_torque * 1000.0)))
        store(p.ENCODER_RESOLUTION, 1, struct.pack("<I", self.config.encoder.counts_per_rev))
        self.node.add_write_callback(self._on_write)
        self.node.add_read_callback(self._on_read)

    @property
    def node_id(self) -> int:
        return int(self.node.id or 0)

    def _stored(self, index: int) -> int:
        """The value of an object of the drive's own dictionary."""
        var = self.node.sdo[index]
        assert isinstance(var, canopen.sdo.SdoVariable)
        return int(var.raw)

    # --- the bus -------------------------------------------------------------------------
    def attach(self, network: canopen.Network) -> None:
        """Join ``network`` (connected), boot (boot-up message) and enter PRE-OPERATIONAL.
        The node is not entered in the network's node table, so a master on the same
        network object (its own frames echoed) may hold a RemoteNode of this id."""
        self.node.associate_network(network)
        network.subscribe(0x80, self.on_sync)
        network.subscribe(0, self._on_nmt)
        self.node.nmt.send_command(canopen.nmt.NMT_COMMANDS["RESET"])  # boot-up message
        self.node.nmt.send_command(canopen.nmt.NMT_COMMANDS["PRE-OPERATIONAL"])

    def detach(self) -> None:
        """Leave the bus (heartbeat producer stopped)."""
        network = self.node.network
        self.node.nmt.stop_heartbeat()
        network.unsubscribe(0x80, self.on_sync)
        network.unsubscribe(0, self._on_nmt)
        if self._master is not None:
            network.unsubscribe(0x700 + self._master.id, self._master.on_heartbeat)
        self.node.remove_network()

    def _on_nmt(self, can_id: int, data: bytearray, timestamp: float) -> None:
        """After the library's NMT slave took the command: load the PDO mapping on entering
        OPERATIONAL."""
        if self.node.nmt.state == "OPERATIONAL":
            with self.lock:
                self.node.tpdo.read()
                self.node.rpdo.read()

    # --- object dictionary ---------------------------------------------------------------
    def _on_read(self, index: int, subindex: int, od) -> int | None:
        with self.lock:
            live = {p.STATUSWORD: self.device.statusword, p.MODES_DISPLAY: self.mode,
                    p.POSITION_ACTUAL: self.position_counts(),
                    p.VELOCITY_ACTUAL: self.units.counts_per_s(self.plant.speed),
                    p.TORQUE_ACTUAL: self.torque_permille(), p.ERROR_CODE: self.error_code,
                    p.ERROR_REGISTER: self.error_register()}
        return live.get(index)

    def _on_write(self, index: int, subindex: int, od, data: bytes) -> None:
        value = od.decode_raw(data)
        with self.lock:
            if index == p.CONTROLWORD:
                self._controlword(value)
            elif index == p.MODES_OF_OPERATION:
                if value != p.MODE_CST:
                    raise SdoAbortedError(ABORT_VALUE_RANGE)
                self.mode = value
            elif (0x1600 <= index <= 0x17FF or 0x1A00 <= index <= 0x1BFF) and subindex and value:
                self._check_mapping(index >= 0x1A00, value)
            elif index == p.CYCLE_PERIOD and value:
                self._period = value * 1e-6
            elif index == p.CONSUMER_HEARTBEAT and subindex == 1:
                self._watch_master(value >> 16 & 0x7F, (value & 0xFFFF) * 1e-3)

    def _check_mapping(self, transmit: bool, entry: int) -> None:
        """A mapping entry (index << 16 | subindex << 8 | bits): refused unless the object
        exists, is mappable, readable for a TPDO / writable for an RPDO, of that length."""
        index, subindex, bits = entry >> 16, entry >> 8 & 0xFF, entry & 0xFF
        od = self.node.object_dictionary
        try:
            obj = od[index]
            if not isinstance(obj, canopen.objectdictionary.ODVariable):
                obj = obj[subindex]
        except KeyError:
            raise SdoAbortedError(ABORT_CANNOT_MAP) from None
        usable = obj.readable if transmit else obj.writable
        if not obj.pdo_mappable or not usable or len(obj) != bits:
            raise SdoAbortedError(ABORT_CANNOT_MAP)

    def _watch_master(self, node_id: int, consumer_time: float) -> None:
        """Watch the heartbeat of node ``node_id`` (python-canopen's NmtMaster takes it)."""
        network = self.node.network
        if self._master is not None:
            network.unsubscribe(0x700 + self._master.id, self._master.on_heartbeat)
            self._master = None
        self._consumer_time = consumer_time if node_id else 0.0
        self.heartbeat_lost = False
        if node_id and consumer_time > 0.0:
            self._master = NmtMaster(node_id)
            network.subscribe(0x700 + node_id, self._master.on_heartbeat)

    # --- the cycle -----------------------------------------------------------------------
    def position_counts(self) -> int:
        """0x6064: the encoder's counter [increments]."""
        return self.plant.encoder.counts(self.plant.position)

    def torque_permille(self) -> int:
        return round(self.units.permille(self.plant.state()["iq"]))

    def error_register(self) -> int:
        return _REGISTER.get(self.error_code >> 12, 0x01) if self.error_code else 0

    def on_sync(self, can_id: int = 0x80, data: bytearray = bytearray(), timestamp: float = 0.0) -> None:
        """SYNC: RPDO in, TPDO out (the sample of now), then the motor over the next period."""
        with self.lock:
            if self.node.nmt.state != "OPERATIONAL":
                return
            self.syncs += 1
            self._last_sync = self.clock()
            stamp = timestamp if self.wall_time and timestamp else None
            if stamp is not None and self._plant_at is not None and stamp > self._plant_at:
                self._run(min(stamp - self._plant_at, CATCH_UP))  # a late SYNC: the time in between
            self._take_rpdo()
            self.device.reacted()
            self._send_tpdo()
            self._run(self._period)
            self._plant_at = None if stamp is None else stamp + self._period

    def _take_rpdo(self) -> None:
        for pdo in maps(self.node.rpdo).values():
            if not pdo.enabled or not pdo.is_received:
                continue
            for var in pdo:
                if var.index == p.CONTROLWORD:
                    self._controlword(int(var.raw))
                elif var.index == p.TARGET_TORQUE:
                    self.target = int(var.raw)
            pdo.is_received = False

    def _controlword(self, value: int) -> None:
        """A controlword to the state machine; a fault reset that left FAULT clears the
        error (0x603F, 0x1001) and sends the EMCY error reset."""
        was = self.device.state
        if self.device.controlword(value) != was and was == p.FAULT:
            self.error_code = 0
            self.node.emcy.reset()

    def _send_tpdo(self) -> None:
        values = {p.STATUSWORD: self.device.statusword, p.POSITION_ACTUAL: self.position_counts(),
                  p.VELOCITY_ACTUAL: self.units.counts_per_s(self.plant.speed),
                  p.TORQUE_ACTUAL: self.torque_permille(), p.MODES_DISPLAY: self.mode,
                  p.ERROR_CODE: self.error_code}
        for pdo in maps(self.node.tpdo).values():
            if not pdo.enabled or not pdo.trans_type or pdo.trans_type > 240:
                continue
            if (self.syncs - 1) % pdo.trans_type:
                continue
            for var in pdo:
                if var.index in values:
                    var.raw = values[var.index]
            pdo.transmit()

    def _limit(self) -> float:
        """The current limit 0x6072 [A]."""
        return self.units.current(self._stored(p.MAX_TORQUE))

    def _run(self, duration: float, synchronous: bool = True) -> None:
        """Run the motor ``duration`` [s] with the reference of the present state (no
        target torque while the SYNCs are lost: ``synchronous`` False)."""
        limit = self._limit()
        state = self.device.state
        if state == p.OPERATION_ENABLED and self.mode == p.MODE_CST and synchronous:
            iq = min(max(self.units.current(self.target), -limit), limit)
        elif state == p.QUICK_STOP_ACTIVE:
            if abs(self.plant.speed) < REST_SPEED and abs(self.plant.state()["iq"]) < REST_CURRENT:
                self.device.stopped()
                iq = 0.0
            else:
                brake = -self.plant.speed / (self.config.motor.b * BRAKE_TIME)
                iq = min(max(brake, -limit), limit)
        else:
            iq = 0.0
        self.iq_ref = iq
        self.plant.advance(iq, duration)

    # --- the drive's own clock: heartbeat consumer, no SYNC --------------------------------
    def watch(self, now: float | None = None) -> None:
        """The drive's own checks at wall time ``now`` [s]: the master's heartbeat, and the
        motor run on the drive's clock while no SYNC comes (so a quick stop ends at rest)."""
        now = self.clock() if now is None else now
        with self.lock:
            master = self._master
            if (master is not None and master.timestamp is not None and not self.heartbeat_lost
                    and now - master.timestamp > self._consumer_time):
                self.heartbeat_lost = True
                self._abort_connection()
            sync_lost = (self._last_sync is None
                         or now - self._last_sync > SYNC_LOST_PERIODS * self._period)
            if sync_lost and self.device.torque_on:
                start = self._plant_at if self._plant_at is not None else now - self._period
                while now - start >= self._period:
                    self._run(self._period, synchronous=False)
                    start += self._period
                self._plant_at = start
            if master is not None and master.timestamp is not None and self.heartbeat_lost \
                    and now - master.timestamp <= self._consumer_time:
                self.heartbeat_lost = False  # the master is back

    def _abort_connection(self) -> None:
        """The master's heartbeat is lost: EMCY 0x8130, then the reaction 0x6007."""
        self._emcy(p.EMCY_HEARTBEAT)
        option = self._stored(p.ABORT_CONNECTION)
        if option == 1:
            self._fault(p.EMCY_HEARTBEAT, send=False)
        elif option == 2:
            self.device.disable()
        elif option == p.ABORT_QUICK_STOP:
            self.device.quick_stop()

    # --- faults ----------------------------------------------------------------------------
    def inject(self, kind: str, persists: bool = False, emcy: bool = True) -> None:
        """Inject a fault (:data:`FAULTS`) or ``disable`` (SWITCH ON DISABLED by itself);
        ``persists``: a fault reset is refused until :meth:`clear`; ``emcy`` False: the
        statusword's fault bit alone (a drive that sends no EMCY for it)."""
        with self.lock:
            if kind == "disable":
                self.device.disable()
                return
            if kind not in FAULTS:
                raise ValueError(f"fault {kind!r}: one of {sorted(FAULTS)} or 'disable'")
            self.device.fault_persists = persists
            self._fault(FAULTS[kind], send=emcy)

    def clear(self) -> None:
        """The fault's cause is gone: the next fault reset is accepted."""
        with self.lock:
            self.device.fault_persists = False

    def _fault(self, code: int, send: bool = True) -> None:
        self.error_code = code
        self.device.fault()
        if send:
            self._emcy(code)

    def _emcy(self, code: int) -> None:
        register = _REGISTER.get(code >> 12, 0x01)
        self.emcy_sent.append(code)
        self.node.emcy.send(code, register)


class DriveWatch:
    """One thread calling :meth:`EmulatedDrive.watch` of several drives every ``interval`` [s]."""

    def __init__(self, drives: list[EmulatedDrive], interval: float = 0.002) -> None:
        self.drives = drives
        self.interval = interval
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="drive-watch", daemon=True)

    def start(self) -> "DriveWatch":
        self._thread.start()
        return self

    def _loop(self) -> None:
        while not self._stop.wait(self.interval):
            for drive in self.drives:
                drive.watch()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=1.0)
