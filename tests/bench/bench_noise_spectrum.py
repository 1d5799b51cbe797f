# SPDX-License-Identifier: Apache-2.0
"""Benchmark (issue 13): where the 0.2 % row's estimated-slip error and command noise sit in frequency.

    .venv/bin/python tests/bench/bench_noise_spectrum.py [--law theorem3] [--previous] [--shapes]

Runs ``config/noise/ep07_<law>.yaml`` (``--previous``: with the estimator, play and Gamma(c_mu)
settings it had before ``estimator.oscillation_boost_power``, the values of PREVIOUS) on the clean
Sec. 3 run and on 0.2 % white noise on omega and v, and prints after 0.5 s:

- the RMS per band of the estimated slip's error e and of its two parts, from the wheel speed
  (omega_est - omega) R/v and from the velocity -(v_est - v)(1 + s)/v;
- the share of the command's noise (noisy minus clean command) per band;
- the same filter replayed on the recorded readings (open loop, so the loop is the same) with the
  true adhesion force put into its F_0 at every step ("oracle F"), and with other drift settings.

``--shapes`` also runs the closed loop with a shaping stage between the filter and the law
(beyond the paper; ideas (b) of issue 13, measured and not kept): a notch on the estimated omega,
a lead-lag, and omega + tau domega/dt of the filter's model. Deterministic (seeded); not a test.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from railslip_control.estimation.kalman import EST_RUNNING  # noqa: E402
from railslip_control.paths import config_dir  # noqa: E402
from railslip_control.runtime.parameters import load_params_file, make_estimator, make_law  # noqa: E402
from railslip_sim.scenarios.loader import load_scenario  # noqa: E402
from railslip_sim.scenarios.runner import run_closed_loop  # noqa: E402

BANDS = ((0, 5), (5, 17), (17, 60), (60, 150), (150, 500))
NOISY = "suite/noise/white_both_0p2.yaml"
PREVIOUS = {  # the overlays' values before estimator.oscillation_boost_power (Theorem 3; Theorem 6: Gamma 0.04)
    "estimator.oscillation_drift_n": 300.0, "estimator.oscillation_boost_power": 0.0,
    "estimator.adhesion_force_drift_n": 100.0, "estimator.wheel_speed_noise_relative": 0.002,
    "estimator.drift_boost_max": 30.0, "limits.command_play_noise_gain": 8.0}
PREVIOUS_GAMMA = {"theorem3": (4.0, 0.42, 0.42), "theorem6": (0.04, 0.0028, 0.0028)}


def band_rms(x: np.ndarray, fs: float, lo: float, hi: float) -> tuple[float, float]:
    """(share of the power, RMS) of x - mean(x) within [lo, hi) Hz (one-sided periodogram)."""
    spec = np.abs(np.fft.rfft(x - x.mean())) ** 2
    f = np.fft.rfftfreq(len(x), 1.0 / fs)
    inside = spec[(f >= lo) & (f < hi)].sum()
    return inside / spec.sum(), math.sqrt(2.0 * inside) / len(x)


class Shaped:
    """The estimator with a shaping stage on the omega it hands the law (``kind``: notch, lead or
    predict); everything else is the wrapped estimator's."""

    def __init__(self, est, kind: str, a: float, b: float = 0.0, c: float = 0.0) -> None:
        self.est, self.kind, self.a, self.b, self.c = est, kind, a, b, c
        self.mem: list[float] | None = None

    def __getattr__(self, name):
        return getattr(self.est, name)

    def reset(self) -> None:
        self.est.reset()
        self.mem = None

    def step(self, omega, v, accel, torque, dt):
        est = self.est
        w, vv, acc = est.step(omega, v, accel, torque, dt)
        if est.status != EST_RUNNING:
            self.mem = None
            return w, vv, acc
        m = est.model
        if self.kind == "predict":  # omega + tau domega/dt of the model, v + tau dv/dt
            wdot = (torque - m.wheel_radius_m * est.f - m.friction_torque0(w)) / m.wheel_inertia_kg_m2
            y, vv = w + self.a * wdot, vv + self.a * acc
        else:
            if self.mem is None:
                self.mem = [w, w, w, w]
            if self.kind == "notch":  # (s^2 + 2 b w0 s + w0^2)/(s^2 + 2 c w0 s + w0^2), prewarped bilinear
                w0 = 2.0 * math.pi * self.a
                k = w0 / math.tan(w0 * dt / 2.0)
                n0, n1, n2 = k * k + 2 * self.b * w0 * k + w0 * w0, 2 * (w0 * w0 - k * k), k * k - 2 * self.b * w0 * k + w0 * w0
                d0, d1, d2 = k * k + 2 * self.c * w0 * k + w0 * w0, 2 * (w0 * w0 - k * k), k * k - 2 * self.c * w0 * k + w0 * w0
            else:  # lead-lag (1 + s/wa)/(1 + s/wb), wa = wc/sqrt(b), wb = wc sqrt(b), bilinear
                wc, k = 2.0 * math.pi * self.a, 2.0 / dt
                wa, wb = wc / math.sqrt(self.b), wc * math.sqrt(self.b)
                n0, n1, n2, d0, d1, d2 = 1 + k / wa, 1 - k / wa, 0.0, 1 + k / wb, 1 - k / wb, 0.0
            x1, x2, y1, y2 = self.mem
            y = (n0 * w + n1 * x1 + n2 * x2 - d1 * y1 - d2 * y2) / d0
            self.mem = [w, x1, y, y1]
        est.omega_rad_s = y
        est.slip = (y * m.wheel_radius_m - vv) / vv
        return y, vv, acc


def run(law: str, values: dict, scenario: str, shape=None):
    cfg = load_scenario(config_dir() / scenario)
    est = make_estimator(values)
    if shape is not None:
        est = Shaped(est, *shape)
    return run_closed_loop(cfg.make_plant(), make_law(values), cfg.scenario, estimator=est)


def replay(values: dict, traces: dict, oracle: bool = False) -> np.ndarray:
    """The filter on the recorded readings; its omega estimate per step."""
    est = make_estimator(values)
    out = np.empty(len(traces["t_s"]))
    for k in range(len(out)):
        est.step(traces["wheel_speed_measured_rad_s"][k], traces["velocity_measured_m_s"][k],
                 traces["accel_measured_m_s2"][k], traces["torque_measured_nm"][k], 1e-3)
        if oracle and est.running and k > 10:
            est.x[2] = traces["adhesion_force_n"][k] - est.x[3]
        out[k] = est.omega_rad_s
    return out


def tv(traces) -> float:
    return float(np.sum(np.abs(np.diff(traces["torque_command_nm"]))))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--law", default="theorem3")
    parser.add_argument("--previous", action="store_true", help="the overlay's settings before the oscillation boost")
    parser.add_argument("--shapes", action="store_true", help="also the shaping stages (closed loop)")
    args = parser.parse_args()
    values = load_params_file(config_dir() / "noise" / f"ep07_{args.law}.yaml")
    if args.previous:
        values.update(PREVIOUS)
        values["gains.gamma"] = PREVIOUS_GAMMA[args.law]
    clean, noisy = run(args.law, values, "ep07_sec3.yaml"), run(args.law, values, NOISY)
    after = noisy["t_s"] >= 0.5
    r = values["model.wheel_radius_m"] if "model.wheel_radius_m" in values else make_law(values).model.wheel_radius_m
    v, s = noisy["velocity_m_s"][after], noisy["slip"][after]
    e = noisy["slip_estimated"][after] - s
    e_w = (noisy["wheel_speed_estimated_rad_s"][after] - noisy["wheel_speed_rad_s"][after]) * r / v
    e_v = -(noisy["velocity_estimated_m_s"][after] - v) * (1.0 + s) / v
    print(f"{args.law}{' (previous settings)' if args.previous else ''}: TV {tv(noisy) / 1e6:.2f} / clean "
          f"{tv(clean) / 1e6:.2f} MN m = {tv(noisy) / tv(clean):.2f}x")
    print("| band | e | from omega | from v | command noise share |\n|---|---|---|---|---|")
    d_cmd = (noisy["torque_command_nm"] - clean["torque_command_nm"])[after]
    for lo, hi in BANDS:
        print(f"| {lo}-{hi} Hz | {band_rms(e, 1e3, lo, hi)[1]:.2e} | {band_rms(e_w, 1e3, lo, hi)[1]:.2e} | "
              f"{band_rms(e_v, 1e3, lo, hi)[1]:.2e} | {band_rms(d_cmd, 1e3, lo, hi)[0]:.3f} |")
    print(f"omega error std: reading {np.std(noisy['wheel_speed_measured_rad_s'][after] - noisy['wheel_speed_rad_s'][after]):.4f}, "
          f"estimate {np.std(e_w * v / r):.4f} rad/s; v: reading "
          f"{np.std(noisy['velocity_measured_m_s'][after] - v):.4f}, estimate {np.std(noisy['velocity_estimated_m_s'][after] - v):.4f} m/s")
    print("replay on the recorded readings, slip error from omega per band:")
    for label, over, oracle in (("as run", {}, False), ("oracle F", {}, True),
                                ("oscillation drift 100", {"estimator.oscillation_drift_n": 100.0}, False),
                                ("T_N error 10 N m", {"estimator.torque_noise_nm": 10.0}, False),
                                ("T_N error 200 N m", {"estimator.torque_noise_nm": 200.0}, False)):
        w = replay({**values, **over}, noisy, oracle)[after]
        ew = (w - noisy["wheel_speed_rad_s"][after]) * r / v
        print(f"  {label:<22}" + " ".join(f"{lo}-{hi}: {band_rms(ew, 1e3, lo, hi)[1]:.2e}" for lo, hi in BANDS))
    if args.shapes:
        print("shaping stage on the estimated omega (closed loop): 0.2 % TV / own clean TV, clean RMS")
        for shape in (("notch", 22.0, 0.05, 0.5), ("notch", 30.0, 0.05, 0.5), ("lead", 22.0, 2.0),
                      ("lead", 22.0, 1.3), ("lead", 22.0, 0.5), ("predict", 0.003), ("predict", 0.012)):
            c, n = run(args.law, values, "ep07_sec3.yaml", shape), run(args.law, values, NOISY, shape)
            rms = float(np.sqrt(np.mean((c["slip"] - c["s_d"])[c["t_s"] >= 0.5] ** 2)))
            print(f"  {shape}: {tv(n) / tv(c):.2f}x ({tv(n) / 1e6:.2f} / {tv(c) / 1e6:.2f} MN m), clean RMS {rms:.5f}")


if __name__ == "__main__":
    main()
