# SPDX-License-Identifier: Apache-2.0
"""Hashes of the readable laws' traces: the check behind "the same arithmetic, bit for bit" when a
law's code is made faster. Run it on two trees and compare the output (identical lines = identical
bits); ``--config`` takes the parameter and scenario files from another tree, so that a change of a
shipped file does not hide or fake a change of the code.

    .venv/bin/python tests/bench/bench_trace_hashes.py > now.txt
    (cd <worktree of the base> && ../<clone>/.venv/bin/python tests/bench/bench_trace_hashes.py) > base.txt
    diff base.txt now.txt

Part 1: the readable closed loop (``run_closed_loop(kernel=False)``) of every law on the Sec. 3,
braking and dry-to-wet runs, with the configured estimation stage and supervisor and without, the
noise overlays, and Theorems 1-6 on the PMSM rig: every trace and the law's final state. Part 2:
20 000 direct steps of each law (three variants: as shipped, every optional stage of the Gains on,
another seed) with bad and edge input drawn from a seeded generator: NaN, 1e160, inf, out of the
band, zero/negative/NaN dt, a command window; each step's command and describing fields.
"""

from __future__ import annotations

import argparse
import hashlib
import math
import random
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

from railslip_control.runtime.parameters import load_params_file, make_estimator, make_law, make_supervisor  # noqa: E402
from railslip_sim.scenarios.loader import load_scenario  # noqa: E402
from railslip_sim.scenarios.runner import run_closed_loop  # noqa: E402

LAWS = ("theorem1", "theorem2", "theorem3", "theorem4", "theorem5", "theorem6", "pi_slip", "slip_torque_input",
        "slip_velocity_torque_input", "theorem3_cfb", "theorem6_cfb", "readhesion", "sliding_mode")
STAGES = {"gains.velocity_filter_hz": 20.0, "gains.command_lowpass_hz": 50.0, "gains.k_reference_speed_m_s": 5.0,
          "gains.adaptation_reference_speed_m_s": 3.0, "gains.harmonic_hz": 2.0}


def closed_loop_runs(config: Path) -> list[tuple[str, str, bool]]:
    runs = []
    for law in LAWS:
        for scenario in ("ep07_sec3.yaml", "ep07_sec3_braking.yaml", "ep07_dry_to_wet.yaml"):
            runs.append((f"ep07_{law}.yaml", scenario, True))
        runs.append((f"ep07_{law}.yaml", "ep07_sec3.yaml", False))
    runs += [("noise/ep07_theorem3.yaml", "ep07_sec3.yaml", True), ("noise/ep07_theorem6.yaml", "ep07_sec3.yaml", True)]
    runs += [(f"rig_theorem{i}.yaml", "rig_lab_stand.yaml", False) for i in range(1, 7)]
    return [r for r in runs if (config / r[0]).exists()]


def direct_steps(law, seed: int) -> str:
    rng = random.Random(seed)
    out = []
    for n in range(20_000):
        r = rng.random()
        v = rng.choice([rng.uniform(0.05, 40.0), rng.uniform(-40, 40), 0.0]) if r < 0.02 else 10.0 + 5 * math.sin(n * 1e-3)
        omega = v * (1 + rng.gauss(0.05, 0.05)) / 0.625
        if r < 0.003:
            omega = math.nan
        elif r < 0.004:
            omega = 1e160
        t_n = rng.uniform(-80e3, 80e3) if r > 0.9 else 30e3 + rng.gauss(0, 2e3)
        if 0.004 <= r < 0.005:
            t_n = math.inf
        s_d = 0.05 if n % 5000 < 4000 else -0.05
        dt = 1e-3 if r > 0.001 else rng.choice([0.0, -1e-3, math.nan, 2e-3])
        law.command_window = (-1e3, 5e4) if (n // 997) % 7 == 3 else None
        t_z = law.step(omega, v, t_n, s_d, dt, rng.gauss(0, 0.3), rng.gauss(0, 0.01))
        out.append((t_z, law.status, law.error, law.t_nd, law.torque_error, law.lock_release, law.window_bound,
                    law.restarts, law.adaptive_state()))
    return hashlib.sha256(repr(out).encode()).hexdigest()[:16]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--config", type=Path, default=REPO / "config", help="take the YAML files from here")
    config = parser.parse_args().config.resolve()
    total = hashlib.sha256()
    for law_file, scenario_file, pipeline in closed_loop_runs(config):
        cfg = load_scenario(config / scenario_file)
        values = load_params_file(config / law_file)
        law = make_law(values)
        est, sup = (make_estimator(values), make_supervisor(values)) if pipeline else (None, None)
        traces = run_closed_loop(cfg.make_plant(), law, cfg.scenario, estimator=est, supervisor=sup, kernel=False)
        h = hashlib.sha256()
        for key in sorted(traces):
            h.update(key.encode())
            h.update(np.ascontiguousarray(traces[key]).tobytes())
        h.update(repr((law.command_nm, law.status, getattr(law, "theta", None), getattr(law, "a", None),
                       law.restarts)).encode())
        total.update(h.digest())
        print(law_file, scenario_file, "pipeline" if pipeline else "readings", h.hexdigest()[:16], flush=True)
    for law_file in [f"ep07_theorem{i}.yaml" for i in range(1, 7)] + ["ep07_pi_slip.yaml", "ep07_theorem3_cfb.yaml",
                                                                       "noise/ep07_theorem3.yaml", "noise/ep07_theorem6.yaml"]:
        for variant in range(3):
            values = dict(load_params_file(config / law_file))
            if variant == 1 and "pi_slip" not in law_file:
                values.update(STAGES)
            digest = direct_steps(make_law(values), 7 + variant)
            total.update(digest.encode())
            print("direct", law_file, variant, digest, flush=True)
    print("all", total.hexdigest())


if __name__ == "__main__":
    main()
