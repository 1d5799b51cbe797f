# SPDX-License-Identifier: Apache-2.0
"""What the cases of one sweep task share: settings built once from the values they agree on
(railslip_control.runtime.memo), a plant made at its start with one reset, the judgement across the
cases of a batch. Each gives what the plain per-case code gives, exactly."""

from __future__ import annotations

import math

import numpy as np
import pytest
from cases import CONFIG
from hypothesis import given, settings
from hypothesis import strategies as st

from railslip_control.runtime import memo

_VALUES = st.sampled_from([0.0, -0.0, 1.0, 1, True, math.nan, math.inf, 2.5, "1.0", (1.0, 2.0), (1, 2.0), None])


def _builder(calls):
    @memo.memoised
    def build(values):
        calls.append(1)
        out = [values["a"]]
        if values.get("branch"):  # a key read only on one branch
            out.append(values["b"])
        return tuple(repr(x) for x in out)  # repr: 1 and 1.0, 0.0 and -0.0 apart

    return build


@settings(max_examples=80, deadline=None)
@given(st.lists(st.fixed_dictionaries({"a": _VALUES, "b": _VALUES, "branch": st.sampled_from([0, 1, False]),
                                        "unread": _VALUES}), min_size=1, max_size=8))
def test_a_memoised_builder_returns_what_the_plain_call_returns_for_every_values(dicts):
    """Within a scope a builder remembers its results by the values it read, by type and value exactly
    (0.0 / -0.0, 1 / 1.0 / True, nan, tuples of ints or floats apart); every call returns what the plain
    call returns, and a value it never read does not make it build again."""
    calls = []
    build = _builder(calls)
    with memo.scope():
        for values in dicts:
            assert build(values) == build.plain(values)
            assert build(dict(values, unread="changed")) == build.plain(values)
    outside = len(calls)
    build(dicts[0])
    build(dicts[0])
    assert len(calls) == outside + 2  # outside a scope: the plain call every time


def test_a_memoised_builder_builds_once_for_the_values_it_read_and_not_after_its_scope():
    calls = []
    build = _builder(calls)
    with memo.scope():
        first = build({"a": 1.0, "branch": 0, "b": 5.0})
        assert build({"a": 1.0, "branch": 0, "b": 6.0}) is first and len(calls) == 1  # b not read on this branch
        assert build({"a": 1.0, "branch": 1, "b": 6.0}) == ("1.0", "6.0") and len(calls) == 2
        assert build({"a": 1.0, "branch": 1, "b": 7.0}) == ("1.0", "7.0") and len(calls) == 3
        assert build({"a": 1.0, "branch": 0, "b": 7.0}) is first and len(calls) == 3
        assert build({"a": 1, "branch": 0}) == ("1",) and len(calls) == 4  # 1 is not 1.0
    build({"a": 1.0, "branch": 0, "b": 5.0})
    assert len(calls) == 5


def test_a_builder_that_misses_four_times_in_a_row_runs_plainly_for_the_rest_of_the_scope():
    """A miss costs more than the plain call (the recorded run, the keys): a builder whose values differ case
    by case stops remembering after four misses in a row, with the same results."""
    calls = []
    build = _builder(calls)
    with memo.scope():
        for a in (1.0, 2.0, 1.0, 3.0):  # the third is a hit: the run of misses starts again
            assert build({"a": a, "branch": 0}) == build.plain({"a": a, "branch": 0})
        n = len(calls)
        for a in (4.0, 5.0, 6.0, 7.0):
            build({"a": a, "branch": 0})
        assert len(calls) == n + 4
        assert build({"a": 1.0, "branch": 0}) == ("1.0",) and len(calls) == n + 5  # no longer remembered
    with memo.scope():  # a new scope remembers again
        build({"a": 1.0, "branch": 0})
        build({"a": 1.0, "branch": 0})
        assert len(calls) == n + 6


def test_a_builder_that_raises_or_reads_every_value_is_not_remembered():
    calls = []

    @memo.memoised
    def strict(values):
        calls.append(1)
        if values["a"] < 0:
            raise ValueError(f"a must be >= 0, got {values['a']!r}")
        return ("ok", values["a"])

    @memo.memoised
    def whole(values):
        calls.append(1)
        return tuple(sorted(values))

    with memo.scope():
        for _ in range(2):
            with pytest.raises(ValueError, match="a must be >= 0, got -1.0"):
                strict({"a": -1.0})
        n = len(calls)
        assert whole({"a": 1.0}) == ("a",) and whole({"a": 1.0, "b": 2.0}) == ("a", "b")
        assert len(calls) == n + 2


@pytest.mark.parametrize("law", ["theorem3", "theorem6", "pi_slip"])
def test_a_tasks_shared_settings_equal_the_plain_ones(law):
    """build_settings, estimator_settings, supervisor_settings, peak_seeking_settings and the scenario's
    plant, sensor and run settings, as a sweep task's cases get them inside the scope: equal to the plain
    builders' for every case, and one object for the cases whose values they read agree."""
    from railslip_control.runtime import parameters as P
    from railslip_sim.evaluation.sweep import SweepCase, configure

    cases = [SweepCase(i, law, str(CONFIG / f"ep07_{law}.yaml"), str(CONFIG / "ep07_sec3.yaml"),
                       (("gains.k", k), ("plant.mass_kg", m), ("seed", i)))
             for i, (k, m) in enumerate([(300.0, 2e4), (300.0, 2.1e4), (400.0, 2e4), (300.0, 2e4)])]
    builders = (P.build_settings, P.estimator_settings, P.supervisor_settings, P.peak_seeking_settings)
    with memo.scope():
        got = []
        for case in cases:
            values, cfg = configure(case)
            shared = tuple(b(values) for b in builders)
            assert shared == tuple(b.plain(values) for b in builders)
            plain_cfg = _plain_scenario(cfg.values)
            assert (cfg.plant, cfg.sensors, cfg.scenario) == (plain_cfg.plant, plain_cfg.sensors, plain_cfg.scenario)
            got.append((shared, cfg))
    assert got[0][0][0] is got[3][0][0] and got[0][0][0] is not got[2][0][0]  # gains.k 300 twice: one object
    assert got[0][0][1] is got[2][0][1]  # the estimator's settings read no swept value
    assert got[0][1].sensors is got[1][1].sensors and got[0][1].plant is not got[1][1].plant


def _plain_scenario(values):
    from railslip_sim.scenarios.loader import build_scenario

    assert memo._ACTIVE  # inside the scope: build it again with the scope off
    saved = dict(memo._ACTIVE)
    memo._ACTIVE.clear()
    try:
        return build_scenario(values)
    finally:
        memo._ACTIVE.update(saved)


@settings(max_examples=25, deadline=None)
@given(v0=st.floats(-40.0, 40.0), s0=st.floats(-0.5, 0.5), seed=st.integers(0, 2**31))
def test_a_plant_made_at_its_start_is_the_plant_made_and_then_reset(v0, s0, seed):
    """ScenarioConfig.make_plant makes the EP07 bogie at the scenario's start with one reset
    (PlantEntry.make_at): the state, the generators and the sensor chain of make + reset."""
    import dataclasses

    from railslip_sim.scenarios.loader import load_scenario

    cfg = load_scenario(CONFIG / "ep07_sec3.yaml")
    cfg = dataclasses.replace(cfg, scenario=dataclasses.replace(cfg.scenario, v0_m_s=v0, s0=s0), seed=seed)
    one = cfg.make_plant()
    two = cfg.entry.make(cfg.plant, cfg.sensors, cfg.seed)
    two.reset(v0_m_s=v0, s0=s0)
    assert one.x == two.x and (one.t_s, one.command_nm, one._curve, one.seed) == (two.t_s, two.command_nm,
                                                                                    two._curve, two.seed)
    assert one.rng.bit_generator.state == two.rng.bit_generator.state
    assert one.sensor_chain.outlier_rng.bit_generator.state == two.sensor_chain.outlier_rng.bit_generator.state
    assert np.array_equal(one.rng.standard_normal(8), two.rng.standard_normal(8))


def _outcome(result):
    if isinstance(result, BaseException):
        return f"{type(result).__name__}: {result}"
    return {k: (v.hex() if isinstance(v, float) else v) for k, v in vars(result).items() if k != "wall_s"}


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), nc=st.integers(1, 9), n=st.integers(2, 700),
       odd=st.lists(st.sampled_from(["short", "late", "nan_slip", "nan_command", "no_force", "lost", "stable",
                                     "nan_force", "inf_slip", "zero_s_d", "gap", "empty", "none"]),
                    min_size=9, max_size=9))
def test_judging_a_batch_together_gives_each_case_its_own_judgement(seed, nc, n, odd):
    """suite.judge_batch (one compiled pass with numba): every case's CaseResult (every field bit for bit but the wall time) or error is
    the one judge gives it alone, whatever the other cases of the batch hold: cases that stopped early, a
    window that starts elsewhere, non-finite slips or commands, no available force, lost and stable runs."""
    from railslip_sim.evaluation.suite import JUDGED_FIELDS, judge, judge_batch
    from railslip_sim.scenarios.loader import load_scenario
    from railslip_sim.scenarios.runner import TRACE_FIELDS

    cfg = load_scenario(CONFIG / "ep07_sec3.yaml")
    names = tuple(f for f in TRACE_FIELDS if f in JUDGED_FIELDS)
    col = {f: j for j, f in enumerate(names)}
    rng = np.random.default_rng(seed)
    block = rng.standard_normal((nc, n, len(names)))
    dt = 5.0 / n
    block[:, :, col["t_s"]] = np.arange(n) * dt
    block[:, :, col["slip"]] *= 0.05
    block[:, :, col["available_force_n"]] = np.abs(block[:, :, col["available_force_n"]]) * 1e4
    steps = [n] * nc
    for c in range(nc):
        kind = odd[c]
        if kind == "short":
            steps[c] = int(rng.integers(1, n))
        elif kind == "late":
            block[c, :, col["t_s"]] += 0.3
        elif kind == "nan_slip":
            block[c, rng.integers(n), col["slip"]] = math.nan
        elif kind == "inf_slip":
            block[c, -1, col["slip"]] = math.inf
        elif kind == "nan_command":
            block[c, rng.integers(n), col["torque_command_nm"]] = math.nan
        elif kind == "no_force":
            block[c, :, col["available_force_n"]] *= -1.0
        elif kind == "nan_force":
            block[c, -1, col["available_force_n"]] = math.nan
        elif kind == "lost":
            block[c, -1, col["slip"]] = 0.7
        elif kind == "stable":
            block[c, :, col["slip"]] = block[c, :, col["s_d"]] + 0.001
        elif kind == "zero_s_d":  # np.sign(-0.0) is 0.0; forces of both signs
            block[c, ::2, col["s_d"]] = -0.0
            block[c, 1::2, col["s_d"]] = 0.0
        elif kind == "gap":  # a window that is not one run of steps
            block[c, n // 2:, col["t_s"]] = 0.1
        elif kind == "empty":
            block[c, :, col["t_s"]] = 0.2
    traces = [{f: block[c, :steps[c], j] for j, f in enumerate(names)} for c in range(nc)]
    laws = [f"law{c}" for c in range(nc)]
    got = judge_batch(laws, block, names, steps, traces, [cfg] * nc, ["sc"] * nc, [0.0] * nc)
    for c in range(nc):
        try:
            alone = judge(laws[c], traces[c], cfg, "sc", 0.0)
        except Exception as exc:  # noqa: BLE001 - compared as judged
            alone = exc
        assert _outcome(got[c]) == _outcome(alone)


def test_the_compiled_sum_is_numpys_sum_for_every_length():
    """compiled_judgement.numpy_sum adds as numpy's add.reduce does (identity, then pairwise blocks):
    equal bit for bit to np.sum for lengths 0-300 and up to 40 000, values of mixed magnitudes and signs."""
    from railslip_sim.evaluation import compiled_judgement as CJ

    rng = np.random.default_rng(7)
    for n in [*range(0, 300), *rng.integers(300, 40_000, 60).tolist()]:
        a = rng.standard_normal(n) * 10.0 ** rng.integers(-6, 6, n)
        assert CJ.numpy_sum(a, n).hex() == float(np.sum(a)).hex(), n
    assert CJ.numpy_sum(np.array([-0.0, -0.0]), 2).hex() == float(np.sum(np.array([-0.0, -0.0]))).hex()


def test_a_task_of_the_shipped_two_law_sweep_gives_every_case_its_own_row():
    """sweep.run_sweep_cases on the first 16 cases of config/sweeps/ep07_gain_and_adhesion.yaml (Theorem 3
    and Theorem 6 interleaved: two lock-step batches in one task) gives each case the row run_sweep_case
    gives it alone, every field but the wall time. Before 92a0773 the first Theorem 3 cases of such a task
    (as many as the Theorem 6 batch held) were judged on Theorem 6's traces (the reused trace block)."""
    from railslip_sim.evaluation import sweep as S

    cases = S.load_sweep(CONFIG / "sweeps" / "ep07_gain_and_adhesion.yaml").cases[:16]
    assert {c.law for c in cases} == {"theorem3", "theorem6"}
    together = S.run_sweep_cases(cases)
    for case, (value, error) in zip(cases, together):
        assert error == ""
        alone = S.run_sweep_case(case)
        assert {k: v for k, v in value.items() if k != "wall_s"} == {k: v for k, v in alone.items() if k != "wall_s"}


@settings(max_examples=200, deadline=None)
@given(n=st.integers(1, 20_000), threads=st.integers(1, 16), granule=st.sampled_from([2, 8, 16, 32]))
def test_the_default_task_sizes_come_in_whole_lanes_but_the_first(n, threads, granule):
    """engine.task_sizes with a granule (the sweep's: the compiled batch's LANES): every item once, every
    task a multiple of the granule but the first, which is short by what n lacks of a whole granule (so
    n rounded up to whole granules is what the tasks pay for: no task but one pays for idle lanes); the
    body about n / (8 threads) rounded to whole granules, the tail a half and a quarter of it."""
    from railslip_sim.evaluation.engine import task_sizes

    sizes = task_sizes(n, threads, granule)
    assert sum(sizes) == n and all(s >= 1 for s in sizes)
    assert all(s % granule == 0 for s in sizes[1:])
    assert sizes[0] % granule == n % granule
    size = max(1, round(n / (8 * threads) / granule))  # in granules
    tail = [part for part in (size // 2, size // 4) if part >= -(-8 // granule) for _ in range(threads)]
    if -(-n // granule) - sum(tail) < size:
        tail = []
    body = [-(-s // granule) for s in sizes[:len(sizes) - len(tail)]]
    assert [s // granule for s in sizes[len(body):]] == tail
    assert max(body) - min(body) <= 1 and abs(max(body) - size) <= max(1, size // 2)


def test_the_lanes_are_the_compiled_batch_s_block_and_split_1000_cases_into_whole_ones():
    """The compiled batch works in blocks of _NC cases (W's layout); LANES, the granule sweep.run_sweep
    passes (read, not run, here), is that block: 1 000 cases on two threads go as 72, 64 x 13, 32, 32, 16, 16."""
    from railslip_sim.evaluation.engine import task_sizes
    from railslip_sim.scenarios import kernel

    assert kernel.LANES == kernel._NC == 16
    assert task_sizes(1000, 2, kernel.LANES) == [72] + [64] * 13 + [32, 32, 16, 16]


@settings(max_examples=100, deadline=None)
@given(n=st.integers(1, 20_000), threads=st.integers(1, 16))
def test_the_default_task_sizes_cover_every_item_once_with_a_shorter_tail(n, threads):
    """engine.task_sizes (run_tasks' batch_size=None): the tasks hold every item once, in order, about
    eight per thread of batch_size_for's size, the last 2 x threads shorter (half and a quarter) when
    there are enough items, so the threads run out of work together."""
    from railslip_sim.evaluation.engine import task_sizes

    sizes = task_sizes(n, threads)
    assert sum(sizes) == n and all(s >= 1 for s in sizes)
    size = max(1, n // (8 * threads))
    tail = [part for part in (size // 2, size // 4) if part >= 8 for _ in range(threads)]
    if n - sum(tail) < size:
        tail = []
    body = sizes[:len(sizes) - len(tail)]
    assert sizes[len(body):] == tail
    assert max(body) - min(body) <= 1 and abs(max(body) - size) <= max(1, size // 2)
    if size >= 32:
        assert tail and max(tail) <= size // 2 + 1


def test_the_submission_order_puts_each_law_s_cases_together_in_case_order():
    """sweep.submission_order on the shipped two-law sweep file (laws interleaved, 240 cases): a
    permutation of the cases, the 120 Theorem 3 cases first and then the 120 Theorem 6 cases, each in case
    order, so that of the default tasks of 16 (engine.task_sizes(240, 2, LANES)) only the one across the
    boundary holds two laws (submitted in case order, every task held both)."""
    from railslip_sim.evaluation import sweep as S
    from railslip_sim.evaluation.engine import task_sizes
    from railslip_sim.scenarios.kernel import LANES

    cases = S.load_sweep(CONFIG / "sweeps" / "ep07_gain_and_adhesion.yaml").cases
    order = S.submission_order(cases)
    assert sorted(order) == list(range(len(cases))) == list(range(240))
    laws = [cases[i].law for i in order]
    assert laws == ["theorem3"] * 120 + ["theorem6"] * 120
    assert order[:120] == sorted(order[:120]) and order[120:] == sorted(order[120:])
    start, mixed = 0, 0
    for size in task_sizes(len(cases), 2, LANES):
        mixed += len(set(laws[start:start + size])) > 1
        start += size
    assert mixed == 1
