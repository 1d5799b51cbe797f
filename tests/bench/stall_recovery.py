# SPDX-License-Identifier: Apache-2.0
"""A stall of the controller in a real-time closed loop, offline and deterministic (no DDS): does
the slip survive, does the law settle back to tracking? The loop is tests/stall_replay.py (the EP07
plant of config/ep07_sec3.yaml runs on with the last command while the ControllerCore of
config/ep07_theorem3.yaml gets no samples; sim time, ``--rtf`` wall time per sim time).

    PYTHONPATH=tests .venv/bin/python tests/bench/stall_recovery.py [--modes watchdog,stale,frozen]
        [--at 1.0,3.0] [--stalls 60,100,150,300] [--rtf 0.2] [--trace MODE:MS:AT]

One line per run: slip RMS error (t >= 0.5 s) and over 4-5 s, when |slip - s_d| was back within
0.01 for good, the slip's range after the stall, the status at the end, the time spent ramping in,
and how many published commands broke the ramp limit (not both tracking, more apart than
torque_ramp_nm_s x the larger of their stamp and wall-time gaps). ``--trace`` prints one run every
10 ms (slip, the command held, the law's command, T_N, status). Figures: docs/fail_safe.md,
"After a stall".
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from stall_replay import MODES, ramp_violations, run_stall  # noqa: E402

from railslip_control.runtime import parameters as P  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--modes", default=",".join(MODES), help="watchdog, stale, frozen (tests/stall_replay.py)")
    ap.add_argument("--at", default="1.0,3.0", help="stall starts [s of sim time], comma-separated")
    ap.add_argument("--stalls", default="60,100,150,300", help="stall lengths [ms of sim time], comma-separated")
    ap.add_argument("--rtf", type=float, default=0.2, help="real_time_factor: sim time per wall time")
    ap.add_argument("--trace", default="", help="MODE:MS:AT: print that run every 10 ms")
    a = ap.parse_args(argv)
    ramp = P.defaults()["limits.torque_ramp_nm_s"]
    if a.trace:
        mode, ms, at = a.trace.split(":")
        run = run_stall(float(at), int(ms), mode, a.rtf)
        for i in range(0, len(run.t_s), 10):
            print(f"{run.t_s[i]:.3f} s  slip {run.slip[i]:9.4f}  command {run.applied_nm[i]:8.0f}  law "
                  f"{run.law_nm[i]:8.0f}  T_N {run.torque_nm[i]:8.0f}  {run.status[i]}")
        return 0
    for at in (float(x) for x in a.at.split(",")):
        for ms in (int(x) for x in a.stalls.split(",")):
            for mode in a.modes.split(","):
                run = run_stall(at, ms, mode, a.rtf)
                end = at + ms * 1e-3
                after = [s for t, s in zip(run.t_s, run.slip) if t >= end]
                print(f"{mode:8s} {ms:4d} ms at {at:.1f} s: RMS {run.rms():8.5f}  RMS(4-5 s) {run.rms(4.0):8.5f}  "
                      f"settled {run.settled_s(end):6.3f} s  slip [{min(after):6.2f}, {max(after):6.2f}]  "
                      f"end {run.status[-1]:9s} ramping {run.status.count('ramping'):5d} ms  "
                      f"ramp breaks {len(ramp_violations(run, ramp))}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
