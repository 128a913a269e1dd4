"""Fixtures shared by the core tests."""

import pytest

from ibtree.core.count_kernels import KERNELS


@pytest.fixture
def plain_count_kernels(monkeypatch):
    """The counting kernels as plain Python, whatever this worker compiled before.

    The plain functions are the code Numba compiles. Tests over many small maps of every
    dtype and dimension would otherwise compile a specialisation for each combination once
    anything in the process has compiled the set: a minute of compiling on an empty Numba
    cache. The compiled kernels are checked on maps that use them in ``test_count_kernels.py``
    and on the shared maps in ``test_counting.py``."""
    monkeypatch.setattr(KERNELS, "for_size", lambda count: KERNELS.python)
