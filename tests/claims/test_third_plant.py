# SPDX-License-Identifier: Apache-2.0
"""Adding a plant is one module + one registry line + one config: the test-only rigid axle
(tests/rigid_axle_plant.py, tests/rigid_axle.yaml) runs in the offline runner and the suite with
no other change (the simulator node over DDS: tests/dds/test_namespaced_parameters.py)."""

import math

import numpy as np
import pytest
import rigid_axle_plant
import yaml
from cases import CONFIG, TESTS

from railslip_control.runtime.parameters import load_params_file, make_law
from railslip_sim.evaluation.suite import run_case, run_configured
from railslip_sim.scenarios.loader import load_scenario
from railslip_sim.scenarios.runner import run_closed_loop

SCENARIO = TESTS / "rigid_axle.yaml"


def test_the_runner_holds_the_slip_on_the_rigid_axle():
    """The torque-input law of the paper (tau = 0) holds s_d = 0.1 on a plant with no torque lag."""
    cfg = load_scenario(SCENARIO)
    assert cfg.entry is rigid_axle_plant.ENTRY and cfg.plant.adhesion.mu_max == 0.3  # the file's, not the default
    traces = run_closed_loop(cfg.make_plant(), make_law(load_params_file(CONFIG / "ep07_slip_torque_input.yaml")), cfg.scenario)
    late = traces["t_s"] >= 1.0
    assert np.max(np.abs(traces["slip"][late] - 0.1)) < 0.01
    # no torque lag: the plant's torque is the command held over the period
    np.testing.assert_array_equal(traces["torque_nm"][1:], traces["torque_command_nm"][:-1])


def test_the_suite_runs_it_and_uses_its_ideal_stopping_distance(tmp_path):
    traction = run_case("slip_torque_input", SCENARIO)
    assert traction.verdict == "stable" and math.isnan(traction.stopping_extension)
    doc = yaml.safe_load(SCENARIO.read_text())
    doc["/**"]["ros__parameters"].update(initial_velocity_m_s=8.0, initial_slip=-0.05, slip_profile_s_d=[-0.096],
                                         stop_below_m_s=5.0, duration_s=3.0)
    braking = tmp_path / "braking.yaml"
    braking.write_text(yaml.safe_dump(doc))
    # the controller is told its drive's lag, as docs/parameters.md says (limits.drive_lag_s): the
    # EP07 file's 0.3 s makes the braking safety look ~0.2 s ahead on a drive that has no lag, and
    # its counter-torque then releases every braking torque early (no stop within 3 s)
    values = {**load_params_file(CONFIG / "ep07_slip_torque_input.yaml"), "limits.drive_lag_s": 0.0}
    result = run_configured("slip_torque_input", values, load_scenario(braking), braking.stem)
    # the ideal is the closed form (v0^2 - v_stop^2) / (2 mu_max g) = 6.63 m; the torque-input law
    # brings the slip from -0.05 to the peak in ~20 ms and holds it there, so the run is at most 3 %
    # longer (1.0 % seen: the start's 20 ms of a 1.02 s stop)
    ideal = (8.0**2 - 5.0**2) / (2 * 0.3 * 9.80665)
    assert rigid_axle_plant.ideal_stopping_distance(load_scenario(braking).plant, 8.0, 5.0) == pytest.approx(ideal)
    assert result.verdict == "stable" and 0.0 < result.stopping_extension < 0.03
