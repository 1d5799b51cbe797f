# SPDX-License-Identifier: Apache-2.0
"""Measurement: the leading-axle margin against the physical bound at the wet edge (issue 17,
docs/four_axle.md "The physical bound at the wet edge"). For each s_d,1 = slip_scale x s_d:
axle 1's peak |s| at the edge of ``wet_patch`` (run cut at 1.7 s) under the ``coordinated``
vehicle control, the bang-bang bound's peak from the same margin (plain laws, bound on axle 1),
their ratio, and the full ``dry_full`` TE / ideal under the same control. ``--braking``: the same
on ``braking_wet_patch`` (2.5 s) and ``braking``, with min ωR/v of axle 1 (< 0: it turned backwards).
Deterministic (ideal sensors): the figures repeat exactly; wall time depends on the load.

    .venv/bin/python tests/bench/bench_four_axle_margin.py [--scales 1,0.8,0.7,0.65,0.62,0.6,0.5] [--braking]
        [--no-envelope]   (the braking safety's envelope off, as config/four_axle/ shipped before issue 14's fix)
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from railslip_control.supervision.vehicle import VehicleSettings  # noqa: E402
from railslip_sim.scenarios import four_axle as F  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scales", default="1,0.8,0.7,0.65,0.62,0.6,0.5")
    ap.add_argument("--braking", action="store_true")
    ap.add_argument("--no-envelope", action="store_true", help="limits.brake_envelope false")
    args = ap.parse_args(argv)
    values = {**F.controller_values(), "limits.brake_envelope": not args.no_envelope}
    edge_name, dry_name, cut_s = ("braking_wet_patch", "braking", 2.5) if args.braking else ("wet_patch", "dry_full", 1.7)
    edge = replace(F.SCENARIOS[edge_name], duration_s=cut_s)
    for x in (float(v) for v in args.scales.split(",")):
        scale = (x, 1.0, 1.0, 1.0)
        law = F.run_four_axle(edge, values, vehicle=replace(F.VEHICLE_CONTROLS["coordinated"], slip_scale=scale))[0]
        bound = F.run_four_axle(edge, values, vehicle=VehicleSettings(slip_scale=scale), bound_axles=(0,))[0]
        dry = F.run_four_axle(F.SCENARIOS[dry_name], values, vehicle=replace(F.VEHICLE_CONTROLS["coordinated"], slip_scale=scale))[0]
        pl, pb = (float(np.max(np.abs(t["slip"][:, 0]))) for t in (law, bound))
        print(f"slip_scale_1={x} s_d1={abs(edge.s_d) * x:.3f} edge_peak_axle1={pl:.3f} bound={pb:.3f} "
              f"ratio={pl / pb:.3f} min_omega_r_over_v_axle1={float(np.min(1.0 + law['slip'][:, 0])):.3f} "
              f"{dry_name}_te={F.te_ratio(dry):.4f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
