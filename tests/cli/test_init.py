"""The command group (``ibtree/cli/__init__.py``): SIGINT in the middle of a long command ends it
with one line and no partial output."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

#: ``python -m ibtree`` as a terminal starts it, with Python's own SIGINT handler: also when
#: the suite runs as a background job of a shell, whose children start with SIGINT ignored
#: (which the command line keeps, as it should for such a job).
IBTREE = [
    sys.executable,
    "-c",
    "import runpy, signal; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "runpy.run_module('ibtree', run_name='__main__')",
]


def _resident(pid: int) -> int:
    try:
        with open(f"/proc/{pid}/status") as handle:
            return next((int(line.split()[1]) << 10 for line in handle if line.startswith("VmRSS:")), 0)
    except OSError:
        return 0


def _interrupted(arguments, cwd: Path, *, resident: int) -> subprocess.CompletedProcess:
    """Start ibtree, send SIGINT once it holds ``resident`` bytes (it is past its imports and
    into the map), and collect how it ended."""
    process = subprocess.Popen(IBTREE + arguments, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while process.poll() is None and _resident(process.pid) < resident and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=300)
    return subprocess.CompletedProcess(arguments, process.returncode, out, err)


@pytest.fixture(scope="module")
def large_map(tmp_path_factory):
    path = tmp_path_factory.mktemp("big") / "large.npy"
    rng = np.random.default_rng(11)
    np.save(path, (rng.random((3000, 3000)) ** 3).astype(np.float64))
    return path


@pytest.mark.slow
@pytest.mark.parametrize(
    "command",
    ["solve", "sweep", "path"],
)
def test_sigint_ends_with_one_line_and_no_partial_output(tmp_path, large_map, command):
    arguments = {
        "solve": ["solve", str(large_map), "--beta", "100", "--json", "tree.json", "--png", "tree.png"],
        "sweep": ["sweep", str(large_map), "--betas", "1:1e4:30", "--out", "report"],
        "path": ["path", str(large_map), "--json", "path.json"],
    }[command]
    finished = _interrupted(arguments, tmp_path, resident=600 << 20)
    lines = [line for line in finished.stderr.splitlines() if line.strip()]
    assert finished.returncode == 130, (finished.returncode, "the command ended before the signal? make the map larger")
    assert len(lines) == 1 and lines[0].startswith("ibtree:"), finished.stderr[-3000:]
    assert finished.stderr.count("\n") <= 1 and "Traceback" not in finished.stderr
    left = sorted(p.name for p in tmp_path.rglob("*") if p.is_file())
    assert left == [], left


#: A child that runs ``ibtree solve`` through the console entry point (``ibtree.cli.main``)
#: and, from the moment ``main`` sets its SIGINT handler, sends itself SIGINT after a delay
#: from a timer thread; just before, it prints whether the commands' imports were still under
#: way (``ibtree.cli.group`` not yet complete).
EARLY_SIGINT = r"""
import os, signal, sys, threading
signal.signal(signal.SIGINT, signal.default_int_handler)  # as a terminal starts it (see IBTREE)
delay = float(sys.argv[1])
real = signal.signal
def interrupt():
    group = sys.modules.get("ibtree.cli.group")
    os.write(1, b"importing\n" if getattr(group, "run", None) is None else b"imported\n")
    os.kill(os.getpid(), signal.SIGINT)
def spy(signum, handler):
    previous = real(signum, handler)
    if signum == signal.SIGINT and not hasattr(spy, "armed"):
        spy.armed = True
        threading.Timer(delay, interrupt).start()
    return previous
signal.signal = spy
from ibtree.cli import main
main(sys.argv[2:])
"""


def test_sigint_during_the_imports_ends_with_one_line_and_exit_130(tmp_path):
    """Ctrl-C while the command line is still importing click, numpy and the commands: no
    traceback, one line, exit status 130, no output file (a delay sweep from the handler's
    installation; at least the first lands during the imports)."""
    source = tmp_path / "map.npy"
    np.save(source, np.zeros((64, 64)))
    phases = []
    for delay in (0.0, 0.003, 0.01, 0.03):
        out = tmp_path / f"tree{delay}.json"
        arguments = ["solve", str(source), "--beta", "10", "--json", str(out)]
        child = subprocess.run(
            [sys.executable, "-c", EARLY_SIGINT, str(delay), *arguments], capture_output=True, text=True, timeout=120
        )
        assert child.returncode == 130, (delay, child.returncode, child.stderr[-2000:])
        assert "Traceback" not in child.stderr
        assert child.stderr == "ibtree: error: interrupted; nothing was written\n", child.stderr[-2000:]
        phases.append(child.stdout)
        assert child.stdout in ("importing\n", "imported\n")
        assert not out.exists()
    assert phases[0] == "importing\n", phases
    assert sorted(p.name for p in tmp_path.iterdir()) == ["map.npy"]


def test_the_process_command_line_freezes_what_it_keeps_and_an_argv_call_does_not(monkeypatch, capsys):
    """``main()`` as the process's command line (no argv) ends with everything frozen and
    asks Numba's import to freeze; ``main(argv)`` (a caller's process) freezes nothing."""
    import gc

    from ibtree.cli import main
    from ibtree.core.jit import freeze_numba_on_import

    assert gc.get_freeze_count() == 0
    try:
        with pytest.raises(SystemExit) as done:
            main(["--version"])
        assert done.value.code == 0 and gc.get_freeze_count() == 0
        monkeypatch.setattr(sys, "argv", ["ibtree", "--version"])
        with pytest.raises(SystemExit) as done:
            main()
        assert done.value.code == 0 and gc.get_freeze_count() > 0
        assert "ibtree" in capsys.readouterr().out
    finally:
        gc.unfreeze()
        freeze_numba_on_import(False)
