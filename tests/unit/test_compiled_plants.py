# SPDX-License-Identifier: Apache-2.0
"""The compiled plants (railslip_sim.plants.compiled) give the pure Python's traces to 1e-9, and
the pure Python is chosen by itself when numba is not there or RAILSLIP_COMPILED=0."""

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from railslip_control.runtime.parameters import load_params_file, make_law
from railslip_sim.plants import compiled
from railslip_sim.plants.protocol import rk4
from railslip_sim.scenarios.loader import load_scenario
from railslip_sim.scenarios.runner import run_closed_loop

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config"

pytestmark = pytest.mark.skipif(not compiled.AVAILABLE, reason=compiled.REASON)


def traces(scenario_file, law_file, use_compiled, duration_s=None):
    cfg = load_scenario(CONFIG / scenario_file)
    plant = cfg.make_plant()
    plant.use_compiled = use_compiled
    scenario = cfg.scenario if duration_s is None else dataclasses.replace(cfg.scenario, duration_s=duration_s)
    return plant, run_closed_loop(plant, make_law(load_params_file(CONFIG / law_file)), scenario)


def assert_same_traces(a, b):
    assert a.keys() == b.keys()
    for name in a:
        assert a[name].shape == b[name].shape, name
        np.testing.assert_allclose(a[name], b[name], rtol=1e-9, atol=1e-9, equal_nan=True, err_msg=name)


@pytest.mark.parametrize(("scenario_file", "law_file", "duration_s"), [
    ("ep07_sec3.yaml", "ep07_theorem3.yaml", None),  # the paper's Sec. 3 run, all 5 s
    ("rig_lab_stand.yaml", "rig_theorem3.yaml", 0.1),  # the PMSM rig, 2 000 steps of 50 us
])
def test_compiled_plant_gives_the_pure_traces(scenario_file, law_file, duration_s):
    plant, fast = traces(scenario_file, law_file, True, duration_s)
    # the kernel really ran (not the fallback): it answers for this plant's parameters
    assert plant.compiled_rk4(0.0, 1e-5, 1) is not None
    assert plant.compiled_derivatives(plant.t_s, plant.x, 0.0) is not None
    _, pure = traces(scenario_file, law_file, False, duration_s)
    assert len(pure["t_s"]) > 1000
    assert_same_traces(fast, pure)
    # and the run is not trivial: the slip moved and the law acted
    assert np.ptp(pure["slip"]) > 1e-3 and np.ptp(pure["torque_command_nm"]) > 0.0


def test_compiled_derivatives_equal_the_readable_rhs_off_the_trajectory():
    """Random states, commands and times, including braking, standstill and the tau = 0 plant."""
    rng = np.random.default_rng(7)
    for scenario_file in ("ep07_sec3.yaml", "ep07_sec3_torque_input.yaml", "ep07_dry_to_wet.yaml",
                          "rig_lab_stand.yaml"):
        plant = load_scenario(CONFIG / scenario_file).make_plant()
        n = len(plant.x)
        for _ in range(200):
            x = list(rng.normal(0.0, 1.0, n) * np.array([40.0, 10.0, 3e4, 10.0, 1.0, 1.0, 1.0][:n]))
            t, u = float(rng.uniform(0.0, 10.0)), float(rng.normal(0.0, 3e4))
            fast = plant.compiled_derivatives(t, x, u)
            pure = plant.rhs(t, x, u, plant.rhs_params())
            np.testing.assert_allclose(fast, pure, rtol=1e-12, atol=1e-12)


def test_use_compiled_true_without_numba_is_an_error(monkeypatch):
    plant = load_scenario(CONFIG / "ep07_sec3.yaml").make_plant()
    plant.use_compiled = True
    monkeypatch.setattr(compiled, "AVAILABLE", False)
    with pytest.raises(RuntimeError, match="use_compiled is True"):
        plant.step(0.0, 1e-3)


CHILD = """
import json, sys
if sys.argv[1] == "block":
    sys.modules["numba"] = None  # import numba now raises ImportError
sys.path.insert(0, sys.argv[2])
import dataclasses
from railslip_control.runtime.parameters import load_params_file, make_law
from railslip_sim.plants import compiled
from railslip_sim.scenarios.loader import load_scenario
from railslip_sim.scenarios.runner import run_closed_loop
cfg = load_scenario(sys.argv[2] + "/config/ep07_sec3.yaml")
tr = run_closed_loop(cfg.make_plant(), make_law(load_params_file(sys.argv[2] + "/config/ep07_theorem3.yaml")),
                     dataclasses.replace(cfg.scenario, duration_s=0.2))
print(json.dumps({"available": compiled.AVAILABLE, "enabled": compiled.ENABLED, "slip": tr["slip"].tolist()}))
"""


@pytest.mark.parametrize(("how", "env"), [("block", {}), ("allow", {"RAILSLIP_COMPILED": "0"})])
def test_pure_python_is_chosen_by_itself(how, env):
    """Without numba (its import fails) or with RAILSLIP_COMPILED=0 the plants run the pure Python,
    with the traces of the compiled run."""
    out = subprocess.run([sys.executable, "-c", CHILD, how, str(REPO)], capture_output=True, text=True,
                         timeout=120, env={**os.environ, **env}, check=True)
    child = json.loads(out.stdout.splitlines()[-1])
    assert child["available"] is (how == "allow") and child["enabled"] is False
    _, fast = traces("ep07_sec3.yaml", "ep07_theorem3.yaml", True, 0.2)
    np.testing.assert_allclose(child["slip"], fast["slip"], rtol=1e-9, atol=1e-9)



@pytest.mark.parametrize(("scenario_file", "changed"), [
    ("ep07_sec3.yaml", {"mass_kg": 60_000.0, "wheel_radius_m": 0.5}),
    ("rig_lab_stand.yaml", {"receiving_inertia_kg_m2": 0.6, "driving_radius_m": 0.04}),
])
def test_new_params_assigned_to_a_plant_are_the_ones_integrated(scenario_file, changed):
    """A plant packs its compiled parameters once and keeps them; params assigned later (with the same curve
    object, as dataclasses.replace keeps it) must be the ones integrated, not the first params' packed values
    (the EP07 bogie kept them by its curve alone, since 1f2a8c9)."""
    plant = load_scenario(CONFIG / scenario_file).make_plant()
    x0, h = list(plant.x), plant.params.plant_step_s
    assert plant.compiled_rk4(1e3, h, 10) is not None  # packs the first params
    plant.params = dataclasses.replace(plant.params, **changed)
    fast = plant.compiled_rk4(1e3, h, 10)
    np.testing.assert_allclose(fast, rk4(plant.rhs, plant.t_s, x0, 1e3, plant.rhs_params(), h, 10),
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(plant.compiled_derivatives(plant.t_s, x0, 1e3),
                               plant.rhs(plant.t_s, x0, 1e3, plant.rhs_params()), rtol=1e-12, atol=1e-12)
