# SPDX-License-Identifier: Apache-2.0
"""Sweep files: expansion into cases, seeding per sample, and errors that name what is wrong."""

from __future__ import annotations

import math

import pytest
import yaml
from cases import CONFIG
from hypothesis import given, settings
from hypothesis import strategies as st

from railslip_sim.evaluation.sweep import SweepError, configure, load_sweep


def write(tmp_path, spec, name="s.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump({"sweep": spec}))
    return path


def test_grid_times_samples_times_laws_in_order(tmp_path):
    sweep = load_sweep(write(tmp_path, {
        "laws": ["theorem3", "pi_slip"],
        "grid": {"gains.k": [200.0, 400.0], "plant.adhesion.mu_max": [0.3, 0.34, 0.4]},
        "monte_carlo": {"samples": 2, "seed": 1, "draw": {"plant.torque_lag_s": {"uniform": [0.2, 0.4]}}}}))
    assert len(sweep.cases) == 2 * 3 * 2 * 2
    assert [c.case for c in sweep.cases] == list(range(24))
    assert [c.law for c in sweep.cases[:4]] == ["theorem3", "pi_slip", "theorem3", "pi_slip"]
    first = sweep.cases[0].params()
    assert first["gains.k"] == 200.0 and first["plant.adhesion.mu_max"] == 0.3
    # each law sees the same draw (paired); the two samples differ
    assert sweep.cases[0].params() == sweep.cases[1].params()
    assert sweep.cases[0].params()["plant.torque_lag_s"] != sweep.cases[2].params()["plant.torque_lag_s"]
    assert sweep.swept == ("gains.k", "plant.adhesion.mu_max", "plant.torque_lag_s")
    assert sweep.cases[0].controller_file == str(CONFIG / "ep07_theorem3.yaml")


def test_a_sample_does_not_depend_on_how_many_samples_there_are(tmp_path):
    def draws(samples):
        sweep = load_sweep(write(tmp_path, {"laws": ["theorem3"], "monte_carlo": {
            "samples": samples, "seed": 7, "draw": {"plant.mass_kg": {"normal": [20000.0, 1000.0]},
                                                     "seed": {"integers": [0, 1000]}}}}))
        return [c.params() for c in sweep.cases]

    assert draws(10)[:3] == draws(3)
    assert draws(3) == draws(3)


@settings(max_examples=30, deadline=None)
@given(lo=st.floats(0.1, 0.3), width=st.floats(0.0, 0.2), seed=st.integers(0, 2**31))
def test_uniform_draws_stay_in_their_interval(tmp_path_factory, lo, width, seed):
    tmp = tmp_path_factory.mktemp("mc")
    sweep = load_sweep(write(tmp, {"laws": ["theorem3"], "monte_carlo": {
        "samples": 5, "seed": seed, "draw": {"plant.torque_lag_s": {"uniform": [lo, lo + width]}}}}))
    for case in sweep.cases:
        assert lo <= case.params()["plant.torque_lag_s"] <= lo + width


def test_values_go_to_the_controller_or_the_scenario(tmp_path):
    sweep = load_sweep(write(tmp_path, {"laws": ["theorem3"], "set": {"duration_s": 0.7, "control_period_s": 0.002},
                                        "grid": {"gains.k": [123.0], "gains.gamma": [[10.0, 1.0, 1.0]]}}))
    values, cfg = configure(sweep.cases[0])
    assert values["gains.k"] == 123.0 and values["gains.gamma"] == (10.0, 1.0, 1.0)
    assert values["control_period_s"] == 0.002 and cfg.scenario.control_period_s == 0.002  # both
    assert cfg.scenario.duration_s == 0.7


@pytest.mark.parametrize("spec, message", [
    ({"laws": ["theorem3"], "grid": {"gains.kk": [1.0]}}, "'gains.kk' is neither"),
    ({"laws": ["theorem9"]}, "unknown law"),
    ({"laws": []}, "non-empty list"),
    ({"laws": ["theorem3"], "grid": {"gains.k": []}}, "non-empty lists"),
    ({"laws": ["theorem3"], "scenario": "nope.yaml"}, "no file 'nope.yaml'"),
    ({"laws": ["theorem3"], "monte_carlo": {"samples": 2, "draw": {"gains.k": {"gauss": [1, 2]}}}}, "want one of"),
    ({"laws": ["theorem3"], "set": {"gains.k": 1.0}, "grid": {"gains.k": [2.0]}}, "more than once"),
    ({"laws": ["theorem3"], "metrics": ["speed"]}, "unknown metric"),
    ({"laws": ["theorem3"], "lawz": []}, "unknown key"),
])
def test_bad_sweep_files_are_refused_with_the_reason(tmp_path, spec, message):
    with pytest.raises(SweepError, match=message):
        load_sweep(write(tmp_path, spec))


def test_an_invalid_value_fails_its_case_with_the_parameter_named(tmp_path):
    sweep = load_sweep(write(tmp_path, {"laws": ["theorem3"], "grid": {"gains.k": [-1.0]}}))
    with pytest.raises(ValueError, match="gains.k"):
        configure(sweep.cases[0])


def test_the_shipped_sweep_file_loads():
    sweep = load_sweep(CONFIG / "sweeps" / "ep07_gain_and_adhesion.yaml")
    assert len(sweep.cases) == 3 * 2 * 20 * 2


def _half(x):
    if x % 3 == 2:
        raise ValueError(f"item {x} is bad")
    return x / 2


def test_a_batched_task_gives_every_item_its_own_outcome():
    """engine.run_batch (what a worker runs for a task of several cases): an item that raises is its own
    failure with its reason, in its place; the items before and after it still run."""
    from railslip_sim.evaluation.engine import run_batch

    out = run_batch(_half, list(range(7)))
    assert out == [(0.0, ""), (0.5, ""), (None, "ValueError: item 2 is bad"), (1.5, ""), (2.0, ""),
                   (None, "ValueError: item 5 is bad"), (3.0, "")]



_OVERRIDES = st.dictionaries(
    st.sampled_from(["gains.k", "gains.gamma0", "limits.torque_max_nm", "limits.v_min_m_s", "limits.v_max_m_s",
                     "estimator.type", "law", "no.such.parameter"]),
    st.one_of(st.floats(-10.0, 1e5), st.sampled_from(["none", "kalman", "theorem3", "x", True, math.nan])),
    max_size=3)


@settings(max_examples=60, deadline=None)
@given(_OVERRIDES)
def test_validating_only_the_swept_values_gives_the_full_validation(overrides):
    """configure validates a case's swept values one by one and takes its base file's as checked (its
    loader checked them): the same reasons, in the same order, as validating every value."""
    from railslip_control.runtime.parameters import load_params_file, validate

    base = load_params_file(CONFIG / "ep07_theorem3.yaml")
    values = {**base, **overrides}
    assert validate(values, known_valid=base.keys() - overrides.keys()) == validate(values)


_SCENARIO_OVERRIDES = st.dictionaries(
    st.sampled_from(["plant.mass_kg", "plant.torque_lag_s", "seed", "duration_s", "initial_velocity_m_s",
                     "sensors.velocity_noise_m_s", "plant.speed_dependence", "no.such.parameter"]),
    st.one_of(st.floats(-10.0, 1e5), st.integers(-5, 10), st.sampled_from(["none", "x", True, math.nan, -math.inf])),
    max_size=3)


@settings(max_examples=60, deadline=None)
@given(_SCENARIO_OVERRIDES)
def test_building_a_scenario_checking_only_the_swept_values_gives_the_full_checks(overrides):
    """configure builds a case's scenario checking its swept values one by one (its base file's and the
    defaults were checked once): the same scenario, or the same error with the same reasons in the same order."""
    from railslip_sim.scenarios.loader import build_scenario, load_scenario

    base = load_scenario(CONFIG / "ep07_sec3.yaml")
    values = {**base.values, **overrides}

    def built(**kw):
        try:
            cfg = build_scenario(values, **kw)
        except ValueError as exc:
            return str(exc)
        return cfg.values, cfg.plant, cfg.sensors, cfg.scenario, cfg.seed

    assert built(known_valid=base.values.keys() - overrides.keys()) == built()


def test_a_task_stamps_its_case_files_once_and_a_later_task_sees_a_change(tmp_path, monkeypatch):
    """run_sweep_cases stamps the case files (and the base files they name) at its first case, not at every
    case; the next task stamps them again, so a file changed between tasks is read again."""
    import os

    from railslip_sim.evaluation import sweep as S

    scenario = tmp_path / "scenario.yaml"
    scenario.write_text((CONFIG / "ep07_sec3.yaml").read_text())
    sweep = load_sweep(write(tmp_path, {"scenario": str(scenario), "laws": ["theorem3"],
                                        "grid": {"gains.k": [200.0, 300.0, 400.0, 500.0]}}))
    S.run_sweep_cases(sweep.cases)  # read (each file stamped before its read), then checked by its stamps
    stamped = []
    real = S._stamp
    monkeypatch.setattr(S, "_stamp", lambda path: stamped.append(path) or real(path))
    first = S.run_sweep_cases(sweep.cases)
    assert all(err == "" for _, err in first)
    # the controller file, the scenario file and its base (ep07_plant.yaml), each once in the task
    assert str(scenario) in stamped and str(CONFIG / "ep07_plant.yaml") in stamped
    assert len(stamped) == len(set(stamped)) and len(stamped) <= 4
    assert [v["simulated_s"] for v, _ in first] == [5.0] * 4
    text = scenario.read_text().replace("duration_s: 5.0", "duration_s: 0.6", 1)
    assert text != scenario.read_text()
    scenario.write_text(text)
    os.utime(scenario, ns=(scenario.stat().st_mtime_ns + 10**9,) * 2)
    count = len(stamped)
    again = S.run_sweep_cases(sweep.cases)
    assert len(stamped) > count and [v["simulated_s"] for v, _ in again] == [0.6] * 4


@pytest.mark.parametrize("where", ["beside the sweep", "in a config subfolder"])
def test_a_changed_base_file_is_read_again_wherever_it_lies(tmp_path, where):
    """The parse-once cache of a worker process (a long-lived Dask worker runs sweep after sweep) is stamped
    with every file a result came from: a controller file's base_params_file changed between two sweeps is
    read again, wherever it lies. Before, the stamps were the file itself and the config folder's top-level
    .yaml files, so a base given by absolute path (here beside the sweep), or one in a config subfolder
    (config/four_axle/controller.yaml is the base of controller_fast_drive.yaml), was served stale."""
    import os
    import shutil

    from railslip_control.runtime.parameters import load_params_file
    from railslip_sim.evaluation import sweep as S

    if where == "beside the sweep":
        base = tmp_path / "base.yaml"
        base_name = str(base)
    else:  # the checkout's config folder (the suite runs from a clone, where it is writable)
        sub = S.config_dir() / f"_test_base_{os.getpid()}"
        sub.mkdir()
        base, base_name = sub / "base.yaml", f"{sub.name}/base.yaml"
    try:
        base.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"base_params_file": "ep07_theorem3.yaml",
                                                                     "gains": {"k": 400.0}}}}))
        overlay = tmp_path / "overlay.yaml"
        overlay.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"base_params_file": base_name,
                                                                        "gains.beta": 900.0}}}))
        assert S._read_once(load_params_file, str(overlay))["gains.k"] == 400.0
        base.write_text(base.read_text().replace("k: 400.0", "k: 250.0", 1))
        os.utime(base, ns=(base.stat().st_mtime_ns + 10**9,) * 2)
        values = S._read_once(load_params_file, str(overlay))
        assert values["gains.k"] == 250.0 and values["gains.beta"] == 900.0
    finally:
        if where != "beside the sweep":
            shutil.rmtree(base.parent)


@pytest.mark.parametrize("edited", ["the file", "its base"])
def test_a_file_edited_while_the_cache_reads_it_is_read_again_at_the_next_call(tmp_path, edited):
    """The parse-once cache stamps each file before it is read. Stamped after the read, an edit made
    meanwhile (a user saving the file while a long sweep runs) gave the stamp of the edited file to the
    values from before the edit, and the worker served those for ever."""
    import os

    from railslip_control.runtime.parameters import load_params_file
    from railslip_sim.evaluation import sweep as S

    base = tmp_path / "base.yaml"
    base.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"base_params_file": "ep07_theorem3.yaml",
                                                                 "gains": {"k": 400.0}}}}))
    overlay = tmp_path / "overlay.yaml"
    overlay.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"base_params_file": str(base),
                                                                    "gains.beta": 900.0}}}))
    target, old, new = (overlay, "900.0", "950.0") if edited == "the file" else (base, "400.0", "250.0")
    name = "gains.beta" if edited == "the file" else "gains.k"

    def load_while_edited(path):
        values = load_params_file(path)
        target.write_text(target.read_text().replace(old, new, 1))  # saved while it was being read
        os.utime(target, ns=(target.stat().st_mtime_ns + 10**9,) * 2)
        return values

    assert S._read_once(load_while_edited, str(overlay))[name] == float(old)
    assert S._read_once(load_while_edited, str(overlay))[name] == float(new)


def test_a_demand_the_offline_runner_would_not_apply_fails_the_case_and_the_run(tmp_path):
    """The single-axle offline runner runs the law alone; the driver's demand (demand.enabled) is the
    controller node's window on it. A sweep of demand.torque_nm gave every row the same figures (the law's,
    the demand never applied) and an offline run or suite row of such a controller file the law's run,
    silently; now the case fails naming demand.enabled, and so do the offline experiment and the suite."""
    from railslip_sim.evaluation.suite import run_configured
    from railslip_sim.scenarios.experiment import run_files
    from railslip_sim.scenarios.loader import load_scenario

    sweep = load_sweep(write(tmp_path, {"laws": ["theorem3"], "set": {"demand.enabled": True},
                                        "grid": {"demand.torque_nm": [10_000.0, 40_000.0]}}))
    for case in sweep.cases:
        with pytest.raises(ValueError, match="demand.enabled"):
            configure(case)
    controller = tmp_path / "demand.yaml"
    controller.write_text(yaml.safe_dump({"/**": {"ros__parameters": {
        "base_params_file": "ep07_theorem3.yaml", "demand": {"enabled": True, "torque_nm": 10_000.0}}}}))
    with pytest.raises(ValueError, match="demand.enabled"):
        run_files(CONFIG / "ep07_sec3.yaml", [controller])
    from railslip_control.runtime.parameters import load_params_file

    with pytest.raises(ValueError, match="demand.enabled"):
        run_configured("theorem3", load_params_file(controller), load_scenario(CONFIG / "ep07_sec3.yaml"), "sec3")
