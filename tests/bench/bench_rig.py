# SPDX-License-Identifier: Apache-2.0
"""Benchmark: the PMSM lab stand at its 50 us control period, offline and over DDS.

    bash .ci/venv.sh >/dev/null; .venv/bin/python tests/bench/bench_rig.py

Prints simulated seconds per wall second and control steps per second, and the ratio to the
paper's 20 kHz dSpace rate.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from railslip_control.runtime.parameters import load_params_file, make_law  # noqa: E402
from railslip_sim.ros.dds_experiment import default_domain_id  # noqa: E402
from railslip_sim.scenarios.loader import load_scenario  # noqa: E402
from railslip_sim.scenarios.runner import run_closed_loop  # noqa: E402

CONFIG = REPO / "config"
RATE_HZ = 20_000


def offline(law: str = "theorem3") -> float:
    cfg = load_scenario(CONFIG / "rig_lab_stand.yaml")
    t0 = time.perf_counter()
    run_closed_loop(cfg.make_plant(), make_law(load_params_file(CONFIG / f"rig_{law}.yaml")), cfg.scenario)
    return cfg.scenario.duration_s / (time.perf_counter() - t0)


def over_dds(duration_s: float = 0.25, domain_id: int | None = None) -> float:
    domain_id = default_domain_id() if domain_id is None else domain_id
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONPATH=str(REPO))
    with tempfile.TemporaryDirectory() as tmp:
        doc = yaml.safe_load((CONFIG / "rig_lab_stand.yaml").read_text())
        doc["/**"]["ros__parameters"]["duration_s"] = duration_s
        scenario = Path(tmp) / "rig.yaml"
        scenario.write_text(yaml.safe_dump(doc))
        ctl = subprocess.Popen([sys.executable, "-m", "railslip_control.ros.controller_node", "--ros-args",
                                "--params-file", str(CONFIG / "rig_theorem3.yaml"), "-p", "start_enabled:=true",
                                "-p", "use_sim_time:=true"], env=env, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
        sim = subprocess.run([sys.executable, "-m", "railslip_sim.ros.simulator_node", "--ros-args", "--params-file",
                              str(scenario)], env=env, capture_output=True, text=True, timeout=600)
        ctl.terminate()
        ctl.wait()
    match = re.search(r"(\d+) steps/s", sim.stdout + sim.stderr)
    if not match:
        raise RuntimeError(sim.stdout + sim.stderr)
    return float(match.group(1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--domain-id", type=int, default=None,
                    help="ROS domain of the DDS run (default: ROS_DOMAIN_ID, else a random one in 20..99)")
    args = ap.parse_args()
    sim_rate = offline()
    print(f"offline, Theorem 3 + rig (RK4 at 10 us): {sim_rate:.3f} simulated s per wall s "
          f"= {sim_rate * RATE_HZ:.0f} control steps/s ({sim_rate:.3f} x the paper's 20 kHz)")
    steps = over_dds(domain_id=args.domain_id)
    print(f"over DDS, lockstep, controller + simulator nodes: {steps:.0f} steps/s "
          f"= {steps / RATE_HZ:.4f} simulated s per wall s ({steps / RATE_HZ:.4f} x 20 kHz)")


if __name__ == "__main__":
    main()
