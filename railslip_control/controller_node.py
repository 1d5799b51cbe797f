"""The slip controller as a ROS 2 node: ``ros2 run railslip controller``.

Thin adapter: it converts messages by the contract (:mod:`railslip_msgs_py.contract`), keeps the
input bookkeeping in :class:`~railslip_control.input_monitor.InputMonitor`, calls the law, and
publishes. Everything numeric is in the pure modules.

Subscribes (relative names): wheel_speed, vehicle_velocity, motor_current, and
vehicle_acceleration (required by the slip-velocity laws, Theorems 4-6), desired_slip (optional;
without it the ``s_d`` parameter is used). Publishes torque_command, controller_state and
/diagnostics (1 Hz). Service ``~/enable`` (std_srvs/SetBool).

Safety:
- Torque only while enabled (``start_enabled`` or ``~/enable true``); disabled, it publishes 0 N m
  for every wheel-speed sample. Enabling restarts the law (theta_f = 1, a = 1).
- Non-finite and out-of-order samples are rejected and counted, never acted on.
- Stale inputs (older than ``stale_after_s`` against the wheel-speed stamp): the command ramps to
  0 at ``limits.torque_ramp_nm_s`` and /diagnostics says which input and how old.
- Watchdog on the wall clock: no wheel-speed sample for ``watchdog_timeout_s`` (a dead gateway,
  a stopped simulator, a frozen /clock) and the command ramps to 0, published every 10 ms.
- On shutdown a last 0 N m command is published.
- Parameters are validated against the single table of :mod:`railslip_control.parameters`;
  an invalid update is rejected with the reason and changes nothing; a valid one takes effect at
  the next step without resetting the law's state.
"""

from __future__ import annotations

import math
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped, TwistStamped, Vector3Stamped
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from railslip_control import parameters as P
from railslip_control.input_monitor import InputMonitor
from railslip_msgs_py import contract as C

WATCHDOG_TICK_S = 0.01


def _descriptor(spec: P.ParamSpec) -> ParameterDescriptor:
    extra = f" [{spec.unit}]" if spec.unit != "-" else ""
    d = ParameterDescriptor(description=spec.description + extra, read_only=spec.read_only)
    if spec.choices:
        d.additional_constraints = "one of: " + ", ".join(spec.choices)
    elif spec.lo is not None and spec.hi is not None and not isinstance(spec.default, tuple):
        if isinstance(spec.default, int) and not isinstance(spec.default, bool):
            d.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi), step=1)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(spec.lo), to_value=float(spec.hi))]
    return d


class ControllerNode(Node):
    def __init__(self) -> None:
        super().__init__("railslip_controller")
        self.values = {}
        for spec in P.CONTROLLER_PARAMETERS:
            default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
            try:
                param = self.declare_parameter(spec.name, default, _descriptor(spec))
            except Exception as exc:  # wrong type in a params file: say which and what is expected
                raise SystemExit(f"parameter {spec.name}: {exc} (expected {type(spec.default).__name__}, "
                                 f"e.g. {default!r})") from None
            value = param.value
            self.values[spec.name] = tuple(value) if isinstance(value, (list, tuple)) or (
                hasattr(value, "tolist")) else value
        reasons = P.validate(self.values)
        if reasons:
            raise SystemExit("invalid parameters: " + "; ".join(reasons))
        self.law = P.make_law(self.values)
        self.current_map = P.current_map(self.values)
        self.axle = self.values["axle_joint"]
        self.period_ns = int(round(self.values["control_period_s"] * 1e9))
        required = [C.VEHICLE_VELOCITY, C.MOTOR_CURRENT]
        if self.law.uses_acceleration:
            required.append(C.VEHICLE_ACCELERATION)
        self.monitor = InputMonitor(tuple(required), self._ns("stale_after_s"), self._ns("sync_tolerance_s"))
        self.enabled = bool(self.values["start_enabled"])
        self._retune_pending = False
        self.pending = None  # wheel-speed sample waiting for its inputs
        self.last_step_ns = None
        self.last_trigger_wall = None
        self.steps = 0
        self.stale_reasons: list[str] = []
        self.watchdog_reason = ""
        self._watchdog_wall = 0.0

        qos = C.control_qos(self.values["sensor_qos_reliability"])
        self.torque_pub = self.create_publisher(JointState, C.TORQUE_COMMAND, C.control_qos())
        self.state_pub = self.create_publisher(JointState, C.CONTROLLER_STATE, C.control_qos())
        self.diag_pub = self.create_publisher(DiagnosticArray, C.DIAGNOSTICS, 10)
        self.create_subscription(JointState, C.WHEEL_SPEED, self.on_wheel_speed, qos)
        self.create_subscription(TwistStamped, C.VEHICLE_VELOCITY, self._input(
            C.VEHICLE_VELOCITY, C.vehicle_velocity_from_msg), qos)
        self.create_subscription(Vector3Stamped, C.MOTOR_CURRENT, self._input(
            C.MOTOR_CURRENT, C.motor_current_from_msg), qos)
        self.create_subscription(AccelStamped, C.VEHICLE_ACCELERATION, self._input(
            C.VEHICLE_ACCELERATION, C.vehicle_acceleration_from_msg), qos)
        self.create_subscription(Vector3Stamped, C.DESIRED_SLIP, self._input(
            C.DESIRED_SLIP, C.desired_slip_from_msg), qos)
        self.create_service(SetBool, "~/enable", self.on_enable)
        self.add_on_set_parameters_callback(self.on_set_parameters)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(WATCHDOG_TICK_S, self.on_watchdog_tick, clock=steady)
        self.create_timer(1.0, self.publish_diagnostics, clock=steady)
        self.get_logger().info(
            f"law {self.law.name}, {'enabled' if self.enabled else 'disabled (call ~/enable)'}, "
            f"inputs {', '.join(required)}")

    def _ns(self, name: str) -> int:
        return int(round(float(self.values[name]) * 1e9))

    # -- inputs ---------------------------------------------------------------------------------
    def _input(self, topic, decode):
        def callback(msg) -> None:
            try:
                sample = decode(msg)
            except C.ContractError as exc:
                self.monitor.rejected[topic]["contract"] += 1
                self.get_logger().warning(str(exc), throttle_duration_sec=1.0)
                return
            self.monitor.offer(topic, sample)
            self._try_step(force=False)
        return callback

    def on_wheel_speed(self, msg: JointState) -> None:
        try:
            sample = C.wheel_speed_from_msg(msg, self.axle)
        except C.ContractError as exc:
            self.monitor.rejected[C.WHEEL_SPEED]["contract"] += 1
            self.get_logger().warning(str(exc), throttle_duration_sec=1.0)
            return
        if self.monitor.offer(C.WHEEL_SPEED, sample) is not None:
            return
        self.last_trigger_wall = time.monotonic()
        if self.pending is not None:
            self._try_step(force=True)  # its inputs never completed: act with the freshest
        self.pending = sample
        self._try_step(force=False)

    # -- the step -------------------------------------------------------------------------------
    def _try_step(self, force: bool) -> None:
        trigger = self.pending
        if trigger is None or not (force or self.monitor.ready(trigger.stamp_ns)):
            return
        self.pending = None
        if self._retune_pending:
            self._retune()
        t_ns = trigger.stamp_ns
        dt_s = (min(t_ns - self.last_step_ns, 2 * self.period_ns) if self.last_step_ns is not None
                else self.period_ns) * 1e-9
        self.last_step_ns = t_ns
        self.watchdog_reason = ""
        latest = self.monitor.latest
        current = latest.get(C.MOTOR_CURRENT)
        torque_nm = self.current_map.torque_nm(current.value, current.extra) if current else math.nan
        if not self.enabled:
            command, status = 0.0, "disabled"
            self.law.hold("disabled", dt_s)
            self.law.command_nm = 0.0
        else:
            self.stale_reasons = self.monitor.stale(t_ns)
            if self.stale_reasons:
                command, status = self.law.hold("stale_input", dt_s), "stale_input"
            else:
                s_d, s_d_rate = float(self.values["s_d"]), 0.0
                desired = latest.get(C.DESIRED_SLIP)
                if desired is not None and t_ns - desired.stamp_ns <= self.monitor.stale_after_ns:
                    s_d, s_d_rate = desired.value, desired.extra
                accel = latest.get(C.VEHICLE_ACCELERATION)
                command = self.law.step(trigger.value, latest[C.VEHICLE_VELOCITY].value, torque_nm, s_d, dt_s,
                                        accel_m_s2=accel.value if accel else 0.0, s_d_rate_1_s=s_d_rate)
                status = self.law.status
        self._publish(t_ns, command, status, torque_nm)

    def _publish(self, t_ns: int, command: float, status: str, torque_nm: float) -> None:
        if not math.isfinite(command):  # the laws never return one; never publish one
            command = 0.0
        self.torque_pub.publish(C.torque_command_msg(t_ns, command, self.axle))
        law = self.law
        theta = getattr(law, "theta", (math.nan,) * 3)
        a = getattr(law, "a", (math.nan,) * 2)
        values = (law.s, law.s_d, law.error, law.t_nd, law.torque_error,
                  getattr(law, "filter_state", math.nan), theta[0], theta[1], theta[2], a[0], a[1],
                  torque_nm, command, C.STATUS_CODES.get(status, -1))
        self.state_pub.publish(C.named_vector_msg(t_ns, C.CONTROLLER_STATE_FIELDS, values))
        self.steps += 1

    # -- watchdog, enable, diagnostics --------------------------------------------------------
    def on_watchdog_tick(self) -> None:
        if self.last_trigger_wall is None or not self.enabled:
            return
        silent_s = time.monotonic() - self.last_trigger_wall
        timeout = float(self.values["watchdog_timeout_s"])
        if silent_s <= timeout:
            return
        self.watchdog_reason = f"no {C.WHEEL_SPEED} for {silent_s:.2f} s (> {timeout:g} s): torque ramped to 0"
        now = time.monotonic()
        if self.law.status != "watchdog":
            self.get_logger().error(self.watchdog_reason)
            self._watchdog_wall = self.last_trigger_wall + timeout
        elapsed, self._watchdog_wall = now - self._watchdog_wall, now  # ramp on wall time, late ticks too
        command = self.law.hold("watchdog", elapsed)
        stamp = self.last_step_ns if self.last_step_ns is not None else self.get_clock().now().nanoseconds
        self._publish(stamp, command, "watchdog", math.nan)

    def on_enable(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        if request.data and not self.enabled:
            self.law.reset()
        self.enabled = bool(request.data)
        if not self.enabled:
            self.law.command_nm = 0.0
        response.success = True
        response.message = "enabled" if self.enabled else "disabled: torque command 0 N m"
        self.get_logger().info(response.message)
        return response

    def on_set_parameters(self, params) -> SetParametersResult:
        update = {}
        for p in params:
            value = p.value
            update[p.name] = tuple(value) if isinstance(value, (list, tuple)) or hasattr(value, "tolist") else value
        reasons = P.validate({**self.values, **update})
        if reasons:
            return SetParametersResult(successful=False, reason="; ".join(reasons))
        self.values.update(update)
        self._retune_pending = True
        return SetParametersResult(successful=True)

    def _retune(self) -> None:
        self._retune_pending = False
        model, gains, limits = P.build_settings(self.values)
        self.law.retune(model, gains, limits)
        self.monitor.stale_after_ns = self._ns("stale_after_s")
        self.monitor.sync_tolerance_ns = self._ns("sync_tolerance_s")

    def publish_diagnostics(self) -> None:
        status = DiagnosticStatus(name=f"railslip_controller: {self.law.name}", hardware_id=self.axle)
        law_status = self.law.status if self.enabled else "disabled"
        problems = [self.watchdog_reason] if self.watchdog_reason else []
        if law_status == "stale_input":
            problems += [f"stale input: {r}" for r in self.stale_reasons]
        if problems:
            status.level, status.message = DiagnosticStatus.ERROR, "; ".join(problems)
        elif law_status in ("tracking", "disabled"):
            status.level, status.message = DiagnosticStatus.OK, law_status
        else:
            status.level, status.message = DiagnosticStatus.WARN, law_status
        kv = [KeyValue(key="enabled", value=str(self.enabled).lower()), KeyValue(key="status", value=law_status),
              KeyValue(key="steps", value=str(self.steps)), KeyValue(key="command_nm", value=f"{self.law.command_nm:.1f}")]
        for topic, reasons in sorted(self.monitor.rejected.items()):
            for reason, count in sorted(reasons.items()):
                kv.append(KeyValue(key=f"rejected.{topic}.{reason}", value=str(count)))
        status.values = kv
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(msg)

    def publish_zero(self) -> None:
        stamp = self.last_step_ns if self.last_step_ns is not None else 0
        self.torque_pub.publish(C.torque_command_msg(stamp, 0.0, self.axle))


def main(args: list[str] | None = None) -> int:
    rclpy.init(args=args)
    node = None
    try:
        node = ControllerNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SystemExit as exc:
        print(f"railslip_controller: {exc}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            try:
                node.publish_zero()
            except Exception:  # context already shut down
                pass
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
