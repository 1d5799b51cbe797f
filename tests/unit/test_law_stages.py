# SPDX-License-Identifier: Apache-2.0
"""The law stages beyond the paper (issue 13): the adapted harmonic of c_mu (Gains.harmonic_hz)
and the command low-pass (Gains.command_lowpass_hz), against closed forms worked out here, and
both off = the paper's law bit for bit."""

import math
from dataclasses import replace

import pytest

from railslip_control.laws.saturation_aware import Theorem3CFB
from railslip_control.laws.settings import Gains, Limits
from railslip_control.laws.theorems import Theorem3, Theorem6
from railslip_control.models.nominal_models import NominalModel, xi_f_slip

MODEL = NominalModel()
LIMITS = Limits()
DT = 1e-3
# a wheel at s = 0.1 (omega R = 1.1 v) with T_N = 40 kN m, s_d = 0.1 -> 0.102 after a few samples
SAMPLES = [(17.6 + 0.0016 * k, 10.0 + 0.001 * k, 40_000.0 + 10.0 * k) for k in range(40)]


def run(law, samples=SAMPLES, s_d=0.1):
    return [law.step(w, v, t, s_d, DT) for w, v, t in samples]


@pytest.mark.parametrize("cls", [Theorem3, Theorem6])
def test_stages_off_are_the_paper_law_bit_for_bit(cls):
    """harmonic_hz = 0 and command_lowpass_hz = 0 (the defaults) leave the law as written, whatever
    the other stage settings are."""
    paper = run(cls(MODEL, Gains(), LIMITS))
    off = run(cls(MODEL, Gains(gamma_harmonic=50.0, harmonic_phase_lead_rad=-1.0), LIMITS))
    assert off == paper


def test_harmonic_with_zero_gain_is_the_paper_law():
    """Gamma_h = 0: theta_h stays 0, so T_Nd (and the command) is the paper's."""
    paper = Theorem3(MODEL, Gains(), LIMITS)
    law = Theorem3(MODEL, Gains(harmonic_hz=2.0, gamma_harmonic=0.0), LIMITS)
    assert run(law) == run(paper)
    assert law.theta_h == [0.0, 0.0]


def test_harmonic_shifts_t_nd_by_its_feedforward():
    """With theta_h = [c, s] and phase ph: T_Nd of (16) with c_mu + c cos(ph) + s sin(ph), i.e.
    shifted by -(J v/R)(c cos ph + s sin ph) xi_f,1."""
    gains = Gains(harmonic_hz=2.0, gamma_harmonic=0.0)
    law, paper = Theorem3(MODEL, gains, LIMITS), Theorem3(MODEL, Gains(), LIMITS)
    omega, v = 17.6, 10.0
    for k in range(100):  # advance the phase by 100 samples: 2 pi 2 Hz 0.1 s = 0.4 pi
        law.step(omega, v, 40_000.0, 0.1, DT)
        paper.step(omega, v, 40_000.0, 0.1, DT)
    assert law._harmonic_phase == pytest.approx(0.4 * math.pi)
    law.theta_h[:] = [0.2, -0.1]
    law.step(omega, v, 40_000.0, 0.1, DT)
    paper.step(omega, v, 40_000.0, 0.1, DT)
    xi0 = xi_f_slip(MODEL, 0.1, omega, v)[0]
    h = 0.2 * math.cos(0.4 * math.pi) - 0.1 * math.sin(0.4 * math.pi)
    jv_r = MODEL.wheel_inertia_kg_m2 * v / MODEL.wheel_radius_m
    assert law.t_nd - paper.t_nd == pytest.approx(-jv_r * h * xi0, rel=1e-9)


@pytest.mark.parametrize("cls", [Theorem3, Theorem6, Theorem3CFB])
def test_harmonic_phase_advances_by_2_pi_f_dt_on_every_kind_of_step(cls):
    """The phase 2 pi f_h t moves on by 2 pi f_h dt on each step, whichever way the step leaves the
    template: tracked, clipped, guarded (below the band, non-finite input), restarted after an
    arithmetic failure (from 0: the restart starts the state afresh); not on a step with no valid dt."""
    hz = 2.0
    law = cls(MODEL, Gains(harmonic_hz=hz, gamma_harmonic=0.0), replace(LIMITS, torque_max_nm=1e9))
    step = 2.0 * math.pi * hz * DT
    expected = 0.0
    cases = [((17.6, 10.0, 40_000.0), "tracking"), ((17.6, 0.5, 0.0), "below_band"),
             ((math.nan, 10.0, 40_000.0), "invalid_input"), ((17.6, 10.0, 40_000.0), "tracking")]
    for (omega, v, t_n), status in cases * 3:
        law.step(omega, v, t_n, 0.1, DT)
        expected = math.fmod(expected + step, 2.0 * math.pi)
        assert law.status == status
        assert law._harmonic_phase == pytest.approx(expected, abs=1e-12)
    law.limits = replace(LIMITS, torque_max_nm=1.0)  # clipped: adaptation frozen, the phase still moves
    law.step(17.6, 10.0, 40_000.0, 0.1, DT)
    assert law.status == "saturated"
    assert law._harmonic_phase == pytest.approx(math.fmod(expected + step, 2.0 * math.pi), abs=1e-12)
    before = law._harmonic_phase
    for dt in (0.0, -DT, math.nan):
        law.step(17.6, 10.0, 40_000.0, 0.1, dt)
        assert law.status == "invalid_input" and law._harmonic_phase == before
    law.theta = [math.inf, 1.0, 1.0]  # a non-finite command: the law restarts
    law.step(17.6, 10.0, 40_000.0, 0.1, DT)
    assert law.restarts == 1 and law.theta == [1.0, 1.0, 1.0]
    assert law._harmonic_phase == pytest.approx(step, abs=1e-12)


def test_harmonic_adapts_like_c_mu_with_a_rotated_regressor():
    """One sample of d theta_h/dt = Gamma_h (e xi_f,1 [cos, sin](ph + phi_h) - sigma ||e|| theta_h)
    from theta_h = 0 (the leak term is 0), phase 0."""
    gains = Gains(harmonic_hz=2.0, gamma_harmonic=3.0, harmonic_phase_lead_rad=1.4)
    law = Theorem3(MODEL, gains, replace(LIMITS, torque_max_nm=1e9))  # not clipped: adapts
    omega, v = 17.6 * 1.01, 10.0  # s = 0.111
    law.step(omega, v, 40_000.0, 0.1, DT)
    assert law.status == "tracking"
    e = law.error
    xi0 = law.xi_f[0]
    assert law.theta_h[0] == pytest.approx(DT * 3.0 * e * xi0 * math.cos(1.4), rel=1e-9)
    assert law.theta_h[1] == pytest.approx(DT * 3.0 * e * xi0 * math.sin(1.4), rel=1e-9)


def test_command_lowpass_is_a_first_order_filter_started_at_the_command_in_force():
    """y_k = y_{k-1} + (1 - exp(-2 pi f dt)) (raw_k - y_{k-1}), y_{-1} = the command before the
    band (0 here); the raw command is the paper law's unclipped T_z."""
    hz = 30.0
    paper = Theorem3(MODEL, Gains(), replace(LIMITS, torque_max_nm=1e9))
    law = Theorem3(MODEL, Gains(command_lowpass_hz=hz), replace(LIMITS, torque_max_nm=1e9))
    a = 1.0 - math.exp(-2.0 * math.pi * hz * DT)
    y = 0.0
    for w, v, t in SAMPLES[:3]:  # the low-pass changes the command only, so the paper law's state is the same
        raw = paper.step(w, v, t, 0.1, DT)
        y += a * (raw - y)
        assert law.step(w, v, t, 0.1, DT) == pytest.approx(y, rel=1e-12)


def test_command_lowpass_restarts_after_a_guard_and_never_exceeds_the_limit():
    law = Theorem3(MODEL, Gains(command_lowpass_hz=30.0), LIMITS)
    out = run(law, [(17.6 * 1.5, 10.0, 0.0)] * 50)  # a wheel far ahead: the raw command is far below -T_max
    assert all(abs(x) <= LIMITS.torque_max_nm for x in out)
    law.step(math.nan, 10.0, 0.0, 0.1, DT)  # invalid input: guard
    assert not math.isfinite(law._command_lp)


@pytest.mark.parametrize("stage", [{"harmonic_hz": 2.0}, {"command_lowpass_hz": 30.0}, {"k_reference_speed_m_s": 10.0},
                                   {"command_filter_pair_rad_s": 800.0}])
def test_the_compiled_kernel_leaves_a_law_with_a_stage_on_to_the_readable_loop(stage):
    """The kernel (railslip_sim.scenarios.kernel) has the paper's laws without these stages: a run
    with one on must take the readable loop, or the stage would silently be skipped."""
    from railslip_sim.plants.ep07_bogie import EP07Bogie
    from railslip_sim.scenarios.kernel import coverage

    plant = EP07Bogie()
    reason = coverage(plant, Theorem3(MODEL, Gains(**stage), LIMITS))
    assert reason is not None and "harmonic" in reason, reason
    plain = coverage(plant, Theorem3(MODEL, Gains(), LIMITS))
    assert plain is None or "harmonic" not in plain


@pytest.mark.parametrize("v, factor", [(12.0, 1.0), (10.0, 1.0), (8.0, 1.5625), (5.0, 4.0), (2.0, 4.0)])
def test_speed_scheduled_k_is_k_times_v_k_over_v_squared_at_most_four_times(v, factor):
    """Gains.k_reference_speed_m_s = 10: K (10/v)^2 below 10 m/s, at most 4 K; T_Nd of (16) then
    equals the paper law's with that K."""
    omega = 1.1 * v / MODEL.wheel_radius_m + 0.01  # s a little above 0.1
    scheduled = Theorem3(MODEL, Gains(k=150.0, k_reference_speed_m_s=10.0), LIMITS)
    paper = Theorem3(MODEL, Gains(k=150.0 * factor), LIMITS)
    scheduled.step(omega, v, 40_000.0, 0.1, DT)
    paper.step(omega, v, 40_000.0, 0.1, DT)
    assert scheduled.t_nd == pytest.approx(paper.t_nd, rel=1e-12)


@pytest.mark.parametrize("zeta", [0.5, 1.0])
def test_second_order_command_filter_steps_by_the_exact_transition_matrix(zeta):
    """Gains.command_filter_pair_rad_s = w: (z - T_Nd, dz/dt) advance by exp(A dt), A = [[0, 1],
    [-w^2, -2 zeta w]] (checked against scipy's expm), and xi_FT's first entry is -dz/dt."""
    import numpy as np
    from scipy.linalg import expm

    from railslip_control.laws.torque_loops import SecondOrderCommandFilter

    w, h = 800.0, 1e-3
    law = Theorem3(MODEL, Gains(command_filter_pair_rad_s=w, command_filter_damping=zeta), LIMITS)
    assert type(law.loop) is SecondOrderCommandFilter
    phi = np.array(SecondOrderCommandFilter.transition(w, zeta, h)).reshape(2, 2)
    assert np.allclose(phi, expm(np.array([[0.0, 1.0], [-w * w, -2.0 * zeta * w]]) * h), rtol=1e-12, atol=1e-12)
    loop = law.loop
    loop.reset(1000.0)
    loop.advance(2000.0, h)  # T_Nd steps by 1 kN m: e = -1000, r = 0
    e, r = phi @ np.array([-1000.0, 0.0])
    assert math.isclose(loop.filter.y, 2000.0 + e, rel_tol=1e-12) and math.isclose(loop.rate, r, rel_tol=1e-12)
    _, _, xi_ft = loop.command(2000.0, 1500.0, 0.0, [1.0, 1.0])
    assert xi_ft[0] == -loop.rate
    # off (w = 0, the default): the paper's first-order filter (34)
    assert type(Theorem3(MODEL, Gains(command_filter_damping=zeta), LIMITS).loop).__name__ == "CommandFilter"
    with pytest.raises(ValueError):
        Gains(command_filter_pair_rad_s=w, command_filter_damping=1.5)
