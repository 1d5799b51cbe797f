# SPDX-License-Identifier: Apache-2.0
"""Benchmark (issue 13): the shipped EP07 configs under sensor noise, beside the baseline, as ratios.

    .venv/bin/python tests/bench/bench_noise.py [--laws theorem3 theorem6] [--jobs 2] [--dir noise]

Baseline = the configuration before the estimation stage and the noise-aware tuning (the law's
file with the first release's gains, K = 400, K_FT = K_T = 1000, beta = 1000 and its Gamma, and
``estimator.type: none``). Shipped = ``config/ep07_<law>.yaml`` as it is. Both run on every scenario
of railslip_sim.tools.tune.TARGETS (the Sec. 3 run clean and under the noise models); figures are
the true slip after 0.5 s. ``--dir noise`` takes ``config/noise/ep07_<law>.yaml`` as "shipped"
(the noise-tuned files: lower loop gains and c_mu's harmonic, issue 13). Deterministic (seeded scenarios): the ratios do not depend on the load.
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
    law, which, scenario, folder = args
    base = str(REPO / "config" / folder / f"ep07_{law}.yaml") if folder and which == "shipped" else None
    return law, which, scenario, evaluate(law, BASELINE[law] if which == "baseline" else {}, scenario, base)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--laws", nargs="*", default=list(BASELINE))
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--dir", default="", help="config subfolder of the 'shipped' files (e.g. noise)")
    args = parser.parse_args()
    jobs = [(law, which, t.scenario, args.dir) for law in args.laws for t in TARGETS for which in ("baseline", "shipped")]
    with ProcessPoolExecutor(args.jobs) as pool:
        res = {(law, which, scen): r for law, which, scen, r in pool.map(_one, jobs)}
    for law in args.laws:
        clean_tv = {w: res[(law, w, TARGETS[0].scenario)]["tv"] for w in ("baseline", "shipped")}
        print(f"\n{law}: shipped / baseline (ratio)")
        print("| scenario | RMS e_s | max e_s | utilisation | at limit | torque TV / clean TV |")
        print("|---|---|---|---|---|---|")
        for t in TARGETS:
            b, s = res[(law, "baseline", t.scenario)], res[(law, "shipped", t.scenario)]

            def cell(key, fmt="{:.4f}"):
                ratio = s[key] / b[key] if b[key] else float("nan")
                return f"{fmt.format(s[key])} / {fmt.format(b[key])} ({ratio:.2f})"
            lost = " (lost)" if s["lost"] else ""
            blost = " (baseline lost)" if b["lost"] else ""
            tv_s, tv_b = s["tv"] / clean_tv["shipped"], b["tv"] / clean_tv["baseline"]
            print(f"| {Path(t.scenario).stem}{lost}{blost} | {cell('rms')} | {cell('max')} | "
                  f"{100 * s['util']:.2f} / {100 * b['util']:.2f} % | {100 * s['sat']:.1f} / {100 * b['sat']:.1f} % | "
                  f"{tv_s:.1f} / {tv_b:.1f} |")


if __name__ == "__main__":
    main()
