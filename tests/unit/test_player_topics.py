# SPDX-License-Identifier: Apache-2.0
"""`play BAG --exclude NAME` with a name that is neither a topic of the bag nor of the contract, or
`--wait-for NAME` with one the bag does not have: an error listing the bag's topics, before any
node starts. Before: ignored, so a misspelt
`--exclude torque_comand` (replaying a run next to a live controller) published the recorded
torque commands into the graph, and a misspelt `--wait-for` did not wait."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from railslip_control.runtime.parameters import current_map, load_params_file, make_law  # noqa: E402
from railslip_msgs_py.bag.mcap_bag import BagError  # noqa: E402
from railslip_msgs_py.ros import player_node  # noqa: E402
from railslip_sim.ros import bag_rerun  # noqa: E402
from railslip_sim.scenarios.loader import load_scenario  # noqa: E402
from railslip_sim.scenarios.runner import run_closed_loop  # noqa: E402

CONFIG = Path(__file__).resolve().parents[2] / "config"


class _Reached(Exception):
    pass


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    cfg = load_scenario(CONFIG / "ep07_sec3.yaml")
    values = load_params_file(CONFIG / "ep07_theorem1.yaml")
    traces = run_closed_loop(cfg.make_plant(), make_law(values), dataclasses.replace(cfg.scenario, duration_s=0.05))
    return bag_rerun.write_run_bag(traces, tmp_path_factory.mktemp("play") / "bag", current_map(values))


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"exclude": ("torque_comand",)}, "--exclude torque_comand: no such topic"),
    ({"exclude": ("controller_state", "nosuch")}, "--exclude nosuch: no such topic"),  # not in this bag, but
    # controller_state is a contract topic: nothing to exclude, no error; nosuch is a typo
    ({"wait_for": ("wheel_sped",)}, "--wait-for wheel_sped: no such topic"),
])
def test_a_name_neither_the_bag_nor_the_contract_has_is_refused_before_a_node_starts(bag, kwargs, message, monkeypatch):
    monkeypatch.setattr(player_node.rclpy, "create_node", lambda *a, **k: pytest.fail("a node was started"))
    with pytest.raises(BagError, match=message) as err:
        player_node.play(bag, **kwargs)
    assert "/torque_command" in str(err.value) and "/wheel_speed" in str(err.value)  # the topics it has


@pytest.mark.parametrize("kwargs", [{"exclude": ("torque_command", "/controller_state")}, {"wait_for": ("wheel_speed",)}])
def test_names_of_the_bag_pass(bag, kwargs, monkeypatch):
    """Also a contract topic this (offline) bag lacks, controller_state, as bags.md's example excludes it."""
    def reached(*a, **k):
        raise _Reached

    monkeypatch.setattr(player_node.rclpy, "create_node", reached)
    with pytest.raises(_Reached):
        player_node.play(bag, **kwargs)
