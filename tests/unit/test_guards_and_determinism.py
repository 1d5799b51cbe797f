# SPDX-License-Identifier: Apache-2.0
"""Safe behaviour on bad input, the velocity band, the torque limit; determinism; parameter checks."""

import math

import numpy as np
import pytest
from cases import CONFIG, run_case

from railslip_control.laws.base import ABOVE_BAND, BELOW_BAND, INVALID_INPUT, SATURATED, TRACKING
from railslip_control.laws.settings import Gains, Limits
from railslip_control.laws.theorems import ADAPTIVE_LAWS, THEOREMS
from railslip_control.models.nominal_models import NominalModel
from railslip_control.runtime.parameters import load_params_file, make_law, validate
from railslip_sim.plants.ep07_bogie import EP07Bogie

NAN, INF = float("nan"), float("inf")
DT = 1e-3
# a consistent operating point: v = 10 m/s, s = 0.1, T_N near the equilibrium torque
GOOD = dict(omega_rad_s=17.6, v_m_s=10.0, torque_nm=40_000.0, s_d=0.1, dt_s=DT)


def make(law="theorem3", **limits):
    return ADAPTIVE_LAWS[law](NominalModel(), Gains(), Limits(**limits))


def warm(ctrl, n=5):
    for _ in range(n):
        ctrl.step(**GOOD)
    return ctrl


@pytest.mark.parametrize("law", list(ADAPTIVE_LAWS))
@pytest.mark.parametrize("field,value", [
    ("omega_rad_s", NAN), ("v_m_s", NAN), ("torque_nm", INF), ("s_d", NAN), ("v_m_s", -INF),
    ("accel_m_s2", NAN), ("s_d_rate_1_s", INF), ("dt_s", NAN),
])
def test_non_finite_input_never_gives_non_finite_command(law, field, value):
    ctrl = warm(make(law))
    theta, a, before = list(ctrl.theta), list(ctrl.a), ctrl.command_nm
    command = ctrl.step(**{**GOOD, field: value})
    assert math.isfinite(command)
    assert ctrl.status == INVALID_INPUT
    assert ctrl.theta == theta and ctrl.a == a  # adaptation frozen
    if field != "dt_s":  # ramps toward 0 at torque_ramp_nm_s
        assert abs(command) == pytest.approx(max(abs(before) - Limits().torque_ramp_nm_s * DT, 0.0))


@pytest.mark.parametrize("v", [0.0, 1e-300, -1e-12, 0.5, -0.99])
def test_below_band_no_division_and_ramp_to_guard_torque(v):
    ctrl = warm(make("theorem3", guard_torque_nm=5_000.0))
    theta = list(ctrl.theta)
    start = ctrl.command_nm
    commands = [ctrl.step(**{**GOOD, "v_m_s": v, "omega_rad_s": v / 0.625}) for _ in range(2000)]
    assert ctrl.status == BELOW_BAND
    assert ctrl.theta == theta
    assert all(math.isfinite(c) for c in commands)
    # ramps at 100 kN m/s: no step larger than 100 N m per 1 ms sample, ends at the guard torque
    steps = np.abs(np.diff([start] + commands))
    assert steps.max() <= 100.0 + 1e-9
    assert commands[-1] == pytest.approx(5_000.0)


def test_guard_torque_is_signed_as_sd_for_braking():
    ctrl = make("theorem1", guard_torque_nm=2_000.0)
    for _ in range(100):
        ctrl.step(omega_rad_s=0.95 * 0.2 / 0.625, v_m_s=0.2, torque_nm=0.0, s_d=-0.1, dt_s=DT)
    assert ctrl.command_nm == pytest.approx(-2_000.0)
    # ...but not on a locked wheel (omega = 0 at v > 0): that torque would turn it backwards
    assert ctrl.step(omega_rad_s=0.0, v_m_s=0.2, torque_nm=0.0, s_d=-0.1, dt_s=DT) == 0.0


def test_above_band():
    ctrl = warm(make("theorem6", v_max_m_s=50.0))
    ctrl.step(**{**GOOD, "v_m_s": 55.0, "omega_rad_s": 55.0 * 1.1 / 0.625})
    assert ctrl.status == ABOVE_BAND


def test_reentry_restarts_the_command_filter_at_t_nd():
    ctrl = warm(make("theorem3"))
    ctrl.step(**{**GOOD, "v_m_s": 0.5})
    ctrl.step(**GOOD)
    assert ctrl.status in (TRACKING, SATURATED)
    # after the restart z = T_Nd and one filter step keeps z = T_Nd when T_Nd does not move
    assert ctrl.filter_state == pytest.approx(ctrl.t_nd)


@pytest.mark.parametrize("law", THEOREMS)
def test_saturation_clips_and_freezes_adaptation(law):
    ctrl = make(law, torque_max_nm=1_000.0)
    ctrl.step(**GOOD)
    theta, a = list(ctrl.theta), list(ctrl.a)
    command = ctrl.step(**{**GOOD, "s_d": 0.3})
    assert abs(command) == 1_000.0
    assert ctrl.status == SATURATED
    assert ctrl.theta == theta and ctrl.a == a


def test_closed_loop_braking_through_the_band_edge_stays_finite():
    """Brake from 6 m/s at s_d = -0.1 (Theorem 6, which holds the slip down to ~2 m/s): the
    vehicle slows below v_min = 1 m/s, the controller leaves the band and ramps the torque to 0;
    nothing non-finite anywhere."""
    traces, _, ctrl = run_case("theorem6", "ep07_sec3_braking.yaml",
                               scenario_overrides={"initial_velocity_m_s": 6.0, "duration_s": 4.5})
    command = traces["torque_command_nm"]
    assert np.all(np.isfinite(command))
    assert ctrl.status == BELOW_BAND
    assert traces["tracking"][0] == 1.0 and traces["tracking"][-1] == 0.0
    exit_k = int(np.argmax(traces["tracking"] == 0.0))
    assert traces["velocity_m_s"][exit_k] == pytest.approx(1.0, abs=0.05)  # left at v_min
    ramp = np.diff(command[exit_k - 1:])
    assert np.all(ramp >= 0.0) and np.all(ramp <= 100.0 + 1e-9)  # 100 kN m/s toward 0 from below
    k_zero = exit_k + int(np.ceil(abs(command[exit_k - 1]) / 100.0))
    assert k_zero < command.size and np.all(command[k_zero:] == 0.0)


def test_same_seed_identical_traces_other_seed_differs():
    noisy = {"sensors.velocity_noise_m_s": 0.002, "sensors.wheel_speed_quantum_rad_s": 0.001,
             "duration_s": 1.0}
    a, _, _ = run_case("theorem6", scenario_overrides={**noisy, "seed": 7})
    b, _, _ = run_case("theorem6", scenario_overrides={**noisy, "seed": 7})
    c, _, _ = run_case("theorem6", scenario_overrides={**noisy, "seed": 8})
    for name in a:
        np.testing.assert_array_equal(a[name], b[name])
    assert not np.array_equal(a["torque_command_nm"], c["torque_command_nm"])


def test_plant_rejects_non_finite_command():
    plant = EP07Bogie()
    with pytest.raises(ValueError, match="non-finite torque"):
        plant.step(NAN, DT)


def test_parameter_validation_names_the_problem(tmp_path):
    assert validate({"gains.k": -1.0}) == ["gains.k must be > 0 1/s; got -1.0"]
    # a dimensionless one (unit "-") without a stray "-" (was "s_d must be >= -0.5 -; got ...",
    # and the player's "rate must be > 0 -; got 0.0")
    assert validate({"s_d": -2.0}) == ["s_d must be >= -0.5; got -2.0"]
    assert "gains.gamma must be a list of 3 numbers" in validate({"gains.gamma": (1.0, 2.0)})[0]
    assert "law must be one of" in validate({"law": "theorem7"})[0]
    assert "v_max_m_s" in validate({"limits.v_min_m_s": 70.0})[0]  # cross-check via dataclasses
    assert validate({"gains.k": 300.0}) == []
    bad = tmp_path / "bad.yaml"
    bad.write_text("railslip_controller:\n  ros__parameters:\n    gains: {sigma: .nan}\n")
    with pytest.raises(ValueError, match="gains.sigma must be finite"):
        load_params_file(bad)
    with pytest.raises(ValueError, match="unknown parameter 'seed'"):  # a scenario file: /** reaches the controller
        load_params_file(CONFIG / "ep07_sec3.yaml")
    with pytest.raises(ValueError, match="no section for /railslip_controller"):
        bad.write_text("railslip_simulator:\n  ros__parameters: {seed: 1}\n")
        load_params_file(bad)
    with pytest.raises(ValueError, match="cannot read"):
        load_params_file(tmp_path / "missing.yaml")


def test_every_config_file_loads():
    from railslip_msgs_py.contract.parameters import read_params_files
    from railslip_sim.scenarios.loader import load_scenario

    controllers = scenarios = 0
    bases = ("ep07_controller.yaml", "rig_controller.yaml")
    for path in sorted(CONFIG.rglob("*.yaml")):
        if path.parent.name in ("sweeps", "can"):  # sweep definitions; the CAN gateway's (test_gateways_docs)
            continue
        text = path.read_text()
        assert text.count("\n/**:\n") + text.startswith("/**:\n") == 1, f"{path.name}: one '/**:' section"
        if "law" in read_params_files(path, node="railslip_controller", base_dir=CONFIG):  # a controller's file
            law = make_law(load_params_file(path))
            assert path.parent != CONFIG or path.name in (f"ep07_{law.name}.yaml", f"rig_{law.name}.yaml", *bases)
            controllers += 1
        else:
            load_scenario(path)
            scenarios += 1
    # EP07: 8 laws + 2 saturation-aware + 3 baselines, rig: 6, 2 bases; scenarios: 9 + 7 in suite/, the
    # noise and adhesion-loss sets
    assert controllers >= 21 and scenarios >= 16
