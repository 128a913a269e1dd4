"""The one kernel mechanism: plain Python below a size, compiled once, safe from any thread."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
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


IBTREE = [sys.executable, "-m", "ibtree"]


def test_eight_first_runs_on_an_empty_numba_cache_agree(tmp_path):
    pytest.importorskip("numba")
    cache = tmp_path / "numba-cache"
    cache.mkdir()
    environment = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    source = tmp_path / "map.npy"
    rng = np.random.default_rng(5)
    # Some 67,000 interior nodes: past ibtree.core.jit.COMPILE_FROM, so every process compiles
    # (or loads) the beta-path kernels rather than running them as plain Python.
    np.save(source, rng.random((400, 500)) ** 4)
    processes = [
        subprocess.Popen(
            IBTREE + ["path", str(source), "--json", str(tmp_path / f"path{i}.json")],
            env=environment,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        for i in range(8)
    ]
    results = [process.communicate(timeout=900) for process in processes]
    for process, (_out, err) in zip(processes, results):
        assert process.returncode == 0, err.decode()[-3000:]
    digests = {hashlib.sha256((tmp_path / f"path{i}.json").read_bytes()).hexdigest() for i in range(8)}
    assert len(digests) == 1
    assert len({out for out, _ in results}) == 1
    assert any(cache.rglob("*.nbi")), "the kernels were not cached"


def test_compiling_does_not_import_scipy_linalg_and_leaves_it_importable():
    """Numba's BLAS probe is answered without importing scipy.linalg (a third of Numba's
    start); afterwards scipy.linalg imports as ever, with its BLAS."""
    code = (
        "import sys\n"
        "from ibtree.live.kernels import KERNELS\n"
        "kernels = KERNELS.compiled()\n"
        "assert kernels.with_numba and kernels.phi(1.0) == 0.0\n"
        "before = 'scipy.linalg' in sys.modules\n"
        "import scipy.linalg, scipy.linalg.cython_blas, numpy as np\n"
        "print(before, float(scipy.linalg.det(np.eye(2))))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "1.0"]
