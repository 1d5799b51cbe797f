# SPDX-License-Identifier: Apache-2.0
"""Sweeps: a grid and/or a Monte-Carlo study over scenario and gain parameters, times laws, on Dask.

    ros2 run railslip sweep config/sweeps/ep07_gain_and_adhesion.yaml [--out DIR]
        [--scheduler tcp://HOST:8786 | --workers N] [--batch N] [--list] [--case K] [--no-plots]

A sweep file (YAML) holds one ``sweep:`` mapping:

=================  ==============================================================================
key                meaning
=================  ==============================================================================
name               the sweep's name (default: the file's stem); the output folder's default name
scenario           scenario file, relative to the sweep file's folder or to config/
laws               law names; each runs its controller file ``controller`` (default
                   ``ep07_{law}.yaml``, resolved as ``scenario``)
controller         pattern of the controller file, ``{law}`` replaced by the law's name
set                fixed values for every case: ``{name: value}``
grid               ``{name: [v1, v2, ...]}``: every combination of the lists (cartesian product)
monte_carlo        ``samples`` (count), ``seed`` (int), ``draw: {name: {uniform: [lo, hi]} |
                   {normal: [mean, std]} | {integers: [lo, hi]} | {choice: [a, b, ...]}}``
metrics            the metrics plotted against each swept parameter (default: rms_slip_error,
                   adhesion_utilisation)
=================  ==============================================================================

A parameter name is a controller parameter (docs/parameters.md: ``gains.k``, ``s_d`` ...) or a
scenario parameter (railslip_sim/scenarios/loader.py: ``plant.torque_lag_s``, ``seed``,
``duration_s`` ...); ``control_period_s`` is both and is set in both. A name that is neither is
an error that names it. Cases: every grid point times every Monte-Carlo sample times every law,
numbered in that order; each law sees the same draws (paired comparison).

Deterministic: sample ``i`` is drawn from ``numpy.random.default_rng([seed, i])``, so a case's
values do not depend on how many samples there are or where it runs, and the results table holds
every value a case was run with. The sensor-noise seed is the scenario's ``seed`` unless the sweep
sets or draws it. ``--case K`` re-runs case K alone, in this process, and prints its row.

Output (``--out``, default ``runs/sweep_<name>``): ``results.csv`` (one row per case: its
parameters, status, the suite's metrics and verdict, the error of a failed case), ``report.md``
(per law: verdict counts and metric ranges; every failed case with its parameters; every case in
the suite's table), ``plots/<metric>_vs_<parameter>.png`` and a copy of the sweep file.

Runs on :mod:`railslip_sim.evaluation.engine`: a local cluster of one worker process per core by
default, or the cluster at ``--scheduler``; the same code either way. Beyond the paper.
"""

from __future__ import annotations

import argparse
import csv
import functools
import gc
import itertools
import math
import os
import shutil
import sys
import threading
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from railslip_control.paths import config_dir
from railslip_msgs_py.contract.parameters import read_yaml
from railslip_sim.cli import file_errors_as_one_line

METRICS = ("rms_slip_error", "max_slip_error", "adhesion_utilisation", "torque_total_variation_nm",
           "stopping_extension")
DEFAULT_PLOT_METRICS = ("rms_slip_error", "adhesion_utilisation")
DISTRIBUTIONS = ("uniform", "normal", "integers", "choice")
_KEYS = {"name", "scenario", "laws", "controller", "set", "grid", "monte_carlo", "metrics"}


class SweepError(ValueError):
    """A sweep file that cannot be run; the message says which key or parameter and why."""


@dataclass(frozen=True)
class SweepCase:
    """One run: a law's controller file and the scenario file, with the values that differ."""

    case: int
    law: str
    controller_file: str
    scenario_file: str
    values: tuple[tuple[str, Any], ...]  # every swept or set parameter of this case, by name

    def params(self) -> dict[str, Any]:
        return dict(self.values)


@dataclass(frozen=True)
class Sweep:
    name: str
    source: Path
    cases: tuple[SweepCase, ...]
    swept: tuple[str, ...]  # parameter names that vary (grid and Monte-Carlo), in file order
    plot_metrics: tuple[str, ...]


# -- reading a sweep file -----------------------------------------------------------------------
def _resolve(name: str, base: Path) -> Path:
    path = Path(name)
    if path.is_absolute():
        candidates = [path]
    else:
        candidates = [base / path, config_dir() / path]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise SweepError(f"no file {name!r} (looked in {', '.join(str(c.parent) for c in candidates)})")


_ROUTES: dict[str, str] = {}  # _route's answers (both tables are fixed when their modules are imported)


def _route(name: str) -> str:
    """'controller', 'scenario' or 'both' for a parameter name; SweepError if it is neither."""
    route = _ROUTES.get(name)
    if route is not None:
        return route
    from railslip_control.runtime.parameters import SPECS
    from railslip_sim.scenarios.loader import SCENARIO_DEFAULTS

    ctrl, scen = name in SPECS, name in SCENARIO_DEFAULTS
    if ctrl or scen:
        route = _ROUTES[name] = "both" if ctrl and scen else "controller" if ctrl else "scenario"
        return route
    raise SweepError(f"{name!r} is neither a controller parameter (docs/parameters.md) nor a scenario "
                     f"parameter (railslip_sim/scenarios/loader.py)")


def _plain(value: Any) -> Any:
    """YAML lists as tuples (the parameter tables want tuples), numpy scalars as Python ones."""
    if isinstance(value, list):
        return tuple(_plain(v) for v in value)
    if isinstance(value, np.generic):
        return value.item()
    return value


def _draw(rng: np.random.Generator, name: str, spec: Any) -> Any:
    if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in DISTRIBUTIONS:
        raise SweepError(f"monte_carlo.draw.{name}: want one of {{{', '.join(DISTRIBUTIONS)}: [...]}}, got {spec!r}")
    (kind, args), = spec.items()
    if kind == "choice":
        if not isinstance(args, list) or not args:
            raise SweepError(f"monte_carlo.draw.{name}.choice: want a non-empty list")
        return _plain(args[int(rng.integers(len(args)))])
    if not (isinstance(args, list) and len(args) == 2 and all(isinstance(a, (int, float)) for a in args)):
        raise SweepError(f"monte_carlo.draw.{name}.{kind}: want [a, b], got {args!r}")
    a, b = args
    if kind == "uniform":
        return float(rng.uniform(a, b))
    if kind == "normal":
        return float(rng.normal(a, b))
    if int(a) != a or int(b) != b or b <= a:
        raise SweepError(f"monte_carlo.draw.{name}.integers: want integers lo < hi, got {args!r}")
    return int(rng.integers(int(a), int(b)))


def load_sweep(path: str | Path) -> Sweep:
    """Read and expand a sweep file into its cases; SweepError says what is wrong."""
    path = Path(path)
    doc = read_yaml(path, "sweep file", SweepError)
    spec = (doc or {}).get("sweep") if isinstance(doc, dict) else None
    if not isinstance(spec, dict):
        raise SweepError(f"{path} has no 'sweep:' mapping")
    unknown = sorted(set(spec) - _KEYS)
    if unknown:
        raise SweepError(f"{path}: unknown key(s) {', '.join(unknown)} (known: {', '.join(sorted(_KEYS))})")
    base = path.parent
    scenario = _resolve(str(spec.get("scenario", "ep07_sec3.yaml")), base)
    laws = spec.get("laws")
    if not isinstance(laws, list) or not laws:
        raise SweepError(f"{path}: 'laws' must be a non-empty list of law names")
    from railslip_control.laws import registry

    bad = [law for law in laws if law not in registry.LAWS]
    if bad:
        raise SweepError(f"{path}: unknown law(s) {', '.join(map(str, bad))} (known: {', '.join(registry.LAWS)})")
    pattern = str(spec.get("controller", "ep07_{law}.yaml"))
    controllers = {law: _resolve(pattern.format(law=law), base) for law in laws}

    fixed = {name: _plain(value) for name, value in (spec.get("set") or {}).items()}
    grid = spec.get("grid") or {}
    if not isinstance(grid, dict) or any(not isinstance(v, list) or not v for v in grid.values()):
        raise SweepError(f"{path}: 'grid' must map parameter names to non-empty lists")
    mc = spec.get("monte_carlo") or {}
    if mc and (set(mc) - {"samples", "seed", "draw"} or not isinstance(mc.get("draw"), dict)):
        raise SweepError(f"{path}: 'monte_carlo' wants samples, seed and draw: {{name: distribution}}")
    samples = int(mc.get("samples", 1)) if mc else 1
    if samples < 1:
        raise SweepError(f"{path}: monte_carlo.samples must be >= 1")
    seed = int(mc.get("seed", 0)) if mc else 0
    draws = mc.get("draw", {}) if mc else {}
    for name in [*fixed, *grid, *draws]:
        _route(name)
    twice = sorted((set(fixed) & set(grid)) | (set(fixed) & set(draws)) | (set(grid) & set(draws)))
    if twice:
        raise SweepError(f"{path}: {', '.join(twice)} given more than once (set, grid, monte_carlo)")
    metrics = tuple(spec.get("metrics", DEFAULT_PLOT_METRICS))
    if set(metrics) - set(METRICS):
        raise SweepError(f"{path}: unknown metric(s) {sorted(set(metrics) - set(METRICS))} (known: {METRICS})")

    points = [dict(zip(grid, combo)) for combo in itertools.product(*grid.values())] if grid else [{}]
    sample_values = []
    for i in range(samples):
        rng = np.random.default_rng([seed, i])
        sample_values.append({name: _draw(rng, name, d) for name, d in draws.items()})
    cases, number = [], 0
    for point in points:
        for drawn in sample_values:
            values = {**fixed, **{k: _plain(v) for k, v in point.items()}, **drawn}
            for law in laws:
                cases.append(SweepCase(number, law, str(controllers[law]), str(scenario), tuple(values.items())))
                number += 1
    return Sweep(str(spec.get("name", path.stem)), path, tuple(cases), tuple([*grid, *draws]), metrics)


# -- running one case (on a worker) ---------------------------------------------------------------
def configure(case: SweepCase):
    """The controller values and the scenario of a case; ValueError names a value that is invalid."""
    from railslip_control.runtime.parameters import load_params_file, validate
    from railslip_sim.scenarios.loader import build_scenario, load_scenario

    ctrl, scen = {}, {}
    for name, value in case.values:
        route = _route(name)
        if route in ("controller", "both"):
            ctrl[name] = value
        if route in ("scenario", "both"):
            scen[name] = value
    base_values = _read_once(load_params_file, case.controller_file)  # checked by load_params_file
    values = {**base_values, **ctrl}
    reasons = validate(values, known_valid=base_values.keys() - ctrl.keys())
    if reasons:
        raise ValueError("; ".join(reasons))
    from railslip_sim.scenarios.runner import check_offline_values

    check_offline_values(values)  # a swept demand.torque_nm would give every row the law alone
    base = _read_once(load_scenario, case.scenario_file)
    held = _VALID_BASE.get(id(base))
    if held is None or held[0] is not base:  # every value of the base (file and defaults) checked once
        from railslip_sim.scenarios.loader import scenario_parameters
        from railslip_msgs_py.contract.parameters import validate as validate_scenario

        held = _VALID_BASE[id(base)] = (base, not validate_scenario(scenario_parameters(), base.values))
    known = base.values.keys() - scen.keys() if held[1] else ()
    return values, build_scenario({**base.values, **scen}, known_valid=known)


_VALID_BASE: dict[int, tuple] = {}  # id(a parsed scenario of _read_once) -> (it, all its values pass their checks)


_READ: dict = {}
# what _read_once gave in the task (run_sweep_cases) a thread runs, by thread id (a plain dict: the functions
# of a sweep started as ``python -m`` are pickled with their module's globals, and a threading.local is not)
_TASK_READ: dict[int, dict] = {}


def _stamp(path: str) -> tuple[int, int]:
    st = os.stat(path)
    return st.st_mtime_ns, st.st_size


def _read_once(load, path: str):
    """``load(path)``, parsed once per worker process while none of the files it read changed (the file and
    the ``base_params_file`` chain it names, wherever they are: each stamped): a sweep's cases share their
    files, and parsing them again per case cost a third of a compiled run. The result is shared: callers
    copy what they change. Within one task of :func:`run_sweep_cases` the files are stamped once, at
    its first case (the stamps cost 0.35 ms a case: a third of a case's Python in a lock-step task)."""
    from railslip_msgs_py.contract.parameters import READ_FILES

    ident = threading.get_ident()
    memo = _TASK_READ.get(ident)
    if memo is not None and (load, path) in memo:
        return memo[(load, path)]
    key = (load.__module__, load.__name__, os.path.abspath(path))
    held = _READ.get(key)
    try:
        fresh = held is not None and all(_stamp(f) == stamp for f, stamp in held[0])
    except OSError:  # a file of the chain is gone: read again (and say why, as load says it)
        fresh = False
    if not fresh:
        outer = READ_FILES.get(ident)
        READ_FILES[ident] = files = []
        try:
            try:  # before the read, as every file of the chain (READ_FILES): an edit made while it is read
                first = _stamp(path)  # is then seen at the next call, not kept out for ever
            except OSError:
                first = None  # load says why
            value = load(path)
        finally:
            if outer is None:
                del READ_FILES[ident]
            else:
                READ_FILES[ident] = outer + files
        stamps = {key[2]: first}
        for f, stamp in files:
            stamps.setdefault(f, stamp)
        held = _READ[key] = (tuple(stamps.items()), value)
    if memo is not None:
        memo[(load, path)] = held[1]
    return held[1]


def run_sweep_case(case: SweepCase) -> dict[str, Any]:
    """Run one case and judge it as the suite does: a dict of the suite's result fields plus the
    simulated time. Depends on the case alone (seeded by its values)."""
    from railslip_sim.evaluation.suite import run_configured

    started = time.perf_counter()
    values, cfg = configure(case)
    result = run_configured(case.law, values, cfg, Path(case.scenario_file).stem, started)
    return asdict(result)


def run_sweep_cases(cases) -> list[tuple[Any, str]]:
    """On a worker: the cases of one task, each as :func:`run_sweep_case` gives it, as
    (value, "") or (None, "ExceptionType: message") (engine.run_batch's form: a case that fails fails
    alone). The cases that share a structure run in lock step in one compiled call
    (runner.run_closed_loops: the same results as one by one; a case's ``wall_s`` is its setup, its
    share of the batch and its judgement). Python's cyclic garbage collector is paused for the task
    (its objects are freed by their reference counts; the worker's collections cost ~5 % of a task); the
    case files are stamped once for the task (_read_once)."""
    from railslip_control.runtime.memo import scope

    paused = gc.isenabled()
    gc.disable()
    _TASK_READ[threading.get_ident()] = {}
    try:
        with scope():  # the frozen settings the cases build from values they share, built once for the task
            return _run_cases(cases)
    finally:
        del _TASK_READ[threading.get_ident()]
        if paused:
            gc.enable()


@functools.lru_cache(maxsize=64)
def _stem(path: str) -> str:
    return Path(path).stem


def _failure(exc: BaseException) -> tuple[None, str]:
    return None, f"{type(exc).__name__}: {exc}"


def _run_cases(cases) -> list[tuple[Any, str]]:
    from railslip_control.runtime.parameters import build_settings, make_estimator, make_law, make_supervisor
    from railslip_sim.evaluation.suite import JUDGED_FIELDS, judge, judge_batch
    from railslip_sim.scenarios.runner import run_closed_loops

    out: list = [None] * len(cases)
    ready = []
    for i, case in enumerate(cases):
        started = time.perf_counter()
        try:
            values, cfg = configure(case)
            built = build_settings(values)  # the law's, the estimator's and the supervisor's (frozen, shared)
            objs = (cfg.make_plant(), make_law(values, built), make_estimator(values, built),
                    make_supervisor(values, built))
        except Exception as exc:  # noqa: BLE001 - reported with its case
            out[i] = _failure(exc)
            continue
        ready.append((i, case, cfg, objs, time.perf_counter() - started))
    shares: list = []
    batches: list = []
    traces = run_closed_loops([r[3] for r in ready], [r[2].scenario for r in ready], shares, reuse=True,
                              fields=JUDGED_FIELDS, batches=batches)
    judged: list = [None] * len(ready)
    for members, block, names, steps in batches:  # a lock-step batch's cases judged in one pass (same results)
        ran = [c for c, m in enumerate(members) if steps[c]]
        if not ran:
            continue
        t0 = time.perf_counter()
        rows = [ready[members[c]] for c in ran]
        results = judge_batch([r[1].law for r in rows], block if len(ran) == len(members) else block[ran], names,
                              [steps[c] for c in ran], [traces[members[c]] for c in ran], [r[2] for r in rows],
                              [_stem(r[1].scenario_file) for r in rows], [0.0] * len(rows))
        each = (time.perf_counter() - t0) / len(ran)
        for c, result in zip(ran, results):
            judged[members[c]] = (result, each)
    for j, ((i, case, cfg, _objs, setup_s), tr, share) in enumerate(zip(ready, traces, shares)):
        started = time.perf_counter() - setup_s - share
        try:
            if isinstance(tr, BaseException):
                raise tr
            if judged[j] is None:
                result = judge(case.law, tr, cfg, _stem(case.scenario_file), started)
            else:
                result, each = judged[j]
                if isinstance(result, BaseException):
                    raise result
                result.wall_s = setup_s + share + each  # its setup, its share of the batch and of the judgement
            out[i] = (dict(result.__dict__), "")  # asdict's dict (CaseResult holds floats and strings)
        except Exception as exc:  # noqa: BLE001 - reported with its case
            out[i] = _failure(exc)
    return out


# -- the table, the report, the plots ---------------------------------------------------------------
def result_rows(sweep: Sweep, outcomes) -> list[dict[str, Any]]:
    """One row per case, in case order: case, law, its parameters, status, metrics, verdict, error."""
    names = list(dict.fromkeys(name for case in sweep.cases for name, _ in case.values))
    rows = []
    for case, outcome in zip(sweep.cases, outcomes):
        params = case.params()
        row = {"case": case.case, "law": case.law, **{n: params.get(n, "") for n in names}}
        if outcome.ok:
            r = outcome.value
            row.update(status="ok", verdict=r["verdict"], **{m: r[m] for m in METRICS},
                       simulated_s=r.get("simulated_s", math.nan), error="", wall_s=r["wall_s"])
        else:
            row.update(status="failed", verdict="", **{m: math.nan for m in METRICS}, simulated_s=math.nan,
                       error=outcome.error, wall_s=math.nan)
        rows.append(row)
    return rows


def _cell(value: Any) -> str:
    if isinstance(value, tuple):
        return "[" + ", ".join(_cell(v) for v in value) + "]"
    return repr(value) if isinstance(value, float) else str(value)


def write_csv(rows: list[dict[str, Any]], path: Path) -> None:
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        for row in rows:
            writer.writerow({k: _cell(v) for k, v in row.items()})


def _span(x: list[float], pct: bool = False) -> str:
    if not x:
        return "-"
    return f"{100 * min(x):.1f} .. {100 * max(x):.1f} %" if pct else f"{min(x):.4f} .. {max(x):.4f}"


def report(sweep: Sweep, rows: list[dict[str, Any]], engine: str, wall_s: float) -> str:
    from railslip_sim.evaluation.suite import CaseResult, markdown

    ok = [r for r in rows if r["status"] == "ok"]
    failed = [r for r in rows if r["status"] != "ok"]
    simulated = sum(r["simulated_s"] for r in ok if math.isfinite(r["simulated_s"]))
    lines = [f"# railslip sweep: {sweep.name}", "",
             f"Sweep file `{sweep.source}`: {len(rows)} cases, {len(failed)} failed; {engine}.",
             f"Wall time {wall_s:.1f} s for {simulated:.1f} simulated s"
             + (f" ({simulated / wall_s:.1f} x real time, aggregate)." if wall_s > 0 else "."), "",
             "## Per law", "",
             "| law | cases | stable | limit cycle | lost | failed | RMS e_s (min .. max) | adhesion utilisation (min .. max) |",
             "|---|---|---|---|---|---|---|---|"]
    for law in dict.fromkeys(r["law"] for r in rows):
        mine = [r for r in rows if r["law"] == law]
        good = [r for r in mine if r["status"] == "ok"]
        count = {v: sum(r["verdict"] == v for r in good) for v in ("stable", "limit cycle", "lost")}
        rms = [r["rms_slip_error"] for r in good]
        util = [r["adhesion_utilisation"] for r in good]
        lines.append(f"| {law} | {len(mine)} | {count['stable']} | {count['limit cycle']} | {count['lost']} | "
                     f"{len(mine) - len(good)} | {_span(rms)} | {_span(util, True)} |")
    params = [k for k in rows[0] if k not in ("case", "law", "status", "verdict", "error", "wall_s", "simulated_s",
                                               *METRICS)]
    if failed:
        lines += ["", "## Failed cases", "", "| case | law | parameters | error |", "|---|---|---|---|"]
        for r in failed:
            lines.append(f"| {r['case']} | {r['law']} | {', '.join(f'{p}={_cell(r[p])}' for p in params)} | "
                         f"{r['error']} |")
    lines += ["", "## Every case", "", "The suite's table; the scenario column names the case and its parameters.", ""]
    results = [CaseResult(r["law"], f"#{r['case']} " + ", ".join(f"{p}={_cell(r[p])}" for p in params),
                          r["rms_slip_error"], r["max_slip_error"], r["adhesion_utilisation"],
                          r["torque_total_variation_nm"], r["stopping_extension"], r["verdict"], r["wall_s"])
               for r in ok]
    lines.append(markdown(results) if results else "(no case ran)")
    return "\n".join(lines) + "\n"


def plot(sweep: Sweep, rows: list[dict[str, Any]], folder: Path) -> list[Path]:
    """``<metric>_vs_<parameter>.png`` for every plotted metric and every numeric swept parameter."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    written = []
    ok = [r for r in rows if r["status"] == "ok"]
    laws = list(dict.fromkeys(r["law"] for r in rows))
    for param in sweep.swept:
        if not all(isinstance(r[param], (int, float)) and not isinstance(r[param], bool) for r in ok):
            continue
        for metric in sweep.plot_metrics:
            fig, ax = plt.subplots(figsize=(6, 4))
            for law in laws:
                pts = sorted((r[param], r[metric]) for r in ok if r["law"] == law and math.isfinite(r[metric]))
                if pts:
                    x, y = zip(*pts)
                    ax.plot(x, y, "o" if len(sweep.swept) > 1 else "o-", ms=4, label=law, alpha=0.8)
            ax.set_xlabel(param)
            ax.set_ylabel(metric)
            ax.set_title(f"{sweep.name}: {metric} vs {param}")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7)
            fig.tight_layout()
            path = folder / f"{metric}_vs_{param.replace('.', '_')}.png"
            fig.savefig(path, dpi=90)
            plt.close(fig)
            written.append(path)
    return written


# -- the whole sweep --------------------------------------------------------------------------------
def submission_order(cases) -> list[int]:
    """The cases' indices in the order :func:`run_sweep` submits them: grouped by law, controller file
    and scenario file, in case order within a group. A sweep file lists its laws interleaved (every grid
    point and draw once per law); submitted so, a task of 16 cases of two laws ran as two batches of 8,
    each paying for a whole 16-case block of the compiled batch (and a law with fewer than 4 cases in a
    task ran one case at a time)."""
    return sorted(range(len(cases)), key=lambda i: (cases[i].law, cases[i].controller_file, cases[i].scenario_file))


def run_sweep(sweep: Sweep, scheduler: str | None = None, workers: int | None = None, progress=None,
              batch_size: int | None = None) -> list:
    """Every case on the Dask engine; outcomes in case order (see engine.run_tasks; ``batch_size``
    cases per task, None: about eight tasks per worker, in multiples of the compiled batch's lanes). The
    results do not depend on the batching. The cases are submitted grouped by law, controller and
    scenario file (in case order within a group), so that a task's cases share one structure and run as
    one lock-step batch; the outcomes come back in case order."""
    from railslip_sim.evaluation.engine import TaskOutcome, dask_client, run_tasks
    from railslip_sim.scenarios.kernel import LANES

    cases = sweep.cases
    order = submission_order(cases)

    def back(outcome: TaskOutcome) -> TaskOutcome:
        return TaskOutcome(order[outcome.index], outcome.value, outcome.error)

    def shown(done: int, total: int, outcome: TaskOutcome) -> None:
        progress(done, total, back(outcome))

    with dask_client(scheduler, workers) as client:
        submitted = run_tasks(run_sweep_case, [cases[i] for i in order], client, shown if progress else None,
                              batch_size=batch_size, batch_fn=run_sweep_cases, granule=LANES)
    outcomes: list = [None] * len(cases)
    for outcome in submitted:
        outcomes[order[outcome.index]] = back(outcome)
    return outcomes


@file_errors_as_one_line
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="A grid and/or Monte-Carlo sweep of scenario and gain "
                                                 "parameters x laws, on Dask.")
    parser.add_argument("sweep_file", type=Path)
    parser.add_argument("--out", type=Path, default=None, help="output folder (default runs/sweep_<name>)")
    engine = parser.add_mutually_exclusive_group()
    engine.add_argument("--scheduler", default=None, help="address of a running Dask scheduler (tcp://host:8786)")
    engine.add_argument("--workers", type=int, default=None, help="local cluster size (default: one per core)")
    parser.add_argument("--list", action="store_true", help="print the cases and exit (runs nothing)")
    parser.add_argument("--case", type=int, default=None, help="re-run this case alone, here, and print its row")
    parser.add_argument("--no-plots", action="store_true")
    parser.add_argument("--batch", type=int, default=None,
                        help="cases per Dask task (default: about eight tasks per worker)")
    args = parser.parse_args(argv)
    if args.batch is not None and args.batch < 1:
        parser.error(f"--batch must be >= 1, got {args.batch}")
    if args.workers is not None and args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    try:
        sweep = load_sweep(args.sweep_file)
    except SweepError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.list:
        for case in sweep.cases:
            print(f"{case.case}\t{case.law}\t" + ", ".join(f"{k}={_cell(v)}" for k, v in case.values))
        return 0
    if args.case is not None:
        if not 0 <= args.case < len(sweep.cases):
            print(f"error: case {args.case} is not in 0..{len(sweep.cases) - 1}", file=sys.stderr)
            return 2
        from railslip_sim.evaluation.engine import TaskOutcome

        case = sweep.cases[args.case]
        try:
            outcome = TaskOutcome(0, run_sweep_case(case), "")
        except Exception as exc:  # noqa: BLE001 - reported as the engine reports it
            outcome = TaskOutcome(0, None, f"{type(exc).__name__}: {exc}")
        row = result_rows(Sweep(sweep.name, sweep.source, (case,), sweep.swept, sweep.plot_metrics), [outcome])[0]
        print(",".join(row))
        print(",".join(_cell(v) for v in row.values()))
        return 0 if outcome.ok else 1
    from railslip_sim.evaluation.engine import EngineError, progress_bar

    out = args.out or Path("runs") / f"sweep_{sweep.name}"
    out.mkdir(parents=True, exist_ok=True)
    where = f"scheduler {args.scheduler}" if args.scheduler else \
        f"local Dask cluster of {args.workers or __import__('os').cpu_count()} worker processes"
    started = time.perf_counter()
    try:
        outcomes = run_sweep(sweep, args.scheduler, args.workers, progress_bar(f"sweep {sweep.name}"), args.batch)
    except EngineError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    wall = time.perf_counter() - started
    rows = result_rows(sweep, outcomes)
    write_csv(rows, out / "results.csv")
    (out / "report.md").write_text(report(sweep, rows, where, wall))
    shutil.copyfile(sweep.source, out / "sweep.yaml")
    if not args.no_plots:
        plot(sweep, rows, out / "plots")
    failed = [r for r in rows if r["status"] != "ok"]
    for r in failed:
        print(f"case {r['case']} ({r['law']}) failed: {r['error']}", file=sys.stderr)
    print(f"{len(rows)} cases, {len(failed)} failed, in {wall:.1f} s on the {where}; results in {out}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
