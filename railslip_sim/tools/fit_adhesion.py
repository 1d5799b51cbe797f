# SPDX-License-Identifier: Apache-2.0
"""Fit a TSK adhesion model (eqs. (9)-(12)) and save it as a controller parameter file.

    ros2 run railslip fit_adhesion --curve 0.4 0.12 2       --out tsk.yaml [--rules 4] [--plots DIR]
    ros2 run railslip fit_adhesion --csv data.csv             --out tsk.yaml   (columns slip, mu)
    ros2 run railslip fit_adhesion --bag runs/.../bag         --out tsk.yaml

The output holds ``model.adhesion.type: tsk`` and the rules; load it after the gains file, e.g.
``--ros-args --params-file config/ep07_theorem3.yaml --params-file tsk.yaml`` (or
``--controller config/ep07_theorem3.yaml --controller tsk.yaml`` for the offline experiment).

From a bag, mu is estimated through the plant equations
(:mod:`railslip_control.estimation.adhesion_from_signals`) from wheel_speed, vehicle_velocity and
motor_current, with the controller file's nominal model (``--controller``) for R, J, N_0, the
friction model and the current-to-torque map; the (slip, mu) cloud is averaged in slip bins
before training. Plots: ``fig2_tsk_fit.png`` (data, initial and trained model, as the paper's
Fig. 2) and ``fig3_consequent_sets.png`` (three curves from three consequent sets with the same
premises, as Fig. 3: the trained model re-fitted by least squares to dry, wet and contaminated
rail).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np
import yaml

from railslip_control.models.adhesion import AdhesionCurve59
from railslip_control.models.tsk_adhesion import TrainingResult, TSKAdhesionModel, fit_consequents, train_tsk
from railslip_msgs_py.bag.mcap_bag import BagError
from railslip_sim.cli import file_errors_as_one_line


def curve_samples(mu_max: float, s_max: float, kappa: float, s_end: float = 0.4, n: int = 81):
    s = np.linspace(0.0, s_end, n)
    return s, AdhesionCurve59(mu_max, s_max, kappa).mu_array(s)


def read_csv(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Two columns slip, mu (a header row is allowed)."""
    try:
        rows = list(csv.reader(path.read_text().splitlines()))
    except OSError as exc:
        raise ValueError(f"cannot read {path}: {exc.strerror}") from None
    if rows and rows[0] and not _is_number(rows[0][0]):
        rows = rows[1:]
    try:
        data = [(float(r[0]), float(r[1])) for r in rows if r]
    except (ValueError, IndexError):
        raise ValueError(f"{path}: every row needs two numbers, slip and mu") from None
    if not data:
        raise ValueError(f"{path} holds no data rows")
    s, mu = zip(*data)
    return np.array(s), np.array(mu)


def _is_number(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def bag_samples(bag: Path, values: dict, bins: float = 0.0025) -> tuple[np.ndarray, np.ndarray]:
    """(slip, mu) bin means estimated from a recorded run."""
    from railslip_control.estimation.adhesion_from_signals import estimate_mu
    from railslip_control.runtime.parameters import build_settings, current_map
    from railslip_msgs_py.contract import messages as C
    from railslip_msgs_py.contract import names as N
    from railslip_sim.evaluation.bag_evaluation import _require, read_bag

    contents = read_bag(bag, (N.WHEEL_SPEED, N.VEHICLE_VELOCITY, N.MOTOR_CURRENT))
    _require(contents, (N.WHEEL_SPEED, N.VEHICLE_VELOCITY, N.MOTOR_CURRENT), "mu from the plant equations")
    model, _, _ = build_settings(values)
    motor = current_map(values)
    streams = {N.WHEEL_SPEED: {}, N.VEHICLE_VELOCITY: {}, N.MOTOR_CURRENT: {}}
    for topic, _, msg in contents.messages:
        stamp = C.stamp_ns(msg)
        if topic == N.WHEEL_SPEED:
            streams[topic][stamp] = C.wheel_speed_from_msg(msg, values["axle_joint"]).value
        elif topic == N.VEHICLE_VELOCITY:
            streams[topic][stamp] = C.vehicle_velocity_from_msg(msg).value
        else:
            sample = C.motor_current_from_msg(msg)
            streams[topic][stamp] = motor.torque_nm(sample.value, sample.extra)
    stamps = sorted(set.intersection(*(set(d) for d in streams.values())))
    if len(stamps) < 100:
        raise ValueError(f"{bag}: only {len(stamps)} samples with all three signals; need 100")
    t = np.array(stamps) * 1e-9
    slip, mu = estimate_mu(t, [streams[N.WHEEL_SPEED][k] for k in stamps],
                           [streams[N.VEHICLE_VELOCITY][k] for k in stamps],
                           [streams[N.MOTOR_CURRENT][k] for k in stamps], model, v_min_m_s=values["limits.v_min_m_s"])
    keep = slip >= 0.0
    slip, mu = slip[keep], mu[keep]
    index = np.floor(slip / bins).astype(int)
    centres, means = [], []
    for k in np.unique(index):
        sel = index == k
        if sel.sum() >= 5:
            centres.append(float(np.mean(slip[sel])))
            means.append(float(np.mean(mu[sel])))
    return np.array(centres), np.array(means)


def params_file_text(model: TSKAdhesionModel, source: str) -> str:
    doc = {"/**": {"ros__parameters": {"model": {"adhesion": {
        "type": "tsk",
        "tsk": {k: [float(x) for x in getattr(model, k)] for k in ("c", "a", "b", "p1", "p0")}}}}}}
    return f"# TSK adhesion model (eqs. 9-12), {model.rules} rules, fitted from {source}\n" + yaml.safe_dump(
        doc, default_flow_style=None, sort_keys=False)


def plot_fit(result: TrainingResult, slip, mu, out_dir: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    s = np.linspace(0.0, max(0.4, float(np.max(slip))), 400)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(slip, mu, "+", label="input data")
    ax.plot(s, result.initial.mu_array(s), "x", markevery=10, ls=":", label="initial fuzzy model")
    ax.plot(s, result.model.mu_array(s), "o", markevery=10, ls="-", ms=4, label="trained fuzzy model")
    ax.set_xlabel("slip [-]")
    ax.set_ylabel("adhesion coefficient [-]")
    ax.set_title(f"Fig. 2 style: TSK fit, {result.model.rules} rules, RMS {result.history_rms[-1]:.4f}")
    ax.legend()
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    paths = [out_dir / "fig2_tsk_fit.png"]
    fig.savefig(paths[0], dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(7, 4))
    for label, (mu_max, s_max) in (("dry", (0.4, 0.12)), ("wet", (0.2, 0.10)), ("contaminated", (0.1, 0.08))):
        data_s, data_mu = curve_samples(mu_max, s_max, 2.0)
        refit = fit_consequents(result.model, data_s, data_mu)
        ax.plot(s, refit.mu_array(s), label=f"{label}: theta_mu re-fitted")
    ax.set_xlabel("slip [-]")
    ax.set_ylabel("adhesion coefficient [-]")
    ax.set_title("Fig. 3 style: three consequent sets, same premises")
    ax.legend()
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    paths.append(out_dir / "fig3_consequent_sets.png")
    fig.savefig(paths[1], dpi=110)
    plt.close(fig)
    return paths


@file_errors_as_one_line
def main(argv: list[str] | None = None) -> int:
    from railslip_control.paths import config_dir
    from railslip_control.runtime.parameters import load_params_file

    parser = argparse.ArgumentParser(description="Fit a TSK adhesion model and save it as a parameter file.")
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--curve", nargs=3, type=float, metavar=("MU_MAX", "S_MAX", "KAPPA"))
    source.add_argument("--csv", type=Path)
    source.add_argument("--bag", type=Path)
    parser.add_argument("--controller", type=Path, default=config_dir() / "ep07_theorem3.yaml",
                        help="nominal model and motor map for --bag")
    parser.add_argument("--rules", type=int, default=4)
    parser.add_argument("--max-epochs", type=int, default=300)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--plots", type=Path, default=None)
    args = parser.parse_args(argv)
    try:
        if args.curve:
            slip, mu = curve_samples(*args.curve)
            label = f"samples of (59) with mu_max, s_max, kappa = {args.curve}"
        elif args.csv:
            slip, mu = read_csv(args.csv)
            label = str(args.csv)
        else:
            slip, mu = bag_samples(args.bag, load_params_file(args.controller))
            label = f"the bag {args.bag}"  # bin means come out in slip order, as the check wants

        def progress(epoch, rms):
            if epoch % 25 == 0:
                print(f"epoch {epoch:4d}: RMS {rms:.5f}", file=sys.stderr)

        result = train_tsk(slip, mu, rules=args.rules, max_epochs=args.max_epochs, progress=progress)
    except (ValueError, BagError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(params_file_text(result.model, label))
    s_peak, mu_peak = result.model.peak()
    print(f"{result.model.rules} rules, RMS {result.history_rms[0]:.5f} -> {result.history_rms[-1]:.5f} "
          f"in {len(result.history_rms) - 1} epochs ({result.stop_reason}); peak mu {mu_peak:.4f} at s = {s_peak:.4f}")
    print(f"parameter file: {args.out}")
    if args.plots is not None:
        for path in plot_fit(result, slip, mu, args.plots):
            print(f"plot: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
