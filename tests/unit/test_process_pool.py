# SPDX-License-Identifier: Apache-2.0
"""The suite's and tune's local process pool (engine.process_pool) does not fork this process."""

from __future__ import annotations

import threading

import pool_probe

from railslip_sim.evaluation.engine import process_pool


def test_a_lock_another_thread_holds_here_is_free_in_the_pools_workers():
    """A fork copies the lock held by the other thread, held, and the worker would wait on it for
    ever (here: 2 s, then False); a worker from the forkserver imports the module afresh."""
    taken, release = threading.Event(), threading.Event()

    def hold():
        with pool_probe.LOCK:
            taken.set()
            release.wait(30.0)

    holder = threading.Thread(target=hold, daemon=True)
    holder.start()
    try:
        assert taken.wait(10.0)
        with process_pool(2) as pool:
            assert list(pool.map(pool_probe.lock_is_free, range(2))) == [True, True]
    finally:
        release.set()
        holder.join(10.0)
