"""The counting pass's kernels (``ibtree/core/count_kernels.py``): compiled and in parallel on maps
large enough to use them, the one pass over a bool map's cells split among threads, and plain
Python without Numba, all equal to the float pass or numpy's block sums."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import ibtree
from handmade import assert_same_levels, discrete_problem, float_problem
from ibtree.core.count_kernels import KERNELS
from ibtree.core.counting import LevelCounts
from ibtree.core.levels import compute_levels
from ibtree.core.problem import Problem
from withoutnumba import run_without_numba


@pytest.fixture(scope="module", autouse=True)
def compiled_kernels():
    """The counting kernels compiled (as in any process that solves large maps); the plain
    Python ones are checked in a process without Numba below."""
    KERNELS.compiled()


@pytest.mark.parametrize("kind", ["binary", "levels", "labels"])
def test_counting_compiled_and_parallel_equal_float(kind):
    """Maps large enough for the compiled kernels and their parallel chunks (2-D fast paths
    with odd sides), and a 3-D one."""
    rng = np.random.default_rng(7)
    n = {"binary": 1, "levels": 255, "labels": 5}[kind]
    for shape in ((601, 515), (37, 41, 29)):
        coarse = rng.integers(0, 2 if kind == "binary" else n, size=(shape[0] // 3 + 1, shape[1] // 3 + 1))
        values = np.repeat(np.repeat(coarse, 3, 0), 3, 1)
        values = values[: shape[0], : shape[1]]
        if len(shape) == 3:
            values = np.repeat(values[..., None], shape[2], axis=2) ^ (rng.random(shape) < 0.05)
        values = values.astype(np.uint8) % max(n, 2) if kind != "levels" else values.astype(np.uint8)
        counted = compute_levels(discrete_problem(values, kind, n), counting=True)
        floated = compute_levels(float_problem(values, kind, n), counting=False)
        assert_same_levels(counted, floated)
        for beta in (10.0, math.inf):
            np.testing.assert_array_equal(
                ibtree.q_tree_search(counted, beta).leaves, ibtree.q_tree_search(floated, beta).leaves
            )


@pytest.mark.parametrize("shape", [(430, 516), (427, 515)])
def test_binary_bottom_pass_in_parallel(shape):
    """The one pass over the cells of a binary 2-D map (four cells a word when the width is
    a multiple of 4, else byte by byte), split among threads: the block sums of numpy's
    reshape-and-sum, and the serial pass's ``Q`` and sums."""
    rng = np.random.default_rng(11)
    coarse = rng.random((shape[0] // 5 + 1, shape[1] // 5 + 1)) < 0.4
    grid = np.repeat(np.repeat(coarse, 5, 0), 5, 1)[: shape[0], : shape[1]] ^ (rng.random(shape) < 0.01)
    parallel = LevelCounts(grid, levels=1, threads=2, parallel_from=1 << 10)
    serial = LevelCounts(grid, levels=1, threads=1)
    padded = np.zeros((1024, 1024), dtype=np.int64)
    padded[: shape[0], : shape[1]] = grid
    for level in range(parallel.depth):
        block = 1 << (parallel.depth - level)
        rows, cols = parallel.level_shape(level)
        expected = padded.reshape(1024 // block, block, 1024 // block, block).sum(axis=(1, 3))[:rows, :cols]
        np.testing.assert_array_equal(parallel.counts[level][0], expected)
        np.testing.assert_array_equal(serial.counts[level][0], expected)
    for beta in (3.0, 100.0):
        mine, theirs = parallel.q_values(beta), serial.q_values(beta)
        for level in range(parallel.depth - 2):
            np.testing.assert_array_equal(mine[level], theirs[level])
    assert parallel.sums() == pytest.approx(serial.sums(), rel=1e-13)


def test_counting_without_numba_equals_float_pass():
    """The plain-Python kernels (no Numba) give the compiled kernels' levels and trees."""
    body = """
from ibtree.core.levels import compute_levels
from ibtree.core.problem import Problem
rng = np.random.default_rng(3)
grid = rng.random((23, 18)) < 0.3
mask = rng.random((23, 18)) < 0.8
for prior in (None, mask * 1.0):
    counted = compute_levels(Problem.from_occupancy(grid, prior=prior), counting=True)
    tree = ibtree.q_tree_search(counted, 10.0)
    print(json.dumps([[a.tolist() for a in counted.a], tree.leaves.tolist(), tree.I_TY]))
"""
    lines = run_without_numba(body)
    rng = np.random.default_rng(3)
    grid = rng.random((23, 18)) < 0.3
    mask = rng.random((23, 18)) < 0.8
    for line, prior in zip(lines, (None, mask * 1.0), strict=True):
        a_levels, leaves, i_ty = json.loads(line)
        floated = compute_levels(Problem.from_occupancy(grid.astype(float), prior=prior), counting=False)
        tree = ibtree.q_tree_search(floated, 10.0)
        assert leaves == tree.leaves.tolist()
        assert i_ty == pytest.approx(tree.I_TY, rel=1e-12)
        for mine, theirs in zip(a_levels, floated.a, strict=True):
            np.testing.assert_allclose(mine, theirs, rtol=1e-12, atol=1e-15)
