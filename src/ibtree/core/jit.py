"""One mechanism for every loop kernel: plain Python, or compiled by Numba on first use.

A kernel module (``*kernels.py``) is ordinary Python: its kernels call each other by their
global names and loop with ``numba_prange`` (``range`` in the module itself). A
:class:`KernelSet` names a module's kernels; :meth:`KernelSet.compiled` builds, once, a
namespace in which every kernel is a ``numba.njit(cache=True, nogil=True)`` dispatcher (it runs
outside the GIL) whose globals are
a private copy of the module's, so kernels calling kernels call compiled code and the machine
code is cached on disk for the next process. The kernel module itself is never rewritten:
code holding a plain-Python kernel keeps it.

The build runs under a lock, so any number of threads may ask for the compiled kernels at
once (a Dask ``threads`` scheduler does, one chunk a thread): each gets the same namespace,
and no function is compiled twice. Without Numba the "compiled" namespace is the plain Python
one, with the same results.

Processes share the cache, and a kernel signature missing from it is compiled by one of them:
the compilation runs under an exclusive lock on a file beside the cache (``flock``, one file
per kernel and signature, released by the system when the holder dies), and a process that
waited for the lock then loads the machine code its holder saved. Processes started at once on
an empty cache (test workers, a pool of spawned workers, several command lines) would otherwise
each compile every kernel, some seconds of CPU apiece. A kernel calling a kernel takes the
callee's lock while holding its own; kernels do not call each other in a cycle, so no two
processes wait for each other.

Small problems run as plain Python (:meth:`KernelSet.for_size`): importing Numba and loading
even cached machine code costs about a second per process (measured: 0.4-0.6 s import, 0.7 s
first dispatch), more than the Python loops take for some 65 000 iterations (about 10 us
each). Once a set is compiled it is used whatever the size.
"""

from __future__ import annotations

import gc
import hashlib
import importlib
import os
import sys
import threading
import time
import types
from collections.abc import Sequence

try:
    import fcntl
except ImportError:  # pragma: no cover - not on POSIX: each process compiles for itself
    fcntl = None

__all__ = ["COMPILE_FROM", "KernelSet", "freeze_numba_on_import", "numba_available"]

#: Below this many loop iterations a :class:`KernelSet` runs its plain-Python kernels unless
#: it has been compiled already (see the module docstring for the measurement).
COMPILE_FROM = 1 << 16


def numba_available() -> bool:
    """Whether Numba can be imported (the ``speed`` extra is installed)."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


#: What Numba imports at start to see whether a BLAS is there (see :func:`_import_numba`).
_BLAS_PROBE = "scipy.linalg.cython_blas"
_IMPORT_LOCK = threading.Lock()
#: Whether the import of Numba ends with :func:`gc.freeze` (see :func:`freeze_numba_on_import`).
_FREEZE_ON_IMPORT = False


def freeze_numba_on_import(enabled: bool = True) -> None:
    """Whether the import of Numba moves what it builds out of the garbage collector's sight.

    Numba's import makes some 70,000 long-lived objects (its types, typing templates and
    registries). The collector traverses every one at each full collection and at the
    interpreter's exit: over an ``ibtree stream`` of 1,000 messages that was 0.14 s of
    collections during Numba's start and first dispatch, 0.17 s more at exit (measured
    with ``gc.callbacks``). With this set, the import runs with the collector paused and
    ends with :func:`gc.freeze`, so those objects are never examined again. Every object
    alive at that moment is frozen with them, and a reference cycle among them that becomes
    garbage later is never freed: that suits a program that owns its process, as the
    command line does (it sets this); a library's caller should leave it off, the default.
    """
    global _FREEZE_ON_IMPORT
    _FREEZE_ON_IMPORT = bool(enabled)


def _import_numba():
    """Import Numba (and the array functions its first dispatch loads) without scipy.linalg.

    At import, ``numba.np.arraymath`` probes for a BLAS by importing
    ``scipy.linalg.cython_blas``, which imports all of scipy.linalg: 0.3 to 0.5 s a process,
    a third of Numba's start (measured). No kernel uses a BLAS routine, so unless scipy.linalg
    is loaded already the probe is answered "no BLAS" (Numba then sums ``np.correlate`` and
    ``np.convolve`` with its own loop); a kernel calling ``np.dot`` would still get its BLAS,
    which Numba imports when it compiles such a call.
    """
    with _IMPORT_LOCK:
        if "numba" in sys.modules and "numba.np.arraymath" in sys.modules:
            return sys.modules["numba"]
        probe = "scipy.linalg" not in sys.modules and _BLAS_PROBE not in sys.modules
        if probe:
            sys.modules[_BLAS_PROBE] = None  # an import of it raises ImportError
        freeze = _FREEZE_ON_IMPORT and gc.isenabled()
        if freeze:
            gc.disable()  # the import makes objects to keep, not garbage: nothing to collect
        try:
            import numba
            import numba.np.arraymath  # noqa: F401 - the module that probes
        finally:
            if probe and sys.modules.get(_BLAS_PROBE, 0) is None:
                del sys.modules[_BLAS_PROBE]
            if freeze:
                gc.freeze()
                gc.enable()
    return numba


class KernelSet:
    """The kernels of one module, as plain Python or compiled with Numba.

    Parameters
    ----------
    module : str
        The kernel module's import name, e.g. ``"ibtree.core.kernels"``.
    serial : sequence of str
        Kernels compiled with ``numba.njit(cache=True)``.
    parallel : sequence of str, optional
        Kernels compiled with ``numba.njit(cache=True, parallel=True)`` (their loops use the
        module's ``numba_prange``).
    options : mapping, optional
        More ``numba.njit`` options for every kernel of the set, e.g. ``{"error_model":
        "numpy"}`` (a float division then has no zero check, so a loop can be vectorised).

    Examples
    --------
    >>> fresh = KernelSet("ibtree.core.kernels", serial=("phi",))
    >>> fresh.for_size(10) is fresh.python      # few iterations, not compiled: plain Python
    True
    >>> round(float(fresh.python.phi(2.0)), 6)   # 2 ln 2
    1.386294
    """

    def __init__(self, module: str, serial: Sequence[str], parallel: Sequence[str] = (), options=None):
        self._module = module
        self._options = dict(options or {})
        self._serial = tuple(serial)
        self._parallel = tuple(parallel)
        self._lock = threading.Lock()
        self._compiled: types.SimpleNamespace | None = None

    @property
    def python(self) -> types.ModuleType:
        """The kernel module itself: every kernel as plain Python."""
        return importlib.import_module(self._module)

    @property
    def is_compiled(self) -> bool:
        """Whether :meth:`compiled` has built the kernels with Numba in this process."""
        built = self._compiled
        return built is not None and built.with_numba

    def compiled(self) -> types.SimpleNamespace:
        """The kernels compiled with Numba, built on the first call (which imports Numba).

        Returns
        -------
        types.SimpleNamespace
            Every name of the kernel module, the kernels as Numba dispatchers, and
            ``with_numba`` (False when Numba is not installed: then the kernels are the
            module's plain-Python functions).
        """
        built = self._compiled
        if built is not None:
            return built
        with self._lock:
            if self._compiled is None:
                self._compiled = self._build()
            return self._compiled

    def for_size(self, count: int):
        """The kernels to run ``count`` loop iterations with: compiled when that pays
        (``count >= COMPILE_FROM``) or when they are compiled already, else plain Python."""
        if self.is_compiled or count >= COMPILE_FROM:
            return self.compiled()
        return self.python

    def _build(self) -> types.SimpleNamespace:
        module = self.python
        namespace = dict(vars(module))
        try:
            numba = _import_numba()
        except ImportError:  # pragma: no cover - exercised in a subprocess by the tests
            return types.SimpleNamespace(**namespace, with_numba=False)
        namespace["numba_prange"] = numba.prange
        # Fresh function objects over the same code, whose globals are this namespace: a
        # kernel's call of another kernel then resolves to that kernel's dispatcher.
        for names, options in ((self._serial, self._options), (self._parallel, {**self._options, "parallel": True})):
            for name in names:
                plain = getattr(module, name)
                function = types.FunctionType(
                    plain.__code__, namespace, plain.__name__, plain.__defaults__, plain.__closure__
                )
                function.__qualname__ = plain.__qualname__
                function.__module__ = plain.__module__
                function.__doc__ = plain.__doc__
                # nogil: a kernel runs outside the GIL, so that threads (a chunked solve's
                # two chunks at a time, Dask's threads) run kernels and Python side by side.
                dispatcher = numba.njit(**{"cache": True, "nogil": True, **options})(function)
                _compile_once_across_processes(dispatcher)
                namespace[name] = dispatcher
        return types.SimpleNamespace(**namespace, with_numba=True)


#: The (kernel, signature) compile locks this process holds, with their file descriptors: a
#: kernel compiled again with the same signature inside its own compilation (recursion) does
#: not wait for itself.
_HELD: dict[tuple[str, str], int] = {}

#: How long a process waits for another's compilation before compiling for itself (a holder
#: stopped in a debugger must not stop the others for good).
LOCK_WAIT = 600.0


def _forget_locks() -> None:
    # A child forked while a thread compiled must not keep that lock: its descriptor is the
    # parent's, and the lock would last as long as the child.
    for handle in _HELD.values():
        os.close(handle)
    _HELD.clear()


if fcntl is not None:
    os.register_at_fork(after_in_child=_forget_locks)


def _wait_for_lock(handle: int) -> bool:
    """Take the exclusive lock on ``handle``: False when it is not to be had (no ``flock`` on
    this file system, or :data:`LOCK_WAIT` seconds passed)."""
    deadline = time.monotonic() + LOCK_WAIT
    pause = 0.002
    while True:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            if time.monotonic() > deadline:
                return False
            time.sleep(pause)
            pause = min(2 * pause, 0.05)
        except OSError:
            return False


def _compile_once_across_processes(dispatcher) -> None:
    """Make ``dispatcher`` compile a signature missing from its cache under that signature's
    file lock (see the module docstring); without ``flock`` or a cache folder it is unchanged."""
    folder = getattr(getattr(dispatcher, "_cache", None), "cache_path", None)
    if fcntl is None or folder is None:
        return
    from numba.core import sigutils
    from numba.core.compiler_lock import global_compiler_lock

    compile_alone = dispatcher.compile
    function = dispatcher.py_func
    stem = f"{function.__module__}.{function.__qualname__}"

    def compile(sig):
        # Numba's own lock first, so that this process's threads take the file locks one
        # thread at a time (a thread waiting for a file would otherwise hold it).
        with global_compiler_lock:
            args, _ = sigutils.normalize_signature(sig)
            key = (stem, str(tuple(args)))
            if tuple(args) in dispatcher.overloads or key in _HELD:
                return compile_alone(sig)
            digest = hashlib.sha1(key[1].encode()).hexdigest()[:16]
            try:
                handle = os.open(os.path.join(folder, f"{stem}-{digest}.lock"), os.O_RDWR | os.O_CREAT, 0o666)
            except OSError:
                return compile_alone(sig)
            try:
                if not _wait_for_lock(handle):
                    return compile_alone(sig)
                _HELD[key] = handle
                try:
                    # Loads what a process that held the lock before saved, else compiles.
                    return compile_alone(sig)
                finally:
                    del _HELD[key]
            finally:
                os.close(handle)  # releases the lock

    dispatcher.compile = compile
