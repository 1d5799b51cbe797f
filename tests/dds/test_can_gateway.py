# SPDX-License-Identifier: Apache-2.0
"""The CAN gateway node on a real python-can bus and real DDS: bad bus input, missing frames,
bus errors and reconnects, the SocketCAN path, and the closed loop plant <-> CAN <-> gateway <->
DDS <-> controller process against the offline loop.

python-can's ``virtual`` bus is in-process, so the gateway node runs in the test process with a
second bus handle playing the drive ECU; the controller runs as its own process over DDS. The
fault table of docs/gateways.md is rendered from what these tests observe."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import threading
import time

import can
import pytest
import rclpy
from cases import REPO
from geometry_msgs.msg import AccelStamped, TwistStamped, Vector3Stamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from ros_harness import LISTEN, next_domain_id
from sensor_msgs.msg import JointState

from railslip_msgs_py.contract import messages as C
from railslip_msgs_py.gateways.can_codec import crc8_j1850, encode_frame, load_dbc
from railslip_msgs_py.ros.can_gateway_node import CanGatewayNode

DB = load_dbc()
FEEDBACK = DB.get_message_by_name("Axle1_Feedback")


class Bench:
    """The gateway node in this process on a virtual bus, a listener node, and the ECU's bus handle."""

    def __init__(self, **params) -> None:
        self.domain = next_domain_id()
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        rclpy.init(domain_id=self.domain)
        self.channel = f"test_{os.getpid()}_{self.domain}_{time.monotonic_ns()}"
        # the test reads the status itself (diagnostic_status()); the 1 Hz report would reset "since the last report"
        overrides = {"bus.channel": self.channel, "stamp_source": "bus_time", "diagnostics_period_s": 60.0, **params}
        self.gateway = CanGatewayNode(parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
        self.listener = rclpy.create_node("listener")
        self.got: dict[str, list] = {C.WHEEL_SPEED: [], C.MOTOR_CURRENT: [], C.VEHICLE_VELOCITY: []}
        # every topic the gateway counts in `published`, so that counts() can wait for all of it
        self.also: dict[str, list] = {C.VEHICLE_ACCELERATION: [], C.DESIRED_SLIP: []}
        for msg_type, topic in ((JointState, C.WHEEL_SPEED), (Vector3Stamped, C.MOTOR_CURRENT),
                                (TwistStamped, C.VEHICLE_VELOCITY), (AccelStamped, C.VEHICLE_ACCELERATION),
                                (Vector3Stamped, C.DESIRED_SLIP)):
            sink = self.got if topic in self.got else self.also
            self.listener.create_subscription(msg_type, topic, lambda m, t=topic, d=sink: d[t].append(m), LISTEN)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.gateway)
        self.executor.add_node(self.listener)
        self.spinning = True
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()
        self.ecu = can.Bus(interface="virtual", channel=self.channel)
        self.alive: dict = {}
        self.k = 0
        self.wait(lambda: self.gateway.wheel_pub.get_subscription_count() >= 1, "listener matched")
        time.sleep(0.2)

    def _spin(self) -> None:
        while self.spinning:
            self.executor.spin_once(timeout_sec=0.01)

    def wait(self, condition, what: str, timeout_s: float = 10.0) -> None:
        end = time.monotonic() + timeout_s
        while not condition():
            assert time.monotonic() < end, f"timed out waiting for {what}"
            time.sleep(0.002)

    def send(self, arbitration_id: int, data: bytes, **flags) -> None:
        handled = self.gateway.frames_handled + self.gateway.error_events
        self.ecu.send(can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False, **flags))
        self.wait(lambda: self.gateway.frames_handled + self.gateway.error_events > handled, "frame handled")

    def frame(self, name: str, values: dict) -> tuple[int, bytes]:
        return encode_frame(DB.get_message_by_name(name), values, self.alive)

    def cycle(self, skip: tuple[str, ...] = (), omega: float = 17.6) -> None:
        """One good cycle: Sync, vehicle frames, axle 1 feedback (minus ``skip``)."""
        t_us = self.k * 1000
        self.k += 1
        for name, values in (("Sync", {"BusTime": t_us}), ("VehicleReference", {"VehicleSpeed": 10.0}),
                             ("SlipSetpoint", {"DesiredSlip": 0.1}),
                             ("Axle1_Status", {"DriveStatus": 2}), ("Axle1_Feedback", {"WheelSpeed": omega,
                                                                                       "CurrentQ": 700.0})):
            if name not in skip:
                self.send(*self.frame(name, values))

    def counts(self) -> dict[str, int]:
        """What the listener got, once it has got everything the gateway says it published (by count,
        not by a fixed sleep: a loaded machine delays DDS delivery within the process by > 50 ms)."""
        def received() -> int:
            return sum(len(v) for v in self.got.values()) + sum(len(v) for v in self.also.values())
        self.wait(lambda: received() >= self.gateway.published, "every published message delivered")
        assert received() == self.gateway.published
        return {t: len(v) for t, v in self.got.items()}

    def close(self) -> None:
        self.spinning = False
        self.thread.join(2.0)
        self.gateway.close()
        self.ecu.shutdown()
        self.gateway.destroy_node()
        self.listener.destroy_node()
        rclpy.try_shutdown()


@pytest.fixture
def bench():
    b = Bench(missing_after_cycles=1000.0)  # 1 s: the machine's stalls do not make frames missing
    yield b
    b.close()


def _kv(status) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


LEVEL = {b"\x00": "OK", b"\x01": "WARN", b"\x02": "ERROR", 0: "OK", 1: "WARN", 2: "ERROR"}


def render_fault_table(rows) -> str:
    lines = ["| bus input | published | /diagnostics level | counted as |", "|---|---|---|---|"]
    lines += [f"| {fault} | {published} | {level} | {counter} |" for fault, published, level, counter in rows]
    return "\n".join(lines)


def test_bus_faults_are_not_published_and_are_counted_by_reason(bench):
    """Every fault of the issue's list, one after the other on a live gateway; the table this
    builds is the one in docs/gateways.md."""
    g = bench.gateway
    bench.cycle()
    base = bench.counts()
    assert base == {C.WHEEL_SPEED: 1, C.MOTOR_CURRENT: 1, C.VEHICLE_VELOCITY: 1}
    ws = bench.got[C.WHEEL_SPEED][0]
    assert C.stamp_ns(ws) == 0 and ws.velocity[0] == pytest.approx(17.6, abs=1e-5)
    assert LEVEL[g.diagnostic_status().level] == "OK"
    rows = []

    def row(fault: str, counter: str, inject, prepare=None, topic=C.WHEEL_SPEED):
        """A good cycle (or ``prepare``) so that every frame is fresh, then the fault alone."""
        (prepare or bench.cycle)()
        g.diagnostic_status()  # what came before is reported: the level below is the fault's
        before = bench.counts()[topic]
        inject()
        published = bench.counts()[topic] > before
        status = g.diagnostic_status()
        kv = _kv(status)
        key = counter.split("`")[1]
        assert kv.get(key, "0") not in ("0", ""), (fault, kv)
        rows.append((fault, "yes" if published else "no", LEVEL[status.level], counter))
        if not published:  # everything the gateway dropped is seen in /diagnostics
            assert LEVEL[status.level] in ("WARN", "ERROR"), (fault, status.message, dict(g.codec.rejected))
        return status

    fid, good = bench.frame("Axle1_Feedback", {"WheelSpeed": 17.6, "CurrentQ": 700.0})

    def send_in_new_cycle(frame_id, data, **flags):
        bench.cycle(skip=("Axle1_Feedback",))
        bench.send(frame_id, data, **flags)

    row("unknown frame ID (0x7F0)", "`rejected.unknown_id`", lambda: send_in_new_cycle(0x7F0, good))
    row("wrong DLC (7 of 8 bytes)", "`rejected.wrong_dlc`", lambda: send_in_new_cycle(fid, good[:7]))
    row("failed checksum (one bit flipped)", "`rejected.checksum`",
        lambda: send_in_new_cycle(fid, bytes([good[0] ^ 0x10]) + good[1:]))
    row("repeated alive counter", "`rejected.alive_repeated`", lambda: send_in_new_cycle(fid, good),
        prepare=lambda: send_in_new_cycle(fid, good))
    def out_of_range() -> bytes:
        bench.alive[fid] = (bench.alive[fid] + 1) % 16
        raw = bytearray(FEEDBACK.encode({"WheelSpeed": 132_000_000, "CurrentQ": 0, "Alive": bench.alive[fid],
                                         "Checksum": 0}, scaling=False, strict=False))  # 132 rad/s > the DBC's 130
        raw[7] = crc8_j1850(fid.to_bytes(2, "little") + bytes(raw[:7]))
        return bytes(raw)
    row("wheel speed out of the DBC range (132 rad/s)", "`rejected.out_of_range`",
        lambda: send_in_new_cycle(fid, out_of_range()))
    row("remote frame (RTR)", "`rejected.remote_frame`",
        lambda: send_in_new_cycle(fid, b"", is_remote_frame=True, dlc=8))
    row("the same frame twice in one cycle", "`not_published.second_in_cycle`",
        lambda: bench.send(*bench.frame("Axle1_Feedback", {"WheelSpeed": 17.6})))
    bench.cycle()
    for _ in range(2):  # two frames lost on the bus: the next one is used, the loss counted
        bench.frame("Axle1_Feedback", {"WheelSpeed": 17.6})
    row("alive counter skips (frames lost)", "`alive_skipped.Axle1_Feedback`", lambda: bench.cycle(),
        prepare=lambda: None)
    assert LEVEL[g.diagnostic_status().level] == "OK"  # a report later, nothing new: OK again

    def missing():
        end = time.monotonic() + 1.3  # > missing_after_cycles (1000) x 1 ms, with the other frames flowing
        while time.monotonic() < end:
            bench.cycle(skip=("Axle1_Feedback",))
            time.sleep(0.01)
    row("a mapped frame stops (Axle1_Feedback for > `missing_after_cycles` cycles)", "`missing` "
        "(names the frame)", missing)
    assert "Axle1_Feedback" in _kv(g.diagnostic_status())["missing"].split(","), (dict(g.codec.rejected), g.not_published)
    assert "Axle1_Feedback (" in g.diagnostic_status().message, (dict(g.codec.rejected), g.not_published)
    bench.cycle()
    assert "Axle1_Feedback" not in _kv(g.diagnostic_status())["missing"].split(",")

    status = row("error frame (bus-off, bus errors)", "`error_events`, then `reconnects`",
                 lambda: bench.send(0x20000080, b"\0" * 8, is_error_frame=True))
    # the report right after the error frame says so (a later one may not: the bus is up again after 0.1 s)
    assert "bus error" in status.message, status.message
    bench.wait(lambda: g.reconnects >= 1 and g.bus_state == "up", "reconnect")
    before = bench.counts()[C.WHEEL_SPEED]
    bench.cycle()
    assert bench.counts()[C.WHEEL_SPEED] == before + 1  # frames flow again after the reconnect
    # nothing the DBC did not send reached DDS: every wheel speed published is one a good frame carried
    assert all(m.velocity[0] == pytest.approx(17.6, abs=1e-5) for m in bench.got[C.WHEEL_SPEED])
    stamps = [C.stamp_ns(m) for m in bench.got[C.WHEEL_SPEED]]
    assert stamps == sorted(set(stamps))
    table = render_fault_table(rows)
    docs = (REPO / "docs" / "gateways.md").read_text()
    assert table in docs, "docs/gateways.md must hold the fault table as measured:\n" + table


def test_reconnect_backs_off_while_the_interface_cannot_be_opened(bench, monkeypatch):
    """Bus-off with the interface gone: the gateway retries with doubling delays and recovers."""
    import railslip_msgs_py.ros.can_gateway_node as node_module

    g = bench.gateway
    real_open, attempts = node_module.open_bus, []

    def failing_open(interface, channel, bitrate):
        attempts.append(time.monotonic())
        if len(attempts) < 3:
            raise node_module.GatewayConfigError(f"cannot open CAN interface {interface!r} channel {channel!r}")
        return real_open(interface, channel, bitrate)

    monkeypatch.setattr(node_module, "open_bus", failing_open)
    bench.send(0x20000080, b"\0" * 8, is_error_frame=True)
    bench.wait(lambda: g.reconnects >= 1 and g.bus_state == "up", "reconnect after back-off", 15.0)
    assert len(attempts) == 3
    gaps = [b - a for a, b in zip(attempts, attempts[1:])]
    assert gaps[1] >= 1.9 * 0.2 * 0.9  # 0.2 s then 0.4 s: the delay doubles (timer slack 10 %)
    assert LEVEL[g.diagnostic_status().level] == "ERROR"


def test_socketcan_vcan_runs_when_the_kernel_allows_it_and_fails_clearly_when_not(tmp_path):
    """vcan needs the kernel module; where `ip link add ... type vcan` is refused the gateway's
    executable must exit 2 naming the interface, the channel and how to bring it up."""
    made = subprocess.run(["ip", "link", "add", "dev", "vcanrs0", "type", "vcan"], capture_output=True, text=True)
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_DOMAIN_ID=str(next_domain_id()),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    if made.returncode == 0:
        try:
            subprocess.run(["ip", "link", "set", "up", "vcanrs0"], check=True)
            bus = can.Bus(interface="socketcan", channel="vcanrs0")
            proc = subprocess.Popen([sys.executable, "-m", "railslip_msgs_py.ros.can_gateway_node", "--ros-args",
                                     "-p", "bus.interface:=socketcan", "-p", "bus.channel:=vcanrs0"], env=env,
                                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            time.sleep(3.0)
            msg = DB.get_message_by_name("Axle1_Command")
            seen = bus.recv(1.0)
            proc.send_signal(2)
            out, _ = proc.communicate(timeout=10)
            assert proc.returncode == 0, out
            assert seen is None or seen.arbitration_id == msg.frame_id
        finally:
            subprocess.run(["ip", "link", "del", "vcanrs0"], capture_output=True)
        return
    proc = subprocess.run([sys.executable, "-m", "railslip_msgs_py.ros.can_gateway_node", "--ros-args",
                           "-p", "bus.interface:=socketcan", "-p", "bus.channel:=vcanrs0"], env=env,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "cannot open CAN interface 'socketcan' channel 'vcanrs0'" in proc.stderr
    assert "ip link add dev vcanrs0 type vcan" in proc.stderr


def assert_each_cycle_answered_by_its_own_commands(stats, n_axles: int) -> None:
    """Judged by counts and stamps: the ECU took exactly one command frame per axle and cycle, each
    carrying that cycle's SampleTime, and every other frame the gateway sent was refused by its
    stamp as an earlier cycle's (a frozen-clock watchdog frame of the controller, stamped with its
    last answered sample, sent when a machine stall outlasts watchdog_timeout_s: the gateway
    forwards it, the lockstep ECU must not take it; docs/gateways.md) -- none lost, none taken
    wrongly, none from a later cycle."""
    from railslip_msgs_py.gateways.can_codec import sample_time_us

    cycles = stats["cycles"]
    assert stats["ecu_accepted"] == [cycles] * n_axles, stats
    assert set(stats["ecu_rejected"]) <= {"not_this_cycle"}, stats
    assert sum(stats["commands_sent"]) == sum(stats["ecu_accepted"]) + len(stats["ecu_other_cycle"]), stats
    for k, axle, sample_time in stats["ecu_other_cycle"]:
        assert sample_time < sample_time_us(k * 1_000_000), (k, axle, sample_time)


def run_can_without_a_frozen_clock(tmp_path, n_axles: int, **kwargs):
    """run_can, again (up to three runs, each in its own folder) while the controller's frozen-clock
    watchdog acted in the run: its ramp's frames reached the ECU stamped with an earlier cycle
    (``ecu_other_cycle``). That watchdog acts when no sample arrives for watchdog_timeout_s (1 s, the
    parameter's maximum) of wall time, as it must on a vehicle; then the commands after it are ramped in
    from the ramp, and the run is no longer the offline loop's. Under a CPU hog a DDS sample here was
    delayed by 1.0 s (1 of 4 tier runs, 2026-12-15; the same unexplained ~1 s block as after the
    simulator's SIGKILL, docs/fail_safe.md). Every run's counts and stamps are checked; the comparison
    needs one run without it."""
    from railslip_sim.ros.can_experiment import run_can

    scenario, controller = REPO / "config" / "ep07_sec3.yaml", REPO / "config" / "ep07_theorem3.yaml"
    for attempt in range(3):
        folder = tmp_path / f"run{attempt}"
        traces, metrics, stats = run_can(scenario, controller, folder, n_axles=n_axles, domain_id=next_domain_id(),
                                         **kwargs)
        assert_each_cycle_answered_by_its_own_commands(stats, n_axles)
        if not stats["ecu_other_cycle"]:
            return traces, metrics, stats
    logs = "\n".join(p.read_text()[-2000:] for p in sorted(tmp_path.glob("run*/controller_*.log")))
    raise AssertionError(f"the frozen-clock watchdog acted in all 3 runs: {stats['ecu_other_cycle'][:5]}\n{logs}")


def test_closed_loop_over_virtual_can_equals_the_offline_loop_with_the_dbc_scaling(tmp_path):
    """plant (drive ECU) <-> virtual CAN <-> gateway <-> DDS <-> controller process, lockstep, 1 s
    of the Sec. 3 run: the same numbers as the offline loop whose measurements and commands pass
    through the same DBC scaling, and the Sec. 3 metrics within 1 % of the plain offline loop."""
    from railslip_control.runtime.parameters import load_params_file, make_estimator, make_law, make_supervisor
    from railslip_sim.evaluation.metrics import run_metrics
    from railslip_sim.gateways.can_drive_ecu import DbcQuantisedPlant
    from railslip_sim.ros.can_experiment import compare
    from railslip_sim.scenarios.loader import build_scenario, load_scenario
    from railslip_sim.scenarios.runner import run_closed_loop

    scenario, controller = REPO / "config" / "ep07_sec3.yaml", REPO / "config" / "ep07_theorem3.yaml"
    traces, metrics, stats = run_can_without_a_frozen_clock(tmp_path, 1, duration_s=1.0)
    assert stats["cycles"] == 1000 and stats["gateway_rejected"] == 0
    assert not any(math.isnan(x) for x in traces["torque_command_nm"])  # a command for every cycle
    cfg = load_scenario(scenario)
    cfg = build_scenario({**cfg.values, "duration_s": 1.0})
    values = load_params_file(controller)

    def offline(plant):  # the node's whole pipeline: the configured estimator and supervisor too
        return run_metrics(run_closed_loop(plant, make_law(values), cfg.scenario, estimator=make_estimator(values),
                                           supervisor=make_supervisor(values)))

    quantised, plain = offline(DbcQuantisedPlant(cfg.make_plant())), offline(cfg.make_plant())
    for name, rel in compare(metrics, quantised).items():
        assert rel < 1e-3, (name, rel)
    for name, rel in compare(metrics, plain).items():
        assert rel < 0.01, (name, rel, metrics, plain)


def _commands(bus: can.BusABC, seconds: float) -> list[dict]:
    out, end = [], time.monotonic() + seconds
    while time.monotonic() < end:
        msg = bus.recv(0.01)
        if msg is not None and msg.arbitration_id == DB.get_message_by_name("Axle1_Command").frame_id:
            out.append(DB.decode_message(msg.arbitration_id, msg.data))
    return out


def test_torque_commands_become_command_frames_event_and_cyclic_and_zero_at_the_end():
    """Event mode: one frame per torque_command with its stamp in SampleTime; a non-finite one is
    never sent. Cyclic mode: the latest command at the rate while fresh, then nothing (the
    gateway never repeats a stale torque); closing sends 0 N m. Frame stamping: the stamp is the
    receive time on the node clock."""
    b = Bench(stamp_source="frame")
    try:
        pub = b.listener.create_publisher(JointState, C.TORQUE_COMMAND, LISTEN)
        b.wait(lambda: pub.get_subscription_count() >= 1, "gateway subscribed")
        time.sleep(0.2)
        pub.publish(C.torque_command_msg(1_234_567_000, 12345.67))
        bad = C.torque_command_msg(1_234_568_000, 0.0)
        bad.effort = [math.inf]
        pub.publish(bad)
        pub.publish(C.torque_command_msg(1_234_569_000, -99_000.0))  # beyond the DBC's +-80 kN m
        frames = _commands(b.ecu, 0.5)
        assert len(frames) == 1, frames
        assert frames[0]["TorqueCommand"] == pytest.approx(12345.67, abs=0.005)
        assert frames[0]["SampleTime"] == (1_234_567_000 // 1000) % (1 << 24)
        b.wait(lambda: b.gateway.refused[0] == 2, "two refused")
        before = b.gateway.get_clock().now().nanoseconds
        b.cycle()
        after = b.gateway.get_clock().now().nanoseconds
        b.counts()  # delivered (DDS within the process lags under load; read it only once it is here)
        stamp = C.stamp_ns(b.got[C.WHEEL_SPEED][-1])
        assert before <= stamp <= after  # the frame's receive time, on the node clock
    finally:
        b.close()
    b = Bench(command_rate_hz=200.0, command_timeout_s=0.3)
    try:
        pub = b.listener.create_publisher(JointState, C.TORQUE_COMMAND, LISTEN)
        b.wait(lambda: pub.get_subscription_count() >= 1, "gateway subscribed")
        time.sleep(0.2)
        assert _commands(b.ecu, 0.1) == []  # no command yet: nothing sent
        pub.publish(C.torque_command_msg(5_000_000, 777.0))
        frames = _commands(b.ecu, 1.0)
        # 200 Hz while the command is younger than 0.3 s: at most 61 frames, then silence
        assert 5 <= len(frames) <= 61, len(frames)
        assert {f["TorqueCommand"] for f in frames} == {777.0}
        counters = [f["Alive"] for f in frames]
        assert all((b2 - a2) % 16 == 1 for a2, b2 in zip(counters, counters[1:]))
        assert _commands(b.ecu, 0.2) == []
        assert "command frames stopped" in b.gateway.diagnostic_status().message
        b.spinning = False
        b.thread.join(2.0)
        b.gateway.close()  # leaving: 0 N m to the commanded axle
        last = _commands(b.ecu, 0.2)
        assert [f["TorqueCommand"] for f in last] == [0.0]
    finally:
        b.gateway.close = lambda: None
        b.close()


def test_the_executable_starts_from_the_shipped_params_file_and_leaves_on_sigint(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_DOMAIN_ID=str(next_domain_id()),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    log = tmp_path / "gateway.log"
    with open(log, "w") as out:
        proc = subprocess.Popen([sys.executable, "-m", "railslip_msgs_py.ros.can_gateway_node", "--ros-args",
                                 "--params-file", str(REPO / "config" / "can" / "can_gateway.yaml")],
                                env=env, stdout=out, stderr=subprocess.STDOUT)
        end = time.monotonic() + 30.0
        while "stamps from sync" not in log.read_text():
            assert proc.poll() is None and time.monotonic() < end, log.read_text()
            time.sleep(0.1)
        proc.send_signal(2)
        assert proc.wait(15) == 0, log.read_text()
    text = log.read_text()
    assert "virtual:railslip, DBC traction_drive.dbc, axles axle_1" in text and "Traceback" not in text


# -- one controller serving N axles: wheel_speed's effort (T_N,i) from the bus -------------------
FOUR = [f"axle_{k}" for k in range(1, 5)]


def test_four_axles_over_can_drive_one_n_joint_controller_through_wheel_speed_effort(tmp_path):
    """4 axles on the bus (the drive ECU in lockstep) -> gateway (wheel_speed_effort motor_map, one
    namespace for every axle) -> one controller process with joints axle_1..4 and torque_input
    joint_effort -> a command frame per axle and cycle, each stamped with its cycle (the ECU takes
    only a SampleTime equal to the cycle's): judged by counts and stamps. Axle 1's commands equal
    the offline loop through the DBC's scaling, so the T_N the controller used is the drive's."""
    import numpy as np

    from railslip_control.runtime.parameters import load_params_file, make_estimator, make_law, make_supervisor
    from railslip_sim.gateways.can_drive_ecu import DbcQuantisedPlant
    from railslip_sim.scenarios.loader import build_scenario, load_scenario
    from railslip_sim.scenarios.runner import run_closed_loop

    scenario, controller = REPO / "config" / "ep07_sec3.yaml", REPO / "config" / "ep07_theorem3.yaml"
    cycles = 300
    # every axle, every cycle, its own stamp (checked in every run)
    traces, _, stats = run_can_without_a_frozen_clock(tmp_path, 4, duration_s=cycles * 1e-3, layout="n_axle",
                                                      transient_s=0.0)
    assert stats["cycles"] == cycles and stats["gateway_rejected"] == 0
    assert not any(k.startswith("effort_unavailable") for k in stats["gateway_not_published"]), stats
    applied = np.array(stats["ecu_commands"])
    assert applied.shape == (cycles - 1, 4) and np.all(applied == applied[:, :1])  # four identical axles
    cfg = load_scenario(scenario)
    cfg = build_scenario({**cfg.values, "duration_s": cycles * 1e-3})
    values = load_params_file(controller)
    offline = run_closed_loop(DbcQuantisedPlant(cfg.make_plant()), make_law(values), cfg.scenario,
                              estimator=make_estimator(values), supervisor=make_supervisor(values))
    over_can = traces["torque_command_nm"]
    assert len(over_can) == cycles and not np.isnan(over_can).any()
    np.testing.assert_allclose(over_can, offline["torque_command_nm"][:cycles], rtol=0, atol=1e-6)
    np.testing.assert_allclose(applied[:, 0], np.round(over_can[:-1], 2), rtol=0, atol=0.0051)  # 0.01 N m LSB


def _axle_cycle(bench: Bench, currents: dict[int, float], bad: dict[int, bytes] | None = None,
                skip: tuple[int, ...] = ()) -> None:
    """One cycle of 4 axles: Sync, vehicle frames, each axle's status and feedback with its i_q (``bad``: that
    axle's frame replaced by these bytes; ``skip``: not sent); the next Sync closes the cycle."""
    t_us = bench.k * 1000
    bench.k += 1
    for name, values in (("Sync", {"BusTime": t_us}), ("VehicleReference", {"VehicleSpeed": 10.0}),
                         ("SlipSetpoint", {"DesiredSlip": 0.1})):
        bench.send(*bench.frame(name, values))
    for n in range(1, 5):
        bench.send(*bench.frame(f"Axle{n}_Status", {"DriveStatus": 2}))
        if n in skip:
            continue
        fid, data = bench.frame(f"Axle{n}_Feedback", {"WheelSpeed": 17.0 + n, "CurrentQ": currents[n]})
        bench.send(fid, (bad or {}).get(n, data))


def test_n_axle_gateway_fills_effort_per_axle_and_leaves_a_bad_axle_out_never_with_a_held_torque():
    """wheel_speed_effort motor_map with one namespace for 4 axles: effort[i] = the controller's motor
    map of that cycle's i_q; no motor_current (one drive's current); a wrong DLC, an out-of-range
    current, a missing frame leave that axle out of the cycle's wheel_speed (counted, WARN), never
    with the torque of an earlier cycle. One torque_command with the joints -> a frame per joint."""
    from railslip_msgs_py.gateways import can_parameters as GP

    motor = GP.motor_map(GP.defaults())
    b = Bench(**{"axles.joints": FOUR, "axles.namespaces": [""], "axles.dbc_index": [1, 2, 3, 4],
                 "wheel_speed_effort": "motor_map", "missing_after_cycles": 1000.0})
    try:
        g = b.gateway
        assert g.current_pubs == [None] * 4
        sent: list[dict[int, float]] = []

        def cycle(bad=None, skip=()):
            currents = {n: 100.0 * n + 3.0 * len(sent) for n in range(1, 5)}  # a new i_q every cycle
            sent.append(currents)
            _axle_cycle(b, currents, bad, skip)

        def axle_bytes(n: int, values: dict) -> bytes:
            return b.frame(f"Axle{n}_Feedback", values)[1]

        cycle()
        cycle(bad={3: axle_bytes(3, {"WheelSpeed": 20.0, "CurrentQ": 1.0})[:7]})  # wrong DLC
        g.diagnostic_status()
        fid2 = DB.get_message_by_name("Axle2_Feedback").frame_id

        def out_of_range() -> bytes:  # i_q 1620 A, beyond the DBC's 1600 A
            b.alive[fid2] = (b.alive[fid2] + 1) % 16
            raw = bytearray(DB.get_message_by_name("Axle2_Feedback").encode(
                {"WheelSpeed": 19_000_000, "CurrentQ": 8_100_000, "Alive": b.alive[fid2], "Checksum": 0},
                scaling=False, strict=False))
            raw[7] = crc8_j1850(fid2.to_bytes(2, "little") + bytes(raw[:7]))
            return bytes(raw)
        cycle(bad={2: out_of_range()})
        cycle(skip=(4,))  # axle 4's frame lost
        cycle()
        b.send(*b.frame("Sync", {"BusTime": b.k * 1000}))  # closes the last cycle
        b.wait(lambda: len(b.got[C.WHEEL_SPEED]) >= 5, "five wheel_speed")
        msgs = b.got[C.WHEEL_SPEED]
        assert [list(m.name) for m in msgs] == [FOUR, [j for j in FOUR if j != "axle_3"],
                                                [j for j in FOUR if j != "axle_2"], FOUR[:3], FOUR]
        for k, m in enumerate(msgs):
            assert C.stamp_ns(m) == k * 1_000_000
            assert len(m.effort) == len(m.name)
            for name, omega, effort in zip(m.name, m.velocity, m.effort):
                n = int(name[-1])
                # this cycle's current through the controller's map (the DBC's 2e-4 A step), no other value
                i_q = DB.decode_message(f"Axle{n}_Feedback", axle_bytes(n, {"WheelSpeed": omega,
                                                                             "CurrentQ": sent[k][n]}))["CurrentQ"]
                assert effort == motor.torque_nm(i_q, 0.0), (k, name)
                assert C.wheel_speed_effort_from_msg(m, name).extra == effort
        assert b.got[C.MOTOR_CURRENT] == []
        kv = _kv(g.diagnostic_status())
        assert kv["rejected.out_of_range"] == "1" and kv["rejected.wrong_dlc"] == "1"
        assert int(kv["not_published.wheel_speed_partial"]) == 3
        assert LEVEL[g.diagnostic_status().level] == "OK"  # reported once, then OK again

        pub = b.listener.create_publisher(JointState, C.TORQUE_COMMAND, LISTEN)
        b.wait(lambda: pub.get_subscription_count() >= 1, "gateway subscribed")
        time.sleep(0.2)
        pub.publish(C.torque_commands_msg(7_000_000, FOUR, [100.0, 200.0, 300.0, 400.0]))
        ramp = C.torque_commands_msg(8_000_000, ["axle_2", "axle_4"], [50.0, 60.0])  # a watchdog ramp: 2 joints
        pub.publish(ramp)
        nan = C.torque_commands_msg(9_000_000, ["axle_1", "axle_3"], [1.0, 3.0])
        nan.effort = [1.0, math.nan]
        pub.publish(nan)
        frames = []
        end = time.monotonic() + 5.0
        while len(frames) < 7 and time.monotonic() < end:
            msg = b.ecu.recv(0.05)
            if msg is not None:
                decoded = DB.decode_message(msg.arbitration_id, msg.data)
                frames.append((DB.get_message_by_frame_id(msg.arbitration_id).name, decoded["TorqueCommand"],
                               decoded["SampleTime"]))
        assert frames == [(f"Axle{n}_Command", 100.0 * n, 7000) for n in range(1, 5)] + [
            ("Axle2_Command", 50.0, 8000), ("Axle4_Command", 60.0, 8000), ("Axle1_Command", 1.0, 9000)]
        assert g.refused == [0, 0, 1, 0] and g.sent == [2, 2, 1, 2]
    finally:
        b.close()


TORQUE_DBC = '''VERSION "a drive that reports its torque"

NS_ :

BS_:

BU_: DriveECU Gateway

BO_ 128 Sync: 8 DriveECU
 SG_ BusTime : 0|48@1+ (1,0) [0|281474976710655] "us" Gateway
 SG_ Alive : 48|4@1+ (1,0) [0|15] "" Gateway
 SG_ Checksum : 56|8@1+ (1,0) [0|255] "" Gateway

BO_ 256 VehicleReference: 8 DriveECU
 SG_ VehicleSpeed : 0|32@1- (1e-06,0) [-100|100] "m/s" Gateway
 SG_ Alive : 48|4@1+ (1,0) [0|15] "" Gateway
 SG_ Checksum : 56|8@1+ (1,0) [0|255] "" Gateway

BO_ 273 Axle1_Feedback: 8 DriveECU
 SG_ WheelSpeed : 0|28@1- (1e-06,0) [-130|130] "rad/s" Gateway
 SG_ MotorTorque : 28|20@1- (0.1,0) [-50000|50000] "N m" Gateway
 SG_ Alive : 48|4@1+ (1,0) [0|15] "" Gateway
 SG_ Checksum : 56|8@1+ (1,0) [0|255] "" Gateway

BO_ 274 Axle2_Feedback: 8 DriveECU
 SG_ WheelSpeed : 0|28@1- (1e-06,0) [-130|130] "rad/s" Gateway
 SG_ MotorTorque : 28|20@1- (0.1,0) [-50000|50000] "N m" Gateway
 SG_ Alive : 48|4@1+ (1,0) [0|15] "" Gateway
 SG_ Checksum : 56|8@1+ (1,0) [0|255] "" Gateway

BO_ 529 Axle1_Command: 8 Gateway
 SG_ TorqueCommand : 0|24@1- (0.01,0) [-80000|80000] "N m" DriveECU
 SG_ Alive : 48|4@1+ (1,0) [0|15] "" DriveECU
 SG_ Checksum : 56|8@1+ (1,0) [0|255] "" DriveECU

BO_ 530 Axle2_Command: 8 Gateway
 SG_ TorqueCommand : 0|24@1- (0.01,0) [-80000|80000] "N m" DriveECU
 SG_ Alive : 48|4@1+ (1,0) [0|15] "" DriveECU
 SG_ Checksum : 56|8@1+ (1,0) [0|255] "" DriveECU
'''


def test_a_drive_that_reports_its_torque_fills_effort_from_the_dbc_signal(tmp_path):
    """wheel_speed_effort signal: effort[i] = the axle's MotorTorque signal of that cycle's frame (a
    DBC at 0.1 N m, +-50 kN m, no currents); an out-of-range torque rejects that axle's frame and
    leaves the axle out, never with the last torque."""
    dbc = tmp_path / "torque_drive.dbc"
    dbc.write_text(TORQUE_DBC)
    db = load_dbc(dbc)
    b = Bench(**{"dbc_file": str(dbc), "axles.joints": ["axle_1", "axle_2"], "axles.namespaces": [""],
                 "axles.dbc_index": [1, 2], "wheel_speed_effort": "signal",
                 "map.motor_torque_nm": "Axle{n}_Feedback.MotorTorque", "map.motor_current_q_a": "",
                 "map.motor_current_d_a": "", "map.drive_status": "", "map.vehicle_acceleration_m_s2": "",
                 "map.desired_slip": "", "map.desired_slip_rate_1_s": "", "missing_after_cycles": 1000.0})
    try:
        def send(name, values):
            b.send(*encode_frame(db.get_message_by_name(name), values, b.alive))

        for k, torques in enumerate(([12345.6, -2000.0], [12345.7, 60000.0], [1.5, 2.5])):
            send("Sync", {"BusTime": 1000 * k})
            send("VehicleReference", {"VehicleSpeed": 10.0})
            for n, torque in enumerate(torques, start=1):
                if abs(torque) <= 50000:
                    send(f"Axle{n}_Feedback", {"WheelSpeed": 17.0 + n, "MotorTorque": torque})
                else:  # beyond the DBC's range: the raw value of 51 kN m, a valid frame otherwise
                    fid = db.get_message_by_name(f"Axle{n}_Feedback").frame_id
                    b.alive[fid] = (b.alive[fid] + 1) % 16
                    raw = bytearray(db.get_message_by_name(f"Axle{n}_Feedback").encode(
                        {"WheelSpeed": 19_000_000, "MotorTorque": 510_000, "Alive": b.alive[fid], "Checksum": 0},
                        scaling=False, strict=False))
                    raw[7] = crc8_j1850(fid.to_bytes(2, "little") + bytes(raw[:7]))
                    b.send(fid, bytes(raw))
        send("Sync", {"BusTime": 3000})
        b.wait(lambda: len(b.got[C.WHEEL_SPEED]) >= 3, "three wheel_speed")
        msgs = b.got[C.WHEEL_SPEED]
        assert [list(m.name) for m in msgs] == [["axle_1", "axle_2"], ["axle_1"], ["axle_1", "axle_2"]]
        assert [list(m.effort) for m in msgs] == [pytest.approx([12345.6, -2000.0], abs=1e-6),
                                                 pytest.approx([12345.7], abs=1e-6), pytest.approx([1.5, 2.5], abs=1e-6)]
        assert b.gateway.codec.rejected["out_of_range"]["Axle2_Feedback"] == 1
        assert b.got[C.MOTOR_CURRENT] == []
    finally:
        b.close()
