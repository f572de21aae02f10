"""RunData: the signals of one closed-loop run as named 1-D numpy arrays (SI units).

The controller's signals share one time base t [s] (the controller's samples): set-point r
[rad], measured position y [rad], velocity estimate v_hat [rad/s], disturbance estimate d_hat
[A], applied (saturated) control u [A] and mode (ControllerState MODE_* values). The true
motor state, when known, is on its own time base (:class:`MotorData`). NaN marks a signal a
source did not record (e.g. d_hat of a bag holding only encoder and set-point topics).

Sources: :meth:`RunData.from_trace` (the offline core's ``Trace``; y is by default the
encoder reading y_meas, as a ControllerState's ``position``) and :meth:`RunData.from_bag` (a rosbag2 MCAP bag;
topics and field paths chosen by :class:`BagTopics`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ptos_servo.analysis import bag_fields
from ptos_servo.errors import ParameterError, TopicNotFoundError

#: RunData signal -> ptos_msgs/ControllerState field.
CONTROLLER_FIELDS: Mapping[str, str] = {
    "r": "setpoint", "y": "position", "v_hat": "velocity_estimate",
    "d_hat": "disturbance_estimate", "u": "u_applied", "mode": "mode",
}
#: MotorData signal -> ptos_msgs/MotorState field.
MOTOR_FIELDS: Mapping[str, str] = {
    "speed": "speed", "iq": "iq", "id": "id", "uq": "uq", "ud": "ud", "load_torque": "load_torque",
}


def _series(name: str, values: Any, n: int | None) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.ndim != 1:
        raise ParameterError(f"{name} must be 1-D, got shape {array.shape}")
    if n is not None and array.size != n:
        raise ParameterError(f"{name} has {array.size} samples, the time base {n}")
    return array


def _time_base(name: str, values: Any) -> np.ndarray:
    t = _series(name, values, None)
    if t.size == 0 or not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0.0):
        raise ParameterError(f"{name} must be a non-empty, finite, non-decreasing time base [s]")
    return t


@dataclass(frozen=True, eq=False)
class MotorData:
    """True motor state on its own time base t [s]: speed [rad/s]; optionally dq currents
    iq, id [A], dq voltages uq, ud [V] and load torque T_L [N·m] (None when not recorded)."""

    t: np.ndarray
    speed: np.ndarray
    iq: np.ndarray | None = None
    id: np.ndarray | None = None
    uq: np.ndarray | None = None
    ud: np.ndarray | None = None
    load_torque: np.ndarray | None = None

    def __post_init__(self) -> None:
        t = _time_base("motor t", self.t)
        object.__setattr__(self, "t", t)
        for f in fields(self)[1:]:
            value = getattr(self, f.name)
            if value is not None:
                object.__setattr__(self, f.name, _series(f"motor {f.name}", value, t.size))

    def window(self, t0: float, t1: float) -> MotorData:
        """The samples with t0 <= t <= t1 [s]."""
        keep = (self.t >= t0) & (self.t <= t1)
        kept: dict[str, Any] = {f.name: (None if getattr(self, f.name) is None else getattr(self, f.name)[keep])
                                for f in fields(self)}
        return MotorData(**kept)

    @property
    def has_dq(self) -> bool:
        """Whether the dq currents and voltages were recorded (Fig. 13)."""
        return all(getattr(self, n) is not None for n in ("iq", "id", "uq", "ud"))


@dataclass(frozen=True, eq=False)
class RunData:
    """One run's controller signals on the common time base ``t`` (see the module docstring)."""

    t: np.ndarray
    r: np.ndarray
    y: np.ndarray
    v_hat: np.ndarray
    d_hat: np.ndarray
    u: np.ndarray
    mode: np.ndarray
    motor: MotorData | None = None
    label: str = field(default="")

    def __post_init__(self) -> None:
        t = _time_base("t", self.t)
        object.__setattr__(self, "t", t)
        for name in ("r", "y", "v_hat", "d_hat", "u", "mode"):
            object.__setattr__(self, name, _series(name, getattr(self, name), t.size))

    def __len__(self) -> int:
        return int(self.t.size)

    def window(self, t0: float, t1: float) -> RunData:
        """The part of the run with t0 <= t <= t1 [s] (same time origin), e.g. to leave out
        what a recording holds before the experiment and after it (the shutdown command)."""
        keep = (self.t >= t0) & (self.t <= t1)
        return RunData(t=self.t[keep], r=self.r[keep], y=self.y[keep], v_hat=self.v_hat[keep],
                       d_hat=self.d_hat[keep], u=self.u[keep], mode=self.mode[keep],
                       motor=None if self.motor is None else self.motor.window(t0, t1),
                       label=self.label)

    @property
    def speed(self) -> tuple[np.ndarray, np.ndarray]:
        """(time [s], speed [rad/s]): the true speed when recorded, else the estimate v_hat."""
        if self.motor is not None:
            return self.motor.t, self.motor.speed
        return self.t, self.v_hat

    @classmethod
    def from_trace(cls, trace: Any, label: str = "", position: str = "y_meas") -> RunData:
        """From the offline core's ``Trace`` (t, r, v_hat, d_hat, u, mode; true speed v).

        ``position``: ``"y_meas"`` (the encoder reading, as a bag's ControllerState holds) or
        ``"y"`` (the true position, as ``ptos offline`` measures); equal without quantisation.
        """
        if position not in ("y_meas", "y"):
            raise ParameterError(f"position = {position!r} is not one of 'y_meas', 'y'")
        motor = MotorData(t=trace.t, speed=trace.v)
        return cls(t=trace.t, r=trace.r, y=getattr(trace, position), v_hat=trace.v_hat,
                   d_hat=trace.d_hat, u=trace.u, mode=trace.mode, motor=motor, label=label)

    @classmethod
    def from_bag(cls, path: str | Path, topics: BagTopics | None = None,
                 label: str | None = None) -> RunData:
        """Read a run from a bag; ``label`` defaults to the bag's name.

        Raises BagError for an unreadable bag, TopicNotFoundError when it lacks the topics
        ``topics`` asks for (the message lists the topics it has).
        """
        topics = topics or BagTopics()
        path = Path(path)
        return topics.load(path, path.stem if label is None else label)


@dataclass(frozen=True)
class BagTopics:
    """Which topics and fields of a bag make a run.

    Attributes:
        controller: ControllerState-like topic (None: none); its ``controller_fields`` give r,
            y, v_hat, d_hat, u, mode. The time base is this topic's, else the encoder's.
        motor: MotorState-like topic for the true state (None or absent: not used);
            ``motor_fields`` give speed, iq, id, uq, ud, load_torque.
        encoder: position topic (e.g. sensor_msgs/JointState); replaces the controller's y
            (linearly interpolated onto the time base). Without a controller topic, v_hat is the
            finite-difference derivative of the position and d_hat, u are NaN.
        setpoint: set-point topic (e.g. std_msgs/Float64); replaces r, held from each message
            to the next (NaN before the first one).
    """

    controller: str | None = "controller_state"
    motor: str | None = "motor_state"
    encoder: str | None = None
    encoder_field: str = "position[0]"
    setpoint: str | None = None
    setpoint_field: str = "data"
    controller_fields: Mapping[str, str] = field(default_factory=lambda: dict(CONTROLLER_FIELDS))
    motor_fields: Mapping[str, str] = field(default_factory=lambda: dict(MOTOR_FIELDS))

    def __post_init__(self) -> None:
        for name, mapping, allowed in (("controller_fields", self.controller_fields,
                                        CONTROLLER_FIELDS), ("motor_fields", self.motor_fields,
                                                             MOTOR_FIELDS)):
            unknown = set(mapping) - set(allowed)
            if unknown:
                raise ParameterError(f"{name}: unknown signals {sorted(unknown)}; allowed "
                                     f"{sorted(allowed)}")

    def load(self, path: Path, label: str) -> RunData:
        """Read the selected topics of the bag at ``path`` into a RunData."""
        bag = bag_fields.open_bag(path)
        available = bag_fields.list_topics(bag)
        controller = self._pick(path, self.controller, available,
                                required=self.encoder is None)
        encoder = self._pick(path, self.encoder, available, required=True)
        setpoint = self._pick(path, self.setpoint, available, required=True)
        if controller is None and setpoint is None:
            raise TopicNotFoundError(f"{path}: no set-point: give a controller or set-point topic")
        motor = self._pick(path, self.motor, available, required=False)
        requests: dict[str, list[str]] = {}
        if controller is not None:
            requests[controller] = [self.controller_fields.get(k, v)
                                    for k, v in CONTROLLER_FIELDS.items()]
        if encoder is not None:
            requests.setdefault(encoder, []).append(self.encoder_field)
        if setpoint is not None:
            requests.setdefault(setpoint, []).append(self.setpoint_field)
        if motor is not None:
            requests.setdefault(motor, []).extend(self.motor_fields.get(k, v)
                                                  for k, v in MOTOR_FIELDS.items())
        data = bag_fields.read_fields(bag, requests)
        base = data[controller if controller is not None else encoder]  # type: ignore[index]
        if base.stamp.size == 0:
            raise TopicNotFoundError(f"{path}: topic {base.topic!r} holds no messages")
        origin = int(base.stamp[0])

        def seconds(stamp: np.ndarray) -> np.ndarray:
            return (stamp - origin) * 1e-9

        t = seconds(base.stamp)
        nan = np.full(t.size, math.nan)
        signals: dict[str, np.ndarray] = {k: nan for k in CONTROLLER_FIELDS}
        if controller is not None:
            got = data[controller].fields
            signals = {k: got[self.controller_fields.get(k, v)] for k, v in CONTROLLER_FIELDS.items()}
        if encoder is not None:
            enc = data[encoder]
            y_enc = enc.fields[self.encoder_field]
            signals["y"] = np.interp(t, seconds(enc.stamp), y_enc)
            if controller is None:
                signals["v_hat"] = np.gradient(signals["y"], t) if t.size > 1 else nan
        if setpoint is not None:
            sp = data[setpoint]
            k = np.searchsorted(seconds(sp.stamp), t, side="right") - 1
            values = sp.fields[self.setpoint_field]
            signals["r"] = np.where(k >= 0, values[np.clip(k, 0, None)] if values.size else nan,
                                    math.nan)
        motor_data = None
        if motor is not None and data[motor].stamp.size:
            got = data[motor].fields
            motor_data = MotorData(t=seconds(data[motor].stamp),
                                   **{k: got[self.motor_fields.get(k, v)]
                                      for k, v in MOTOR_FIELDS.items()})
        return RunData(t=t, motor=motor_data, label=label, **signals)

    @staticmethod
    def _pick(path: Path, wanted: str | None, available: Mapping[str, str],
              required: bool) -> str | None:
        if wanted is None:
            return None
        if required:
            return bag_fields.require_topic(path, wanted, available)
        return bag_fields.resolve_topic(wanted, available)
