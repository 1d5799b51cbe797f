# SPDX-License-Identifier: Apache-2.0
"""The EP07 plant's polach_type speed dependence (issue 14): mu (59) x ((1 - A) exp(-B |s v|) + A),
whose peak slip moves with speed; the truth's available force is that moving maximum."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from railslip_control.models.adhesion import AdhesionCurve59
from railslip_sim.plants import compiled
from railslip_sim.plants.ep07_bogie import EP07Bogie, EP07BogieParams

CURVE = AdhesionCurve59(0.4, 0.12, 2.0)
POLACH = EP07BogieParams(adhesion=CURVE, speed_dependence="polach_type", slip_velocity_floor=0.4,
                         slip_velocity_decay_s_m=0.5)


def test_the_factor_is_polachs_falling_friction_coefficient():
    # at s = 0.1, v = 10 m/s: w = 1 m/s, factor 0.6 e^-0.5 + 0.4; odd in s
    expected = CURVE.mu(0.1) * (0.6 * math.exp(-0.5) + 0.4)
    assert POLACH.mu(CURVE, 0.1, 10.0) == pytest.approx(expected, rel=1e-12)
    assert POLACH.mu(CURVE, -0.1, 10.0) == pytest.approx(-expected, rel=1e-12)
    # B = 0 or A = 1: the plain curve (59)
    for flat in (EP07BogieParams(speed_dependence="polach_type", slip_velocity_decay_s_m=0.0),
                 EP07BogieParams(speed_dependence="polach_type", slip_velocity_floor=1.0)):
        assert flat.mu(CURVE, 0.07, 20.0) == pytest.approx(CURVE.mu(0.07), rel=1e-12)
        assert flat.peak(CURVE, 20.0) == pytest.approx((0.12, 0.4), rel=1e-6)
    with pytest.raises(ValueError, match="slip_velocity_floor"):
        EP07BogieParams(slip_velocity_floor=1.5)


@settings(max_examples=30, deadline=None)
@given(v=st.floats(0.5, 60.0))
def test_peak_is_the_maximum_over_a_dense_grid(v):
    s_peak, mu_peak = POLACH.peak(CURVE, v)
    grid = np.linspace(1e-5, 0.5, 20001)
    dense = max(POLACH.mu(CURVE, float(s), v) for s in grid[::10])
    assert mu_peak >= dense - 1e-12
    assert 0.0 < s_peak < CURVE.s_max
    assert mu_peak == pytest.approx(POLACH.mu(CURVE, s_peak, v), rel=1e-12)


def test_the_peak_slip_moves_down_with_speed():
    peaks = [POLACH.peak(CURVE, v) for v in (5.0, 10.0, 20.0, 30.0)]
    slips, maxima = zip(*peaks)
    assert all(a > b for a, b in zip(slips, slips[1:])) and all(a > b for a, b in zip(maxima, maxima[1:]))
    assert slips[0] == pytest.approx(0.104, abs=1e-3) and slips[2] == pytest.approx(0.085, abs=1e-3)


def test_the_plant_uses_it_and_is_integrated_in_pure_python():
    plant = EP07Bogie(POLACH)
    plant.reset(v0_m_s=20.0, s0=0.05)
    truth = plant.truth()
    n = POLACH.normal_force(0.0)
    assert truth.mu == pytest.approx(POLACH.mu(CURVE, truth.slip, 20.0), rel=1e-12)
    assert truth.available_force_n == pytest.approx(POLACH.peak(CURVE, 20.0)[1] * n, rel=1e-12)
    assert compiled.ep07_pack(POLACH, CURVE) is None  # the kernel does not know it: no silent plain (59)
    assert compiled.ep07_pack(EP07BogieParams(), CURVE) is not None
