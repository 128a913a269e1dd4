"""Hostile surroundings: a full disk or a read-only folder under every writer, eight first
runs at once on an empty Numba cache, SIGINT in the middle of a long command.

The full disk is real: the command runs in a private mount namespace (``unshare -m``) whose
output folder is a tmpfs of a few KiB, so every write past it fails with ENOSPC as on a full
drive. Where namespaces or tmpfs mounts are not allowed the test is skipped, saying so.
"""

from __future__ import annotations

import hashlib
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from datafiles import REPO_DATA

IBTREE = [sys.executable, "-m", "ibtree"]
ROS_MAP = REPO_DATA / "ros" / "turtlebot3_world.yaml"


def _can_mount_tmpfs() -> str | None:
    if sys.platform != "linux" or shutil.which("unshare") is None:
        return "needs Linux and unshare"
    probe = subprocess.run(
        ["unshare", "-m", "sh", "-c", "mount -t tmpfs -o size=4k tmpfs /mnt && umount /mnt"],
        capture_output=True,
    )
    return (
        None if probe.returncode == 0 else f"cannot mount a tmpfs in a mount namespace: {probe.stderr.decode().strip()}"
    )


_NO_TMPFS = _can_mount_tmpfs()


def _on_full_disk(out_dir: Path, arguments: list[str], size: str = "8k") -> subprocess.CompletedProcess:
    """Run ibtree with ``out_dir`` a tmpfs of ``size`` (ENOSPC past it), in its own mount namespace."""
    out_dir.mkdir(parents=True, exist_ok=True)
    command = " ".join(shlex.quote(a) for a in IBTREE + arguments)
    folder = shlex.quote(str(out_dir))
    script = f"mount -t tmpfs -o size={size} tmpfs {folder} && cd {folder} && {command}; status=$?; ls -A; exit $status"
    return subprocess.run(["unshare", "-m", "sh", "-c", script], capture_output=True, text=True, timeout=600)


#: Every command that writes, with the outputs it writes (relative to the output folder).
WRITERS = {
    "solve_json": ["solve", str(ROS_MAP), "--beta", "50", "--json", "tree.json"],
    "solve_png": ["solve", str(ROS_MAP), "--beta", "50", "--png", "tree.png"],
    "solve_geojson": ["solve", str(ROS_MAP), "--beta", "50", "--geojson", "tree.geojson"],
    "solve_ros_map": ["solve", str(ROS_MAP), "--beta", "50", "--ros-map", "tree.yaml"],
    "solve_all": [
        "solve",
        str(ROS_MAP),
        "--beta",
        "50",
        "--json",
        "t.json",
        "--png",
        "t.png",
        "--geojson",
        "t.geojson",
    ],
    "path_json": ["path", str(ROS_MAP), "--json", "path.json"],
    "view_html": ["view", str(ROS_MAP), "--out", "view.html"],
    "plan_json": [
        "plan",
        "{free}",
        "--start",
        "1,1",
        "--goal",
        "60,50",
        "--beta",
        "50",
        "--json",
        "p.json",
        "--png",
        "p.png",
    ],
    "sweep_dir": ["sweep", str(ROS_MAP), "--betas", "1:100:4", "--render", "10", "--out", "report"],
}


@pytest.mark.skipif(_NO_TMPFS is not None, reason=str(_NO_TMPFS))
@pytest.mark.parametrize("name", sorted(WRITERS))
def test_full_disk_exit_2_and_no_partial_file(tmp_path, name):
    free = tmp_path / "free.npy"
    np.save(free, np.zeros((64, 64)))
    finished = _on_full_disk(tmp_path / "out", [a.replace("{free}", str(free)) for a in WRITERS[name]])
    # Progress bars (sweep) may come first; the error is one line, the last, and no traceback.
    lines = [line for line in finished.stderr.splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith("ibtree:")]
    assert finished.returncode == 2, (finished.returncode, finished.stderr[-2000:])
    assert len(errors) == 1 and lines[-1] == errors[0] and "Traceback" not in finished.stderr, finished.stderr[-2000:]
    assert "No space left on device" in errors[0], errors[0]
    left = [name for name in finished.stdout.split() if not name.startswith("grid")]
    # `ls -A` printed what stayed in the output folder: nothing, or an empty report folder.
    assert all(not entry.endswith((".json", ".png", ".geojson", ".yaml", ".pgm", ".html", ".csv")) for entry in left), (
        finished.stdout
    )


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
@pytest.mark.parametrize("name", ["solve_json", "path_json", "view_html", "sweep_dir"])
def test_read_only_folder_exit_2_and_no_partial_file(tmp_path, name):
    out = tmp_path / "out"
    out.mkdir()
    out.chmod(0o555)
    try:
        finished = subprocess.run(IBTREE + WRITERS[name], cwd=out, capture_output=True, text=True, timeout=600)
    finally:
        out.chmod(0o755)
    assert finished.returncode == 2 and finished.stderr.startswith("ibtree: error:"), finished.stderr
    assert list(out.iterdir()) == []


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
    [
        "solve",
        "sweep",
        pytest.param(
            "path",
            marks=pytest.mark.xfail(
                reason="SIGINT in the beta-path kernels has ended in SIGSEGV (exit -11): open", strict=False
            ),
        ),
    ],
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
