# SPDX-License-Identifier: Apache-2.0
"""The oscillator variant of the estimation stage (estimator.type kalman_oscillator, issue 13):
its covariance algebra against numpy, that it follows an adhesion force oscillating at its
frequency better than the random-walk filter, and finite output from any finite readings."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from railslip_control.estimation.kalman import AxleEstimator, EstimatorSettings, OscillatorAxleEstimator
from railslip_control.laws.settings import Limits
from railslip_control.models.nominal_models import NominalModel
from railslip_control.paths import config_dir
from railslip_control.runtime import parameters as P

MODEL, LIMITS = NominalModel(), Limits()


def oscillator(**kw) -> OscillatorAxleEstimator:
    return OscillatorAxleEstimator(MODEL, EstimatorSettings(type="kalman_oscillator", **kw), LIMITS)


def test_make_estimator_builds_the_oscillator_variant():
    values = P.load_params_file(config_dir() / "ep07_theorem3.yaml")
    values["estimator.type"] = "kalman_oscillator"
    assert type(P.make_estimator(values)) is OscillatorAxleEstimator
    values["estimator.type"] = "kalman"
    assert type(P.make_estimator(values)) is AxleEstimator


def test_covariance_prediction_is_phi_p_phi_t_plus_q():
    est = oscillator(oscillation_hz=2.0)
    torque = MODEL.wheel_radius_m * 60_000.0 + MODEL.friction_torque0(17.6)
    est.step(17.6, 10.0, math.nan, torque, 1e-3)
    est.step(17.61, 10.01, math.nan, torque, 1e-3)
    p = np.array(est.cov)
    h, m, s = 1e-3, MODEL, est.settings
    j, r, mass = m.wheel_inertia_kg_m2, m.wheel_radius_m, m.mass_kg
    d = (m.resistance_linear_n_s_m + 2 * m.resistance_quadratic_n_s2_m2 * abs(est.x[1])) / mass
    c, sn = math.cos(2 * math.pi * 2.0 * h), math.sin(2 * math.pi * 2.0 * h)
    phi = np.array([[1 - h * m.friction_coeff_nm_s_rad / j, 0, -h * r / j, -h * r / j, 0],
                    [0, 1 - h * d, h / mass, h / mass, 0],
                    [0, 0, 1, 0, 0],
                    [0, 0, 0, c, -sn],
                    [0, 0, 0, sn, c]])
    q = np.diag([(h * s.torque_noise_nm / j) ** 2, s.velocity_drift_m_s ** 2 * h, s.adhesion_force_drift_n ** 2 * h,
                 s.oscillation_drift_n ** 2 * h, s.oscillation_drift_n ** 2 * h])
    est._predict(torque, h)
    assert np.allclose(np.array(est.cov), phi @ p @ phi.T + q, rtol=1e-10, atol=1e-12)


def test_an_adhesion_force_oscillating_at_its_frequency_is_followed_closer_than_by_the_random_walk():
    """Noise-free readings of the nominal model's axle with F(t) = F_0 (1 + 0.1 sin(2 pi 2 t)) and a
    constant torque: after 2 s the oscillator filter's F error is below 1 % of F_0 and below a
    third of the random-walk filter's with the same F_0 drift."""
    f0, torque, dt = 60_000.0, 40_000.0, 1e-3
    m = MODEL
    omega, v = 17.6, 10.0
    osc = oscillator(oscillation_hz=2.0, adhesion_force_drift_n=1500.0, oscillation_drift_n=300.0)
    walk = AxleEstimator(MODEL, EstimatorSettings(type="kalman", adhesion_force_drift_n=1500.0), LIMITS)
    errors = {"osc": [], "walk": []}
    for k in range(3000):
        t = k * dt
        force = f0 * (1.0 + 0.1 * math.sin(2 * math.pi * 2.0 * t))
        osc.step(omega, v, math.nan, torque, dt)
        walk.step(omega, v, math.nan, torque, dt)
        if t >= 2.0:
            errors["osc"].append(osc.adhesion_force_n - force)
            errors["walk"].append(walk.adhesion_force_n - force)
        for _ in range(10):  # the true axle, Euler at dt/10
            omega += dt / 10 * (torque - m.wheel_radius_m * force - m.friction_torque0(omega)) / m.wheel_inertia_kg_m2
            v += dt / 10 * (force - m.resistance_force0(v)) / m.mass_kg
    rms = {name: math.sqrt(sum(e * e for e in errs) / len(errs)) for name, errs in errors.items()}
    assert rms["osc"] < 0.01 * f0, rms
    assert rms["osc"] < rms["walk"] / 3.0, rms


finite = st.floats(-1e4, 1e4, allow_nan=False)


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(finite, st.floats(-70.0, 70.0), st.one_of(st.just(math.nan), finite),
                          st.floats(-1e7, 1e7), st.floats(1e-6, 0.1)), min_size=1, max_size=30),
       st.booleans())
def test_finite_readings_never_give_a_non_finite_estimate(samples, fuse_accel):
    est = oscillator(accel_noise_m_s2=0.1 if fuse_accel else 0.0, velocity_delay_s=0.02 if fuse_accel else 0.0)
    for omega, v, accel, torque, dt in samples:
        out = est.step(omega, v, accel, torque, dt)
        assert all(math.isfinite(x) for x in out)
        assert math.isfinite(est.slip) and math.isfinite(est.slip_rate_1_s)


def _axle_run(est, steps, force_at, torque=40_000.0, dt=1e-3):
    """Noise-free readings of the nominal model's axle under F(t) = force_at(t); the filter's F error
    per step."""
    m, omega, v, errors = MODEL, 17.6, 10.0, []
    for k in range(steps):
        t = k * dt
        est.step(omega, v, math.nan, torque, dt)
        errors.append(est.adhesion_force_n - force_at(t))
        for _ in range(10):  # the true axle, Euler at dt/10
            omega += dt / 10 * (torque - m.wheel_radius_m * force_at(t) - m.friction_torque0(omega)) / m.wheel_inertia_kg_m2
            v += dt / 10 * (force_at(t) - m.resistance_force0(v)) / m.mass_kg
    return errors


def test_the_drift_boost_follows_a_force_drop_the_small_fixed_drift_lags():
    """F falls by 20 % (12 kN) at t = 1 s (a rail change), noise-free readings: with F_0 drift
    200 N/sqrt(s) fixed the filter's F is 7.6 kN off 50 ms later and 2.3 kN 200 ms later (measured);
    with the innovation-driven boost (window 20 ms, up to 30x) 0.3 kN and < 0.1 kN."""
    def force(t):
        return 60_000.0 * (1.0 if t < 1.0 else 0.8) * (1.0 + 0.1 * math.sin(2 * math.pi * 2.0 * t))
    fixed = oscillator(adhesion_force_drift_n=200.0)
    boosted = oscillator(adhesion_force_drift_n=200.0, innovation_window_s=0.02, drift_boost_max=30.0)
    e_fixed = _axle_run(fixed, 1200, force)
    e_boost = _axle_run(boosted, 1200, force)
    assert abs(e_fixed[1050]) > 5_000.0 and abs(e_fixed[1199]) > 1_500.0, (e_fixed[1050], e_fixed[1199])
    assert abs(e_boost[1050]) < 1_000.0 and abs(e_boost[1199]) < 300.0, (e_boost[1050], e_boost[1199])
    # off (window 0, the default) is the filter as it was: same numbers as the settings without the new fields
    plain = oscillator(adhesion_force_drift_n=200.0, drift_boost_max=5.0)
    assert _axle_run(plain, 300, force) == e_fixed[:300]


def test_relative_reading_noise_adds_to_the_absolute_variance():
    est = oscillator(wheel_speed_noise_rad_s=0.005, wheel_speed_noise_relative=0.002,
                     velocity_noise_m_s=0.002, velocity_noise_relative=0.002)
    est.step(20.0, 11.0, math.nan, 40_000.0, 1e-3)  # the start: P0 from the readings' variances
    assert est.cov[0][0] == 0.005 ** 2 + (0.002 * 20.0) ** 2
    assert est.cov[1][1] == 0.002 ** 2 + (0.002 * 11.0) ** 2
    with __import__("pytest").raises(ValueError):
        EstimatorSettings(type="kalman_oscillator", drift_boost_max=0.5)


def test_the_start_boost_raises_the_force_drift_by_its_decaying_factor():
    """estimator.start_boost B, start_boost_s T: the prediction k samples after a (re)start adds
    (drift B exp(-k h/T))^2 h to the F_0 variance (while that exceeds the innovation boost); B = 1
    (the default) adds drift^2 h as before."""
    h, drift = 1e-3, 200.0
    for boost, expected in ((30.0, lambda k: (drift * 30.0 * math.exp(-k * h / 0.3)) ** 2 * h),
                            (1.0, lambda k: drift ** 2 * h)):
        est = oscillator(adhesion_force_drift_n=drift, start_boost=boost, start_boost_s=0.3)
        est.step(17.6, 10.0, math.nan, 40_000.0, h)  # the (re)start
        for k in range(1, 4):
            before = est.cov[2][2]
            est._predict(40_000.0, h)
            assert math.isclose(est.cov[2][2] - before, expected(k), rel_tol=1e-9)


def test_the_innovation_boost_raises_the_oscillation_drift_with_its_power():
    """estimator.oscillation_boost_power p: a bounce at 1.5 Hz against the filter's 2 Hz, small
    oscillation drift (50 N/sqrt(s)), noise-free readings: with p = 2 the innovation boost also
    raises the oscillation's drift and the filter's F error after 1.5 s is 0.68x that with p = 0
    (525 against 776 N RMS measured; the closed loop, where this decides whether the slip is held:
    tests/claims/test_noise.py). The covariance prediction adds
    (drift b^p)^2 h to the two oscillation states, b the innovation boost of that step; p = 0 leaves
    every number as the settings without the field."""
    def force(t):
        return 60_000.0 * (1.0 + 0.1 * math.sin(2 * math.pi * 1.5 * t))
    kw = dict(oscillation_hz=2.0, adhesion_force_drift_n=100.0, oscillation_drift_n=50.0, wheel_speed_noise_rad_s=0.005,
              innovation_window_s=0.05, drift_boost_max=30.0)
    fixed, boosted = oscillator(**kw), oscillator(oscillation_boost_power=2.0, **kw)
    e_fixed, e_boost = _axle_run(fixed, 3000, force), _axle_run(boosted, 3000, force)
    rms = [math.sqrt(sum(e * e for e in errs[1500:]) / 1500) for errs in (e_fixed, e_boost)]
    assert rms[1] < 0.8 * rms[0], rms
    assert _axle_run(oscillator(**kw), 400, force) == e_fixed[:400]  # p = 0 is the filter as it was
    # the prediction's oscillation variance grows by (drift b^p)^2 h
    est = oscillator(oscillation_boost_power=1.5, **kw)
    _axle_run(est, 10, force)
    est.drift_boost = 4.0
    before, h = est.cov, 1e-3
    c, sn = math.cos(2 * math.pi * 2.0 * h), math.sin(2 * math.pi * 2.0 * h)
    p33, p34, p44 = before[3][3], before[3][4], before[4][4]
    est._predict(40_000.0, h)
    expected = c * (c * p33 - sn * p34) - sn * (c * p34 - sn * p44) + (50.0 * 4.0 ** 1.5) ** 2 * h
    assert math.isclose(est.cov[3][3], expected, rel_tol=1e-12)
    with __import__("pytest").raises(ValueError):
        EstimatorSettings(type="kalman_oscillator", oscillation_boost_power=-1.0)
