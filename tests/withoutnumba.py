"""Run a snippet in a fresh Python process where Numba cannot be imported."""

from __future__ import annotations

import subprocess
import sys


def run_without_numba(body: str) -> list[str]:
    """Run ``body`` (with ``sys``, ``json``, ``np`` and ``ibtree`` imported, and
    ``sys.modules["numba"] = None`` so that every kernel runs as plain Python) in a new
    interpreter; return the lines it printed."""
    script = "import sys, json; sys.modules['numba'] = None\nimport numpy as np, ibtree\n" + body
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    return result.stdout.splitlines()
