# SPDX-License-Identifier: Apache-2.0
"""Sweep throughput: simulated seconds per wall second, aggregate, on the local Dask cluster, against
the same cases run one after another in this process (the baseline, measured in the same run).

    .venv/bin/python tests/bench/bench_sweep.py [--cases 1000] [--serial 10] [--workers N] [--batch N] [--unbatched]

Cases: the Sec. 3 run (5 s, Theorem 3) with K on a grid and the torque lag, mass and noise seed
drawn (Monte-Carlo), as ``config/sweeps/ep07_gain_and_adhesion.yaml`` does, with the shipped
Theorem 3 pipeline (Kalman stage on): the compiled closed-loop kernel runs each case. The issue's
target is >= 5 000 x real time aggregate for 1 000 such cases on this 2-core machine. The machine
is shared: absolute figures are noisy; the ratio to the serial baseline is the engine's own figure,
and the serial CPU figure what one core does. ``--batch``: cases per Dask task (default: the sweep's
default, about eight tasks per worker); ``--unbatched`` also runs the same cases one per task on the
same cluster, for the ratio.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))


def sweep_file(cases: int, folder: Path) -> Path:
    grid = [200.0, 300.0, 400.0, 600.0, 800.0]
    samples = max(1, -(-cases // len(grid)))
    spec = {"name": f"bench_{cases}", "scenario": "ep07_sec3.yaml", "laws": ["theorem3"],
            "grid": {"gains.k": grid},
            "monte_carlo": {"samples": samples, "seed": 1, "draw": {
                "plant.torque_lag_s": {"uniform": [0.2, 0.4]}, "plant.mass_kg": {"normal": [20000.0, 1000.0]},
                "seed": {"integers": [0, 1000000]}}}}
    path = folder / "bench.yaml"
    path.write_text(yaml.safe_dump({"sweep": spec}))
    return path


def main() -> int:
    from railslip_sim.evaluation import sweep as S
    from railslip_sim.evaluation.engine import dask_client, run_tasks

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=1000)
    parser.add_argument("--serial", type=int, default=10, help="cases run one by one for the baseline")
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--batch", type=int, default=None, help="cases per task (default: about 8 tasks per worker)")
    parser.add_argument("--unbatched", action="store_true", help="also one case per task, on the same cluster")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        loaded = S.load_sweep(sweep_file(args.cases, Path(tmp)))
        cases = loaded.cases[:args.cases]
        sweep = S.Sweep(loaded.name, loaded.source, cases, loaded.swept, loaded.plot_metrics)
        S.run_sweep_case(cases[0])  # imports and the compiled kernel loaded (or compiled) here first
        started, cpu = time.perf_counter(), time.process_time()
        serial = [S.run_sweep_case(case) for case in cases[:args.serial]]
        t_serial, cpu_serial = time.perf_counter() - started, time.process_time() - cpu
        rate_serial = sum(r["simulated_s"] for r in serial) / t_serial
        rate_cpu = sum(r["simulated_s"] for r in serial) / cpu_serial
        started = time.perf_counter()
        with dask_client(workers=args.workers) as client:
            t_start = time.perf_counter() - started
            client.run(S.run_sweep_case, cases[0])  # every worker imports and loads the compiled kernel first
            t_warm = time.perf_counter() - started
            outcomes = run_tasks(S.run_sweep_case, sweep.cases, client, batch_size=args.batch)
            t_dask = time.perf_counter() - started
            if args.unbatched:
                t0 = time.perf_counter()
                single = run_tasks(S.run_sweep_case, sweep.cases, client, batch_size=1)
                t_single = time.perf_counter() - t0
                assert [o.value["rms_slip_error"] if o.ok else o.error for o in single] == \
                    [o.value["rms_slip_error"] if o.ok else o.error for o in outcomes]
        batch = args.batch or max(1, len(sweep.cases) // (8 * (args.workers or os.cpu_count())))
    ok = [o.value for o in outcomes if o.ok]
    simulated = sum(r["simulated_s"] for r in ok)
    rate, rate_run = simulated / t_dask, simulated / (t_dask - t_start)
    workers = args.workers or os.cpu_count()
    print(f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())} ({os.cpu_count()} cores)")
    print(f"serial, in this process : {len(serial)} cases, {rate_serial:8.1f} x real time "
          f"({rate_cpu:.1f} x per CPU second)")
    print(f"local Dask cluster ({workers}), {batch} cases per task : {len(cases)} cases ({len(cases) - len(ok)} failed) "
          f"of 5 s in {t_dask:.1f} s, {t_start:.1f} s of it the cluster's start and {t_warm - t_start:.1f} s the "
          f"workers' first case: {rate:8.1f} x real time aggregate = {rate / rate_serial:.2f} x the serial baseline; "
          f"without the start {rate_run:.1f} x = {rate_run / rate_serial:.2f} x; without start and first case "
          f"{simulated / (t_dask - t_warm):.1f} x (target: >= 5000 x real time)")
    if args.unbatched:
        print(f"  the same cases one per task on the same cluster: {t_single:.1f} s, {simulated / t_single:.1f} x "
              f"real time aggregate; batched / one per task: {t_single / (t_dask - t_warm):.2f} x faster")
    return 0


if __name__ == "__main__":
    sys.exit(main())
