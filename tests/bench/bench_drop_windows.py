# SPDX-License-Identifier: Apache-2.0
"""Where the whole-run utilisation of the four tau = 0.3 s drops goes (issue 14): the loss of each
time window, in points of the run's available force (t >= 0.5 s, the report's whole-run window),
for each row of the adhesion-loss report; and, with ``--landing``, a non-causal one-switch landing
bound: the exact-model oracle before the drop, from the first period after the rail change
(causal cut) -T_max until t_switch, +T_max until the slip is back at the new peak, then the
oracle at the peak, with t_switch searched on a grid (it knows the drop; not realisable).

With ``--optimal`` the hindsight-optimal reference (:mod:`railslip_sim.evaluation.hindsight`): the
command sequence that maximises the run's utilisation, by L-BFGS-B over a piecewise-constant command
(20 -> 10 -> 5 -> 2 -> 1 ms blocks) from the law's, the oracle's and the landing bound's commands,
in two windows: from 2.4 s to the end (full hindsight: it may act before the drop) and from the
first sample that shows the rail change (2.502 s; before it the start's own commands: a controller
that cannot see the drop coming); with ``--blind`` also one that foresees neither change (the wet
stage optimised for a rail that stays wet, then the return). ``--plot DIR`` draws the optimum beside the law (png).

    PYTHONPATH=. .venv/bin/python tests/bench/bench_drop_windows.py [--rows theorem3_cfb,exact_model_oracle]
        [--landing] [--grid 2.66:2.85:0.0025] [--optimal [--windows 2.4,2.502] [--drops ...] [--plot DIR]
        [--json out.json] [--max-iter 300]]

Deterministic (seeded sensors, ideal references): the figures repeat exactly (the optimiser too).
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from railslip_control.paths import config_dir  # noqa: E402
from railslip_control.runtime.parameters import load_params_file, make_estimator, make_law  # noqa: E402
from railslip_sim.evaluation import adhesion_loss as A  # noqa: E402
from railslip_sim.scenarios.loader import load_scenario  # noqa: E402
from railslip_sim.scenarios.runner import run_closed_loop  # noqa: E402

DROPS = ("drop_020_kept", "drop_020_moved", "drop_012_kept", "drop_012_moved")
EDGES = (0.5, 2.5, 2.7, 2.85, 3.5, 3.7, math.inf)  # start, spin-up, recovery, climb, return to dry, rest


def window_losses(traces) -> list[float]:
    """Loss of each window [EDGES[i], EDGES[i+1]) in points of the run's available force."""
    t = np.asarray(traces["t_s"])
    used = np.sign(traces["s_d"]) * traces["adhesion_force_n"]
    avail = np.asarray(traces["available_force_n"])
    total = avail[t >= 0.5].sum()
    return [float(100.0 * (avail[m] - used[m]).sum() / total)
            for m in ((t >= a) & (t < b) for a, b in zip(EDGES, EDGES[1:]))]


class LandingBound:
    """The one-switch landing bound of the module docstring (wraps the exact-model oracle)."""

    uses_acceleration = False

    def __init__(self, plant, oracle, t_switch_s: float, torque_max_nm: float) -> None:
        self.plant, self.oracle, self.t_switch_s, self.t_max = plant, oracle, t_switch_s, torque_max_nm
        self.phase, self.prev = 0, None
        self.t_nd, self.status = math.nan, "tracking"

    def adaptive_state(self):
        return (math.nan,) * 6

    def __getattr__(self, name):  # what the runner reads of a law (model, ...): the oracle's
        return getattr(self.oracle, name)

    def step(self, omega_rad_s, v_m_s, torque_nm, s_d, dt_s, accel_m_s2=0.0, s_d_rate_1_s=0.0):
        p = self.plant.params
        curve = p.curve_at(self.plant.t_s)
        changed = self.phase == 0 and self.prev is not None and curve.mu_max < self.prev.mu_max
        self.prev = curve
        if changed:  # the period in which the rail changed: the cut starts with the next sample
            self.phase = 1
        elif self.phase in (1, 2):
            x = self.plant.x
            s = (x[0] * p.wheel_radius_m - x[1]) / x[1]
            if self.phase == 1 and self.plant.t_s >= self.t_switch_s:
                self.phase = 2
            if self.phase == 2 and s <= p.peak(curve, x[1])[0]:
                self.phase = 3
                self.oracle._t_nd_prev = math.nan
            else:
                self.status = "saturated"
                return -self.t_max if self.phase == 1 else self.t_max
        return self.oracle.step(omega_rad_s, v_m_s, torque_nm, s_d, dt_s, accel_m_s2, s_d_rate_1_s)


def run_landing(drop: str, t_switch_s: float, duration_s: float | None = None):
    cfg = load_scenario(config_dir() / "adhesion_loss" / f"{drop}.yaml")
    scenario = cfg.scenario if duration_s is None else replace(cfg.scenario, duration_s=duration_s)
    values = load_params_file(config_dir() / "ep07_theorem3_cfb.yaml")
    plant, law = cfg.make_plant(), make_law(values)
    oracle = A._ExactModelOracle(plant, law.model, law.limits.torque_max_nm)
    bound = LandingBound(plant, oracle, t_switch_s, law.limits.torque_max_nm)
    return run_closed_loop(plant, bound, scenario, estimator=make_estimator(values), supervisor=A._OracleReference(plant))


LANDING_SWITCH_S = {"drop_020_kept": 2.66, "drop_020_moved": 2.685, "drop_012_kept": 2.6925,
                    "drop_012_moved": 2.705}  # the --landing grid's best (docs/adhesion_loss.md)


def run_optimal(drop: str, windows, max_iter: int, plot_dir: str | None, out: list, blind: bool = False) -> None:
    from railslip_sim.evaluation import hindsight as H

    path = config_dir() / "adhesion_loss" / f"{drop}.yaml"
    cfg = load_scenario(path)
    law_traces, _ = A.run_row("theorem3_cfb", path, config_dir())
    starts = {"theorem3_cfb": law_traces["torque_command_nm"],
              "exact_model_oracle": A.run_row("exact_model_oracle", path, config_dir())[0]["torque_command_nm"],
              f"landing bound {LANDING_SWITCH_S[drop]}": run_landing(drop, LANDING_SWITCH_S[drop])["torque_command_nm"]}
    problem = H.HindsightProblem.from_scenario(cfg)
    for t_a in windows:
        res = H.optimise(problem, starts, window_s=(t_a, None), max_iter=max_iter)
        scored = problem.score(res.commands_nm, cfg)
        print(line(f"hindsight optimum from {t_a} s", drop, scored["traces"]), flush=True)
        print("    starts: " + ", ".join(f"{k} {v * 100:.3f} %" for k, v in res.start_utilisations.items())
              + f"; optimum {res.utilisation * 100:.3f} % (runner {scored['utilisation_run'] * 100:.3f} %)")
        for lv in res.levels:
            print(f"    {lv.start}: {lv.block} ms blocks {lv.utilisation * 100:.3f} %, {lv.iterations} it, "
                  f"{lv.evaluations} ev, |pg| {lv.projected_gradient:.3g}, {lv.message}")
        out.append({"drop": drop, "window_from_s": t_a, "utilisation_run": scored["utilisation_run"],
                    "utilisation_drop_second": scored["utilisation_drop_second"],
                    "window_losses": window_losses(scored["traces"]), "starts": res.start_utilisations,
                    "levels": [lv.__dict__ for lv in res.levels]})
        if plot_dir:
            plot_optimal(plot_dir, drop, t_a, scored["traces"], law_traces, cfg)
    if blind:
        optimal_blind(drop, cfg, problem, starts, max_iter, plot_dir, law_traces, out)


def optimal_blind(drop, cfg, problem, starts, max_iter, plot_dir, law_traces, out) -> None:
    """Neither rail change foreseen: up to the first sample that shows the return (3.502 s) the
    commands are those of a start (the law's or a reference's: none foresees a change) or the
    optimum from 2.502 s for a rail that stays wet (what a controller that cannot see the return
    believes), from then on the optimum on the real rail from each. Not a bound: a controller that
    cannot see the return may do better than all of these before it."""
    from dataclasses import replace as dc_replace

    from railslip_sim.evaluation import hindsight as H

    plant = cfg.make_plant()
    plant.params = dc_replace(plant.params, rail_changes=plant.params.rail_changes[:1])
    wet = H.HindsightProblem(plant, problem.n, problem.dt_s, problem.torque_max_nm)
    stage1 = H.optimise(wet, starts, window_s=(2.502, None), blocks=(20, 5, 1), max_iter=max_iter)
    k_ret = int(np.searchsorted(problem.clock, 3.502 - 1e-9))
    spliced = {f"wet optimum + {name}": np.concatenate([stage1.commands_nm[:k_ret], u[k_ret:]])
               for name, u in starts.items()}
    spliced["wet optimum"] = stage1.commands_nm
    spliced.update(starts)  # the law's and the references' own commands foresee no change either
    res = H.optimise(problem, spliced, window_s=(3.502, None), blocks=(20, 5, 1), max_iter=max_iter)
    scored = problem.score(res.commands_nm, cfg)
    print(line("hindsight optimum, neither change foreseen", drop, scored["traces"]), flush=True)
    print(f"    wet-rail stage {stage1.utilisation * 100:.3f} % (on the wet-forever rail); after the return: "
          + ", ".join(f"{k} {v * 100:.3f} %" for k, v in res.start_utilisations.items())
          + f"; optimum {res.utilisation * 100:.3f} % (runner {scored['utilisation_run'] * 100:.3f} %)")
    for lv in stage1.levels + res.levels:
        print(f"    {lv.start}: {lv.block} ms blocks {lv.utilisation * 100:.3f} %, {lv.iterations} it, "
              f"{lv.evaluations} ev, |pg| {lv.projected_gradient:.3g}, {lv.message}")
    out.append({"drop": drop, "window_from_s": "blind", "utilisation_run": scored["utilisation_run"],
                "utilisation_drop_second": scored["utilisation_drop_second"],
                "window_losses": window_losses(scored["traces"]), "starts": res.start_utilisations,
                "levels": [lv.__dict__ for lv in stage1.levels + res.levels]})
    if plot_dir:
        plot_optimal(plot_dir, drop, "blind", scored["traces"], law_traces, cfg)


def plot_optimal(plot_dir: str, drop: str, t_a: float, opt, law, cfg) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    Path(plot_dir).mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    for tr, name, style in ((law, "theorem3_cfb", "C0"), (opt, f"hindsight optimum (from {t_a} s)", "C3")):
        t = tr["t_s"]
        m = (t >= 2.4) & (t < 3.9)
        ax[0].plot(t[m], tr["torque_command_nm"][m] / 1e3, style, label=name)
        ax[1].plot(t[m], tr["torque_nm"][m] / 1e3, style, label=name)
        ax[2].plot(t[m], tr["slip"][m], style, label=name)
        ax[3].plot(t[m], tr["adhesion_force_n"][m] / tr["normal_force_n"][m], style, label=f"mu used, {name}")
    t = law["t_s"]
    m = (t >= 2.4) & (t < 3.9)
    ax[3].plot(t[m], law["available_force_n"][m] / law["normal_force_n"][m], "k--", label="mu_max")
    for a, lab in zip(ax, ("command T_z [kN m]", "torque T_N [kN m]", "slip", "mu")):
        a.set_ylabel(lab)
        a.grid(True)
    ax[2].set_ylim(-0.05, 1.4)
    ax[0].legend(loc="best", fontsize=8)
    ax[3].legend(loc="best", fontsize=8)
    ax[3].set_xlabel("t [s]")
    fig.suptitle(f"{drop}: the hindsight-optimal command beside the law")
    fig.tight_layout()
    fig.savefig(Path(plot_dir) / f"optimal_{drop}_{t_a}.png", dpi=90)
    plt.close(fig)


def line(name: str, drop: str, traces) -> str:
    losses = " | ".join(f"{x:.2f}" for x in window_losses(traces))
    return (f"| {drop} | {name} | {A.window_utilisation(traces, 0.5) * 100:.2f} % | "
            f"{A.window_utilisation(traces, 2.5, 3.5) * 100:.2f} % | {losses} |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", default="theorem3_cfb,theorem6_cfb,exact_model_oracle,causal_bang_bang_bound")
    ap.add_argument("--landing", action="store_true")
    ap.add_argument("--grid", default="2.66:2.85:0.0025", help="t_switch grid start:stop:step [s]")
    ap.add_argument("--optimal", action="store_true", help="the hindsight-optimal reference (slow: minutes a drop)")
    ap.add_argument("--windows", default="2.4,2.502", help="--optimal: the windows' start times [s]")
    ap.add_argument("--drops", default=",".join(DROPS))
    ap.add_argument("--max-iter", type=int, default=300, help="--optimal: L-BFGS-B iterations per level")
    ap.add_argument("--blind", action="store_true",
                    help="--optimal: also the optimum that foresees neither rail change (wet-rail stage, then the return)")
    ap.add_argument("--plot", metavar="DIR", help="--optimal: png of the optimum beside the law into DIR")
    ap.add_argument("--json", help="--optimal: the figures and convergence records into this file")
    args = ap.parse_args(argv)
    found: list = []
    heads = " | ".join(f"{a}-{b}" for a, b in zip(EDGES, EDGES[1:]))
    print(f"| drop | row | whole run | drop second | loss [points] {heads} |\n|---|---|---|---|" + "---|" * (len(EDGES) - 1))
    for drop in [d for d in args.drops.split(",") if d]:
        for name in [r for r in args.rows.split(",") if r]:
            traces, _ = A.run_row(name, config_dir() / "adhesion_loss" / f"{drop}.yaml", config_dir())
            print(line(name, drop, traces), flush=True)
        if args.landing:
            lo, hi, step = (float(x) for x in args.grid.split(":"))
            grid = np.arange(lo, hi + 0.5 * step, step)

            def drop_second_loss(ts):
                tr = run_landing(drop, float(ts), duration_s=3.5)
                m = (tr["t_s"] >= 2.5) & (tr["t_s"] < 3.5)
                return float((tr["available_force_n"][m] - tr["adhesion_force_n"][m]).sum())

            best = min(grid, key=drop_second_loss)
            print(line(f"landing bound, t_switch {best:.4f} s", drop, run_landing(drop, float(best))), flush=True)
        if args.optimal:
            run_optimal(drop, [float(x) for x in args.windows.split(",") if x], args.max_iter, args.plot, found,
                        args.blind)
    if args.json:
        import json

        Path(args.json).write_text(json.dumps(found, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
