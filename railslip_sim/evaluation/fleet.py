# SPDX-License-Identifier: Apache-2.0
"""Fleet evaluation: many recorded runs, one task per bag on the Dask engine, one combined table.

    ros2 run railslip evaluate /data/fleet/ [--out DIR] [--scheduler tcp://HOST:8786 | --workers N]
    ros2 run railslip evaluate /data/run1 /data/run2 ... [--out DIR]

Every bag folder (a folder with ``metadata.yaml`` or a ``.mcap`` file) under the given paths is
evaluated as ``evaluate`` evaluates one (:func:`~railslip_sim.evaluation.bag_evaluation.traces_from_bag`:
in bulk where the layout allows, else message by message). A bag that cannot be evaluated — truncated,
unreadable, lacking a topic — is one row with ``status: failed`` and the reason; the others are not
affected. Output (``--out``): ``evaluation.csv`` (one row per bag, in path order) and
``report.md``. Beyond the paper.
"""

from __future__ import annotations

import csv
import math
import struct
import time
from pathlib import Path
from typing import Any

from railslip_msgs_py.contract import names as N

METRICS = ("rms_slip_error", "max_slip_error", "adhesion_utilisation", "torque_total_variation_nm")
COLUMNS = ("bag", "status", "reason", "decoded", "source", "steps", "duration_s", *METRICS, "wall_s")


def is_bag(path: Path) -> bool:
    if path.is_file():
        return path.suffix == ".mcap"
    return path.is_dir() and ((path / "metadata.yaml").is_file() or any(path.glob("*.mcap")))


def find_bags(paths: list[Path]) -> list[Path]:
    """The bags the paths name: a bag itself, or every bag folder below a folder (sorted).
    ValueError when a path does not exist or holds no bag."""
    found: list[Path] = []
    for path in paths:
        if not path.exists():
            raise ValueError(f"no such file or folder: {path}")
        if is_bag(path):
            found.append(path)
            continue
        below = sorted(p for p in path.rglob("*") if p.is_dir() and is_bag(p))
        if not below:
            raise ValueError(f"{path} holds no bag (a folder with metadata.yaml or a .mcap file)")
        found += [p for p in below if not any(q in below for q in p.parents)]  # not the inside of a bag
    return list(dict.fromkeys(found))


def _check_magic(path: Path) -> None:
    """BagError unless the bag's file starts as an MCAP file does (a clearer reason than what a
    reader finds further on)."""
    from mcap.data_stream import ReadDataStream
    from mcap.exceptions import McapError
    from mcap.stream_reader import read_magic

    from railslip_msgs_py.bag.mcap_bag import BagError

    files = sorted(path.glob("*.mcap")) if path.is_dir() else [path]
    if not files:
        raise BagError(f"{path} holds no .mcap file")
    with open(files[0], "rb") as f:
        try:
            read_magic(ReadDataStream(f))
        except (McapError, EOFError, ValueError, struct.error) as exc:
            raise BagError(f"{files[0].name} is not an MCAP file ({exc})") from None


def evaluate_one(path: str, wheel_radius_m: float = 0.625, axle: str = N.DEFAULT_AXLE) -> dict[str, Any]:
    """One row of the fleet table for the bag at ``path`` (a failed row says why)."""
    from railslip_msgs_py.bag.mcap_bag import BagError
    from railslip_sim.evaluation.bag_evaluation import traces_in_bulk, traces_per_message
    from railslip_sim.evaluation.bulk_decode import LayoutError
    from railslip_sim.evaluation.metrics import run_metrics

    started = time.perf_counter()
    row: dict[str, Any] = {c: "" for c in COLUMNS} | {m: math.nan for m in METRICS}
    row["bag"] = path
    try:
        _check_magic(Path(path))
        try:
            traces, contents = traces_in_bulk(path, wheel_radius_m, axle)
            row["decoded"] = "bulk"
        except LayoutError:
            traces, contents = traces_per_message(path, wheel_radius_m, axle)
            row["decoded"] = "per message"
        if contents.truncated:
            raise BagError(f"truncated ({contents.problem}); {traces['t_s'].size} steps in its complete chunks")
        metrics = run_metrics(traces)
    except (BagError, ValueError, OSError) as exc:
        row.update(status="failed", reason=str(exc) or type(exc).__name__, wall_s=time.perf_counter() - started)
        return row
    row.update(status="ok", source="ground_truth" if N.GROUND_TRUTH in contents.topics else "measured",
               steps=int(traces["t_s"].size), duration_s=float(traces["t_s"][-1] - traces["t_s"][0]),
               **{m: getattr(metrics, m) for m in METRICS}, wall_s=time.perf_counter() - started)
    return row


def _evaluate_item(item: tuple[str, float, str]) -> dict[str, Any]:
    return evaluate_one(*item)


def evaluate_fleet(bags: list[Path], wheel_radius_m: float = 0.625, axle: str = N.DEFAULT_AXLE,
                   scheduler: str | None = None, workers: int | None = None, progress=None) -> list[dict[str, Any]]:
    """One task per bag on the Dask engine; rows in the bags' order. A task that died is a
    failed row too."""
    from railslip_sim.evaluation.engine import dask_client, run_tasks

    items = [(str(bag), wheel_radius_m, axle) for bag in bags]
    with dask_client(scheduler, workers) as client:
        outcomes = run_tasks(_evaluate_item, items, client, progress)
    rows = []
    for bag, outcome in zip(bags, outcomes):
        if outcome.ok:
            rows.append(outcome.value)
        else:
            rows.append({c: "" for c in COLUMNS} | {m: math.nan for m in METRICS}
                        | {"bag": str(bag), "status": "failed", "reason": outcome.error})
    return rows


def write_csv(rows: list[dict[str, Any]], path: Path) -> None:
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(COLUMNS))
        writer.writeheader()
        for row in rows:
            writer.writerow({k: repr(v) if isinstance(v, float) else v for k, v in row.items()})


def markdown(rows: list[dict[str, Any]]) -> str:
    lines = ["| bag | status | steps | RMS e_s | max e_s | adhesion utilisation | torque TV [MN m] | reason |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["status"] == "ok":
            util = r["adhesion_utilisation"]
            lines.append(f"| {r['bag']} | ok | {r['steps']} | {r['rms_slip_error']:.4f} | {r['max_slip_error']:.4f} | "
                         f"{'-' if math.isnan(util) else f'{100 * util:.1f} %'} | "
                         f"{r['torque_total_variation_nm'] / 1e6:.2f} | |")
        else:
            lines.append(f"| {r['bag']} | failed | | | | | | {r['reason']} |")
    return "\n".join(lines)
