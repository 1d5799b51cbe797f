# SPDX-License-Identifier: Apache-2.0
"""Benchmark: control steps per wall second of the offline four-axle runner (four laws under the
demand rule + the four-axle plant) beside the single-axle offline closed loop (one law + the EP07
bogie, ``run_closed_loop``), run alternately in the same process, and the same for the control
part alone (four law steps through the demand rule vs one law step). The ratios are the figures
that travel between machines; the absolute rates depend on the load others put on the machine.

    .venv/bin/python tests/bench/bench_four_axle.py [--seconds 2] [--rounds 3] [--dds --domains 94-95]

``--dds``: lockstep over DDS, alternating in each round: the single-axle Sec. 3 loop (controller +
simulator nodes, ``drive_state`` and the separate topics; tests/bench/bench_dds_lockstep.py's
``closed_loop``) and the four-axle vehicle in both layouts with the product's lifecycle controller
node (one ControllerCore per joint): against the measuring simulator of
railslip_sim.ros.four_axle_lockstep, and as the main job runs it, against the product's simulator
node (``plant_type: four_axle``, with its ground_truth to the job's monitor;
railslip_sim.ros.four_axle_experiment); steps/s each and the ratio to the single-axle
``drive_state`` figure of the same round.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from railslip_control.laws.demand import DemandRule  # noqa: E402
from railslip_control.runtime.parameters import load_params_file, make_law  # noqa: E402
from railslip_sim.scenarios import four_axle as F  # noqa: E402
from railslip_sim.scenarios.loader import load_scenario  # noqa: E402
from railslip_sim.scenarios.runner import run_closed_loop  # noqa: E402

CONFIG = REPO / "config"


def single_axle(seconds: float) -> float:
    cfg = load_scenario(CONFIG / "ep07_sec3.yaml")
    sc = replace(cfg.scenario, duration_s=seconds)
    plant = cfg.make_plant()
    law = make_law(load_params_file(CONFIG / "ep07_theorem3.yaml"))
    t0 = time.perf_counter()
    traces = run_closed_loop(plant, law, sc)
    return len(traces["t_s"]) / (time.perf_counter() - t0)


def four_axle(seconds: float) -> float:
    sc = replace(F.SCENARIOS["dry_full"], duration_s=seconds, plant=replace(F.TRAIN, plant_step_s=1e-4))
    values = F.controller_values()
    t0 = time.perf_counter()
    traces, _ = F.run_four_axle(sc, values)
    return len(traces["t_s"]) / (time.perf_counter() - t0)


def laws_only(axles: int, steps: int) -> float:
    values = F.controller_values()
    laws = [make_law(values) for _ in range(axles)]
    rules = [DemandRule() for _ in range(axles)]
    t0 = time.perf_counter()
    for k in range(steps):
        for law, rule in zip(laws, rules):
            rule.step(law, 62_500.0, 17.6 + 1e-4 * (k % 7), 10.0, 35_000.0, 0.1, 1e-3)
    return steps / (time.perf_counter() - t0)


def dds(rounds: int, steps: int, domains: tuple[int, int]) -> None:
    import tempfile

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_dds_lockstep import closed_loop, steps_per_s

    from railslip_sim.ros.four_axle_experiment import run_four_axle_ros
    from railslip_sim.ros.four_axle_lockstep import run_layout

    rows: dict[str, list[float]] = {}
    ratios: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(rounds):
            got = {}
            for inputs in ("drive_state", "separate"):
                log, _ = closed_loop(domains[0], CONFIG / "ep07_sec3.yaml", inputs)
                got[f"single axle, {inputs}"] = steps_per_s(log) or float("nan")
            for layout in ("n_axle", "per_axle"):
                data = run_layout(layout, "dry_full", steps, Path(tmp) / f"{layout}.npz", domains[1])
                got[f"four axles, {layout}"] = steps / float(data["wall_s"])
            scenario = Path(tmp) / "four_axle.yaml"
            scenario.write_text("/**:\n  ros__parameters:\n    base_params_file: four_axle/dry_full.yaml\n"
                                f"    duration_s: {steps * 1e-3}\n")
            for layout in ("n_axle", "per_axle"):
                _, _, wall = run_four_axle_ros(scenario, CONFIG / "four_axle" / "controller.yaml",
                                               Path(tmp) / f"main_{layout}_{r}", layout, domains[1])
                got[f"four axles, {layout}, simulator node"] = steps / wall
            base = got["single axle, drive_state"]
            for k, v in got.items():
                rows.setdefault(k, []).append(v)
                ratios.setdefault(k, []).append(v / base)
            print(f"[round {r + 1}] " + ", ".join(f"{k} {v:.0f}" for k, v in got.items()), flush=True)
    print(f"{'over DDS, lockstep':40s} {'steps/s':>8s} {'ratio to single axle drive_state':>34s}")
    for k in rows:
        print(f"{k:40s} {statistics.median(rows[k]):8.0f} {statistics.median(ratios[k]):34.2f}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per closed-loop run")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--dds", action="store_true", help="the DDS lockstep comparison instead")
    ap.add_argument("--dds-steps", type=int, default=2000)
    ap.add_argument("--domains", default="94-95", help="two ROS domains, FIRST-LAST")
    args = ap.parse_args()
    if args.dds:
        first, last = (int(x) for x in args.domains.split("-"))
        dds(args.rounds, args.dds_steps, (first, last))
        return 0
    rows = {"single-axle closed loop (EP07 bogie, plant step 0.1 ms)": [],
            "four-axle closed loop (plant step 0.1 ms)": [], "1 law step": [], "4 law steps + demand rule": []}
    for _ in range(args.rounds):
        rows["single-axle closed loop (EP07 bogie, plant step 0.1 ms)"].append(single_axle(args.seconds))
        rows["four-axle closed loop (plant step 0.1 ms)"].append(four_axle(args.seconds))
        rows["1 law step"].append(laws_only(1, 5000))
        rows["4 law steps + demand rule"].append(laws_only(4, 5000))
    med = {k: statistics.median(v) for k, v in rows.items()}
    base_loop = med["single-axle closed loop (EP07 bogie, plant step 0.1 ms)"]
    base_law = med["1 law step"]
    print(f"{'what':58s} {'control steps/s':>16s} {'ratio':>7s}")
    for k, v in med.items():
        base = base_law if "law step" in k else base_loop
        print(f"{k:58s} {v:16.0f} {v / base:7.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
