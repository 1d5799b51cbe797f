# SPDX-License-Identifier: Apache-2.0
"""Fault injection through real processes (issue 11): the controller node, a gateway of its own
(tests/dds/fault_gateway.py, a separate OS process that publishes at the control rate and
breaks its output on a schedule) and this process listening to torque_command, controller_state
and /diagnostics.

Judged by stamps and counts, not by when messages arrive: a fault starts at the stamp of the
last good sample, ends at the stamp of the first 0 N m command (step answers carry their sample's
stamp, watchdog commands the node clock; both are the same ROS time here), and the bound is
watchdog_timeout_s + |T|/torque_ramp_nm_s + 0.1 s. Every command is checked: finite, within
torque_max, and ramp-limited (torque_ramp_nm_s x dt) wherever the law is not tracking.

The table in docs/fail_safe.md is this module's: ``RAILSLIP_FAULT_TABLE=docs/fail_safe.md
python -m pytest tests/dds/test_fault_injection.py`` rewrites it with the figures of that run; a
plain run checks that the doc lists the same faults, none crashed, each ending at 0 N m within
its bound.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cases import CONFIG, REPO
from diagnostic_msgs.msg import DiagnosticArray
from ros_harness import LISTEN, next_domain_id
from sensor_msgs.msg import JointState

import rclpy
import rclpy.executors
from railslip_msgs_py.contract import messages as C

PERIOD_S = 0.005  # the gateway's and the controller's period (200 Hz keeps two cores free enough)
PERIOD_NS = int(PERIOD_S * 1e9)
RAMP_NM_S = 100_000.0  # limits.torque_ramp_nm_s (shipped)
T_MAX = 80_000.0
WATCHDOG_S = 0.1
CONTROLLER = ("railslip_control.ros.controller_node", CONFIG / "ep07_theorem6.yaml", "start_enabled:=true",
              "require_desired_slip:=true", f"control_period_s:={PERIOD_S}")
STATUS = {v: k for k, v in C.STATUS_CODES.items()}
DOC = REPO / "docs" / "fail_safe.md"
BEGIN, END = "<!-- fault table: begin (tests/dds/test_fault_injection.py) -->", "<!-- fault table: end -->"

G = ("good", 0.35)  # long enough to ramp back in to ~35 kN m after the previous case
FAULT_S = 0.9  # >= 0.1 + 35 kN m / 100 kN m/s + 0.1 s, with room for a stall and QUEUE_NS
QUEUE_NS = 10 * PERIOD_NS  # KEEP_LAST 10: how far behind a late node's topics can be of each other
STOP_S = 1.1  # after a fault the law rides through (more ramp-in time): >= 0.1 + 0.8 + 0.1 s
FIELDS = ("omega", "v", "i_q", "accel", "s_d", "s_d_rate")
# name, phases, index of the phase from whose start the inputs are bad for good
CASES = (
    # first: the controller starts at the law's own command (up to 80 kN m), not ramped in
    [("publisher stop at full torque", [("good", 0.3), ("stop", 1.2)], 1)]
    + [(f"NaN {f}", [G, (f"set:{f}=nan", FAULT_S)], 1) for f in FIELDS]
    + [(f"inf {f}", [G, (f"set:{f}=inf", FAULT_S)], 1) for f in FIELDS]
    + [(f"huge {f} {x}", [G, (f"set:{f}={x}", FAULT_S)], 1)
       for f, x in (("omega", "1e160"), ("v", "1e300"), ("i_q", "1e300"), ("accel", "1e300"), ("s_d_rate", "1e300"))]
    + [("empty JointState", [G, ("empty_joint_state", FAULT_S)], 1),
       ("mismatched JointState", [G, ("mismatched_joint_state", FAULT_S)], 1),
       ("one stamp 10 s in the past", [G, ("past", 0.3), ("stop", STOP_S)], 2),
       ("one stamp 1 h in the future", [G, ("future", 0.3), ("stop", STOP_S)], 2),
       ("repeated stamp", [G, ("repeat", FAULT_S)], 1),
       ("gateway restart: time base 0.2 s back", [G, ("jump:0.2", 0.5), ("stop", STOP_S)], 2),
       ("gateway restart: time base 30 s back", [G, ("jump:30", FAULT_S)], 1),
       ("flood", [G, ("flood", 0.3), ("stop", STOP_S)], 2),
       ("parameter abuse", [G, ("params", 0.2), ("stop", STOP_S)], 2),
       ("enable spam", [G, ("enable_spam", 0.35), ("stop", STOP_S)], 2),
       ("publisher stop", [G, ("stop", FAULT_S)], 1)]
)


class Listener:
    """This process: records what the controller publishes, in arrival order."""

    def __init__(self, domain_id: int) -> None:
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        os.environ["ROS_DOMAIN_ID"] = str(domain_id)
        self.context = rclpy.Context()
        rclpy.init(domain_id=domain_id, context=self.context)
        self.node = rclpy.create_node("fault_listener", context=self.context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.commands: list[tuple[float, int, float]] = []  # (wall, stamp_ns, torque)
        self.states: list[tuple[float, int, str, float]] = []  # (wall, stamp_ns, status, torque)
        self.diagnostics: list[tuple[float, int, str, dict]] = []  # (wall, level, message, values)
        self.node.create_subscription(JointState, C.TORQUE_COMMAND, self._command, LISTEN)
        self.node.create_subscription(JointState, C.CONTROLLER_STATE, self._state, LISTEN)
        self.node.create_subscription(DiagnosticArray, C.DIAGNOSTICS, self._diag, 100)

    def _command(self, m) -> None:
        self.commands.append((time.time(), C.stamp_ns(m), C.torque_command_from_msg(m).value))

    def _state(self, m) -> None:
        v = C.named_vector_from_msg(m)
        self.states.append((time.time(), C.stamp_ns(m), STATUS.get(int(v["status_code"]), "?"),
                            v["torque_command_nm"]))

    def _diag(self, m) -> None:
        for s in m.status:
            if s.name.startswith("railslip_controller"):
                self.diagnostics.append((time.time(), int.from_bytes(s.level, "little") if isinstance(
                    s.level, bytes) else int(s.level), s.message, {kv.key: kv.value for kv in s.values}))

    def spin_until(self, condition, timeout_s: float, what: str, procs=()) -> None:
        end = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > end:
                raise AssertionError(f"timed out waiting for {what}\n" + "\n".join(
                    Path(p.log_path).read_text()[-3000:] for p in procs))
            self.executor.spin_once(timeout_sec=0.01)

    def wait_for_controller(self, procs) -> None:
        """Until the controller's outputs reach this process (else its first answers are lost)."""
        n = self.node
        self.spin_until(lambda: n.count_publishers(C.TORQUE_COMMAND) > 0 and n.count_publishers(
            C.CONTROLLER_STATE) > 0 and n.count_publishers(C.DIAGNOSTICS) > 0, 30.0, "the controller", procs)
        self.spin_for(0.2)

    def drain(self, quiet_s: float = 0.5, timeout_s: float = 15.0) -> None:
        """Spin until nothing has come for quiet_s (this process may be behind on a loaded machine)."""
        end = time.monotonic() + timeout_s
        count, quiet_since = -1, time.monotonic()
        while time.monotonic() < end:
            n = len(self.commands) + len(self.states)
            if n != count:
                count, quiet_since = n, time.monotonic()
            elif time.monotonic() - quiet_since > quiet_s:
                return
            self.executor.spin_once(timeout_sec=0.01)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _start(log_dir: Path, name: str, cmd: list[str]) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=f"{REPO}{os.pathsep}{REPO / 'tests'}", PYTHONUNBUFFERED="1")
    log = open(log_dir / f"{name}.log", "w")
    proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)
    proc.log_path = log.name
    return proc


def start_controller(log_dir: Path, name: str = "controller", *extra: str) -> subprocess.Popen:
    module, params, *overrides = CONTROLLER
    cmd = [sys.executable, "-m", module, "--ros-args", "--params-file", str(params)]
    for item in (*overrides, *extra):
        cmd += ["-p", item]
    return _start(log_dir, name, cmd)


def start_gateway(log_dir: Path, cases, name: str = "gateway") -> tuple[subprocess.Popen, Path]:
    schedule = log_dir / f"{name}_schedule.json"
    schedule.write_text(json.dumps({"period_s": PERIOD_S, "cases": [
        {"name": n, "phases": [list(p) for p in phases]} for n, phases, _ in cases]}))
    phases = log_dir / f"{name}_phases.jsonl"
    proc = _start(log_dir, name, [sys.executable, str(REPO / "tests" / "dds" / "fault_gateway.py"),
                                  str(schedule), str(phases)])
    return proc, phases


def read_phases(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if '"event": "end"' in line]


def check_every_command(listener: Listener) -> None:
    """0 non-finite, 0 over the limit, and ramp-limited wherever the law is not tracking."""
    assert listener.commands, "no command at all"
    assert all(math.isfinite(c[2]) and abs(c[2]) <= T_MAX for c in listener.commands)
    tracking = ("tracking", "saturated")
    states = listener.states
    for i, ((_, t0, s0, c0), (_, t1, s1, c1)) in enumerate(zip(states, states[1:])):
        if s0 in tracking and s1 in tracking:
            continue
        gap = t1 - t0
        if "watchdog" in (s0, s1):  # ticks stamped with the node clock, ramping over its gaps
            dt_s = max(gap, 0) * 1e-9 + 1e-3  # 1 ms: the clock is read a moment after the wall clock
        elif c0 * c1 >= 0.0 and abs(c1) <= abs(c0):  # towards 0: over the whole stamp gap
            dt_s = gap * 1e-9 if gap > 0 else PERIOD_S
        else:  # away from 0 (a ramp-in): over at most watchdog_timeout_s
            dt_s = min(gap * 1e-9, WATCHDOG_S) if gap > 0 else PERIOD_S
        assert abs(c1 - c0) <= RAMP_NM_S * dt_s + 1e-6, (
            f"unramped step {s0} -> {s1}: {c0} -> {c1} N m; around it (wall, stamp, status, torque): "
            + "; ".join(f"{w:.3f} {t} {st} {c:.0f}" for w, t, st, c in states[max(0, i - 4):i + 5]))


def analyse(listener: Listener, phases: list[dict], cases) -> list[dict]:
    """One row per case, by stamps (node clock): the torque answering the last good sample, the
    commands stamped after it and before the case's end, the first 0 N m among them (its stamp
    gives the time to 0) and the last of them published (the torque at the end); statuses and
    errors by arrival (information)."""
    rows = []
    stalls = stalls_of(listener)
    by_case: dict[str, list[dict]] = {}
    for p in phases:
        by_case.setdefault(p["case"], []).append(p)
    starts = [by_case[name][0]["wall_start"] for name, _, _ in cases] + [math.inf]
    firsts = [by_case[name][0]["first_ns"] for name, _, _ in cases] + [math.inf]
    for i, (name, _, bad_from) in enumerate(cases):
        ph = by_case[name]
        before = ph[bad_from - 1]
        t_last_good = before["last_ns"]  # the last sample published before the inputs went bad
        answer = [c for c in listener.commands if c[1] == t_last_good]
        prior = answer or [c for c in listener.commands if firsts[i] <= c[1] <= t_last_good]
        t_at_fault = abs(max(prior, key=lambda c: c[1])[2]) if prior else 0.0
        t_fault = t_last_good + before.get("offset_ns", 0)  # on the node clock (a jumped time base runs behind)
        # up to a queue's depth before the case's last sample (after a stop: the next case's
        # first): a late node that takes its topics' queues in its executor's order may answer
        # the case's last samples with the next case's good inputs, the freshest there are
        # (input_monitor)
        last = ph[-1]
        end_ns = (last["last_ns"] + last.get("offset_ns", 0) if last["action"] not in ("stop", "repeat")
                  else firsts[i + 1]) - QUEUE_NS
        # in the order published (= arrival: one reliable writer) from the answer to the last good
        # sample on; a late node answers samples after its watchdog has ramped on the node clock,
        # so stamp order is not publication order
        start = listener.commands.index(answer[-1]) + 1 if answer else 0
        after = [c for c in listener.commands[start:] if t_fault < c[1] < end_ns]
        zero = next((c for c in after if c[2] == 0.0), None)
        states = {s[2] for s in listener.states if ph[1]["wall_start"] <= s[0] < starts[i + 1]}
        errors = sorted({d[2] for d in listener.diagnostics if d[1] == 2 and ph[0]["wall_start"] <= d[0] < starts[i + 1]})
        replies = [r for p in ph for r in p.get("replies", []) if isinstance(r, dict)]
        rows.append({
            "fault": name, "t_at_fault_nm": t_at_fault, "end_nm": after[-1][2] if after else t_at_fault,
            "time_to_zero_s": 0.0 if t_at_fault == 0.0 else (zero[1] - t_fault) * 1e-9 if zero else math.inf,
            "bound_s": WATCHDOG_S + t_at_fault / RAMP_NM_S + 0.1,
            "stall_s": _stall_s(stalls, t_fault, zero[1] if zero else end_ns),
            "ramp_monotone": _monotone([abs(c[2]) for c in after[:after.index(zero) + 1 if zero else None]]),
            "statuses": sorted(states - {"tracking", "saturated"}), "errors": errors, "replies": replies,
            "phase": ph, "trace": [(c[1] - t_fault, round(c[2])) for c in after][:12] + ["..."]
            + [(c[1] - t_fault, round(c[2])) for c in after][-12:]})
    return rows


def stalls_of(listener) -> list[tuple[int, int]]:
    """The node's own account of its stalls (/diagnostics ``stalls``: its 10 ms timer ran late by
    more than 15 ms) and of its late inputs (``late_inputs``: accepted wheel-speed samples that
    arrived more than 15 ms after their stamp, e.g. re-sent by the transport, which feed the
    watchdog on arrival): (start, end) on the node clock [ns]."""
    seen = set()
    for *_, values in listener.diagnostics:
        for key in ("stalls", "late_inputs"):
            for item in filter(None, values.get(key, "").split(";")):
                end, length = (int(x) for x in item.split(":"))
                seen.add((end - length, end))
    return sorted(seen)


def _stall_s(stalls: list[tuple[int, int]], start_ns: int, end_ns: int) -> float:
    """How long the node was stalled, or had its last inputs still arriving, within [start, end]
    (its own account, not its outputs: a late watchdog is never excused). The loaded machine stalls
    processes for 0.1-0.6 s; a sample the transport lost is re-sent on the writer's next heartbeat
    (100 ms, config/dds/fastdds_profiles.xml)."""
    return sum(max(0, min(b, end_ns) - max(a, start_ns)) for a, b in stalls) * 1e-9


def _monotone(values: list[float]) -> bool:
    return all(b <= a + 1e-6 for a, b in zip(values, values[1:]))


def _diagnostic_text(row: dict) -> str:
    if row["replies"]:
        kinds = sorted({r["kind"] for r in row["replies"] if r["successful"] is False})
        return "refused: " + ", ".join(kinds)
    return ", ".join(row["statuses"]) or "-"


def table(rows: list[dict], crashed: dict[str, str]) -> str:
    lines = ["| fault | torque at the fault [kN m] | torque at the end [N m] | time to 0 N m [s] | bound [s] "
             "| crashed | stall [s] | status (controller_state) |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['fault']} | {r['t_at_fault_nm'] / 1e3:.1f} | {r['end_nm']:.0f} | {r['time_to_zero_s']:.3f} "
                     f"| {r['bound_s']:.3f} | {crashed.get(r['fault'], 'no')} | {r.get('stall_s', 0.0):.3f} "
                     f"| {_diagnostic_text(r)} |")
    return "\n".join(lines)


def _check_rows(rows: list[dict]) -> None:
    for r in rows:
        stall = r.get("stall_s", 0.0)
        if r["end_nm"] != 0.0:  # only a node stalled for longer than the rest of its ramp is excused
            assert stall > 0.0 and abs(r["end_nm"]) / RAMP_NM_S <= stall, (
                f"{r['fault']}: ended at {r['end_nm']} N m (stall {stall:.3f} s); commands (stamp - fault, N m) "
                f"{r['trace']}")
            continue
        assert r["time_to_zero_s"] <= r["bound_s"] + stall, (
            f"{r['fault']}: 0 N m after {r['time_to_zero_s']:.3f} s; first commands (stamp - fault, N m): "
            f"{r.get('trace')}; statuses {r['statuses']}")
        assert r["ramp_monotone"], f"{r['fault']}: the torque did not fall monotonically to 0"


def _check_doc(text: str) -> None:
    """The doc's table: the same faults in the same order, no crash, each at 0 N m in its bound."""
    path = os.environ.get("RAILSLIP_FAULT_TABLE")
    if path:
        doc = Path(path).read_text()
        head, rest = doc.split(BEGIN, 1)
        Path(path).write_text(head + BEGIN + "\n" + text + "\n" + END + rest.split(END, 1)[1])
        return
    doc = DOC.read_text()
    assert BEGIN in doc and END in doc, "docs/fail_safe.md has no fault table"
    documented = doc.split(BEGIN, 1)[1].split(END, 1)[0].strip().splitlines()[2:]
    measured = text.splitlines()[2:]
    cells = [[c.strip() for c in line.strip("|").split("|")] for line in documented]
    assert [c[0] for c in cells] == [line.strip("|").split("|")[0].strip() for line in measured], (
        "docs/fail_safe.md lists other faults: regenerate it (module docstring)")
    for c, line in zip(cells, measured):
        m = [x.strip() for x in line.strip("|").split("|")]
        assert c[5] == m[5] == "no", f"docs/fail_safe.md row {c[0]!r} differs: {c} vs {m}"
        assert c[2] == "0", f"docs/fail_safe.md row {c[0]!r} does not end at 0 N m"
        assert float(c[3]) <= float(c[4]) + float(c[6]), f"docs/fail_safe.md row {c[0]!r}: time beyond its bound"


@pytest.fixture(scope="module")
def listener():
    node = Listener(next_domain_id())
    yield node
    node.close()


def test_every_fault_ends_at_zero_within_its_bound_without_a_crash(listener, tmp_path_factory):
    log_dir = tmp_path_factory.mktemp("faults")
    ctl = start_controller(log_dir, "controller", "watchdog_timeout_s:=0.1")
    listener.wait_for_controller((ctl,))
    gateway, phases_path = start_gateway(log_dir, CASES)
    try:
        deadline = time.monotonic() + 30.0 + sum(d for _, phases, _ in CASES for _, d in phases) * 2
        listener.spin_until(lambda: gateway.poll() is not None or ctl.poll() is not None, deadline - time.monotonic(),
                            "the gateway's schedule", (ctl, gateway))
        listener.drain()
        listener.spin_for(1.2)  # the last diagnostics
        assert gateway.returncode == 0, Path(gateway.log_path).read_text()[-3000:]
        assert ctl.poll() is None, f"the controller crashed: {Path(ctl.log_path).read_text()[-3000:]}"
        if os.environ.get("RAILSLIP_FAULT_DUMP"):  # for debugging a run: everything heard
            Path(os.environ["RAILSLIP_FAULT_DUMP"]).write_text(json.dumps(
                {"commands": listener.commands, "states": listener.states, "phases": read_phases(phases_path)}))
        rows = analyse(listener, read_phases(phases_path), CASES)
        check_every_command(listener)
        _check_rows(rows)
        abuse = next(r for r in rows if r["fault"] == "parameter abuse")["replies"]
        assert len(abuse) == 8 and all(r["successful"] is False for r in abuse), abuse
        hard = [r["reason"] for r in abuse if r["kind"] == "hard_limit"]
        assert all("limits.torque_max_nm" in h and "limits.torque_hard_max_nm" in h for h in hard), hard
        assert "2 control periods" in next(r["reason"] for r in abuse if r["kind"] == "watchdog_range") or \
            "out of range" in next(r["reason"] for r in abuse if r["kind"] == "watchdog_range")
        last = listener.diagnostics[-1][3]
        assert any("latency_p99_ms" in d[3] for d in listener.diagnostics), "no latency in /diagnostics"
        assert int(last["samples_too_fast"]) > 100, "the flood went unreported"
        assert any("flood" in d[2] for d in listener.diagnostics), "no WARN about the flood"
        # every reason counted (on some topic: a single stray sample may be dropped by a full
        # KEEP_LAST queue of a node the loaded machine has stalled), and the events
        for reason in ("non_finite", "implausible", "contract", "future", "too_old", "repeated", "out_of_order"):
            assert any(k.startswith("rejected.") and k.endswith("." + reason) for k in last), (reason, sorted(last))
        for key in ("rejected.wheel_speed.contract", "events.time_base_resync.wheel_speed", "events.watchdog.wall"):
            assert key in last, f"/diagnostics has no {key}: {sorted(last)}"
        listener.rows = rows
        listener.last_diag = last
    finally:
        for p in (gateway, ctl):
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
                p.wait(10)
    assert ctl.returncode == 0, Path(ctl.log_path).read_text()[-2000:]


def _signal_case(listener, log_dir: Path, sig, kill_gateway: bool) -> dict:
    """Tracking, then (optionally) SIGKILL of the gateway and, once at 0, a signal to the controller:
    one last 0 N m command, stamped after every earlier one, and exit code 0."""
    name = signal.Signals(sig).name
    mark = len(listener.commands)
    ctl = start_controller(log_dir, f"controller_{name}", "watchdog_timeout_s:=0.1")
    listener.wait_for_controller((ctl,))
    gateway, phases_path = start_gateway(log_dir, [("tracking", [("good", 30.0)], 0)], f"gateway_{name}")
    try:
        listener.spin_until(lambda: sum(1 for c in listener.commands[mark:] if abs(c[2]) > 20_000.0) > 20, 30.0,
                            "tracking commands", (ctl, gateway))
        row = None
        if kill_gateway:
            gateway.send_signal(signal.SIGKILL)
            gateway.wait(5)
            listener.spin_for(0.05)
            answers = listener.commands[mark:]
            t_last = max(c[1] for c in answers)  # the last sample the controller answered
            t_at = abs(answers[-1][2])
            listener.spin_until(lambda: listener.commands[-1][2] == 0.0, 5.0, "0 N m after SIGKILL", (ctl,))
            zero = next(c for c in listener.commands[mark:] if c[1] > t_last and c[2] == 0.0)
            after = [abs(c[2]) for c in listener.commands[mark:] if c[1] > t_last]
            row = {"fault": "SIGKILL of the gateway", "t_at_fault_nm": t_at, "end_nm": listener.commands[-1][2],
                   "time_to_zero_s": (zero[1] - t_last) * 1e-9, "bound_s": WATCHDOG_S + t_at / RAMP_NM_S + 0.1,
                   "ramp_monotone": _monotone(after), "statuses": ["watchdog"], "errors": [], "replies": []}
        before = len(listener.commands)
        t_before = max(c[1] for c in listener.commands[mark:])
        t_at = abs(listener.commands[-1][2])
        ctl.send_signal(sig)
        code = ctl.wait(15)
        listener.drain()
        last = listener.commands[-1]
        assert code == 0, f"{name}: exit code {code}\n{Path(ctl.log_path).read_text()[-2000:]}"
        assert len(listener.commands) > before and last[2] == 0.0 and last[1] >= t_before, (name, last)
        log = Path(ctl.log_path).read_text()
        assert "0 N m published" in log and "Traceback" not in log, log[-2000:]
        sig_row = {"fault": name, "t_at_fault_nm": t_at, "end_nm": last[2],
                   "time_to_zero_s": max(0, last[1] - t_before) * 1e-9, "bound_s": WATCHDOG_S + t_at / RAMP_NM_S + 0.1,
                   "ramp_monotone": True, "statuses": [f"exit {code}, last command 0 N m"], "errors": [], "replies": []}
        return [r for r in (row, sig_row) if r is not None]
    finally:
        for p in (gateway, ctl):
            if p.poll() is None:
                p.kill()
                p.wait()


def test_sigkill_of_the_gateway_then_sigint_and_sigterm_of_the_controller(listener, tmp_path_factory):
    log_dir = tmp_path_factory.mktemp("signals")
    rows = _signal_case(listener, log_dir, signal.SIGINT, kill_gateway=True)
    rows[1]["fault"] = "SIGINT (after the gateway's SIGKILL)"
    rows += _signal_case(listener, log_dir, signal.SIGTERM, kill_gateway=False)
    _check_rows([r for r in rows if r["fault"] == "SIGKILL of the gateway"])
    assert [r["end_nm"] for r in rows] == [0.0, 0.0, 0.0]
    listener.signal_rows = rows


def test_the_doc_shows_this_table(listener):
    if not hasattr(listener, "rows") or not hasattr(listener, "signal_rows"):
        pytest.fail("the fault runs above failed: no table to compare")
    text = table(listener.rows + listener.signal_rows, {})
    _check_doc(text)
    assert re.search(r"\| SIGTERM \|", text)
