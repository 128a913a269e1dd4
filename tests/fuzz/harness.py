"""Run one fuzz input through a reader in this process and classify how it ended.

Every input must end as a result or as one :class:`~ibtree.InputError` line. Anything else is a
failure: another exception (a traceback for a user), a message on several lines or showing a
numpy repr (``np.float64(-1.0)`` for ``-1.0``), a hang past
the time limit, or, for a refused input, a peak resident memory growth above the allowance
(``MEMORY_SLACK + 20 x`` the input's size; the process's baseline is measured before the call).
"""

from __future__ import annotations

import collections
import dataclasses
import os
import re
import signal
import time
import traceback

from ibtree import InputError

__all__ = ["MEMORY_SLACK", "TIME_LIMIT", "WALL_LIMIT", "Outcome", "Tally", "run_input", "peak_rss", "reset_peak_rss"]

#: Seconds of CPU time (user + system) an input may take: a hang is work that does not end;
#: on a loaded machine a niced fuzzer's wall clock runs many times faster than its work.
TIME_LIMIT = 10.0
#: Wall-clock seconds an input may take whatever the load (an input that waits on something).
WALL_LIMIT = 120.0
#: Memory a refused input may add to the process beyond 20 x its size (bytes).
MEMORY_SLACK = 64 << 20
_CLEAR_REFS = "/proc/self/clear_refs"
# A message shows plain numbers (-1.0), never numpy's reprs (np.float64(-1.0), array([...])).
_NUMPY_REPR = re.compile(r"\bnp\.[a-z_]+[0-9]*\(|\barray\(|\bdtype\(")


class Hang(BaseException):
    """Raised by the alarm in :func:`run_input` (a BaseException, so readers cannot swallow it)."""


class _Proc:
    """``/proc/self/status`` and ``clear_refs``, opened once (re-read with ``pread``: opening
    them for every input cost as much as many small inputs' reads)."""

    status = clear = None

    @classmethod
    def status_text(cls) -> str:
        if cls.status is None:
            cls.status = os.open("/proc/self/status", os.O_RDONLY)
        return os.pread(cls.status, 8192, 0).decode("ascii", "replace")


def reset_peak_rss() -> bool:
    """Reset this process's peak resident size (Linux ``clear_refs``); False where unsupported."""
    try:
        if _Proc.clear is None:
            _Proc.clear = os.open(_CLEAR_REFS, os.O_WRONLY)
        os.write(_Proc.clear, b"5")
        return True
    except OSError:
        return False


def peak_rss() -> int:
    """Peak resident size of this process since the last reset, in bytes (VmHWM)."""
    return _status_bytes("VmHWM")


def current_rss() -> int:
    """Resident size now, in bytes (VmRSS)."""
    return _status_bytes("VmRSS")


def _status_bytes(field: str) -> int:
    try:
        text = _Proc.status_text()
    except OSError:
        return 0
    start = text.find("\n" + field + ":")
    if start < 0:
        return 0
    return int(text[start + len(field) + 2 :].split(None, 1)[0]) * 1024


@dataclasses.dataclass(frozen=True)
class Outcome:
    """How one input ended: ``kind`` is ``"result"``, ``"error"`` (one InputError line) or
    ``"failure"``; ``detail`` the message or what failed; ``grown`` the peak RSS growth."""

    kind: str
    detail: str
    seconds: float
    grown: int


def run_input(call, data: bytes, path: str, *, measure_memory: bool = True) -> Outcome:
    """Write ``data`` to ``path`` and run ``call(path)``, classifying the end (see module)."""
    with open(path, "wb") as handle:
        handle.write(data)
    measuring = measure_memory and reset_peak_rss()
    before = current_rss() if measuring else 0
    previous = signal.signal(signal.SIGALRM, _alarm), signal.signal(signal.SIGPROF, _alarm)
    signal.setitimer(signal.ITIMER_PROF, TIME_LIMIT)
    signal.setitimer(signal.ITIMER_REAL, WALL_LIMIT)
    start = time.perf_counter()
    try:
        call(path)
        kind, detail = "result", ""
    except InputError as error:
        text = str(error)
        kind, detail = (
            ("error", text)
            if text and "\n" not in text
            else ("failure", f"message of {len(text.splitlines())} lines: {text[:200]!r}")
        )
        if kind == "error" and _NUMPY_REPR.search(text):
            kind, detail = "failure", f"numpy repr in the message: {text[:200]!r}"
    except Hang:
        kind, detail = "failure", f"hang: over {TIME_LIMIT:g} s of CPU or {WALL_LIMIT:g} s"
    except Exception as error:  # noqa: BLE001 - every other exception is the failure sought
        frame = traceback.extract_tb(error.__traceback__)[-1]
        kind, detail = (
            "failure",
            f"{type(error).__name__}: {str(error)[:160]} ({os.path.basename(frame.filename)}:{frame.lineno})",
        )
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous[0])
        signal.signal(signal.SIGPROF, previous[1])
    seconds = time.perf_counter() - start
    grown = max(0, peak_rss() - before) if measuring else 0
    if kind == "error" and grown > MEMORY_SLACK + 20 * len(data):
        kind, detail = "failure", f"refused input grew the process by {grown >> 20} MiB ({len(data)} bytes): {detail}"
    return Outcome(kind, detail, seconds, grown)


def _alarm(signum, frame):
    raise Hang()


_DIGITS = re.compile(r"\d+(\.\d+)?(e[-+]?\d+)?")


def error_class(message: str, path: str) -> str:
    """The message with the file's path and the numbers taken out (what makes errors distinct)."""
    return _DIGITS.sub("#", message.replace(path, "FILE"))


class Tally:
    """Counts for one target: inputs, results, distinct errors, failures (with one example each)."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.inputs = 0
        self.results = 0
        self.errors = collections.Counter()
        self.failures = collections.Counter()
        self.examples = {}
        self.max_seconds = 0.0
        self.max_grown = 0

    def add(self, outcome: Outcome, data: bytes, path: str) -> None:
        self.inputs += 1
        self.max_seconds = max(self.max_seconds, outcome.seconds)
        if outcome.kind == "result":
            self.results += 1
        elif outcome.kind == "error":
            self.errors[error_class(outcome.detail, path)] += 1
            self.max_grown = max(self.max_grown, outcome.grown)
        else:
            key = error_class(outcome.detail, path)
            self.failures[key] += 1
            self.examples.setdefault(key, data)

    @property
    def crashes(self) -> int:
        return sum(self.failures.values())

    def row(self) -> str:
        return (
            f"{self.name:<22} {self.inputs:>9} {self.results:>8} {sum(self.errors.values()):>8} "
            f"{len(self.errors):>9} {self.crashes:>8} {self.max_seconds:>8.2f} {self.max_grown / 2**20:>9.1f}"
        )

    @staticmethod
    def header() -> str:
        return (
            f"{'target':<22} {'inputs':>9} {'results':>8} {'refused':>8} {'distinct':>9} {'crashes':>8} "
            f"{'max s':>8} {'max MiB':>9}"
        )
