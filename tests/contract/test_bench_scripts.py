# SPDX-License-Identifier: Apache-2.0
"""Every script in tests/bench/ (docs/benchmarks.md and the other docs name them) answers `--help`
with its usage and exit 0, run as the docs write it (`.venv/bin/python tests/bench/<script>.py`,
no PYTHONPATH), without starting its measurement. Before: bench_control_step.py and bench_rig.py
ignored `--help` and ran the whole benchmark (minutes of load, a DDS run on a random domain),
bench_braking_safety.py died with ModuleNotFoundError: railslip_control unless PYTHONPATH=. was set,
and realtime_trace.py with an IndexError."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SCRIPTS = sorted((REPO / "tests" / "bench").glob("*.py"))
BATCH = 4  # at a time: each imports numpy, numba, rclpy


def test_every_bench_script_answers_help_without_running(tmp_path):
    assert len(SCRIPTS) >= 15
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    bad = {}
    for start in range(0, len(SCRIPTS), BATCH):
        procs = {path.name: subprocess.Popen([sys.executable, str(path.relative_to(REPO)), "--help"], cwd=REPO, env=env,
                                             text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
                 for path in SCRIPTS[start:start + BATCH]}
        for name, proc in procs.items():
            try:
                out, err = proc.communicate(timeout=60)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.communicate()
                bad[name] = "still running after 60 s: --help started the benchmark"
                continue
            if proc.returncode != 0 or "usage:" not in out:
                bad[name] = f"exit {proc.returncode}: {(err or out)[-600:]}"
    assert not bad, bad
