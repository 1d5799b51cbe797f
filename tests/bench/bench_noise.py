# SPDX-License-Identifier: Apache-2.0
"""Benchmark (issue 13): the shipped EP07 configs under sensor noise, beside the baseline, as ratios.

    .venv/bin/python tests/bench/bench_noise.py [--laws theorem3 theorem6] [--jobs 2] [--dir noise] [--seeds 0 1 2 3]

Baseline = the configuration before the estimation stage and the noise-aware tuning (the law's
file with the first release's gains, K = 400, K_FT = K_T = 1000, beta = 1000 and its Gamma, and
``estimator.type: none``). Shipped = ``config/ep07_<law>.yaml`` as it is. Both run on every scenario
of railslip_sim.tools.tune.TARGETS (the Sec. 3 run clean and under the noise models); figures are
the true slip after 0.5 s. ``--dir noise`` takes ``config/noise/ep07_<law>.yaml`` as "shipped"
(the noise-tuned files: lower loop gains and c_mu's harmonic, issue 13). ``--seeds`` runs every
scenario with each given sensor-noise seed (the scenario parameter ``seed``; without it, each
scenario's own, seed 0) and prints one table per seed, then per scenario the worst over the seeds.
Deterministic (seeded scenarios): the ratios do not depend on the load.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from railslip_sim.tools.tune import TARGETS, evaluate  # noqa: E402

BASELINE = {
    "theorem3": {"gains.k": 400.0, "gains.k_ft": 1000.0, "gains.beta": 1000.0, "gains.gamma": (30.0, 3.0, 3.0),
                 "gains.sigma": 0.1, "gains.tau0_s": 0.2, "estimator.type": "none"},
    "theorem6": {"gains.k": 400.0, "gains.k_ft": 1000.0, "gains.beta": 1000.0, "gains.gamma": (0.2, 0.02, 0.02),
                 "gains.sigma": 0.1, "gains.tau0_s": 0.2, "estimator.type": "none"},
}


def _one(args):
    law, which, scenario, folder, seed = args
    base = str(REPO / "config" / folder / f"ep07_{law}.yaml") if folder and which == "shipped" else None
    overrides = None if seed is None else {"seed": seed}
    return law, which, scenario, seed, evaluate(law, BASELINE[law] if which == "baseline" else {}, scenario, base,
                                                 overrides)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--laws", nargs="*", default=list(BASELINE))
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--dir", default="", help="config subfolder of the 'shipped' files (e.g. noise)")
    parser.add_argument("--seeds", nargs="*", type=int, default=None,
                        help="sensor-noise seeds to run every scenario with (default: each scenario's own)")
    args = parser.parse_args()
    seeds = args.seeds if args.seeds else [None]
    jobs = [(law, which, t.scenario, args.dir, seed) for law in args.laws for seed in seeds for t in TARGETS
            for which in ("baseline", "shipped")]
    with ProcessPoolExecutor(args.jobs) as pool:
        res = {(law, which, scen, seed): r for law, which, scen, seed, r in pool.map(_one, jobs)}
    for law in args.laws:
        for seed in seeds:
            clean_tv = {w: res[(law, w, TARGETS[0].scenario, seed)]["tv"] for w in ("baseline", "shipped")}
            print(f"\n{law}{'' if seed is None else f', seed {seed}'}: shipped / baseline (ratio)")
            print("| scenario | RMS e_s | max e_s | utilisation | at limit | torque TV / clean TV |")
            print("|---|---|---|---|---|---|")
            for t in TARGETS:
                b, s = res[(law, "baseline", t.scenario, seed)], res[(law, "shipped", t.scenario, seed)]

                def cell(key, fmt="{:.4f}", b=b, s=s):
                    ratio = s[key] / b[key] if b[key] else float("nan")
                    return f"{fmt.format(s[key])} / {fmt.format(b[key])} ({ratio:.2f})"
                lost = " (lost)" if s["lost"] else ""
                blost = " (baseline lost)" if b["lost"] else ""
                tv_s, tv_b = s["tv"] / clean_tv["shipped"], b["tv"] / clean_tv["baseline"]
                print(f"| {Path(t.scenario).stem}{lost}{blost} | {cell('rms')} | {cell('max')} | "
                      f"{100 * s['util']:.2f} / {100 * b['util']:.2f} % | {100 * s['sat']:.1f} / {100 * b['sat']:.1f} % | "
                      f"{tv_s:.2f} / {tv_b:.1f} |")
        if len(seeds) > 1:
            print(f"\n{law}, shipped, worst over seeds {', '.join(map(str, seeds))}")
            print("| scenario | lost | RMS e_s | max e_s | utilisation | at limit | torque TV / clean TV |")
            print("|---|---|---|---|---|---|---|")
            for t in TARGETS:
                rs = [res[(law, "shipped", t.scenario, seed)] for seed in seeds]
                tvs = [r["tv"] / res[(law, "shipped", TARGETS[0].scenario, seed)]["tv"] for r in rs]
                lost = [str(seed) for seed, r in zip(seeds, rs) if r["lost"]]
                print(f"| {Path(t.scenario).stem} | {', '.join(lost) or '-'} | {max(r['rms'] for r in rs):.4f} | "
                      f"{max(r['max'] for r in rs):.4f} | {100 * min(r['util'] for r in rs):.2f} % | "
                      f"{100 * max(r['sat'] for r in rs):.1f} % | {max(tvs):.2f} |")


if __name__ == "__main__":
    main()
