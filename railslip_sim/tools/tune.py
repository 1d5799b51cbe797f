# SPDX-License-Identifier: Apache-2.0
"""Noise-aware tuning: score candidate gains on a set of scenarios, pick the best, write the file.

    python -m railslip_sim.tools.tune --law theorem3 \\
        --grid gains.k=100,200,400 gains.k_ft=100,300,1000 gains.beta=30,100,300 \\
        [--refine 40] [--jobs 2] [--write config/ep07_theorem3.yaml]

Beyond the paper (it gives no gains). A candidate is a set of controller parameters (ROS names)
laid over the law's shipped file ``config/ep07_<law>.yaml``; it is run on every scenario of
:data:`TARGETS` (the Sec. 3 run clean and under the noise models of issue 13) and scored by
:func:`cost`. ``--grid`` evaluates every combination (in a process pool, ``--jobs``);
``--refine N`` then runs scipy's Nelder-Mead on the logarithms of the grid's parameters from the
best grid point, for at most N evaluations (each evaluation's scenarios run in the pool).
``--write`` puts the chosen values into the given parameter file (only the tuned keys change) and
records the command and the cost in its header. The table of every candidate goes to stdout.

Cost (dimensionless, lower is better): for each scenario and each target it names, a value x
against its bound b ("x <= b"; utilisation enters as 1 - u against 1 - u_min) adds
``10 * max(0, x/b - 1) + 0.1 * x/b``: missing a bound costs ten times the bound's share, and
within the bounds smaller is still better. The clean run's bounds are hard (1000 instead of 10:
"no worse than today" is a constraint). A lost run (|s| > 0.5) adds 100.
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from railslip_control.paths import config_dir
from railslip_sim.evaluation.engine import process_pool


@dataclass(frozen=True)
class Target:
    """Bounds for one scenario (None: not scored). ``sat``: fraction of steps after 0.5 s with
    the command at its limit; ``tv_ratio``: torque total variation over the clean run's."""

    scenario: str  # path under config/
    rms: float | None = None
    max: float | None = None
    util_min: float | None = None
    sat: float | None = None
    tv_ratio: float | None = None
    weight: float = 1.0
    hard: bool = False  # a missed bound costs 1000 x its excess: a constraint, not a trade


# issue 13's targets (Sec. 3 run, true slip after 0.5 s)
TARGETS = (
    Target("ep07_sec3.yaml", rms=0.0005, util_min=0.999, hard=True),  # the clean run: no worse than today
    Target("suite/noise/white_both_0p2.yaml", rms=0.002, sat=0.02, tv_ratio=3.0),
    Target("suite/noise/white_v_1.yaml", rms=0.004, max=0.015, util_min=0.99, sat=0.05),
    Target("suite/noise/white_v_3.yaml", util_min=0.95),
    Target("suite/noise/band50_v_1.yaml", util_min=0.95),
    Target("suite/noise/outliers.yaml", rms=0.005),
    Target("suite/noise/delay_v_20ms.yaml", rms=0.005),
)


def evaluate(law: str, overrides: dict[str, Any], scenario: str, base_file: str | None = None,
             scenario_overrides: dict[str, Any] | None = None) -> dict[str, float]:
    """Run one candidate on one scenario; the metrics the cost needs. ``scenario_overrides`` lays
    scenario parameters (e.g. ``{"seed": 1}``) over the scenario's file."""
    from railslip_control.runtime.parameters import load_params_file, make_estimator, make_law, make_supervisor, validate
    from railslip_sim.evaluation.metrics import run_metrics
    from railslip_sim.evaluation.suite import LOST_SLIP
    from railslip_sim.scenarios.loader import build_scenario, load_scenario
    from railslip_sim.scenarios.runner import check_offline_values, run_closed_loop

    values = load_params_file(base_file or config_dir() / f"ep07_{law}.yaml")
    values.update(overrides)
    reasons = validate(values)
    if reasons:
        raise ValueError("; ".join(reasons))
    check_offline_values(values)  # a candidate with the driver's demand would be scored as the law alone
    cfg = load_scenario(config_dir() / scenario)
    if scenario_overrides:
        cfg = build_scenario({**cfg.values, **scenario_overrides})
    traces = run_closed_loop(cfg.make_plant(), make_law(values), cfg.scenario, estimator=make_estimator(values),
                             supervisor=make_supervisor(values))  # the whole pipeline, as the suite and the node run it
    m = run_metrics(traces)
    after = traces["t_s"] >= 0.5
    limit = float(values["limits.torque_max_nm"])
    slip = traces["slip"][after]
    lost = bool(np.any(~np.isfinite(slip)) or np.max(np.abs(slip)) > LOST_SLIP or len(traces["t_s"]) == 0)
    est = traces["slip_estimated"][after] - slip  # the estimation stage's slip error (NaN: pass-through)
    return {"rms": m.rms_slip_error, "max": m.max_slip_error, "util": m.adhesion_utilisation,
            "tv": m.torque_total_variation_nm, "est_slip_std": float(np.std(est)) if len(est) else math.nan,
            "sat": float(np.mean(np.abs(traces["torque_command_nm"][after]) >= limit * (1.0 - 1e-9))),
            "lost": float(lost)}


def _term(x: float, bound: float, hard: bool = False) -> float:
    r = x / bound
    if not math.isfinite(r):
        return 1e3
    return (1000.0 if hard else 10.0) * max(0.0, r - 1.0) + 0.1 * r


def cost(results: dict[str, dict[str, float]], targets=TARGETS) -> float:
    """The cost of module docstring from {scenario: evaluate(...)}."""
    clean_tv = results[targets[0].scenario]["tv"]
    total = 0.0
    for t in targets:
        r = results[t.scenario]
        c = 100.0 * r["lost"]
        if t.rms is not None:
            c += _term(r["rms"], t.rms, t.hard)
        if t.max is not None:
            c += _term(r["max"], t.max, t.hard)
        if t.util_min is not None:
            c += _term(max(0.0, 1.0 - r["util"]), 1.0 - t.util_min, t.hard)
        if t.sat is not None:
            c += _term(r["sat"] + 1e-4, t.sat, t.hard)
        if t.tv_ratio is not None:
            c += _term(r["tv"] / clean_tv, t.tv_ratio, t.hard)
        total += t.weight * c
    return total


def _run(args):
    law, overrides, scenario, base = args
    try:
        return evaluate(law, overrides, scenario, base)
    except ValueError:
        return {"rms": math.inf, "max": math.inf, "util": 0.0, "tv": math.inf, "sat": 1.0, "lost": 1.0}


@dataclass
class Tuner:
    law: str
    pool: ProcessPoolExecutor
    fixed: dict[str, Any] = field(default_factory=dict)
    base: str | None = None
    targets: tuple[Target, ...] = TARGETS
    log: list[tuple[float, dict[str, Any], dict]] = field(default_factory=list)

    def score_many(self, candidates: list[dict[str, Any]]) -> list[float]:
        jobs = [(self.law, {**self.fixed, **c}, t.scenario, self.base) for c in candidates for t in self.targets]
        flat = list(self.pool.map(_run, jobs))
        n = len(self.targets)
        costs = []
        for i, cand in enumerate(candidates):
            results = {t.scenario: flat[i * n + j] for j, t in enumerate(self.targets)}
            c = cost(results, self.targets)
            self.log.append((c, cand, results))
            costs.append(c)
            print(f"{c:9.3f}  {_fmt_cand(cand)}  {_fmt_results(results, self.targets)}", flush=True)
        return costs


def _fmt_value(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, tuple):
        return ":".join(f"{x:.3g}" for x in v)
    return str(v)


def _fmt_cand(c: dict[str, Any]) -> str:
    return " ".join(f"{k.split('.')[-1]}={_fmt_value(v)}" for k, v in c.items())


def _fmt_results(results, targets) -> str:
    """Per scenario: RMS / utilisation / share at the limit / torque TV over the clean run's (L: lost)."""
    out = []
    clean_tv = results[targets[0].scenario]["tv"]
    for t in targets:
        r = results[t.scenario]
        tv = r["tv"] / clean_tv if clean_tv else math.nan
        out.append(f"{Path(t.scenario).stem}:{r['rms']:.4f}/{r['util']:.4f}/{r['sat']:.3f}/{tv:.1f}x"
                   + ("L" if r["lost"] else ""))
    return " ".join(out)


def parse_grid(items: list[str]) -> dict[str, list[Any]]:
    grid = {}
    for item in items:
        name, _, values = item.partition("=")
        if not values:
            raise SystemExit(f"--grid wants name=v1,v2,...; got {item!r}")
        parsed = []
        for v in values.split(","):
            try:
                parsed.append(tuple(float(x) for x in v.split(":")) if ":" in v else float(v))
            except ValueError:
                parsed.append(v)
        grid[name] = parsed
    return grid


def _set(tree: dict, dotted: str, value: Any) -> None:
    keys = dotted.split(".")
    for k in keys[:-1]:
        tree = tree.setdefault(k, {})
    tree[keys[-1]] = list(value) if isinstance(value, tuple) else value


class _Dumper(yaml.SafeDumper):
    """Block style for groups, flow style for arrays (as the hand-written files)."""


_Dumper.add_representer(list, lambda d, v: d.represent_sequence("tag:yaml.org,2002:seq", v, flow_style=True))


def write_file(path: Path, chosen: dict[str, Any], header: str) -> None:
    """Put ``chosen`` into the parameter file at ``path`` (its node section), keep the rest."""
    doc = yaml.safe_load(path.read_text()) or {}
    node = next(iter(doc))
    params = doc[node].setdefault("ros__parameters", {})
    for name, value in chosen.items():
        _set(params, name, value)
    old = [line for line in path.read_text().splitlines() if line.startswith("#") and "railslip_sim.tools.tune" not in line
           and not line.startswith("# tuned") and not line.startswith("#   ")]
    text = "\n".join(old[:6] + header.splitlines()) + "\n" + yaml.dump(doc, Dumper=_Dumper, sort_keys=False,
                                                                      default_flow_style=False)
    path.write_text(text)


def setup_problem(law: str, base: Path | None, names: list[str], scenarios: list[str]) -> str | None:
    """What makes every candidate fail, or None: the parameter file (``--base``, else
    ``config/ep07_<law>.yaml``) missing or invalid, a ``--grid``/``--set`` name that is no
    controller parameter, a ``--scenarios`` stem that is not in TARGETS. (A candidate's own
    out-of-range value is scored as a lost run instead, as before.)"""
    from railslip_control.runtime.parameters import load_params_file, validate

    path = base or config_dir() / f"ep07_{law}.yaml"
    try:
        values = load_params_file(path)
    except (OSError, ValueError) as exc:
        hint = "" if base or path.exists() else f" (no config for a law {law!r}; give --base FILE)"
        return f"{exc}{hint}"
    unknown = [r for r in validate({**values, **{n: values.get(n, 0.0) for n in names}}) if r.startswith("unknown parameter")]
    if unknown:
        return "; ".join(unknown) + " (the names are the controller's ROS parameters: docs/parameters.md)"
    stems = [Path(t.scenario).stem for t in TARGETS]
    missing = [s for s in scenarios if s not in stems]
    if missing:
        return f"--scenarios {' '.join(missing)}: not among the targets ({', '.join(stems)})"
    return None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Score candidate gains on the noise scenarios; write the best.")
    parser.add_argument("--law", required=True)
    parser.add_argument("--base", type=Path, help="parameter file the candidates override (default config/ep07_<law>.yaml)")
    parser.add_argument("--grid", nargs="*", default=[],
                        help="name=v1,v2,... (ROS parameter names; an array value as a:b:c)")
    parser.add_argument("--set", nargs="*", default=[], help="name=value fixed for every candidate")
    parser.add_argument("--scenarios", nargs="*", help="score only these scenarios of TARGETS (file stems)")
    parser.add_argument("--refine", type=int, default=0, help="Nelder-Mead evaluations after the grid")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--write", type=Path, help="write the chosen values into this parameter file")
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f"--jobs must be >= 1, got {args.jobs}")

    fixed = {k: v[0] for k, v in parse_grid(args.set).items()}
    grid = parse_grid(args.grid)
    problem = setup_problem(args.law, args.base, [*fixed, *grid], args.scenarios or [])
    if not problem and args.write is not None and not args.write.is_file():
        problem = f"--write {args.write}: no such parameter file (the chosen values go into an existing file's node section)"
    if problem:  # wrong for every candidate: said once, not scored as 'lost' candidate by candidate
        print(f"error: {problem}", file=sys.stderr)
        return 2
    started = time.perf_counter()
    with process_pool(args.jobs) as pool:
        targets = TARGETS if not args.scenarios else tuple(
            t for t in TARGETS if t == TARGETS[0] or Path(t.scenario).stem in args.scenarios)
        tuner = Tuner(args.law, pool, fixed, str(args.base) if args.base else None, targets)
        names = list(grid)
        candidates = [dict(zip(names, combo)) for combo in itertools.product(*grid.values())] or [{}]
        costs = tuner.score_many(candidates)
        best_cost, best = min(zip(costs, candidates), key=lambda x: x[0])
        numeric = [n for n in names if isinstance(best[n], float) and best[n] > 0.0]
        if args.refine and numeric:
            from scipy.optimize import minimize

            def f(logx):
                cand = {**best, **{n: float(10.0 ** x) for n, x in zip(numeric, logx)}}
                return tuner.score_many([cand])[0]

            res = minimize(f, np.log10([best[n] for n in numeric]), method="Nelder-Mead",
                           options={"maxfev": args.refine, "xatol": 0.02, "fatol": 0.01,
                                    "initial_simplex": None})
            if res.fun < best_cost:
                best_cost = float(res.fun)
                best = {**best, **{n: float(round(10.0 ** x, 6 - int(math.floor(x)))) for n, x in zip(numeric, res.x)}}
    chosen = {**fixed, **best}
    wall = time.perf_counter() - started
    print(f"\nchosen (cost {best_cost:.3f}, {len(tuner.log)} candidates x {len(targets)} scenarios in {wall:.0f} s):")
    for k, v in chosen.items():
        print(f"  {k}: {v}")
    if args.write:
        cmd = "python -m railslip_sim.tools.tune " + " ".join(argv if argv is not None else sys.argv[1:])
        header = (f"# tuned by railslip_sim.tools.tune (docs/tuning.md), cost {best_cost:.3f}:\n#   {cmd}")
        write_file(args.write, chosen, header)
        print(f"wrote {args.write}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
