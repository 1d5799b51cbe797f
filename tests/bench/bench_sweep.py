# SPDX-License-Identifier: Apache-2.0
"""Sweep throughput: simulated seconds per wall second, aggregate, on the local Dask cluster, against
the same cases run one after another in this process (the baseline, measured in the same run).

    .venv/bin/python tests/bench/bench_sweep.py [--cases 1000] [--serial 10] [--workers N] [--batch N] [--rounds N] [--unbatched] [--inside]

Cases: the Sec. 3 run (5 s, Theorem 3) with K on a grid and the torque lag, mass and noise seed
drawn (Monte-Carlo), as ``config/sweeps/ep07_gain_and_adhesion.yaml`` does, with the shipped
Theorem 3 pipeline (Kalman stage on): the compiled closed-loop kernel runs each case. The issue's
target is >= 5 000 x real time aggregate for 1 000 such cases on this 2-core machine. The machine
is shared: absolute figures are noisy; the ratio to the serial baseline is the engine's own figure,
and the serial CPU figure what one core does. ``--batch``: cases per Dask task (default: the sweep's
default, about eight tasks per worker); ``--unbatched`` also runs the same cases one per task on the
same cluster, for the ratio. ``--inside``: the lock-step runs also time each task inside its worker
(``time.thread_time``), so the workers' CPU splits into the tasks and Dask around them, and print
the CPU of this process, which holds the local scheduler.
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


def _timed_tasks(items):
    """On a worker: sweep.run_sweep_cases, its thread's CPU added up on the worker (--inside)."""
    from distributed import get_worker

    from railslip_sim.evaluation import sweep as S

    worker, t = get_worker(), time.thread_time()
    try:
        return S.run_sweep_cases(items)
    finally:
        worker.bench_task_s = getattr(worker, "bench_task_s", 0.0) + time.thread_time() - t


def _task_s(dask_worker, reset=False):
    spent = getattr(dask_worker, "bench_task_s", 0.0)
    if reset:
        dask_worker.bench_task_s = 0.0
    return spent


def main() -> int:
    from railslip_sim.evaluation import sweep as S
    from railslip_sim.evaluation.engine import dask_client, run_tasks

    try:
        from railslip_sim.evaluation.engine import task_sizes
    except ImportError:  # an older tree (A/B runs): equal tasks
        def task_sizes(n, threads, granule=1):
            size = max(1, n // (8 * threads))
            return [size] * (n // size) + ([n % size] if n % size else [])
    try:  # the tasks in multiples of the compiled batch's lanes, as sweep.run_sweep submits them
        from railslip_sim.scenarios.kernel import LANES
        lanes = {"granule": LANES}
    except ImportError:  # an older tree (A/B runs)
        LANES, lanes = 1, {}

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=1000)
    parser.add_argument("--serial", type=int, default=10, help="cases run one by one for the baseline")
    parser.add_argument("--serial-batch", type=int, default=64, help="cases run as one batched task in this process")
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--batch", type=int, default=None, help="cases per task (default: about 8 tasks per worker)")
    parser.add_argument("--rounds", type=int, default=1, help="cluster runs of each path, alternating")
    parser.add_argument("--unbatched", action="store_true", help="also one case per task, on the same cluster")
    parser.add_argument("--inside", action="store_true", help="time the lock-step tasks inside the workers too")
    args = parser.parse_args()

    def same(a, b):
        return [o.value["rms_slip_error"] if o.ok else o.error for o in a] == \
            [o.value["rms_slip_error"] if o.ok else o.error for o in b]

    with tempfile.TemporaryDirectory() as tmp:
        loaded = S.load_sweep(sweep_file(args.cases, Path(tmp)))
        cases = loaded.cases[:args.cases]
        sweep = S.Sweep(loaded.name, loaded.source, cases, loaded.swept, loaded.plot_metrics)
        S.run_sweep_case(cases[0])  # imports and the compiled kernels loaded (or compiled) here first
        S.run_sweep_cases(cases[:16])
        started, cpu = time.perf_counter(), time.process_time()
        serial = [S.run_sweep_case(case) for case in cases[:args.serial]]
        t_serial, cpu_serial = time.perf_counter() - started, time.process_time() - cpu
        rate_serial = sum(r["simulated_s"] for r in serial) / t_serial
        rate_cpu = sum(r["simulated_s"] for r in serial) / cpu_serial
        started, cpu = time.perf_counter(), time.process_time()
        lock = S.run_sweep_cases(cases[:args.serial_batch])
        t_lock, cpu_lock = time.perf_counter() - started, time.process_time() - cpu
        sim_lock = sum(v["simulated_s"] for v, _ in lock if v is not None)
        started = time.perf_counter()
        rows = []
        with dask_client(workers=args.workers) as client:
            t_start = time.perf_counter() - started
            client.run(S.run_sweep_case, cases[0])  # every worker imports and loads the compiled kernels first
            client.run(S.run_sweep_cases, cases[:16])
            t_warm = time.perf_counter() - started
            first, splits = None, []
            for r in range(args.rounds):
                for path in (("per case", "lock step") if r % 2 == 0 else ("lock step", "per case")):
                    inside = args.inside and path == "lock step"
                    if inside:
                        client.run(_task_s, reset=True)
                    cpu0, here0 = client.run(time.process_time), time.process_time()
                    t0 = time.perf_counter()
                    outcomes = run_tasks(S.run_sweep_case, sweep.cases, client, batch_size=args.batch,
                                         batch_fn=(_timed_tasks if inside else S.run_sweep_cases)
                                         if path == "lock step" else None,
                                         **(lanes if path == "lock step" else {}))
                    wall = time.perf_counter() - t0
                    cpu1 = client.run(time.process_time)  # the workers' CPU over the run, per case (load-robust)
                    if inside:
                        tasks_s, here = sum(client.run(_task_s).values()), time.process_time() - here0
                        workers_s = sum(cpu1[w] - cpu0[w] for w in cpu0)
                        splits.append(f"  lock step inside: wall {wall:.3f} s; the workers' CPU {workers_s:.3f} s, "
                                      f"{tasks_s:.3f} s of it in the tasks, {workers_s - tasks_s:.3f} s around them; "
                                      f"this process (client and local scheduler) {here:.3f} s")
                    rows.append((path, wall, outcomes, sum(cpu1[w] - cpu0[w] for w in cpu0) / len(sweep.cases)))
                    first = first or outcomes
                    assert same(outcomes, first), "the two paths gave different results"
            if args.unbatched:
                t0 = time.perf_counter()
                single = run_tasks(S.run_sweep_case, sweep.cases, client, batch_size=1)
                t_single = time.perf_counter() - t0
                assert same(single, first)
        sizes = task_sizes(len(sweep.cases), args.workers or os.cpu_count(), *([LANES] if lanes else []))
        batch = args.batch or "/".join(map(str, sorted(set(sizes), reverse=True)))
    ok = [o.value for o in first if o.ok]
    simulated = sum(r["simulated_s"] for r in ok)
    workers = args.workers or os.cpu_count()
    print(f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())} ({os.cpu_count()} cores)")
    print(f"serial, in this process : {len(serial)} cases one by one, {rate_serial:8.1f} x real time "
          f"({rate_cpu:.1f} x per CPU second, {cpu_serial / len(serial) * 1e3:.2f} ms CPU a case); "
          f"{len(lock)} cases as one lock-step task {sim_lock / t_lock:.1f} x ({sim_lock / cpu_lock:.1f} x per CPU "
          f"second, {cpu_lock / len(lock) * 1e3:.2f} ms CPU a case): {cpu_serial / len(serial) / (cpu_lock / len(lock)):.2f} x")
    print(f"local Dask cluster ({workers}), {batch} cases per task, {len(cases)} cases ({len(cases) - len(ok)} failed) "
          f"of 5 s; cluster start {t_start:.1f} s, workers' first cases {t_warm - t_start:.1f} s (not counted below):")
    for path, wall, _, cpu in rows:
        print(f"  {path:9s}: {wall:6.2f} s, {simulated / wall:8.1f} x real time aggregate; the workers' CPU "
              f"{cpu * 1e3:.2f} ms a case (two idle cores: at most {2 * simulated / len(cases) / cpu:.0f} x)")
    for line in splits:
        print(line)
    for path in ("per case", "lock step"):
        walls = [w for p, w, *_ in rows if p == path]
        print(f"  {path:9s}: best {min(walls):.2f} s = {simulated / min(walls):.1f} x")
    best = {path: min(w for p, w, *_ in rows if p == path) for path in ("per case", "lock step")}
    print(f"  lock step / per case (best of each): {best['per case'] / best['lock step']:.2f} x faster "
          f"(target: >= 5000 x real time aggregate)")
    if args.unbatched:
        print(f"  the same cases one per task on the same cluster: {t_single:.1f} s, {simulated / t_single:.1f} x "
              f"real time aggregate")
    return 0


if __name__ == "__main__":
    sys.exit(main())
