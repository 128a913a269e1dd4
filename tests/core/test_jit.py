"""The one kernel mechanism: plain Python below a size, compiled once, safe from any thread."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from ibtree.core import kernels
from ibtree.core.jit import COMPILE_FROM, KernelSet


def test_small_counts_run_the_plain_python_module():
    fresh = KernelSet("ibtree.core.kernels", serial=("phi",))
    assert fresh.for_size(10) is kernels
    assert not fresh.is_compiled


def test_the_kernel_module_is_never_rewritten():
    plain = kernels.phi
    compiled = kernels.KERNELS.compiled()
    assert kernels.phi is plain
    # Same values whichever way they run; phi(v) = v ln v.
    for value in (0.0, 0.25, 1.0, 3.0):
        assert compiled.phi(value) == pytest.approx(plain(value), rel=1e-15, abs=0.0)
    assert plain(0.0) == 0.0


def test_concurrent_first_calls_build_one_namespace():
    """Eight threads asking at once for the compiled kernels of a fresh set (as a Dask
    ``threads`` scheduler does, one chunk a thread) all get the same namespace, and none of
    them compiles a kernel twice (which Numba refuses with a TypeError)."""
    fresh = KernelSet("ibtree.core.kernels", serial=("phi", "finish_node"))
    barrier = threading.Barrier(8)
    results, errors = [], []

    def ask():
        try:
            barrier.wait()
            results.append(fresh.compiled())
        except BaseException as error:  # noqa: BLE001 - reported below
            errors.append(error)

    threads = [threading.Thread(target=ask) for _ in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []
    assert len(results) == 8 and all(result is results[0] for result in results)
    assert fresh.for_size(1) is results[0]  # once compiled, used whatever the size
    assert results[0].phi(2.0) == pytest.approx(2.0 * np.log(2.0), rel=1e-15)


def test_large_counts_compile():
    fresh = KernelSet("ibtree.core.kernels", serial=("phi",))
    assert fresh.for_size(COMPILE_FROM) is fresh.compiled()
