# SPDX-License-Identifier: Apache-2.0
"""Closed-form checks of eqs. (4), (13), (48), (59), the plant's right-hand side and its tables,
with every expected value worked out by hand in the test."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from railslip_control.laws.outer_loops import SlipTracking, SlipVelocityTracking
from railslip_control.models.adhesion import AdhesionCurve59
from railslip_control.models.nominal_models import NominalModel, slip, xi_f_slip, xi_f_slip_velocity
from railslip_sim.plants.ep07_bogie import EP07Bogie, EP07BogieParams, curtius_kniffler_factor
from railslip_sim.plants.lookup_table import OddLookupTable

G = 9.80665


def test_slip_eq4():
    # omega R = 17.6 * 0.625 = 11.0 m/s against v = 10 m/s: s = 1/10
    assert slip(17.6, 10.0, 0.625) == pytest.approx(0.1)
    # wheel slower than the vehicle (braking): omega R = 9 m/s -> s = -0.1
    assert slip(14.4, 10.0, 0.625) == pytest.approx(-0.1)
    # backward motion, traction: v = -10, omega R = -11 -> s = (-11 + 10)/(-10) = +0.1
    assert slip(-17.6, -10.0, 0.625) == pytest.approx(0.1)


def test_adhesion_eq59_kappa2():
    curve = AdhesionCurve59(mu_max=0.4, s_max=0.12, kappa=2.0)
    # 2 * 0.4 * (0.12 * 0.1) / (0.0144 + 0.01) = 0.0096 / 0.0244
    assert curve.mu(0.1) == pytest.approx(0.0096 / 0.0244)
    assert curve.mu(0.12) == pytest.approx(0.4)  # the peak
    assert curve.mu(-0.1) == pytest.approx(-0.0096 / 0.0244)  # anti-symmetric (braking)
    assert curve.mu(0.0) == 0.0
    # falling side: 2*0.4*0.12*0.3/(0.0144+0.09) = 0.0288/0.1044
    assert curve.mu(0.3) == pytest.approx(0.0288 / 0.1044)


def test_adhesion_eq59_general_kappa_and_vectorised():
    curve = AdhesionCurve59(mu_max=0.4, s_max=0.12, kappa=3.0)
    # (0.12*0.06)^1.5 = 0.0072^1.5 = 6.109402e-4; 0.12^3 + 0.06^3 = 0.001728 + 0.000216
    expected = 2 * 0.4 * 0.0072**1.5 / 0.001944
    assert curve.mu(0.06) == pytest.approx(expected)
    assert curve.mu(0.12) == pytest.approx(0.4)  # peak at s_max for any kappa
    s = np.array([-0.3, -0.06, 0.0, 0.06, 0.3])
    np.testing.assert_allclose(curve.mu_array(s), [curve.mu(x) for x in s])


def test_adhesion_rejects_bad_parameters():
    with pytest.raises(ValueError, match="s_max"):
        AdhesionCurve59(0.4, 0.0, 2.0)
    with pytest.raises(ValueError, match="mu_max"):
        AdhesionCurve59(float("nan"), 0.12, 2.0)


def test_regressor_eq13_at_a_hand_point():
    model = NominalModel()  # R = 0.625, J = 60, M = 20000, N0 = M g, b_T0 = 20, a_F0 = 150, b_F0 = 6
    s, omega, v = 0.1, 17.6, 10.0
    n0 = 20000 * G
    mu0 = 0.0096 / 0.0244
    xi = xi_f_slip(model, s, omega, v)
    assert xi[0] == pytest.approx(-(1 / 10) * (0.390625 / 60 + 1.1 / 20000) * n0 * mu0)
    assert xi[1] == pytest.approx(-(0.625 / 600) * 20 * 17.6)  # -0.36667
    assert xi[2] == pytest.approx(1.1 / (20000 * 10) * (150 * 10 + 6 * 100))  # 0.01155
    assert xi[1] == pytest.approx(-0.366667, rel=1e-5)
    assert xi[2] == pytest.approx(0.01155)


def test_regressor_eq48_at_a_hand_point():
    model = NominalModel()
    xi = xi_f_slip_velocity(model, 0.1, 17.6, 10.0)
    n0 = 20000 * G
    assert xi[0] == pytest.approx((-0.390625 / 60 - 1 / 20000) * n0 * (0.0096 / 0.0244))
    assert xi[1] == pytest.approx(-(0.625 / 60) * 352.0)  # -3.6667
    assert xi[2] == pytest.approx(2100.0 / 20000)  # 0.105
    # (48) is (13) times v, except for the (s+1) factor that (13) carries and (48) does not
    xi13 = xi_f_slip(model, 0.1, 17.6, 10.0)
    assert xi[1] == pytest.approx(10.0 * xi13[1])


_POSITIVE = st.floats(0.01, 1e5)


@settings(max_examples=300, deadline=None)
@given(r=st.floats(0.1, 2.0), j=_POSITIVE, m=st.floats(10.0, 1e6), n0=st.one_of(st.none(), _POSITIVE),
       b_t0=st.floats(0.0, 1e3), a_f0=st.floats(0.0, 1e4), b_f0=st.floats(0.0, 100.0), c_f0=st.floats(0.0, 1e4),
       mu_max=st.floats(0.01, 1.0), s_max=st.floats(0.001, 0.5),
       s=st.floats(-2.0, 2.0), omega=st.floats(-300.0, 300.0), v=st.floats(-100.0, 100.0).filter(lambda x: abs(x) > 1e-3),
       theta=st.lists(st.floats(-5.0, 5.0), min_size=3, max_size=3))
def test_the_outer_loops_regressors_are_eq13_and_eq48_bit_for_bit(r, j, m, n0, b_t0, a_f0, b_f0, c_f0, mu_max, s_max,
                                                                    s, omega, v, theta):
    """SlipTracking/SlipVelocityTracking write (13)/(48) out with the model's constants read once
    (their hot path); they must stay the same arithmetic as xi_f_slip/xi_f_slip_velocity, and
    T_Nd of (16)/(49) must be built on them."""
    model = NominalModel(wheel_radius_m=r, wheel_inertia_kg_m2=j, mass_kg=m, normal_force_n=n0,
                         adhesion=AdhesionCurve59(mu_max, s_max), friction_coeff_nm_s_rad=b_t0,
                         resistance_linear_n_s_m=a_f0, resistance_quadratic_n_s2_m2=b_f0, resistance_constant_n=c_f0)
    for tracking, regressor in ((SlipTracking(model), xi_f_slip), (SlipVelocityTracking(model), xi_f_slip_velocity)):
        e, xi, t_nd, _ = tracking.outer(theta, 400.0, s, omega, v, 0.3, 0.1, 0.0)
        assert xi == regressor(model, s, omega, v)
        f_hat = theta[0] * xi[0] + theta[1] * xi[1] + theta[2] * xi[2]
        gain = j * v / r if tracking.name == "slip" else j / r
        rate = 0.0 if tracking.name == "slip" else 0.1 * 0.3
        assert t_nd == pytest.approx(gain * (-f_hat + rate - 400.0 * e), rel=1e-9, abs=1e-9 * abs(gain) * (abs(f_hat) + 400.0 * abs(e) + 1.0))


def test_odd_lookup_table():
    table = OddLookupTable(dx=1.0, values=(0.0, 2.0, 6.0))
    assert table(0.5) == pytest.approx(1.0)
    assert table(1.5) == pytest.approx(4.0)
    assert table(-1.5) == pytest.approx(-4.0)
    assert table(3.0) == pytest.approx(10.0)  # extrapolates the last segment
    with pytest.raises(ValueError, match="values\\[0\\]"):
        OddLookupTable(dx=1.0, values=(1.0, 2.0))


def test_plant_right_hand_side_eqs_1_to_5():
    params = EP07BogieParams(normal_force_oscillation=0.0)
    plant = EP07Bogie(params)
    omega, v, t_n = 17.6, 10.0, 40_000.0
    d_omega, d_v, d_tn, d_x = plant.derivatives(0.0, [omega, v, t_n, 0.0], 30_000.0)
    n = 20000 * G
    mu = 2 * 0.34 * 0.096 * 0.1 / (0.096**2 + 0.01)  # plant curve at s = 0.1
    f_a = mu * n
    assert d_omega == pytest.approx((t_n - 0.625 * f_a - 24.0 * omega) / 60.0)
    assert d_v == pytest.approx((f_a - 1.2 * (150 * v + 6 * v * v)) / 20000)
    assert d_tn == pytest.approx((30_000.0 - t_n) / 0.3)
    assert d_x == v


def test_plant_normal_force_and_available_force():
    params = EP07BogieParams()
    # N(t) = N0 (1 + 0.1 sin(2 pi 2 t)); at t = 1/8 s, sin(pi/2) = 1
    assert params.normal_force(0.125) == pytest.approx(1.1 * 20000 * G)
    plant = EP07Bogie(params)
    plant.reset(v0_m_s=10.0, s0=0.096)
    truth = plant.truth()
    assert truth.slip == pytest.approx(0.096)
    assert truth.adhesion_force_n == pytest.approx(truth.available_force_n)  # on the peak
    assert truth.available_force_n == pytest.approx(0.34 * 20000 * G)


def test_plant_starts_in_torque_equilibrium():
    plant = EP07Bogie(EP07BogieParams())
    plant.reset(v0_m_s=10.0, s0=0.05)
    assert plant.derivatives(0.0, plant.x, plant.command_nm)[0] == pytest.approx(0.0, abs=1e-9)


def test_curtius_kniffler_speed_dependence():
    assert curtius_kniffler_factor(0.0) == pytest.approx(1.0)
    # 100 km/h: (7.5/144 + 0.161) / (7.5/44 + 0.161)
    assert curtius_kniffler_factor(100 / 3.6) == pytest.approx((7.5 / 144 + 0.161) / (7.5 / 44 + 0.161))
    params = EP07BogieParams(speed_dependence="curtius_kniffler")
    plant = EP07Bogie(params)
    plant.reset(v0_m_s=100 / 3.6, s0=0.096)
    assert plant.truth().mu == pytest.approx(0.34 * curtius_kniffler_factor(100 / 3.6))
    with pytest.raises(ValueError, match="speed_dependence"):
        EP07BogieParams(speed_dependence="polish")


def test_plant_rk4_matches_closed_form_torque_lag():
    # With the wheel held in equilibrium the lag (5) alone is tau dT/dt = -T + gamma T_z:
    # T(t) = T_z + (T0 - T_z) exp(-t / tau). Check T_N after 0.3 s of a held command.
    plant = EP07Bogie(EP07BogieParams(normal_force_oscillation=0.0))
    plant.reset(v0_m_s=10.0, s0=0.05)
    t0 = plant.x[2]
    for _ in range(300):
        plant.step(t0 + 1000.0, 1e-3)
    assert plant.x[2] == pytest.approx(t0 + 1000.0 * (1 - math.exp(-1.0)), rel=1e-9)


def test_rail_change_switches_the_curve_at_its_time():
    from railslip_control.models.adhesion import AdhesionCurve59
    from railslip_sim.plants.ep07_bogie import RailChange

    wet = AdhesionCurve59(0.2, 0.08, 2.0)
    params = EP07BogieParams(rail_changes=(RailChange(2.5, wet),))
    assert params.curve_at(2.499) == params.adhesion and params.curve_at(2.5) == wet
    with pytest.raises(ValueError, match="time order"):
        EP07BogieParams(rail_changes=(RailChange(3.0, wet), RailChange(1.0, wet)))
