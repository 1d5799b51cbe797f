# SPDX-License-Identifier: Apache-2.0
"""One lock-step sweep task in this process: CPU a case, split into the closed-loop call
(``runner.run_closed_loops``: the compiled batch and its packing) and the task's Python around it
(case setup, metrics and verdict), plus a hash of every result field but ``wall_s``.

    .venv/bin/python tests/bench/bench_sweep_task.py [--cases 64] [--tasks 4] [--profile] [--sizes 1,4,8,16,...]

The cases are ``bench_sweep.py``'s (Theorem 3, Sec. 3, K on a grid, lag, mass and seed drawn). Run it
in two trees alternately to compare them (the machine is shared: ratios in the same window, best of
``--tasks``); equal hashes mean the two trees' results are equal bit for bit.
"""

from __future__ import annotations

import argparse
import cProfile
import hashlib
import json
import pstats
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests" / "bench"))


def _cpu(fn, *a) -> float:
    t = time.process_time()
    fn(*a)
    return time.process_time() - t


def main() -> int:
    import bench_sweep

    from railslip_sim.evaluation import sweep as S
    from railslip_sim.scenarios import runner

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=64)
    parser.add_argument("--tasks", type=int, default=4, help="tasks timed; the best is printed")
    parser.add_argument("--profile", action="store_true", help="also cProfile three tasks (by own time)")
    parser.add_argument("--sizes", default="", help="instead: CPU a case of one task of each of these sizes "
                        "(comma-separated; best of --tasks, each of other cases), then exit")
    args = parser.parse_args()
    if args.sizes:
        sizes = [int(x) for x in args.sizes.split(",")]
        pool = S.load_sweep(bench_sweep.sweep_file(1000, Path(tempfile.mkdtemp()))).cases
        S.run_sweep_cases(pool[:16])
        for n in sizes:
            best = min(_cpu(S.run_sweep_cases, pool[(k * n) % 600:(k * n) % 600 + n]) for k in range(args.tasks))
            print(f"{REPO.name}: a task of {n:4d} cases, CPU a case {best / n * 1e3:.3f} ms")
        return 0
    cases = S.load_sweep(bench_sweep.sweep_file(args.cases, Path(tempfile.mkdtemp()))).cases[:args.cases]
    S.run_sweep_cases(cases[:16])
    S.run_sweep_cases(cases)  # compiled kernels loaded, files parsed
    loops = runner.run_closed_loops
    spent = [0.0]

    def timed(*a, **kw):
        t = time.process_time()
        try:
            return loops(*a, **kw)
        finally:
            spent[0] += time.process_time() - t

    runner.run_closed_loops = timed  # _run_cases imports it from the module at call time
    best = None
    for _ in range(args.tasks):
        spent[0] = 0.0
        t = time.process_time()
        out = S.run_sweep_cases(cases)
        cpu = time.process_time() - t
        best = (cpu, spent[0]) if best is None or cpu < best[0] else best
    runner.run_closed_loops = loops
    n = len(cases)
    digest = hashlib.sha256(json.dumps([(v and {k: x for k, x in v.items() if k != "wall_s"}, e) for v, e in out],
                                       sort_keys=True, default=repr).encode()).hexdigest()[:16]
    print(f"{REPO.name}: {n} cases, CPU a case {best[0] / n * 1e3:.3f} ms: run_closed_loops "
          f"{best[1] / n * 1e3:.3f} ms, the task's Python {(best[0] - best[1]) / n * 1e3:.3f} ms; results {digest}")
    if args.profile:
        prof = cProfile.Profile()
        prof.enable()
        for _ in range(3):
            S.run_sweep_cases(cases)
        prof.disable()
        pstats.Stats(prof).sort_stats("tottime").print_stats(30)
    return 0


if __name__ == "__main__":
    sys.exit(main())
