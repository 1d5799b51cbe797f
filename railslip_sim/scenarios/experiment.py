# SPDX-License-Identifier: Apache-2.0
"""The paper's Sec. 3 experiment offline (no ROS): one scenario file, one controller file.

    ros2 run railslip offline_experiment [--scenario config/ep07_sec3.yaml]
                                      [--controller config/ep07_theorem3.yaml] [--out runs]

Writes into a new folder ``<out>/<timestamp>_<law>/``: the metrics (metrics.json), the traces
(traces.npz), copies of both parameter files, and the Figs. 4-7 style plots; prints the metrics.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from railslip_control.paths import config_dir
from railslip_control.runtime.parameters import load_params_file, make_estimator, make_law, make_supervisor
from railslip_sim.evaluation.metrics import run_metrics
from railslip_sim.scenarios.loader import load_scenario
from railslip_sim.scenarios.runner import check_offline_values, loop_path, run_closed_loop
from railslip_sim.cli import file_errors_as_one_line


def run_files(scenario_path: Path, controller_paths: list[Path], progress=None, say=None):
    """Run the closed loop the files describe; return (traces, metrics, scenario config, law).
    ``say``, if given, is told which loop runs (the compiled kernel, or the readable loop and why)."""
    cfg = load_scenario(scenario_path)
    values = load_params_file(*controller_paths)
    if abs(values["control_period_s"] - cfg.scenario.control_period_s) > 1e-12:
        raise ValueError(
            f"control_period_s differs: {values['control_period_s']} s in the controller file(s), "
            f"{cfg.scenario.control_period_s} s in {scenario_path}")
    check_offline_values(values)
    law = make_law(values)
    plant = cfg.make_plant()
    estimator, supervisor = make_estimator(values), make_supervisor(values)
    if say is not None:
        say(loop_path(plant, law, estimator, supervisor))
    traces = run_closed_loop(plant, law, cfg.scenario, progress=progress, estimator=estimator, supervisor=supervisor)
    return traces, run_metrics(traces), cfg, law


def new_run_dir(out: Path, label: str) -> Path:
    """out/<timestamp>_<label>, with a suffix if that exists: every run gets its own folder."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    run_dir, suffix = out / f"{stamp}_{label}", 1
    while run_dir.exists():
        run_dir, suffix = out / f"{stamp}_{label}_{suffix}", suffix + 1
    return run_dir


def save_run(run_dir: Path, traces, metrics, scenario: Path, controllers: list[Path], title: str,
             plots: bool = True) -> None:
    """The run folder: both parameter files, traces.npz, metrics.json and the plots (Figs. 4-7,
    and Figs. 10-12 for the lab stand; estimation.png: readings vs the estimation stage's output)."""
    cfg = load_scenario(scenario)
    run_dir.mkdir(parents=True, exist_ok=True)
    shutil.copy(scenario, run_dir / "scenario.yaml")
    for i, path in enumerate(controllers):
        shutil.copy(path, run_dir / ("controller.yaml" if i == 0 else f"controller_{i}.yaml"))
    np.savez_compressed(run_dir / "traces.npz", **traces)
    (run_dir / "metrics.json").write_text(json.dumps(metrics.as_dict(), indent=2))
    if plots:
        from railslip_sim.evaluation.plots import PLOTS

        for name in cfg.entry.plots:  # the plant's plot set (plant registry)
            PLOTS[name](traces, run_dir, title=title, wheel_radius_m=cfg.wheel_radius_m)


def _progress_bar(fraction: float) -> None:
    done = int(40 * fraction)
    sys.stderr.write(f"\r[{'#' * done}{'.' * (40 - done)}] {100 * fraction:5.1f} %")
    if fraction >= 1.0:
        sys.stderr.write("\n")
    sys.stderr.flush()


@file_errors_as_one_line
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", type=Path, default=config_dir() / "ep07_sec3.yaml")
    parser.add_argument("--controller", type=Path, action="append", default=None,
                        help="controller parameter file; repeat to layer files (e.g. a fitted TSK model)")
    parser.add_argument("--out", type=Path, default=Path("runs"))
    parser.add_argument("--no-plots", action="store_true")
    parser.add_argument("--bag", action="store_true", help="also write the run as a bag (run folder/bag)")
    args = parser.parse_args(argv)
    args.controller = args.controller or [config_dir() / "ep07_theorem3.yaml"]
    started = time.perf_counter()
    try:
        traces, metrics, cfg, law = run_files(args.scenario, args.controller, _progress_bar,
                                              say=lambda path: print(f"offline loop: {path}", flush=True))
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    wall = time.perf_counter() - started
    run_dir = new_run_dir(args.out, law.name)
    save_run(run_dir, traces, metrics, args.scenario, args.controller, f"{law.name} on {args.scenario.name}",
             plots=not args.no_plots)
    if args.bag:
        from railslip_control.runtime.parameters import current_map
        from railslip_sim.ros.bag_rerun import write_run_bag

        write_run_bag(traces, run_dir / "bag", current_map(load_params_file(*args.controller)))
    print(f"law {law.name}, scenario {args.scenario.name}: {traces['t_s'][-1] + cfg.scenario.control_period_s:.2f} s "
          f"simulated in {wall:.2f} s")
    print(metrics.format())
    print(f"results in {run_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
