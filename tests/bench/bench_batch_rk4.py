# SPDX-License-Identifier: Apache-2.0
"""Benchmark: the EP07 RK4 sub-steps of a batch of cases in lock step in one compiled call (the
sweep's batched closed loop, ``kernel._b_rk4``; first measured here as a prototype), against the one-case sub-steps
(``railslip_sim.plants.compiled.ep07_rk4_into``, what the closed-loop kernel calls) in the same run.

    .venv/bin/python tests/bench/bench_batch_rk4.py [--periods 1000]

The batch holds the state as arrays over the cases (structure of arrays) and runs each RK4 sub-step
as one loop over the cases (its four stages fused, numba's numpy error model: no zero-division
branches) that LLVM vectorises (ymm on this CPU). The look-up tables of (1)-(2) read each case's
segment, seated once per period (kernel._b_seat: index, values[i], values[i+1] - values[i]) instead of
looking up with a data-dependent index (which does not vectorise: no gather here); a sub-step that
leaves a segment is computed again with the look-ups. N(t) is computed once per stage time when the
batch shares its frequency. The arithmetic is ep07_rk4_into's operation for operation, so every case's
state must equal the one-case sub-steps' bit for bit (checked in every row). Cases: the Sec. 3 plant
(kappa = 2) with mu_max and the held command varied per case; the tables are shared by the batch (one
scenario's plant).

Only the plant's sub-steps are measured here; the closed loop around them (sensors, estimation
stage, law, traces per case: kernel.closed_loop_batch) is measured by bench_sweep.py (docs/benchmarks.md).
"""
import argparse
import math
import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402
from numba import njit  # noqa: E402

from railslip_sim.plants import compiled as C  # noqa: E402
from railslip_sim.scenarios import kernel  # noqa: E402
from railslip_sim.scenarios.loader import load_scenario  # noqa: E402

@njit(nogil=True)
def run_soa(X, U, h, n_sub, P, fv, rv, periods, dt):
    """The product's batched sub-steps (kernel._b_rk4, what closed_loop_batch calls) for ``periods``
    periods with the command held: N(t) at each period's start as the one-case code computes it."""
    nc = X.shape[1]
    NT, NH, NE = np.empty(nc), np.empty(nc), np.empty(nc)
    TC, MISS = np.empty((8, nc)), np.empty(nc, dtype=np.int64)
    uniform = True
    for c in range(nc):
        if P[C.E_FN, c] != P[C.E_FN, 0]:
            uniform = False
    t = 0.0
    for _ in range(periods):
        for c in range(nc):
            NT[c] = P[C.E_N0, c] * (1.0 + P[C.E_OSC, c] * math.sin(2.0 * math.pi * P[C.E_FN, c] * t))
        kernel._b_rk4(X, U, t, h, n_sub, P, fv, rv, uniform, NT, NH, NE, TC, MISS)
        t = t + dt


@njit(nogil=True)
def run_single(x, u, h, n_sub, pv, fv, rv, periods, dt, work):
    t = 0.0
    for k in range(periods):
        C.ep07_rk4_into(t, x, u, h, n_sub, pv, fv, rv, work)
        t = t + dt


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--periods", type=int, default=1000, help="1 ms control periods per measurement")
    args = parser.parse_args()
    cfg = load_scenario(REPO / "config" / "ep07_sec3.yaml")
    plant = cfg.make_plant()
    pv, fv, rv = plant._pack()[:3]
    if pv[C.E_KAPPA] != 2.0:
        raise SystemExit("the batch is written for kappa = 2 (the Sec. 3 plant)")
    dt = cfg.scenario.control_period_s
    n_sub = max(1, round(dt / plant.params.plant_step_s))
    h = dt / n_sub
    x0 = np.array(plant.x, dtype=float)
    periods = args.periods
    rng = np.random.default_rng(3)
    print(f"EP07 RK4 sub-steps ({n_sub} of {h * 1e6:g} us per {dt * 1e3:g} ms period), CPU per period and case, "
          f"best of 5, {periods} periods; load {os.getloadavg()[0]:.1f}")
    for nc in (1, 8, 16, 64, 256):
        P = np.repeat(pv[:, None], nc, axis=1).copy()
        P[C.E_MU] = pv[C.E_MU] * rng.uniform(0.8, 1.2, nc)
        U = x0[2] * rng.uniform(0.9, 1.3, nc)
        X = np.repeat(x0[:, None], nc, axis=1).copy()
        run_soa(X.copy(), U, h, n_sub, P, fv, rv, 2, dt)
        run_single(x0.copy(), U[0], h, n_sub, P[:, 0].copy(), fv, rv, 2, dt, np.empty((5, 4)))
        bb, bs = 1e9, 1e9
        for _ in range(5):
            xb = X.copy()
            t0 = time.process_time()
            run_soa(xb, U, h, n_sub, P, fv, rv, periods, dt)
            tb = time.process_time() - t0
            xs = X.copy()
            t0 = time.process_time()
            for c in range(nc):
                xc = xs[:, c].copy()
                run_single(xc, U[c], h, n_sub, P[:, c].copy(), fv, rv, periods, dt, np.empty((5, 4)))
                xs[:, c] = xc
            ts = time.process_time() - t0
            bb, bs = min(bb, tb), min(bs, ts)
            if not np.array_equal(xb, xs):
                raise SystemExit(f"{nc} cases: the batch differs from the one-case sub-steps (max {np.max(np.abs(xb - xs))})")
        print(f"  {nc:3d} cases: one-case {bs / (nc * periods) * 1e6:6.3f} us, batch {bb / (nc * periods) * 1e6:6.3f} us: "
              f"{bs / bb:5.2f} x; states equal bit for bit", flush=True)


if __name__ == "__main__":
    main()
