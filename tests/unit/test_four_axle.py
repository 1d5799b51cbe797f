# SPDX-License-Identifier: Apache-2.0
"""The four-axle locomotive (issue 17): the plant's load transfer and rail cleaning in closed form,
the demand/slip-control switching rule (min-of-two, bumpless, no chatter), and short closed loops
for the part-demand and full-demand targets."""

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from railslip_control.laws.base import SlipLaw
from railslip_control.laws.demand import DemandRule, demand_window
from railslip_control.laws.settings import Limits
from railslip_control.models.adhesion import AdhesionCurve59
from railslip_control.models.nominal_models import STANDARD_GRAVITY_M_S2, NominalModel
from railslip_sim.plants.four_axle import FourAxleLocomotive, FourAxleParams
from railslip_sim.scenarios import four_axle as F

efforts = st.floats(-400_000.0, 400_000.0, allow_nan=False)


# -- the plant -----------------------------------------------------------------------------------
@given(efforts, efforts)
def test_load_transfer_keeps_the_weight_and_matches_the_pitch_equilibrium(p_front, p_rear):
    p = FourAxleParams()
    n = p.normal_forces(0.0, p_front, p_rear)
    n0 = p.locomotive_mass_kg * STANDARD_GRAVITY_M_S2 / 4.0
    assert sum(n) == pytest.approx(4.0 * n0, rel=1e-12)
    body = (p_front + p_rear) * 1.06 / (2.0 * 10.5)
    assert n[0] == pytest.approx(n0 - body - p_front * 0.45 / 2.7, rel=1e-12)
    assert n[3] == pytest.approx(n0 + body + p_rear * 0.45 / 2.7, rel=1e-12)
    # moment about axle 1's contact point: the weight's moment plus the effort at the coupling
    x = p.axle_offsets_m
    assert sum(ni * xi for ni, xi in zip(n, x)) == pytest.approx(
        n0 * sum(x) + (p_front + p_rear) * 1.06 + (p_front + p_rear) * 0.45, rel=1e-9, abs=1e-3)


def test_traction_unloads_the_leading_axle_and_braking_loads_it():
    p = FourAxleParams()
    trac = p.normal_forces(0.0, 130_000.0, 130_000.0)
    brake = p.normal_forces(0.0, -130_000.0, -130_000.0)
    # body pitch moves load to the rear bogie, bogie pitch to each bogie's trailing axle
    assert trac[0] < trac[2] < trac[1] < trac[3]
    assert brake[0] > brake[2] > brake[1] > brake[3]


def test_rail_cleaning_each_axle_that_passed_removes_a_share_of_the_contamination():
    dry, wet = AdhesionCurve59(0.34, 0.096, 2.0), AdhesionCurve59(0.12, 0.05, 2.0)
    p = FourAxleParams(wet_start_m=100.0, wet_length_m=200.0, wet_adhesion=wet, cleaning_remaining=0.5)
    x1 = 150.0 + p.axle_offsets_m[3]  # every axle on the stretch
    for i in range(4):
        c = p.curve(i, x1)
        w = 0.5 ** i
        assert c.mu_max == pytest.approx(w * 0.12 + (1 - w) * 0.34)
        assert c.s_max == pytest.approx(w * 0.05 + (1 - w) * 0.096)
    assert p.curve(0, 99.9) == dry and p.curve(0, 300.0) == dry
    assert p.curve(3, 100.0 + p.axle_offsets_m[3] - 0.1) == dry  # axle 4 has not reached it yet
    no_cleaning = replace(p, cleaning_remaining=1.0)
    assert all(no_cleaning.curve(i, x1).mu_max == pytest.approx(0.12) for i in range(4))


def test_reset_puts_every_wheel_in_torque_equilibrium_and_runs_are_deterministic():
    plant = FourAxleLocomotive(FourAxleParams(trailing_mass_kg=400_000.0))
    plant.reset(15.0, 0.03)
    d = plant.derivatives(0.0, plant.x, plant.command_nm)
    assert max(abs(v) for v in d[0:4]) < 1e-6 and max(abs(v) for v in d[4:8]) < 1e-6

    def run():
        pl = FourAxleLocomotive(FourAxleParams(plant_step_s=2.5e-4))
        pl.reset(12.0, 0.02)
        for k in range(50):
            pl.step([30_000.0, 32_000.0, 34_000.0, 36_000.0], 1e-3)
        return pl.x

    assert run() == run()


@pytest.mark.parametrize("cmd", [[1.0, 2.0, 3.0], [0.0, math.nan, 0.0, 0.0], [0.0, 0.0, math.inf, 0.0]])
def test_plant_refuses_bad_commands_and_keeps_its_state(cmd):
    plant = FourAxleLocomotive()
    before = list(plant.x)
    with pytest.raises(ValueError, match="torque commands"):
        plant.step(cmd, 1e-3)
    assert plant.x == before


def test_bad_parameters_are_refused_with_the_field_name():
    with pytest.raises(ValueError, match="wheel_inertia_kg_m2"):
        FourAxleParams(wheel_inertia_kg_m2=(60.0, 60.0))
    with pytest.raises(ValueError, match="cleaning_remaining"):
        FourAxleParams(cleaning_remaining=1.5)


# -- the demand rule -------------------------------------------------------------------------------
class ScriptedLaw(SlipLaw):
    """A law whose own (unclipped) command is set by the test; everything else is the template's."""

    name = "scripted"
    raw = 0.0

    def _track(self, omega_rad_s, v_m_s, torque_nm, s_d, dt_s, accel_m_s2, s_d_rate_1_s):
        return self.raw


def scripted() -> ScriptedLaw:
    return ScriptedLaw(NominalModel(), None, Limits(lock_slip=0.0, handover_speed_m_s=0.0))


def drive(rule, law, demand, raws, braking=False):
    out = []
    for d, raw in zip(demand, raws):
        law.raw = raw
        out.append(rule.step(law, d, 16.5, 10.0, 0.0, -0.1 if braking else 0.1, 1e-3))
    return np.array(out)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(0.0, 70_000.0), st.floats(-70_000.0, 90_000.0)), min_size=2, max_size=40),
       st.booleans())
def test_min_of_two_the_applied_torque_is_continuous_and_never_beyond_the_demand(pairs, braking):
    sign = -1.0 if braking else 1.0
    demand = [sign * d for d, _ in pairs]
    raws = [sign * r for _, r in pairs]
    law, rule = scripted(), DemandRule()
    out = drive(rule, law, demand, raws, braking)
    t_max = law.limits.torque_max_nm
    expected = [sign * min(d, min(max(r, -t_max), t_max)) for d, r in pairs]
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-9)
    # 1-Lipschitz: the step of the output is bounded by the steps of its two inputs (bumpless switch)
    d_out = np.abs(np.diff(out))
    bound = np.abs(np.diff(demand)) + np.abs(np.diff(np.clip(raws, -t_max, t_max)))
    assert np.all(sign * out <= np.abs(demand))
    assert np.all(d_out <= bound + 1e-9)


def test_a_law_hovering_at_the_demand_does_not_toggle_the_mode():
    law, rule = scripted(), DemandRule(hysteresis=0.02)
    d = 40_000.0
    raws = [d * 0.95] + [d * (1.0 + 0.009 * math.sin(0.7 * k)) for k in range(500)]
    out = drive(rule, law, [d] * len(raws), raws)
    assert rule.switches == 2  # on (law below D by 5 %), then off once it reaches D; never again
    assert not rule.limiting
    np.testing.assert_allclose(out[1:], np.minimum(d, raws[1:]))
    # without hysteresis the flag follows every crossing: the band is what stops the chatter
    plain = DemandRule(hysteresis=0.0)
    drive(plain, scripted(), [d] * len(raws), raws)
    assert plain.switches > 50


def test_the_mode_follows_the_law_through_a_real_crossing_once_each_way():
    law, rule = scripted(), DemandRule()
    d = 40_000.0
    raws = np.concatenate([np.linspace(60_000, 30_000, 200), np.linspace(30_000, 60_000, 200)])
    drive(rule, law, [d] * len(raws), raws)
    assert rule.switches == 2


def test_demand_window_and_bad_demand():
    assert demand_window(20_000.0, 80_000.0) == (-80_000.0, 20_000.0)
    assert demand_window(-20_000.0, 80_000.0, braking=True) == (-20_000.0, 80_000.0)
    assert demand_window(1e9, 80_000.0) == (-80_000.0, 80_000.0)
    assert demand_window(-5.0, 80_000.0) == (-80_000.0, 0.0)  # the wrong sign counts as 0
    law, rule = scripted(), DemandRule()
    with pytest.raises(ValueError, match="non-finite demand"):
        rule.step(law, math.nan, 16.5, 10.0, 0.0, 0.1, 1e-3)
    assert law.command_window is None


def test_adaptation_is_frozen_while_the_demand_is_applied():
    values = F.controller_values()
    from railslip_control.runtime import parameters as P

    law, rule = P.make_law(values), DemandRule()
    for _ in range(200):
        rule.step(law, 10_000.0, 10.0 * 1.02 / 0.625, 10.0, 10_000.0, 0.1, 1e-3)
    assert law.theta == [1.0, 1.0, 1.0] and law.a == [1.0, 1.0]
    assert law.command_nm == 10_000.0 and not rule.limiting


# -- short closed loops -------------------------------------------------------------------------------
def test_part_demand_is_applied_within_1_percent_and_slip_control_never_engages():
    sc = replace(F.SCENARIOS["part_demand"], duration_s=2.5)
    traces, rules = F.run_four_axle(sc)
    cmd, dem = traces["torque_command_nm"], traces["demand_nm"]
    nz = dem > 0.0
    assert np.max(np.abs(cmd[nz] - dem[nz]) / dem[nz]) < 0.01
    assert not traces["limiting"].any() and all(r.switches == 0 for r in rules)
    # the drive delivers it: T_N within 1 % of the demand once the lag (0.3 s) has settled
    late = traces["t_s"] > 2.2
    assert np.max(np.abs(traces["torque_nm"][late] - dem[late]) / dem[late]) < 0.01


def test_full_demand_on_dry_rail_reaches_the_ideal_effort_and_loses_no_axle():
    sc = replace(F.SCENARIOS["dry_full"], duration_s=2.5)
    traces, rules = F.run_four_axle(sc)
    assert np.nanmax(np.abs(traces["slip"])) < F.LOST_SLIP
    late = traces["t_s"] > 2.0
    assert F.te_ratio(traces, late) >= 0.97
    assert traces["limiting"][late].all()  # every axle is held at the adhesion limit by its law
    assert np.all(traces["torque_command_nm"][late] < traces["demand_nm"][late])


# -- the demand in the controller core -------------------------------------------------------------
def _core_run(demand_nm, steps, wheel=16.5, s_d=0.1, update_at=None, update_nm=None, enabled=True):
    from railslip_control.runtime import parameters as P
    from railslip_control.runtime.core import ControllerCore
    from railslip_msgs_py.contract import messages as C

    ms = 1_000_000
    c = ControllerCore({**P.defaults(), "start_enabled": True, "s_d": s_d, "demand.enabled": enabled,
                        "demand.torque_nm": demand_nm})
    outs = []
    for k in range(1, steps + 1):
        if update_at == k:
            assert c.update({"demand.torque_nm": update_nm}) == []
        c.offer(C.VEHICLE_VELOCITY, C.Sample(k * ms, 10.0))
        c.offer(C.MOTOR_CURRENT, C.Sample(k * ms, 50.0, 0.0))
        outs += c.offer(C.WHEEL_SPEED, C.Sample(k * ms, wheel if s_d > 0 else 2 * 16.0 - wheel))
    return outs


def test_core_applies_the_demand_while_the_law_asks_for_more_and_ramps_a_changed_demand():
    free = _core_run(10_000.0, 5, enabled=False)
    assert free[-1].command_nm > 20_000.0  # the law alone: far beyond the demand at this slip
    outs = _core_run(10_000.0, 300, update_at=100, update_nm=20_000.0)
    cmds = np.array([o.command_nm for o in outs])
    assert np.all(cmds[:99] == 10_000.0) and all(o.status == "saturated" for o in outs[:99])
    ramp = 100_000.0 * 1e-3  # limits.torque_ramp_nm_s x dt: a changed demand is ramped in
    assert np.max(np.abs(np.diff(cmds))) <= ramp + 1e-6
    assert cmds[-1] == 20_000.0 and outs[-1].status == "saturated"
    assert any(o.status == "ramping" for o in outs[99:200])


def test_core_demand_in_braking_is_mirrored():
    outs = _core_run(-10_000.0, 50, s_d=-0.1)
    assert all(o.command_nm == -10_000.0 for o in outs)


# -- vehicle-level control: coordinator, fast cut, redistribution (railslip_control/supervision/vehicle.py)
from railslip_control.supervision import vehicle as V  # noqa: E402

OFFSETS = (0.0, 2.7, 10.5, 13.2)


@settings(max_examples=80, deadline=None)
@given(st.floats(0.0, 60_000.0), st.floats(0.1, 1.0), st.floats(0.01, 0.5), st.floats(0.05, 0.5))
def test_arrival_command_brings_a_first_order_drive_to_the_target_at_the_spot(t0, frac, t_go, lag):
    target = frac * t0
    u = V.arrival_command(target, t0, t_go, lag, 1e9)
    # the first-order response to a constant command: T(t_go) = u + (T0 - u) e^(-t_go/tau)
    assert u + (t0 - u) * math.exp(-t_go / lag) == pytest.approx(target, rel=1e-9, abs=1e-6)
    clipped = V.arrival_command(target, t0, t_go, lag, 80_000.0)
    assert -80_000.0 <= clipped <= target
    assert V.arrival_command(target, t0, 0.0, lag, 80_000.0) == target  # at the spot: the target


def test_coordinator_warns_only_the_trailing_axles_within_the_lead_time_and_releases_bumplessly():
    cs = V.CoordinatorSettings(lead_s=0.3, arrive_fraction=0.6, drive_lag_s=0.2, hold_m=1.0,
                               release_rate_nm_s=100_000.0)
    co = V.AxleCoordinator(OFFSETS, cs, 80_000.0)
    v, dt = 15.0, 1e-3
    torques = [35_000.0, 43_000.0, 40_000.0, 45_000.0]
    co.report(1, 100.0)  # axle 2 trips with axle 1 at 100 m: the spot is at p = 97.3 m
    assert co.spots == [(100.0 - 2.7, 1)]
    co.report(1, 102.0)  # within merge_m of the known spot: the same spot
    assert len(co.spots) == 1
    # axle 3 (d = 10.5 m) is 10.5 - 2.7 - (x1 - 100) ahead of the spot; t_go = that / v
    x1 = 100.0 + 7.8 - 0.25 * v  # t_go = 0.25 s for axle 3, 0.25 + 2.7 / 15 = 0.43 s for axle 4
    caps = co.step(x1, v, torques, dt)
    assert caps[0] == caps[1] == math.inf  # the reporter and the axle ahead of it: no cap
    assert caps[3] == math.inf  # axle 4: beyond the lead time
    t_go = V.time_to_go(97.3, x1, 10.5, v)
    assert t_go == pytest.approx(0.25)
    assert caps[2] == pytest.approx(V.arrival_command(0.6 * 40_000.0, 40_000.0, t_go, 0.2, 80_000.0))
    # the target is latched when the warning starts: a lower T_N later does not lower it
    x1 += 0.1 * v
    caps = co.step(x1, v, [35_000.0, 43_000.0, 30_000.0, 45_000.0], dt)
    assert caps[2] == pytest.approx(V.arrival_command(24_000.0, 30_000.0, 0.15, 0.2, 80_000.0))
    # past the spot: the target for hold_m, then a cap rising at release_rate until it no longer binds
    x1 = 97.3 + 10.5 + 0.5
    assert co.step(x1, v, torques, dt)[2] == pytest.approx(24_000.0)
    x1 = 97.3 + 10.5 + 1.0
    caps = [co.step(x1 + k * v * dt, v, torques, dt)[2] for k in range(700)]
    assert caps[0] == pytest.approx(24_000.0 + 100.0)
    assert np.allclose(np.diff(caps[:500]), 100.0)
    assert caps[-1] == math.inf and co.warned[2] is None
    # braking/reverse travel: no caps
    assert V.AxleCoordinator(OFFSETS, cs, 80_000.0).step(0.0, -5.0, torques, dt) == [math.inf] * 4


def test_fast_cut_reverses_until_the_wheel_decelerates_then_hands_back_through_a_rising_cap():
    cut = V.FastCut(V.FastCutSettings(release_rate_1_s=0.5, release_rate_nm_s=200_000.0), 80_000.0)
    assert cut.step(0.1, 0.0, 0.1, 30_000.0, 1e-3) == math.inf  # no trip: free
    cut.trip()
    assert cut.step(0.4, 8.0, 0.05, 25_000.0, 1e-3) == -80_000.0
    assert cut.step(0.6, -0.4, 0.05, 10_000.0, 1e-3) == -80_000.0  # still not decelerating fast enough
    assert cut.step(0.6, -0.6, 0.05, 8_000.0, 1e-3) == 8_000.0  # released at the T_N reached
    assert cut.step(0.55, -5.0, 0.05, 5_000.0, 1e-3) == pytest.approx(8_200.0)
    assert cut.cuts == 1 and not cut.cutting
    brake = V.FastCut(V.FastCutSettings(), 80_000.0)  # braking: the same on magnitudes
    brake.trip()
    assert brake.step(-0.4, -8.0, -0.05, -25_000.0, 1e-3) == -80_000.0
    assert brake.step(-0.3, 3.0, -0.05, -9_000.0, 1e-3) == 9_000.0


def test_redistribution_hands_the_shortfall_to_the_axles_that_apply_their_demand():
    out = V.redistribute([40_000.0] * 4, [25_000.0, 40_000.0, 34_000.0, 40_000.0],
                         [True, False, True, False], 80_000.0)
    assert out == [40_000.0, 40_000.0 + 10_500.0, 40_000.0, 40_000.0 + 10_500.0]
    assert V.redistribute([-40_000.0] * 4, [-20_000.0, -40_000.0, -40_000.0, -40_000.0],
                          [True, False, False, False], 50_000.0) == [-40_000.0, -46_666.666666666664,
                                                                      -46_666.666666666664, -46_666.666666666664]
    assert V.redistribute([40_000.0] * 4, [0.0] * 4, [True] * 4, 80_000.0) == [40_000.0] * 4  # nobody free
    assert V.redistribute([75_000.0] * 2, [0.0, 75_000.0], [True, False], 80_000.0) == [75_000.0, 80_000.0]


def test_demand_window_with_a_cap_and_the_rule_reports_it():
    assert demand_window(40_000.0, 80_000.0, cap_nm=25_000.0) == (-80_000.0, 25_000.0)
    assert demand_window(40_000.0, 80_000.0, cap_nm=-1e9) == (-80_000.0, -80_000.0)  # a full reversal
    assert demand_window(-40_000.0, 80_000.0, braking=True, cap_nm=25_000.0) == (-25_000.0, 80_000.0)
    with pytest.raises(ValueError, match="cap_nm"):
        demand_window(1.0, 80_000.0, cap_nm=math.nan)
    law, rule = scripted(), DemandRule()
    law.raw = 60_000.0
    assert rule.step(law, 40_000.0, 16.5, 10.0, 0.0, 0.1, 1e-3, cap_nm=25_000.0) == 25_000.0
    assert rule.capped and law.command_window is None
    assert rule.step(law, 40_000.0, 16.5, 10.0, 0.0, 0.1, 1e-3) == 40_000.0 and not rule.capped


WET_EDGE = replace(F.SCENARIOS["wet_patch"], duration_s=1.7)  # axle 1 meets the patch at 1.31 s, axle 2 at 1.49 s


def test_the_coordinator_keeps_the_trailing_axle_at_the_wet_edge_and_the_leader_sits_at_its_bound():
    """At tau = 0.3 s the leading axle is lost whatever the control does (the bang-bang bound peaks
    above 0.5); axle 2, warned by axle 1's trip, cuts ahead of the edge and is not lost. Without
    the coordinator axle 2 is lost too."""
    plain, _ = F.run_four_axle(WET_EDGE)
    coord, _ = F.run_four_axle(WET_EDGE, vehicle=V.VehicleSettings(coordinator=V.CoordinatorSettings()))
    bound, _ = F.run_four_axle(WET_EDGE, bound_axles=(0,))
    peak = {k: np.max(np.abs(tr["slip"]), axis=0) for k, tr in (("plain", plain), ("coord", coord), ("bound", bound))}
    assert peak["plain"][1] > F.LOST_SLIP  # without the coordinator: axle 2 is lost
    assert peak["coord"][1] < 0.2  # with it: axle 2 stays near s_d
    assert peak["bound"][0] > F.LOST_SLIP  # the leader is beyond reach at this drive ...
    assert peak["bound"][0] <= peak["coord"][0] <= 1.05 * peak["bound"][0]  # ... and the law is at its bound
    cap = coord["cap_nm"][:, 1]
    warned = np.isfinite(cap)
    t = coord["t_s"]
    assert warned.any() and np.all(t[warned] > 1.3) and not np.isfinite(coord["cap_nm"][:, 0]).any()


def test_with_the_leading_axle_margin_no_axle_is_lost_at_the_wet_edge():
    """The leading axle on the rising side (s_d,1 = 0.62 s_d): its bound falls below 0.5 and the
    coordinated control keeps all four axles; with s_d,1 = s_d (the margin off) axle 1 is lost,
    without the coordinator axle 2."""
    margin, _ = F.run_four_axle(WET_EDGE, vehicle=F.VEHICLE_CONTROLS["coordinated+lead_margin"])
    peaks = np.max(np.abs(margin["slip"]), axis=0)
    assert np.all(peaks < F.LOST_SLIP), peaks
    off = replace(F.VEHICLE_CONTROLS["coordinated+lead_margin"], slip_scale=None)
    assert np.max(np.abs(F.run_four_axle(WET_EDGE, vehicle=off)[0]["slip"][:, 0])) > F.LOST_SLIP
    # the margin alone does not do it: without the coordinator axle 2 is lost
    alone = replace(F.VEHICLE_CONTROLS["coordinated+lead_margin"], coordinator=None)
    assert np.max(np.abs(F.run_four_axle(WET_EDGE, vehicle=alone)[0]["slip"][:, 1])) > F.LOST_SLIP


def test_part_demand_is_untouched_by_the_vehicle_control():
    sc = replace(F.SCENARIOS["part_demand"], duration_s=2.5)
    full = V.VehicleSettings(supervisor=F.VEHICLE_SUPERVISOR, fast_cut=V.FastCutSettings(),
                             coordinator=V.CoordinatorSettings(), redistribute=True)
    traces, rules = F.run_four_axle(sc, vehicle=full)
    cmd, dem = traces["torque_command_nm"], traces["demand_nm"]
    nz = dem > 0.0
    assert np.max(np.abs(cmd[nz] - dem[nz]) / dem[nz]) < 0.01
    assert not np.isfinite(traces["cap_nm"]).any() and not traces["limiting"].any()
    np.testing.assert_array_equal(traces["axle_demand_nm"], dem)


def _vehicle_run(slip_of_t, steps, settings):
    """Four scripted laws (their own command 60 kN m, above the demand) under VehicleController;
    axle 1's slip follows ``slip_of_t``, the others hold 0.1. Returns the controller and the caps."""
    laws = [scripted() for _ in range(4)]
    for law in laws:
        law.raw = 60_000.0
    ctrl = V.VehicleController(laws, OFFSETS, settings, wheel_radius_m=0.625)
    v, dt, caps = 15.0, 1e-3, []
    for k in range(steps):
        s1 = slip_of_t(k * dt)
        omegas = [v * (1.0 + s) / 0.625 for s in (s1, 0.1, 0.1, 0.1)]
        ctrl.step(omegas, v, [35_000.0] * 4, 40_000.0, 0.1, dt)
        caps.append(list(ctrl.caps))
    return ctrl, np.array(caps)


def test_a_trip_after_steady_running_warns_the_trailing_axles_and_a_trip_out_of_a_transient_does_not():
    cs = V.VehicleSettings(coordinator=V.CoordinatorSettings(steady_s=0.3))
    # steady at s_d for 0.5 s, then the wheel spins up at 10/s: a trip, reported as a rail spot
    edge = lambda t: 0.1 if t < 0.5 else 0.1 + 10.0 * (t - 0.5)  # noqa: E731
    ctrl, caps = _vehicle_run(edge, 560, cs)
    assert ctrl.trips[0] == 1 and ctrl.reports[0] == 1
    (spot, who), = ctrl.coordinator.spots
    assert who == 0 and 0.5 * 15.0 < spot < 0.56 * 15.0  # where axle 1 was when it tripped
    assert np.isfinite(caps[-1, 1]) and not np.isfinite(caps[:, 0]).any()  # axle 2 warned, axle 1 never
    # the same spin-up 0.1 s after a start far from s_d: a trip, but no news of the rail
    start = lambda t: 0.02 + 10.0 * max(0.0, t - 0.1)  # noqa: E731
    ctrl, caps = _vehicle_run(start, 200, cs)
    assert ctrl.trips[0] == 1 and ctrl.reports[0] == 0 and not np.isfinite(caps).any()


def test_the_fast_cut_keeps_the_leading_axle_at_part_demand_on_the_wet_edge():
    """At 200 kN (part demand) axle 1 runs below s_d with the law window-bound; at the wet edge the
    law alone reacts late and the axle is lost. The slip-rate cut reverses the torque within a few
    ms of the spin-up."""
    sc = replace(F.SCENARIOS["wet_patch_part"], duration_s=1.6)
    plain, _ = F.run_four_axle(sc)
    cut, _ = F.run_four_axle(sc, vehicle=F.VEHICLE_CONTROLS["supervisor+cut"])
    assert np.max(np.abs(plain["slip"][:, 0])) > F.LOST_SLIP
    assert np.max(np.abs(cut["slip"][:, 0])) < 0.35
    # before the edge (t < 1.3 s) the demand is applied as given: the cut never acted there
    early = cut["t_s"] < 1.3
    np.testing.assert_array_equal(cut["torque_command_nm"][early], plain["torque_command_nm"][early])


def test_braking_into_the_wet_patch_turns_the_leading_wheel_backwards_without_the_envelope_or_the_margin():
    """omega v >= 0 (1 + s >= 0): without the braking safety's envelope the plain laws let axle 1
    lock and reverse at the wet edge in braking (even the bang-bang bound does); with the braking
    margin s_d,1 = 0.5 s_d, or with the envelope (on in config/four_axle/controller.yaml), no wheel
    turns backwards; the margin also keeps every axle (the envelope alone lets axle 1 slide to
    slip -0.58)."""
    sc = replace(F.SCENARIOS["braking_wet_patch"], duration_s=2.0)
    off = {**F.controller_values(), "limits.brake_envelope": False}
    plain, _ = F.run_four_axle(sc, off)
    margin, _ = F.run_four_axle(sc, off, vehicle=F.VEHICLE_CONTROLS["coordinated+lead_margin"])
    shipped, _ = F.run_four_axle(sc)
    assert np.min(1.0 + plain["slip"][:, 0]) < 0.0
    assert np.min(1.0 + margin["slip"]) > 0.5
    assert np.all(np.max(np.abs(margin["slip"]), axis=0) < F.LOST_SLIP)
    assert np.min(1.0 + shipped["slip"]) > 0.4



@pytest.mark.parametrize("extra", [{"estimator.type": "kalman"}, {"supervisor.enabled": True},
                                   {"s_d_mode": "peak_seeking"}])
def test_the_four_axle_runner_refuses_the_stages_it_does_not_run(extra):
    """run_four_axle hands each law the readings and s_d itself: a controller file asking for the Kalman
    stage, the per-joint re-adhesion supervisor or the peak seeker (which the node's cores run) was run
    without them, silently; it is refused, naming the value."""
    sc = replace(F.SCENARIOS["dry_full"], duration_s=0.01)
    with pytest.raises(ValueError, match=next(iter(extra))):
        F.run_four_axle(sc, {**F.controller_values(), **extra})
    assert F.run_four_axle(sc, F.controller_values())[0]["t_s"].size == 10
