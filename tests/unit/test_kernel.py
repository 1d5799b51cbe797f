# SPDX-License-Identifier: Apache-2.0
"""The compiled closed-loop kernel (railslip_sim.scenarios.kernel) against the readable loop of
run_closed_loop: the same traces (to 1e-9; bit for bit where checked) and the same final state of
plant, sensors, estimator and law, for the shipped pipelines and for random sensor, law, rail and
reference settings; the readable loop where the kernel does not cover a run, and without numba."""

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from railslip_control.runtime.parameters import load_params_file, make_estimator, make_law, make_supervisor
from railslip_sim.plants import compiled
from railslip_sim.plants.ep07_bogie import EP07Bogie, EP07BogieParams, RailChange
from railslip_sim.plants.sensors import SensorModel
from railslip_control.models.adhesion import AdhesionCurve59
from railslip_sim.scenarios import kernel as K
from railslip_sim.scenarios.loader import build_scenario, load_scenario
from railslip_sim.scenarios.runner import Scenario, SlipProfile, loop_path, run_closed_loop

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config"

pytestmark = pytest.mark.skipif(not compiled.AVAILABLE, reason=compiled.REASON)


def both(make, scenario):
    """(kernel traces, readable traces, kernel objects, readable objects); make() -> (plant, law, est, sup)."""
    out = []
    for kernel in (True, False):
        plant, law, est, sup = make()
        tr = run_closed_loop(plant, law, scenario, estimator=est, supervisor=sup, kernel=kernel)
        out.append((tr, (plant, law, est, sup)))
    return out[0][0], out[1][0], out[0][1], out[1][1]


def assert_same(fast, slow):
    assert fast.keys() == slow.keys()
    for name in fast:
        assert fast[name].shape == slow[name].shape, name
        np.testing.assert_allclose(fast[name], slow[name], rtol=1e-9, atol=1e-9, equal_nan=True, err_msg=name)


def law_state(law):
    keys = ("command_nm", "output_nm", "status", "s", "error", "t_nd", "restarts", "_in_band", "_omega_rate", "lock_release")
    out = {k: getattr(law, k) for k in keys}
    out.update({k: getattr(law, k) for k in ("theta", "a", "integral") if hasattr(law, k)})
    if hasattr(law, "loop"):
        out["filter"] = law.loop.filter_state
    return out


def assert_same_state(objs_k, objs_r):
    (pk, lk, ek, _), (pr, lr, er, _) = objs_k, objs_r
    np.testing.assert_allclose(pk.x, pr.x, rtol=1e-9)
    assert (pk.t_s, pk.command_nm) == pytest.approx((pr.t_s, pr.command_nm), rel=1e-9)
    assert pk.rng.random() == pr.rng.random()  # the noise generator advanced alike
    if hasattr(pk, "sensor_chain"):  # the outlier generator advanced alike too
        assert pk.sensor_chain.outlier_rng.random() == pr.sensor_chain.outlier_rng.random()
        np.testing.assert_allclose(np.reshape(pk.sensor_chain.delay_line, (-1, 2)),
                                   np.reshape(pr.sensor_chain.delay_line, (-1, 2)), rtol=1e-12)
    else:
        assert pk.last_currents == pytest.approx(pr.last_currents, rel=1e-12)
    a, b = law_state(lk), law_state(lr)
    assert a.keys() == b.keys()
    for k in a:
        assert np.allclose(a[k], b[k], rtol=1e-9, equal_nan=True) if not isinstance(a[k], str) else a[k] == b[k], k
    if ek is not None:
        assert (ek.running, ek.resets, ek.rejected, ek.status) == (er.running, er.resets, er.rejected, er.status)
        np.testing.assert_allclose(ek.state(), er.state(), rtol=1e-9, equal_nan=True)


def configured(scenario_file, law_file, duration_s):
    cfg = load_scenario(CONFIG / scenario_file)
    values = load_params_file(CONFIG / law_file)

    def make():
        return cfg.make_plant(), make_law(values), make_estimator(values), make_supervisor(values)
    return make, dataclasses.replace(cfg.scenario, duration_s=duration_s)


@pytest.mark.parametrize(("scenario_file", "law_file", "duration_s"), [
    ("ep07_sec3.yaml", "ep07_theorem3.yaml", 5.0),  # the Sec. 3 run, all of it, with the shipped Kalman stage
    ("ep07_sec3.yaml", "ep07_pi_slip.yaml", 1.0),
    ("ep07_sec3.yaml", "ep07_theorem6.yaml", 1.0),
    ("ep07_dry_to_wet.yaml", "ep07_theorem3.yaml", 1.5),
    ("ep07_sec3_braking.yaml", "ep07_theorem3.yaml", 1.0),
    ("rig_lab_stand.yaml", "rig_theorem3.yaml", 0.1),  # the PMSM rig: 2 000 steps of 50 us
    ("rig_past_peak.yaml", "rig_theorem6.yaml", 0.1),
])
def test_kernel_gives_the_readable_traces_of_the_shipped_pipelines(scenario_file, law_file, duration_s):
    make, scenario = configured(scenario_file, law_file, duration_s)
    assert K.coverage(*make()) is None
    fast, slow, ok, orr = both(make, scenario)
    assert fast["t_s"].size == slow["t_s"].size > 900
    assert_same(fast, slow)
    for name in ("slip", "torque_command_nm", "slip_estimated"):  # bit for bit on these runs
        assert np.array_equal(fast[name], slow[name], equal_nan=True), name
    assert_same_state(ok, orr)
    assert np.ptp(slow["slip"]) > 1e-3 and np.ptp(slow["torque_command_nm"]) > 0.0


LAWS = ("theorem1", "theorem2", "theorem3", "theorem4", "theorem5", "theorem6", "slip_torque_input",
        "slip_velocity_torque_input", "pi_slip")


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(law=st.sampled_from(LAWS), estimator=st.sampled_from(["none", "kalman", None]),
       seed=st.integers(0, 2**31), noise=st.tuples(*[st.sampled_from([0.0, 0.002, 0.02])] * 4),
       band=st.sampled_from([0.0, 5.0, 50.0]), encoder=st.sampled_from([0.0, 4096.0]),
       delay=st.sampled_from([0.0, 0.0035]), outliers=st.sampled_from([0.0, 0.05]),
       accel=st.sampled_from([0.0, 0.05]), lag=st.sampled_from([0.0, 0.3]), braking=st.booleans(),
       rail_change=st.booleans(), speed_dependence=st.booleans(), v0=st.sampled_from([1.5, 3.0, 12.0]),
       gain_scale=st.sampled_from([1.0, 30.0]), vref=st.sampled_from([0.0, 10.0]), vfilter=st.sampled_from([0.0, 20.0]))
def test_kernel_equals_the_readable_loop_on_random_settings(law, estimator, seed, noise, band, encoder, delay,
                                                            outliers, accel, lag, braking, rail_change,
                                                            speed_dependence, v0, gain_scale, vref, vfilter):
    values = load_params_file(CONFIG / f"ep07_{law}.yaml")
    values["gains.k"] = values["gains.k"] * gain_scale  # large gains: the clip and the restarts
    values["gains.adaptation_reference_speed_m_s"] = vref
    values["gains.velocity_filter_hz"] = vfilter
    if estimator is not None:
        values["estimator.type"] = estimator
        values["estimator.accel_noise_m_s2"] = accel
        values["estimator.velocity_delay_s"] = delay
    sensors = SensorModel(wheel_speed_noise_rad_s=noise[0], wheel_speed_noise_relative=noise[1],
                          velocity_noise_m_s=noise[2], velocity_noise_relative=noise[3],
                          wheel_speed_noise_band_hz=band, velocity_noise_band_hz=band, encoder_pulses_per_rev=encoder,
                          velocity_delay_s=delay, outlier_probability=outliers, outlier_relative=0.1,
                          accel_noise_m_s2=accel, wheel_speed_quantum_rad_s=0.01 if encoder == 0.0 else 0.0)
    params = EP07BogieParams(
        torque_lag_s=lag, speed_dependence="curtius_kniffler" if speed_dependence else "none",
        rail_changes=(RailChange(0.1, AdhesionCurve59(0.12, 0.05, 2.0)), RailChange(0.25, AdhesionCurve59(0.3, 0.09, 2.0)))
        if rail_change else ())
    scenario = Scenario(duration_s=0.4, v0_m_s=v0, s0=-0.03 if braking else 0.05,
                        slip_profile=SlipProfile(((0.0, -0.05), (0.2, -0.12)) if braking else ((0.05, 0.02), (0.3, 0.1))),
                        stop_below_m_s=1.2 if braking else None)

    def make():
        est = make_estimator(values) if estimator is not None else None
        return (EP07Bogie(params, sensors, seed=seed), make_law(values), est,
                make_supervisor(values) if est is not None else None)

    def plant_reset(objs):
        objs[0].reset(v0_m_s=v0, s0=scenario.s0)
        return objs

    assert K.coverage(*make()) is None
    fast, slow, ok, orr = both(lambda: plant_reset(make()), scenario)
    assert_same(fast, slow)
    assert_same_state(ok, orr)


def test_the_readable_loop_runs_where_the_kernel_does_not_cover_and_says_why():
    cfg = load_scenario(CONFIG / "ep07_sec3.yaml")
    values = load_params_file(CONFIG / "ep07_theorem3_cfb.yaml")  # the saturation-aware law: not in the kernel
    law = make_law(values)
    why = K.coverage(cfg.make_plant(), law)
    assert why is not None and law.name in why
    assert loop_path(cfg.make_plant(), law).startswith("readable loop: ")
    assert loop_path(cfg.make_plant(), make_law(load_params_file(CONFIG / "ep07_theorem3.yaml"))).startswith(
        "compiled closed-loop kernel")
    with pytest.raises(ValueError, match="does not cover"):
        run_closed_loop(cfg.make_plant(), law, dataclasses.replace(cfg.scenario, duration_s=0.01), kernel=True)
    short = dataclasses.replace(cfg.scenario, duration_s=0.2)
    a = run_closed_loop(cfg.make_plant(), make_law(values), short)  # auto: the readable loop
    b = run_closed_loop(cfg.make_plant(), make_law(values), short, kernel=False)
    assert all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)


def test_stages_and_settings_the_kernel_does_not_have_send_the_run_to_the_readable_loop(monkeypatch):
    cfg = load_scenario(CONFIG / "ep07_sec3.yaml")
    values = load_params_file(CONFIG / "ep07_theorem3.yaml")
    for name, value in (("gains.k_reference_speed_m_s", 10.0), ("gains.harmonic_hz", 2.0),
                        ("gains.command_lowpass_hz", 50.0)):
        why = K.coverage(cfg.make_plant(), make_law({**values, name: value}), make_estimator(values))
        assert why is not None and name in why, (name, why)
    monkeypatch.setitem(K._KNOWN_FIELDS, "SensorModel", K._KNOWN_FIELDS["SensorModel"][:-1])  # a new field
    why = K.coverage(cfg.make_plant(), make_law(values), make_estimator(values))
    assert why is not None and "SensorModel.outlier_relative" in why
    short = dataclasses.replace(cfg.scenario, duration_s=0.2)
    a = run_closed_loop(cfg.make_plant(), make_law(values), short, estimator=make_estimator(values))
    b = run_closed_loop(cfg.make_plant(), make_law(values), short, estimator=make_estimator(values), kernel=False)
    assert all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)


@pytest.mark.parametrize(("block_numba", "reason"), [(False, "RAILSLIP_COMPILED=0"), (True, "numba not importable")])
def test_without_numba_or_with_railslip_compiled_0_the_readable_loop_runs(block_numba, reason):
    code = (
        "import json, sys; sys.path.insert(0, sys.argv[1]);"
        + ("sys.modules['numba'] = None;" if block_numba else "") +
        "from railslip_sim.scenarios import kernel as K;"
        "from railslip_sim.scenarios.runner import run_closed_loop;"
        "from railslip_sim.scenarios.loader import load_scenario;"
        "from railslip_control.runtime.parameters import load_params_file, make_law;"
        "import dataclasses;"
        "cfg = load_scenario(sys.argv[1] + '/config/ep07_sec3.yaml');"
        "law = make_law(load_params_file(sys.argv[1] + '/config/ep07_theorem3.yaml'));"
        "why = K.coverage(cfg.make_plant(), law);"
        "tr = run_closed_loop(cfg.make_plant(), law, dataclasses.replace(cfg.scenario, duration_s=0.3));"
        "print(json.dumps([why, tr['slip'].tolist(), tr['torque_command_nm'].tolist()]))")
    env = {**os.environ, "RAILSLIP_COMPILED": "1" if block_numba else "0"}
    out = subprocess.run([sys.executable, "-c", code, str(REPO)], env=env, capture_output=True, text=True, check=True)
    why, slip, torque = json.loads(out.stdout)
    assert why.startswith(reason)
    cfg = load_scenario(CONFIG / "ep07_sec3.yaml")
    fast = run_closed_loop(cfg.make_plant(), make_law(load_params_file(CONFIG / "ep07_theorem3.yaml")),
                           dataclasses.replace(cfg.scenario, duration_s=0.3), kernel=True)
    np.testing.assert_allclose(fast["slip"], slip, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(fast["torque_command_nm"], torque, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("law_file", ["ep07_pi_slip.yaml", "ep07_slip_torque_input.yaml"])
def test_kernel_equals_the_readable_loop_where_the_braking_envelope_acts(law_file):
    """The braking safety's envelope (limits.brake_envelope, on in these configs) and its closed-form
    fall (counter_drop_rad_s, mirrored in the kernel): braking from 4 m/s on the wet rail of
    braking_low_adhesion, where the envelope limits the braking torque (the same run without it differs)."""
    cfg = load_scenario(CONFIG / "suite" / "braking_low_adhesion.yaml")
    scenario = dataclasses.replace(cfg.scenario, duration_s=1.5, v0_m_s=4.0)
    runs = {}
    for envelope in (True, False):
        values = {**load_params_file(CONFIG / law_file), "limits.brake_envelope": envelope}

        def make():
            plant = cfg.make_plant()
            plant.reset(v0_m_s=4.0, s0=cfg.scenario.s0)
            return plant, make_law(values), make_estimator(values), make_supervisor(values)
        assert K.coverage(*make()) is None
        runs[envelope] = both(make, scenario)
    fast, slow, ok, orr = runs[True]
    assert_same(fast, slow)
    assert_same_state(ok, orr)
    assert not np.array_equal(slow["torque_command_nm"], runs[False][1]["torque_command_nm"])  # it acted


@pytest.mark.parametrize(("law_file", "sensors"), [
    ("ep07_theorem3.yaml", SensorModel(velocity_noise_m_s=0.01)),
    ("ep07_pi_slip.yaml", SensorModel(velocity_noise_m_s=0.01)),
    ("ep07_theorem3.yaml", SensorModel(encoder_pulses_per_rev=4096.0)),  # floor() of the angle
    ("ep07_pi_slip.yaml", SensorModel(wheel_speed_quantum_rad_s=0.01)),  # round() of the reading
])
def test_a_plant_state_the_rk4_cannot_hold_gives_the_same_traces_both_ways(law_file, sensors):
    """A wheel inertia of 1e-9 kg m^2 (a valid plant.wheel_inertia_kg_m2): omega overflows within two periods.
    The readable loop gives the kernel's traces bit for bit, non-finite from there on (a "lost" run), and the
    same final state. Its look-up table, encoder and quantiser once raised on the non-finite omega (int(nan):
    "cannot convert float NaN to integer"), so such a case failed with that error on the readable loop, and
    the kernel took int() of it, which is undefined in compiled code."""
    values = load_params_file(CONFIG / law_file)

    def make():
        plant = EP07Bogie(EP07BogieParams(wheel_inertia_kg_m2=1e-9), sensors, seed=3)
        plant.reset(v0_m_s=10.0, s0=0.05)
        return plant, make_law(values), make_estimator(values), make_supervisor(values)
    fast, slow, objs_k, objs_r = both(make, Scenario(duration_s=0.03))
    assert fast.keys() == slow.keys()
    for name in fast:
        assert np.array_equal(fast[name], slow[name], equal_nan=True), name
    assert_same_state(objs_k, objs_r)
    assert fast["t_s"].size == 30 and not np.isfinite(fast["wheel_speed_rad_s"][-1])


def test_a_diverging_pmsm_rig_gives_the_same_traces_both_ways():
    """The PMSM rig with a driving inertia of 1e-12 kg m^2: its speed goes non-finite at once, and its speed
    quantiser (on by default) then read -9.2e16 rad/s in the kernel (int() of NaN, undefined) while the readable
    loop raised "cannot convert float NaN to integer". Now both give the same traces bit for bit."""
    cfg = load_scenario(CONFIG / "rig_lab_stand.yaml")
    cfg = build_scenario({**cfg.values, "rig.driving_inertia_kg_m2": 1e-12, "duration_s": 0.002})
    values = load_params_file(CONFIG / "rig_theorem3.yaml")
    fast, slow, objs_k, objs_r = both(lambda: (cfg.make_plant(), make_law(values), make_estimator(values),
                                               make_supervisor(values)), cfg.scenario)
    assert cfg.plant.speed_quantum_rad_s > 0.0 and fast["t_s"].size == 40
    for name in fast:
        assert np.array_equal(fast[name], slow[name], equal_nan=True), name
    assert np.isnan(fast["wheel_speed_measured_rad_s"][-1])
