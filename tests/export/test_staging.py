"""All-or-nothing outputs: one writer per file, the usual permissions, and no partial file on a
full disk or a read-only folder under every writer (``ibtree/export/staging.py``)."""

from __future__ import annotations

import os
import shlex
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from datafiles import REPO_DATA
from ibtree.errors import InputError
from ibtree.export.staging import StagedOutputs


# -- staging -------------------------------------------------------------------------------
def test_staged_outputs_refuse_two_writers_for_one_file(tmp_path):
    with pytest.raises(InputError, match="same file"):
        with StagedOutputs() as staged:
            staged.write_json(tmp_path / "a.json", {})
            staged.write_json(tmp_path / "a.json", {})
    assert list(tmp_path.iterdir()) == []


def test_staged_outputs_get_the_usual_permissions(tmp_path):
    with StagedOutputs() as staged:
        staged.write_json(tmp_path / "a.json", {"x": 1})
    current = os.umask(0)
    os.umask(current)
    assert stat.S_IMODE((tmp_path / "a.json").stat().st_mode) == 0o666 & ~current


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


def test_an_interrupt_discards_every_staged_and_partial_output_but_not_a_commit(tmp_path):
    from ibtree.export.staging import committing, discard_open_outputs, forget_partial, track_partial

    partial = tmp_path / ".bag.partial"
    partial.mkdir()
    (partial / "data").write_text("half a bag")
    track_partial(partial)
    staged = StagedOutputs().__enter__()
    staged.path_for(tmp_path / "a.txt").write_text("hello")
    with committing():  # renaming finished outputs: left alone
        assert discard_open_outputs() is False
    assert len(list(tmp_path.iterdir())) == 2
    assert discard_open_outputs() is True
    assert list(tmp_path.iterdir()) == []
    staged.__exit__(None, None, None)
    forget_partial(partial)
    assert list(tmp_path.iterdir()) == []
