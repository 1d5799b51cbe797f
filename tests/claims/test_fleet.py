# SPDX-License-Identifier: Apache-2.0
"""Fleet evaluation on a local Dask cluster: bags written by the offline runner (messages serialised
by rclpy, as the nodes publish them), a truncated one and one that is not MCAP. One row per bag,
the good ones with the metrics ``evaluate`` gives for that bag alone, the bad ones failed with the
reason; and the bulk decoder gives the traces message-by-message decoding gives."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from cases import CONFIG, REPO

from railslip_sim.evaluation.bag_evaluation import traces_from_bag, traces_in_bulk, traces_per_message
from railslip_sim.evaluation.fleet import METRICS, find_bags
from railslip_sim.evaluation.metrics import run_metrics


def runner_bag(tmp: Path, name: str, controller: str, duration_s: float = 0.8) -> Path:
    doc = yaml.safe_load((CONFIG / "ep07_sec3.yaml").read_text())
    (section,) = doc.values()  # the shipped files are under /** (or a node name): the one section
    section["ros__parameters"]["duration_s"] = duration_s
    scenario = tmp / f"{name}.yaml"
    scenario.write_text(yaml.safe_dump(doc))
    out = tmp / f"run_{name}"
    subprocess.run([sys.executable, "-m", "railslip_sim.scenarios.experiment", "--scenario", str(scenario),
                    "--controller", str(CONFIG / controller), "--out", str(out), "--no-plots", "--bag"],
                   check=True, capture_output=True, cwd=tmp, env={**os.environ, "PYTHONPATH": str(REPO)}, timeout=120)
    (run_dir,) = out.iterdir()
    return run_dir / "bag"


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fleet")
    root = tmp / "fleet"
    root.mkdir()
    good = {"loco1/day1": runner_bag(tmp, "t3", "ep07_theorem3.yaml"),
            "loco2/day1": runner_bag(tmp, "t6", "ep07_theorem6.yaml")}
    for where, bag in good.items():
        (root / where).parent.mkdir(parents=True, exist_ok=True)
        bag.rename(root / where)
    data = next((root / "loco1/day1").glob("*.mcap")).read_bytes()
    (root / "loco3/cut").mkdir(parents=True)
    (root / "loco3/cut/cut_0.mcap").write_bytes(data[: len(data) // 2])
    (root / "loco4/junk").mkdir(parents=True)
    (root / "loco4/junk/junk_0.mcap").write_bytes(b"this is not a bag")
    return root


def test_bulk_and_per_message_decoding_agree_on_runner_bags(fleet):
    for bag in ("loco1/day1", "loco2/day1"):
        bulk, _ = traces_in_bulk(fleet / bag)
        slow, _ = traces_per_message(fleet / bag)
        assert bulk["t_s"].size == 800
        for name in slow:
            assert np.array_equal(bulk[name], slow[name], equal_nan=True), name


def test_every_bag_is_one_row_and_a_bad_bag_one_failed_row_with_the_reason(fleet, tmp_path):
    assert find_bags([fleet]) == [fleet / "loco1/day1", fleet / "loco2/day1", fleet / "loco3/cut",
                                  fleet / "loco4/junk"]
    out = tmp_path / "eval"
    run = subprocess.run([sys.executable, "-m", "railslip_sim.evaluation.bag_evaluation", str(fleet), "--workers", "2",
                          "--out", str(out)], capture_output=True, text=True, cwd=tmp_path, timeout=240,
                         env={**os.environ, "PYTHONPATH": str(REPO)})
    assert run.returncode == 1, run.stderr  # two bags failed
    assert "4/4, 2 failed" in run.stderr
    with open(out / "evaluation.csv") as f:
        rows = {Path(r["bag"]).relative_to(fleet).as_posix(): r for r in csv.DictReader(f)}
    assert list(rows) == ["loco1/day1", "loco2/day1", "loco3/cut", "loco4/junk"]
    for bag in ("loco1/day1", "loco2/day1"):
        alone = run_metrics(traces_from_bag(fleet / bag)[0])
        row = rows[bag]
        assert row["status"] == "ok" and row["decoded"] == "bulk" and row["source"] == "ground_truth"
        for metric in METRICS:  # every metric, exactly (the table holds repr's round trip)
            assert float(row[metric]) == getattr(alone, metric), metric
        assert int(row["steps"]) == 800
    assert rows["loco3/cut"]["status"] == "failed" and rows["loco3/cut"]["reason"].startswith("truncated")
    assert rows["loco4/junk"]["status"] == "failed" and "not an MCAP file" in rows["loco4/junk"]["reason"]
    assert "| failed |" in (out / "report.md").read_text()


def test_a_path_without_bags_is_refused(tmp_path):
    with pytest.raises(ValueError, match="holds no bag"):
        find_bags([tmp_path])
    with pytest.raises(ValueError, match="no such file"):
        find_bags([tmp_path / "nope"])
