# SPDX-License-Identifier: Apache-2.0
"""The batched closed loop (kernel.closed_loop_batch through runner.run_closed_loops) against the
one-case kernel: every case of a batch gives the traces and the final object state it gives alone
(bit for bit), whatever else is in the batch and in whatever order; cases that cannot join a batch
run alone; the sweep's batched task gives the rows of its cases run one by one."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from railslip_control.models.adhesion import AdhesionCurve59
from railslip_control.runtime.parameters import load_params_file, make_estimator, make_law, make_supervisor
from railslip_sim.plants import compiled
from railslip_sim.plants.ep07_bogie import EP07Bogie, EP07BogieParams, RailChange
from railslip_sim.plants.sensors import SensorModel
from railslip_sim.scenarios import kernel as K
from railslip_sim.scenarios.runner import Scenario, SlipProfile, run_closed_loop, run_closed_loops

from unit.test_kernel import assert_same_state

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config"

pytestmark = pytest.mark.skipif(not compiled.AVAILABLE, reason=compiled.REASON)

RAIL_TIMES = (0.1, 0.25)


def make_case(law, case, braking, rail_change, estimator, lag):
    """A factory of (plant, law, estimator, supervisor) for one case: the family (law, braking, rail-change
    times, estimator kind, lag on or off) shared, the parameters drawn per case."""
    values = load_params_file(CONFIG / f"ep07_{law}.yaml")
    values["gains.k"] = values["gains.k"] * case["gain_scale"]
    values["estimator.type"] = estimator
    sensors = SensorModel(wheel_speed_noise_rad_s=case["noise"][0], velocity_noise_m_s=case["noise"][1],
                          velocity_noise_relative=case["noise"][2], wheel_speed_noise_band_hz=case["band"],
                          encoder_pulses_per_rev=case["encoder"], velocity_delay_s=case["delay"],
                          outlier_probability=case["outliers"], outlier_relative=0.1, accel_noise_m_s2=case["accel"])
    params = EP07BogieParams(
        mass_kg=case["mass"], torque_lag_s=case["lag"] if lag else 0.0,
        speed_dependence="curtius_kniffler" if case["ck"] else "none",
        adhesion=AdhesionCurve59(case["mu"], 0.08, 2.0),
        rail_changes=tuple(RailChange(t, AdhesionCurve59(mu, s, 2.0)) for t, mu, s in
                           zip(RAIL_TIMES, case["rail_mu"], (0.05, 0.09))) if rail_change else ())

    def make():
        plant = EP07Bogie(params, sensors, seed=case["seed"])
        plant.reset(v0_m_s=case["v0"], s0=-0.03 if braking else 0.05)
        est = make_estimator(values)
        return plant, make_law(values), est, make_supervisor(values)
    return make


def scenario_for(braking):
    return Scenario(duration_s=0.4, s0=-0.03 if braking else 0.05,
                    slip_profile=SlipProfile(((0.0, -0.05), (0.2, -0.12)) if braking else ((0.05, 0.02), (0.3, 0.1))),
                    stop_below_m_s=1.2 if braking else None)


CASE = st.fixed_dictionaries({
    "gain_scale": st.sampled_from([0.5, 1.0, 30.0]), "seed": st.integers(0, 2**31),
    "noise": st.tuples(st.sampled_from([0.0, 0.02]), st.sampled_from([0.0, 0.01]), st.sampled_from([0.0, 0.002])),
    "band": st.sampled_from([0.0, 50.0]), "encoder": st.sampled_from([0.0, 4096.0]),
    "delay": st.sampled_from([0.0, 0.0035]), "outliers": st.sampled_from([0.0, 0.05]),
    "accel": st.sampled_from([0.0, 0.05]), "lag": st.floats(0.05, 0.4), "ck": st.booleans(),
    "mass": st.floats(15000.0, 25000.0), "mu": st.floats(0.1, 0.34),
    "rail_mu": st.tuples(st.floats(0.08, 0.2), st.floats(0.2, 0.34)), "v0": st.sampled_from([1.3, 3.0, 12.0])})


def run_alone(make, scenario):
    objs = make()
    try:
        return run_closed_loop(objs[0], objs[1], scenario, estimator=objs[2], supervisor=objs[3], kernel=True), objs
    except ValueError as exc:
        return exc, objs


def assert_same_run(got, objs, alone, objs_alone):
    if isinstance(alone, Exception):
        assert type(got) is type(alone) and str(got) == str(alone)
    else:
        assert got.keys() == alone.keys()
        for name in alone:  # bit for bit (the one-case kernel's arithmetic, operation for operation)
            assert np.array_equal(got[name], alone[name], equal_nan=True), name
    assert_same_state(objs, objs_alone)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(law=st.sampled_from(["theorem3", "theorem6", "theorem2", "slip_torque_input", "pi_slip"]),
       braking=st.booleans(), rail_change=st.booleans(), estimator=st.sampled_from(["kalman", "none"]),
       lag=st.booleans(), cases=st.lists(CASE, min_size=K.BATCH_MIN, max_size=K.BATCH_MIN + 3),
       order=st.randoms(use_true_random=False))
def test_every_case_of_a_batch_gives_what_it_gives_alone(law, braking, rail_change, estimator, lag, cases, order):
    scenario = scenario_for(braking)
    makes = [make_case(law, c, braking, rail_change, estimator, lag) for c in cases]
    runs = [m() for m in makes]
    keys = {K.batch_key(*r[:2], scenario, *r[2:]) for r in runs}
    assert len(keys) == 1 and None not in keys  # one family: the whole list is one batch
    batch = run_closed_loops(runs, [scenario] * len(runs))
    for make, got, objs in zip(makes, batch, runs):
        assert_same_run(got, objs, *run_alone(make, scenario))
    # another composition and order: the same case, the same result
    index = list(range(len(makes)))
    order.shuffle(index)
    index = index[:max(K.BATCH_MIN, len(index) - 2)]
    runs2 = [makes[i]() for i in index]
    again = run_closed_loops(runs2, [scenario] * len(runs2))
    for j, i in enumerate(index):
        if isinstance(batch[i], Exception):
            assert str(again[j]) == str(batch[i])
        else:
            assert all(np.array_equal(again[j][k], batch[i][k], equal_nan=True) for k in batch[i])


def test_a_batch_runs_the_shipped_sec3_pipeline_with_its_early_exits_and_a_case_outside_runs_alone(monkeypatch):
    """The shipped Theorem 3 pipeline (Kalman stage), nine cases in one batch of which one stops at once and
    one gives a non-finite command; a tenth case (kappa = 3: not in the batch) and an eleventh of another
    family (PI) run alone, and every case equals its run alone."""
    calls = []
    real = K.run_kernel_batch
    monkeypatch.setattr(K, "run_kernel_batch", lambda runs, *a: calls.append(len(runs)) or real(runs, *a))
    values = load_params_file(CONFIG / "ep07_theorem3.yaml")
    scenario = Scenario(duration_s=0.3, stop_below_m_s=2.0)

    def make(i, kappa=2.0, law_values=values, v0=10.0):
        def build():
            p = EP07BogieParams(adhesion=AdhesionCurve59(0.2 + 0.01 * i, 0.08, kappa))
            plant = EP07Bogie(p, SensorModel(velocity_noise_m_s=0.01, wheel_speed_noise_rad_s=0.02), seed=i)
            # case 3 is below the stop at once; case 5 above the law's band, ramping from a non-finite output
            plant.reset(v0_m_s={3: 1.0, 5: 70.0}.get(i, v0), s0=0.05)
            law = make_law({**law_values, "gains.k": law_values["gains.k"] * (1.0 + 0.1 * i)})
            if i == 5:
                law.output_nm = float("nan")
            return plant, law, make_estimator(law_values), make_supervisor(law_values)
        return build
    pi = load_params_file(CONFIG / "ep07_pi_slip.yaml")
    makes = [make(i) for i in range(9)] + [make(9, kappa=3.0), make(10, law_values=pi)]
    runs = [m() for m in makes]
    assert K.batch_key(*runs[9][:2], scenario, *runs[9][2:]) is None
    out = run_closed_loops(runs, [scenario] * len(runs))
    assert calls == [9]
    for m, got, objs in zip(makes, out, runs):
        assert_same_run(got, objs, *run_alone(m, scenario))
    assert out[3]["t_s"].size == 0 and isinstance(out[5], ValueError) and out[0]["t_s"].size == 300


def test_the_sweeps_batched_task_gives_the_rows_of_its_cases_run_one_by_one(tmp_path):
    from railslip_sim.evaluation import sweep as S

    spec = ("sweep:\n  name: t\n  scenario: ep07_sec3.yaml\n  laws: [theorem3]\n  set: {duration_s: 0.6}\n"
            "  grid: {gains.k: [300.0, 600.0, -1.0]}\n  monte_carlo:\n    samples: 4\n    seed: 5\n"
            "    draw: {plant.mass_kg: {normal: [20000.0, 1000.0]}, seed: {integers: [0, 1000]}}\n")
    path = tmp_path / "s.yaml"
    path.write_text(spec)
    cases = S.load_sweep(path).cases
    assert len(cases) == 12
    batched = S.run_sweep_cases(cases)
    for case, (value, error) in zip(cases, batched):
        try:
            alone, alone_error = S.run_sweep_case(case), ""
        except Exception as exc:  # noqa: BLE001 - compared with the batch's error text
            alone, alone_error = None, f"{type(exc).__name__}: {exc}"
        assert error == alone_error
        if value is not None:
            assert _row(value) == _row(alone)
    assert sum(1 for _, e in batched if e) == 4 and all("gains.k" in e for _, e in batched if e)


def _row(value):
    return {k: v for k, v in value.items() if k != "wall_s"}


def test_reused_trace_blocks_are_per_thread_and_give_the_same_traces():
    """run_closed_loops(reuse=True) (the sweep's task): two threads at once (the kernel releases the GIL; a
    Dask worker may run tasks in threads) each get their own block; a later, smaller batch in the same
    thread reuses it; every run's traces equal its traces from a fresh block."""
    import threading

    case = dict(gain_scale=1.0, noise=(0.02, 0.01, 0.0), band=0.0, encoder=0.0, delay=0.0, outliers=0.0, accel=0.0,
                lag=0.3, ck=False, mass=20000.0, mu=0.3, rail_mu=(0.1, 0.3), v0=12.0)
    scenario = scenario_for(False)

    def makes(first, count):
        return [make_case("theorem3", {**case, "seed": first + i, "mass": 18000.0 + 500.0 * i}, False, False, "kalman",
                          True) for i in range(count)]
    fresh = {first: run_closed_loops([m() for m in makes(first, 6)], [scenario] * 6) for first in (0, 100)}
    errors = []

    def worker(first):
        try:
            for count in (6, 4):
                got = run_closed_loops([m() for m in makes(first, count)], [scenario] * count, reuse=True)
                for a, b in zip(got, fresh[first]):
                    assert all(np.array_equal(a[k], b[k], equal_nan=True) for k in b)
        except BaseException as exc:  # noqa: BLE001 - handed to the test's thread
            errors.append(exc)
    threads = [threading.Thread(target=worker, args=(first,)) for first in (0, 100)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors, errors


def test_two_batches_in_one_reused_call_keep_their_own_traces():
    """run_closed_loops(reuse=True) with two lock-step batches in one call (a sweep task of two laws, the
    cases interleaved as a sweep file lists them): every run's traces equal its traces alone. Before 92a0773
    every batch started at the reused block's start, so the second batch (5 runs) overwrote the traces of the
    first batch's 5 runs."""
    case = dict(gain_scale=1.0, noise=(0.02, 0.01, 0.0), band=0.0, encoder=0.0, delay=0.0, outliers=0.0, accel=0.0,
                lag=0.3, ck=False, mass=20000.0, mu=0.3, rail_mu=(0.1, 0.3), v0=12.0)
    scenario = scenario_for(False)
    makes = [make_case(law, {**case, "seed": i, "mass": 18000.0 + 500.0 * i}, False, False, "kalman", True)
             for i in range(5) for law in ("theorem3", "theorem6")]
    alone = [run_closed_loops([m()], [scenario])[0] for m in makes]
    for _ in range(2):  # a fresh held block, then the one held from the call before
        together = run_closed_loops([m() for m in makes], [scenario] * len(makes), reuse=True)
        for a, b in zip(together, alone):
            assert all(np.array_equal(a[k], b[k], equal_nan=True) for k in b)


def test_a_batch_keeping_only_some_trace_fields_gives_those_fields_bit_for_bit():
    """run_closed_loops(fields=) (the sweep keeps what its judgement reads): the kept fields (and the
    command, always kept) equal the full run's, the others are not returned, in a batch of the vectorised
    Kalman stage and law, in a batch of the per-case path (PI) and with a non-finite command's error text."""
    scenario = Scenario(duration_s=0.2)

    def build(i, name):
        values = load_params_file(CONFIG / f"ep07_{name}.yaml")

        def make():
            plant = EP07Bogie(EP07BogieParams(adhesion=AdhesionCurve59(0.2 + 0.01 * i, 0.08, 2.0)),
                              SensorModel(velocity_noise_m_s=0.01), seed=i)
            plant.reset(v0_m_s={3: 70.0}.get(i, 10.0), s0=0.05)
            law = make_law(values)
            if i == 3:
                law.output_nm = float("nan")  # above the band: the ramp from a non-finite output
            return plant, law, make_estimator(values), make_supervisor(values)
        return make
    fields = ("slip", "t_s", "distance_m")
    for name in ("theorem3", "pi_slip"):
        makes = [build(i, name) for i in range(6)]
        full = run_closed_loops([m() for m in makes], [scenario] * 6)
        some = run_closed_loops([m() for m in makes], [scenario] * 6, fields=fields)
        assert isinstance(full[3], ValueError) and str(some[3]) == str(full[3])
        for a, b in zip(full[:3] + full[4:], some[:3] + some[4:]):
            assert set(b) == {*fields, "torque_command_nm"}
            assert all(np.array_equal(a[k], b[k], equal_nan=True) and b[k].size == 200 for k in b)


@pytest.mark.parametrize("reuse", [False, True])
def test_batches_of_different_scenarios_in_one_call_each_run_their_own_scenario(reuse):
    """run_closed_loops with two lock-step batches whose scenarios differ (traction, then braking with its
    own reference and stop; a sweep task of a swept s_d, stop or period): every run equals its run alone.
    Every batch once ran with the call's last scenario (the loop variable left from grouping the runs), so
    the traction batch tracked the braking reference and stopped at its stop speed."""
    case = dict(gain_scale=1.0, noise=(0.02, 0.01, 0.0), band=0.0, encoder=0.0, delay=0.0, outliers=0.0, accel=0.0,
                lag=0.3, ck=False, mass=20000.0, mu=0.3, rail_mu=(0.1, 0.3), v0=12.0)
    makes, scenarios = [], []
    for braking in (False, True):
        for i in range(K.BATCH_MIN):
            makes.append(make_case("theorem3", {**case, "seed": i}, braking, False, "kalman", True))
            scenarios.append(scenario_for(braking))
    runs = [m() for m in makes]
    assert len({K.batch_key(*r[:2], s, *r[2:]) for r, s in zip(runs, scenarios)}) == 2
    together = run_closed_loops(runs, scenarios, reuse=reuse)
    for make, scenario, got, objs in zip(makes, scenarios, together, runs):
        assert_same_run(got, objs, *run_alone(make, scenario))


def test_every_case_of_a_batch_of_any_size_gives_what_it_gives_alone():
    """Batches of every size from BATCH_MIN to past two blocks of lanes (a sweep task's batch has whatever size
    its valid cases of one family give), for the vectorised path (Theorem 3, Kalman stage) and the case-by-case
    one (PI): every case equals its run alone. The batch's scratch for a case's truth and plant state once
    lived in a local array that numba freed after taking untracked views of it, and the next arrays of the same
    size (N(t) of the cases, at 18 and 19 cases) were allocated over it: every case from the seventh on ran
    with the time as its normal force."""
    scenario = Scenario(duration_s=0.02)

    def build(i, values):
        def make():
            plant = EP07Bogie(EP07BogieParams(mass_kg=18000.0 + 100.0 * i), SensorModel(velocity_noise_m_s=0.01),
                              seed=i)
            plant.reset(v0_m_s=10.0, s0=0.05)
            return plant, make_law(values), make_estimator(values), make_supervisor(values)
        return make
    for name in ("theorem3", "pi_slip"):
        values = load_params_file(CONFIG / f"ep07_{name}.yaml")
        makes = [build(i, values) for i in range(2 * K.LANES + 4)]
        for n in range(K.BATCH_MIN, len(makes) + 1):
            runs = [m() for m in makes[:n]]
            for make, got, objs in zip(makes, run_closed_loops(runs, [scenario] * n), runs):
                assert_same_run(got, objs, *run_alone(make, scenario))  # alone again: the comparison draws


def test_a_case_whose_plant_state_overflows_gives_the_same_traces_in_a_batch_as_alone():
    """A plant the RK4 cannot hold (a wheel inertia of 1e-300 kg m^2: omega overflows in the first period) among
    ordinary cases: its traces in a batch equal those of the one-case kernel, and the other cases are untouched.
    The compiled table look-up once took int() of an infinite or NaN |x|/dx, undefined in LLVM (on x86 the most
    negative integer, an index far outside the table): the look-up read whatever lay there, and the batch and
    the one-case kernel gave that case different traces."""
    values = load_params_file(CONFIG / "ep07_theorem3.yaml")
    scenario = Scenario(duration_s=0.03)

    def build(i):
        def make():
            p = EP07BogieParams(mass_kg=18000.0 + 100.0 * i, wheel_inertia_kg_m2=1e-300 if i % 5 == 1 else 60.0)
            plant = EP07Bogie(p, SensorModel(velocity_noise_m_s=0.01), seed=i)
            plant.reset(v0_m_s=10.0, s0=0.05)
            return plant, make_law(values), make_estimator(values), make_supervisor(values)
        return make
    for n in (5, 8, 16):
        makes = [build(i) for i in range(n)]
        runs = [m() for m in makes]
        for make, got, objs in zip(makes, run_closed_loops(runs, [scenario] * n), runs):
            assert_same_run(got, objs, *run_alone(make, scenario))
        assert not np.isfinite(run_alone(makes[1], scenario)[0]["wheel_speed_rad_s"][-1])
