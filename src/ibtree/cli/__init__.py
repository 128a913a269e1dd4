"""The ``ibtree`` command line: parses, calls the public API, prints.

Bad input of any kind (files, values, options) ends with one line on standard error,
``ibtree: error: ...``, and exit status 2; nothing is written. Ctrl-C ends with one line and
exit status 130, whenever it comes (during the imports too), and nothing is written.

This module holds the entry point :func:`main` and nothing heavy: it sets the Ctrl-C
handling first, then imports :mod:`ibtree.cli.group` (the click group ``cli``, which
imports a command, with the library behind it, when it runs). Each command lives in a module of
its own: ``solve`` (with ``solve_chunked`` for maps solved out of core), ``path``, ``view``,
``demo``, ``sweep``, ``plan``, ``bench_plan``, ``synth`` and ``stream``. What several
commands share is in ``options`` (parsing option values, reading a map) and ``common``
(summaries and the sweep report). Data flows one way: the command modules use ``options``,
``common`` and the library, never each other (``solve`` uses ``solve_chunked``, its own
branch for chunked maps). ``cli`` and ``parse_prior`` (from ``options``, where callers have
imported it from) are imported from here on first use.
"""

from __future__ import annotations

import gc
import os
import signal
import sys

from ..lazy import lazy_exports

__all__ = ["cli", "main", "parse_prior"]

__getattr__, __dir__ = lazy_exports(__name__, {".group": ("cli",), ".options": ("parse_prior",)})


def _interrupt(signum, frame) -> None:
    """SIGINT (Ctrl-C): delete what is staged, print one line and leave at once (exit 130).

    Python runs this handler in the main thread between two bytecodes, never inside native
    code. It ends the process there rather than raising: an exception raised at that point
    would unwind through whatever called back into Python (an import under way, Numba's
    dispatcher and its compiled-kernel cache loads among them), and that has ended in a
    segmentation fault; ``os._exit`` also skips the interpreter's teardown of Numba's worker
    threads. While staged outputs are being renamed onto their targets (microseconds) the
    interrupt is ignored, so that the outputs are either all written or none. Before the
    staging module is imported (or while it is) nothing can be staged, and it is not imported
    here: an import inside a handler that interrupted an import could meet half-made modules.
    """
    staging = sys.modules.get("ibtree.export.staging")
    discard = getattr(staging, "discard_open_outputs", None)
    if discard is not None and not discard():
        return
    for output in (sys.stdout, sys.stderr):
        try:
            output.flush()
        except (OSError, ValueError):
            pass
    try:
        os.write(2, b"ibtree: error: interrupted; nothing was written\n")
    finally:
        os._exit(130)


def main(argv: list[str] | None = None) -> None:
    """Run the CLI; errors become one line on stderr and exit status 2 (130 for Ctrl-C,
    after every staged output is removed). The Ctrl-C handling is set before the commands
    and the library are imported (unless SIGINT is ignored, as Python leaves it).

    Without ``argv`` the command line is the process's own (``ibtree ...``, ``python -m
    ibtree``), which ends when this returns. The garbage collector is then kept off what
    lasts as long as the process: Numba's objects once imported
    (:func:`ibtree.core.jit.freeze_numba_on_import`), and at the end everything, so that the
    interpreter's exit does not traverse it all once more (0.17 s after a stream of 1,000
    messages, measured). Every output is closed by then: the commands write through context
    managers and staged files, never through an object left for the collector to close.
    """
    process = argv is None
    previous = signal.getsignal(signal.SIGINT)
    if previous is not signal.SIG_IGN:  # ignored (a background job of a shell script): kept so
        signal.signal(signal.SIGINT, _interrupt)
    try:
        if process:
            from ..core.jit import freeze_numba_on_import

            freeze_numba_on_import()
        from .group import run

        run(argv)
    finally:
        signal.signal(signal.SIGINT, previous)
        if process:
            gc.freeze()
