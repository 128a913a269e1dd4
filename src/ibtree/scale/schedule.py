"""Running chunks: in this process, or on a Dask scheduler (local threads or processes, or a
distributed scheduler by address)."""

from __future__ import annotations

import sys

import numpy as np

from ..core.levels import FUSED_LOADS_NUMBA_FROM
from ..errors import InputError
from .chunks import ChunkSummary, chunk_box, load_leaves, raw_dtype, read_chunk, solve_chunk
from .stored import stored_bytes

__all__ = ["CONNECT_TIMEOUT_S", "SCHEDULERS", "connect_scheduler", "is_client", "run_chunks"]


#: Local Dask schedulers ``solve_chunked`` accepts by name (anything else: a distributed address).
SCHEDULERS = ("threads", "processes")


# -- schedulers ------------------------------------------------------------------------------------
#: Seconds :func:`connect_scheduler` waits for a scheduler to answer.
CONNECT_TIMEOUT_S = 10.0


def connect_scheduler(address: str, *, timeout: float | None = None):
    """A ``distributed.Client`` of the scheduler at ``address`` (e.g. ``tcp://127.0.0.1:8786``).

    Raises
    ------
    InputError
        Not an address, or no scheduler answers there within ``timeout`` seconds (default
        :data:`CONNECT_TIMEOUT_S`).
    """
    if "://" not in address:
        raise InputError(
            f"--scheduler: expected threads, processes or a dask.distributed address such as "
            f"tcp://127.0.0.1:8786, got {address!r}"
        )
    try:
        from distributed import Client
    except ImportError:
        raise InputError("--scheduler: an address needs dask.distributed: pip install 'ibtree[outofcore]'") from None
    try:
        return Client(address, timeout=CONNECT_TIMEOUT_S if timeout is None else timeout, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as error:
        raise InputError(f"--scheduler: cannot reach a dask scheduler at {address} ({error})") from None


def run_chunks(source, indices, side, beta, algorithm, scheduler, spill_dir, samples, emit=None):
    """Summaries of every chunk and a function fetching the leaves of one (by position).

    ``emit``: with the serial scheduler (None), called with every chunk's summary in order
    as the chunks are solved, in this thread; it returns the summary to keep (e.g. without
    its leaves, written already)."""
    # The same choice as an in-memory solve of the whole map (ibtree.core.levels.compute_levels).
    compiled = int(np.prod(source.shape, dtype=np.int64)) >= FUSED_LOADS_NUMBA_FROM
    stored = None if source.has_weights else raw_dtype(source)
    if scheduler is None:
        summaries = _serial(source, indices, side, beta, algorithm, spill_dir, samples, compiled, stored, emit)
        return summaries, lambda position: load_leaves(summaries[position].leaves), lambda: None
    if isinstance(scheduler, str) and scheduler in SCHEDULERS:
        import dask

        tasks = [
            dask.delayed(solve_chunk, pure=False)(
                source, index, side, beta, algorithm, spill_dir, samples, compiled, stored
            )
            for index in indices
        ]
        summaries = list(dask.compute(*tasks, scheduler=scheduler))
        return summaries, lambda position: load_leaves(summaries[position].leaves), lambda: None
    client = scheduler
    futures = client.map(
        solve_chunk,
        [source] * len(indices),
        indices,
        [side] * len(indices),
        [beta] * len(indices),
        [algorithm] * len(indices),
        [None] * len(indices),
        [samples] * len(indices),
        [compiled] * len(indices),
        [stored] * len(indices),
        pure=False,
    )
    summaries = client.gather(client.map(ChunkSummary.without_leaves, futures, pure=False))

    def fetch(position):
        leaves = client.gather(futures[position]).leaves
        futures[position].release()
        return leaves

    def release():
        for future in futures:
            future.release()

    return summaries, fetch, release


#: Chunks the serial solve runs at once, in threads of this process (the compiled kernels
#: and the codecs release the GIL, so two chunks keep two cores busy, each chunk's kernels
#: on one thread).
SERIAL_THREADS = 2


def _serial(source, indices, side, beta, algorithm, spill_dir, samples, compiled, stored, emit) -> list[ChunkSummary]:
    """The chunks in this process, :data:`SERIAL_THREADS` at a time, in order; each read
    (decoded) in a thread ahead of its solve: reading is mostly codec work outside the GIL.
    ``emit`` (optional) is given each summary in order, while the next chunks are solved."""
    from concurrent.futures import ThreadPoolExecutor

    # The map's bytes read from their chunk files here, not through zarr's event loop (whose
    # hand-overs wait on the GIL the chunk threads take in turn), where the layout allows.
    files = stored_bytes(source) if stored == np.uint8 else None

    def read(index):
        return read_chunk(source, *chunk_box(source, index, side), stored, files)

    def solve(index, chunk):
        _one_kernel_thread()
        return solve_chunk(source, index, side, beta, algorithm, spill_dir, samples, compiled, stored, chunk.result())

    ahead = SERIAL_THREADS + 1
    summaries = []
    with ThreadPoolExecutor(max_workers=1) as reader, ThreadPoolExecutor(max_workers=SERIAL_THREADS) as solver:
        reads = [reader.submit(read, index) for index in indices[:ahead]]
        solves = [solver.submit(solve, index, chunk) for index, chunk in zip(indices, reads)]
        for position in range(len(indices)):
            summary = solves[position].result()
            solves[position] = None
            following = position + ahead
            if following < len(indices):
                chunk = reader.submit(read, indices[following])
                solves.append(solver.submit(solve, indices[following], chunk))
            summaries.append(summary if emit is None else emit(summary))
    return summaries


def _one_kernel_thread() -> None:
    """Run this thread's parallel kernels on one thread (Numba's setting is per thread): the
    chunks solved at once keep the cores busy, not twice as many threads as cores (measured on
    a 32768² map, on a loaded machine: 10 to 30 % less time)."""
    numba = sys.modules.get("numba")  # loaded by the compiled kernels (not imported here)
    if numba is not None:
        numba.set_num_threads(1)


def is_client(scheduler) -> bool:
    return scheduler is not None and not isinstance(scheduler, str)
