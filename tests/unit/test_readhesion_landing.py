# SPDX-License-Identifier: Apache-2.0
"""The re-adhesion supervisor's landing prediction (``supervisor.landing_lag_s``, issue 14): after a
trip the glide, which releases the law's cut, starts only once a full torque from now is predicted
to end the wheel's fall near the recovery reference."""

import dataclasses
import math

import pytest

from railslip_control.models.nominal_models import NominalModel
from railslip_control.supervision.readhesion import RECOVERING, ReadhesionSupervisor, SupervisorSettings

DT = 1e-3
V = 10.0  # m/s
MODEL = NominalModel()  # R 0.625 m, J 60 kg m^2, T_f = 20 omega, eq. (59) with mu_max 0.4, s_max 0.12
T_MAX = 80_000.0
ON = SupervisorSettings(enabled=True, slip_margin=0.03, slip_rate_threshold_1_s=1.0, slip_excess=0.15,
                        persistence_s=0.0, recovery_fraction=0.5, settle_band=0.02, hold_s=0.01,
                        ramp_rate_1_s=0.5, glide_rate_1_s=10.0, landing_lag_s=0.3, landing_margin=0.2)


def _omega(s):
    return V * (1.0 + s) / MODEL.wheel_radius_m


def _state(s, force_n, torque_nm):
    """(s, ds/dt, omega, T_N) of a wheel with adhesion force F_a = force_n: ds/dt = R/(J v) (T_N - R F_a - T_f)."""
    r, j = MODEL.wheel_radius_m, MODEL.wheel_inertia_kg_m2
    omega = _omega(s)
    rate = r * (torque_nm - r * force_n - MODEL.friction_coeff_nm_s_rad * omega) / (j * V)
    return s, rate, omega, torque_nm


def _tripped(settings=ON):
    sup = ReadhesionSupervisor(settings, model=MODEL, torque_max_nm=T_MAX)
    sup.step(0.5, 20.0, 0.1, 0.0, DT, omega_rad_s=_omega(0.5), torque_nm=40_000.0)
    assert sup.state == RECOVERING
    return sup


def test_a_wheel_that_has_stopped_falling_is_predicted_to_stop_where_it_is():
    """d omega/dt = v (ds/dt) / R = 0 now: the torque balance (1) gives F_now = (T_N - T_f)/R, so the
    first predicted step has zero acceleration and the fall ends at the present slip, exactly."""
    assert _tripped().landing_stop(0.6, 0.0, _omega(0.6), 5_000.0, 1.0) == 0.6


def test_the_cut_is_kept_while_the_fall_would_end_far_above_the_recovery_reference():
    """The slip has just turned at 0.9 (F_a 4.5 kN, T_N 2.5 kN m, falling at ~0.2/s): a full torque
    from now would end the fall within milliseconds, near 0.9, so the reference stays at the
    recovery reference and the law keeps cutting; without the prediction the glide starts at the slip."""
    s, rate, omega, torque = _state(0.9, 4_500.0, 2_500.0)
    assert rate < 0.0
    sup = _tripped()
    assert sup.landing_stop(s, rate, omega, torque, 1.0) > 0.85
    assert sup.step(s, rate, 0.1, 0.0, DT, omega_rad_s=omega, torque_nm=torque) == (pytest.approx(0.05), 0.0)
    plain = _tripped(dataclasses.replace(ON, landing_lag_s=0.0))
    ref, glide = plain.step(s, rate, 0.1, 0.0, DT, omega_rad_s=omega, torque_nm=torque)
    assert ref == pytest.approx(0.9 - DT * 10.0 * 0.85) and glide < 0.0


def test_the_glide_starts_once_the_fall_would_carry_the_wheel_down_to_the_reference():
    """Falling from 0.7 with T_N = -15 kN m and F_a 7 kN (~21/s, as 0.19 s after the drop to mu_max
    0.2): with the lag of 0.3 s the torque needs ~0.1 s to get back above R F_a, and by then the
    wheel is back near the reference: the glide starts at the slip."""
    s, rate, omega, torque = _state(0.7, 7_000.0, -15_000.0)
    sup = _tripped()
    assert sup.landing_stop(s, rate, omega, torque, 1.0) <= 0.05 + ON.landing_margin
    ref, glide = sup.step(s, rate, 0.1, 0.0, DT, omega_rad_s=omega, torque_nm=torque)
    assert ref == pytest.approx(0.7 - DT * 10.0 * 0.65) and glide == pytest.approx(-10.0 * 0.65)


def test_a_faster_drive_or_a_slower_fall_ends_higher():
    """A drive five times faster brings its torque back above R F_a sooner, and a wheel falling
    more slowly has less to lose: both end the fall at a higher slip (a later release is right)."""
    slow, fast = _tripped(), _tripped(dataclasses.replace(ON, landing_lag_s=0.06))
    args = (*_state(0.7, 7_000.0, -15_000.0), 1.0)
    assert fast.landing_stop(*args) > slow.landing_stop(*args)
    assert slow.landing_stop(*_state(0.7, 7_000.0, -5_000.0), 1.0) > slow.landing_stop(*args)


def test_braking_is_the_mirror_image():
    """Braking: the excess is a lock, the fall back is a rise of omega, the release -T_max; the same
    state mirrored ends the fall at the mirrored slip, up to the friction torque (omega differs)."""
    sup = _tripped()
    traction = sup.landing_stop(*_state(0.5, 9_000.0, -10_000.0), 1.0)
    braking = sup.landing_stop(*_state(-0.5, -9_000.0, 10_000.0), -1.0)
    assert braking < 0.0 < traction and braking == pytest.approx(-traction, abs=0.02)


def test_without_inputs_it_glides_as_before_and_bad_settings_are_refused():
    sup = _tripped()
    s, rate, omega, torque = _state(0.7, 7_000.0, -15_000.0)
    assert math.isnan(sup.landing_stop(s, rate, math.nan, torque, 1.0))
    assert math.isnan(sup.landing_stop(s, -5.0, omega, -40_000.0, 1.0))  # F_a < 0 at s > 0: no wheel on a rail
    ref, _ = sup.step(s, rate, 0.1, 0.0, DT)  # no omega and T_N: the glide starts at the turn
    assert ref == pytest.approx(0.7 - DT * 10.0 * 0.65)
    with pytest.raises(ValueError, match="landing_lag_s > 0 needs the model"):
        ReadhesionSupervisor(ON)
    with pytest.raises(ValueError, match="landing_lag_s"):
        SupervisorSettings(enabled=True, landing_lag_s=-0.1)
