# SPDX-License-Identifier: Apache-2.0
"""Benchmark: the offline closed loop (railslip_sim.scenarios.runner) against real time and
against a plain-float reference loop carried by this file, in the same run.

    .venv/bin/python tests/bench/bench_offline.py [--rounds 3]

1. The Sec. 3 run (config/ep07_sec3.yaml, Theorem 3 of config/ep07_theorem3.yaml, 1 kHz law, RK4
   plant at 0.1 ms, 5 s): simulated seconds per second, with the compiled closed-loop kernel
   (railslip_sim.scenarios.kernel: what run_closed_loop runs by default; also with the shipped
   Kalman stage), the readable loop with the compiled plants (railslip_sim.plants.compiled) and
   with the pure Python (``use_compiled = False``), and the plain-float reference: the same plant
   written out here as one loop of floats (inline RK4, the look-up tables and eq. (59) inline, no
   objects, traces appended to lists), driving the same Theorem 3 object. Each is checked to give
   the kernel's slip and torque traces to 1e-9, so they do the same arithmetic. Targets: project
   >= 100 x real time, >= 3 x the reference.
2. Theorem 3's step against the PI step, each on its own closed loop, in lockstep
   (bench_control_step.lockstep). Target <= 2 x.
3. The PMSM rig (config/rig_lab_stand.yaml, Theorem 3 of config/rig_theorem3.yaml, 50 us law, RK4
   at 10 us), compiled and pure. Target >= 1 x real time.

Both wall time and the process's CPU time are given (this machine is shared; under load the wall
figure mostly measures the load, the CPU figure what one core does). Ratios are of medians over
``--rounds`` rounds, the contenders alternating within each round.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_control_step import lockstep  # noqa: E402

from railslip_control.runtime.parameters import load_params_file, make_estimator, make_law, make_supervisor  # noqa: E402
from railslip_sim.plants import compiled  # noqa: E402
from railslip_sim.plants.sensors import SensorChain  # noqa: E402
from railslip_sim.scenarios.loader import load_scenario  # noqa: E402
from railslip_sim.scenarios.runner import run_closed_loop  # noqa: E402

CONFIG = REPO / "config"


def timed(fn):
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w0, time.process_time() - c0


def project_run(scenario_file: str, law_file: str, use_compiled: bool, kernel: bool | None = None,
                pipeline: bool = False):
    """One run of the project's runner; ``pipeline``: with the configured estimator and supervisor (the
    shipped Theorem 3 file turns the Kalman stage on), else the law on the readings as the reference does."""
    cfg = load_scenario(CONFIG / scenario_file)
    plant = cfg.make_plant()
    plant.use_compiled = use_compiled
    values = load_params_file(CONFIG / law_file)
    law = make_law(values)
    est, sup = (make_estimator(values), make_supervisor(values)) if pipeline else (None, None)
    return timed(lambda: run_closed_loop(plant, law, cfg.scenario, estimator=est, supervisor=sup, kernel=kernel))


def reference_run():
    """The Sec. 3 loop in plain floats: EP07 eqs. (1)-(5), (59), RK4 inline; the same law object."""
    cfg = load_scenario(CONFIG / "ep07_sec3.yaml")
    p, sc = cfg.plant, cfg.scenario
    if p.rail_changes or p.speed_dependence != "none" or p.torque_lag_s <= 0.0 or p.adhesion.kappa != 2.0:
        raise SystemExit("the reference loop is written for the Sec. 3 plant only")
    law = make_law(load_params_file(CONFIG / "ep07_theorem3.yaml"))

    def run():
        R, J, M, n0 = p.wheel_radius_m, p.wheel_inertia_kg_m2, p.mass_kg, p.n0
        osc, w_n = p.normal_force_oscillation, 2.0 * math.pi * p.normal_force_frequency_hz
        lag, gain, sreg = p.torque_lag_s, p.torque_gain, p.slip_regularisation_m_s
        mu2, smax = 2.0 * p.adhesion.mu_max, p.adhesion.s_max
        s2 = smax * smax
        fv, fdx, fl = p.friction.values, p.friction.dx, len(p.friction.values) - 2
        rv, rdx, rl = p.resistance.values, p.resistance.dx, len(p.resistance.values) - 2
        dt = sc.control_period_s
        n_sub = max(1, round(dt / p.plant_step_s))
        h = dt / n_sub
        sin, copysign = math.sin, math.copysign

        def rhs(t, w, v, tn, u):
            den = v if abs(v) >= sreg else copysign(sreg, v)
            s = (w * R - v) / den
            a = abs(s)
            mu = mu2 * smax * a / (s2 + a * a)
            f_a = (mu if s >= 0.0 else -mu) * 1.0 * (n0 * (1.0 + osc * sin(w_n * t)))
            aw = abs(w)
            pos = aw / fdx
            i = int(pos)
            i = fl if i > fl else i
            tf = fv[i] + (fv[i + 1] - fv[i]) * (pos - i)
            av = abs(v)
            pos = av / rdx
            i = int(pos)
            i = rl if i > rl else i
            ff = rv[i] + (rv[i + 1] - rv[i]) * (pos - i)
            return ((tn - R * f_a - (tf if w >= 0.0 else -tf)) / J, (f_a - (ff if v >= 0.0 else -ff)) / M,
                    (gain * u - tn) / lag, v)

        rng = np.random.default_rng(cfg.seed)
        sensors = SensorChain(cfg.sensors, cfg.seed)
        v = sc.v0_m_s
        w = v * (1.0 + sc.s0) / R
        den = v if abs(v) >= sreg else copysign(sreg, v)
        s = (w * R - v) / den
        a = abs(s)
        mu = mu2 * smax * a / (s2 + a * a)
        tn = R * ((mu if s >= 0.0 else -mu) * 1.0 * (n0 * (1.0 + osc * sin(0.0)))) + p.friction(w)
        dist, t, u = 0.0, 0.0, tn / gain
        slips, commands = [], []
        for _ in range(int(round(sc.duration_s / dt))):
            acc = rhs(t, w, v, tn, u)[1]
            w_m, v_m, a_m = sensors.measure(rng, t, w, v, acc)
            den = v if abs(v) >= sreg else copysign(sreg, v)
            slips.append((w * R - v) / den)
            s_d, rate = sc.slip_profile(t)
            u = law.step(w_m, v_m, tn, s_d, dt, accel_m_s2=a_m if law.uses_acceleration else 0.0,
                         s_d_rate_1_s=rate)
            commands.append(u)
            tt = t
            for _ in range(n_sub):
                k1 = rhs(tt, w, v, tn, u)
                k2 = rhs(tt + 0.5 * h, w + 0.5 * h * k1[0], v + 0.5 * h * k1[1], tn + 0.5 * h * k1[2], u)
                k3 = rhs(tt + 0.5 * h, w + 0.5 * h * k2[0], v + 0.5 * h * k2[1], tn + 0.5 * h * k2[2], u)
                k4 = rhs(tt + h, w + h * k3[0], v + h * k3[1], tn + h * k3[2], u)
                w = w + h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
                v = v + h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
                tn = tn + h / 6.0 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
                dist = dist + h / 6.0 * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
                tt += h
            t = t + dt
        return {"slip": np.array(slips), "torque_command_nm": np.array(commands)}

    return timed(run)


def line(label, sim_s, wall, cpu, extra=""):
    print(f"  {label:<38}{sim_s / wall:>9.1f} x{sim_s / cpu:>9.1f} x  {extra}")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    print(f"compiled plants: {compiled.REASON}")
    project_run("ep07_sec3.yaml", "ep07_theorem3.yaml", True)  # compile (or load the cache) first
    project_run("rig_lab_stand.yaml", "rig_theorem3.yaml", True)
    sim_s = load_scenario(CONFIG / "ep07_sec3.yaml").scenario.duration_s
    project_run("ep07_sec3.yaml", "ep07_theorem3.yaml", True, pipeline=True)
    res = {"kernel": [], "kernel_pipeline": [], "compiled": [], "pure": [], "reference": []}
    for _ in range(args.rounds):
        tr_k, *kern = project_run("ep07_sec3.yaml", "ep07_theorem3.yaml", True, kernel=True)
        _, *kern_p = project_run("ep07_sec3.yaml", "ep07_theorem3.yaml", True, kernel=True, pipeline=True)
        tr_c, *fast = project_run("ep07_sec3.yaml", "ep07_theorem3.yaml", True, kernel=False)
        tr_p, *pure = project_run("ep07_sec3.yaml", "ep07_theorem3.yaml", False)
        tr_r, *ref = reference_run()
        for name, tr in (("readable loop", tr_c), ("pure", tr_p), ("reference", tr_r)):
            for key in ("slip", "torque_command_nm"):
                np.testing.assert_allclose(tr[key], tr_k[key], rtol=1e-9, atol=1e-9, err_msg=f"{name} {key}")
        res["kernel"].append(kern)
        res["kernel_pipeline"].append(kern_p)
        res["compiled"].append(fast)
        res["pure"].append(pure)
        res["reference"].append(ref)
    med = {k: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v)) for k, v in res.items()}
    ratio = {k: statistics.median(r[1] / c[1] for r, c in zip(res["reference"], v)) for k, v in res.items()}
    print(f"1. Sec. 3 run ({sim_s:g} s, Theorem 3), simulated s per s, median of {args.rounds} rounds:")
    print(f"  {'':<38}{'wall':>10}{'CPU':>11}  x reference (CPU)")
    line("project, compiled closed-loop kernel", sim_s, *med["kernel"], f"{ratio['kernel']:.2f}")
    line("  the same + the shipped Kalman stage", sim_s, *med["kernel_pipeline"], f"{ratio['kernel_pipeline']:.2f}")
    line("project, readable loop, compiled plant", sim_s, *med["compiled"], f"{ratio['compiled']:.2f}")
    line("project, readable loop, pure Python", sim_s, *med["pure"], f"{ratio['pure']:.2f}")
    line("plain-float reference loop", sim_s, *med["reference"], "1.00")
    print("  (all but the Kalman line give the same slip and torque traces to 1e-9, checked above)")
    law_ns, pi_ns, st = lockstep("theorem3", "ep07_sec3.yaml")
    print(f"2. Theorem 3 step {law_ns / 1e3:.2f} us, PI step {pi_ns / 1e3:.2f} us on their own loops: "
          f"{law_ns / pi_ns:.2f} x PI ({st.get('tracking', 0)} tracking, {st.get('saturated', 0)} saturated steps)")
    rig_s = load_scenario(CONFIG / "rig_lab_stand.yaml").scenario.duration_s
    rig = {True: [], False: []}
    for _ in range(args.rounds):
        for flag in (True, False):
            rig[flag].append(project_run("rig_lab_stand.yaml", "rig_theorem3.yaml", flag)[1:])
    print(f"3. PMSM rig ({rig_s:g} s at 50 us, RK4 at 10 us, Theorem 3), simulated s per s:")
    for flag, label in ((True, "compiled plant"), (False, "pure Python plant")):
        line(label, rig_s, statistics.median(w for w, _ in rig[flag]), statistics.median(c for _, c in rig[flag]))


if __name__ == "__main__":
    main()
