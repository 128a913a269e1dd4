"""``python -m ibtree`` (``ibtree/__main__.py``) runs the command line, with its exit statuses."""

from __future__ import annotations

import subprocess
import sys

import numpy as np


def test_python_dash_m_ibtree_runs_the_cli(tmp_path):
    path = tmp_path / "map.npy"
    np.save(path, np.random.default_rng(0).random((30, 21)) ** 3)
    done = subprocess.run(
        [sys.executable, "-m", "ibtree", "solve", str(path), "--beta", "5"], capture_output=True, text=True, check=False
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("grid 30x21")
    done = subprocess.run(
        [sys.executable, "-m", "ibtree", "solve", str(path), "--beta", "-1"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 2 and done.stderr.startswith("ibtree: error: --beta")
