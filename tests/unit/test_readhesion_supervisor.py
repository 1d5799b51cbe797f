# SPDX-License-Identifier: Apache-2.0
"""The re-adhesion supervisor's state machine, worked out by hand; noise does not trip it; the
braking safety of the law template (taper, no reverse rotation)."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from railslip_control.laws.settings import Limits
from railslip_control.runtime import parameters as P
from railslip_control.supervision.readhesion import (
    HOLDING,
    NORMAL,
    OFF,
    RAMPING,
    RECOVERING,
    SEEKING,
    ReadhesionSupervisor,
    SupervisorSettings,
    two_point_peak,
)

DT = 1e-3
ON = SupervisorSettings(enabled=True, slip_margin=0.03, slip_rate_threshold_1_s=1.0, slip_excess=0.15,
                        persistence_s=0.01, recovery_fraction=0.5, settle_band=0.02, hold_s=0.1,
                        ramp_rate_1_s=0.5)


def test_off_hands_the_reference_on_unchanged():
    sup = ReadhesionSupervisor(SupervisorSettings())
    assert sup.state == OFF
    assert sup.step(0.9, 50.0, 0.1, 0.2, DT) == (0.1, 0.2)
    assert sup.trips == 0


def test_trip_recover_hold_ramp_back_in_traction():
    sup = ReadhesionSupervisor(ON)
    assert sup.step(0.1, 0.0, 0.1, 0.0, DT) == (0.1, 0.0) and sup.state == NORMAL
    # slip 0.05 beyond s_d and growing at 5/s: trips after persistence_s = 10 samples, not before
    for _ in range(9):
        assert sup.step(0.15, 5.0, 0.1, 0.0, DT) == (0.1, 0.0)
    ref, rate = sup.step(0.15, 5.0, 0.1, 0.0, DT)
    assert sup.state == RECOVERING and sup.trips == 1 and (ref, rate) == (pytest.approx(0.05), 0.0)
    assert sup.reason == "slip growing past the reference"
    # recovered once |s - 0.05| < 0.02, then held 0.1 s = 100 samples
    assert sup.step(0.3, -5.0, 0.1, 0.0, DT)[0] == pytest.approx(0.05) and sup.state == RECOVERING
    sup.step(0.06, 0.0, 0.1, 0.0, DT)
    assert sup.state == HOLDING
    for _ in range(99):
        sup.step(0.05, 0.0, 0.1, 0.0, DT)
    assert sup.state == HOLDING
    sup.step(0.05, 0.0, 0.1, 0.0, DT)
    assert sup.state == RAMPING
    # ramps at 0.5/s: 0.0005 per sample, 100 samples from 0.05 to 0.1, with the ramp's rate
    ref, rate = sup.step(0.05, 0.0, 0.1, 0.0, DT)
    assert ref == pytest.approx(0.0505) and rate == pytest.approx(0.5)
    for _ in range(98):
        ref, rate = sup.step(ref, 0.0, 0.1, 0.0, DT)
    assert sup.step(ref, 0.0, 0.1, 0.0, DT) == (0.1, 0.0) and sup.state == NORMAL and sup.trips == 1


def test_braking_trips_on_negative_slip_and_recovers_on_the_braking_side():
    sup = ReadhesionSupervisor(ON)
    for _ in range(10):
        ref, _ = sup.step(-0.4, 0.0, -0.1, 0.0, DT)  # 0.3 beyond: > slip_excess at any rate
    assert sup.state == RECOVERING and sup.reason == "slip beyond the reference"
    assert ref == pytest.approx(-0.05)


def test_a_short_excursion_does_not_trip_and_bad_input_resets():
    sup = ReadhesionSupervisor(ON)
    for _ in range(5):
        sup.step(0.5, 50.0, 0.1, 0.0, DT)
    sup.step(0.1, 0.0, 0.1, 0.0, DT)  # back: the persistence count restarts
    for _ in range(5):
        sup.step(0.5, 50.0, 0.1, 0.0, DT)
    assert sup.state == NORMAL and sup.trips == 0
    for _ in range(10):
        sup.step(0.5, 50.0, 0.1, 0.0, DT)
    assert sup.state == RECOVERING
    assert sup.step(math.nan, 0.0, 0.1, 0.0, DT) == (0.1, 0.0) and sup.state == NORMAL


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-0.04, 0.04), st.floats(-200.0, 200.0)), min_size=50, max_size=400))
def test_noise_inside_the_margin_never_trips(noise):
    """Slip noise up to 0.04 (> the 0.03 margin on single samples, with any slip rate) trips only
    if it stays beyond the margin for persistence_s on end; bounded white noise around s_d with
    no more than 9 samples in a row beyond it never does."""
    sup = ReadhesionSupervisor(ON)
    run = 0
    for ds, rate in noise:
        run = run + 1 if ds > ON.slip_margin else 0
        if run >= 10:
            ds = 0.0
            run = 0
        assert sup.step(0.1 + ds, rate, 0.1, 0.0, DT) == (0.1, 0.0)
    assert sup.trips == 0


def test_supervisor_parameters_are_in_the_table_and_build_the_settings():
    values = {**P.defaults(), "supervisor.enabled": True, "supervisor.recovery_fraction": 0.4}
    assert P.make_supervisor(values).settings == SupervisorSettings(enabled=True, recovery_fraction=0.4)
    assert P.validate({"supervisor.recovery_fraction": 1.5})


# -- braking safety in the law template -------------------------------------------------------------
def _law(name="theorem3", **limits):
    values = {**P.defaults(), "law": name, **{f"limits.{k}": v for k, v in limits.items()}}
    return P.make_law(values)


@pytest.mark.parametrize("name", ["theorem3", "theorem6_cfb", "pi_slip", "sliding_mode"])
def test_a_wheel_about_to_lock_gets_a_counter_torque_that_stops_at_zero(name):
    law = _law(name)
    v = 5.0
    omega = 0.3 * v / 0.625  # slip -0.7 < -lock_slip
    t_z = law.step(omega, v, -8_000.0, -0.1, DT)
    assert t_z == pytest.approx(min(80_000.0, 80_000.0)) and law.lock_release
    assert law.step(omega, v, -500.0, -0.1, DT) == pytest.approx(5_000.0)
    assert law.step(omega, v, 100.0, -0.1, DT) == 0.0  # T_N past 0: no more counter-torque
    # moving backwards, braking: the signs mirror
    assert law.step(-omega, -v, 8_000.0, -0.1, DT) == pytest.approx(-80_000.0)


def test_below_the_handover_speed_braking_tapers_to_the_holding_torque():
    # lock_slip 0: the jumps in speed between these samples would look like a wheel about to lock
    law = _law("sliding_mode", handover_speed_m_s=3.0, holding_torque_nm=1_000.0, lock_slip=0.0)
    assert law.limits == Limits(handover_speed_m_s=3.0, holding_torque_nm=1_000.0, lock_slip=0.0)
    speeds = [3.5, 3.0 - 1e-9, 2.0, 1.5, 1.0 + 1e-9]
    caps = []
    for v in speeds:  # T_N = -20 kN m; the law asks for -T_max (slip -0.02 far from s_d -0.1)
        caps.append(abs(law.step(0.98 * v / 0.625, v, -20_000.0, -0.1, DT)))
    # latched at the handover: |T_N| = 20 kN m, then linear in |v| to 1 kN m at v_min = 1 m/s
    assert caps[0] == pytest.approx(80_000.0)
    assert caps[1] == pytest.approx(20_000.0, rel=1e-6)
    assert caps[2] == pytest.approx(1_000.0 + 19_000.0 * 0.5, rel=1e-6)
    assert caps[3] == pytest.approx(1_000.0 + 19_000.0 * 0.25, rel=1e-6)
    assert caps[4] == pytest.approx(1_000.0, rel=1e-3)
    # traction is never tapered
    law = _law("sliding_mode", handover_speed_m_s=3.0)
    assert abs(law.step(1.02 * 2.0 / 0.625, 2.0, 0.0, 0.3, DT)) == pytest.approx(80_000.0)


def test_a_wheel_decelerating_towards_lock_is_released_before_it_locks():
    """The wheel speed predicted ahead from its rate, over the time the counter-torque needs to undo
    the braking torque through the drive's lag: a wheel at 5.3 rad/s (v = 4 m/s, slip -0.17) falling
    at 150 rad/s^2 under 9 kN m gets the counter-torque at once, still 2 rad/s above (1 - 0.5) v / R."""
    law = _law("theorem3")
    v, omega = 4.0, 0.83 * 4.0 / 0.625
    assert law.step(omega, v, -9_000.0, -0.1, DT) < 0.0 and not law.lock_release
    omega -= 150.0 * DT
    t_z = law.step(omega, v, -9_000.0, -0.1, DT)
    assert law.lock_release and t_z == pytest.approx(80_000.0) and omega > 0.5 * v / 0.625 + 1.9


def test_the_look_ahead_is_the_time_the_drive_needs_to_undo_the_braking_torque():
    """The same fall (20 rad/s^2 at 4 m/s, slip -0.17, 40 kN m braking): a 0.05 s drive undoes
    40 kN m in 0.05 ln 1.5 = 20 ms and may go on braking; the 0.3 s drive needs 122 ms, by when the
    wheel would be below (1 - 0.5) v / R: counter-torque now. (The fixed 50 ms look-ahead let both go on.)"""
    v = 4.0
    released = {}
    for lag in (0.05, 0.3):
        law = _law("theorem3", drive_lag_s=lag, lock_adhesion_fraction=1.0)
        omega = 0.83 * v / 0.625
        for _ in range(15):
            law.step(omega, v, -40_000.0, -0.1, DT)
            omega -= 20.0 * DT
        released[lag] = law.lock_release
    assert released == {0.05: False, 0.3: True}


def test_the_counter_torques_fall_is_the_integral_of_the_lag_in_closed_form():
    """counter_drop_rad_s against a fine Euler integration of T_N under the counter-torque
    (T_max down to T_max/10, then 10 |T_N|) through the lag, the rail carrying c."""
    from railslip_control.laws.base import counter_drop_rad_s

    for braking, carried, lag in ((60_000.0, 0.0, 0.3), (20_000.0, 3_000.0, 0.3), (5_000.0, 0.0, 0.05),
                                  (9_000.0, 8_500.0, 0.2), (2_000.0, 3_000.0, 0.3)):
        b, area, h = braking, 0.0, 1e-6
        while b > carried + 1e-3 and b > 1e-3:
            u = min(80_000.0, 10.0 * b)
            area += (b - carried) * h
            b += (-u - b) / lag * h
        assert counter_drop_rad_s(braking, carried, lag, 80_000.0, 60.0) == pytest.approx(area / 60.0, rel=2e-3, abs=1e-4)


def test_the_braking_safetys_override_leaves_the_laws_own_command_alone():
    """What leaves (output_nm, the counter-torque) is kept apart from the law's own command_nm: a law
    that builds its next command on its own (the torque-reduction baseline) goes on from its
    reduction, not from +80 kN m of the safety's counter-torque."""
    law = _law("readhesion")
    v = 5.0
    omega = 0.3 * v / 0.625  # slip -0.7: the counter-torque
    t_z = law.step(omega, v, -8_000.0, -0.1, DT)
    assert law.lock_release and t_z == pytest.approx(80_000.0) and law.output_nm == t_z
    assert law.command_nm < 0.0  # the baseline's own braking command
    own = law.command_nm
    t_z = law.step(0.95 * v / 0.625, v, -1_000.0, -0.1, DT)  # rolling again
    assert not law.lock_release and t_z < 0.0 and abs(t_z - own) <= 20_000.0 * DT + 1e-6


def test_the_braking_safety_watches_the_reading_not_the_estimate():
    """The caller hands the measured wheel speed (safety_wheel_speed_rad_s): an estimate held at
    rolling speed while the wheel locks does not hide the lock."""
    law = _law("theorem3")
    v = 5.0
    law.safety_wheel_speed_rad_s = 0.3 * v / 0.625
    assert law.step(0.95 * v / 0.625, v, -8_000.0, -0.1, DT) == pytest.approx(80_000.0) and law.lock_release


def test_the_core_hands_the_supervisor_the_estimated_slip_and_reports_it():
    """ControllerCore: the supervisor reads the estimation stage's slip and slip rate, the law gets
    the shaped reference (desired_slip), requested_slip and the state are in controller_state and
    the state and reason in /diagnostics."""
    from railslip_control.runtime.core import ControllerCore
    from railslip_msgs_py.contract.names import CONTROLLER_STATE_FIELDS, MOTOR_CURRENT, VEHICLE_VELOCITY, WHEEL_SPEED
    from railslip_msgs_py.contract.messages import Sample

    core = ControllerCore({**P.defaults(), "law": "theorem3_cfb", "start_enabled": True, "supervisor.enabled": True,
                           "supervisor.persistence_s": 0.0})
    field = {name: i for i, name in enumerate(CONTROLLER_STATE_FIELDS)}
    out = []
    for k in range(1, 30):
        t = k * 1_000_000
        omega = 10.0 * (1.0 + (0.1 if k < 10 else 0.6)) / 0.625  # a spin from sample 10 on
        for topic, value in ((VEHICLE_VELOCITY, 10.0), (MOTOR_CURRENT, 40_000.0 / (12.0 * 79.0 / 18.0))):
            core.offer(topic, Sample(t, value, 0.0))
        out += core.offer(WHEEL_SPEED, Sample(t, omega, 0.0))
    last = out[-1].state
    assert last[field["requested_slip"]] == 0.1 and last[field["desired_slip"]] == pytest.approx(0.05)
    assert last[field["supervisor_state"]] == 2.0 and last[field["supervisor_trips"]] == 1.0
    level, message, kv = core.diagnostics(None)
    assert ("supervisor.state", "recovering") in kv and "re-adhesion: recovering" in message


# -- adhesion observer and peak seeking -------------------------------------------------------------
def test_the_observer_recovers_a_constant_adhesion_force_on_the_nominal_wheel():
    """Wheel (1) with the controller's own model, F_a = 30 kN constant, T_N = 25 kN m: the
    observer (poles at -200 rad/s) has F_hat within 0.1 % after 0.1 s (20 time constants)."""
    from railslip_control.estimation.adhesion_observer import AdhesionObserver
    from railslip_control.models.nominal_models import NominalModel

    m = NominalModel()
    obs = AdhesionObserver(m, 200.0)
    omega, f_a, t_n = 17.6, 30_000.0, 25_000.0
    for _ in range(100):
        mu = obs.step(omega, t_n, DT)
        for _ in range(10):  # the true wheel, 0.1 ms Euler steps
            omega += 1e-4 * (t_n - m.wheel_radius_m * f_a - m.friction_coeff_nm_s_rad * omega) / m.wheel_inertia_kg_m2
    assert obs.force_n == pytest.approx(f_a, rel=1e-3) and mu == pytest.approx(f_a / m.n0, rel=1e-3)


def test_peak_seeking_climbs_to_the_peak_of_a_static_curve():
    """A perfect slip loop on the curve (59) with mu_max 0.2, s_max 0.06 (the slip is the
    reference, F_a = mu N_0): starting at s_d = 0.1, s* settles within 0.005 of 0.06."""
    from railslip_control.estimation.adhesion_observer import PeakSeeker, PeakSeekingSettings
    from railslip_control.models.adhesion import AdhesionCurve59
    from railslip_control.models.nominal_models import NominalModel

    m, curve = NominalModel(), AdhesionCurve59(0.2, 0.06, 2.0)
    seeker = PeakSeeker(m, PeakSeekingSettings(mode="peak_seeking"))
    v, s = 10.0, 0.1
    for _ in range(3000):
        omega = v * (1.0 + s) / m.wheel_radius_m
        f_a = curve.mu(s) * m.n0  # quasi-static wheel: T_N balances R F_a + T_f0
        s, _ = seeker.step(omega, m.wheel_radius_m * f_a + m.friction_coeff_nm_s_rad * omega, 0.1, 0.0, DT)
    assert seeker.s_star == pytest.approx(0.06, abs=0.005)
    fixed = PeakSeeker(m, PeakSeekingSettings())
    assert fixed.step(17.0, 1.0, 0.1, 0.0, DT) == (0.1, 0.0)


def test_the_core_hands_the_braking_safety_the_measured_wheel_speed():
    """ControllerCore with the Kalman stage: a wheel speed reading at slip -0.7 is gated out of the
    estimate (it stays at 15.2 rad/s), yet the braking safety, which watches the reading, answers
    with the counter-torque at once."""
    from railslip_control.runtime.core import ControllerCore
    from railslip_msgs_py.contract.messages import Sample
    from railslip_msgs_py.contract.names import MOTOR_CURRENT, VEHICLE_ACCELERATION, VEHICLE_VELOCITY, WHEEL_SPEED

    core = ControllerCore({**P.defaults(), "law": "theorem3", "start_enabled": True, "s_d": -0.1,
                           "estimator.type": "kalman"})

    def feed(k, omega):
        t = k * 1_000_000
        for topic, value in ((VEHICLE_VELOCITY, 10.0), (MOTOR_CURRENT, -300.0), (VEHICLE_ACCELERATION, 0.0)):
            core.offer(topic, Sample(t, value, 0.0))
        return core.offer(WHEEL_SPEED, Sample(t, omega, 0.0))

    for k in range(1, 100):
        out = feed(k, 15.2)
    assert out[-1].command_nm < 0.0 and not core.law.lock_release
    out = feed(100, 0.3 * 10.0 / 0.625)
    assert core.estimator.omega_rad_s > 15.0  # the estimate did not follow
    assert out[-1].command_nm == pytest.approx(80_000.0) and core.law.lock_release


def _force_59(n: float, mu_max: float, s_max: float, s: float) -> float:
    return 2.0 * n * mu_max * s_max * s / (s_max * s_max + s * s)


@settings(max_examples=200, deadline=None)
@given(st.floats(0.05, 0.34), st.floats(0.04, 0.15), st.floats(0.5, 1.4), st.floats(0.03, 0.07))
def test_the_two_point_peak_of_a_curve_59_is_its_s_max_from_below(mu_max, s_max, s_fall, s_hold):
    """From exact forces of (59) at a slip s_f up the falling side and at the held slip s_0: the fall's
    F s_f is 2 N mu_max s_max k with k = s_f^2 / (s_max^2 + s_f^2), so the estimate is exactly
    sqrt(k s_max^2 - (1 - k) s_0^2): never above s_max, and within 5 % of it where the fall goes far
    beyond the peak (s_f >= 5 s_max, s_0 <= s_max: k >= 0.96). (A bound of 5 % everywhere failed
    for s_max 0.15, s_f 0.5: 0.142.)"""
    n = 98_000.0
    est = two_point_peak(_force_59(n, mu_max, s_max, s_fall) * s_fall, _force_59(n, mu_max, s_max, s_hold), s_hold)
    k = s_fall * s_fall / (s_max * s_max + s_fall * s_fall)
    closed = k * s_max * s_max - (1.0 - k) * s_hold * s_hold
    if closed <= 0.0:
        assert math.isnan(est)
        return
    assert est == pytest.approx(math.sqrt(closed), rel=1e-9) and est <= s_max * (1.0 + 1e-12)
    if s_fall >= 5.0 * s_max and s_hold <= s_max:
        assert est == pytest.approx(s_max, rel=0.05)


def test_the_two_point_peak_refuses_points_that_describe_no_peak():
    assert math.isnan(two_point_peak(0.0, 1_000.0, 0.05))
    assert math.isnan(two_point_peak(1_000.0, -5.0, 0.05))
    assert math.isnan(two_point_peak(100.0, 1e6, 0.05))  # q s_0 / F_0 below s_0^2: no real s_max


def test_the_hand_back_climbs_first_to_the_estimated_peak():
    """A recovery on the nominal wheel (R 0.625 m, J 60 kg m^2, c 24 N m s/rad) and a curve (59) with
    mu_max 0.12, s_max 0.096: the excursion's forces beyond slip 0.4 and the hold's give s_max, and
    seeking starts with a climb at ramp_rate_1_s to f s_max (0.85 x 0.096 = 0.082); with f = 0 the
    seeker starts at the recovery reference 0.055 and has not moved by 0.02 in the same 50 ms."""
    from railslip_control.estimation.adhesion_observer import PeakSeeker
    from railslip_control.models.nominal_models import NominalModel

    model = NominalModel()
    r, j, c, v, n = model.wheel_radius_m, model.wheel_inertia_kg_m2, model.friction_coeff_nm_s_rad, 10.0, 98_000.0
    climbed = {}
    for f in (0.85, 0.0):
        settings_ = SupervisorSettings(enabled=True, recovery_fraction=0.55, hold_s=0.1, hand_back="peak_seeking",
                                       glide_rate_1_s=10.0, landing_lag_s=0.3, ramp_rate_1_s=0.3,
                                       peak_estimate_fraction=f)
        ps = P.peak_seeking_settings({**P.defaults(), "s_d_mode": "peak_seeking"})
        sup = ReadhesionSupervisor(settings_, hand_back_seeker=PeakSeeker(model, ps), model=model,
                                   torque_max_nm=80_000.0)

        def torque(s, rate):  # the torque whose balance (1) gives the (59) force at slip s, slip rate rate
            return r * _force_59(n, 0.12, 0.096, s) + c * (1.0 + s) * v / r + j * v * rate / r

        for s in [0.1 + 0.05 * k for k in range(20)]:  # a spin to 1.05: trips
            sup.step(s, 50.0, 0.1, 0.0, DT, omega_rad_s=(1.0 + s) * v / r, torque_nm=torque(s, 50.0))
        assert sup.state == RECOVERING
        s = 1.05
        while sup.state == RECOVERING:  # the fall back at -10/s
            s -= 10.0 * DT
            sup.step(s, -10.0, 0.1, 0.0, DT, omega_rad_s=(1.0 + s) * v / r, torque_nm=torque(s, -10.0))
        assert sup.state == HOLDING
        while sup.state == HOLDING:
            sup.step(0.055, 0.0, 0.1, 0.0, DT, omega_rad_s=1.055 * v / r, torque_nm=torque(0.055, 0.0))
        assert sup.state == SEEKING
        if f:  # from below: the excursion's samples beyond slip 0.4 (1.05 on the way up and down)
            assert 0.096 * 0.95 < sup.peak_estimate() < 0.096
        else:
            assert math.isnan(sup.peak_estimate())  # off: no points gathered
        for _ in range(50):
            ref, _rate = sup.step(0.055, 0.0, 0.1, 0.0, DT, omega_rad_s=1.055 * v / r, torque_nm=torque(0.055, 0.0))
        climbed[f] = sup.hand_back_seeker.s_star
    assert climbed[0.85] == pytest.approx(0.055 + 0.3 * 0.05, abs=1e-3)  # at the ramp's rate, still climbing
    assert abs(climbed[0.0] - 0.055) < 0.02
