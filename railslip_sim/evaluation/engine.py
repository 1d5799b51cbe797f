# SPDX-License-Identifier: Apache-2.0
"""The distributed engine of the sweep and of fleet-bag evaluation: Dask, one task per case.

One code path for both ways of running: :func:`dask_client` gives a ``distributed.Client`` either on
a local cluster it starts (processes, one worker per core, one thread each: the runs are pure
Python and hold the GIL) or on an existing cluster given its scheduler address
(``tcp://host:8786``); :func:`run_tasks` submits one task per item on that client and collects
every outcome in the items' order, whichever worker ran it and in whatever order they finished.

Nothing is dropped: a task that raised (or whose worker died) comes back as a
:class:`TaskOutcome` with ``error`` set ("ExceptionType: message"), next to the item that caused
it. Workers of an existing cluster must be able to import railslip (install the package, or start
``dask worker`` with the repository on PYTHONPATH).

Beyond the paper (infrastructure only): nothing here changes a result; a task's value depends on
its item alone.
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any


def process_pool(workers: int):
    """A local process pool (``concurrent.futures``) whose workers start from the forkserver, a fresh
    single-threaded process, not as forks of this one. A fork copies every lock of the parent in the
    state it was in; one that another thread held (rclpy's executor, a Dask client, numba's or the
    logging module's) is held for ever in the child, which then deadlocks on it. Python 3.12 warns
    of it ("use of fork() may lead to deadlocks"), and 3.14 makes forkserver the default. The suite
    and ``tune`` run their cases in such a pool."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("forkserver"))


@dataclass(frozen=True)
class TaskOutcome:
    """What became of one item: its return value, or why there is none."""

    index: int  # position of the item in the submitted sequence
    value: Any  # the task's return value; None when it failed
    error: str  # "" when the task ran; else "ExceptionType: message"

    @property
    def ok(self) -> bool:
        return not self.error


class EngineError(ValueError):
    """No client to run on: the scheduler's address is malformed or nothing answers there, or a local
    cluster of fewer than one worker was asked for. The commands print it as one line (exit 2)."""


CONNECT_TIMEOUT_S = 30.0  # how long a client tries to reach a given scheduler


@contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None) -> Iterator[Any]:
    """A ``distributed.Client``: on the cluster at ``scheduler`` if given, else on a local cluster
    of ``workers`` processes (default: one per core) that is shut down on leaving. Raises
    :class:`EngineError` when there is none to be had (before any task is submitted)."""
    from distributed import Client, LocalCluster

    if scheduler:
        if workers is not None:
            raise ValueError("workers is the size of a local cluster; an existing cluster has its own")
        try:
            client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S:g}s")
        except (OSError, ValueError, TypeError) as exc:  # refused, timed out (OSError), malformed address
            raise EngineError(f"no Dask scheduler at {scheduler}: {exc}") from exc
        try:
            yield client
        finally:
            client.close()
        return
    n = (os.cpu_count() or 1) if workers is None else workers
    if n < 1:
        raise EngineError(f"workers must be >= 1, got {n}")
    import dask

    # no dashboard, so nothing reads the workers' statistical profiler: off, it no longer samples the running
    # task's stack every 10 ms (an idle worker's CPU 22.5-23.8 -> 11.5-14.0 ms a second here, docs/benchmarks.md,
    # sixth pass). The workers take the config with them when they start.
    with dask.config.set({"distributed.worker.profile.enabled": False}):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR)
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def run_tasks(fn: Callable[[Any], Any], items: Sequence[Any], client,
              progress: Callable[[int, int, TaskOutcome], None] | None = None,
              batch_size: int | None = 1, batch_fn: Callable[[Sequence[Any]], list] | None = None,
              granule: int = 1) -> list[TaskOutcome]:
    """``fn(item)`` for every item on ``client``; outcomes in the items' order.

    ``fn`` must be importable by the workers (a module-level function). ``progress(done, total,
    outcome)`` is called as each item's outcome arrives. ``batch_size`` items go into one task
    (``fn`` called on each in turn; an item that raises is its own failed outcome, the others in
    its task are not touched; a task lost with its worker fails each of its items with the reason);
    None: about eight tasks per worker, the last ones shorter (:func:`task_sizes`). One item per task costs Dask's
    per-task work (scheduler, client, transfers: milliseconds on a loaded 2-core machine) per item,
    which is more than a compiled sweep case takes. ``batch_fn(items)``, if given, runs a task of more
    than one item instead of calling ``fn`` on each (the sweep runs a task's cases in lock step); it
    returns :func:`run_batch`'s (value, error) pairs and must not raise for one item. ``granule``: with
    ``batch_size=None``, the tasks hold multiples of it (but one): a ``batch_fn`` that runs its items in
    lanes of that width (the sweep's compiled batch: 16) wastes no lane."""
    from distributed import as_completed

    if not items:
        return []
    items = list(items)
    if batch_size is None:
        sizes = task_sizes(len(items), _threads(client), granule)
    else:
        size = max(1, int(batch_size))
        sizes = [size] * (len(items) // size) + ([len(items) % size] if len(items) % size else [])
    size = max(sizes)
    if size == 1:
        futures = client.map(fn, items, pure=False)
        batches = [[i] for i in range(len(items))]
    else:
        starts = [sum(sizes[:j]) for j in range(len(sizes))]
        batches = [list(range(k, k + m)) for k, m in zip(starts, sizes)]
        futures = [client.submit(run_batch, fn, [items[i] for i in b], pure=False) if batch_fn is None else
                   client.submit(batch_fn, [items[i] for i in b], pure=False) for b in batches]
    index = {future.key: j for j, future in enumerate(futures)}
    outcomes: list[TaskOutcome | None] = [None] * len(items)
    done = 0
    for future in as_completed(futures):
        members = batches[index[future.key]]
        if future.status == "finished":
            result = future.result()
            pairs = [(result, "")] if size == 1 else result
        else:
            exc = future.exception()
            pairs = [(None, f"{type(exc).__name__}: {exc}")] * len(members)
        future.release()
        for i, (value, error) in zip(members, pairs):
            outcomes[i] = TaskOutcome(i, value, error)
            done += 1
            if progress is not None:
                progress(done, len(items), outcomes[i])
    return outcomes  # type: ignore[return-value]


def run_batch(fn: Callable[[Any], Any], items: Sequence[Any]) -> list[tuple[Any, str]]:
    """On a worker: ``fn(item)`` for each item, (value, "") or (None, "ExceptionType: message")."""
    out = []
    for item in items:
        try:
            out.append((fn(item), ""))
        except Exception as exc:  # every failure is reported with its item, never raised past the others
            out.append((None, f"{type(exc).__name__}: {exc}"))
    return out


def _threads(client) -> int:
    try:
        return max(1, sum(client.nthreads().values()))
    except Exception:  # a client without workers yet: assume one
        return 1


def batch_size_for(n_items: int, client) -> int:
    """Items per task for ``n_items`` on ``client``: about eight tasks per worker thread (the slowest
    task decides the end, so not fewer), at least one item."""
    return max(1, n_items // (8 * _threads(client)))


def task_sizes(n_items: int, threads: int, granule: int = 1) -> list[int]:
    """Items per task, in the order they are submitted (and run: Dask runs them first come, first
    served), for ``batch_size=None``: about eight tasks per worker thread of :func:`batch_size_for`'s
    size, the last ones shorter, a half and then a quarter of it, one of each per thread (not below 8
    items), so that the threads run out of work at about the same time. With equal tasks a thread that
    took the last one finishes up to a whole task after the other threads, which then idle (half a task on
    average: 2-5 % of a 1 000-case sweep on two cores).

    ``granule`` > 1: every size is a multiple of it, the size rounded to the nearest one (at least one
    granule), but the first task, which is short by what ``n_items`` lacks of a whole granule. A batch
    that runs its items in lanes of ``granule`` pays for whole lanes: 61 cases cost what 64 do, 15 about
    what 16 do (the sweep's compiled batch, whose lanes are 16 wide)."""
    threads, granule = max(1, threads), max(1, granule)
    units = -(-n_items // granule)  # whole granules; the last one short by `short` items
    short = units * granule - n_items
    size = max(1, round(n_items / (8 * threads) / granule)) if granule > 1 else max(1, n_items // (8 * threads))
    least = -(-8 // granule)  # a tail task holds at least 8 items
    tail = [part for part in (size // 2, size // 4) if part >= least for _ in range(threads)]
    body = units - sum(tail)
    if body < size:  # too few items for a shorter tail
        tail, body = [], units
    count = max(1, round(body / size))
    sizes = [(body // count + (1 if j < body % count else 0)) * granule for j in range(count)] + \
        [part * granule for part in tail]
    sizes[0] -= short
    return sizes


def progress_bar(label: str, is_failure: Callable[[TaskOutcome], bool] | None = None
                 ) -> Callable[[int, int, TaskOutcome], None]:
    """A one-line progress display on stderr: done/total, failures so far (a task that raised, or
    whatever ``is_failure`` says)."""
    failed = 0

    def show(done: int, total: int, outcome: TaskOutcome) -> None:
        nonlocal failed
        failed += (not outcome.ok) if is_failure is None else bool(is_failure(outcome))
        bar = "#" * int(30 * done / total)
        sys.stderr.write(f"\r{label} [{bar:<30}] {done}/{total}" + (f", {failed} failed" if failed else ""))
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show
