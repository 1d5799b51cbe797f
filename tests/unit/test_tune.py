# SPDX-License-Identifier: Apache-2.0
"""The tuning command's cost and file writing (railslip_sim.tools.tune)."""

from __future__ import annotations

import shutil

import pytest

from railslip_control.paths import config_dir
from railslip_control.runtime.parameters import load_params_file
from railslip_sim.tools.tune import Target, cost, evaluate, parse_grid, write_file

TARGETS = (Target("clean", rms=0.001, util_min=0.99), Target("noisy", rms=0.002, sat=0.02, tv_ratio=3.0, weight=2.0))


def result(rms, util=0.999, sat=0.0, tv=1.0, lost=0.0):
    return {"rms": rms, "max": rms, "util": util, "sat": sat, "tv": tv, "lost": lost}


def test_cost_at_the_bounds_is_a_tenth_per_bound():
    at = {"clean": result(0.001, util=0.99), "noisy": result(0.002, sat=0.02 - 1e-4, tv=3.0)}
    # clean: rms 0.1 + util 0.1; noisy (weight 2): rms 0.1 + sat 0.1 + tv 0.1
    assert cost(at, TARGETS) == pytest.approx(0.2 + 2 * 0.3)


def test_missing_a_bound_costs_ten_times_the_excess_and_a_lost_run_100():
    base = {"clean": result(0.001, util=0.99), "noisy": result(0.002, sat=0.02 - 1e-4, tv=3.0)}
    worse = {**base, "noisy": result(0.004, sat=0.02 - 1e-4, tv=3.0)}  # rms twice its bound
    assert cost(worse, TARGETS) - cost(base, TARGETS) == pytest.approx(2 * (10.0 * 1.0 + 0.1))
    lost = {**base, "clean": result(0.001, util=0.99, lost=1.0)}
    assert cost(lost, TARGETS) - cost(base, TARGETS) == pytest.approx(100.0)


def test_grid_parsing_keeps_numbers_and_names():
    assert parse_grid(["gains.k=100,200", "estimator.type=none,kalman"]) == {
        "gains.k": [100.0, 200.0], "estimator.type": ["none", "kalman"]}


def test_written_file_loads_with_the_chosen_values_and_keeps_the_rest(tmp_path):
    path = tmp_path / "ep07_theorem3.yaml"
    shutil.copy(config_dir() / "ep07_theorem3.yaml", path)
    before = load_params_file(path)
    write_file(path, {"gains.k": 123.0, "estimator.type": "kalman"}, "# tuned by test\n#   cmd")
    after = load_params_file(path)
    assert after["gains.k"] == 123.0 and after["estimator.type"] == "kalman"
    assert {k: v for k, v in after.items() if k not in ("gains.k", "estimator.type")} == {
        k: v for k, v in before.items() if k not in ("gains.k", "estimator.type")}
    assert "# tuned by test" in path.read_text()


def test_a_hard_bound_costs_a_hundred_times_a_soft_one():
    soft = (Target("clean", rms=0.001),)
    hard = (Target("clean", rms=0.001, hard=True),)
    res = {"clean": result(0.002)}
    assert cost(res, soft) == pytest.approx(10.0 + 0.2) and cost(res, hard) == pytest.approx(1000.0 + 0.2)


@pytest.mark.parametrize("law", ["theorem3_cfb", "theorem3"])
def test_a_candidate_is_scored_on_the_closed_loop_the_suite_runs(law):
    """evaluate() runs the candidate's whole pipeline as the suite and the sweep do (run_configured): the same
    RMS, max, utilisation and torque variation. theorem3_cfb's file enables the re-adhesion supervisor with its
    peak-seeking hand-back; tune once ran without it (its utilisation on this drop 0.92 instead of 0.94)."""
    from railslip_sim.evaluation.suite import run_configured
    from railslip_sim.scenarios.loader import build_scenario, load_scenario
    from railslip_sim.tools.tune import evaluate

    overrides = {"duration_s": 1.5, "plant.rail_change_t_s": (0.7,)}
    got = evaluate(law, {}, "ep07_dry_to_wet.yaml", scenario_overrides=overrides)
    cfg = load_scenario(config_dir() / "ep07_dry_to_wet.yaml")
    want = run_configured(law, load_params_file(config_dir() / f"ep07_{law}.yaml"),
                          build_scenario({**cfg.values, **overrides}), "ep07_dry_to_wet")
    assert (got["rms"], got["max"], got["util"], got["tv"]) == (
        want.rms_slip_error, want.max_slip_error, want.adhesion_utilisation, want.torque_total_variation_nm)


def test_a_candidate_with_the_drivers_demand_is_refused_not_scored_as_the_law_alone():
    """The offline loop runs the law alone (runner.check_offline_values): a grid over demand.torque_nm
    would give every candidate the same cost."""
    with pytest.raises(ValueError, match="demand.enabled"):
        evaluate("theorem3", {"demand.enabled": True, "demand.torque_nm": 20_000.0}, "ep07_sec3.yaml")


@pytest.mark.parametrize(("args", "message"), [
    (["--law", "nosuch"], "cannot read parameter file"),
    (["--law", "theorem3", "--base", "/nonexistent/base.yaml"], "cannot read parameter file /nonexistent/base.yaml"),
    (["--law", "theorem3", "--grid", "gains.nosuch=1,2"], "unknown parameter 'gains.nosuch'"),
    (["--law", "theorem3", "--set", "estimator.nosuch=1"], "unknown parameter 'estimator.nosuch'"),
    (["--law", "theorem3", "--scenarios", "white_v_9"], "--scenarios white_v_9: not among the targets"),
    (["--law", "theorem3", "--write", "/nonexistent/out.yaml"], "--write /nonexistent/out.yaml: no such parameter file"),
])
def test_a_setup_wrong_for_every_candidate_is_one_error_before_any_run(args, message, capsys, monkeypatch):
    """Before: a missing --base or law file, a misspelt parameter name or scenario stem made every
    candidate fail inside the pool, each scored as a lost run (cost ~1e6), and tune printed a
    'chosen' result and exited 0 (with --write it would have written it); a --write file that does
    not exist raised FileNotFoundError after the whole search."""
    from railslip_sim.tools import tune

    monkeypatch.setattr(tune, "process_pool", lambda jobs: pytest.fail("a run was started"))
    assert tune.main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and message in err[0], err


def test_tune_refuses_jobs_below_one(capsys):
    from railslip_sim.tools import tune

    with pytest.raises(SystemExit) as stop:
        tune.main(["--law", "theorem3", "--jobs", "0"])
    assert stop.value.code == 2 and "--jobs must be >= 1, got 0" in capsys.readouterr().err
