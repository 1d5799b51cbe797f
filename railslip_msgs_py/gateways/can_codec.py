# SPDX-License-Identifier: Apache-2.0
"""The CAN side of the gateway, free of ROS: DBC frames <-> contract fields.

A :class:`CanCodec` is built from a DBC database (cantools) and a :class:`SignalMap` that says
which DBC signal carries which contract field for which axle. It

- decodes a received frame into contract fields (:meth:`CanCodec.decode`) or rejects it with a
  reason from :data:`REJECT_REASONS`, counted in :attr:`CanCodec.rejected` -- a rejected frame
  gives no field at all, so nothing the DBC did not send can reach the controller;
- encodes a torque command into the command frame of an axle (:meth:`CanCodec.encode_command`),
  with the alive counter and the checksum;
- tells which expected frames are missing (:meth:`CanCodec.missing`).

End-to-end protection (as safety-relevant frames carry it, cf. AUTOSAR E2E profile 1, simplified
and documented as ours): every frame has a 4-bit alive counter, +1 mod 16 per send, and a CRC-8
SAE J1850 (polynomial 0x1D, initial value 0xFF, final XOR 0xFF) in its checksum signal, computed
over the frame ID as two little-endian bytes followed by every data byte except the checksum's.
A receiver rejects a frame whose checksum fails (``checksum``) and one whose counter equals the
previous valid frame's (``alive_repeated``: a frozen sender); a counter that skips counts the lost
frames in ``alive_skipped`` but the frame is used.

Plausibility: a decoded physical value outside the DBC signal's [minimum, maximum] rejects the
whole frame (``out_of_range``); so does a non-finite one.

Times are seconds as floats on the receive side (python-can's ``Message.timestamp``) and integer
microseconds in the Sync frame's bus time.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import cantools

from railslip_control.models.motor_torque import CurrentToTorque

# contract fields a frame can carry ------------------------------------------------------------
VEHICLE_FIELDS = ("vehicle_velocity_m_s", "vehicle_acceleration_m_s2", "desired_slip", "desired_slip_rate_1_s",
                  "bus_time_us")
AXLE_FIELDS = ("wheel_speed_rad_s", "motor_current_q_a", "motor_current_d_a", "drive_status", "motor_torque_nm")
COMMAND_FIELD = "torque_command_nm"
# where wheel_speed's effort (T_N,i, the N-joint controller's torque_input: joint_effort) comes from
EFFORT_SOURCES = ("none", "motor_map", "signal")

REJECT_REASONS = {
    "unknown_id": "frame ID not in the DBC",
    "wrong_dlc": "data length differs from the DBC's",
    "checksum": "CRC-8 over ID and data does not match the checksum signal",
    "alive_repeated": "alive counter equal to the previous valid frame's (frozen sender)",
    "out_of_range": "a physical value outside the DBC signal's [minimum, maximum] or not finite",
    "error_frame": "a CAN error frame (the bus is in trouble: ERROR, reconnect)",
    "remote_frame": "a remote (RTR) frame: carries no data",
    "not_mapped": "a DBC frame no contract field is mapped from (another axle, our own commands)",
}

DRIVE_STATUS = {0: "off", 1: "ready", 2: "running", 3: "derated", 4: "fault"}
DEFAULT_DBC = "traction_drive.dbc"  # in the package's config/can/


class GatewayConfigError(ValueError):
    """The DBC file or the signal map is unusable; the message says what to change."""


# -- CRC-8 SAE J1850 ----------------------------------------------------------------------------
def _crc8_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


_CRC8 = _crc8_table()


def crc8_j1850(data: bytes | bytearray, crc: int = 0xFF) -> int:
    """CRC-8 SAE J1850: poly 0x1D, init 0xFF, xorout 0xFF (check value of b"123456789": 0x4B)."""
    for byte in data:
        crc = _CRC8[crc ^ byte]
    return crc ^ 0xFF


SAMPLE_TIME_SIGNAL = "SampleTime"


def sample_time_us(stamp_ns: int) -> int:
    """A stamp as the command frame's SampleTime: microseconds modulo 2^24 (wraps every 16.8 s)."""
    return (int(stamp_ns) // 1000) % (1 << 24)


def checksum_ok(frame_id: int, data: bytes) -> bool:
    """The end-to-end checksum rule: CRC-8 of the ID (2 bytes, little-endian) and data[:-1] == data[-1]."""
    return len(data) > 0 and crc8_j1850(frame_id.to_bytes(2, "little") + bytes(data[:-1])) == data[-1]


def alive_step(last: int | None, alive: int) -> int | None:
    """Frames lost between two valid frames with counters last and alive (0 = none lost), or None
    when the counter repeated (the frame is not to be used)."""
    if last is None:
        return 0
    step = (alive - last) % 16
    return None if step == 0 else step - 1


# -- the map ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SignalRef:
    message: str
    signal: str

    @classmethod
    def parse(cls, text: str, axle_index: int | None = None) -> "SignalRef | None":
        """``"Message.Signal"`` with ``{n}`` replaced by the DBC axle index; "" means not mapped."""
        if not text:
            return None
        if axle_index is not None:
            text = text.replace("{n}", str(axle_index))
        message, sep, signal = text.partition(".")
        if not sep or not message or not signal:
            raise GatewayConfigError(f"signal reference {text!r} must be 'Message.Signal'")
        return cls(message, signal)

    def __str__(self) -> str:
        return f"{self.message}.{self.signal}"


@dataclass(frozen=True)
class AxleMap:
    joint: str  # JointState name in wheel_speed / torque_command
    namespace: str  # ROS namespace of the axle's controller ("" = the gateway's own)
    signals: dict[str, SignalRef]  # AXLE_FIELDS -> signal (absent = not on the bus)
    command: SignalRef


@dataclass(frozen=True)
class SignalMap:
    """Which DBC signal carries which contract field. ``vehicle`` fields are shared by all axles."""

    vehicle: dict[str, SignalRef]
    axles: tuple[AxleMap, ...]
    alive_signal: str = "Alive"
    checksum_signal: str = "Checksum"
    checksum: str = "crc8_j1850"  # or "none"
    effort: str = "none"  # EFFORT_SOURCES: what wheel_speed's effort carries

    @classmethod
    def from_patterns(cls, joints, namespaces, dbc_indices, patterns: dict[str, str], alive_signal="Alive",
                      checksum_signal="Checksum", checksum="crc8_j1850", effort="none") -> "SignalMap":
        """Build the map from the gateway's parameters: one pattern per field, ``{n}`` = DBC axle index.

        ``namespaces`` has one entry per joint, or one entry for every joint: the joints then share
        one ``torque_command`` (one controller serving them, ``joints: [...]``), which needs
        ``effort`` other than ``none`` (that controller takes T_N,i from wheel_speed's effort)."""
        joints = list(joints)
        namespaces = list(namespaces) or [""] * len(joints)
        dbc_indices = list(dbc_indices) or list(range(1, len(joints) + 1))
        if not joints:
            raise GatewayConfigError("axles.joints must name at least one axle")
        if len(set(joints)) != len(joints):
            raise GatewayConfigError(f"axles.joints has duplicates: {joints}")
        if effort not in EFFORT_SOURCES:
            raise GatewayConfigError(f"wheel_speed_effort must be one of {EFFORT_SOURCES}, got {effort!r}")
        if len(namespaces) == 1 and len(joints) > 1:
            namespaces = namespaces * len(joints)  # one namespace for every joint: one controller serves them
        if len(namespaces) != len(joints) or len(dbc_indices) != len(joints):
            raise GatewayConfigError(f"axles.namespaces ({len(namespaces)}) and axles.dbc_index ({len(dbc_indices)}) "
                                     f"must have one entry per joint ({len(joints)})")
        if len(set(namespaces)) != len(namespaces) and effort == "none":
            raise GatewayConfigError("axles sharing a namespace share one controller (joints: [...], torque_input: "
                                     "joint_effort), which needs T_N,i in wheel_speed's effort: set "
                                     "wheel_speed_effort to motor_map or signal, or give each axle its own "
                                     f"namespace (one controller per axle): axles.namespaces = {namespaces}")
        unknown = sorted(set(patterns) - set(VEHICLE_FIELDS) - set(AXLE_FIELDS) - {COMMAND_FIELD})
        if unknown:
            raise GatewayConfigError(f"unknown contract field(s) in the map: {', '.join(unknown)}")
        vehicle = {f: ref for f in VEHICLE_FIELDS if (ref := SignalRef.parse(patterns.get(f, "")))}
        axles = []
        for joint, ns, idx in zip(joints, namespaces, dbc_indices):
            signals = {f: ref for f in AXLE_FIELDS if (ref := SignalRef.parse(patterns.get(f, ""), int(idx)))}
            command = SignalRef.parse(patterns.get(COMMAND_FIELD, ""), int(idx))
            if command is None:
                raise GatewayConfigError(f"map.{COMMAND_FIELD} must name the command signal")
            axles.append(AxleMap(joint, ns.strip("/"), signals, command))
        # i_q: the per-axle controller's motor_current, or the motor map's input; a drive that reports
        # its torque (wheel_speed_effort signal) need not report currents
        for required in ("wheel_speed_rad_s",) + (() if effort == "signal" else ("motor_current_q_a",)):
            if any(required not in a.signals for a in axles):
                raise GatewayConfigError(f"map.{required} must be mapped for every axle")
        if "vehicle_velocity_m_s" not in vehicle:
            raise GatewayConfigError("map.vehicle_velocity_m_s must be mapped")
        if effort == "signal" and any("motor_torque_nm" not in a.signals for a in axles):
            raise GatewayConfigError("wheel_speed_effort signal needs map.motor_torque_nm (the drive's reported "
                                     "torque T_N at the wheel) for every axle")
        # T_N,i must come from the wheel speed's own frame: a torque of another frame would be an older one
        source = {"motor_map": "motor_current_q_a", "signal": "motor_torque_nm"}.get(effort)
        for a in axles:
            if source and a.signals[source].message != a.signals["wheel_speed_rad_s"].message:
                raise GatewayConfigError(f"wheel_speed_effort {effort}: map.{source} ({a.signals[source]}) must be in "
                                         f"the wheel speed's frame ({a.signals['wheel_speed_rad_s'].message}): "
                                         "the effort is that cycle's T_N, never a held one")
        return cls(vehicle, tuple(axles), alive_signal, checksum_signal, checksum, effort)

    def groups(self) -> dict[str, tuple[int, ...]]:
        """namespace -> the axles (indices into ``axles``) whose torque_command comes on it."""
        out: dict[str, list[int]] = {}
        for i, a in enumerate(self.axles):
            out.setdefault(a.namespace, []).append(i)
        return {ns: tuple(idx) for ns, idx in out.items()}


# -- decoded frames -----------------------------------------------------------------------------
@dataclass(frozen=True)
class DecodedFrame:
    """A frame that passed every check: its contract fields. ``axle`` is the index into
    ``SignalMap.axles`` for axle fields, None for vehicle fields."""

    name: str
    timestamp_s: float
    vehicle: dict[str, float]
    axle: int | None
    axle_fields: dict[str, float]


class ReportedTorque:
    """T_N,i, the motor torque at the wheel [N m] each axle's drive reports, for wheel_speed's
    ``effort`` (the N-joint controller's ``torque_input: joint_effort``), from the axle's
    wheel-speed frame of this cycle -- never a held value:

    - ``signal``: the frame's ``motor_torque_nm`` signal (the drive reports a torque);
    - ``motor_map``: the drive reports currents: T_N = the motor map of the frame's i_q and the
      axle's i_d (:class:`railslip_control.models.motor_torque.CurrentToTorque`, the one map the
      controller uses with ``torque_input: motor_current``, built from the same ``motor.*``
      parameters, so both wirings see the same T_N). i_d not mapped: 0. i_d in the same frame: that
      value. i_d from a slower frame (the shipped DBC's Status, 10 ms): its latest valid value while
      that frame is not missing (no older than ``current_d_max_age_s``), else no torque -- except
      for the ``linear`` map, which does not use i_d;
    - ``none``: no effort (the per-axle wiring).

    :meth:`torque_nm` returns (T_N or None, the reason when None)."""

    def __init__(self, source: str, motor: CurrentToTorque | None, n_axles: int,
                 current_d_max_age_s: float = math.inf) -> None:
        if source not in EFFORT_SOURCES:
            raise GatewayConfigError(f"wheel_speed_effort must be one of {EFFORT_SOURCES}, got {source!r}")
        if source == "motor_map" and motor is None:
            raise GatewayConfigError("wheel_speed_effort motor_map needs the motor map (motor.*)")
        self.source, self.motor = source, motor
        self.current_d_max_age_s = current_d_max_age_s
        self._d: list[tuple[float, float] | None] = [None] * n_axles  # (i_d [A], receive time [s])

    @property
    def enabled(self) -> bool:
        return self.source != "none"

    def on_current_d(self, axle: int, i_d_a: float, timestamp_s: float) -> None:
        """A valid i_d of ``axle`` from a frame other than its wheel speed's."""
        self._d[axle] = (float(i_d_a), timestamp_s)

    def torque_nm(self, axle: int, fields: dict[str, float], timestamp_s: float,
                  d_mapped: bool = True) -> tuple[float | None, str]:
        """T_N,i from the wheel-speed frame's ``fields`` (received at ``timestamp_s``)."""
        if self.source == "signal":
            return fields["motor_torque_nm"], ""
        if self.source != "motor_map":
            return None, "no_effort_source"
        i_q = fields["motor_current_q_a"]
        if "motor_current_d_a" in fields or not d_mapped:
            i_d = fields.get("motor_current_d_a", 0.0)
        elif self.motor.motor_type == "linear":
            i_d = 0.0  # the linear map does not use i_d
        else:
            latest = self._d[axle]
            if latest is None:
                return None, "current_d_never_received"
            if timestamp_s - latest[1] > self.current_d_max_age_s:
                return None, "current_d_stale"
            i_d = latest[0]
        torque = self.motor.torque_nm(i_q, i_d)
        return (torque, "") if math.isfinite(torque) else (None, "torque_not_finite")


@dataclass
class _Expected:
    name: str
    cycle_s: float
    last_s: float | None = None


class Backoff:
    """Reconnect delays: initial_s, doubling, capped at max_s; ``reset()`` after a good frame."""

    def __init__(self, initial_s: float = 0.1, max_s: float = 5.0) -> None:
        if not (0.0 < initial_s <= max_s):
            raise GatewayConfigError(f"reconnect delays need 0 < initial_s <= max_s, got {initial_s}, {max_s}")
        self.initial_s, self.max_s = initial_s, max_s
        self.attempts = 0

    def next_delay_s(self) -> float:
        delay = min(self.max_s, self.initial_s * 2.0 ** self.attempts)
        self.attempts += 1
        return delay

    def reset(self) -> None:
        self.attempts = 0


def dbc_path(name: str | Path | None = None) -> Path:
    """A DBC file by path, or by bare name in the package's config/can/ (checkout or install)."""
    path = Path(name or DEFAULT_DBC)
    if not path.is_absolute() and path.parent == Path(".") and not path.exists():
        from railslip_control.paths import config_dir

        path = config_dir() / "can" / path
    return path


def load_dbc(name: str | Path | None = None):
    """The cantools database of a DBC file (see :func:`dbc_path`); GatewayConfigError if unusable."""
    path = dbc_path(name)
    try:
        return cantools.database.load_file(str(path))
    except FileNotFoundError:
        raise GatewayConfigError(f"DBC file {path} not found") from None
    except Exception as exc:  # cantools raises its own parse errors
        raise GatewayConfigError(f"DBC file {path} does not parse: {exc}") from None


class CanCodec:
    """DBC <-> contract fields with the end-to-end and plausibility checks (see the module doc)."""

    def __init__(self, db, signal_map: SignalMap, missing_after_cycles: float = 3.0) -> None:
        self.db = db
        self.map = signal_map
        self.rejected: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))  # reason -> frame -> n
        self.alive_skipped: dict[str, int] = defaultdict(int)
        self.accepted: dict[str, int] = defaultdict(int)
        self._last_alive: dict[str, int] = {}
        self._tx_alive: dict[int, int] = {}
        self._by_id = {m.frame_id: m for m in db.messages}
        # frame name -> [(None, field, signal) | (axle index, field, signal)]
        self._routes: dict[str, list[tuple[int | None, str, str]]] = defaultdict(list)
        for f, ref in signal_map.vehicle.items():
            self._routes[self._check(ref).name].append((None, f, ref.signal))
        for i, axle in enumerate(signal_map.axles):
            for f, ref in axle.signals.items():
                self._routes[self._check(ref).name].append((i, f, ref.signal))
        for name, routes in self._routes.items():
            axles = {i for i, _, _ in routes if i is not None}
            if len(axles) > 1 or (axles and any(i is None for i, _, _ in routes)):
                raise GatewayConfigError(f"frame {name} carries fields of several axles or of an axle and the "
                                         "vehicle: one frame, one axle (or the vehicle)")
        self._commands = [self._check(a.command) for a in signal_map.axles]
        self._command_signals = [{sig.name for sig in m.signals} for m in self._commands]
        self.expected = {}
        for name in self._routes:
            cycle_ms = self.db.get_message_by_name(name).cycle_time
            if cycle_ms:
                self.expected[name] = _Expected(name, missing_after_cycles * cycle_ms * 1e-3)

    def _check(self, ref: SignalRef):
        try:
            message = self.db.get_message_by_name(ref.message)
        except KeyError:
            raise GatewayConfigError(f"the DBC has no frame {ref.message!r} (mapped as {ref})") from None
        names = {s.name for s in message.signals}
        if ref.signal not in names:
            raise GatewayConfigError(f"frame {ref.message} has no signal {ref.signal!r} (it has {sorted(names)})")
        if self.map.checksum != "none":
            for e2e in (self.map.alive_signal, self.map.checksum_signal):
                if e2e not in names:
                    raise GatewayConfigError(f"frame {ref.message} has no {e2e!r} signal for the end-to-end check "
                                             "(set e2e.checksum to none for a bus without one)")
            crc = message.get_signal_by_name(self.map.checksum_signal)
            if crc.start != 8 * (message.length - 1) or crc.length != 8:
                raise GatewayConfigError(f"{ref.message}.{self.map.checksum_signal} must be the last byte")
        return message

    # -- receive --------------------------------------------------------------------------------
    def _reject(self, reason: str, name: str) -> None:
        self.rejected[reason][name] += 1

    def decode(self, arbitration_id: int, data: bytes, timestamp_s: float, is_error_frame: bool = False,
               is_remote_frame: bool = False) -> DecodedFrame | None:
        """The frame's contract fields, or None (counted by reason) if it must not be used."""
        if is_error_frame:
            self._reject("error_frame", f"0x{arbitration_id:X}")
            return None
        message = self._by_id.get(arbitration_id)
        if message is None:
            self._reject("unknown_id", f"0x{arbitration_id:X}")
            return None
        name = message.name
        if is_remote_frame:
            self._reject("remote_frame", name)
            return None
        routes = self._routes.get(name)
        if routes is None:
            self._reject("not_mapped", name)
            return None
        if len(data) != message.length:
            self._reject("wrong_dlc", name)
            return None
        data = bytes(data)
        if self.map.checksum != "none" and not checksum_ok(arbitration_id, data):
            self._reject("checksum", name)
            return None
        try:
            values = message.decode(data, decode_choices=False)
        except Exception:  # a bit pattern cantools cannot decode
            self._reject("out_of_range", name)
            return None
        for sig in message.signals:
            v = values[sig.name]
            if not math.isfinite(v) or (sig.minimum is not None and v < sig.minimum) or (
                    sig.maximum is not None and v > sig.maximum):
                self._reject("out_of_range", name)
                return None
        if self.map.checksum != "none":
            alive = int(values[self.map.alive_signal])
            lost = alive_step(self._last_alive.get(name), alive)
            if lost is None:
                self._reject("alive_repeated", name)
                return None
            self.alive_skipped[name] += lost
            self._last_alive[name] = alive
        self.accepted[name] += 1
        expected = self.expected.get(name)
        if expected is not None:
            expected.last_s = timestamp_s
        vehicle: dict[str, float] = {}
        axle_fields: dict[str, float] = {}
        axle = None
        for i, f, signal in routes:
            if i is None:
                vehicle[f] = float(values[signal])
            else:
                axle, axle_fields[f] = i, float(values[signal])
        return DecodedFrame(name, timestamp_s, vehicle, axle, axle_fields)

    def missing(self, now_s: float) -> list[tuple[str, float | None]]:
        """Expected frames not received for more than ``missing_after_cycles`` cycles: (name, age_s
        or None when never seen)."""
        out = []
        for e in self.expected.values():
            age = None if e.last_s is None else now_s - e.last_s
            if age is None or age > e.cycle_s:
                out.append((e.name, age))
        return out

    def rejected_total(self) -> int:
        return sum(sum(per.values()) for per in self.rejected.values())

    # -- send -----------------------------------------------------------------------------------
    def encode_command(self, axle: int, torque_nm: float, stamp_ns: int | None = None) -> tuple[int, bytes]:
        """The command frame of axle ``axle`` (index into the map) for torque_nm; ValueError if the
        value is not finite or outside the DBC signal's range (nothing is sent then). With a
        ``SampleTime`` signal in the frame, the command's stamp goes there (us modulo 2^24)."""
        message = self._commands[axle]
        values = {self.map.axles[axle].command.signal: torque_nm}
        if stamp_ns is not None and SAMPLE_TIME_SIGNAL in self._command_signals[axle]:
            values[SAMPLE_TIME_SIGNAL] = sample_time_us(stamp_ns)
        return encode_frame(message, values, self._tx_alive, self.map.alive_signal, self.map.checksum_signal,
                            self.map.checksum)


def encode_frame(message, values: dict[str, float], alive_state: dict[int, int], alive_signal: str = "Alive",
                 checksum_signal: str = "Checksum", checksum: str = "crc8_j1850") -> tuple[int, bytes]:
    """Encode one frame (other signals 0), with the next alive counter of its ID and its checksum.
    The sender side of the end-to-end rule; the drive simulator uses it too."""
    for name, v in values.items():
        sig = message.get_signal_by_name(name)
        if not math.isfinite(v) or (sig.minimum is not None and v < sig.minimum) or (
                sig.maximum is not None and v > sig.maximum):
            raise ValueError(f"{message.name}.{name} = {v!r} is outside [{sig.minimum}, {sig.maximum}] {sig.unit or ''}")
    full = {s.name: 0 for s in message.signals}
    full.update(values)
    if checksum != "none":
        alive = (alive_state.get(message.frame_id, -1) + 1) % 16
        alive_state[message.frame_id] = alive
        full[alive_signal] = alive
    data = bytearray(message.encode(full, scaling=True, strict=False))
    if checksum != "none":
        data[-1] = crc8_j1850(message.frame_id.to_bytes(2, "little") + bytes(data[:-1]))
    return message.frame_id, bytes(data)


def classic_bus_load(db, frames_per_s: dict[str, float], bitrate: int) -> float:
    """Fraction of a classic CAN bus the given frame rates use: worst-case bits of a standard-ID
    frame with n data bytes are 47 + 8n + floor((34 + 8n - 1)/4) (stuff bits), as in the CAN
    timing analysis literature (Davis et al. 2007)."""
    bits = 0.0
    for name, rate in frames_per_s.items():
        n = db.get_message_by_name(name).length
        bits += rate * (47 + 8 * n + (34 + 8 * n - 1) // 4)
    return bits / bitrate


@dataclass
class CommandScheduler:
    """When to send an axle's command frame. rate_hz 0: once per torque_command received. rate_hz
    > 0: cyclically, the latest command, while it is younger than timeout_s; after that nothing is
    sent (the drive's own alive-counter watchdog then acts) -- the gateway never invents a torque."""

    rate_hz: float = 0.0
    timeout_s: float = 0.05
    latest: dict[int, tuple[float, float]] = field(default_factory=dict)  # axle -> (torque, received_s)
    timed_out: set = field(default_factory=set)

    def on_command(self, axle: int, torque_nm: float, now_s: float) -> bool:
        """Record a command; True if it is to be sent now (event mode)."""
        self.latest[axle] = (torque_nm, now_s)
        self.timed_out.discard(axle)
        return self.rate_hz == 0.0

    def due(self, now_s: float) -> list[tuple[int, float]]:
        """Cyclic mode: the (axle, torque) frames to send at this tick."""
        out = []
        for axle, (torque, received) in self.latest.items():
            if now_s - received <= self.timeout_s:
                out.append((axle, torque))
            else:
                self.timed_out.add(axle)
        return out
