# SPDX-License-Identifier: Apache-2.0
"""A sweep task of mixed cases gives every case the row it gets alone (sweep.run_sweep_case), every field
but the wall time: several laws, scenario files, durations, references, stops and N(t) frequencies in one
task (several lock-step batches and cases outside them), cases that fail to configure, stop at once or are
too short to judge between good ones, the same case twice, the cases in another order, two tasks in a row
in one thread (the held trace block, the task's memo) and two tasks at once in two threads."""

from __future__ import annotations

import threading

from cases import CONFIG
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from railslip_sim.evaluation import sweep as S

# (law, scenario file, values): each a family of cases that share a structure (one batch when 4 or more)
FAMILIES = (
    ("theorem3", "ep07_sec3.yaml", {}),
    ("theorem6", "ep07_sec3.yaml", {}),
    ("pi_slip", "ep07_sec3.yaml", {}),
    ("theorem3", "ep07_sec3.yaml", {"estimator.type": "none"}),
    ("theorem3", "ep07_sec3.yaml", {"slip_profile_s_d": (0.05,)}),  # another reference
    ("theorem3", "ep07_sec3.yaml", {"duration_s": 0.62}),
    ("theorem3", "ep07_sec3.yaml", {"control_period_s": 0.002}),
    ("theorem3", "ep07_sec3.yaml", {"plant.normal_force_frequency_hz": 3.0}),  # joins the first: N(t) apart
    ("theorem3", "ep07_sec3_braking.yaml", {"stop_below_m_s": 24.0}),
    ("theorem3", "ep07_dry_to_wet.yaml", {"plant.rail_change_t_s": (0.3,)}),
    ("slip_torque_input", "ep07_sec3_torque_input.yaml", {}),
    ("theorem6", "ep07_sec3_braking.yaml", {"stop_below_m_s": 30.0}),  # below its stop at once: too short
    ("theorem3", "ep07_sec3.yaml", {"duration_s": 0.4}),  # no sample after the transient: judged an error
)

MEMBER = st.fixed_dictionaries({"seed": st.integers(0, 999), "plant.mass_kg": st.floats(18000.0, 22000.0),
                                "gains.k": st.sampled_from([200.0, 800.0, -1.0]),  # -1: fails to configure
                                "sensors.velocity_noise_m_s": st.sampled_from([0.0, 0.01])})
TASK = st.lists(st.tuples(st.integers(0, len(FAMILIES) - 1), st.lists(MEMBER, min_size=1, max_size=5)),
                min_size=2, max_size=5, unique_by=lambda f: f[0])


def _cases(task) -> list[S.SweepCase]:
    cases = []
    for family, members in task:
        law, scenario, extra = FAMILIES[family]
        for member in members:
            values = {"duration_s": 0.7, **member, **extra}
            if law == "pi_slip":
                del values["gains.k"]
            cases.append(S.SweepCase(len(cases), law, str(CONFIG / f"ep07_{law}.yaml"), str(CONFIG / scenario),
                                     tuple(values.items())))
    return cases


def _row(outcome):
    value, error = outcome
    return error, None if value is None else {k: v for k, v in value.items() if k != "wall_s"}


def _alone(case):
    try:
        return _row((S.run_sweep_case(case), ""))
    except Exception as exc:  # noqa: BLE001 - compared with the task's error text
        return _row((None, f"{type(exc).__name__}: {exc}"))


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(task=TASK, order=st.randoms(use_true_random=False))
def test_a_mixed_task_gives_every_case_its_row_alone_in_any_order_twice_and_in_two_threads(task, order):
    cases = _cases(task)
    cases += cases[::3]  # the same cases again, in the same task
    order.shuffle(cases)
    alone = [_alone(c) for c in cases]
    assert [_row(o) for o in S.run_sweep_cases(cases)] == alone
    backwards = S.run_sweep_cases(cases[::-1])  # a second task in this thread: the held block, a fresh memo
    assert [_row(o) for o in backwards[::-1]] == alone
    got: dict = {}

    def run(name, part):
        got[name] = [_row(o) for o in S.run_sweep_cases(part)]
    threads = [threading.Thread(target=run, args=(name, part)) for name, part in (("a", cases), ("b", cases[1::2]))]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert got["a"] == alone and got["b"] == alone[1::2]
