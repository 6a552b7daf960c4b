"""Allocator settings for the service's processes: the API, the upload and analysis workers.

Every upload and analysis allocates and frees buffers of megabytes (the body, the parsed
arrays, the npz, the Parquet timeline).  glibc's malloc gives buffers that size back to the
kernel when they are freed (``mmap``/``munmap`` above its threshold, trimming the heap's top),
and pyarrow's own pool does the like, so the next buffer faults in freshly zeroed pages: in
the upload processes that kernel work took more CPU than the parsing.  Keeping freed memory
for reuse (both thresholds high) and letting pyarrow allocate through malloc took the service
bench from 17.2–19.3 to 21.4–22.3 analyses/s (bench/RESULTS.md).  The price: a process keeps
the memory of its largest burst (buffers over 256 MiB still go back at once).

Set for this process by :func:`configure` and, through the environment, for the processes it
starts; a variable already set in the environment wins.
"""

from __future__ import annotations

import ctypes
import os

ENVIRONMENT = {
    "MALLOC_MMAP_THRESHOLD_": str(256 << 20),  # bytes: larger buffers still get their own mapping
    "MALLOC_TRIM_THRESHOLD_": str(1 << 30),  # bytes of free heap top kept before trimming
    "ARROW_DEFAULT_MEMORY_POOL": "system",  # pyarrow allocates with malloc
}
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc's mallopt parameters (malloc.h)


def configure() -> None:
    """Apply :data:`ENVIRONMENT` here (glibc reads the variables only at start, so through
    ``mallopt``) and leave it in ``os.environ`` for child processes.  Without glibc (musl,
    macOS) the malloc part does nothing."""
    for name, value in ENVIRONMENT.items():
        os.environ.setdefault(name, value)
    try:
        libc = ctypes.CDLL(None)
        libc.mallopt(_M_MMAP_THRESHOLD, int(os.environ["MALLOC_MMAP_THRESHOLD_"]))
        libc.mallopt(_M_TRIM_THRESHOLD, int(os.environ["MALLOC_TRIM_THRESHOLD_"]))
    except (OSError, AttributeError, ValueError):
        pass
    if os.environ["ARROW_DEFAULT_MEMORY_POOL"] == "system":
        import pyarrow as pa

        pa.set_memory_pool(pa.system_memory_pool())
