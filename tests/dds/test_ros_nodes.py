# SPDX-License-Identifier: Apache-2.0
"""End to end over DDS, with real OS processes: the controller node against the simulator node,
and against this test acting as the vehicle-bus gateway."""

import math
import os
import re
import resource
import signal
import time

import numpy as np
import pytest
import yaml
from cases import CONFIG, run_case
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from ros_harness import RosHarness, next_domain_id
from sensor_msgs.msg import JointState

from railslip_msgs_py.contract import messages as C
from railslip_sim.ros.dds_experiment import run_ros

PERIOD_NS = 1_000_000
# The gateway tests pause between batches of samples: a 0.5 s watchdog keeps it out of the way
# there (the watchdog test below uses the shipped 0.1 s), and since their stamps (1 ms per sample)
# fall behind the wall clock over the pauses, samples may be up to 60 s old.
# If discovery matches wheel_speed before the other inputs, the first steps are stale and the
# law then ramps in from 0 N m: a ramp of 1 MN m/s (the hard maximum) keeps that to 80 samples.
GATEWAY = ("watchdog_timeout_s:=0.5", "stamps.max_age_s:=60.0", "limits.torque_ramp_nm_s:=1000000.0")
RAMP_NM_S = 1e6
CODES = C.STATUS_CODES
STATUS = {code: name for name, code in CODES.items()}


@pytest.fixture
def ros(tmp_path):
    harness = RosHarness(tmp_path)
    yield harness
    harness.close()


def short_scenario(tmp_path, duration_s: float, **extra):
    doc = yaml.safe_load((CONFIG / "ep07_sec3.yaml").read_text())
    doc["/**"]["ros__parameters"].update(duration_s=duration_s, **extra)
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_lockstep_over_dds_reproduces_the_offline_loop(tmp_path):
    """Sec. 3, Theorem 3, two processes over DDS in lockstep: the traces equal the offline loop's
    (tolerance 1e-9 on slip, 1e-6 N m on torque: the only difference allowed is the current ->
    torque round trip) and so do the metrics."""
    traces, metrics = run_ros(CONFIG / "ep07_sec3.yaml", CONFIG / "ep07_theorem3.yaml", tmp_path / "run",
                              domain_id=next_domain_id())
    offline, offline_metrics, _ = run_case("theorem3")
    assert traces["t_s"].size == offline["t_s"].size == 5000
    np.testing.assert_allclose(traces["slip"], offline["slip"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(traces["torque_command_nm"], offline["torque_command_nm"], rtol=0, atol=1e-6)
    assert metrics.rms_slip_error == pytest.approx(offline_metrics.rms_slip_error, rel=1e-6)
    assert metrics.adhesion_utilisation == pytest.approx(offline_metrics.adhesion_utilisation, rel=1e-9)
    assert metrics.rms_slip_error <= 0.003 and metrics.adhesion_utilisation >= 0.99
    assert (tmp_path / "run" / "controller.log").read_text().count("law theorem3") == 1


def fifo_permitted() -> bool:
    return os.geteuid() == 0 or resource.getrlimit(resource.RLIMIT_RTPRIO)[0] >= 20


def test_realtime_mode_with_sim_time_tracks(tmp_path):
    """Wall-clock mode: the simulator's timer paces the plant, the controller runs on /clock.
    At real_time_factor 0.2 (200 control steps per wall second, no recorder): what a Python
    controller node sustains here against the simulator with margin (see
    docs/benchmarks.md); at 0.5 the answers come too late and the slip is lost."""
    scenario = short_scenario(tmp_path, 1.5, real_time_factor=0.2)
    # the wall-clock watchdog at 0.5 s, as in the gateway tests: this tests tracking in real time, and
    # this machine stalls a process for 0.1-0.6 s under load (the shipped 0.1 s then ramps the torque
    # down mid-run, as it should on a real drive; the watchdog has its own test). On the raw readings
    # (estimator.type none), as the other tests that measure them: with the Kalman stage of the
    # shipped Theorem 6 config the slip was lost here when 30-40 % of the answers came late
    # (reported; the estimator under late samples is issue 13's)
    # and realtime.catch_up false: a stall of the simulator process itself (up to 0.56 s seen) slows
    # its sim time instead of running the plant open loop through it (the benchmark measures that)
    # Where this user may (root here, or an rtprio limit), both nodes under SCHED_FIFO, the
    # product's option for real time: on this shared machine the load of others starved the
    # controller for > 5 ms (p99 latency 5.8 ms, the slip lost at load 8 once in seven runs after
    # the hot loop; 2 in 3 before it) - what the option is for (docs/benchmarks.md)
    fifo = ("realtime.sched_fifo_priority:=20",) if fifo_permitted() else ()
    traces, metrics = run_ros(scenario, CONFIG / "ep07_theorem6.yaml", tmp_path / "run", mode="realtime",
                              record=False, domain_id=next_domain_id(),
                              controller_overrides=GATEWAY + ("estimator.type:=none",) + fifo,
                              simulator_overrides=("realtime.catch_up:=false",) + fifo, inputs="drive_state")
    # the plant does not wait: a tick late by whole periods advances it without publishing those
    # samples (counted in the simulator's log), so judge by the stamps: on the 1 ms grid, to the end
    stamps_ms = np.round(traces["t_s"] * 1e3)
    assert np.all(np.diff(stamps_ms) >= 1) and stamps_ms[0] == 0 and stamps_ms[-1] == 1499
    assert traces["t_s"].size >= 1350, "more than 10 % of the ticks overran"
    log = (tmp_path / "run" / "simulator.log").read_text()
    assert "realtime: " in log and "answered in time" in log
    assert metrics.rms_slip_error <= 0.003 and metrics.adhesion_utilisation >= 0.99


def _feed(ros, start_k, n, **sample):
    for k in range(start_k, start_k + n):
        ros.publish_sample(k * PERIOD_NS, **sample)
        ros.spin_for(0.0005)
    ros.spin_for(0.1)
    return start_k + n


SETTLING = (CODES["ramping"], CODES["stale_input"], CODES["invalid_input"])


def _prime(ros, timeout_s=20.0):
    """Feed samples until the first command comes back (discovery of every endpoint done) and
    the law is no longer ramping in from stale first steps. Returns the next free sample index;
    the commands of the priming are cleared."""
    k, end = 1, time.monotonic() + timeout_s
    while not ros.commands or not ros.states or ros.states[-1]["status_code"] in SETTLING:
        assert time.monotonic() < end, "the controller never answered"
        k = _feed(ros, k, 20 if ros.commands else 5)
    ros.commands.clear()
    ros.states.clear()
    return k


def test_parameters_through_the_set_parameters_service(ros):
    ctl = ros.start("railslip_control.ros.controller_node", CONFIG / "ep07_theorem3.yaml", "start_enabled:=true",
                    *GATEWAY)
    ros.wait_for_controller()
    k = _feed(ros, _prime(ros), 50)
    assert max(abs(c[2]) for c in ros.commands) > 1000.0
    # valid: a torque limit of 1 kN m takes effect at the next step
    (result,) = ros.set_parameters({"limits.torque_max_nm": 1000.0})
    assert result.successful, result.reason
    first_after = k  # every sample from here on is stepped after the update
    k = _feed(ros, k, 50)
    last = (k - 1) * PERIOD_NS
    ros.spin_until(lambda: any(c[1] == last for c in ros.commands), 10.0, "the answer to the last sample")
    after = [c[2] for c in ros.commands if c[1] >= first_after * PERIOD_NS]
    assert len(after) >= 40 and all(abs(t) <= 1000.0 for t in after)
    assert ros.states[-1]["status_code"] == CODES["saturated"]
    # invalid: rejected with the reason, nothing changed
    (result,) = ros.set_parameters({"gains.k": -1.0})  # outside the declared range
    assert not result.successful and "gains.k out of range" in result.reason
    (result,) = ros.set_parameters({"gains.k": 0.0})  # inside it, but K must be > 0
    assert not result.successful and "gains.k must be > 0" in result.reason
    assert ros.get_parameter("gains.k") == 400.0
    (result,) = ros.set_parameters({"limits.v_min_m_s": 80.0})  # above v_max: the cross-check
    assert not result.successful and "v_max_m_s" in result.reason
    (result,) = ros.set_parameters({"law": "theorem1"})
    assert not result.successful and "read-only" in result.reason.lower()
    assert ros.get_parameter("law") == "theorem3"
    first_after = k
    k = _feed(ros, k, 30)
    last = (k - 1) * PERIOD_NS
    ros.spin_until(lambda: any(c[1] == last for c in ros.commands), 10.0, "the answer to the last sample")
    later = [c[2] for c in ros.commands if c[1] >= first_after * PERIOD_NS]
    assert later and all(abs(t) <= 1000.0 for t in later)  # the valid update still holds
    assert ctl.poll() is None


def test_disabled_controller_publishes_zero_until_enabled(ros):
    ros.start("railslip_control.ros.controller_node", CONFIG / "ep07_theorem3.yaml", *GATEWAY)
    ros.wait_for_controller()
    k = _feed(ros, _prime(ros), 20)
    assert ros.commands and all(c[2] == 0.0 for c in ros.commands)
    assert ros.states[-1]["status_code"] == CODES["disabled"]
    assert ros.enable(True).success
    mark = len(ros.commands)
    _feed(ros, k, 20)
    assert any(c[2] != 0.0 for c in ros.commands[mark:])


def test_diagnostics_count_the_readers_the_output_writers_have_matched(ros):
    """/diagnostics ``torque_command_readers`` / ``controller_state_readers``: the readers the node's
    own writers have matched (what a monitor or recorder must wait for before the first sample: a
    reader can know a writer that does not yet deliver to it). A reader that comes and goes is
    reported both ways (the matched event publishes at once; the 1 s timer otherwise)."""
    from diagnostic_msgs.msg import DiagnosticArray

    ros.start("railslip_control.ros.controller_node", CONFIG / "ep07_theorem3.yaml", *GATEWAY)
    ros.wait_for_controller()

    def readers():
        seen = [C.output_readers(DiagnosticArray(status=[s])).get(C.DEFAULT_AXLE) for s in ros.diagnostics]
        return [r for r in seen if r]

    ros.spin_until(lambda: readers() and readers()[-1] == {C.TORQUE_COMMAND: 1, C.CONTROLLER_STATE: 1}, 20.0,
                   "one reader of each output (this test's)")
    extra = ros.node.create_subscription(JointState, C.TORQUE_COMMAND, lambda m: None, 10)
    ros.spin_until(lambda: readers()[-1] == {C.TORQUE_COMMAND: 2, C.CONTROLLER_STATE: 1}, 20.0, "a second reader")
    ros.node.destroy_subscription(extra)
    ros.spin_until(lambda: readers()[-1] == {C.TORQUE_COMMAND: 1, C.CONTROLLER_STATE: 1}, 20.0, "the reader gone")


# the state a transition of the controller's lifecycle ends in when it succeeds
_GOAL = {Transition.TRANSITION_CONFIGURE: "inactive", Transition.TRANSITION_ACTIVATE: "active",
         Transition.TRANSITION_DEACTIVATE: "inactive", Transition.TRANSITION_CLEANUP: "unconfigured"}


def _state(ros) -> str:
    return ros._call(GetState, "/railslip_controller/get_state", GetState.Request()).current_state.label


def _transition(ros, transition_id: int) -> bool:
    """~/change_state; if its reply is lost (ros_harness._call), the transition took place when the
    node is now in its goal state and was not before; otherwise the request is sent again."""
    request = ChangeState.Request(transition=Transition(id=transition_id))
    before, goal = _state(ros), _GOAL.get(transition_id)

    def taken():
        return ChangeState.Response(success=True) if goal not in (None, before) and _state(ros) == goal else None

    return ros._call(ChangeState, "/railslip_controller/change_state", request, answered_without_reply=taken).success


def test_lifecycle_deactivate_ramps_to_zero_and_sigterm_leaves_at_zero_on_the_hot_loop(ros):
    """The hot loop (the default, railslip_msgs_py/ros/hot_path.py) serves the lifecycle services
    between samples: after ~/change_state deactivate every sample is answered on a ramp to 0 N m
    (status disabled), ~/get_state says inactive; activate brings the law back; SIGTERM ends the
    node with one last 0 N m and exit 0; and the node says its hot loop took the samples."""
    ctl = ros.start("railslip_control.ros.controller_node", CONFIG / "ep07_theorem3.yaml", "start_enabled:=true",
                    *GATEWAY)
    ros.wait_for_controller()
    k = _feed(ros, _prime(ros), 30)
    assert max(abs(c[2]) for c in ros.commands) > 1000.0, [STATUS[int(st["status_code"])] for st in ros.states]
    # transitions the active state does not have are refused and the node goes on (before, rclpy's
    # RCLError ended the spin: the node crashed at full torque, without its last 0 N m)
    for wrong in (Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_CLEANUP, 99):
        assert not _transition(ros, wrong)
    assert ctl.poll() is None and "refused in state active" in ros.log(ctl)
    assert _transition(ros, Transition.TRANSITION_DEACTIVATE)
    first_after = k  # every sample from here on is stepped after the transition
    k = _feed(ros, k, 150)  # |T| < 80 kN m at 1 MN m/s: at 0 within 80 samples
    last = (k - 1) * PERIOD_NS
    ros.spin_until(lambda: any(c[1] == last for c in ros.commands), 10.0, "the answer to the last sample")
    after = [abs(c[2]) for c in ros.commands if c[1] >= first_after * PERIOD_NS]
    assert len(after) >= 140 and after[-1] == 0.0 and after[-60:] == [0.0] * 60
    assert all(b <= a for a, b in zip(after, after[1:])), "the ramp to 0 is monotone"
    assert ros.states[-1]["status_code"] == CODES["disabled"]
    assert _state(ros) == "inactive"
    assert _transition(ros, Transition.TRANSITION_ACTIVATE)
    mark = len(ros.commands)
    k = _feed(ros, k, 50)
    assert any(c[2] != 0.0 for c in ros.commands[mark:])
    before = len(ros.commands)
    ctl.send_signal(signal.SIGTERM)
    code = ctl.wait(15)
    ros.spin_for(0.3)
    log = ros.log(ctl)
    assert code == 0, log[-2000:]
    assert len(ros.commands) > before and ros.commands[-1][2] == 0.0 and "0 N m published" in log
    # each answered sample's wheel_speed was taken by the hot loop (the executor never waits on the inputs)
    taken = re.search(r"hot loop: (\d+) messages taken", log)
    answered = {c[1] for c in ros.commands if c[1] >= 0 and c[1] % PERIOD_NS == 0 and c[1] <= last + 50 * PERIOD_NS}
    assert taken and int(taken.group(1)) >= len(answered) >= 200, log[-2000:]  # 230 fed after priming


def test_bad_input_is_rejected_counted_and_never_acted_on(ros):
    ros.start("railslip_control.ros.controller_node", CONFIG / "ep07_theorem3.yaml", "start_enabled:=true",
                    *GATEWAY)
    ros.wait_for_controller()
    k = _feed(ros, _prime(ros), 30)
    assert ros.states[-1]["status_code"] in (CODES["tracking"], CODES["saturated"])

    def steps_since(mark):  # states of control steps (the watchdog publishes states of its own)
        return [s for s in ros.states[mark:] if s["status_code"] != CODES["watchdog"]]

    mark = len(ros.states)
    # NaN velocity, inf current, NaN wheel speed: rejected, nothing acted on
    ros.velocity.publish(C.vehicle_velocity_msg(ros.stamp(k * PERIOD_NS), math.nan))
    ros.current.publish(C.motor_current_msg(ros.stamp(k * PERIOD_NS), math.inf))
    ros.wheel.publish(C.wheel_speed_msg(ros.stamp(k * PERIOD_NS), {C.DEFAULT_AXLE: math.nan}))
    ros.spin_until(lambda: any(s["stamp_ns"] == k * PERIOD_NS for s in ros.states[mark:]), 10.0,
                   "the answer to the NaN wheel speed")
    # the NaN wheel speed (a good stamp) is answered, but not acted on: the command ramps to 0
    held = steps_since(mark)
    assert [s["status_code"] for s in held] == [CODES["invalid_input"]]
    before = ros.states[mark - 1]["torque_command_nm"]
    assert abs(held[0]["torque_command_nm"] - before) <= RAMP_NM_S * 1e-3 + 1e-6
    assert abs(held[0]["torque_command_nm"]) < abs(before)
    # a wheel speed without this axle's joint (a good stamp) breaks the contract: answered with the
    # next ramp step at once too (before, nothing was answered and the torque was held until the watchdog)
    k += 1
    ros.velocity.publish(C.vehicle_velocity_msg(ros.stamp(k * PERIOD_NS), 10.0))
    ros.current.publish(C.motor_current_msg(ros.stamp(k * PERIOD_NS), 760.0))
    ros.wheel.publish(C.wheel_speed_msg(ros.stamp(k * PERIOD_NS), {"axle_9": 17.6}))
    ros.spin_until(lambda: any(s["stamp_ns"] == k * PERIOD_NS for s in ros.states[mark:]), 10.0,
                   "the answer to the wheel speed without axle_1")
    held = steps_since(mark)
    assert [s["status_code"] for s in held] == [CODES["invalid_input"]] * 2
    assert abs(held[1]["torque_command_nm"]) < abs(held[0]["torque_command_nm"])
    assert abs(held[1]["torque_command_nm"] - held[0]["torque_command_nm"]) <= RAMP_NM_S * 1e-3 + 1e-6
    # out of order: a wheel-speed sample older than the last one is not answered at all
    ros.wheel.publish(C.wheel_speed_msg(ros.stamp((k - 10) * PERIOD_NS), {C.DEFAULT_AXLE: 17.6}))
    ros.spin_for(0.2)
    assert len(steps_since(mark)) == 2
    n_states = len(ros.states)
    # stale: velocity stops, wheel speed goes on -> torque ramps down, status stale_input
    k = _feed(ros, k + 1, 60, skip=(C.VEHICLE_VELOCITY,))
    stale = [s for s in steps_since(n_states) if s["status_code"] == CODES["stale_input"]]
    assert len(stale) >= 30
    ramp = [abs(s["torque_command_nm"]) for s in stale]
    assert all(b <= a for a, b in zip(ramp, ramp[1:]))
    # below the band: v = 0.5 m/s
    k = _feed(ros, k, 20, v=0.5, omega=0.5 * 1.1 / 0.625)
    assert ros.states[-1]["status_code"] == CODES["below_band"]
    assert all(math.isfinite(c[2]) for c in ros.commands)
    ros.spin_until(lambda: any("rejected.wheel_speed.out_of_order" in {kv.key for kv in d.values}
                               for d in ros.diagnostics), 5.0, "diagnostics with every reject count")
    last = [d for d in ros.diagnostics if any(kv.key.startswith("rejected.") for kv in d.values)][-1]
    counts = {kv.key: kv.value for kv in last.values}
    assert counts["rejected.vehicle_velocity.non_finite"] == "1"
    assert counts["rejected.motor_current.non_finite"] == "1"
    assert counts["rejected.wheel_speed.non_finite"] == "1"
    assert counts["rejected.wheel_speed.out_of_order"] == "1"
    assert counts["rejected.wheel_speed.contract"] == "1"


def test_watchdog_ramps_torque_to_zero_when_the_simulator_dies(ros, tmp_path):
    """Kill the simulator mid-run (SIGKILL, no goodbye): the torque command gets to 0
    monotonically, in ramp steps, and /diagnostics says why. How soon is a wall-time property
    (the ramp runs on the wall clock once /clock is frozen): within watchdog_timeout_s (0.1 s) plus
    |T|/torque_ramp_nm_s (at most 80 kN m / 100 kN m/s = 0.8 s) plus a slack of 0.3 s + one tick,
    plus the time the controller itself reports it could not run (a late tick then ramps by the
    whole elapsed time, not further), as the fault-injection test judges its bounds. When is read
    off the controller's own log line for its 0 N m, written right after that publish (the machine's
    wall clock, which this process reads too), not off this process's receipt: once, under a CPU
    hog, the delivery to this process was held ~1.2 s after the SIGKILL while the controller had
    published on time and reported no stall (docs/fail_safe.md, "Where the watchdog runs"). The
    0 N m must still arrive here. Judged by stamps and counts too: no command after the last real
    answer is above it, and the ramp needs more than one step (no jump to 0)."""
    ctl = ros.start("railslip_control.ros.controller_node", CONFIG / "ep07_theorem3.yaml",
                    "start_enabled:=true", "use_sim_time:=true")
    ros.wait_for_controller()
    sim = ros.start("railslip_sim.ros.simulator_node", short_scenario(tmp_path, 30.0))
    ros.spin_until(lambda: len(ros.commands) > 500, 60.0, "500 simulated steps")
    before_kill = time.time()
    sim.send_signal(signal.SIGKILL)
    sim.wait()
    killed, killed_wall = time.monotonic(), time.time()
    # Wait for the 0 N m itself, not a fixed window that a stall of this process could end before the
    # ramp does.
    ros.spin_until(lambda: any(c[0] > killed and c[2] == 0.0 for c in ros.commands), 10.0, "0 N m after the kill")
    ros.spin_for(0.1)
    # Which commands are the ramp is judged by stamps, not by when this process happened to receive
    # them: lockstep answers carry rising sample stamps; once /clock is frozen the watchdog's ramp
    # re-uses the last answered stamp. So the ramp starts at the first command with the last stamp
    # (the last real answer, possibly still in flight at the kill) and everything after it is ramp.
    last_stamp = max(c[1] for c in ros.commands)
    start = next(i for i, c in enumerate(ros.commands) if c[1] == last_stamp)
    ramp = ros.commands[start:]
    torque_at_kill = abs(ramp[0][2])
    assert torque_at_kill > 10_000.0
    assert len(ramp) > 1, "the controller published nothing after the simulator died"
    # the ramp after the kill ends once (the heartbeats are not logged); a stall before the kill that
    # ramped to 0 would have noted its own end before it
    zero_logged = [t for t in ros.log_times(ctl, "watchdog: 0 N m") if t >= before_kill]
    assert len(zero_logged) == 1, ros.log(ctl)[-3000:]
    magnitudes = [abs(c[2]) for c in ramp]
    seen = [(round(c[0] - killed, 3), c[1], c[2]) for c in ramp[:40]]  # (s after the kill, stamp, N m)
    assert all(b <= a for a, b in zip(magnitudes, magnitudes[1:])), seen
    ros.spin_until(lambda: any("no wheel_speed" in d.message for d in ros.diagnostics), 3.0, "diagnosis")
    # The controller's own account of the time it could not run (/diagnostics ``stalls``: end on
    # the node clock, length in ns; its 10 ms timer more than 15 ms late): once /clock is frozen
    # the node clock stands at the last /clock, so the stalls that end there or later are the
    # ramp's. A node that cannot run cannot ramp; at its next tick it ramps by the whole elapsed
    # time, no further. Seen in 1 of ~10 DDS-tier runs under a CPU hog: the loop blocked ~1 s
    # twice right after the SIGKILL (58.4 -> 57.5 kN m, then 0 at +2.04 s); where it blocks is not
    # found (docs/fail_safe.md, "Fault injection").
    reported = len(ros.diagnostics)
    ros.spin_until(lambda: len(ros.diagnostics) > reported, 3.0, "diagnostics after the ramp")
    stalls = [kv.value for d in ros.diagnostics[reported:] for kv in d.values if kv.key == "stalls"]
    assert stalls, "no 'stalls' key in the controller's /diagnostics"
    pairs = {tuple(int(x) for x in item.split(":")) for value in stalls for item in value.split(";") if item}
    ramp_from = last_stamp + ros.stamp_base_ns  # the node clock at the last real answer
    stalled_s = sum(length for end, length in pairs if end >= ramp_from) * 1e-9
    # how soon: watchdog_timeout_s + |T|/torque_ramp_nm_s + 0.3 s + one tick, plus the time the node
    # reports it could not run; by the controller's clock and log, after this process saw the kill
    assert zero_logged[0] - killed_wall <= 0.1 + torque_at_kill / 100_000.0 + 0.3 + 0.01 + stalled_s, (
        seen, sorted(pairs), ros.log(ctl)[-3000:])
    # ramped, not cut: two steps or more between the last answer and 0 -- or, if a stall covers
    # what was left of the ramp, one: a late tick ramps by the whole elapsed time, no further
    longest_s = max((length for _, length in pairs), default=0) * 1e-9
    before_zero = magnitudes[magnitudes.index(0.0) - 1]
    steps = sum(0.0 < m < torque_at_kill for m in magnitudes)
    assert steps >= 2 or (steps == 1 and before_zero <= 100_000.0 * (longest_s + 0.02)), (seen, stalls)
    assert ctl.poll() is None


@pytest.mark.parametrize("law", ["pi_slip", "readhesion", "sliding_mode"])
def test_the_node_runs_the_baselines_too(ros, law):
    ros.start("railslip_control.ros.controller_node", CONFIG / f"ep07_{law}.yaml", "start_enabled:=true", *GATEWAY)
    ros.wait_for_controller()
    _feed(ros, _prime(ros), 30)
    assert len(ros.commands) >= 20
    assert all(math.isfinite(c[2]) for c in ros.commands) and any(c[2] != 0.0 for c in ros.commands)
    assert ros.states[-1]["status_code"] in (CODES["tracking"], CODES["saturated"])


def test_lockstep_resends_the_sample_in_flight_to_a_controller_that_matched_after_it(ros, tmp_path):
    """The simulator starts once each sensor topic has wait_for_subscribers (1) subscribers; a
    recorder alone meets that (here: this test's node), so sample 0 can go out before the controller
    matched, and volatile QoS never delivers it. Before, lockstep then waited for ever ("no torque
    command for sample 0"); now, after lockstep_timeout_s without an answer, the sample in flight
    goes out again unchanged and the run completes. Judged by stamps and counts."""
    seen = []
    for topic, msg_type in ((C.WHEEL_SPEED, JointState), (C.VEHICLE_VELOCITY, TwistStamped),
                            (C.MOTOR_CURRENT, Vector3Stamped), (C.DESIRED_SLIP, Vector3Stamped)):
        ros.node.create_subscription(msg_type, topic, (lambda m, t=topic: seen.append((t, C.stamp_ns(m)))), 100)
    sim = ros.start("railslip_sim.ros.simulator_node", short_scenario(tmp_path, 0.05), "lockstep_timeout_s:=0.3")
    ros.spin_until(lambda: (C.WHEEL_SPEED, 0) in seen, 30.0, "sample 0 (to this node only)")
    ctl = ros.start("railslip_control.ros.controller_node", CONFIG / "ep07_theorem3.yaml", "start_enabled:=true",
                    "use_sim_time:=true")
    ros.spin_until(lambda: sim.poll() is not None, 60.0, "the simulator's end")
    ros.spin_for(0.3)
    log = ros.log(sim)
    assert sim.returncode == 0 and "scenario done: 50 steps" in log and "re-sent" in log, log[-2000:]
    assert seen.count((C.WHEEL_SPEED, 0)) >= 2  # sample 0 again, the same stamp
    assert {s for t, s in seen if t == C.WHEEL_SPEED} == {k * PERIOD_NS for k in range(50)}
    # every sample answered (lockstep advances only on the answer to the sample in flight)
    received = re.search(r"scenario done: 50 steps, (\d+) commands received", log)
    assert received and int(received.group(1)) >= 50, log[-2000:]
    assert ctl.poll() is None


LOSE_ONE_SAMPLE = """
import sys
from railslip_control.ros import controller_node as node_module

original, count = node_module.ControllerNode.on_drive_state, [0]

def on_drive_state(self, msg):  # the 30th drive_state lost on its way in (as a missed wake-up)
    count[0] += 1
    if count[0] != 30:
        original(self, msg)

node_module.ControllerNode.on_drive_state = on_drive_state
sys.exit(node_module.main(sys.argv))
"""


def test_lockstep_resends_a_lost_sample_while_the_controllers_watchdog_speaks(ros, tmp_path):
    """A sample in flight that the controller never got: its frozen-clock watchdog then publishes
    (a ramp every 10 ms, then 0 N m once a second, stamped with an earlier sample). Before, every
    such command reset the simulator's silence timer, so with the default lockstep_timeout_s
    (2 s) the re-send never came and lockstep waited for ever (seen once in CI under load, 413 s);
    the timer now runs from when the sample in flight went out. Judged by counts in the logs."""
    import subprocess
    import sys

    script = tmp_path / "lossy_controller.py"
    script.write_text(LOSE_ONE_SAMPLE)
    log = open(tmp_path / "lossy.log", "w")
    env = dict(os.environ, PYTHONPATH=str(CONFIG.parent), PYTHONUNBUFFERED="1")
    ctl = subprocess.Popen([sys.executable, str(script), "--ros-args", "--params-file", str(CONFIG / "ep07_theorem3.yaml"),
                            *[a for p in ("start_enabled:=true", "use_sim_time:=true", "input_topics:=drive_state")
                              for a in ("-p", p)]], env=env, stdout=log, stderr=subprocess.STDOUT)
    ctl.log_path = log.name
    ros.procs.append(ctl)
    ros.spin_until(lambda: ros.node.count_subscribers(C.DRIVE_STATE) > 0, 30.0, "the controller on drive_state")
    sim = ros.start("railslip_sim.ros.simulator_node", short_scenario(tmp_path, 0.1), "inputs:=drive_state")
    ros.spin_until(lambda: sim.poll() is not None, 40.0, "the simulator's end (a lost sample re-sent)")
    text = ros.log(sim)
    assert sim.returncode == 0 and "scenario done: 100 steps" in text and "1 samples re-sent" in text, text[-2000:]
    assert "no torque command for sample 29" in text, text[-2000:]
    assert "no wheel_speed for" in ros.log(ctl)  # its watchdog spoke meanwhile
    assert ctl.poll() is None


CRASH_AFTER_COMMANDS = """
import sys
from railslip_control.ros import controller_node as node_module

original, count = node_module.ControllerNode._publish, [0]

def _publish(self, out):  # a bug of ours, injected: the 400th command raises
    count[0] += 1
    if count[0] == 400:
        raise ZeroDivisionError("injected")
    original(self, out)

node_module.ControllerNode._publish = _publish
sys.exit(node_module.main(sys.argv))
"""


def test_an_unexpected_error_in_the_node_leaves_with_zero_and_exit_1(ros, tmp_path):
    """Whatever raises inside the spin (a bug; injected here into the 400th command) ends the node with
    one last 0 N m command and exit code 1, the error in the log. Before, the exception went
    straight out of main(): the process died with the drive holding its last torque."""
    import subprocess
    import sys

    script = tmp_path / "crashing_controller.py"
    script.write_text(CRASH_AFTER_COMMANDS)
    log = open(tmp_path / "crash.log", "w")
    env = dict(os.environ, PYTHONPATH=str(CONFIG.parent), PYTHONUNBUFFERED="1")
    ctl = subprocess.Popen([sys.executable, str(script), "--ros-args", "--params-file", str(CONFIG / "ep07_theorem3.yaml"),
                            *[a for p in ("start_enabled:=true", *GATEWAY) for a in ("-p", p)]],
                           env=env, stdout=log, stderr=subprocess.STDOUT)
    ctl.log_path = log.name
    ros.procs.append(ctl)
    ros.wait_for_controller()
    k = _prime(ros)
    while ctl.poll() is None:
        k = _feed(ros, k, 20)
        assert k < 200_000
    ros.spin_for(0.3)
    text = ros.log(ctl)
    assert ctl.returncode == 1 and "ZeroDivisionError" in text and "0 N m published" in text, text[-2000:]
    assert max(abs(c[2]) for c in ros.commands) > 1000.0 and ros.commands[-1][2] == 0.0
