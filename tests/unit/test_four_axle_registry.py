# SPDX-License-Identifier: Apache-2.0
"""The four-axle plant in the plant registry (issue 17): ``plant_type: four_axle`` through the
scenario loader, the plant protocol's N-axle view (a single-axle plant is N = 1), and the shipped
scenario files holding the offline scenarios' data."""

from __future__ import annotations

import math

import pytest

from railslip_sim.plants.ep07_bogie import EP07Bogie
from railslip_sim.plants.four_axle import AXLES, FourAxleLocomotive
from railslip_sim.plants.registry import plant_entry
from railslip_sim.scenarios import four_axle as F
from railslip_sim.scenarios.loader import build_scenario, load_scenario
from railslip_control.paths import config_dir


def test_the_registry_knows_the_four_axle_plant_and_its_axle_count():
    entry = plant_entry("four_axle")
    assert entry.plant_class is FourAxleLocomotive and entry.axles == AXLES == 4 and entry.group == "loco"
    assert plant_entry("ep07").axles == 1 and plant_entry("pmsm_rig").axles == 1


@pytest.mark.parametrize("name", ["dry_full", "wet_patch"])
def test_the_shipped_scenario_files_are_the_offline_scenarios(name):
    cfg = load_scenario(config_dir() / "four_axle" / f"{name}.yaml")
    sc = F.SCENARIOS[name]
    assert cfg.entry.name == "four_axle" and cfg.plant == sc.plant
    assert (cfg.scenario.duration_s, cfg.scenario.v0_m_s, cfg.scenario.s0) == (sc.duration_s, sc.v0_m_s, sc.s0)
    assert cfg.scenario.slip_profile(1.0)[0] == sc.s_d


def test_the_n_axle_view_is_the_plants_own_for_four_axles_and_one():
    plant = load_scenario(config_dir() / "four_axle" / "dry_full.yaml").make_plant()
    twin = FourAxleLocomotive(F.SCENARIOS["dry_full"].plant)
    twin.reset(10.0, 0.02)
    for _ in range(5):
        plant.step_axles([30_000.0, 31_000.0, 32_000.0, 33_000.0], 1e-3)
        twin.step((30_000.0, 31_000.0, 32_000.0, 33_000.0), 1e-3)
    m, t = plant.measure_axles(), plant.truth_axles()
    assert m.wheel_speed_rad_s == twin.measure().wheel_speed_rad_s and m.torque_nm == twin.measure().torque_nm
    assert t.slip == twin.truth().slip and t.tractive_effort_n == twin.truth().tractive_effort_n
    assert m.motor_current_a is None
    bogie = EP07Bogie()
    ref = EP07Bogie()
    bogie.step_axles([12_000.0], 1e-3)
    ref.step(12_000.0, 1e-3)
    assert bogie.axles == 1 and bogie.measure_axles().wheel_speed_rad_s == (ref.measure().wheel_speed_rad_s,)
    assert bogie.truth_axles().slip == (ref.truth().slip,)
    with pytest.raises(ValueError, match="one driven axle"):
        bogie.step_axles([1.0, 2.0], 1e-3)
    with pytest.raises(ValueError, match="4 finite torque commands"):
        plant.step_axles([1.0, math.nan, 0.0, 0.0], 1e-3)


@pytest.mark.parametrize("values, words", [
    ({"loco.torque_lag_s": (0.3, 0.3)}, "one value or 4"),
    ({"loco.bogie_centres_m": 2.0}, "bogie_centres_m must exceed"),
    ({"loco.cleaning_remaining": 1.5}, "loco.cleaning_remaining"),
])
def test_bad_four_axle_scenario_values_say_what_is_wrong(values, words):
    with pytest.raises(ValueError, match=words):
        build_scenario({"plant_type": "four_axle", **values})


def test_the_four_axle_plant_has_ideal_sensors():
    cfg = build_scenario({"plant_type": "four_axle", "sensors.velocity_noise_m_s": 0.01})
    with pytest.raises(ValueError, match="ideal sensors"):
        cfg.make_plant()
