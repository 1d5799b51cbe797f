# SPDX-License-Identifier: Apache-2.0
"""`sweep` and `evaluate` (many bags) on Dask with a wrong engine argument: one line, exit 2, before
any task. Before: `--scheduler tcp://host:1` (nothing listening) ended after 30 s in distributed's
OSError traceback, `--scheduler host` (no port) in a ValueError traceback, `--workers -1` in
dask_client's ValueError traceback, and `--workers 0` ran on one worker per core as if not given."""

from __future__ import annotations

from pathlib import Path

import pytest

from railslip_sim.evaluation import engine, sweep
from railslip_sim.evaluation.bag_evaluation import evaluate_main

REPO = Path(__file__).resolve().parents[2]
SWEEP = REPO / "config" / "sweeps" / "ep07_gain_and_adhesion.yaml"


def _bags(tmp_path: Path) -> list[str]:
    out = []
    for name in ("a", "b"):  # enough for find_bags; the engine refuses before any bag is read
        (tmp_path / name).mkdir()
        (tmp_path / name / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
        out.append(str(tmp_path / name))
    return out


def _one_error_line(capsys, *words: str) -> None:
    err = capsys.readouterr().err.strip().splitlines()
    err = [line for line in err if line.strip()]
    assert len(err) == 1 and err[0].startswith("error: "), err
    for word in words:
        assert word in err[0], (word, err)


@pytest.mark.parametrize("address", ["bogus", "tcp://127.0.0.1:1"])
def test_a_scheduler_that_is_not_there(address, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(engine, "CONNECT_TIMEOUT_S", 1.0)
    assert sweep.main([str(SWEEP), "--scheduler", address, "--out", str(tmp_path / "sweep"), "--no-plots"]) == 2
    _one_error_line(capsys, f"no Dask scheduler at {address}")
    assert evaluate_main([*_bags(tmp_path), "--scheduler", address]) == 2
    _one_error_line(capsys, f"no Dask scheduler at {address}")


@pytest.mark.parametrize("workers", ["0", "-1"])
def test_fewer_than_one_worker(workers, tmp_path, capsys):
    for main, args in ((sweep.main, [str(SWEEP), "--out", str(tmp_path / "sweep")]), (evaluate_main, _bags(tmp_path))):
        with pytest.raises(SystemExit) as stop:
            main([*args, "--workers", workers])
        assert stop.value.code == 2
        err = capsys.readouterr().err
        assert f"--workers must be >= 1, got {workers}" in err and "Traceback" not in err


def test_dask_client_refuses_an_empty_local_cluster():
    with pytest.raises(engine.EngineError, match="workers must be >= 1, got 0"):
        with engine.dask_client(workers=0):
            pass
