# SPDX-License-Identifier: Apache-2.0
"""The scenario suite: every law against every scenario, side by side.

    ros2 run railslip suite [--out runs/suite] [--laws theorem3 pi_slip ...] [--jobs 2]
    ros2 run railslip suite --list   # load and list every scenario and law file, run nothing
    ros2 run railslip suite --no-noise   # without the noise scenarios of config/suite/noise

Scenarios: ``config/ep07_sec3.yaml`` (the paper's run), ``config/ep07_dry_to_wet.yaml`` and
``config/suite/*.yaml``. Laws: the eight of ``config/ep07_<law>.yaml`` that fit the plant (the
torque-input variants need tau = 0, so they run only on ep07_sec3_torque_input) and the three
baselines (``config/ep07_pi_slip.yaml``, ``ep07_readhesion.yaml``, ``ep07_sliding_mode.yaml``).
Runs go to a process pool (one per core) with progress on stderr; the report is
``report.md`` (the table) and ``comparison.png``, plus ``results.json``.

Verdicts, from the plant's ground truth after the first 0.5 s (thresholds stated, not tuned per
run):
- ``stable``: |s - s_d| <= 0.02 throughout;
- ``limit cycle``: bounded (|s| <= 0.5) but |s - s_d| exceeded 0.02;
- ``lost``: |s| > 0.5 at some point (the wheel spun up or locked).
For braking scenarios, the stopping-distance extension is (d - d_ideal)/d_ideal, with d_ideal the
distance an ideal brake needs that uses all the available adhesion mu_max,true(v, t) N(t) at every
instant (integrated from the same initial speed to the same stop speed).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from concurrent.futures import as_completed
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from railslip_control.laws import registry
from railslip_control.paths import config_dir
from railslip_sim.evaluation.engine import process_pool
from railslip_sim.evaluation.metrics import judged_metrics
from railslip_sim.plants.ep07_bogie import ideal_stopping_distance  # noqa: F401  (the EP07 one, for callers)
from railslip_sim.cli import file_errors_as_one_line

STABLE_BAND = 0.02
LOST_SLIP = 0.5
LAWS = registry.SUITE_LAWS  # the law registry's: every law that fits the EP07 lag plant


def scenarios() -> list[Path]:
    cfg = config_dir()
    return [cfg / "ep07_sec3.yaml", cfg / "ep07_dry_to_wet.yaml", *sorted((cfg / "suite").glob("*.yaml")),
            *adhesion_loss_scenarios()]


def adhesion_loss_scenarios() -> list[Path]:
    """``config/adhesion_loss/*.yaml`` (issue 14): drops with return at tau = 0.3 s and 0.05 s, a
    low-adhesion patch, a wet start, braking 30 m/s -> stop on mu_max 0.08. Their own figures and
    the bang-bang bound: ``python -m railslip_sim.evaluation.adhesion_loss`` (docs/adhesion_loss.md)."""
    return sorted((config_dir() / "adhesion_loss").glob("*.yaml"))


def noise_scenarios() -> list[Path]:
    """``config/suite/noise/*.yaml``: the Sec. 3 run under the sensor models of
    :mod:`railslip_sim.plants.sensors` (white, 5 Hz and 50 Hz band-limited noise on v and on omega
    at 0.2, 1 and 3 %, encoder counting, a 20 ms velocity delay, outliers); docs/estimation.md."""
    return sorted((config_dir() / "suite" / "noise").glob("*.yaml"))


@dataclass
class CaseResult:
    law: str
    scenario: str
    rms_slip_error: float
    max_slip_error: float
    adhesion_utilisation: float
    torque_total_variation_nm: float
    stopping_extension: float
    verdict: str
    wall_s: float
    simulated_s: float = math.nan  # length of the run (shorter than the scenario's when it stops early)


def verdict(traces) -> str:
    after = traces["t_s"] >= 0.5
    if not after.any():
        return "too short"
    s = traces["slip"][after]
    return _verdict(s, s - traces["s_d"][after])


def _verdict(s, e) -> str:
    """The verdict from the slip ``s`` and its error ``e`` after the first 0.5 s."""
    if np.any(~np.isfinite(s)) or np.max(np.abs(s)) > LOST_SLIP:
        return "lost"
    return "stable" if np.max(np.abs(e)) <= STABLE_BAND else "limit cycle"


def run_case(law: str, scenario: Path) -> CaseResult:
    """One law on one scenario; the controller file is ``config/<the plant's config_prefix>_<law>.yaml``
    (plant registry: ep07_<law>.yaml for the EP07 bogie)."""
    from railslip_control.runtime.parameters import load_params_file
    from railslip_sim.scenarios.loader import load_scenario

    started = time.perf_counter()
    cfg = load_scenario(scenario)
    return run_configured(law, load_params_file(config_dir() / f"{cfg.entry.config_prefix}_{law}.yaml"), cfg,
                          scenario.stem, started)


def run_configured(law: str, values: dict, cfg, scenario_name: str, started: float | None = None) -> CaseResult:
    """One run of the controller parameters ``values`` on the loaded scenario ``cfg``, judged as
    the suite judges (the sweep runs its cases through here too)."""
    from railslip_control.runtime.parameters import make_estimator, make_law, make_supervisor
    from railslip_sim.scenarios.runner import check_offline_values, run_closed_loop

    started = time.perf_counter() if started is None else started
    check_offline_values(values)
    ctrl = make_law(values)
    plant = cfg.make_plant()
    traces = run_closed_loop(plant, ctrl, cfg.scenario, estimator=make_estimator(values),
                             supervisor=make_supervisor(values))
    return judge(law, traces, cfg, scenario_name, started)


# the trace fields judge reads (a sweep's batch keeps only these: runner.run_closed_loops(fields=))
JUDGED_FIELDS = ("t_s", "slip", "s_d", "adhesion_force_n", "available_force_n", "torque_command_nm", "velocity_m_s",
                 "distance_m")


def judge(law: str, traces, cfg, scenario_name: str, started: float) -> CaseResult:
    """The suite's judgement of one run's traces on the loaded scenario ``cfg`` (metrics, stopping
    extension, verdict; wall time since ``started``)."""
    rms, worst, utilisation, variation, s, e = judged_metrics(traces)  # run_metrics' values, one window
    return _result(law, traces, cfg, scenario_name, started, rms, worst, utilisation, variation, _verdict(s, e))


def judge_batch(laws, block, names, steps, traces, cfgs, scenario_names, started) -> list:
    """:func:`judge` of every case ``c`` of a lock-step batch (runner.run_closed_loops(batches=)):
    ``block[c, :steps[c]]`` holds its traces, the fields ``names`` on the last axis, ``traces[c]`` the
    same as a dict of views. Per case the CaseResult judge gives, bit for bit (but the wall time), or the
    exception it raises. With numba the metrics and verdicts of all cases come from one compiled pass over
    the block (:mod:`railslip_sim.evaluation.compiled_judgement`: numpy's operations and sums, in its
    order); a case it flags (no sample in the window, no force available) and every case without numba is
    judged by :func:`judge`. Beyond the paper: speed only."""
    from railslip_sim.plants import compiled

    nc = block.shape[0]
    out: list = [None] * nc
    col = {name: j for j, name in enumerate(names)}
    if compiled.enabled() and all(f in col for f in JUDGED_FIELDS):
        from railslip_sim.evaluation import compiled_judgement as CJ

        metrics, codes = np.empty((nc, 4)), np.empty(nc, dtype=np.int64)
        cols = np.array([col[f] for f in ("t_s", "slip", "s_d", "adhesion_force_n", "available_force_n",
                                          "torque_command_nm")], dtype=np.int64)
        CJ.judge_rows(block, np.asarray(steps, dtype=np.int64), cols, 0.5, LOST_SLIP, STABLE_BAND, metrics, codes)
        verdicts = {CJ.STABLE: "stable", CJ.LIMIT_CYCLE: "limit cycle", CJ.LOST: "lost"}
        for c, (code, (rms, worst, utilisation, variation)) in enumerate(zip(codes.tolist(), metrics.tolist())):
            if code in verdicts:
                out[c] = _result(laws[c], traces[c], cfgs[c], scenario_names[c], started[c], rms, worst, utilisation,
                                 variation, verdicts[code])
    for c in range(nc):
        if out[c] is None:
            try:
                out[c] = judge(laws[c], traces[c], cfgs[c], scenario_names[c], started[c])
            except Exception as exc:  # noqa: BLE001 - returned with its case, as judge raises it
                out[c] = exc
    return out


def _result(law, traces, cfg, scenario_name, started, rms, worst, utilisation, variation, verdict_) -> CaseResult:
    extension = math.nan
    ideal = cfg.entry.ideal_stopping_distance  # the plant's (registry); None: no extension to report
    if cfg.scenario.stop_below_m_s is not None and ideal is not None:
        v_stop = cfg.scenario.stop_below_m_s
        stopped = abs(traces["velocity_m_s"][-1]) <= v_stop + 0.05
        if stopped:
            d_ideal = ideal(cfg.plant, cfg.scenario.v0_m_s, v_stop)
            extension = (traces["distance_m"][-1] - d_ideal) / d_ideal
        else:
            extension = math.inf  # did not stop within the scenario's duration
    return CaseResult(law, scenario_name, rms, worst, utilisation, variation, extension, verdict_,
                      time.perf_counter() - started,
                      traces["t_s"].size * cfg.scenario.control_period_s)


def run_suite(laws=LAWS, scenario_paths=None, jobs: int = 2, progress=None) -> list[CaseResult]:
    """All laws x scenarios; deterministic (each case is seeded by its scenario file)."""
    scenario_paths = scenario_paths or scenarios()
    cases = [(law, path) for path in scenario_paths for law in laws]
    results = []
    with process_pool(jobs) as pool:
        futures = {pool.submit(run_case, law, path): (law, path) for law, path in cases}
        for i, future in enumerate(as_completed(futures), 1):
            results.append(future.result())
            if progress is not None:
                progress(i, len(cases), results[-1])
    order = {c: i for i, c in enumerate(cases)}
    return sorted(results, key=lambda r: order[(r.law, next(p for p in scenario_paths if p.stem == r.scenario))])


def _fmt(x: float, pct: bool = False) -> str:
    if isinstance(x, float) and math.isnan(x):
        return "-"
    if isinstance(x, float) and math.isinf(x):
        return "no stop"
    return f"{100 * x:.1f} %" if pct else f"{x:.4f}"


def markdown(results: list[CaseResult]) -> str:
    lines = ["| scenario | law | verdict | adhesion utilisation | RMS e_s | max e_s | torque TV [MN m] | "
             "stopping extension |", "|---|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r.scenario} | {r.law} | {r.verdict} | {_fmt(r.adhesion_utilisation, True)} | "
                     f"{_fmt(r.rms_slip_error)} | {_fmt(r.max_slip_error)} | {r.torque_total_variation_nm / 1e6:.2f} | "
                     f"{_fmt(r.stopping_extension, True)} |")
    return "\n".join(lines)


def plot(results: list[CaseResult], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    laws = list(dict.fromkeys(r.law for r in results))
    scen = list(dict.fromkeys(r.scenario for r in results))
    grid = np.array([[next(r.adhesion_utilisation for r in results if r.law == law and r.scenario == s)
                      for law in laws] for s in scen])
    fig, ax = plt.subplots(figsize=(1.1 * len(laws) + 3, 0.5 * len(scen) + 2))
    im = ax.imshow(100 * np.clip(grid, 0, 1), cmap="RdYlGn", vmin=50, vmax=100, aspect="auto")
    ax.set_xticks(range(len(laws)), laws, rotation=45, ha="right")
    ax.set_yticks(range(len(scen)), scen)
    for i in range(len(scen)):
        for j in range(len(laws)):
            v = next(r for r in results if r.law == laws[j] and r.scenario == scen[i])
            ax.text(j, i, f"{100 * v.adhesion_utilisation:.0f}\n{v.verdict[:6]}", ha="center", va="center", fontsize=7)
    fig.colorbar(im, ax=ax, label="adhesion utilisation [%]")
    ax.set_title("Adhesion utilisation and verdict, every law on every scenario")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _law_file_problem(law: str, path: Path, load) -> str | None:
    if not path.is_file():
        return f"no law {law!r} in the suite: {path} does not exist (laws: {', '.join(LAWS)})"
    try:
        load(path)
    except (OSError, ValueError) as exc:
        return f"{path}: {exc}"
    return None


def law_file_problems(laws) -> list[str]:
    """Why a law of ``laws`` cannot run in the suite (its ``config/ep07_<law>.yaml`` missing or not
    loading); empty when every one can."""
    from railslip_control.runtime.parameters import load_params_file

    return [p for p in (_law_file_problem(law, config_dir() / f"ep07_{law}.yaml", load_params_file) for law in laws) if p]


def list_cases(laws=LAWS) -> int:
    """Print ``scenario <stem> <path>`` and ``law <name> <path>`` for every file the suite would
    use, each loaded (a file that does not load is an error, exit code 2)."""
    from railslip_control.runtime.parameters import load_params_file
    from railslip_sim.scenarios.loader import load_scenario

    problems = []
    for kind, paths in (("scenario", scenarios()), ("noise", noise_scenarios())):
        for path in paths:
            try:
                load_scenario(path)
                print(f"{kind} {path.stem} {path}")
            except ValueError as exc:
                problems.append(str(exc))
    for law in laws:
        path = config_dir() / f"ep07_{law}.yaml"
        problem = _law_file_problem(law, path, load_params_file)
        if problem:
            problems.append(problem)
        else:
            print(f"law {law} {path}")
    for problem in problems:
        print(f"error: {problem}", file=sys.stderr)
    return 2 if problems else 0


@file_errors_as_one_line
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Every law on every scenario, side by side.")
    parser.add_argument("--out", type=Path, default=Path("runs") / "suite")
    parser.add_argument("--laws", nargs="*", default=list(LAWS))
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--no-noise", action="store_true",
                        help="leave out the noise scenarios of config/suite/noise (docs/estimation.md)")
    parser.add_argument("--list", action="store_true",
                        help="load every scenario and law file, print them and exit (runs nothing)")
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f"--jobs must be >= 1, got {args.jobs}")
    if args.list:
        return list_cases(tuple(args.laws))
    problems = law_file_problems(tuple(args.laws))  # before the runs: a typo costs no minutes
    if problems:
        for problem in problems:
            print(f"error: {problem}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)  # likewise an --out that cannot be made

    def progress(i, n, r):
        sys.stderr.write(f"[{i:3d}/{n}] {r.scenario:<22} {r.law:<14} {r.verdict:<12} {r.wall_s:5.1f} s\n")

    started = time.perf_counter()
    paths = scenarios() + ([] if args.no_noise else noise_scenarios())
    results = run_suite(tuple(args.laws), paths, jobs=args.jobs, progress=progress)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.json").write_text(json.dumps([asdict(r) for r in results], indent=2, default=str))
    table = markdown(results)
    (args.out / "report.md").write_text("# railslip scenario suite\n\n" + table + "\n")
    plot(results, args.out / "comparison.png")
    print(table)
    print(f"\n{len(results)} runs in {time.perf_counter() - started:.0f} s; report in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
