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
        "import scipy.linalg, scipy.linalg.cython_blas, numpy as np, gc\n"
        "print(before, float(scipy.linalg.det(np.eye(2))), gc.get_freeze_count())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    # Nothing is frozen unless asked (freeze_numba_on_import).
    assert out.stdout.split() == ["False", "1.0", "0"]


def test_freezing_on_import_freezes_numba_once_and_leaves_the_collector_on():
    """With freeze_numba_on_import, what is alive once Numba is imported (its own objects
    and everything before) is frozen, once: a second kernel set frozen nothing more."""
    code = (
        "import gc\n"
        "from ibtree.core.jit import KernelSet, freeze_numba_on_import\n"
        "freeze_numba_on_import()\n"
        "before = len(gc.get_objects())\n"
        "kernels = KernelSet('ibtree.core.kernels', serial=('phi',)).compiled()\n"
        "frozen = gc.get_freeze_count()\n"
        "extra = [[i] for i in range(1000)]\n"
        "again = KernelSet('ibtree.live.kernels', serial=('phi',)).compiled()\n"
        "print(before, frozen, gc.get_freeze_count(), gc.isenabled(), again.with_numba)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    before, frozen, after, enabled, compiled = out.stdout.split()
    assert int(frozen) > int(before) + 10_000  # Numba's objects, beside those alive before
    assert int(after) == int(frozen)
    assert enabled == "True" and compiled == "True"


#: A child that compiles phi(float64) of a fresh kernel set once the file ``go`` exists, with
#: Numba reporting every cache load and save on stdout.
FIRST_CALL_AT_ONCE = r"""
import os, sys, time
from ibtree.core.jit import KernelSet
kernels = KernelSet("ibtree.core.kernels", serial=("phi",)).compiled()
print("ready", flush=True)
while not os.path.exists(sys.argv[1]):
    time.sleep(0.001)
assert kernels.phi(2.0) > 0
"""


def test_processes_compiling_one_signature_at_once_compile_it_once(tmp_path):
    """Three processes asking at the same moment for a kernel signature an empty cache lacks:
    one compiles and saves it, the two others wait and load it."""
    pytest.importorskip("numba")
    cache = tmp_path / "numba-cache"
    environment = dict(os.environ, NUMBA_CACHE_DIR=str(cache), NUMBA_DEBUG_CACHE="1")
    go = tmp_path / "go"
    processes = [
        subprocess.Popen(
            [sys.executable, "-c", FIRST_CALL_AT_ONCE, str(go)],
            env=environment,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for _ in range(3)
    ]
    for process in processes:
        assert process.stdout.readline() == "ready\n", process.stderr.read()[-3000:]
    go.touch()
    logs = [process.communicate(timeout=300) for process in processes]
    for process, (_out, err) in zip(processes, logs):
        assert process.returncode == 0, err[-3000:]
    saved = sum(out.count("[cache] data saved") for out, _ in logs)
    loaded = sum(out.count("[cache] data loaded") for out, _ in logs)
    assert (saved, loaded) == (1, 2), [out for out, _ in logs]
