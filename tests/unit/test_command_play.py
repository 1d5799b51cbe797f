# SPDX-License-Identifier: Apache-2.0
"""The play on the command (Limits.command_play_nm; beyond the paper, issue 13): the operator's
contract (lag at most w/2, total variation bounded by the input's, noise inside the band blocked,
a step passed less w/2) over arbitrary inputs, and the stage in the law template: the law's command
is the play of the paper law's, it is started at the command in force and restarted on a guard,
it never passes the torque limit, the braking safety still acts, and w = 0 is the paper law."""

import math
import random
from dataclasses import replace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from railslip_control.laws.base import play
from railslip_control.laws.settings import Gains, Limits
from railslip_control.laws.theorems import Theorem3, Theorem6
from railslip_control.models.nominal_models import NominalModel

MODEL = NominalModel()
LIMITS = Limits()
DT = 1e-3
# a wheel near s = 0.1 with T_N = 40 kN m and a slip that wanders: the law's command swings
SAMPLES = [(17.6 * (1.0 + 0.004 * math.sin(0.3 * k)) + 0.0016 * k, 10.0 + 0.001 * k, 40_000.0 + 10.0 * k)
           for k in range(80)]

inputs = st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=60)
widths = st.floats(0.0, 1e5)


def run_play(u, width, y0):
    out, y = [], y0
    for x in u:
        y = play(y, x, width)
        out.append(y)
    return out


def tv(x):
    return sum(abs(b - a) for a, b in zip(x, x[1:]))


@settings(max_examples=200, deadline=None)
@given(inputs, widths, st.floats(-1e6, 1e6))
def test_play_lags_by_at_most_half_its_width_and_its_variation_is_bounded_by_the_input(u, width, y0):
    y = run_play(u, width, y0)
    tol = 1e-9 * (1.0 + max(abs(x) for x in u) + abs(y0))
    assert all(abs(a - b) <= 0.5 * width + tol for a, b in zip(y, u))
    assert tv(y) <= tv(u) + tol
    prev = y0
    for a, b in zip(y, u):  # it moves only when the input leaves the band around it, to its edge
        if abs(b - prev) <= 0.5 * width:
            assert a == prev
        else:
            assert abs(a - b) == pytest.approx(0.5 * width, abs=tol)
        prev = a


@settings(max_examples=100, deadline=None)
@given(st.floats(1.0, 1e5), st.floats(0.0, 0.499), st.floats(1.0001, 100.0), st.integers(0, 2 ** 32 - 1))
def test_play_blocks_noise_inside_its_band_and_passes_a_step_less_half_its_width(width, noise, step, seed):
    """Noise of amplitude below w/2 around the output moves nothing; a step of size D > w/2 from
    there moves the output by exactly D - w/2, and every later move of the input passes whole."""
    rng = random.Random(seed)
    level = 1000.0
    u = [level + noise * width * rng.uniform(-1.0, 1.0) for _ in range(50)]
    assert run_play(u, width, level) == [level] * 50
    d = step * 0.5 * width
    back = 0.9 * width
    y = run_play([level + d, level + d + 7.0, level + d + 7.0 - back], width, level)
    assert y[0] == pytest.approx(level + d - 0.5 * width, rel=1e-12)
    assert y[1] == pytest.approx(y[0] + 7.0, rel=1e-12)  # moving on in the same direction: passed whole
    assert y[2] == y[1]  # back by 0.9 w < w: blocked


def paper_and_play(cls, width, limits=LIMITS):
    return cls(MODEL, Gains(), limits), cls(MODEL, Gains(), replace(limits, command_play_nm=width))


@pytest.mark.parametrize("cls", [Theorem3, Theorem6])
def test_the_command_is_the_play_of_the_paper_laws_unclipped_command_started_at_the_command_in_force(cls):
    """Fed the same readings, the law's state does not depend on its command (limit out of reach, so
    never clipped): the command is play(paper command) sample by sample, from the 0 N m in force."""
    wide = replace(LIMITS, torque_max_nm=1e15)
    paper, law = paper_and_play(cls, 4000.0, wide)
    raw = [paper.step(w, v, t, 0.1, DT) for w, v, t in SAMPLES]
    assert tv(raw) > 20 * 4000.0  # the paper's command swings: the play has something to do
    expected = run_play(raw, 4000.0, 0.0)
    got = [law.step(w, v, t, 0.1, DT) for w, v, t in SAMPLES]
    assert got == pytest.approx(expected, rel=1e-12, abs=1e-6)
    assert got != pytest.approx(raw, rel=1e-6)


def test_width_zero_is_the_paper_law_bit_for_bit():
    paper, law = paper_and_play(Theorem3, 0.0)
    assert [law.step(w, v, t, 0.1, DT) for w, v, t in SAMPLES] == [paper.step(w, v, t, 0.1, DT) for w, v, t in SAMPLES]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-50.0, 200.0), st.floats(-30.0, 30.0), st.floats(-2e5, 2e5)),
                min_size=1, max_size=30),
       st.floats(0.0, 5e4), st.sampled_from([0.1, -0.1]), st.sampled_from([0.0, 8.0]))
def test_never_past_the_limit_and_finite_whatever_the_readings(samples, width, s_d, gain):
    law = Theorem3(MODEL, Gains(), replace(LIMITS, command_play_nm=width, command_play_noise_gain=gain))
    for w, v, t in samples:
        out = law.step(w, v, t, s_d, DT)
        assert math.isfinite(out) and abs(out) <= LIMITS.torque_max_nm


def test_restarted_on_a_guard_and_started_at_the_command_in_force_on_reentry():
    law = Theorem3(MODEL, Gains(), replace(LIMITS, command_play_nm=4000.0))
    for w, v, t in SAMPLES[:20]:
        law.step(w, v, t, 0.1, DT)
    assert math.isfinite(law._play_nm)
    held = law.step(17.6, 0.5, 40_000.0, 0.1, DT)  # below the band: guard, ramp towards 0
    assert not math.isfinite(law._play_nm)
    w, v, t = SAMPLES[20]
    paper = Theorem3(MODEL, Gains(), replace(LIMITS, torque_max_nm=1e9))
    for s in SAMPLES[:20]:
        paper.step(*s, 0.1, DT)
    paper.step(17.6, 0.5, 40_000.0, 0.1, DT)
    raw = paper.step(w, v, t, 0.1, DT)  # the same unclipped command on re-entry
    assert law.step(w, v, t, 0.1, DT) == pytest.approx(min(LIMITS.torque_max_nm, max(-LIMITS.torque_max_nm,
                                                         play(held, raw, 4000.0))), rel=1e-12)


def test_the_braking_safety_acts_after_the_play():
    """Braking with the wheel turning slower than (1 - lock_slip) v/R: the counter-torque 10 |T_N|
    replaces the command at once, whatever the play holds."""
    law = Theorem3(MODEL, Gains(), replace(LIMITS, command_play_nm=50_000.0))
    v = 10.0
    for _ in range(5):
        law.step(0.9 * v / MODEL.wheel_radius_m, v, -2000.0, -0.1, DT)
    out = law.step(0.3 * v / MODEL.wheel_radius_m, v, -3000.0, -0.1, DT)
    assert law.lock_release and out == pytest.approx(30_000.0)


def test_the_compiled_kernel_leaves_a_run_with_the_play_to_the_readable_loop():
    from railslip_sim.plants.ep07_bogie import EP07Bogie
    from railslip_sim.scenarios.kernel import coverage

    plant = EP07Bogie()
    reason = coverage(plant, Theorem3(MODEL, Gains(), replace(LIMITS, command_play_nm=1000.0)))
    assert reason is not None and "command_play_nm" in reason
    plain = coverage(plant, Theorem3(MODEL, Gains(), LIMITS))
    assert plain is None or "command_play_nm" not in plain


def noise_scaled(width, gain, raw, dt=DT):
    """The width rule of SlipLaw._play with Limits.command_play_noise_gain, written out: the running
    mean m of |u_k - 2 u_k-1 + u_k-2| (first order, COMMAND_PLAY_NOISE_WINDOW_S; the first input
    stands for the two before it) and w_k = min(w, c m_k)."""
    from railslip_control.laws.base import COMMAND_PLAY_NOISE_WINDOW_S

    a = min(1.0, dt / COMMAND_PLAY_NOISE_WINDOW_S)
    m, u1, u2, out, y = 0.0, raw[0], raw[0], [], 0.0
    for u in raw:
        m += a * (abs(u - 2.0 * u1 + u2) - m)
        u1, u2 = u, u1
        y = play(y, u, min(width, gain * m))
        out.append(y)
    return out


def test_noise_scaled_width_follows_the_commands_second_difference():
    """Limits.command_play_noise_gain = c: the width is min(w, c m); the command is the play of
    the paper law's unclipped command with that width, sample by sample."""
    wide = replace(LIMITS, torque_max_nm=1e15)
    paper = Theorem3(MODEL, Gains(), wide)
    law = Theorem3(MODEL, Gains(), replace(wide, command_play_nm=20_000.0, command_play_noise_gain=8.0))
    raw = [paper.step(w, v, t, 0.1, DT) for w, v, t in SAMPLES]
    got = [law.step(w, v, t, 0.1, DT) for w, v, t in SAMPLES]
    assert got == pytest.approx(noise_scaled(20_000.0, 8.0, raw), rel=1e-12, abs=1e-6)
    assert got != pytest.approx(run_play(raw, 20_000.0, 0.0), rel=1e-6)  # not the fixed width


def test_noise_scaled_width_is_no_play_on_a_smooth_command_and_blocks_noise():
    """A ramp (zero second difference but at its start) passes with a lag that dies out (at most
    c a 10 N m / 2 = 2 N m); the same ramp with white noise of std 1 kN m (second difference
    ~1.95 kN m) is held within w/2 of it with a fraction of its variation."""
    ramp = [10.0 * k for k in range(400)]
    out = noise_scaled(20_000.0, 8.0, ramp)
    assert max(abs(a - b) for a, b in zip(out, ramp)) <= 2.0 + 1e-9
    assert out[300:] == pytest.approx(ramp[300:], abs=1e-6)
    rng = random.Random(1)
    noisy = [x + rng.gauss(0.0, 1000.0) for x in ramp]
    out = noise_scaled(20_000.0, 8.0, noisy)
    assert tv(out[100:]) < 0.01 * tv(noisy[100:])  # 0.0008 measured
    assert all(abs(a - b) <= 10_000.0 + 1e-9 for a, b in zip(out, noisy))
