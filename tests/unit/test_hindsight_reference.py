# SPDX-License-Identifier: Apache-2.0
"""The hindsight-optimal reference (railslip_sim/evaluation/hindsight.py): it scores a command
sequence as the runner and the suite do, its gradient is the discrete plant's, its optimum is never
below a start, and on a constant rail it finds the known answer (hold the peak s_max)."""

from __future__ import annotations

import numpy as np
import pytest

from railslip_sim.evaluation import hindsight as H
from railslip_sim.evaluation.adhesion_loss import _ExactModelOracle, _OracleReference, window_utilisation
from railslip_sim.plants.ep07_bogie import EP07Bogie, EP07BogieParams
from railslip_sim.scenarios.runner import Scenario, run_closed_loop

pytest.importorskip("numba")

T_MAX = 80_000.0


class _Cfg:  # what HindsightProblem.score reads of a loaded scenario
    def __init__(self, params, scenario):
        self.plant, self.scenario, self._params = params, scenario, params

    def make_plant(self):
        plant = EP07Bogie(self._params)
        plant.reset(self.scenario.v0_m_s, self.scenario.s0)
        return plant


def _case(duration_s=1.2, **kw):
    params = EP07BogieParams(**kw)
    return _Cfg(params, Scenario(duration_s=duration_s, v0_m_s=10.0, s0=0.05))


def _oracle_commands(cfg):
    plant = cfg.make_plant()
    from railslip_control.runtime.parameters import load_params_file, make_law, make_estimator
    from railslip_control.paths import config_dir

    values = load_params_file(config_dir() / "ep07_theorem3_cfb.yaml")
    law = make_law(values)
    traces = run_closed_loop(plant, _ExactModelOracle(plant, law.model, T_MAX), cfg.scenario,
                             estimator=make_estimator(values), supervisor=_OracleReference(plant))
    return traces


def test_the_problem_scores_a_command_sequence_as_the_runner_and_the_suite_do():
    from railslip_sim.plants.ep07_bogie import RailChange
    from railslip_control.models.adhesion import AdhesionCurve59

    cfg = _case(duration_s=1.0, rail_changes=(RailChange(0.6, AdhesionCurve59(0.15, 0.06)),))
    rng = np.random.default_rng(3)
    u = np.clip(35_000.0 + np.cumsum(rng.normal(0.0, 2_000.0, 1000)), -T_MAX, T_MAX)
    problem = H.HindsightProblem(cfg.make_plant(), 1000, 1e-3, T_MAX)
    scored = problem.score(u, cfg)
    assert problem.utilisation(u) == pytest.approx(scored["utilisation_run"], abs=1e-12)
    assert scored["utilisation_run"] == window_utilisation(scored["traces"], 0.5)
    with pytest.raises(ValueError):
        problem.utilisation(u[:-1])


@pytest.mark.parametrize("kappa", [2.0, 2.5])
def test_the_gradient_is_the_discrete_plants(kappa):
    from railslip_sim.plants.ep07_bogie import RailChange
    from railslip_control.models.adhesion import AdhesionCurve59

    cfg = _case(duration_s=1.0, adhesion=AdhesionCurve59(0.34, 0.096, kappa),
                rail_changes=(RailChange(0.55, AdhesionCurve59(0.2, 0.06, kappa)),))
    problem = H.HindsightProblem(cfg.make_plant(), 1000, 1e-3, T_MAX)
    u = np.full(1000, 45_000.0)  # spins the wheel on the wet rail: the falling side, far from linear
    adjoint, fd = H.check_gradient(problem, u, [300, 520, 560, 700, 990], k0=200, step_nm=0.05)
    np.testing.assert_allclose(adjoint, fd, rtol=2e-3, atol=1e-12)
    assert np.all(np.abs(adjoint) > 0)


@pytest.mark.parametrize("plant", ["no torque lag", "a rail change with its own kappa"])
def test_the_problem_is_the_plant_without_a_torque_lag_and_with_a_rail_of_another_kappa(plant):
    """Two plants the reference accepts and used to model wrongly: tau = 0 (T_N = gamma T_z from the period's
    start, as EP07Bogie.before_step sets it; the reference held T_N at its start value, so no command reached
    the plant: 0.81 against the runner's 0.006) and a rail change whose curve has another kappa (the reference
    took the first curve's for every period: 0.0126 against 0.0248). Scored as the runner scores them, and
    the gradient is the discrete plant's."""
    from railslip_sim.plants.ep07_bogie import RailChange
    from railslip_control.models.adhesion import AdhesionCurve59

    kw = {"torque_lag_s": 0.0} if plant == "no torque lag" else {
        "rail_changes": (RailChange(0.6, AdhesionCurve59(0.15, 0.06, 1.5)),)}
    cfg = _case(duration_s=1.0, **kw)
    rng = np.random.default_rng(3)
    u = np.clip(35_000.0 + np.cumsum(rng.normal(0.0, 2_000.0, 1000)), -T_MAX, T_MAX)
    problem = H.HindsightProblem(cfg.make_plant(), 1000, 1e-3, T_MAX)
    assert problem.utilisation(u) == pytest.approx(problem.score(u, cfg)["utilisation_run"], abs=1e-12)
    adjoint, fd = H.check_gradient(problem, np.full(1000, 30_000.0), [300, 520, 620, 700, 990], k0=200,
                                   step_nm=0.05)
    np.testing.assert_allclose(adjoint, fd, rtol=2e-3, atol=1e-12)
    assert np.all(np.abs(adjoint) > 0)


def test_on_a_constant_rail_the_optimum_holds_the_peak():
    cfg = _case(duration_s=1.0)
    problem = H.HindsightProblem(cfg.make_plant(), 1000, 1e-3, T_MAX)
    oracle = np.asarray(_oracle_commands(cfg)["torque_command_nm"])
    low = 0.97 * oracle  # 3 % less torque than the peak needs: the wheel settles on the rising side
    res = H.optimise(problem, {"below the peak": low}, window_s=(0.0, None), blocks=(20, 5), max_iter=80)
    assert res.start_utilisations["below the peak"] < 0.99
    assert res.utilisation == pytest.approx(problem.utilisation(res.commands_nm), abs=1e-12)
    assert np.all(np.abs(res.commands_nm) <= T_MAX)
    traces = problem.score(res.commands_nm, cfg)["traces"]
    t, s = traces["t_s"], traces["slip"]
    assert res.utilisation > 0.9999
    assert np.max(np.abs(s[t >= 0.5] - 0.096)) < 0.01  # the known answer: the peak, held


def test_the_optimum_is_never_below_any_start():
    cfg = _case(duration_s=0.8)
    problem = H.HindsightProblem(cfg.make_plant(), 800, 1e-3, T_MAX)
    oracle = np.asarray(_oracle_commands(cfg)["torque_command_nm"])
    constant = np.full(800, cfg.make_plant().x[2])  # the start's equilibrium torque: slip 0.05, ~80 %
    starts = {"constant": constant, "oracle": oracle, "spin": np.full(800, T_MAX)}
    for blocks, iters in (((40,), 2), ((40, 1), 3)):  # too few iterations to refine: the starts decide
        res = H.optimise(problem, starts, window_s=(0.3, None), blocks=blocks, max_iter=iters)
        assert res.start_utilisations["constant"] < 0.85
        assert res.utilisation >= max(res.start_utilisations.values()) == res.start_utilisations["oracle"]
        assert res.utilisation == pytest.approx(problem.utilisation(res.commands_nm), abs=1e-12)
        assert [lv.start for lv in res.levels][:3] == ["constant", "oracle", "spin"]


def test_the_reference_refuses_what_it_does_not_model():
    from railslip_sim.plants.ep07_bogie import POLACH_TYPE

    cfg = _case(speed_dependence=POLACH_TYPE)
    with pytest.raises(ValueError, match="speed_dependence"):
        H.HindsightProblem(cfg.make_plant(), 100, 1e-3, T_MAX)


def test_the_playback_holds_its_last_command():
    law = H.CommandPlayback([1.0, 2.0], model=None)
    assert [law.step(0, 1, 0, 0.1, 1e-3) for _ in range(3)] == [1.0, 2.0, 2.0]


PROBE = """
import numpy as np
from railslip_sim.evaluation import hindsight as H
pv = np.array([0.625, 60.0, 2e4, 196133.0, 0.1, 2.0, 0.3, 1.0, 0.34, 0.096, 2.0, 0.0, 0.5, 5.0, 1.0])
n, x = 5, np.array([17.0, 10.0, 30000.0, 0.0])
print(repr(H._rollout(x, 0.0, 0, np.full(n, 3e4), np.full(n, 0.34), np.full(n, 0.096), np.full(n, 2.0), np.ones(n),
                      1e-4, 10, 1e-3, pv, np.linspace(0, 9600, 81), np.linspace(0, 1e5, 101), False,
                      np.empty((0, 3, 3)), np.empty((0, 3)), np.empty((0, 3)), np.empty((1, 3)))))
"""


def test_a_change_to_the_compiled_plant_is_not_hidden_by_the_references_cache(tmp_path):
    """The reference's rollout compiles the plant's compiled functions (compiled.py) into its own code, and
    numba's cache checks only the cached function's own file: after compiled.py changed (here N(t) doubled),
    a cache made before ran the old plant (273 839 N against 344 937 N). Its cache is named after both
    sources now, so the change recompiles it. (Copies of the two modules, in their own cache folder.)"""
    import os
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    repo = Path(__file__).resolve().parents[2]
    for f in ("railslip_sim/__init__.py", "railslip_sim/plants/__init__.py", "railslip_sim/plants/compiled.py",
              "railslip_sim/evaluation/__init__.py", "railslip_sim/evaluation/hindsight.py"):
        (tmp_path / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(repo / f, tmp_path / f)

    def probe(cache):
        env = {**os.environ, "PYTHONPATH": str(tmp_path), "NUMBA_CACHE_DIR": str(tmp_path / cache)}
        out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, env=env, check=True,
                             timeout=300, cwd=tmp_path)
        return float(out.stdout.split()[-1])

    before = probe("cache")
    source = tmp_path / "railslip_sim/plants/compiled.py"
    text = source.read_text()
    assert text.count("    return p[E_N0] * (1.0 + p[E_OSC]") == 1
    source.write_text(text.replace("    return p[E_N0] * (1.0 + p[E_OSC]", "    return 2.0 * p[E_N0] * (1.0 + p[E_OSC]"))
    after, fresh = probe("cache"), probe("fresh_cache")
    assert after == fresh != before
