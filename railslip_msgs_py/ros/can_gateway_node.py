# SPDX-License-Identifier: Apache-2.0
"""The CAN gateway as a ROS 2 node: ``ros2 run railslip can_gateway``.

Thin adapter around :class:`railslip_msgs_py.gateways.can_codec.CanCodec`: a reader thread takes
frames from the python-can bus, the codec checks and decodes them, and this node publishes the
contract's sensor topics per axle (``<namespace>/wheel_speed``, ``motor_current``,
``vehicle_velocity``, ``vehicle_acceleration``, ``desired_slip``); every ``torque_command`` it
receives goes out as the axle's command frame (or, with ``command_rate_hz`` > 0, the latest one
cyclically while it is fresh). Parameters: :mod:`railslip_msgs_py.gateways.can_parameters`.
docs/gateways.md has the rules (stamps, rates, faults) and the measured figures.

Faults:
- a frame that fails a check (unknown ID, DLC, checksum, repeated alive counter, out of range)
  is not published and is counted by reason in /diagnostics (WARN);
- a mapped frame not seen for ``missing_after_cycles`` cycles is named in /diagnostics (ERROR) and
  in the log; nothing is published in its place, so the controller's staleness rules act;
- an error frame or a bus exception (bus-off, interface down): ERROR, the bus is closed and
  reopened with a doubling back-off (``reconnect.*``);
- on shutdown a 0 N m command frame is sent for every commanded axle.
"""

from __future__ import annotations

import math
import sys
import threading
import time

import can
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped, TwistStamped, Vector3Stamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from railslip_msgs_py.contract import messages as C
from railslip_msgs_py.gateways import can_parameters as GP
from railslip_msgs_py.gateways.can_codec import (
    DRIVE_STATUS,
    Backoff,
    CanCodec,
    CommandScheduler,
    DecodedFrame,
    GatewayConfigError,
    ReportedTorque,
    SignalMap,
    load_dbc,
)
from railslip_msgs_py.ros.qos import control_qos, sample_qos
from railslip_msgs_py.ros import node_main
from railslip_msgs_py.ros.node_main import run_node
from railslip_msgs_py.ros.parameters import declare_values

RECV_TIMEOUT_S = 0.05


def _topic(namespace: str, name: str) -> str:
    namespace = namespace.strip("/")
    return f"/{namespace}/{name}" if namespace else name


def open_bus(interface: str, channel: str, bitrate: int) -> can.BusABC:
    """The python-can bus; GatewayConfigError with the interface, channel and a hint if it fails."""
    kwargs = {} if interface in ("socketcan", "virtual") else {"bitrate": bitrate}
    try:
        return can.Bus(interface=interface, channel=channel, **kwargs)
    except (OSError, can.CanError, ValueError, ImportError) as exc:
        hint = ""
        if interface == "socketcan":
            hint = (f" (is {channel} up? on a vehicle: ip link set {channel} up type can bitrate {bitrate}; "
                    f"for tests: modprobe vcan && ip link add dev {channel} type vcan && ip link set {channel} up)")
        raise GatewayConfigError(f"cannot open CAN interface {interface!r} channel {channel!r}: {exc}{hint}") from None


class CanGatewayNode(Node):
    def __init__(self, **node_kwargs) -> None:
        super().__init__(GP.CAN_GATEWAY_NODE, **node_kwargs)
        values = declare_values(self, GP.CAN_GATEWAY_PARAMETERS, GP.validate)
        self.values = values
        try:
            self.db = load_dbc(values["dbc_file"])
            self.map = SignalMap.from_patterns(
                values["axles.joints"], values["axles.namespaces"], values["axles.dbc_index"], GP.patterns(values),
                values["e2e.alive_signal"], values["e2e.checksum_signal"], values["e2e.checksum"],
                values["wheel_speed_effort"])
            self.codec = CanCodec(self.db, self.map, float(values["missing_after_cycles"]))
            self.effort = self._reported_torque(values)
            self.bus = open_bus(values["bus.interface"], values["bus.channel"], int(values["bus.bitrate"]))
        except GatewayConfigError as exc:
            raise SystemExit(str(exc)) from None
        self.bus_lock = threading.Lock()
        self.count_lock = threading.Lock()
        self.bus_state = "up"
        self.bus_problem = ""
        self.reconnects = 0
        self.error_events = 0
        self.backoff = Backoff(float(values["reconnect.initial_s"]), float(values["reconnect.max_s"]))
        self.stamp_source = values["stamp_source"]
        self.sync_stamp_ns: int | None = None
        self.used_since_sync: set[str] = set()
        self.not_published: dict[str, int] = {}
        self.published = 0
        self.drive_status: dict[str, str] = {}
        self.sent = [0] * len(self.map.axles)
        self.refused = [0] * len(self.map.axles)
        self.commanded: set[int] = set()
        self.command_stamp_ns: list[int | None] = [None] * len(self.map.axles)
        self.missing_now: set[str] = set()
        self._reported_errors = 0
        self._reported_rejected: dict[str, int] = {}
        self._reported_skips: dict[str, int] = {}
        self.scheduler = CommandScheduler(float(values["command_rate_hz"]), float(values["command_timeout_s"]))
        self.frame_handler_s = 0.0  # time spent from frame to published messages (benchmark)
        self.frame_handler_cpu_s = 0.0  # the same in CPU time of the handling thread
        self.frames_handled = 0
        self.lag_samples: list[float] | None = None  # a list: receive-to-handled lag [s] per frame (benchmark)

        qos = sample_qos(values["sensor_qos_reliability"])  # a recorder that falls behind still gets every sample
        self.diag_pub = self.create_publisher(DiagnosticArray, C.DIAGNOSTICS, 10)
        self.clock_pub = self.create_publisher(ClockMsg, C.CLOCK, sample_qos()) if values["publish_clock"] else None
        vehicle = values["vehicle_namespace"].strip("/")
        self.velocity_pub = self.create_publisher(TwistStamped, _topic(vehicle, C.VEHICLE_VELOCITY), qos)
        self.accel_pub = self.create_publisher(AccelStamped, _topic(vehicle, C.VEHICLE_ACCELERATION), qos)
        self.slip_pub = self.create_publisher(Vector3Stamped, _topic(vehicle, C.DESIRED_SLIP), qos)
        self.wheel_pub = self.create_publisher(JointState, _topic(vehicle, C.WHEEL_SPEED), qos)
        self.pending_wheel: dict[str, float] = {}  # joint -> rad/s of the cycle being collected
        self.pending_stamp_ns = 0
        self.current_pubs = []
        self.latest_d = [0.0] * len(self.map.axles)  # i_d may come in a slower frame than i_q
        groups = self.map.groups()
        for i, axle in enumerate(self.map.axles):
            ns = f"{vehicle}/{axle.namespace}".strip("/")
            # motor_current carries one drive's current: only for an axle alone in its namespace
            alone = len(groups[axle.namespace]) == 1
            self.current_pubs.append(self.create_publisher(Vector3Stamped, _topic(ns, C.MOTOR_CURRENT), qos)
                                     if alone else None)
        for namespace, axles in groups.items():  # one torque_command per namespace: its joints' commands
            ns = f"{vehicle}/{namespace}".strip("/")
            callback = self._on_torque_command(axles[0]) if len(axles) == 1 else self._on_torque_commands(axles)
            self.create_subscription(JointState, _topic(ns, C.TORQUE_COMMAND), callback, control_qos())
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if self.scheduler.rate_hz > 0.0:
            self.create_timer(1.0 / self.scheduler.rate_hz, self.on_command_tick, clock=steady)
        self.create_timer(float(values["diagnostics_period_s"]), self.publish_diagnostics, clock=steady)
        self.create_timer(0.1, self.on_missing_watch, clock=steady)
        self.running = True
        self.reader = threading.Thread(target=self._read_loop, name="can_reader", daemon=True)
        self.reader.start()
        self.get_logger().info(
            f"{values['bus.interface']}:{values['bus.channel']}, DBC {values['dbc_file']}, axles "
            f"{', '.join(a.joint + (' in /' + a.namespace if a.namespace else '') for a in self.map.axles)}, "
            f"stamps from {self.stamp_source}"
            + (f", wheel_speed effort from {self.effort.source}" if self.effort.enabled else ""))

    def _reported_torque(self, values) -> ReportedTorque:
        """wheel_speed's effort source; i_d from a slower frame is usable while that frame is not missing."""
        source = values["wheel_speed_effort"]
        max_age = math.inf
        for axle in self.map.axles:
            ref = axle.signals.get("motor_current_d_a")
            if ref is not None and ref.message != axle.signals["wheel_speed_rad_s"].message:
                expected = self.codec.expected.get(ref.message)
                max_age = min(max_age, expected.cycle_s if expected is not None else math.inf)
        return ReportedTorque(source, GP.motor_map(values) if source == "motor_map" else None, len(self.map.axles),
                              max_age)

    # -- bus -> DDS -----------------------------------------------------------------------------
    def _read_loop(self) -> None:
        while self.running:
            bus = self.bus
            if bus is None:
                self._reconnect()
                continue
            try:
                msg = bus.recv(RECV_TIMEOUT_S)
            except (can.CanError, OSError, ValueError) as exc:
                if self.running:
                    self._bus_failed(f"receive failed: {exc}")
                continue
            if msg is None:
                continue
            if msg.is_error_frame:
                with self.count_lock:
                    self.codec.decode(msg.arbitration_id, msg.data, msg.timestamp, is_error_frame=True)
                self._bus_failed(f"error frame (0x{msg.arbitration_id:X}): bus-off or bus errors")
                continue
            self.handle_frame(msg)

    def handle_frame(self, msg: can.Message) -> None:
        if self.lag_samples is not None:
            self.lag_samples.append(time.time() - msg.timestamp)
        started, cpu = time.perf_counter(), time.thread_time()
        with self.count_lock:  # the counters grow here and are read by the diagnostics timer
            out = self.codec.decode(msg.arbitration_id, msg.data, msg.timestamp, is_remote_frame=msg.is_remote_frame)
            if out is not None:
                self.backoff.reset()
                self._publish(out, msg.timestamp)
        self.frame_handler_cpu_s += time.thread_time() - cpu
        self.frame_handler_s += time.perf_counter() - started
        self.frames_handled += 1

    def _node_ns_of(self, timestamp_s: float) -> int:
        """A receive time (python-can: seconds of the wall clock) on the node clock: now minus age."""
        age_ns = int((time.time() - timestamp_s) * 1e9)
        return self.get_clock().now().nanoseconds - max(0, age_ns)

    def _skip(self, reason: str) -> None:
        self.not_published[reason] = self.not_published.get(reason, 0) + 1

    def _publish(self, out: DecodedFrame, timestamp_s: float) -> None:
        if "bus_time_us" in out.vehicle:  # the Sync frame opens a cycle (and closes the last one)
            self._flush_wheel_speed()
            self.used_since_sync.clear()
            if self.stamp_source == "bus_time":
                self.sync_stamp_ns = int(out.vehicle["bus_time_us"]) * 1000
                if self.clock_pub is not None:
                    clock = ClockMsg()
                    clock.clock.sec, clock.clock.nanosec = divmod(self.sync_stamp_ns, 1_000_000_000)
                    self.clock_pub.publish(clock)
            else:
                self.sync_stamp_ns = self._node_ns_of(timestamp_s)
            if len(out.vehicle) == 1:
                return
        if self.stamp_source == "frame":
            stamp = self._node_ns_of(timestamp_s)
        else:  # one stamp per cycle: the Sync's; a frame seen twice in one cycle is not used again
            if self.sync_stamp_ns is None:
                self._skip("before_first_sync")
                return
            if out.name in self.used_since_sync:
                self._skip("second_in_cycle")
                return
            self.used_since_sync.add(out.name)
            stamp = self.sync_stamp_ns
        v = out.vehicle
        if "vehicle_velocity_m_s" in v:
            self.velocity_pub.publish(C.vehicle_velocity_msg(stamp, v["vehicle_velocity_m_s"]))
            self.published += 1
        if "vehicle_acceleration_m_s2" in v:
            self.accel_pub.publish(C.vehicle_acceleration_msg(stamp, v["vehicle_acceleration_m_s2"]))
            self.published += 1
        if "desired_slip" in v:
            self.slip_pub.publish(C.desired_slip_msg(stamp, v["desired_slip"], v.get("desired_slip_rate_1_s", 0.0)))
            self.published += 1
        if out.axle is not None:
            a = out.axle_fields
            axle = self.map.axles[out.axle]
            if "drive_status" in a:
                self.drive_status[axle.joint] = DRIVE_STATUS.get(int(a["drive_status"]), str(int(a["drive_status"])))
            if "motor_current_d_a" in a:
                self.latest_d[out.axle] = a["motor_current_d_a"]
                if "wheel_speed_rad_s" not in a:
                    self.effort.on_current_d(out.axle, a["motor_current_d_a"], timestamp_s)
            current_pub = self.current_pubs[out.axle]
            if "motor_current_q_a" in a and current_pub is not None:  # before wheel_speed: it triggers the step
                current_pub.publish(C.motor_current_msg(stamp, a["motor_current_q_a"], self.latest_d[out.axle]))
                self.published += 1
            if "wheel_speed_rad_s" in a:
                torque = None
                if self.effort.enabled:  # T_N,i of this frame, or the axle is left out (never a held torque)
                    torque, why = self.effort.torque_nm(out.axle, a, timestamp_s,
                                                        "motor_current_d_a" in axle.signals)
                    if torque is None:
                        self._skip(f"effort_unavailable.{why}")
                        self.get_logger().warning(f"{axle.joint}: no motor torque for wheel_speed's effort ({why}): "
                                                  "the axle is left out of this cycle", throttle_duration_sec=1.0)
                        return
                if axle.joint in self.pending_wheel:
                    self._flush_wheel_speed()  # no Sync came between: a new cycle began
                if not self.pending_wheel:  # the cycle's stamp: the Sync's, or the first frame's
                    self.pending_stamp_ns = stamp
                self.pending_wheel[axle.joint] = (a["wheel_speed_rad_s"], torque)
                if len(self.pending_wheel) == len(self.map.axles):
                    self._flush_wheel_speed()

    def _flush_wheel_speed(self) -> None:
        """One wheel_speed JointState per cycle with every axle that arrived, in the map's order."""
        if self.pending_wheel:
            joints = [a.joint for a in self.map.axles if a.joint in self.pending_wheel]
            speeds = [self.pending_wheel[j][0] for j in joints]
            torques = [self.pending_wheel[j][1] for j in joints] if self.effort.enabled else None
            self.wheel_pub.publish(C.wheel_speeds_msg(self.pending_stamp_ns, joints, speeds, torques))
            self.published += 1
            if len(joints) < len(self.map.axles):
                self._skip("wheel_speed_partial")
            self.pending_wheel = {}

    def _bus_failed(self, why: str) -> None:
        self.error_events += 1
        self.bus_problem = why
        self.get_logger().error(f"CAN {why}: closing the bus and reconnecting", throttle_duration_sec=1.0)
        with self.bus_lock:
            bus, self.bus, self.bus_state = self.bus, None, "reconnecting"
        if bus is not None:
            try:
                bus.shutdown()
            except Exception:  # noqa: BLE001 - a broken bus may fail to close; it is dropped either way
                pass

    def _reconnect(self) -> None:
        delay = self.backoff.next_delay_s()
        end = time.monotonic() + delay
        while self.running and time.monotonic() < end:
            time.sleep(min(0.02, delay))
        if not self.running:
            return
        v = self.values
        try:
            bus = open_bus(v["bus.interface"], v["bus.channel"], int(v["bus.bitrate"]))
        except GatewayConfigError as exc:
            self.bus_problem = str(exc)
            self.get_logger().error(f"{exc}; next try in {self.backoff.next_delay_s() / 2:.2f} s",
                                    throttle_duration_sec=1.0)
            return
        with self.bus_lock:
            self.bus, self.bus_state = bus, "up"
        self.reconnects += 1
        self.get_logger().warning(f"CAN bus reopened after {delay:.2f} s (reconnect {self.reconnects})")

    # -- DDS -> bus -----------------------------------------------------------------------------
    def _on_torque_command(self, axle: int):
        joint = self.map.axles[axle].joint

        def callback(msg: JointState) -> None:
            try:
                sample = C.torque_command_from_msg(msg, joint)
            except C.ContractError as exc:
                self.refused[axle] += 1
                self.get_logger().warning(str(exc), throttle_duration_sec=1.0)
                return
            if not math.isfinite(sample.value):
                self.refused[axle] += 1
                return
            self.command_stamp_ns[axle] = sample.stamp_ns
            if self.scheduler.on_command(axle, sample.value, time.monotonic()):
                self.send_command(axle, sample.value)
        return callback

    def _on_torque_commands(self, axles: tuple[int, ...]):
        """One torque_command for several joints (one controller serving them): each joint of
        this namespace that the message carries goes out as its axle's command frame; a joint the
        message leaves out gets none (a watchdog ramp carries only the joints whose watchdog runs)."""
        by_joint = {self.map.axles[i].joint: i for i in axles}

        def callback(msg: JointState) -> None:
            try:
                commands = C.torque_commands_from_msg(msg)
            except C.ContractError as exc:
                for axle in axles:
                    self.refused[axle] += 1
                self.get_logger().warning(str(exc), throttle_duration_sec=1.0)
                return
            stamp = C.stamp_ns(msg)
            for joint, torque in commands.items():
                axle = by_joint.get(joint)
                if axle is None:
                    continue  # another controller's joint
                if not math.isfinite(torque):
                    self.refused[axle] += 1
                    continue
                self.command_stamp_ns[axle] = stamp
                if self.scheduler.on_command(axle, torque, time.monotonic()):
                    self.send_command(axle, torque)
        return callback

    def send_command(self, axle: int, torque_nm: float) -> bool:
        try:
            frame_id, data = self.codec.encode_command(axle, torque_nm, self.command_stamp_ns[axle])
        except ValueError as exc:
            self.refused[axle] += 1
            self.get_logger().error(f"command not sent: {exc}", throttle_duration_sec=1.0)
            return False
        with self.bus_lock:
            bus = self.bus
            if bus is None:
                self.refused[axle] += 1
                return False
            try:
                bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))
            except (can.CanError, OSError) as exc:
                self.refused[axle] += 1
                self.get_logger().error(f"command frame not sent: {exc}", throttle_duration_sec=1.0)
                return False
        self.sent[axle] += 1
        self.commanded.add(axle)
        return True

    def on_command_tick(self) -> None:
        for axle, torque in self.scheduler.due(time.monotonic()):
            self.send_command(axle, torque)

    # -- diagnostics ----------------------------------------------------------------------------
    def on_missing_watch(self) -> None:
        with self.count_lock:
            missing = dict(self.codec.missing(time.time()))
        for name in sorted(set(missing) - self.missing_now):
            age = missing[name]
            self.get_logger().warning(f"frame {name} missing ({'never received' if age is None else f'{age:.3f} s'}): "
                                      "nothing published for it")
        for name in sorted(self.missing_now - set(missing)):
            self.get_logger().info(f"frame {name} received again")
        self.missing_now = set(missing)

    def diagnostic_status(self) -> DiagnosticStatus:
        """OK, WARN (frames rejected since the last report, a drive derated or in fault) or ERROR
        (bus down or bus errors since the last report, frames missing, command frames stopped).
        The caller holds ``count_lock`` when the reader thread runs."""
        v = self.values
        status = DiagnosticStatus(name=GP.CAN_GATEWAY_NODE, hardware_id=f"{v['bus.interface']}:{v['bus.channel']}")
        missing = self.codec.missing(time.time())
        errors, warnings = [], []
        if self.bus_state != "up":
            errors.append(f"bus {self.bus_state}: {self.bus_problem}")
        if missing:
            errors.append("missing: " + ", ".join(
                f"{name} ({'never' if age is None else f'{age:.3f} s'})" for name, age in missing))
        timed_out = sorted(self.map.axles[i].joint for i in self.scheduler.timed_out)
        if timed_out:
            errors.append("no fresh torque_command for " + ", ".join(timed_out) + ": command frames stopped")
        if self.error_events > self._reported_errors:
            errors.append(f"{self.error_events - self._reported_errors} bus error(s) since the last report "
                          f"({self.bus_problem}); reconnects {self.reconnects}")
        self._reported_errors = self.error_events
        rejected = {(reason, frame): n for reason, per in self.codec.rejected.items() for frame, n in per.items()}
        by_reason = self._by_reason(rejected)
        new = {r: n - self._reported_rejected.get(r, 0) for r, n in by_reason.items()
               if n > self._reported_rejected.get(r, 0) and r != "error_frame"}
        if new:
            warnings.append("rejected since the last report: " + ", ".join(f"{r} {n}" for r, n in sorted(new.items())))
        self._reported_rejected = by_reason
        dropped = {r: n - self._reported_skips.get(r, 0) for r, n in self.not_published.items()
                   if n > self._reported_skips.get(r, 0)}
        if dropped:
            warnings.append("not published since the last report: " + ", ".join(
                f"{r} {n}" for r, n in sorted(dropped.items())))
        self._reported_skips = dict(self.not_published)
        bad_drives = sorted(j for j, s in self.drive_status.items() if s in ("fault", "derated"))
        if bad_drives:
            warnings.append("drive " + ", ".join(f"{j} {self.drive_status[j]}" for j in bad_drives))
        if errors:
            status.level, status.message = DiagnosticStatus.ERROR, "; ".join(errors + warnings)
        elif warnings:
            status.level, status.message = DiagnosticStatus.WARN, "; ".join(warnings)
        else:
            status.level, status.message = DiagnosticStatus.OK, "ok"
        kv = [("bus_state", self.bus_state), ("reconnects", self.reconnects), ("error_events", self.error_events),
              ("published", self.published), ("missing", ",".join(name for name, _ in missing))]
        kv += [(f"accepted.{name}", n) for name, n in sorted(self.codec.accepted.items())]
        kv += [(f"rejected.{reason}.{frame}", n) for (reason, frame), n in sorted(rejected.items())]
        kv += [(f"rejected.{reason}", n) for reason, n in sorted(by_reason.items())]
        kv += [(f"alive_skipped.{name}", n) for name, n in sorted(self.codec.alive_skipped.items()) if n]
        kv += [(f"not_published.{reason}", n) for reason, n in sorted(self.not_published.items())]
        kv += [(f"drive_status.{j}", s) for j, s in sorted(self.drive_status.items())]
        for i, axle in enumerate(self.map.axles):
            kv += [(f"commands_sent.{axle.joint}", self.sent[i]), (f"commands_refused.{axle.joint}", self.refused[i])]
        status.values = [KeyValue(key=k, value=str(val)) for k, val in kv]
        return status

    @staticmethod
    def _by_reason(rejected: dict) -> dict[str, int]:
        out: dict[str, int] = {}
        for (reason, _), n in rejected.items():
            out[reason] = out.get(reason, 0) + n
        return out

    def publish_diagnostics(self) -> None:
        with self.count_lock:
            status = self.diagnostic_status()
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(msg)

    def close(self) -> None:
        """0 N m to every commanded axle, stop the reader, close the bus."""
        for axle in sorted(self.commanded):
            self.send_command(axle, 0.0)
        self.running = False
        self.reader.join(timeout=1.0)
        with self.bus_lock:
            bus, self.bus = self.bus, None
        if bus is not None:
            bus.shutdown()


def main(args: list[str] | None = None) -> int:
    node_main.init(ros_args_only="can_gateway", args=args)
    return run_node(GP.CAN_GATEWAY_NODE, CanGatewayNode, close=CanGatewayNode.close)


if __name__ == "__main__":
    sys.exit(main())
