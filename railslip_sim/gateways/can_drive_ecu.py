# SPDX-License-Identifier: Apache-2.0
"""A drive ECU on CAN: the scenario's plant behind the DBC (config/can/traction_drive.dbc).

    ros2 run railslip can_drive_sim [--scenario config/ep07_sec3.yaml] [--axles 1]
                                    [--interface virtual] [--channel railslip] [--mode realtime]

Each control period (cycle k, t_k = k * control_period_s) it sends, in this order: ``Sync``
(BusTime = t_k in us), ``VehicleReference`` (measured v and dv/dt), ``SlipSetpoint`` (the
scenario's s_d and ds_d/dt) and per axle ``Axle{n}_Status`` (i_d and DriveStatus, every 10 ms)
and ``Axle{n}_Feedback`` (measured wheel speed and the torque-producing current i_q, from the
motor map of the actual torque T_N), every frame with
its alive counter and CRC-8 (:func:`railslip_msgs_py.gateways.can_codec.encode_frame`). Then

- ``lockstep``: it waits for one valid ``Axle{n}_Command`` frame per axle (checksum right, alive
  counter new, SampleTime = t_k: the answer to this cycle, not a watchdog ramp) and advances
  every plant one period with its command (deterministic: the loop runs as fast as the controller
  answers, the CAN counterpart of the simulator node's lockstep);
- ``realtime``: it advances every period on the wall clock with the latest valid command
  (zero-order hold); with no valid command for ``command_timeout_s`` the drive applies 0 N m and
  reports DriveStatus ``derated`` (the drive's own fail-safe).

Axles: N independent copies of the scenario's plant (same parameters and seed); the vehicle
frame carries the mean of their velocities and accelerations. A coupled multi-axle vehicle (one
car body, N wheelsets) is not modelled: with identical axles under identical controllers the copies
stay identical, which is what the throughput measurements need. Beyond the paper, ours.

Values outside a DBC signal's range are clipped to it (a real drive's sensor saturates) and
counted in ``clipped``.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from collections import defaultdict
from pathlib import Path

import can

from railslip_control.models.motor_torque import CurrentToTorque
from railslip_control.paths import config_dir
from railslip_control.runtime.parameters import EP07_MOTOR
from railslip_msgs_py.gateways.can_codec import (
    SAMPLE_TIME_SIGNAL,
    alive_step,
    checksum_ok,
    encode_frame,
    load_dbc,
    sample_time_us,
)
from railslip_sim.scenarios.loader import ScenarioConfig, load_scenario


class DriveEcu:
    def __init__(self, cfg: ScenarioConfig, bus: can.BusABC, n_axles: int = 1, db=None,
                 motor: CurrentToTorque = EP07_MOTOR, mode: str = "lockstep", command_timeout_s: float = 0.05,
                 on_cycle=None, lockstep_timeout_s: float = 10.0) -> None:
        if mode not in ("lockstep", "realtime"):
            raise ValueError(f"mode must be lockstep or realtime, got {mode!r}")
        if not 1 <= n_axles <= 4:
            raise ValueError(f"the shipped DBC has 4 axles; got n_axles={n_axles}")
        self.cfg, self.bus, self.n = cfg, bus, n_axles
        self.db = db or load_dbc()
        self.motor, self.mode = motor, mode
        self.command_timeout_s = command_timeout_s
        self.lockstep_timeout_s = lockstep_timeout_s
        self.on_cycle = on_cycle  # callback(k, t_ns, [Truth per axle], [command per axle])
        self.plants = [cfg.make_plant() for _ in range(n_axles)]
        self.period_s = cfg.scenario.control_period_s
        self.period_ns = int(round(self.period_s * 1e9))
        self.n_steps = int(round(cfg.scenario.duration_s / self.period_s))
        m = self.db.get_message_by_name
        self.sync, self.vehicle, self.setpoint = m("Sync"), m("VehicleReference"), m("SlipSetpoint")
        self.feedback = [m(f"Axle{i + 1}_Feedback") for i in range(n_axles)]
        self.status = [m(f"Axle{i + 1}_Status") for i in range(n_axles)]
        self.status_every = max(1, round(self.status[0].cycle_time * 1e-3 / self.period_s))
        self.command_ids = {m(f"Axle{i + 1}_Command").frame_id: i for i in range(n_axles)}
        self.command_msgs = [m(f"Axle{i + 1}_Command") for i in range(n_axles)]
        self.commands = [p.command_nm for p in self.plants]  # ZOH value until a command arrives
        self.command_wall = [None] * n_axles
        self.tx_alive: dict[int, int] = {}
        self.rx_alive: dict[int, int] = {}
        self.rejected: dict[str, int] = defaultdict(int)
        self.accepted = [0] * n_axles  # valid command frames taken, per axle
        self.other_cycle: list[tuple[int, int, int]] = []  # lockstep: (cycle, axle, SampleTime) refused
        self.clipped: dict[str, int] = defaultdict(int)
        self.frames_sent = 0
        self.k = 0
        self.stop_event = threading.Event()
        self.late_cycles = 0  # realtime: cycles that started more than a period late

    # -- one cycle ------------------------------------------------------------------------------
    def _clip(self, message, values: dict[str, float]) -> dict[str, float]:
        for name, v in values.items():
            sig = message.get_signal_by_name(name)
            lo, hi = sig.minimum, sig.maximum
            if v < lo or v > hi:
                self.clipped[f"{message.name}.{name}"] += 1
                values[name] = min(hi, max(lo, v))
        return values

    def _send(self, message, values: dict[str, float]) -> None:
        frame_id, data = encode_frame(message, self._clip(message, values), self.tx_alive)
        self.bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))
        self.frames_sent += 1

    def send_cycle(self, status: list[int] | None = None) -> None:
        k, t_ns = self.k, self.k * self.period_ns
        meas = [p.measure() for p in self.plants]
        truths = [p.truth() for p in self.plants]
        s_d, s_d_rate = self.cfg.scenario.slip_profile(k * self.period_s)
        self._send(self.sync, {"BusTime": t_ns // 1000})
        self._send(self.vehicle, {"VehicleSpeed": sum(x.velocity_m_s for x in meas) / self.n,
                                  "VehicleAccel": sum(x.accel_m_s2 for x in meas) / self.n})
        self._send(self.setpoint, {"DesiredSlip": s_d, "DesiredSlipRate": s_d_rate})
        for i, (x, msg) in enumerate(zip(meas, self.feedback)):
            i_q, i_d = self.motor.current_a(x.torque_nm)
            if k % self.status_every == 0:
                self._send(self.status[i], {"CurrentD": i_d, "DriveStatus": 2 if status is None else status[i]})
            self._send(msg, {"WheelSpeed": x.wheel_speed_rad_s, "CurrentQ": i_q})
        if self.on_cycle is not None:
            self.on_cycle(k, t_ns, truths, list(self.commands))

    def _take_command(self, msg: can.Message) -> int | None:
        """The axle whose valid command frame this is (stored in self.commands), else None."""
        axle = self.command_ids.get(msg.arbitration_id)
        if axle is None or msg.is_error_frame or msg.is_remote_frame:
            return None
        data = bytes(msg.data)
        message = self.command_msgs[axle]
        if len(data) != message.length:
            self.rejected["wrong_dlc"] += 1
            return None
        if not checksum_ok(msg.arbitration_id, data):
            self.rejected["checksum"] += 1
            return None
        values = message.decode(data, decode_choices=False)
        if alive_step(self.rx_alive.get(msg.arbitration_id), int(values["Alive"])) is None:
            self.rejected["alive_repeated"] += 1
            return None
        self.rx_alive[msg.arbitration_id] = int(values["Alive"])
        if self.mode == "lockstep" and int(values.get(SAMPLE_TIME_SIGNAL, -1)) != sample_time_us(
                self.k * self.period_ns):
            self.rejected["not_this_cycle"] += 1  # a watchdog ramp, a late answer: not cycle k's command
            self.other_cycle.append((self.k, axle, int(values.get(SAMPLE_TIME_SIGNAL, -1))))
            return None
        torque = float(values["TorqueCommand"])
        sig = message.get_signal_by_name("TorqueCommand")
        if not sig.minimum <= torque <= sig.maximum:
            self.rejected["out_of_range"] += 1
            return None
        self.commands[axle] = torque
        self.command_wall[axle] = time.monotonic()
        self.accepted[axle] += 1
        return axle

    def advance(self, commands: list[float]) -> None:
        for plant, command in zip(self.plants, commands):
            plant.step(command, self.period_s)
        self.k += 1

    def finished(self) -> bool:
        stop = self.cfg.scenario.stop_below_m_s
        return self.k >= self.n_steps or (stop is not None and abs(self.plants[0].velocity_m_s) < stop)

    # -- the loops ------------------------------------------------------------------------------
    def run(self) -> int:
        """Run the scenario to its end (or until ``stop()``); returns the cycles done."""
        return self._run_lockstep() if self.mode == "lockstep" else self._run_realtime()

    def stop(self) -> None:
        self.stop_event.set()

    def _run_lockstep(self) -> int:
        while not self.finished() and not self.stop_event.is_set():
            self.send_cycle()
            answered: set[int] = set()
            deadline = time.monotonic() + self.lockstep_timeout_s
            while len(answered) < self.n and not self.stop_event.is_set():
                msg = self.bus.recv(0.05)
                if msg is not None:
                    axle = self._take_command(msg)
                    if axle is not None:
                        answered.add(axle)
                elif time.monotonic() > deadline:
                    raise TimeoutError(f"lockstep: no command frame for cycle {self.k} from axle(s) "
                                       f"{sorted(set(range(1, self.n + 1)) - {a + 1 for a in answered})} "
                                       f"within {self.lockstep_timeout_s:g} s")
            if self.stop_event.is_set():
                break
            self.advance(self.commands)
        return self.k

    def _run_realtime(self) -> int:
        next_t = time.monotonic()
        while not self.finished() and not self.stop_event.is_set():
            now = time.monotonic()
            if now - next_t > self.period_s:
                self.late_cycles += 1
            fresh = [w is not None and now - w <= self.command_timeout_s for w in self.command_wall]
            self.send_cycle(status=[2 if ok or w is None else 3 for ok, w in zip(fresh, self.command_wall)])
            next_t += self.period_s
            while True:  # take commands until the next cycle is due
                remaining = next_t - time.monotonic()
                msg = self.bus.recv(max(0.0, remaining)) if remaining > 0 else self.bus.recv(0.0)
                if msg is not None:
                    self._take_command(msg)
                if remaining <= 0:
                    break
            now = time.monotonic()
            applied = [c if (w is not None and now - w <= self.command_timeout_s) or w is None else 0.0
                       for c, w in zip(self.commands, self.command_wall)]
            self.advance(applied)
        return self.k


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", type=Path, default=config_dir() / "ep07_sec3.yaml")
    parser.add_argument("--axles", type=int, default=1)
    parser.add_argument("--interface", default="socketcan")
    parser.add_argument("--channel", default="vcan0")
    parser.add_argument("--mode", choices=("lockstep", "realtime"), default="realtime")
    args = parser.parse_args(argv)
    if args.axles < 1:
        parser.error(f"--axles must be >= 1, got {args.axles}")
    try:
        cfg = load_scenario(args.scenario)
    except (ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        bus = can.Bus(interface=args.interface, channel=args.channel)
    except (ValueError, OSError, can.CanError, ImportError) as exc:
        hint = (f" (is {args.channel} up? for tests: modprobe vcan && ip link add dev {args.channel} type vcan && "
                f"ip link set {args.channel} up)") if args.interface == "socketcan" else ""
        print(f"error: cannot open CAN interface {args.interface!r} channel {args.channel!r}: {exc}{hint}", file=sys.stderr)
        return 2
    try:
        ecu = DriveEcu(cfg, bus, args.axles, mode=args.mode)
        steps = ecu.run()
        print(f"{steps} cycles, {ecu.frames_sent} frames sent, rejected {dict(ecu.rejected)}, late {ecu.late_cycles}")
    except (TimeoutError, KeyboardInterrupt) as exc:
        print(f"stopped: {exc}", file=sys.stderr)
        return 1
    finally:
        bus.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())


class DbcQuantisedPlant:
    """A plant whose measurements and commands pass through the DBC's scaling, offline: what the
    loop over CAN changes in the numbers, without any bus timing. ``measure()`` round-trips wheel
    speed, velocity, acceleration and the motor current (hence T_N through the motor map, as the
    controller computes it) through the frames' encoding; ``step()`` the torque command. Used to
    attribute the CAN loop's difference from the DDS-only loop to quantisation."""

    def __init__(self, plant, db=None, motor: CurrentToTorque = EP07_MOTOR) -> None:
        self.plant, self.motor = plant, motor
        self.db = db or load_dbc()
        m = self.db.get_message_by_name
        self._feedback, self._vehicle, self._command = m("Axle1_Feedback"), m("VehicleReference"), m("Axle1_Command")
        self._status = m("Axle1_Status")

    @staticmethod
    def _round_trip(message, values: dict[str, float]) -> dict[str, float]:
        full = {s.name: 0 for s in message.signals}
        full.update(values)
        return message.decode(message.encode(full, scaling=True, strict=False), decode_choices=False)

    def measure(self):
        from dataclasses import replace

        x = self.plant.measure()
        i_q, i_d = self.motor.current_a(x.torque_nm)
        fb = self._round_trip(self._feedback, {"WheelSpeed": x.wheel_speed_rad_s, "CurrentQ": i_q})
        fb["CurrentD"] = self._round_trip(self._status, {"CurrentD": i_d})["CurrentD"]
        veh = self._round_trip(self._vehicle, {"VehicleSpeed": x.velocity_m_s, "VehicleAccel": x.accel_m_s2})
        return replace(x, wheel_speed_rad_s=fb["WheelSpeed"], velocity_m_s=veh["VehicleSpeed"],
                       accel_m_s2=veh["VehicleAccel"], torque_nm=self.motor.torque_nm(fb["CurrentQ"], fb["CurrentD"]))

    def truth(self):
        return self.plant.truth()

    def step(self, torque_command_nm: float, dt_s: float) -> None:
        self.plant.step(self._round_trip(self._command, {"TorqueCommand": torque_command_nm})["TorqueCommand"], dt_s)

    def __getattr__(self, name):  # velocity_m_s, command_nm, ... of the wrapped plant
        return getattr(self.plant, name)
