# SPDX-License-Identifier: Apache-2.0
"""Benchmark (a measurement, not wired into the sweep): the EP07 RK4 sub-steps of a batch of cases
in lock step in one compiled call, against today's one-case sub-steps
(``railslip_sim.plants.compiled.ep07_rk4_into``, what the closed-loop kernel calls) in the same run.

    .venv/bin/python tests/bench/bench_batch_rk4.py [--periods 1000]

The batch holds the state as arrays over the cases (structure of arrays) and runs each RK4 stage as
loops over the cases: the look-up tables of (1)-(2) in one loop (scalar: LLVM does not gather on
this CPU), the rest of (1)-(5) in another with numba's numpy error model (no zero-division branches),
so that LLVM vectorises it across cases (checked: packed divisions in the stage's machine code);
N(t) is computed once per stage time when the batch shares its frequency. The arithmetic is
ep07_rk4_into's operation for operation, so every case's state must equal the one-case sub-steps'
bit for bit (checked in every row). Cases: the Sec. 3 plant (kappa = 2) with mu_max and the held
command varied per case
the tables are shared by the batch (one scenario's plant).

Only the plant's sub-steps are batched here: the sensors, estimation stage, law and trace write of
the closed-loop kernel run per case and would need the same treatment (docs/benchmarks.md).
"""
import argparse
import math
import os
import re
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402
from numba import njit  # noqa: E402

from railslip_sim.plants import compiled as C  # noqa: E402
from railslip_sim.scenarios.loader import load_scenario  # noqa: E402

_CK = C._CK_AT_REST


@njit(nogil=True, error_model="numpy", inline="always")
def _tab(values, dx, x, last):
    a = abs(x)
    pos = a / dx
    i = int(pos)
    if i > last:
        i = last
    y0 = values[i]
    y = y0 + (values[i + 1] - y0) * (pos - i)
    return y if x >= 0.0 else -y

@njit(nogil=True, error_model="numpy")
def stage(W, V, TN, U, NRM, P, TF, FF, KW, KV, KT, KD):
    nc = W.shape[0]
    r_, j_, m_, lag_, gain_, mu_, smax_, ck_, sreg_ = P[0], P[1], P[2], P[6], P[7], P[8], P[9], P[11], P[12]
    for c in range(nc):
        v = V[c]
        r = r_[c]
        smax = smax_[c]
        sreg = sreg_[c]
        lag = lag_[c]
        den = v if abs(v) >= sreg else math.copysign(sreg, v)
        s = (W[c] * r - v) / den
        factor = (7.5 / (3.6 * abs(v) + 44.0) + 0.161) / _CK if ck_[c] != 0.0 else 1.0
        a = abs(s)
        mu = 2.0 * mu_[c] * smax * a / (smax * smax + a * a)
        mu = mu if s >= 0.0 else -mu
        f_a = mu * factor * NRM[c]
        KW[c] = (TN[c] - r * f_a - TF[c]) / j_[c]
        KV[c] = (f_a - FF[c]) / m_[c]
        KT[c] = (gain_[c] * U[c] - TN[c]) / lag if lag > 0.0 else 0.0
        KD[c] = v

@njit(nogil=True, error_model="numpy")
def tables(W, V, fv, rv, fdx, rdx, TF, FF):
    fl, rl = fv.shape[0] - 2, rv.shape[0] - 2
    for c in range(W.shape[0]):
        TF[c] = _tab(fv, fdx, W[c], fl)
        FF[c] = _tab(rv, rdx, V[c], rl)

@njit(nogil=True, error_model="numpy")
def run_soa(X, U, h, n_sub, P, fv, rv, periods, dt):
    nc = X.shape[1]
    fdx, rdx = P[13, 0], P[14, 0]
    K = np.empty((16, nc))
    S = np.empty((3, nc))
    TF = np.empty(nc)
    FF = np.empty(nc)
    NT, NH, NE = np.empty(nc), np.empty(nc), np.empty(nc)
    W, V, TN, D = X[0], X[1], X[2], X[3]
    uniform = True
    for c in range(nc):
        if P[5, c] != P[5, 0]:
            uniform = False
    t = 0.0
    for _ in range(periods):
        tt = t
        for c in range(nc):
            NT[c] = P[3, c] * (1.0 + P[4, c] * math.sin(2.0 * math.pi * P[5, c] * tt))
        for _s in range(n_sub):
            if uniform:  # one N(t) frequency in the batch: the sine once, the same expression
                sh = math.sin(2.0 * math.pi * P[5, 0] * (tt + 0.5 * h))
                se = math.sin(2.0 * math.pi * P[5, 0] * (tt + h))
                for c in range(nc):
                    NH[c] = P[3, c] * (1.0 + P[4, c] * sh)
                    NE[c] = P[3, c] * (1.0 + P[4, c] * se)
            else:
                for c in range(nc):
                    NH[c] = P[3, c] * (1.0 + P[4, c] * math.sin(2.0 * math.pi * P[5, c] * (tt + 0.5 * h)))
                    NE[c] = P[3, c] * (1.0 + P[4, c] * math.sin(2.0 * math.pi * P[5, c] * (tt + h)))
            tables(W, V, fv, rv, fdx, rdx, TF, FF)
            stage(W, V, TN, U, NT, P, TF, FF, K[0], K[1], K[2], K[3])
            for st in range(1, 4):  # k2, k3 at x + h/2 k1, x + h/2 k2 (N at t + h/2), k4 at x + h k3 (N at t + h)
                f = 0.5 if st < 3 else 1.0  # 1.0 * h is h: the one-case code's x + h k3 exactly
                prev = 4 * (st - 1)
                for c in range(nc):
                    S[0, c] = W[c] + f * h * K[prev, c]
                    S[1, c] = V[c] + f * h * K[prev + 1, c]
                    S[2, c] = TN[c] + f * h * K[prev + 2, c]
                tables(S[0], S[1], fv, rv, fdx, rdx, TF, FF)
                stage(S[0], S[1], S[2], U, NH if st < 3 else NE, P, TF, FF, K[4 * st], K[4 * st + 1], K[4 * st + 2],
                      K[4 * st + 3])
            for c in range(nc):
                W[c] = W[c] + h / 6.0 * (K[0, c] + 2.0 * K[4, c] + 2.0 * K[8, c] + K[12, c])
                V[c] = V[c] + h / 6.0 * (K[1, c] + 2.0 * K[5, c] + 2.0 * K[9, c] + K[13, c])
                TN[c] = TN[c] + h / 6.0 * (K[2, c] + 2.0 * K[6, c] + 2.0 * K[10, c] + K[14, c])
                D[c] = D[c] + h / 6.0 * (K[3, c] + 2.0 * K[7, c] + 2.0 * K[11, c] + K[15, c])
            tt += h
            for c in range(nc):
                NT[c] = NE[c]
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
    asm = stage.inspect_asm(stage.signatures[0])
    print(f"  the stage loop's machine code: {len(re.findall(r'vdivpd', asm))} packed, "
          f"{len(re.findall(r'vdivsd', asm))} scalar divisions; load {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
