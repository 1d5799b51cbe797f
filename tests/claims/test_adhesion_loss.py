# SPDX-License-Identifier: Apache-2.0
"""Adhesion loss and recovery (issue 14), closed loop on the EP07 plant, true slip. The suite
(``config/adhesion_loss``) reports the figures; these tests assert looser bounds against the
paper-exact law on the same scenario."""

import dataclasses

import numpy as np
import pytest
from cases import CONFIG

from railslip_control.runtime.parameters import load_params_file, make_estimator, make_law, make_supervisor
from railslip_sim.evaluation.adhesion_loss import drop_figures, reverse_rotation, settling_time
from railslip_sim.scenarios.loader import load_scenario
from railslip_sim.scenarios.runner import run_closed_loop

LOSS = CONFIG / "adhesion_loss"


def _run(law: str, scenario, overrides=None, **run):
    values = {**load_params_file(CONFIG / f"ep07_{law}.yaml"), **(overrides or {})}
    cfg = load_scenario(scenario)
    cfg = dataclasses.replace(cfg, scenario=dataclasses.replace(cfg.scenario, **run))
    supervisor = make_supervisor(values)
    traces = run_closed_loop(cfg.make_plant(), make_law(values), cfg.scenario, estimator=make_estimator(values),
                             supervisor=supervisor)
    return traces, supervisor


def test_after_a_drop_the_saturation_aware_law_with_the_supervisor_leaves_the_relay_cycle():
    """mu_max 0.34 -> 0.12 with s_max 0.096 -> 0.06 at 2.5 s: the paper's Theorem 3 saturates
    through the whole second and does not settle in it; theorem3_cfb + supervisor (glide and
    peak-seeking hand-back) settles on its reference within 0.4 s, saturates <= 40 % of the second
    and uses >= 70 % of the adhesion in it (before the glide and the hand-back: 41.7 % and 53.9 %),
    and over the run 95.8 %, above the exact-model oracle (95.1 %): on the return to the dry rail
    at 3.5 s the supervisor's rail_return_margin ramps the reference back to s_d at once instead
    of letting the seeker climb from the wet peak (94.8 % without it), and the landing prediction
    (supervisor.landing_lag_s) releases the cut so that the wheel lands with more torque (95.6 %
    and 71.1 % of the drop second without it)."""
    paper, _ = _run("theorem3", LOSS / "drop_012_moved.yaml")
    aware, supervisor = _run("theorem3_cfb", LOSS / "drop_012_moved.yaml")
    p = drop_figures(paper, 2.5, 80_000.0)
    a = drop_figures(aware, 2.5, 80_000.0)
    assert p.saturated_drop_second > 0.9 and a.saturated_drop_second <= 0.4
    assert a.utilisation_drop_second >= 0.7 > p.utilisation_drop_second
    assert settling_time(aware, 2.5, reference="reference_slip") < 0.4
    assert settling_time(paper, 2.5) > 0.9
    assert supervisor.trips >= 1 and a.utilisation_run >= 0.958 > p.utilisation_run
    assert a.utilisation_drop_second >= 0.725
    assert np.min(aware["slip"][aware["t_s"] > 2.5]) > -0.05  # no overshoot into braking slip


def test_the_landing_prediction_lifts_the_run_on_the_kept_drop():
    """mu_max 0.34 -> 0.20 (s_max kept) at 2.5 s, dry at 3.5 s, both without the peak estimate (next
    test): with the landing prediction the glide releases the cut only once a full torque from now
    would end the wheel's fall near the recovery reference, the wheel no longer crashes through the
    peak to a slip near 0 with its torque still near the bottom, and the run uses >= 96 % of the
    adhesion (the target; 96.1 %), the drop second >= 78 % (78.6 %), saturated <= 30 % (28.8 %).
    Without it (landing_lag_s 0, the former glide at the slip's turn): 95.8 %, 76.1 %, 31.0 %."""
    off = {"supervisor.peak_estimate_fraction": 0.0}
    aware, _ = _run("theorem3_cfb", LOSS / "drop_020_kept.yaml", off)
    before, _ = _run("theorem3_cfb", LOSS / "drop_020_kept.yaml", {**off, "supervisor.landing_lag_s": 0.0})
    a = drop_figures(aware, 2.5, 80_000.0)
    b = drop_figures(before, 2.5, 80_000.0)
    assert a.utilisation_run >= 0.96 > b.utilisation_run
    assert a.utilisation_drop_second >= 0.78 > b.utilisation_drop_second
    assert a.saturated_drop_second <= 0.3 < b.saturated_drop_second


def test_the_peak_estimate_lifts_the_kept_012_drop_to_the_target_and_leaves_the_moved_drops():
    """mu_max 0.34 -> 0.12 with s_max kept (0.096) at 2.5 s, dry at 3.5 s: the hand-back seeker sat at
    the recovery reference 0.055 for ~0.3 s (its slope estimate does not leave it sooner), using 86 %
    of the wet rail; with supervisor.peak_estimate_fraction 0.85 (shipped) it first climbs to 0.85 x
    the two-point s_max estimate (0.108 here, from the fall's and the hold's forces; the normal
    force's oscillation puts it 11 % high), so the run reaches >= 96 % (the target; 96.25 %, before
    95.89 %) and the drop second >= 77 % (77.2 %, before 73.3 %), saturated <= 40 % (31.0 %), settled
    on the reference within 0.6 s; on the kept 0.20 drop the run 96.1 -> 96.5 %, the drop second
    78.6 -> 81.3 %. On the moved 0.20 drop (s_max 0.06) the estimate (0.068) is not clearly above
    the reference: the run is the same to the bit."""
    kept20 = drop_figures(_run("theorem3_cfb", LOSS / "drop_020_kept.yaml")[0], 2.5, 80_000.0)
    assert kept20.utilisation_run >= 0.964 and kept20.utilisation_drop_second >= 0.81
    assert kept20.saturated_drop_second <= 0.3
    kept, sup = _run("theorem3_cfb", LOSS / "drop_012_kept.yaml")
    before, _ = _run("theorem3_cfb", LOSS / "drop_012_kept.yaml", {"supervisor.peak_estimate_fraction": 0.0})
    a = drop_figures(kept, 2.5, 80_000.0)
    b = drop_figures(before, 2.5, 80_000.0)
    assert sup.settings.peak_estimate_fraction == 0.85 and 0.096 < sup.peak_estimate() < 0.12
    assert a.utilisation_run >= 0.96 > b.utilisation_run
    assert a.utilisation_drop_second >= 0.77 > b.utilisation_drop_second
    assert a.saturated_drop_second <= 0.4 and settling_time(kept, 2.5, reference="reference_slip") < 0.6
    moved, _ = _run("theorem3_cfb", LOSS / "drop_020_moved.yaml")
    moved_before, _ = _run("theorem3_cfb", LOSS / "drop_020_moved.yaml", {"supervisor.peak_estimate_fraction": 0.0})
    assert all(np.array_equal(moved[k], moved_before[k], equal_nan=True) for k in moved)


@pytest.mark.parametrize("law", ["theorem3_cfb", "theorem6_cfb"])
def test_the_saturation_aware_law_keeps_the_sec3_run(law):
    """RMS <= 0.0005 and >= 99.9 % utilisation, no trip (theorem6_cfb with Gamma(c_mu) 0.2: 0.00053)."""
    traces, supervisor = _run(law, CONFIG / "ep07_sec3.yaml")
    after = traces["t_s"] >= 0.5
    e = traces["slip"][after] - traces["s_d"][after]
    assert np.sqrt(np.mean(e * e)) <= 0.0005
    used = np.sum(traces["adhesion_force_n"][after]) / np.sum(traces["available_force_n"][after])
    assert used >= 0.999 and supervisor.trips == 0


@pytest.mark.parametrize("law", ["theorem3", "pi_slip"])
def test_braking_to_a_stop_never_turns_the_wheel_backwards(law):
    """Braking to below v_min on mu_max 0.08 (from 12 m/s here; the suite runs from 30 m/s):
    omega v >= 0 at every instant. Before the template's braking safety the wheel locked below
    1.2-1.5 m/s and was then driven backwards (slip < -1), with every law."""
    traces, _ = _run(law, LOSS / "braking_to_stop.yaml", v0_m_s=12.0)
    assert traces["velocity_m_s"][-1] < 1.0
    assert reverse_rotation(traces) >= 0.0
    if law == "theorem3":  # and no lock above the handover speed
        assert traces["slip"][traces["velocity_m_s"] > 2.5].min() > -0.5


def test_the_supervisor_does_not_trip_on_noise():
    for name in ("white_v_1", "band50_w_1"):
        traces, supervisor = _run("theorem3_cfb", CONFIG / "suite" / "noise" / f"{name}.yaml")
        assert supervisor.trips == 0, name
        assert np.nanmax(traces["supervisor_state"]) == 1.0


def test_the_bang_bang_bound_is_below_every_law_and_the_fast_drive_configs_are_drive_matched():
    """The bound row (cut at -T_max from the first period on the new rail, same lag) has the lowest
    peak slip; on the tau = 0.05 s drive the drive-matched theorem3_cfb comes within 1.1 x of it
    (1.09: it cuts at -T_max from the first sample whose slip shows the drop, one period after the
    bound; with filter_rate_margin 0.7 it was 1.11). The fast-drive configs differ from the shipped
    ones only in tau_0 = 0.033 s and, for the _cfb laws, filter_rate_margin 1.0 and the glide 60/s."""
    from railslip_sim.evaluation.adhesion_loss import peak_slip, run_row

    bound, _ = run_row("bang_bang_bound", LOSS / "drop_020_kept.yaml", CONFIG)
    law, _ = run_row("theorem3_cfb", LOSS / "drop_020_kept.yaml", CONFIG)
    assert 0.7 < peak_slip(bound, 2.5) < peak_slip(law, 2.5) < 1.1 * peak_slip(bound, 2.5)
    bound, _ = run_row("bang_bang_bound", LOSS / "drop_020_kept_fast_drive.yaml", CONFIG)
    law, _ = run_row("theorem3_cfb", LOSS / "drop_020_kept_fast_drive.yaml", CONFIG)
    assert peak_slip(bound, 2.5) < peak_slip(law, 2.5) <= 1.1 * peak_slip(bound, 2.5)
    assert settling_time(law, 2.5, reference="reference_slip") <= 0.15
    # the acausal bound cuts in the period the rail changes; the causal one a period later, in the
    # first sample whose measurement shows it, the earliest any controller can: the law is at it
    # (0.1984 vs 0.1982: 1.124 x the bound, 1.001 x the causal bound)
    moved_20, _ = run_row("theorem3_cfb", LOSS / "drop_020_moved_fast_drive.yaml", CONFIG)
    causal, _ = run_row("causal_bang_bang_bound", LOSS / "drop_020_moved_fast_drive.yaml", CONFIG)
    assert peak_slip(causal, 2.5) <= peak_slip(moved_20, 2.5) <= 1.005 * peak_slip(causal, 2.5)
    moved, _ = run_row("theorem3_cfb", LOSS / "drop_012_moved_fast_drive.yaml", CONFIG)  # trips: glide 60/s
    assert settling_time(moved, 2.5, reference="reference_slip") <= 0.15  # glide 10/s: 0.26 s
    assert drop_figures(moved, 2.5, 80_000.0).utilisation_drop_second >= 0.95
    for name in ("theorem3", "theorem6", "theorem3_cfb", "theorem6_cfb"):
        fast = load_params_file(CONFIG / "fast_drive" / f"ep07_{name}.yaml")
        slow = load_params_file(CONFIG / f"ep07_{name}.yaml")
        assert fast["gains.tau0_s"] == 0.033
        drive_matched = {"gains.tau0_s", "gains.filter_rate_margin", "supervisor.glide_rate_1_s",
                         "supervisor.landing_lag_s", "limits.drive_lag_s"} if (
            name.endswith("_cfb")) else {"gains.tau0_s", "limits.drive_lag_s"}
        assert fast["limits.drive_lag_s"] == 0.05  # the braking safety's look-ahead (docs/parameters.md)
        assert {k for k in fast if fast[k] != slow[k]} == drive_matched


def test_peak_seeking_finds_the_moved_peak_within_two_seconds():
    """The rail drops to mu_max 0.20 with s_max 0.06 at 1.5 s and stays: back at fixed s_d = 0.1 (the
    supervisor's ramp hand-back) the wheel is past the new peak (88 % of the maximum); with the
    peak-seeking hand-back of the shipped config, and with s_d_mode peak_seeking, >= 99.5 % of it
    from 2 s after the drop on (target 98 %)."""
    from railslip_sim.evaluation.adhesion_loss import run_row, window_utilisation

    fixed, _ = _run("theorem3_cfb", LOSS / "peak_moves.yaml", {"supervisor.hand_back": "ramp"})
    hand_back, _ = run_row("theorem3_cfb", LOSS / "peak_moves.yaml", CONFIG)
    seeking, _ = run_row("theorem3_cfb+peak_seeking", LOSS / "peak_moves.yaml", CONFIG)
    assert window_utilisation(fixed, 3.5) < 0.9
    assert window_utilisation(hand_back, 3.5) >= 0.995
    assert window_utilisation(seeking, 3.5) >= 0.995
    assert window_utilisation(seeking, 0.5, 1.5) >= 0.998  # on the dry rail before the drop


def test_peak_seeking_keeps_the_moving_maximum_of_the_polach_type_curve():
    """Accelerating 5 -> 21 m/s on the Polach-type curve (polach_speed: its peak slip moves from
    0.104 to 0.085): peak seeking uses >= 99.5 % of the moving maximum, more than fixed s_d = 0.1.
    With the former 4 Hz dither (the 2 Hz normal-force oscillation leaked into the slope estimate)
    it used 99.1 %."""
    from railslip_sim.evaluation.adhesion_loss import run_row, window_utilisation

    fixed, _ = run_row("theorem3_cfb", LOSS / "polach_speed.yaml", CONFIG)
    seeking, cfg = run_row("theorem3_cfb+peak_seeking", LOSS / "polach_speed.yaml", CONFIG)
    assert cfg.plant.speed_dependence == "polach_type"
    assert window_utilisation(seeking, 0.5) >= 0.995 > window_utilisation(fixed, 0.5)
    assert window_utilisation(seeking, 2.0) >= 0.995


def test_the_exact_model_oracle_row_is_the_reference_for_the_drop():
    """The non-realisable oracle (told the plant's state, rail and N(t); feedback-linearising, within
    the drive's limits) tracks the true peak: after the drop 0.34 -> 0.12 with s_max -> 0.06 it
    settles on it within 0.4 s, saturates < 25 % of the drop second and uses more of the adhesion
    in it than the realisable law with the glide at the slip's turn (landing_lag_s 0: 71.1 % vs the
    oracle's 73.3 %; with the landing prediction the law is at 73.2 %, docs/adhesion_loss.md)."""
    from railslip_sim.evaluation.adhesion_loss import run_row, saturated_fraction, window_utilisation

    oracle, _ = run_row("exact_model_oracle", LOSS / "drop_012_moved.yaml", CONFIG)
    law, _ = _run("theorem3_cfb", LOSS / "drop_012_moved.yaml", {"supervisor.landing_lag_s": 0.0})
    after = oracle["t_s"] >= 3.0
    assert np.allclose(oracle["reference_slip"][(oracle["t_s"] > 2.6) & (oracle["t_s"] < 3.4)], 0.06)
    assert settling_time(oracle, 2.5, reference="reference_slip") < 0.4
    assert saturated_fraction(oracle, 80_000.0, 2.5, 3.5) < 0.25
    assert window_utilisation(oracle, 2.5, 3.5) > window_utilisation(law, 2.5, 3.5) + 0.015
    assert np.all(np.isfinite(oracle["torque_command_nm"][after]))


def test_after_a_low_adhesion_patch_the_supervisor_is_back_before_the_rail_returns():
    """mu_max 0.15 with s_max 0.06 from 2.0 to 2.6 s: theorem3_cfb with the shipped supervisor
    (recovery_fraction 0.55, rail_return_margin 0.02, landing_lag_s 0.3) settles on its reference
    within 0.45 s and uses >= 74.5 % of the adhesion in the patch second (74.8 %; without the landing
    prediction 74.2 %; with recovery_fraction 0.5 it was still holding when the patch ended: 0.64 s,
    65.5 %), over the run >= 95.9 %, above the exact-model oracle (95.9 % vs 95.5 %; 95.8 % without
    the landing prediction), and saturates <= 52 % of the patch second (51.4 %; 59.3 % without)."""
    from railslip_sim.evaluation.adhesion_loss import run_row, saturated_fraction, window_utilisation

    law, _ = run_row("theorem3_cfb", LOSS / "patch_return.yaml", CONFIG)
    assert settling_time(law, 2.0, reference="reference_slip") <= 0.45
    assert window_utilisation(law, 2.0, 3.0) >= 0.745 and window_utilisation(law, 0.5) >= 0.959
    assert saturated_fraction(law, 80_000.0, 2.0, 3.0) <= 0.52
