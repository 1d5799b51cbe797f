# SPDX-License-Identifier: Apache-2.0
"""After a stall of the controller in a real-time loop, the core ramps back in to the law and the
law settles back to tracking (docs/fail_safe.md, "After a stall"). Offline and deterministic:
tests/stall_replay.py (the EP07 plant of config/ep07_sec3.yaml runs on with the last command while
the core of config/ep07_theorem3.yaml gets no samples; real_time_factor 0.2).

Before 2026-12-15 the ramp-in ended only when the law's command landed inside the ramp's window;
on the falling side of the adhesion curve the law's command moves faster than the 100 kN m/s ramp
and jumped over the window, so the status stayed ``ramping`` while the wheel spun up (slip -23 to
15, as in the two --mode realtime runs of docs/contract.md). And when the sim clock's watchdog
followed the wall clock's, its ramp restarted from the last step's command instead of from the
wall clock's ramp that had gone out (58 -> 23 kN m, then back to 58 kN m in one tick)."""

from __future__ import annotations

import math

import pytest
from stall_replay import ramp_violations, run_stall

from railslip_control.runtime import parameters as P

RAMP = P.defaults()["limits.torque_ramp_nm_s"]


@pytest.mark.parametrize("mode, stall_ms", [
    ("watchdog", 150),  # samples gone 150 ms: the wall watchdog, then the sim watchdog; ramp-in met by passing
    ("watchdog", 300),  # ... and the sim watchdog's ramp goes on from the wall watchdog's
    ("stale", 60),  # vehicle_velocity gone 60 ms: stale_input holds, then the ramp-in
])
def test_the_law_settles_back_after_a_stall(mode, stall_ms):
    run = run_stall(1.0, stall_ms, mode, real_time_factor=0.2, duration_s=2.5)
    end_s = 1.0 + stall_ms * 1e-3
    after = [s for t, s in zip(run.t_s, run.slip) if t >= end_s]
    assert 0.0 < min(after) and max(after) < 0.12, (min(after), max(after))  # the wheel never spins up
    assert run.settled_s(end_s) < end_s + 1.0  # within 0.01 of s_d for good within 1 s
    assert run.status[-1] == "tracking" and "ramping" in run.status
    commands = [p[2] for p in run.published]
    assert all(math.isfinite(c) and abs(c) <= P.defaults()["limits.torque_max_nm"] for c in commands)
    assert ramp_violations(run, RAMP) == []
