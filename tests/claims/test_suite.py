# SPDX-License-Identifier: Apache-2.0
"""Baselines and the scenario suite: the paper's central claim, verdicts from stated thresholds,
metrics from the plant's truth, determinism."""

import dataclasses
import json
import math

import numpy as np
import pytest
from cases import CONFIG
from cases import run_case as run_law

from railslip_sim.evaluation.suite import (
    LOST_SLIP,
    STABLE_BAND,
    ideal_stopping_distance,
    markdown,
    run_case,
    run_suite,
    verdict,
)
from railslip_sim.plants.ep07_bogie import EP07BogieParams
from railslip_sim.plants.lookup_table import OddLookupTable

G = 9.80665


def test_pi_loses_the_slip_on_the_falling_slope_where_theorem3_holds_it():
    """Sec. 1 and 4 of the paper: linear controllers lose stability on the falling side of the
    adhesion curve; the adaptive control holds s_d = 0.1 there (plant peak at 0.096)."""
    pi = run_case("pi_slip", CONFIG / "ep07_sec3.yaml")
    adaptive = run_case("theorem3", CONFIG / "ep07_sec3.yaml")
    assert pi.verdict in ("lost", "limit cycle") and adaptive.verdict == "stable"
    assert pi.adhesion_utilisation < 0.9 < 0.99 < adaptive.adhesion_utilisation


def test_the_same_pi_is_stable_on_the_rising_slope():
    """...so the PI is a working baseline, not a broken one: s_d = 0.06 (rising side) it holds."""
    assert run_case("pi_slip", CONFIG / "suite" / "rising_slope.yaml").verdict == "stable"


def test_sliding_mode_chatters_and_readhesion_cycles():
    smc = run_case("sliding_mode", CONFIG / "ep07_sec3.yaml")
    adaptive = run_case("theorem3", CONFIG / "ep07_sec3.yaml")
    assert smc.torque_total_variation_nm > 5 * adaptive.torque_total_variation_nm
    readhesion = run_case("readhesion", CONFIG / "ep07_sec3.yaml")
    assert readhesion.verdict == "limit cycle" and readhesion.adhesion_utilisation < 0.9


def test_verdicts_follow_the_stated_thresholds():
    t = np.arange(0.0, 2.0, 1e-3)
    s_d = np.full_like(t, 0.1)
    base = {"t_s": t, "s_d": s_d}
    assert verdict({**base, "slip": s_d + 0.99 * STABLE_BAND}) == "stable"
    assert verdict({**base, "slip": s_d + 1.01 * STABLE_BAND}) == "limit cycle"
    lost = s_d.copy()
    lost[1500] = LOST_SLIP + 0.01
    assert verdict({**base, "slip": lost}) == "lost"
    early = s_d.copy()
    early[100] = 5.0  # inside the first 0.5 s: the transient does not count
    assert verdict({**base, "slip": early}) == "stable"


def test_ideal_stopping_distance_closed_form():
    """Constant mu_max, constant N, no resistance: d = (v0^2 - v1^2) / (2 mu g)."""
    zero = OddLookupTable(dx=1.0, values=(0.0, 0.0))
    params = EP07BogieParams(normal_force_oscillation=0.0, resistance=zero)
    d = ideal_stopping_distance(params, 25.0, 3.0, dt=1e-4)
    assert d == pytest.approx((25.0**2 - 3.0**2) / (2 * 0.34 * G), rel=1e-3)


def test_braking_reports_the_stopping_distance_extension():
    adaptive = run_case("theorem1", CONFIG / "suite" / "braking_low_adhesion.yaml")
    assert adaptive.verdict == "stable"
    assert 0.0 <= adaptive.stopping_extension <= 0.02  # within 2 % of the ideal brake
    pi = run_case("pi_slip", CONFIG / "suite" / "braking_low_adhesion.yaml")
    assert pi.stopping_extension > adaptive.stopping_extension  # or infinite: it never stops


def test_the_torque_reduction_baseline_brakes_and_never_drives():
    """Re-adhesion by torque reduction reduces the braking torque towards 0, never past it: after
    the braking safety's counter-torque has released a locking wheel the baseline restarts from
    0 N m (it used to restore from the counter-torque, +80 kN m of traction while braking: the wheel
    spun to slip +71 and the train had not stopped after 25 s)."""
    traces, metrics, _ = run_law("readhesion", "suite/braking_low_adhesion.yaml")
    assert np.nanmax(traces["slip"]) < 0.01  # never driven forward
    assert traces["velocity_m_s"][-1] < 3.01 and traces["t_s"][-1] < 24.0  # stopped (at 19.9 s)


def test_metrics_come_from_the_plants_truth_not_the_measurement():
    """With 1 % velocity noise the measured slip is off by ~0.1; the suite's errors are the true
    slip's, which stays within ~0.03 of s_d."""
    traces, metrics, ctrl = run_law("theorem2", "suite/velocity_noise.yaml")  # noqa: F841
    assert metrics.max_slip_error < 0.05
    r = run_case("theorem2", CONFIG / "suite" / "velocity_noise.yaml")
    assert r.max_slip_error == pytest.approx(metrics.max_slip_error)


def test_suite_is_deterministic_and_reports_a_table():
    scen = [CONFIG / "suite" / "velocity_noise.yaml", CONFIG / "ep07_sec3.yaml"]
    a = run_suite(("theorem6", "sliding_mode"), scen, jobs=2)
    b = run_suite(("theorem6", "sliding_mode"), scen, jobs=2)
    def key(results):  # NaN != NaN, so compare the JSON texts
        return [json.dumps(dataclasses.asdict(dataclasses.replace(r, wall_s=0.0))) for r in results]

    assert key(a) == key(b)
    assert [(r.scenario, r.law) for r in a] == [("velocity_noise", "theorem6"), ("velocity_noise", "sliding_mode"),
                                                 ("ep07_sec3", "theorem6"), ("ep07_sec3", "sliding_mode")]
    table = markdown(a)
    assert table.count("\n") == 5 and "| ep07_sec3 | theorem6 | stable |" in table
    assert all(math.isnan(r.stopping_extension) for r in a)  # no braking scenario here


def test_velocity_prefilter_halves_the_slip_error_under_noise():
    """1 % white velocity noise: a 20 Hz low-pass on v (gains.velocity_filter_hz) at least halves
    the true slip error of Theorems 3 and 6 fed the raw readings (estimator.type none; the shipped
    configs filter with the Kalman filter instead, tests/claims/test_noise.py), and costs at most
    0.002 on the clean Sec. 3 run."""
    raw_readings = {"estimator.type": "none"}
    for law in ("theorem3", "theorem6"):
        _, raw, _ = run_law(law, "suite/velocity_noise.yaml", controller=raw_readings)
        _, filtered, _ = run_law(law, "suite/velocity_noise.yaml",
                                 controller={**raw_readings, "gains.velocity_filter_hz": 20.0})
        assert filtered.rms_slip_error <= 0.5 * raw.rms_slip_error
        _, clean, _ = run_law(law, controller={"gains.velocity_filter_hz": 20.0})
        assert clean.rms_slip_error <= 0.002 and clean.adhesion_utilisation >= 0.99
