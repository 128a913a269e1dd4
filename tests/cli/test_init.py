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

IBTREE = [sys.executable, "-m", "ibtree"]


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
