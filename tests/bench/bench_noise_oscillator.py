# SPDX-License-Identifier: Apache-2.0
"""Benchmark (issue 13): a numpy prototype of the estimator with the normal-force oscillation in its
model (shipped as estimator.type kalman_oscillator), in front of the noise-tuned gains
(config/noise/ep07_<law>.yaml), beside the random-walk Kalman filter.

    .venv/bin/python tests/bench/bench_noise_oscillator.py [--law theorem3] [--q 1500:300 2000:1000]

The reference of railslip_control.estimation.kalman.OscillatorAxleEstimator (docs/tuning.md,
"Lower loop gains with c_mu's harmonic"): states omega, v, F_0, F_c,
F_s; the adhesion force F = F_0 + F_c with [F_c, F_s] rotating at 2 pi f_N (f_N assumed known,
2 Hz as the plant's N(t)), F_0 a random walk of intensity q_0 and the oscillator of q_osc
[N/sqrt(s)]; otherwise the model, inputs, readings and gate of
railslip_control.estimation.kalman.AxleEstimator. numpy 5x5 covariance: ~7-12x the shipped
filter's step, over the 20 us budget; it lost the slip at q = 1000:200 and 600:500. Deterministic
(seeded scenarios); the readable loop runs (the kernel has not got this estimator).
"""

from __future__ import annotations

import argparse
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from railslip_control.estimation.kalman import EST_RESET, GATE_RELEASE, AxleEstimator  # noqa: E402
from railslip_control.runtime.parameters import (  # noqa: E402
    build_settings, estimator_settings, load_params_file, make_estimator, make_law)
from railslip_sim.evaluation.metrics import run_metrics  # noqa: E402
from railslip_sim.scenarios.loader import load_scenario  # noqa: E402
from railslip_sim.scenarios.runner import run_closed_loop  # noqa: E402
from railslip_sim.tools.tune import TARGETS  # noqa: E402


class OscEstimator(AxleEstimator):
    """AxleEstimator with x = [omega, v, F_0, F_c, F_s], F = F_0 + F_c (module docstring)."""

    def __init__(self, model, settings, limits, f_hz=2.0, q0=2e3, qo=2e3):
        self.f_hz, self.q0, self.qo = f_hz, q0, qo
        super().__init__(model, settings, limits)

    def _start(self, omega, v, torque_nm):
        m, st = self.model, self.settings
        f = (torque_nm - m.friction_torque0(omega)) / m.wheel_radius_m
        self.x = np.array([omega, v, f, 0.0, 0.0])
        osc = (0.1 * self.force_prior_n) ** 2
        self.P = np.diag([st.wheel_speed_noise_rad_s ** 2, st.velocity_noise_m_s ** 2, self.force_prior_n ** 2, osc, osc])
        self.w, self.v, self.f = omega, v, f
        self._rejects = [0, 0, 0]
        self.running = True
        self.status = EST_RESET
        self.resets += 1

    def _healthy(self):
        return bool(np.all(np.isfinite(self.x)) and np.all(np.isfinite(self.P))
                    and abs(self.x[1]) > 0.5 * self.limits.v_min_m_s)

    def _predict(self, torque_nm, h):
        m, st = self.model, self.settings
        r, j, mass = m.wheel_radius_m, m.wheel_inertia_kg_m2, m.mass_kg
        t_in = 0.5 * (torque_nm + self._torque_prev) if math.isfinite(self._torque_prev) else torque_nm
        w, v, f0, fc, fs = self.x
        force = f0 + fc
        c, s = math.cos(2 * math.pi * self.f_hz * h), math.sin(2 * math.pi * self.f_hz * h)
        self.x = np.array([w + h * (t_in - r * force - m.friction_torque0(w)) / j,
                           v + h * (force - m.resistance_force0(v)) / mass, f0, c * fc - s * fs, s * fc + c * fs])
        phi = np.eye(5)
        phi[0, 0] = 1 - h * m.friction_coeff_nm_s_rad / j
        phi[0, 2] = phi[0, 3] = -h * r / j
        phi[1, 1] = 1 - h * (m.resistance_linear_n_s_m + 2 * m.resistance_quadratic_n_s2_m2 * abs(v)) / mass
        phi[1, 2] = phi[1, 3] = h / mass
        phi[3, 3], phi[3, 4], phi[4, 3], phi[4, 4] = c, -s, s, c
        q = np.diag([(h * st.torque_noise_nm / j) ** 2, st.velocity_drift_m_s ** 2 * h, self.q0 ** 2 * h,
                     self.qo ** 2 * h, self.qo ** 2 * h])
        self.P = phi @ self.P @ phi.T + q

    def _scalar_update(self, channel, innovation, row, r_var):
        ph = self.P @ row
        s = row @ ph + r_var
        gate = self.settings.gate_sigma
        if gate > 0 and innovation * innovation > gate * gate * s and self._rejects[channel] < GATE_RELEASE:
            self._rejects[channel] += 1
            self.rejected += 1
            return
        self._rejects[channel] = 0
        k = ph / s
        self.x = self.x + k * innovation
        self.P = self.P - np.outer(k, ph)

    def _correct(self, omega, v_meas, accel):
        st = self.settings
        self._scalar_update(0, omega - self.x[0], np.array([1.0, 0, 0, 0, 0]), st.wheel_speed_noise_rad_s ** 2)
        self._scalar_update(1, v_meas - self.x[1], np.array([0, 1.0, 0, 0, 0]), st.velocity_noise_m_s ** 2)

    def _outputs(self, torque_nm):
        m = self.model
        r = m.wheel_radius_m
        w, v, f = float(self.x[0]), float(self.x[1]), float(self.x[2] + self.x[3])
        self.w, self.v, self.f = w, v, f
        self.omega_rad_s, self.v_m_s, self.adhesion_force_n = w, v, f
        w_rate = (torque_nm - r * f - m.friction_torque0(w)) / m.wheel_inertia_kg_m2
        v_rate = (f - m.resistance_force0(v)) / m.mass_kg
        s = (w * r - v) / v
        self.accel_m_s2 = v_rate
        self.slip = s
        self.slip_rate_1_s = (r * w_rate - (1 + s) * v_rate) / v

def _one(args):
    law, q, scenario = args
    values = load_params_file(REPO / "config" / "noise" / f"ep07_{law}.yaml")
    if q is None:
        est = make_estimator({**values, "estimator.type": "kalman", "estimator.adhesion_force_drift_n": 20_000.0})
    else:
        model, _, limits = build_settings(values)
        est = OscEstimator(model, estimator_settings(values), limits, 2.0, q[0], q[1])
    cfg = load_scenario(REPO / "config" / scenario)
    tr = run_closed_loop(cfg.make_plant(), make_law(values), cfg.scenario, estimator=est, kernel=False)
    m = run_metrics(tr)
    after = tr["t_s"] >= 0.5
    sat = float(np.mean(np.abs(tr["torque_command_nm"][after]) >= float(values["limits.torque_max_nm"]) * (1 - 1e-9)))
    lost = bool(np.max(np.abs(tr["slip"][after])) > 0.5)
    return args, (m.rms_slip_error, m.max_slip_error, m.adhesion_utilisation, sat, m.torque_total_variation_nm, lost)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--law", default="theorem3")
    parser.add_argument("--q", nargs="*", default=["1500:300", "2000:1000"], help="q_0:q_osc [N/sqrt(s)]")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    qs = [None] + [tuple(float(x) for x in q.split(":")) for q in args.q]
    jobs = [(args.law, q, t.scenario) for q in qs for t in TARGETS]
    with ProcessPoolExecutor(args.jobs) as pool:
        res = dict(pool.map(_one, jobs))
    print("| estimator | scenario | RMS e_s | max e_s | utilisation | at limit | TV [MN m] |")
    print("|---|---|---|---|---|---|---|")
    for q in qs:
        name = "random-walk Kalman (F drift 2e4)" if q is None else f"oscillator q {q[0]:g}:{q[1]:g}"
        for t in TARGETS:
            rms, mx, util, sat, tv, lost = res[(args.law, q, t.scenario)]
            print(f"| {name} | {Path(t.scenario).stem}{' (lost)' if lost else ''} | {rms:.4f} | {mx:.4f} | "
                  f"{100 * util:.2f} % | {100 * sat:.1f} % | {tv / 1e6:.1f} |")


if __name__ == "__main__":
    main()
