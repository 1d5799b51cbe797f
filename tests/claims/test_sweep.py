# SPDX-License-Identifier: Apache-2.0
"""The sweep on a real Dask engine: a local cluster, and a ``dask scheduler`` with two ``dask worker``
processes started here on 127.0.0.1. Same results both ways (every column but the wall time), a
failed case reported with its parameters, a case re-run alone gives its row again."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from cases import REPO

from railslip_sim.evaluation import sweep as S

SPEC = {
    "name": "small",
    "scenario": "ep07_sec3.yaml",
    "laws": ["theorem3", "theorem6"],
    "set": {"duration_s": 0.6, "sensors.velocity_noise_m_s": 0.005},
    "grid": {"gains.k": [250.0, 400.0, -1.0]},  # -1: an invalid gain, so that one case per law x sample fails
    "monte_carlo": {"samples": 2, "seed": 11, "draw": {"plant.torque_lag_s": {"uniform": [0.25, 0.35]},
                                                       "seed": {"integers": [0, 1000]}}},
}
DASK = str(Path(sys.executable).with_name("dask"))


def rows(path: Path) -> list[dict[str, str]]:
    with open(path) as f:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(f)]


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("sweep") / "small.yaml"
    path.write_text(yaml.safe_dump({"sweep": SPEC}))
    return path


@pytest.fixture(scope="module")
def local_run(sweep_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    run = subprocess.run([sys.executable, "-m", "railslip_sim.evaluation.sweep", str(sweep_file), "--out", str(out),
                          "--workers", "2"], capture_output=True, text=True, cwd=out, timeout=240,
                         env={**os.environ, "PYTHONPATH": str(REPO)})
    return run, out


@pytest.fixture
def dask_cluster(tmp_path):
    """A scheduler and two single-threaded workers as separate processes on 127.0.0.1."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    info = tmp_path / "scheduler.json"
    logs = [open(tmp_path / name, "w") for name in ("scheduler.log", "worker1.log", "worker2.log")]
    procs = [subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(info)], stdout=logs[0], stderr=subprocess.STDOUT, env=env,
                              cwd=tmp_path)]
    try:
        deadline = time.monotonic() + 60
        address = None
        while address is None and time.monotonic() < deadline:
            try:  # the scheduler creates the file before it writes it (read empty once, in a fresh-clone CI run)
                address = json.loads(info.read_text())["address"]
            except (OSError, ValueError, KeyError):
                time.sleep(0.2)
        assert address, (tmp_path / "scheduler.log").read_text()
        for k in (1, 2):
            procs.append(subprocess.Popen([DASK, "worker", address, "--nthreads", "1", "--nworkers", "1",
                                           "--no-dashboard", "--no-nanny", "--name", f"w{k}", "--host", "127.0.0.1"],
                                          stdout=logs[k], stderr=subprocess.STDOUT, env=env, cwd=tmp_path))
        from distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        yield address
        with Client(address, timeout="30s") as client:
            client.shutdown()  # scheduler and workers leave together (SIGTERM one by one is slow)
    finally:
        for proc in reversed(procs):
            if proc.poll() is None:
                try:
                    proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    proc.terminate()
        for proc in reversed(procs):
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
        for log in logs:
            log.close()


def test_local_cluster_runs_every_case_and_reports_the_failures(local_run, sweep_file):
    run, out = local_run
    assert run.returncode == 1, run.stderr  # some cases failed: exit code 1, and they are in the table
    table = rows(out / "results.csv")
    assert [int(r["case"]) for r in table] == list(range(12))
    failed = [r for r in table if r["status"] == "failed"]
    assert len(failed) == 4 and all(r["gains.k"] == "-1.0" for r in failed)
    assert all("gains.k" in r["error"] and r["plant.torque_lag_s"] for r in failed)  # its parameters, its reason
    ok = [r for r in table if r["status"] == "ok"]
    assert all(r["verdict"] in ("stable", "limit cycle", "lost") and float(r["simulated_s"]) == 0.6 for r in ok)
    assert "12/12, 4 failed" in run.stderr  # progress shown
    report = (out / "report.md").read_text()
    assert "## Failed cases" in report and report.count("| theorem3 |") >= 1
    assert (out / "plots" / "rms_slip_error_vs_gains_k.png").is_file()
    assert (out / "plots" / "adhesion_utilisation_vs_plant_torque_lag_s.png").is_file()


def test_scheduler_and_two_workers_give_the_local_results(local_run, sweep_file, dask_cluster, tmp_path):
    """Also batched: five cases per task (the local run has one per task), so tasks that hold failing
    and passing cases give each case its own row."""
    _, local_out = local_run
    out = tmp_path / "distributed"
    code = S.main([str(sweep_file), "--out", str(out), "--scheduler", dask_cluster, "--no-plots", "--batch", "5"])
    assert code == 1
    assert rows(out / "results.csv") == rows(local_out / "results.csv")


def test_every_case_re_run_alone_gives_its_row(local_run, sweep_file, capsys):
    """Every row of the local cluster's table is its case's row run alone here (`--case`), every column
    but the wall time. The sweep's laws are interleaved and run_sweep submits them grouped by law
    (sweep.submission_order): a row mapped back to the wrong case would show here."""
    _, out = local_run
    table = rows(out / "results.csv")
    assert {r["law"] for r in table if r["status"] == "ok"} == {"theorem3", "theorem6"}
    for case in table:
        assert S.main([str(sweep_file), "--case", case["case"]]) == (0 if case["status"] == "ok" else 1)
        header, values = capsys.readouterr().out.strip().splitlines()[-2:]
        again = dict(zip(header.split(","), values.split(",")))
        again.pop("wall_s")
        assert again == case


def test_the_local_cluster_runs_its_workers_without_the_statistical_profiler():
    """engine.dask_client's local cluster has no dashboard, so nothing reads the workers' statistical
    profiler: its workers start with it off (it sampled the running task's stack every 10 ms), and the
    caller's own Dask config is left as it was."""
    import dask
    import distributed  # noqa: F401 - its defaults are in dask.config from here on

    from railslip_sim.evaluation.engine import dask_client

    before = dask.config.get("distributed.worker.profile.enabled")
    with dask_client(workers=1) as client:
        seen = client.run(dask.config.get, "distributed.worker.profile.enabled")
    assert list(seen.values()) == [False]
    assert dask.config.get("distributed.worker.profile.enabled") == before is True
