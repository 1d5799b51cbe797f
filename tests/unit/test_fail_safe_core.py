# SPDX-License-Identifier: Apache-2.0
"""The fail-safe rules of ControllerCore and the input monitor, without ROS (docs/fail_safe.md).

Property-based (hypothesis) over every law and every input: whatever floats arrive, nothing
raises, every command is finite and within torque_max, and whenever the law is not tracking (or
has just taken over) the command moves at most torque_ramp_nm_s x dt per step."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from railslip_control.laws import registry
from railslip_control.runtime import parameters as P
from railslip_control.runtime.core import ControllerCore
from railslip_control.supervision.input_monitor import FUTURE, OUT_OF_ORDER, REPEATED, TOO_OLD, InputMonitor
from railslip_msgs_py.contract.messages import Sample
from railslip_msgs_py.contract.names import (
    DESIRED_SLIP,
    DRIVE_STATE,
    MOTOR_CURRENT,
    VEHICLE_ACCELERATION,
    VEHICLE_VELOCITY,
    WHEEL_SPEED,
)

MS = 1_000_000
LAWS = tuple(registry.LAWS)
TRACKING = ("tracking", "saturated")
RAMP = P.defaults()["limits.torque_ramp_nm_s"]
T_MAX = P.defaults()["limits.torque_max_nm"]
# plausibility limits wide open (the table's upper bounds): the law itself sees absurd values
WIDE_OPEN = {name: P.SPECS[name].hi for name in P.SPECS if name.startswith("plausibility.")}


def core_for(law: str, **extra) -> ControllerCore:
    return ControllerCore({**P.defaults(), "law": law, "start_enabled": True, **extra})


def feed(core, k, omega=17.6, v=10.0, i_q=760.0, accel=3.0, now_ns=None, wall_ns=None):
    """One sample of every input, the trigger last; the steps it completed (also a pending one)."""
    t, out = k * MS, []
    for topic, sample in ((VEHICLE_VELOCITY, Sample(t, v)), (MOTOR_CURRENT, Sample(t, i_q, 0.0)),
                          (VEHICLE_ACCELERATION, Sample(t, accel))):
        out += core.offer(topic, sample, now_ns, wall_ns)
    return out + core.offer(WHEEL_SPEED, Sample(t, omega), now_ns, wall_ns)


def steps(core, k0, n, **sample):
    out = []
    for k in range(k0, k0 + n):
        out += feed(core, k, **sample)
    return out


# -- the properties ------------------------------------------------------------------------------
any_float = st.floats(allow_nan=True, allow_infinity=True)
value = {
    "omega": st.one_of(st.floats(-5.0, 120.0), any_float),
    "v": st.one_of(st.floats(-70.0, 70.0), any_float),
    "i_q": st.one_of(st.floats(-3000.0, 3000.0), any_float),
    "accel": st.one_of(st.floats(-10.0, 10.0), any_float),
    "s_d": st.one_of(st.floats(-0.5, 0.5), any_float),
    "s_d_rate": st.one_of(st.floats(-5.0, 5.0), any_float),
}
event = st.fixed_dictionaries({
    **value,
    "gap": st.sampled_from((1, 1, 1, 1, 2, 3, 50)),  # ms to the next sample
    "skip": st.sets(st.sampled_from((VEHICLE_VELOCITY, MOTOR_CURRENT, VEHICLE_ACCELERATION, WHEEL_SPEED))),
    "toggle": st.sampled_from((False,) * 15 + (True,)),  # disable/enable now and then
})


@settings(max_examples=120, deadline=None)
@given(law=st.sampled_from(LAWS), wide_open=st.booleans(), events=st.lists(event, min_size=1, max_size=60))
def test_any_input_gives_a_finite_bounded_ramp_limited_command(law, wide_open, events):
    core = core_for(law, **(WIDE_OPEN if wide_open else {}))
    t, outs = 0, []
    for e in events:
        t += e["gap"] * MS
        if e["toggle"]:
            core.set_enabled(not core.enabled)
        for topic, sample in ((VEHICLE_VELOCITY, Sample(t, e["v"])), (MOTOR_CURRENT, Sample(t, e["i_q"], 0.0)),
                              (VEHICLE_ACCELERATION, Sample(t, e["accel"])),
                              (DESIRED_SLIP, Sample(t, e["s_d"], e["s_d_rate"])),
                              (WHEEL_SPEED, Sample(t, e["omega"]))):
            if topic not in e["skip"]:
                outs += core.offer(topic, sample)
    period = core.period_ns
    for prev, out in zip(outs, outs[1:]):
        assert math.isfinite(out.command_nm) and abs(out.command_nm) <= T_MAX
        gap = out.stamp_ns - prev.stamp_ns  # a ramp covers the stamp gap, a ramp-in at most the watchdog timeout
        toward_zero = prev.command_nm * out.command_nm >= 0.0 and abs(out.command_nm) <= abs(prev.command_nm)
        dt_s = (gap * 1e-9 if toward_zero else min(gap * 1e-9, 0.1)) if gap > 0 else period * 1e-9
        if not (prev.status in TRACKING and out.status in TRACKING):
            assert abs(out.command_nm - prev.command_nm) <= RAMP * dt_s + 1e-6, (prev, out)
    assert all(math.isfinite(o.command_nm) and abs(o.command_nm) <= T_MAX for o in outs)


@settings(max_examples=60, deadline=None)
@given(law=st.sampled_from(LAWS), field=st.sampled_from(tuple(value)),
       x=st.one_of(st.floats(1e6, 1e308), st.floats(-1e308, -1e6)))
def test_huge_finite_inputs_reach_the_law_and_never_raise(law, field, x):
    """Theorem 6 with wheel speed 1e160, an s_d rate or an acceleration of 1e300 used to raise
    OverflowError in the law; straight into the law (no plausibility limits), and through the core."""
    ctrl = P.make_law({**P.defaults(), "law": law})
    limits = ctrl.limits
    args = {"omega": 17.6, "v": 10.0, "i_q": 40_000.0, "accel": 3.0, "s_d": 0.1, "s_d_rate": 0.0, field: x}
    for _ in range(3):
        t_z = ctrl.step(args["omega"], args["v"], args["i_q"], args["s_d"], 1e-3, accel_m_s2=args["accel"],
                        s_d_rate_1_s=args["s_d_rate"])
        assert math.isfinite(t_z) and abs(t_z) <= limits.torque_max_nm
    core = core_for(law, **WIDE_OPEN)
    outs = steps(core, 1, 5) + steps(core, 6, 5, **{k: args[k] for k in ("omega", "v", "i_q", "accel")})
    assert all(math.isfinite(o.command_nm) and abs(o.command_nm) <= T_MAX for o in outs)


# -- ramps on every transition -------------------------------------------------------------------
@pytest.mark.parametrize("law", ["theorem3", "theorem6", "pi_slip", "sliding_mode"])
def test_enable_after_disabled_ramps_in_from_zero(law):
    core = ControllerCore({**P.defaults(), "law": law})  # disabled: 0 N m answered
    assert {o.command_nm for o in steps(core, 1, 10)} == {0.0}
    core.set_enabled(True)
    outs = steps(core, 11, 1000)
    commands = [o.command_nm for o in outs]
    assert abs(commands[0]) <= RAMP * 1e-3 + 1e-9
    ramping = [o for o in outs if o.status == "ramping"]
    assert ramping and all(abs(b.command_nm - a.command_nm) <= RAMP * 1e-3 + 1e-6 for a, b in zip(outs, outs[1:])
                           if a.status == "ramping")
    assert outs[-1].status in TRACKING  # the ramp ends where the law's command is met


def test_the_first_command_after_start_enabled_is_the_laws_own():
    """The one unramped start (docs/fail_safe.md): lockstep equals the offline loop."""
    out = steps(core_for("theorem3"), 1, 1)
    assert out[0].status in TRACKING and abs(out[0].command_nm) > RAMP * 1e-3


def test_recovery_after_stale_input_and_after_a_retune_is_ramped():
    core = core_for("theorem3")
    before = steps(core, 1, 20)[-1].command_nm
    assert abs(before) > 10_000.0
    for k in range(21, 71):  # velocity stops for 50 ms: stale, ramp towards 0
        core.offer(MOTOR_CURRENT, Sample(k * MS, 760.0, 0.0))
        core.offer(VEHICLE_ACCELERATION, Sample(k * MS, 3.0))
        core.offer(WHEEL_SPEED, Sample(k * MS, 17.6))
    low = core.applied_nm
    assert abs(low) < abs(before) - 2_000.0  # stale after 20 ms, then 100 N m per ms
    after = steps(core, 71, 5)  # the first is the pending sample 70, completed by velocity 71
    assert [o.status for o in after] == ["ramping"] * 6
    assert all(abs(o.command_nm - low) <= RAMP * 1e-3 * (i + 1) + 1e-6 for i, o in enumerate(after))
    # a retune that moves the law's command by kilo-newton-metres is ramped too
    core = core_for("theorem3")
    steps(core, 1, 200)
    assert not core.update({"gains.k": 100.0})
    prev = core.applied_nm
    out = steps(core, 201, 1)[0]
    assert abs(out.command_nm - prev) <= RAMP * 1e-3 + 1e-6


def test_lowering_the_torque_limit_takes_effect_at_once():
    core = core_for("theorem3")
    assert abs(steps(core, 1, 20)[-1].command_nm) > 10_000.0
    assert not core.update({"limits.torque_max_nm": 1000.0})
    assert all(abs(o.command_nm) <= 1000.0 for o in steps(core, 21, 5))


@pytest.mark.parametrize("then", ["rejected_trigger", "watchdog"])
def test_a_lowered_torque_limit_holds_in_steps_that_never_reach_the_law(then):
    """The limit lowered, and the next triggers rejected (a NaN wheel speed: answered with a ramp) or gone (the
    watchdog ramps): the commands are within the new limit from the first on, as in a step that reaches the
    law. The law is retuned at its next step, and these outputs used its old limit: 80 kN m ramping down
    for 0.8 s against a limit of 1 kN m."""
    core = core_for("theorem3")
    for k in range(1, 21):
        feed(core, k, now_ns=k * MS, wall_ns=k * MS)
    assert abs(core.applied_nm) > 10_000.0
    assert not core.update({"limits.torque_max_nm": 1000.0})
    if then == "rejected_trigger":
        outs = []
        for k in range(21, 26):
            outs += feed(core, k, omega=math.nan, now_ns=k * MS, wall_ns=k * MS)
        assert [o.status for o in outs] == ["invalid_input"] * 5
    else:
        outs = [o for w in range(130, 200, 10) if (o := core.tick(w * MS, w * MS)) is not None]
        assert outs and {o.status for o in outs} == {"watchdog"}
    assert all(abs(o.command_nm) <= 1000.0 for o in outs), [o.command_nm for o in outs]
    assert outs[-1].command_nm < outs[0].command_nm or outs[-1].command_nm == 0.0  # and it ramps on to 0


@pytest.mark.parametrize("s_d_mode", ["fixed", "peak_seeking"])
def test_a_live_update_of_the_model_and_the_limit_reaches_the_supervisor(s_d_mode):
    """A live update of model.* or limits.torque_max_nm keeps the re-adhesion supervisor's state (no
    supervisor.* changed) but must give it, and its peak seekers' adhesion observers, the new model and drive
    limit, as a node started with them has: the landing prediction and the observers used the old wheel
    radius, inertia and torque limit until the node restarted."""
    base = P.load_params_file(P.config_dir() / "ep07_theorem3_cfb.yaml")
    core = ControllerCore({**base, "start_enabled": True, "s_d_mode": s_d_mode})
    steps(core, 1, 20)
    kept = core.supervisor
    assert not core.update({"model.wheel_radius_m": 0.55, "model.wheel_inertia_kg_m2": 90.0,
                            "limits.torque_max_nm": 30_000.0})
    steps(core, 21, 1)
    fresh = P.make_supervisor(core.values)
    sup = core.supervisor
    assert sup is kept and sup.model == fresh.model and sup.torque_max_nm == fresh.torque_max_nm == 30_000.0
    for seeker, new in ((sup.peak_seeker, fresh.peak_seeker), (sup.hand_back_seeker, fresh.hand_back_seeker)):
        assert (seeker is None) == (new is None)
        if seeker is not None:
            assert seeker.observer.model == new.observer.model
    for s, rate, omega, torque in ((0.3, -2.0, 22.0, 20_000.0), (0.25, -1.0, 21.0, 35_000.0)):
        assert sup.landing_stop(s, rate, omega, torque, 1.0) == fresh.landing_stop(s, rate, omega, torque, 1.0)


@pytest.mark.parametrize("estimator", ["kalman", "kalman_oscillator"])
def test_a_live_update_of_the_model_reaches_the_estimators_prior(estimator):
    """A live update of the model keeps the Kalman stage's state and gives it the new model; the prior of
    the adhesion force it restarts with (the model's largest force, N_0 max mu_0) must be the new model's
    too, as a node started with it has. It was computed once, from the model the stage was built with."""
    core = core_for("theorem3", **{"estimator.type": estimator})
    steps(core, 1, 20)
    assert not core.update({"model.mass_kg": 30_000.0, "model.adhesion.mu_max": 0.3})
    steps(core, 21, 1)
    fresh = P.make_estimator(core.values)
    assert core.estimator.model == fresh.model
    assert core.estimator.force_prior_n == fresh.force_prior_n != P.make_estimator(P.defaults()).force_prior_n


@pytest.mark.parametrize("then", ["stops", "non_finite", "implausible"])
def test_an_acceleration_the_law_does_not_need_is_fused_only_while_fresh_and_accepted(then):
    """Theorem 3 does not need dv/dt, but the Kalman stage fuses it (estimator.accel_noise_m_s2 > 0). When
    the acceleration stream stops, or its samples are rejected, the stage must not go on fusing the last good
    reading (here +0.3 m/s^2 for 300 ms after the vehicle began to brake at -0.5): it gets the reading while
    it is fresh (stale_after_s) and accepted, then none, as a replay of the stage with those readings
    shows. Before, the last good reading was fused for ever."""
    core = core_for("theorem3", **{"estimator.type": "kalman", "estimator.accel_noise_m_s2": 0.02})
    replay, torque = P.make_estimator(core.values), P.current_map(core.values).torque_nm(760.0, 0.0)
    bad = {"stops": None, "non_finite": math.nan, "implausible": 1e9}[then]
    for k in range(1, 600):
        t = k * MS
        v, omega = 10.0 + 0.3e-3 * k, 17.6 * (1.0 + 0.3e-4 * k)
        core.offer(VEHICLE_VELOCITY, Sample(t, v))
        core.offer(MOTOR_CURRENT, Sample(t, 760.0, 0.0))
        if k < 300:
            core.offer(VEHICLE_ACCELERATION, Sample(t, 0.3))
        elif bad is not None:
            core.offer(VEHICLE_ACCELERATION, Sample(t, bad))
        done = core.offer(WHEEL_SPEED, Sample(t, omega))
        # the reading in force: the last good one while it is fresh (20 ms), unless a rejected one followed
        fused = 0.3 if k < 300 or (bad is None and k < 320) else math.nan
        if then == "stops" and k == 300:  # the fused stream followed the clock: its reading of 300 is
            assert not done  # waited for (input_monitor, awaited), until the next wheel-speed sample
            continue
        if then == "stops" and k == 301:  # then step 300 is taken with the freshest values there are
            assert [o.stamp_ns for o in done] == [300 * MS, t]
            replay.step(17.6 * (1.0 + 0.3e-4 * 300), v, fused, torque, 1e-3)
        else:
            assert [o.stamp_ns for o in done] == [t]
        replay.step(omega, v, fused, torque, 1e-3)
    est = core.estimator
    assert (est.v_m_s, est.accel_m_s2, est.adhesion_force_n) == (replay.v_m_s, replay.accel_m_s2,
                                                                  replay.adhesion_force_n)


def test_a_fused_acceleration_is_waited_for_so_the_order_of_arrival_changes_nothing():
    """In lockstep the topics of one stamp arrive in any order. Theorem 3 does not take dv/dt, the Kalman
    stage fuses it (estimator.accel_noise_m_s2 > 0): its reading of the trigger's stamp is waited for
    (input_monitor, ``awaited``), so an acceleration that comes after the wheel speed gives the same
    commands and estimates as one before it. Before, such a step fused the previous reading."""
    def run(accel_last: bool):
        core = core_for("theorem3", **{"estimator.type": "kalman", "estimator.accel_noise_m_s2": 0.02})
        out = []
        for k in range(1, 400):
            t = k * MS
            out += core.offer(VEHICLE_VELOCITY, Sample(t, 10.0 + 0.3e-3 * k))
            out += core.offer(MOTOR_CURRENT, Sample(t, 760.0, 0.0))
            accel = Sample(t, 0.3 + 0.2 * math.sin(k * 0.05))
            if not accel_last:
                out += core.offer(VEHICLE_ACCELERATION, accel)
            out += core.offer(WHEEL_SPEED, Sample(t, 17.6 * (1.0 + 0.3e-4 * k)))
            if accel_last:
                out += core.offer(VEHICLE_ACCELERATION, accel)
        est = core.estimator
        return [(o.stamp_ns, o.command_nm) for o in out], (est.v_m_s, est.accel_m_s2, est.adhesion_force_n)

    first, last = run(False), run(True)
    assert len(first[0]) == 399 and first == last


def test_a_tightened_plausibility_limit_judges_the_next_steps_samples():
    """plausibility.velocity_max_m_s lowered below the velocity the gateway sends: the next step's samples
    are judged by the new limit (rejected: the step is held and ramps), not acted on. Before, the monitor
    took the new limits only at the retune inside that step, after its samples were accepted."""
    core = core_for("theorem3")
    steps(core, 1, 20)
    assert not core.update({"plausibility.velocity_max_m_s": 5.0})
    out = steps(core, 21, 4)  # the step of each sample is completed by the next one's velocity
    assert len(out) == 3 and {o.status for o in out} == {"invalid_input"}
    assert core.monitor.rejected[VEHICLE_VELOCITY] == {"implausible": 4}


def test_an_absurd_acceleration_is_rejected_and_the_law_restarts_only_if_it_gets_through():
    """Theorem 6 and an acceleration of 1e300: through the core it is implausible (rejected, the
    command ramps); handed to the law directly the law restarts its state instead of raising."""
    core = core_for("theorem6")
    before = steps(core, 1, 20)[-1].command_nm
    out = steps(core, 21, 4, accel=1e300)
    assert out and {o.status for o in out} == {"invalid_input"}
    assert abs(out[-1].command_nm - before) <= len(out) * 2 * RAMP * 1e-3 + 1e-6
    assert core.monitor.rejected[VEHICLE_ACCELERATION] == {"implausible": 4}
    law = P.make_law({**P.defaults(), "law": "theorem6"})
    for _ in range(5):
        law.step(17.6, 10.0, 40_000.0, 0.1, 1e-3, accel_m_s2=3.0)
    t_z = law.step(17.6, 10.0, 40_000.0, 0.1, 1e-3, accel_m_s2=1e300)
    assert math.isfinite(t_z) and abs(t_z) <= law.limits.torque_max_nm and law.state_finite()


# -- stamps -------------------------------------------------------------------------------------
def test_stamp_rules_against_the_node_clock_and_the_stream():
    mon = InputMonitor((VEHICLE_VELOCITY,), 20 * MS, 0, future_tolerance_ns=50 * MS, max_age_ns=1000 * MS,
                       resync_samples=3)
    now = 10_000 * MS
    assert mon.offer(VEHICLE_VELOCITY, Sample(now + 51 * MS, 1.0), now) == FUTURE
    assert mon.offer(VEHICLE_VELOCITY, Sample(now - 1001 * MS, 1.0), now) == TOO_OLD
    assert mon.offer(VEHICLE_VELOCITY, Sample(now, 1.0), now) is None
    assert mon.offer(VEHICLE_VELOCITY, Sample(now, 1.0), now) == REPEATED
    # a single future stamp (no clock to judge it) does not silence the stream for ever: a jump
    # back followed by 3 increasing samples is a new time base
    assert mon.offer(VEHICLE_VELOCITY, Sample(now + 3600_000 * MS, 1.0)) is None
    assert mon.offer(VEHICLE_VELOCITY, Sample(now + 1 * MS, 1.0)) == OUT_OF_ORDER
    assert mon.offer(VEHICLE_VELOCITY, Sample(now + 2 * MS, 1.0)) == OUT_OF_ORDER
    assert mon.offer(VEHICLE_VELOCITY, Sample(now + 3 * MS, 1.0)) is None
    assert mon.latest[VEHICLE_VELOCITY].stamp_ns == now + 3 * MS
    assert mon.events == {"time_base_resync.vehicle_velocity": 1}
    assert mon.rejected[VEHICLE_VELOCITY] == {FUTURE: 1, TOO_OLD: 1, REPEATED: 1, OUT_OF_ORDER: 2}


def test_a_gateway_restart_resynchronises_after_n_samples_and_ramps_in():
    core = core_for("theorem3")
    steps(core, 1, 3000)  # 3 s on the old time base
    n = P.defaults()["stamps.resync_samples"]
    before = core.applied_nm
    outs = steps(core, 1, n + 5)  # the gateway restarts at t = 1 ms
    statuses = [o.status for o in outs]
    # the first sample behind the time base is not answered (a stray one would not be either), the
    # next ones ramp towards 0 (resync), then the new time base is taken and the law ramps in
    assert statuses == ["resync"] * (n - 2) + ["ramping"] * 6, statuses
    assert [o.stamp_ns for o in outs] == [k * MS for k in range(2, n + 6)]
    assert abs(outs[0].command_nm - before) <= RAMP * 1e-3 + 1e-6
    assert core.monitor.events["time_base_resync.wheel_speed"] == 1


def test_an_input_stamped_ahead_of_the_trigger_is_stale():
    core = core_for("theorem3")
    steps(core, 1, 5)
    core.offer(VEHICLE_VELOCITY, Sample(1000 * MS, 10.0))  # 1 s ahead, no node clock to reject it
    outs = [core.offer(WHEEL_SPEED, Sample(k * MS, 17.6)) for k in range(6, 9)]
    assert [o[0].status for o in outs if o] == ["stale_input"] * len([o for o in outs if o])
    assert "ahead of wheel_speed" in core.stale_reasons[0]


# -- the watchdog -------------------------------------------------------------------------------
def test_wall_watchdog_in_real_time_holds_the_law_and_stamps_with_the_node_clock():
    core = core_for("theorem3")
    wall = 0
    for k in range(1, 101):
        wall = k * MS
        feed(core, k, wall_ns=wall, now_ns=k * MS)
    before = core.applied_nm
    assert core.tick(wall + 100 * MS, (100 + 100) * MS) is None  # exactly the timeout: not yet
    out = core.tick(wall + 150 * MS, 250 * MS)
    assert out.status == "watchdog" and not out.step and out.stamp_ns == 250 * MS
    assert abs(out.command_nm - before) == pytest.approx(RAMP * 0.05, rel=1e-9)
    assert core.law.status == "watchdog"
    zero = [core.tick(wall + (150 + 10 * i) * MS, (250 + 10 * i) * MS) for i in range(1, 200)]
    zeros = [o for o in zero if o is not None and o.command_nm == 0.0]
    assert zeros and len(zeros) <= 2  # at 0 N m: once, then once a second
    resumed = steps(core, 2000, 3)
    assert resumed[0].status == "ramping" and abs(resumed[0].command_nm) <= RAMP * 2e-3 + 1e-9  # dt: 2 periods


def test_the_watchdog_ramp_s_end_is_noted_once_with_its_wall_time_and_not_for_the_heartbeats():
    """The node logs core.notes after the publish; a test of the node reads the ramp's end off that
    line's time (tests/dds/test_ros_nodes.py), so it must come once per ramp, with the first 0 N m."""
    core = core_for("theorem3")
    for k in range(1, 101):
        feed(core, k, wall_ns=k * MS, now_ns=k * MS)
    outs = [(i, core.tick(100 * MS + i * 10 * MS, 100 * MS + i * 10 * MS)) for i in range(1, 400)]
    zeros = [i for i, o in outs if o is not None and o.command_nm == 0.0]
    assert len(zeros) >= 3  # the first 0 N m, then the heartbeats a second apart
    assert len(core.notes) == 1
    first = zeros[0] * 10 * MS
    assert core.notes[0] == f"watchdog: 0 N m, {first * 1e-9:.3f} s of wall time after the last wheel_speed sample"
    core.notes.clear()
    for k in range(6000, 6300):  # good samples again (the torque ramps in), then silent again
        feed(core, k, wall_ns=k * MS, now_ns=k * MS)
    assert core.applied_nm != 0.0 and not core.notes
    for i in range(1, 300):
        core.tick(6300 * MS + i * 10 * MS, 6300 * MS + i * 10 * MS)
    assert len(core.notes) == 1


def test_a_trigger_that_arrives_late_is_in_the_nodes_account_merged_and_reported():
    """The wall watchdog counts from a sample's arrival: a wheel-speed sample re-sent by the
    transport 110 ms after its stamp holds the torque that much longer than its stamp says. The
    node says so in /diagnostics ``late_inputs`` (arrival:stamp-to-arrival, node clock), one
    interval for a run of late samples; samples on time, or late by at most LATE_NS, are not in it."""
    from railslip_control.runtime.core import LATE_NS

    core = core_for("theorem3")
    for k in range(1, 101):  # on time, and 15 ms late (not more than LATE_NS): not late
        feed(core, k, wall_ns=k * MS, now_ns=k * MS + (LATE_NS if k == 50 else 0))
    assert list(core.late_inputs) == []
    for k in range(101, 111):  # samples 101-110 held back by the transport, delivered together at 211 ms
        feed(core, k, wall_ns=211 * MS, now_ns=211 * MS)
    assert core.tick(211 * MS + 100 * MS, 311 * MS) is None  # the watchdog counts from the arrival
    feed(core, 111, wall_ns=230 * MS, now_ns=230 * MS)  # stamped before the last arrival: the same interval
    assert list(core.late_inputs) == [(230 * MS, 129 * MS)]
    for k in range(230, 250):
        feed(core, k, wall_ns=k * MS, now_ns=k * MS)
    feed(core, 250, wall_ns=280 * MS, now_ns=280 * MS)  # late again, later: a second interval
    assert list(core.late_inputs) == [(230 * MS, 129 * MS), (280 * MS, 30 * MS)]
    kv = dict(core.diagnostics(290 * MS)[2])
    assert kv["late_inputs"] == f"{230 * MS}:{129 * MS};{280 * MS}:{30 * MS}"


def test_frozen_clock_watchdog_never_touches_the_law_in_lockstep():
    """Under sim time a wall-clock stall (a slow lockstep) publishes ramps that carry the last
    answered stamp, and leaves the law alone: afterwards the loop goes on exactly as without it."""
    def run(stall):
        core = ControllerCore({**P.defaults(), "start_enabled": True}, sim_time=True)
        outs, wd = [], []
        for k in range(1, 301):
            wall = k * MS + (1200 * MS if stall and k > 150 else 0)
            if stall and k == 151:
                wd = [core.tick(150 * MS + i * 10 * MS, 150 * MS) for i in range(1, 120)]
            outs += feed(core, k, now_ns=k * MS, wall_ns=wall)
        return outs, [o for o in wd if o is not None]
    plain, _ = run(False)
    stalled, watchdog = run(True)
    assert watchdog and all(o.stamp_ns == 150 * MS and o.status == "watchdog" for o in watchdog)
    assert watchdog[-1].command_nm == 0.0
    assert [(o.stamp_ns, o.command_nm, o.status) for o in plain] == [(o.stamp_ns, o.command_nm, o.status)
                                                                     for o in stalled]


def test_sim_clock_watchdog_fires_on_sim_time():
    core = ControllerCore({**P.defaults(), "start_enabled": True}, sim_time=True)
    for k in range(1, 51):
        feed(core, k, now_ns=k * MS, wall_ns=k * MS)
    assert core.tick(51 * MS, 140 * MS) is None  # 90 ms of sim time without a sample
    out = core.tick(52 * MS, 160 * MS)  # 110 ms: the sim clock runs, the wheel speed does not
    assert out.status == "watchdog" and out.stamp_ns == 160 * MS and core.law.status == "watchdog"


def test_a_rejected_trigger_is_answered_with_a_ramp_and_never_feeds_the_watchdog():
    core = core_for("theorem3")
    for k in range(1, 51):
        feed(core, k, wall_ns=k * MS)
    before = core.applied_nm
    outs = []
    for k in range(51, 200):
        outs += feed(core, k, omega=math.nan, wall_ns=k * MS)
    assert {o.status for o in outs} == {"invalid_input"}
    assert abs(outs[0].command_nm - before) <= RAMP * 1e-3 + 1e-6
    assert core.last_trigger_wall_ns == 50 * MS
    assert core.tick(200 * MS, None).status == "watchdog"


# -- parameters: hard limits ----------------------------------------------------------------------
@pytest.mark.parametrize("changes, words", [
    ({"limits.torque_max_nm": 1e300}, ("limits.torque_max_nm", "limits.torque_hard_max_nm")),
    ({"limits.torque_max_nm": 150_000.0}, ("limits.torque_hard_max_nm", "read-only")),
    ({"watchdog_timeout_s": 1e-9}, ("watchdog_timeout_s", "2 control periods", "control_period_s")),
    ({"watchdog_timeout_s": 5.0}, ("watchdog_timeout_s", "<= 1")),
    ({"limits.torque_ramp_nm_s": 1e7}, ("limits.torque_ramp_nm_s", "limits.torque_ramp_hard_max_nm_s")),
    ({"limits.torque_hard_max_nm": 1e6}, ("read-only",)),
    ({"gains.k": math.nan}, ("finite",)),
    ({"gains.k": "fast"}, ("number",)),
    ({"stamps.resync_samples": 2.5}, ("integer",)),
])
def test_live_updates_cannot_pass_the_hard_limits(changes, words):
    core = core_for("theorem3")
    reasons = core.update(changes)
    assert reasons and all(w in "; ".join(reasons) for w in words), reasons
    assert core.values["limits.torque_max_nm"] == T_MAX and core.values["watchdog_timeout_s"] == 0.1


@pytest.mark.parametrize("topic", [WHEEL_SPEED, DRIVE_STATE])
def test_a_trigger_that_breaks_the_contract_is_answered_with_a_ramp_not_held_until_the_watchdog(topic):
    """A wheel_speed without this core's joint (a wrong name, empty or short arrays) or a drive_state
    that breaks its layout, with a good stamp: answered at once with a ramp step towards 0, as a NaN
    wheel speed is (before, nothing was answered and the last torque was held for watchdog_timeout_s);
    a contract error with a stamp that cannot be trusted (out of order, repeated, future) is not."""
    core = core_for("theorem3")
    for k in range(1, 51):
        feed(core, k, now_ns=k * MS)
    before = core.applied_nm
    assert abs(before) > 1000.0
    outs = []
    for k in range(51, 151):
        for other, sample in ((VEHICLE_VELOCITY, Sample(k * MS, 10.0)), (MOTOR_CURRENT, Sample(k * MS, 760.0, 0.0))):
            core.offer(other, sample, k * MS)
        outs += core.reject(topic, "contract", k * MS, k * MS)
    assert len(outs) == 100 and {o.status for o in outs} == {"invalid_input"}
    torques = [abs(o.command_nm) for o in outs]
    assert abs(outs[0].command_nm - before) <= RAMP * 1e-3 + 1e-6 and torques[0] < abs(before)
    assert all(b <= a for a, b in zip(torques, torques[1:])) and torques[-1] < abs(before) - 50 * RAMP * 1e-3
    assert core.monitor.rejected[topic]["contract"] == 100
    # untrusted stamps: not answered (an old one, the same as the last answer, one from the future)
    assert core.reject(topic, "contract", 10 * MS, 151 * MS) == []
    assert core.reject(topic, "contract", 150 * MS, 151 * MS) == []
    assert core.reject(topic, "contract", 10**12, 151 * MS) == []
    assert core.reject(VEHICLE_VELOCITY, "contract", 152 * MS, 152 * MS) == []  # not a trigger
    # good samples again: the law ramps in
    later = steps(core, 152, 20)
    assert later and all(math.isfinite(o.command_nm) for o in later)


def _deliver(core, k, twice):
    """Sample k as a slower bus delivers it: the current every second sample and after the wheel
    speed (so the step waits for it, or is forced by the next wheel speed), each message ``twice``."""
    t, out = k * MS, []
    order = [(VEHICLE_VELOCITY, Sample(t, 10.0)), (VEHICLE_ACCELERATION, Sample(t, 3.0)), (WHEEL_SPEED, Sample(t, 17.6))]
    if k % 2 == 0:
        order.append((MOTOR_CURRENT, Sample(t, 760.0, 0.0)))
    for topic, sample in order:
        for _ in range(2 if twice else 1):
            out += core.offer(topic, sample)
    return out


@pytest.mark.parametrize("law", ["theorem3", "theorem6"])
def test_every_sample_delivered_twice_gives_the_same_commands_as_once(law):
    """A second delivery of each sample (a bus frame seen twice, a lockstep simulator re-sending the
    sample in flight) is counted as repeated and changes nothing: the same commands and statuses.
    Before, the repeated current marked that input untrusted, and a step forced by the next wheel
    speed before the next current was held (invalid_input): the torque ramped to 0. A
    repeat with other values under the same stamp still makes the input untrusted."""
    once, twice = core_for(law), core_for(law)
    a, b = [], []
    for k in range(1, 301):
        a += _deliver(once, k, False)
        b += _deliver(twice, k, True)
    assert [o.command_nm for o in b] == [o.command_nm for o in a] and len(a) >= 290
    assert [o.status for o in b] == [o.status for o in a] and "invalid_input" not in {o.status for o in b}
    assert twice.monitor.rejected[MOTOR_CURRENT]["repeated"] == 150
    assert twice.monitor.rejected[WHEEL_SPEED]["repeated"] == 300
    twice.offer(VEHICLE_VELOCITY, Sample(300 * MS, 11.0))  # the same stamp, another value
    assert VEHICLE_VELOCITY in twice.monitor.rejected_inputs()


@pytest.mark.parametrize("bad", [math.nan, math.inf, -1e308, 5.0])
def test_a_rejected_optional_desired_slip_ramps_to_zero_instead_of_falling_back_to_the_parameter(bad):
    """desired_slip is optional (require_desired_slip false): without it the law tracks the s_d
    parameter. A gateway that sends s_d = -0.1 (braking) and then a value that is rejected
    (non-finite, beyond plausibility.desired_slip_max) must not make the law fall back to the
    parameter's +0.1 (traction while braking, up to the torque limit): the step is held
    (invalid_input) and the command ramps towards 0, as for a required input. Before, the law went
    on with s_d = +0.1 after stale_after_s."""
    core = core_for("theorem3", **{"s_d": 0.1})

    def sample(k, s_d, omega=15.2):  # below v/R: braking slip
        t = k * MS
        core.offer(DESIRED_SLIP, Sample(t, s_d, 0.0))
        return feed(core, k, omega=omega, v=10.0, i_q=-600.0)

    for k in range(1, 200):
        sample(k, -0.1)
    braking = core.applied_nm
    assert braking < 0.0
    outs = []
    for k in range(200, 300):
        outs += sample(k, bad)
    # rejected, then (its last good sample older than stale_after_s) stale: held either way
    assert {o.status for o in outs[:20]} == {"invalid_input"} and {o.status for o in outs} <= {
        "invalid_input", "stale_input"}
    torques = [o.command_nm for o in outs]
    assert all(t <= 0.0 for t in torques), "never traction while the braking s_d is rejected"
    assert all(abs(b) <= abs(a) for a, b in zip(torques, torques[1:])) and abs(torques[-1]) < abs(braking)
    assert core.monitor.rejected[DESIRED_SLIP]["non_finite" if not math.isfinite(bad) else "implausible"] == 100


def _edge_updates():
    """One live update per writable numeric parameter and edge of its range (lo, hi, 1e300, 1e-300)."""
    for spec in P.CONTROLLER_PARAMETERS:
        if spec.read_only or spec.choices or isinstance(spec.default, (bool, str, tuple)):
            continue
        for x in {spec.lo, spec.hi, 1e300, 1e-300} - {None}:
            yield spec.name, (float(x) if isinstance(spec.default, float) else int(min(x, 10**9)))


def test_every_live_update_the_table_accepts_is_stepped_without_an_error():
    """An update that validate_update accepts must not raise at the next step (the node would leave).
    Before, peak_seeking.s_min = 1.0 (or s_max = 1e-300) passed and the retune raised "s_max must
    exceed s_min": validate did not build the peak seeker's and the supervisor's settings."""
    base = P.load_params_file(P.config_dir() / "ep07_theorem3.yaml")
    accepted = 0
    for name, x in _edge_updates():
        core = ControllerCore({**base, "start_enabled": True})
        steps(core, 1, 5)
        if core.update({name: x}):
            continue
        accepted += 1
        outs = steps(core, 6, 5)
        assert outs and all(math.isfinite(o.command_nm) and abs(o.command_nm) <= T_MAX for o in outs), (name, x)
    assert accepted > 150
    assert ControllerCore({**base, "start_enabled": True}).update({"peak_seeking.s_min": 1.0})


def brake_on_desired_slip(core) -> float:
    """199 steps braking on a desired_slip of -0.1 (s_d -0.1 with every sample); the braking torque."""
    for k in range(1, 200):
        core.offer(DESIRED_SLIP, Sample(k * MS, -0.1, 0.0))
        feed(core, k, omega=15.2, v=10.0, i_q=-600.0)
    assert core.applied_nm < 0.0
    return core.applied_nm


def test_an_optional_desired_slip_that_stops_ramps_to_zero_instead_of_falling_back_to_the_parameter():
    """desired_slip optional: the s_d parameter stands in only while none ever came. A gateway that
    sent s_d = -0.1 (braking) and stops: once its last s_d is older than stale_after_s the step is
    held (stale_input) and the command ramps towards 0, never to the parameter's +0.1. Before, it
    fell back to +0.1 after stale_after_s (20 ms): +80 kN m of traction while braking."""
    core = core_for("theorem3", **{"s_d": 0.1})
    braking = brake_on_desired_slip(core)
    outs = []
    for k in range(200, 400):  # no desired_slip any more
        outs += feed(core, k, omega=15.2, v=10.0, i_q=-600.0)
    torques = [o.command_nm for o in outs]
    assert all(t <= 0.0 for t in torques), "never traction once the braking s_d stopped"
    assert {o.status for o in outs[25:]} == {"stale_input"}
    assert all(abs(b) <= abs(a) for a, b in zip(torques[25:], torques[26:])) and abs(torques[-1]) < abs(braking)
    # a controller that never got a desired_slip tracks the parameter, as before
    plain = core_for("theorem3", **{"s_d": 0.1})
    assert {o.status for o in steps(plain, 1, 300)[-50:]} <= set(TRACKING)


@pytest.mark.parametrize("required", [False, True])
@pytest.mark.parametrize("lead_ms", [30, 45, 60])
def test_a_desired_slip_stamped_ahead_of_the_trigger_is_never_replaced_by_the_parameter(required, lead_ms):
    """A desired_slip stream whose stamps run ahead of wheel_speed's (its source's clock ahead by 30-45 ms,
    within stamps.future_tolerance_s 50 ms; or 60 ms, beyond it): its s_d = -0.1 is used, or the step is held
    as for a stale input (ramp to 0), never the s_d parameter's +0.1. Before, a desired_slip more than
    stale_after_s (20 ms) ahead was neither stale nor used: the law tracked +0.1, from -80 kN m of braking
    to +80 kN m of traction in a few steps, unramped (status saturated), required or optional."""
    core = core_for("theorem3", **{"s_d": 0.1, "require_desired_slip": required})
    braking = brake_on_desired_slip(core)
    outs = []
    for k in range(200, 400):
        core.offer(DESIRED_SLIP, Sample((k + lead_ms) * MS, -0.1, 0.0))
        outs += feed(core, k, omega=15.2, v=10.0, i_q=-600.0)
    assert len(outs) >= 195 and all(o.command_nm <= 0.0 for o in outs), "never traction while braking"
    if lead_ms < 50:
        assert core.law.s_d == -0.1 and {o.status for o in outs} <= set(TRACKING)
    else:
        assert {o.status for o in outs} == {"stale_input"} and outs[-1].command_nm > braking


def test_a_gateway_whose_every_wheel_speed_is_rejected_is_told_why_on_diagnostics():
    """A gateway stamping on another clock (bus time, a missing use_sim_time): every wheel-speed
    sample is too old, nothing is answered, and the watchdog (armed by an accepted sample) never
    acts. /diagnostics says so, ERROR when the torque is enabled and WARN when it is not, with the
    stamp hint; once a sample is accepted again between two reports the message goes."""
    now = 1_000_000 * MS  # the node clock, 1 000 s; the gateway stamps from 0
    for enabled, level in ((True, "ERROR"), (False, "WARN")):
        core = core_for("theorem3", start_enabled=enabled)
        assert steps(core, 0, 20, now_ns=now, wall_ns=now) == []
        got, message, kv = core.diagnostics(now)
        assert got == level and f"every {WHEEL_SPEED} sample since the last report rejected" in message, message
        assert "too_old 20" in message and "stamp each sample with the controller's clock" in message
        assert dict(kv)[f"rejected.{WHEEL_SPEED}.{TOO_OLD}"] == "20"
        assert "rejected" not in core.diagnostics(now)[1]  # nothing new since: no repeat
        steps(core, 0, 5, now_ns=now, wall_ns=now)  # more rejected, then good stamps
        k0 = now // MS
        steps(core, k0, 5, now_ns=k0 * MS, wall_ns=now)
        assert "rejected" not in core.diagnostics(now)[1], "a sample was accepted since the last report"
