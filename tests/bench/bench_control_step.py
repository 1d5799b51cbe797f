# SPDX-License-Identifier: Apache-2.0
"""Benchmark: median time of one control step of every law on its own closed loop, against the
PI on slip on its own closed loop, the two loops stepped in lockstep (one PI step, one law step,
one PI step, ...) in the same process, so that the machine's load falls on both alike; and the
estimation stage (Kalman filter and pass-through) on the PI loop's readings.

    .venv/bin/python tests/bench/bench_control_step.py

Each law runs the Sec. 3 scenario (``config/ep07_sec3.yaml``; the torque-input variants, which
assume tau = 0, ``config/ep07_sec3_torque_input.yaml``) with its own ``config/ep07_<law>.yaml``;
the PI (``config/ep07_pi_slip.yaml``) runs the same scenario beside it. The ratio (law / PI) is
the figure that travels between machines; the columns ``tracking`` and ``saturated`` say on which
path the law's steps went (a law fed readings that are not its own sits on the saturated path,
where it does not adapt, and looks cheaper than it is). The paper's DSP (dSpace 1103) ran the laws
at a 50 us sampling period.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from railslip_control.laws.registry import LAWS  # noqa: E402
from railslip_control.runtime.parameters import load_params_file, make_estimator, make_law  # noqa: E402
from railslip_sim.scenarios.loader import load_scenario  # noqa: E402

CONFIG = REPO / "config"
ROUNDS = 3


class Loop:
    """One law on one plant: ``step()`` does one control period and returns the law's step time [ns]."""

    def __init__(self, law_name: str, scenario_file: str, values: dict | None = None) -> None:
        self.cfg = load_scenario(CONFIG / scenario_file)
        self.plant = self.cfg.make_plant()
        self.law = make_law(values or load_params_file(CONFIG / f"ep07_{law_name}.yaml"))
        self.dt = self.cfg.scenario.control_period_s
        self.uses_accel = self.law.uses_acceleration
        self.statuses: dict[str, int] = {}
        self.last = None

    def step(self) -> int:
        meas = self.plant.measure()
        self.last = meas
        s_d, rate = self.cfg.scenario.slip_profile(meas.t_s)
        accel = meas.accel_m_s2 if self.uses_accel else 0.0
        omega, v, t_n, dt, law = meas.wheel_speed_rad_s, meas.velocity_m_s, meas.torque_nm, self.dt, self.law
        clock = time.perf_counter_ns
        t0 = clock()
        t_z = law.step(omega, v, t_n, s_d, dt, accel, rate)
        elapsed = clock() - t0
        self.statuses[law.status] = self.statuses.get(law.status, 0) + 1
        self.plant.step(t_z, dt)
        return elapsed


def steps_per_run(cfg) -> int:
    return int(round(cfg.scenario.duration_s / cfg.scenario.control_period_s))


def lockstep(law_name: str, scenario_file: str) -> tuple[float, float, dict[str, int]]:
    """(median law step [ns], median PI step [ns], the law's step count by status) over ROUNDS runs."""
    law_ns, pi_ns = [], []
    statuses: dict[str, int] = {}
    for _ in range(ROUNDS):
        law_loop, pi_loop = Loop(law_name, scenario_file), Loop("pi_slip", scenario_file)
        for _ in range(steps_per_run(law_loop.cfg)):
            pi_ns.append(pi_loop.step())
            law_ns.append(law_loop.step())
        for key, count in law_loop.statuses.items():
            statuses[key] = statuses.get(key, 0) + count
    return statistics.median(law_ns), statistics.median(pi_ns), statuses


def estimator_lockstep(values: dict) -> tuple[float, float]:
    """(median estimator step [ns], median PI step [ns]) with the estimator fed the PI loop's readings."""
    est = make_estimator(values)
    est_ns, pi_ns = [], []
    clock = time.perf_counter_ns
    for _ in range(ROUNDS):
        est.reset()
        pi_loop = Loop("pi_slip", "ep07_sec3.yaml")
        for _ in range(steps_per_run(pi_loop.cfg)):
            pi_ns.append(pi_loop.step())
            m = pi_loop.last
            t0 = clock()
            est.step(m.wheel_speed_rad_s, m.velocity_m_s, m.accel_m_s2, m.torque_nm, pi_loop.dt)
            est_ns.append(clock() - t0)
    return statistics.median(est_ns), statistics.median(pi_ns)


def main() -> None:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()  # no options; --help says what it does
    print(f"control step, median over {ROUNDS} closed-loop runs of 5 000 steps; each law on its own loop, "
          f"stepped in lockstep with the PI on its own loop")
    print(f"{'law':<28}{'law [us]':>10}{'PI [us]':>10}{'x PI':>8}{'tracking':>10}{'saturated':>11}{'other':>7}")
    for name, entry in LAWS.items():
        if name == "pi_slip" or not (CONFIG / f"ep07_{name}.yaml").exists():
            continue
        torque_input = entry.adaptive and not entry.suite
        law_ns, pi_ns, st = lockstep(name, "ep07_sec3_torque_input.yaml" if torque_input else "ep07_sec3.yaml")
        total = sum(st.values())
        tracking, saturated = st.get("tracking", 0), st.get("saturated", 0)
        print(f"{name:<28}{law_ns / 1e3:>10.2f}{pi_ns / 1e3:>10.2f}{law_ns / pi_ns:>8.2f}"
              f"{tracking / total:>10.1%}{saturated / total:>11.1%}{(total - tracking - saturated) / total:>7.1%}")
    values = load_params_file(CONFIG / "ep07_theorem3.yaml")
    for kind, extra in (("none", {}), ("kalman", {}), ("kalman", {"estimator.accel_noise_m_s2": 0.05}),
                        ("kalman_oscillator", {}),
                        ("kalman_oscillator", {"estimator.innovation_window_s": 0.05,
                                               "estimator.wheel_speed_noise_relative": 0.002,
                                               "estimator.start_boost": 30.0})):
        est_ns, pi_ns = estimator_lockstep({**values, "estimator.type": kind, **extra})
        label = f"estimator {kind}" + (" + boosts, rel." if "estimator.innovation_window_s" in extra
                                       else " + accel" if extra else "")
        print(f"{label:<28}{est_ns / 1e3:>10.2f}{pi_ns / 1e3:>10.2f}{est_ns / pi_ns:>8.2f}")
    # the play on the command (limits.command_play_nm): the noise overlay's Theorem 3 on the 0.2 % row
    # (raw readings, so the law alone is timed), with and without it, in lockstep; "PI" column = without
    noisy = load_params_file(CONFIG / "noise" / "ep07_theorem3.yaml")
    on_ns, off_ns = [], []
    for _ in range(ROUNDS):
        on = Loop("theorem3", "suite/noise/white_both_0p2.yaml", noisy)
        off = Loop("theorem3", "suite/noise/white_both_0p2.yaml", {**noisy, "limits.command_play_nm": 0.0})
        for _ in range(steps_per_run(on.cfg)):
            off_ns.append(off.step())
            on_ns.append(on.step())
    on_med, off_med = statistics.median(on_ns), statistics.median(off_ns)
    print(f"{'noise theorem3, play / none':<28}{on_med / 1e3:>10.2f}{off_med / 1e3:>10.2f}{on_med / off_med:>8.2f}")


if __name__ == "__main__":
    main()
