"""The critical-beta kernels (plain Python, the code Numba compiles) on small maps: ``c(t)``
is where each node's ``Q`` turns positive, by a direct Q pass at betas either side of it;
a move of beta gives the statuses of a direct Q-tree search."""

from __future__ import annotations

import numpy as np
import pytest

from ibtree import Problem, compute_levels
from ibtree.core.levels import sum_children, upsample
from ibtree.live import critical_kernels

KERNELS = critical_kernels.KERNELS.python


def flat_layout(levels):
    """The kernels' layout of a problem's levels: flat ``a``, ``b``, shapes and offsets."""
    depth = levels.problem.depth
    ndim = levels.problem.ndim
    shapes = [levels.level_shape(k) for k in range(depth)] + [levels.problem.shape]
    shapes3 = np.array([tuple(s) + (1,) * (3 - ndim) for s in shapes], dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum([int(np.prod(s)) for s in shapes[:depth]])]).astype(np.int64)
    a = np.concatenate([x.reshape(-1) for x in levels.a]) if depth else np.zeros(0)
    b = np.concatenate([x.reshape(-1) for x in levels.b]) if depth else np.zeros(0)
    return a, b, shapes, shapes3, offsets


def q_levels(levels, beta):
    """``Q`` of every node at ``beta``, bottom-up by whole-level arrays (as the search has it)."""
    depth, ndim = levels.problem.depth, levels.problem.ndim
    out, below = [None] * depth, None
    for level in range(depth - 1, -1, -1):
        q = levels.a[level] - levels.b[level] / beta
        if below is not None:
            q = q + sum_children(below, ndim)
        out[level] = below = np.maximum(q, 0.0)
    return out


def case(seed):
    rng = np.random.default_rng(seed)
    ndim = [1, 2, 3][seed % 3]
    shape = tuple(int(s) for s in rng.integers(2, {1: 60, 2: 20, 3: 7}[ndim], size=ndim))
    values = rng.random(shape)
    if seed % 2:
        values = np.round(values, 1)  # ties and homogeneous blocks
    prior = rng.random(shape) * (rng.random(shape) < 0.85) + (rng.random(shape) < 0.05)
    return compute_levels(Problem.from_occupancy(values, prior))


@pytest.mark.parametrize("seed", range(6))
def test_each_critical_value_is_where_q_turns_positive(seed):
    levels = case(seed)
    a, b, shapes, shapes3, offsets = flat_layout(levels)
    crit = np.full(a.size, np.inf)
    stamp = np.zeros(a.size, dtype=np.int64)
    whole = (np.zeros((1, 3), dtype=np.int64), shapes3[-1][None].copy())
    KERNELS.critical_values(a, b, crit, stamp, 1, shapes3, offsets, *whole)
    values = np.unique(crit[np.isfinite(crit) & (crit > 0)])
    for value in values[:: max(values.size // 25, 1)]:
        for beta, positive in ((value * (1 - 1e-9), False), (value * (1 + 1e-9), True)):
            q = np.concatenate([x.reshape(-1) for x in q_levels(levels, beta)])
            at = crit == value
            assert ((q[at] > 0) == positive).all()
    # Never opened: Q stays 0 at any beta; opened at once (c = 0): Q > 0 at a tiny beta.
    q_big = np.concatenate([x.reshape(-1) for x in q_levels(levels, 1e12)])
    assert (q_big[np.isinf(crit)] == 0).all()
    q_small = np.concatenate([x.reshape(-1) for x in q_levels(levels, 1e-12)])
    assert (q_small[crit == 0] > 0).all()
    # Recomputed from any start (here: all 0, below every value), the same values.
    again = np.zeros(a.size)
    KERNELS.critical_values(a, b, again, np.zeros(a.size, dtype=np.int64), 1, shapes3, offsets, *whole)
    np.testing.assert_allclose(again, crit, rtol=1e-12, atol=0)


@pytest.mark.parametrize("seed", range(3))
def test_a_move_of_beta_gives_the_statuses_of_a_search(seed):
    levels = case(seed)
    a, b, shapes, shapes3, offsets = flat_layout(levels)
    crit = np.full(a.size, np.inf)
    whole = (np.zeros((1, 3), dtype=np.int64), shapes3[-1][None].copy())
    KERNELS.critical_values(a, b, crit, np.zeros(a.size, dtype=np.int64), 1, shapes3, offsets, *whole)
    interior = np.zeros(a.size, dtype=bool)
    depth = len(shapes) - 1
    # Random betas, and betas just either side of some critical values (where nodes open).
    finite = np.unique(crit[np.isfinite(crit) & (crit > 0)])
    near = finite[:: max(finite.size // 4, 1)]
    betas = np.concatenate(
        [np.exp(np.random.default_rng(seed).uniform(-2, 8, size=6)), near * (1 + 1e-9), near * (1 - 1e-9)]
    )
    for beta in np.random.default_rng(seed).permutation(betas):
        before = interior.copy()
        codes = KERNELS.move_beta(interior, crit, shapes3, offsets, float(beta))
        expected, parent = [], None
        for q in q_levels(levels, beta):
            here = q > 0
            if parent is not None:
                here &= upsample(parent, here.shape)
            expected.append(here.reshape(-1))
            parent = here
        assert (interior == (np.concatenate(expected) if depth else interior)).all()

        # The changes: leaves of the old tree not in the new, and the other way round.
        def leaves(mask):
            ids = set()
            for level in range(depth + 1):
                count = offsets[level + 1] - offsets[level] if level < depth else int(np.prod(shapes[-1]))
                for local in range(count):
                    node = offsets[level] + local
                    index = np.unravel_index(local, shapes3[level])
                    parent_in = (
                        level == 0
                        or mask[
                            offsets[level - 1] + np.ravel_multi_index(tuple(i >> 1 for i in index), shapes3[level - 1])
                        ]
                    )
                    if parent_in and not (level < depth and mask[node]):
                        ids.add(int(node))
            return ids

        old, new = leaves(before), leaves(interior)
        assert {int(c) // 3 for c in codes if c % 3 == 0} == old - new
        assert {int(c) // 3 for c in codes if c % 3 == 1} == new - old
