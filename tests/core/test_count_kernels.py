"""The counting pass's kernels (``ibtree/core/count_kernels.py``): compiled and in parallel on maps
large enough to use them, the one pass over a bool map's cells split among threads, and plain
Python without Numba, all equal to the float pass or numpy's block sums."""

from __future__ import annotations

import decimal
import itertools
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
    with odd sides), and a 3-D one for binary and 256 levels. The 3-D label pass is checked
    as the plain Python that Numba compiles (``test_counting``, 1-3 D), which keeps the suite
    within its time on an empty Numba cache."""
    rng = np.random.default_rng(7)
    n = {"binary": 1, "levels": 255, "labels": 5}[kind]
    for shape in ((601, 515),) + (() if kind == "labels" else ((37, 41, 29),)):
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
    # Read-only, as a Problem's values are: the kernels' signature is then the one solving a
    # map compiles (tests/scale/test_constant.py does), not a second one to compile.
    grid.flags.writeable = False
    # Small pieces, so that the slabs of the Q pass (8 * parallel_from nodes) are split too.
    parallel = LevelCounts(grid, levels=1, threads=2, parallel_from=1 << 7)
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
    # Both widths (a word of four cells, or byte by byte with a stand-in for the words) call
    # the one specialisation a read-only map compiles, not a second one for a writable array.
    compiled = KERNELS.compiled()
    if compiled.with_numba:
        assert len(compiled.binary_bottom_2d_parallel.signatures) == 1


@pytest.mark.parametrize("kind", ["levels", "labels"])
def test_grey_and_label_passes_in_chunks(kind, plain_count_kernels):
    """The 2-D count pass of a label map and the fused kernels of the two levels above the
    cells of grey-level and label maps, split in chunks by their parallel drivers: numpy's
    block sums, and the serial kernels' ``Q`` and sums. Plain Python (the drivers' loops
    run one chunk after another): compiling the parallel drivers for a test would cost
    seconds of every fresh test run; the benchmark runs them compiled."""
    rng = np.random.default_rng(13)
    shape = (37, 43)
    top = 256 if kind == "levels" else 5
    coarse = rng.integers(0, top, size=(shape[0] // 3 + 1, shape[1] // 3 + 1))
    values = np.repeat(np.repeat(coarse, 3, 0), 3, 1)[: shape[0], : shape[1]].astype(np.uint8)
    options = {"levels": 255} if kind == "levels" else {"n_classes": 5}
    parallel = LevelCounts(values, threads=2, parallel_from=1 << 4, **options)
    serial = LevelCounts(values, threads=1, **options)
    classes = [values] if kind == "levels" else [values == y for y in range(5)]
    for level in range(parallel.depth):
        block = 1 << (parallel.depth - level)
        rows, cols = parallel.level_shape(level)
        for y, plane in enumerate(classes):
            padded = np.zeros((64, 64), dtype=np.int64)
            padded[: shape[0], : shape[1]] = plane
            expected = padded.reshape(64 // block, block, 64 // block, block).sum(axis=(1, 3))[:rows, :cols]
            np.testing.assert_array_equal(parallel.counts[level][y], expected)
    if kind == "labels":  # each 2 x 2 block's partition index, from numpy's block counts
        blocks = np.stack(
            [np.pad(plane, ((0, 1), (0, 1))).reshape(19, 2, 22, 2).sum(axis=(1, 3)) for plane in classes]
        ).astype(np.int64)
        np.testing.assert_array_equal(parallel.block_keys, 17 * blocks.sum(axis=0) + (blocks**2).sum(axis=0))
        np.testing.assert_array_equal(serial.block_keys, parallel.block_keys)
    for beta in (3.0, 100.0):
        mine, theirs = parallel.q_values(beta), serial.q_values(beta)
        for level in range(parallel.depth):
            np.testing.assert_array_equal(np.asarray(mine[level]), np.asarray(theirs[level]))
    assert parallel.sums() == pytest.approx(serial.sums(), rel=1e-13)


def exact_gain(child_s, child_n, levels):
    """``a(t)`` in bits from its definition (``sum_c E(c) - E(t)`` of the ``phi`` sums) in
    60-digit decimal arithmetic, with ``p`` in units of the node's mass (``a`` scales with
    it)."""
    with decimal.localcontext() as context:
        context.prec = 60
        unit = decimal.Decimal(1)

        def phi(v):
            return v * v.ln() if v else decimal.Decimal(0)

        def e_of(s, n):
            big = levels * n
            return phi(unit * s) + phi(unit * (big - s)) - phi(unit * big)

        total = sum(e_of(s, n) for s, n in zip(child_s, child_n)) - e_of(sum(child_s), sum(child_n))
        return float(total / decimal.Decimal(2).ln())


@pytest.mark.parametrize(
    "child_s, child_n, levels",
    [
        ([1000, 1000, 1000, 1001], [2000] * 4, 1),  # nearly homogeneous: a(t) ~ 1e-7 of p(t)
        ([5, 0, 3, 1], [8, 8, 8, 8], 1),
        ([0, 4, 4, 4], [4, 4, 4, 4], 1),
        ([7, 7], [9, 9], 1),  # homogeneous: exactly 0
        ([65280, 65279, 65280, 65280], [256] * 4, 255),  # grey levels, nearly all 255
        ([100000, 100001], [1 << 20, 1 << 20], 1),
        ([3, 0, 2], [4, 1, 2], 255),
    ],
)
def test_gain_without_cancellation_is_the_exact_gain(child_s, child_n, levels):
    """The sum of non-negative relative-entropy terms against the definition in 60-digit
    decimals: within 1e-14 relative where the ``phi`` sums leave residues far larger."""
    kernels = KERNELS.python
    s, n = np.array(child_s, dtype=np.int64), np.array(child_n, dtype=np.int64)
    mine = kernels.gain_without_cancellation(s, n, int(s.sum()), int(n.sum()), levels, 1.0)
    expected = exact_gain(child_s, child_n, levels)
    assert mine == pytest.approx(expected, rel=1e-14, abs=1e-40)  # 1e-40: the decimals' own rounding
    assert mine >= 0.0


@pytest.mark.parametrize("e", [-1.0, -0.5, -0.1000001, -0.0999, -1e-3, -1e-9, 0.0, 1e-9, 1e-3, 0.0999, 0.1, 3.0])
def test_relative_entropy_term_is_exact(e):
    """``(1 + e) log(1 + e) - e`` against 60-digit decimals, on both sides of the switch to
    the series."""
    with decimal.localcontext() as context:
        context.prec = 60
        r = 1 + decimal.Decimal(e)
        expected = float((r * r.ln() if r else 0) - r + 1)
    assert KERNELS.python.relative_entropy_term(e) == pytest.approx(expected, rel=1e-14, abs=0.0)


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


def test_block_tables_are_the_entropies_of_every_partition_of_four_cells():
    """``a``, ``b`` and ``Q`` of a node of at most four cells of a label map, by its
    partition index ``17 m + sum c^2``, against the entropies in bits (children the cells,
    so ``a = p(t) H(Y|t)`` and ``b = p(t) log2 m``); every count vector of up to four cells
    over four classes has an index of its own partition."""
    kernels = KERNELS.python
    total = 1000
    unit, neg_log_unit = 1.0 / total, math.log(total)
    tables = np.empty((85, 6))
    kernels.label_block_tables(unit, neg_log_unit, 1e-12, 0.5, tables)
    partitions = {}
    for counts in itertools.product(range(5), repeat=4):
        m = sum(counts)
        if m > 4:
            continue
        key = 17 * m + sum(c * c for c in counts)
        partitions.setdefault(key, set()).add(tuple(sorted(counts)))
        p = np.array([c / m for c in counts if c]) if m else np.ones(1)
        a = m * unit * float(-(p * np.log2(p)).sum())
        b = m * unit * math.log2(m) if m else 0.0
        assert tables[key, 2] == pytest.approx(a, rel=1e-12, abs=1e-15)
        assert tables[key, 3] == pytest.approx(b, rel=1e-12, abs=1e-15)
        assert tables[key, 4] == pytest.approx(max(a - b / 0.5, 0.0), rel=1e-12, abs=1e-15)
    assert all(len(sorts) == 1 for sorts in partitions.values())
