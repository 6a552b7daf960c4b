"""What makes a process an analysis worker, embedded (``tipover serve``) or Celery (``tipover
worker``): one function both call before their first job.

- **nice** :data:`NICE`: batch work yields the cores to the API process (reads stay fast while
  analyses run on the same machine);
- **one kernel thread** (:data:`KERNEL_THREADS`): parallelism comes from the worker processes
  (one per core by default); numba threads on top of them would only oversubscribe the cores;
- **warm-up**: the compiled kernels are loaded from numba's cache (compiled on a cold cache)
  before the first job is claimed, so no job pays for it and a lease never runs out during it.
"""

from __future__ import annotations

import logging
import os
import time

log = logging.getLogger("tipover.worker")
NICE = 10
KERNEL_THREADS = 1
WARM_UP_TIMEOUT_S = 300.0
"""Longest a worker process may take to get ready: a cold compile of the kernels takes tens of
seconds on a loaded machine (Celery kills a pool process that is not up within its
``worker_proc_alive_timeout``, 4 s by default)."""


def renice(target: int = NICE) -> int:
    """Raise this process's niceness to ``target`` (never lower it: a worker started under
    ``nice -n 15`` stays at 15; an unprivileged process could not lower it anyway); the
    niceness now."""
    current = os.nice(0)
    return os.nice(target - current) if current < target else current


def prepare_worker_process() -> None:
    """Niceness, kernel threads and warm-up of an analysis worker process (this module's
    docstring); logs one line saying what it set."""
    t0 = time.monotonic()
    nice = renice(NICE)
    import numba

    from tipover.core import engine
    from tipover.core.analysis import warm_up
    from tipover.core.model.system import load_system

    numba.set_num_threads(KERNEL_THREADS)  # the numba kernels (criteria, band)
    engine.set_threads(KERNEL_THREADS)  # the compiled engine (wrench, MHS, COM)
    warm_up(load_system())
    log.info(
        "worker process %s ready: nice %d, %d kernel thread(s), kernels loaded in %.1f s",
        os.getpid(),
        nice,
        numba.get_num_threads(),
        time.monotonic() - t0,
    )
