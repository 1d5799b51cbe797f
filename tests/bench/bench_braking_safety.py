# SPDX-License-Identifier: Apache-2.0
"""Braking safety on the whole braking scenarios (tests/claims/test_braking_safety.py runs them
shortened): every registered law, the lowest omega sign(v) over every RK4 sub-step, the lowest
slip above the handover speed and the stopping extension against the ideal brake.

    .venv/bin/python tests/bench/bench_braking_safety.py [--laws a,b] [--scenarios x.yaml,y.yaml]

Readable loop (the sub-step watch wraps the plant): a few seconds of CPU per law and scenario.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE.parents[1]), str(HERE.parent)]  # the repo (railslip_*) and tests/ (claims, cases)

from claims.test_braking_safety import BRAKING, run_braking  # noqa: E402

from railslip_control.laws.registry import LAWS  # noqa: E402
from railslip_sim.scenarios.loader import load_scenario  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--laws", default=",".join(LAWS))
    ap.add_argument("--scenarios", default="", help="comma-separated scenario files (default: the braking ones)")
    args = ap.parse_args()
    paths = [Path(p) for p in args.scenarios.split(",") if p] or BRAKING
    print("| scenario | law | min omega sign(v) over sub-steps [rad/s] | lowest slip above handover | "
          "stopping extension | wall [s] |\n|---|---|---|---|---|---|")
    for path in paths:
        cfg = load_scenario(path)
        for law in args.laws.split(","):
            started = time.perf_counter()
            traces, lowest, ctrl = run_braking(law, dict(cfg.values))
            v = traces["velocity_m_s"]
            above = abs(v) > ctrl.limits.handover_speed_m_s
            slip = float(traces["slip"][above].min()) if above.any() else math.nan
            extension = math.nan
            ideal, v_stop = cfg.entry.ideal_stopping_distance, cfg.scenario.stop_below_m_s
            if ideal is not None and v_stop is not None:
                if abs(v[-1]) <= v_stop + 0.05:
                    d = ideal(cfg.plant, cfg.scenario.v0_m_s, v_stop)
                    extension = (traces["distance_m"][-1] - d) / d
                else:
                    extension = math.inf
            print(f"| {path.stem} | {law} | {lowest:.3f} | {slip:.3f} | {extension * 100:+.2f} % | "
                  f"{time.perf_counter() - started:.1f} |", flush=True)


if __name__ == "__main__":
    main()
