# SPDX-License-Identifier: Apache-2.0
"""A lock for tests/unit/test_process_pool.py: held by a thread of the test process while a pool's
worker starts; a worker that is a fork of that process inherits it held."""

import threading

LOCK = threading.Lock()


def lock_is_free(_item=None) -> bool:
    """In a pool's worker: whether LOCK can be taken (within 2 s)."""
    got = LOCK.acquire(timeout=2.0)
    if got:
        LOCK.release()
    return got
