"""Memory helpers shared by the benchmarks (run as scripts from this folder)."""

from __future__ import annotations

import resource


def peak_rss() -> int:
    """This process's peak resident set size so far, in bytes (Linux)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def touch_memory(nbytes: int) -> None:
    """Write ``nbytes`` of fresh memory and free it: the same memory state before every timed
    measurement. On these VMs the first touch of memory the process returned to the system
    can cost 1-1.5 s per GiB (it goes back to the host), so without this a measurement's time
    depended on how much the one before it had freed (measured: a solve took 1.2 s after a
    floor that freed 3 GiB and 2.4 s after one that freed 1 GiB, same code)."""
    import numpy as np

    buffer = np.ones(nbytes // 8)
    del buffer
