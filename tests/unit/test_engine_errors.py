# SPDX-License-Identifier: Apache-2.0
"""`sweep` and `evaluate` (many bags) on Dask with a wrong engine argument: one line, exit 2, before
any task. Before: `--scheduler tcp://host:1` (nothing listening) ended after 30 s in distributed's
OSError traceback, `--scheduler host` (no port) in a ValueError traceback, `--workers -1` in
dask_client's ValueError traceback, and `--workers 0` ran on one worker per core as if not given."""

from __future__ import annotations

import os
import subprocess
import sys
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


def _one_error_line(stderr: str, *words: str) -> None:
    """The command's own output is one line; distributed may log its own warnings beside it on a
    loaded machine ("Event loop was unresponsive ..."), never a traceback."""
    err = [line for line in stderr.replace("\r", "\n").splitlines() if line.strip()]
    mine = [line for line in err if line.startswith("error: ")]
    assert len(mine) == 1 and err[-1] == mine[0], err
    assert not any("Traceback" in line for line in err), err
    for word in words:
        assert word in mine[0], (word, err)


CALL = """
import sys
from railslip_sim.evaluation import engine
engine.CONNECT_TIMEOUT_S = 1.0
from railslip_sim.evaluation.{module} import {main}
sys.exit({main}(sys.argv[1:]))
"""


@pytest.mark.parametrize("address", ["bogus", "tcp://127.0.0.1:1"])
def test_a_scheduler_that_is_not_there(address, tmp_path):
    """Each command in its own process, as a user runs it (distributed's loop runner, after a client
    that failed to connect, may not start a second one in the same process on a loaded machine)."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    calls = {"sweep": ("sweep", "main", [str(SWEEP), "--scheduler", address, "--out", str(tmp_path / "sweep"), "--no-plots"]),
             "evaluate": ("bag_evaluation", "evaluate_main", [*_bags(tmp_path), "--scheduler", address])}
    procs = {name: subprocess.Popen([sys.executable, "-c", CALL.format(module=module, main=main), *args], env=env,
                                    text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
             for name, (module, main, args) in calls.items()}
    for name, proc in procs.items():
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == 2, (name, proc.returncode, err[-2000:])
        _one_error_line(err, f"no Dask scheduler at {address}")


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


@pytest.mark.parametrize("radius", ["0", "-0.625", "nan"])
def test_evaluate_refuses_a_wheel_radius_that_is_not_positive(radius, tmp_path, capsys):
    """Before: accepted, and a bag without ground_truth was evaluated with a negative slip scale."""
    with pytest.raises(SystemExit) as stop:
        evaluate_main([*_bags(tmp_path), "--wheel-radius", radius])
    assert stop.value.code == 2 and "--wheel-radius must be > 0 m" in capsys.readouterr().err
