"""Running the ``ibtree`` command line in-process from the tests."""

from __future__ import annotations

import contextlib
import io

import pytest

from ibtree.cli import main


def run(argv, capsys):
    """Run ``ibtree ARGV``; returns ``(exit status, stdout, stderr)`` read from ``capsys``."""
    with pytest.raises(SystemExit) as exited:
        main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return exited.value.code, out, err


def run_cli(argv):
    """As :func:`run`, for fixtures without ``capsys`` (output captured here)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        with pytest.raises(SystemExit) as exited:
            main([str(a) for a in argv])
    return exited.value.code, out.getvalue(), err.getvalue()
