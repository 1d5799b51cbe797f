# SPDX-License-Identifier: Apache-2.0
"""The re-adhesion supervisor's glide (the reference follows the slip down from its peak after a
trip) and its peak-seeking hand-back, worked out by hand (issue 14)."""

import dataclasses
import math

import pytest

from railslip_control.estimation.adhesion_observer import PeakSeeker, PeakSeekingSettings
from railslip_control.models.nominal_models import NominalModel
from railslip_control.runtime import parameters as P
from railslip_control.supervision.readhesion import (
    HOLDING,
    NORMAL,
    RAMPING,
    RECOVERING,
    SEEKING,
    STATE_CODES,
    ReadhesionSupervisor,
    SupervisorSettings,
)

DT = 1e-3
ON = SupervisorSettings(enabled=True, slip_margin=0.03, slip_rate_threshold_1_s=1.0, slip_excess=0.15,
                        persistence_s=0.0, recovery_fraction=0.5, settle_band=0.02, hold_s=0.01,
                        ramp_rate_1_s=0.5, glide_rate_1_s=10.0)


def _trip(sup):
    ref, rate = sup.step(0.5, 20.0, 0.1, 0.0, DT)  # far beyond s_d and growing: trips at once
    assert sup.state == RECOVERING and sup.trips == 1 and (ref, rate) == (pytest.approx(0.05), 0.0)


def test_the_reference_glides_from_the_slips_peak_to_the_recovery_reference():
    sup = ReadhesionSupervisor(ON)
    _trip(sup)
    assert sup.step(0.8, 5.0, 0.1, 0.0, DT) == (pytest.approx(0.05), 0.0)  # still growing: full cut
    # the slip turns at 0.9: the reference starts there and decays, r' = -10 (r - 0.05), forward Euler
    ref, rate = sup.step(0.9, -1.0, 0.1, 0.0, DT)
    assert rate == pytest.approx(-10.0 * 0.85) and ref == pytest.approx(0.9 - DT * 10.0 * 0.85)
    expected = ref
    for _ in range(50):
        ref, rate = sup.step(0.7, -5.0, 0.1, 0.0, DT)  # what the slip does no longer moves it
        expected -= DT * 10.0 * (expected - 0.05)
    assert ref == pytest.approx(expected, rel=1e-12) and rate == pytest.approx(-10.0 * (expected + DT * 10.0 * (
        expected - 0.05) / (1 - DT * 10.0) - 0.05), rel=1e-6)
    # within settle_band of the recovery reference: hold it
    assert sup.step(0.06, -1.0, 0.1, 0.0, DT) == (pytest.approx(0.05), 0.0) and sup.state == HOLDING


def test_without_glide_the_reference_steps_to_the_recovery_reference():
    sup = ReadhesionSupervisor(dataclasses.replace(ON, glide_rate_1_s=0.0))
    _trip(sup)
    assert sup.step(0.9, -1.0, 0.1, 0.0, DT) == (pytest.approx(0.05), 0.0)


def _seeker(**kw):
    return PeakSeeker(NominalModel(), PeakSeekingSettings(mode="peak_seeking", **kw))


def test_the_peak_seeking_hand_back_starts_the_seeker_at_the_recovery_reference_and_ramps_near_s_d():
    seeker = _seeker(rate_1_s=1.0, gain=100.0)
    sup = ReadhesionSupervisor(dataclasses.replace(ON, hand_back="peak_seeking"), hand_back_seeker=seeker)
    _trip(sup)
    sup.step(0.05, 0.0, 0.1, 0.0, DT)
    assert sup.state == HOLDING
    for _ in range(10):
        sup.step(0.05, 0.0, 0.1, 0.0, DT)
    assert sup.state == SEEKING and STATE_CODES[SEEKING] == 5.0
    assert seeker.s_star == pytest.approx(0.05)
    omega = 10.0 * 1.05 / NominalModel().wheel_radius_m
    ref, _ = sup.step(0.05, 0.0, 0.1, 0.0, DT, omega_rad_s=omega, torque_nm=20_000.0)
    assert sup.state == SEEKING and abs(ref - 0.05) <= seeker.settings.dither + 1e-9
    # the seeker's s* near s_d (within settle_band): the ramp hands back to s_d, the seeker stops
    seeker.s_star = 0.085
    sup.step(0.085, 0.0, 0.1, 0.0, DT, omega_rad_s=omega, torque_nm=20_000.0)
    assert sup.state == RAMPING and not math.isfinite(seeker.s_star)
    for _ in range(40):
        ref, _ = sup.step(ref, 0.0, 0.1, 0.0, DT)
    assert sup.state == NORMAL and ref == 0.1


def test_a_trip_while_seeking_counts_and_restarts_recovery():
    sup = ReadhesionSupervisor(dataclasses.replace(ON, hand_back="peak_seeking"), hand_back_seeker=_seeker())
    _trip(sup)
    for _ in range(12):
        sup.step(0.05, 0.0, 0.1, 0.0, DT, omega_rad_s=17.0, torque_nm=20_000.0)
    assert sup.state == SEEKING
    _ = sup.step(0.6, 20.0, 0.1, 0.0, DT)
    assert sup.state == RECOVERING and sup.trips == 2


def test_settings_and_parameters():
    with pytest.raises(ValueError, match="hand_back"):
        SupervisorSettings(hand_back="jump")
    with pytest.raises(ValueError, match="hand_back_seeker"):
        ReadhesionSupervisor(dataclasses.replace(ON, hand_back="peak_seeking"))
    with pytest.raises(ValueError, match="glide_rate_1_s"):
        SupervisorSettings(glide_rate_1_s=-1.0)
    values = {**P.defaults(), "supervisor.enabled": True, "supervisor.hand_back": "peak_seeking"}
    sup = P.make_supervisor(values)
    assert sup.hand_back_seeker is not None and sup.peak_seeker is None  # s_d_mode stays fixed
    assert P.make_supervisor(P.defaults()).hand_back_seeker is None
    assert P.supervisor_settings(P.defaults()).glide_rate_1_s == 0.0  # off unless configured


def test_a_caller_without_omega_and_torque_gets_the_ramp_hand_back():
    sup = ReadhesionSupervisor(dataclasses.replace(ON, hand_back="peak_seeking"), hand_back_seeker=_seeker())
    _trip(sup)
    for _ in range(12):
        sup.step(0.05, 0.0, 0.1, 0.0, DT)  # omega, T_N not given (NaN)
    assert sup.state == RAMPING
    ref = sup.reference
    for _ in range(120):
        ref, _ = sup.step(ref, 0.0, 0.1, 0.0, DT)
    assert sup.state == NORMAL and ref == 0.1


def test_a_better_rail_while_seeking_ramps_back_to_s_d_once_armed():
    """rail_return_margin: after the slip has sat within settle_band of the sought reference for
    RAIL_RETURN_ARM_S (50 ms), a fall below it by more than the margin (the rail got better) hands
    on the ramp from the reference; the undershoot of the re-adhering wheel right after the hold
    (not armed yet) does not count; with the margin 0 (the default) nothing changes."""
    from railslip_control.supervision.readhesion import RAIL_RETURN_ARM_S

    def seeking(margin):
        sup = ReadhesionSupervisor(dataclasses.replace(ON, hand_back="peak_seeking", rail_return_margin=margin),
                                   hand_back_seeker=_seeker())
        _trip(sup)
        for _ in range(12):
            sup.step(0.05, 0.0, 0.1, 0.0, DT, 50.0, 20_000.0)
        assert sup.state == SEEKING
        return sup

    sup = seeking(0.02)
    assert sup.step(0.01, -5.0, 0.1, 0.0, DT, 50.0, 20_000.0)[0] > 0.04 and sup.state == SEEKING  # not armed
    for _ in range(int(RAIL_RETURN_ARM_S / DT) + 1):
        ref, _ = sup.step(0.05, 0.0, 0.1, 0.0, DT, 50.0, 20_000.0)
    assert sup.state == SEEKING
    ref, rate = sup.step(0.02, -5.0, 0.1, 0.0, DT, 50.0, 20_000.0)  # 0.03 below: the rail got better
    assert sup.state == RAMPING and sup.reason == "rail returned"
    assert rate == pytest.approx(ON.ramp_rate_1_s) and ref > 0.04
    off = seeking(0.0)
    for _ in range(int(RAIL_RETURN_ARM_S / DT) + 1):
        off.step(0.05, 0.0, 0.1, 0.0, DT, 50.0, 20_000.0)
    off.step(0.02, -5.0, 0.1, 0.0, DT, 50.0, 20_000.0)
    assert off.state == SEEKING
