"""LiveAbstraction: after every update, the tree of a fresh Q-tree search on the current map."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ibtree
from handmade import assert_fresh
from ibtree import InputError, Problem
from ibtree.live import LiveAbstraction


def rows(array) -> set:
    return {tuple(r) for r in np.asarray(array).tolist()}


def random_case(rng, ndim: int, classes: int):
    sides = {1: 70, 2: 40, 3: 12}[ndim]
    shape = tuple(int(s) for s in rng.integers(1, sides, size=ndim))
    if classes == 2:
        values = rng.random(shape)
        if rng.random() < 0.5:
            values = np.round(values)  # homogeneous blocks: exact zeros of a and b
    else:
        values = rng.dirichlet(np.ones(classes), size=shape)
    prior = None
    if rng.random() < 0.6:
        prior = rng.random(shape) * (rng.random(shape) < 0.8)
        if prior.sum() == 0:
            prior = None
    known = rng.random(shape) < 0.9
    return shape, values, prior, known


def random_patch(rng, shape, classes: int):
    size = tuple(int(rng.integers(1, s + 1)) for s in shape)
    corner = tuple(int(rng.integers(0, s - z + 1)) for s, z in zip(shape, size, strict=True))
    if classes == 2:
        values = rng.random(size)
        if rng.random() < 0.5:
            values = np.round(values)
    else:
        values = rng.dirichlet(np.ones(classes), size=size)
    known = rng.random(size) < 0.8 if rng.random() < 0.5 else None
    prior = rng.random(size) * 3 * (rng.random(size) < 0.8) if rng.random() < 0.5 else None
    return corner, values, known, prior


@pytest.mark.parametrize("ndim, classes", [(1, 2), (2, 2), (3, 2), (2, 3), (3, 4)])
def test_every_update_gives_the_fresh_tree_and_says_what_changed(ndim, classes):
    rng = np.random.default_rng(100 * ndim + classes)
    for _ in range(12):
        shape, values, prior, known = random_case(rng, ndim, classes)
        beta = float(rng.choice([0.5, 3.0, 10.0, 100.0, math.inf]))
        if classes == 2:
            live = LiveAbstraction(Problem.from_occupancy(values, prior, known=known), beta=beta)
        else:
            live = LiveAbstraction(Problem.from_conditional(values, prior, known=known), beta=beta)
        before = assert_fresh(live)
        for _ in range(10):
            corner, patch, patch_known, patch_prior = random_patch(rng, shape, classes)
            try:
                changes = live.update(corner, patch, known=patch_known, prior=patch_prior)
            except InputError:  # the patch took away all the weight: refused, state kept
                assert_fresh(live)
                continue
            after = assert_fresh(live)
            assert rows(changes.removed) == rows(before.leaves) - rows(after.leaves)
            assert rows(changes.added) == rows(after.leaves) - rows(before.leaves)
            lower, upper = after.leaf_boxes()
            start = np.array(corner)
            stop = start + np.array(patch.shape[:ndim])
            holds = ((lower < stop) & (upper > start)).all(axis=1)
            assert rows(changes.refreshed) == rows(after.leaves[holds]) - rows(changes.added)
            before = after


@pytest.mark.parametrize("engine", ["auto", "numpy"])
@pytest.mark.parametrize("ndim", [1, 2, 3])
def test_an_update_by_its_changed_cells_gives_the_fresh_tree_and_the_leaves_to_draw(ndim, engine):
    # Plain-Python kernels (small maps); patches of which a few cells change.
    rng = np.random.default_rng(40 + ndim)
    for _ in range(5):
        shape, values, _, known = random_case(rng, ndim, 2)
        prior = known.astype(float) if rng.random() < 0.7 else None
        beta = float(rng.choice([3.0, 30.0]))
        live = LiveAbstraction.from_occupancy(values, prior, known=known, beta=beta, engine=engine)
        before = assert_fresh(live)
        for _ in range(8):
            corner, patch, _, _ = random_patch(rng, shape, 2)
            box = tuple(slice(c, c + s) for c, s in zip(corner, patch.shape, strict=True))
            new_values, new_known = values.copy(), known.copy()
            new_values[box] = np.where(rng.random(patch.shape) < 0.2, patch, values[box])
            new_known[box] = np.where(rng.random(patch.shape) < 0.2, ~known[box], known[box])
            if prior is not None and not new_known.any():
                continue  # no weight left anywhere
            cells = np.flatnonzero((new_values != values) | (new_known != known))
            if not cells.size:
                continue
            index = np.unravel_index(cells, shape)
            weights = None if prior is None else new_known[index].astype(float)
            removed, drawn, mass = live.update_changed(cells, new_values[index], new_known[index], weights)
            values, known = new_values, new_known
            after = assert_fresh(live)
            assert rows(removed) == rows(before.leaves) - rows(after.leaves)
            lower, upper = after.leaf_boxes()
            points = np.array(index).T
            holds = ((lower[:, None] <= points[None]) & (upper[:, None] > points[None])).all(axis=2).any(axis=1)
            needed = (rows(after.leaves) - rows(before.leaves)) | rows(after.leaves[holds])
            if engine == "auto":
                assert rows(drawn) == needed
            else:  # the leaves over the changed cells' box
                assert needed <= rows(drawn) <= rows(after.leaves)
            # Their p(t, y), against the fresh tree's p(t) p(y|t), leaf by leaf.
            order = {tuple(row): n for n, row in enumerate(after.leaves.tolist())}
            chosen = [order[tuple(row)] for row in drawn.tolist()]
            want = after.p_t[chosen, None] * np.nan_to_num(after.p_y_given_t[chosen])  # NaN: no mass
            np.testing.assert_allclose(mass, want, rtol=1e-12, atol=1e-15)
            before = after


def test_a_block_that_fills_in_splits_the_root_as_the_search_does():
    # The 4 x 4 map of q_tree_search's example, built up from an empty map.
    live = LiveAbstraction(Problem.from_occupancy(np.zeros((4, 4))), beta=10)
    assert live.leaves.tolist() == [[0, 0, 0]]
    changes = live.update((2, 2), np.ones((2, 2)))
    assert changes.removed.tolist() == [[0, 0, 0]]
    assert changes.added.tolist() == [[1, 0, 0], [1, 0, 1], [1, 1, 0], [1, 1, 1]]
    assert changes.refreshed.size == 0
    tree = live.abstraction
    assert (round(tree.I_TY, 6), round(tree.I_TX, 6), round(tree.lagrangian, 6)) == (0.811278, 2.0, 0.611278)
    # Clearing it again merges everything back into the root.
    changes = live.update((2, 2), np.zeros((2, 2)))
    assert changes.added.tolist() == [[0, 0, 0]]
    assert len(changes.removed) == 4


def test_weights_that_grow_many_fold_keep_the_tree_exact():
    rng = np.random.default_rng(5)
    occupancy = np.round(rng.random((37, 29)))
    known = np.zeros(occupancy.shape, dtype=bool)
    known[:5] = True
    live = LiveAbstraction.from_occupancy(occupancy, known.astype(float), known=known, beta=40)
    for row in range(5, 37, 2):
        live.update((row, 0), occupancy[row : row + 2], known=np.ones((2, 29), bool), prior=np.ones((2, 29)))
        assert_fresh(live)
    assert live.prior_total == 37 * 29
    assert live.rebuilds >= 2  # 5 rows to 37: the stored sums were rescaled on the way


def test_set_beta_gives_the_fresh_tree_for_the_new_beta():
    rng = np.random.default_rng(2)
    occupancy = rng.random((23, 31))
    live = LiveAbstraction(Problem.from_occupancy(occupancy), beta=3)
    before = assert_fresh(live)
    for beta in (30.0, 0.7, math.inf, 12.0):
        changes = live.set_beta(beta)
        assert live.beta == beta
        after = assert_fresh(live)
        assert rows(changes.removed) == rows(before.leaves) - rows(after.leaves)
        assert rows(changes.added) == rows(after.leaves) - rows(before.leaves)
        live.update((4, 5), rng.random((3, 3)))
        before = assert_fresh(live)


def assert_critical_betas(live: LiveAbstraction) -> None:
    """The kept critical betas against :func:`ibtree.beta_path` (a heap pass over the
    groups) of the live tree's own levels (the same ``a`` and ``b``: to rounding), and of a
    fresh problem (whose ``a``, ``b`` differ from the kept ones by rounding relative to the
    terms they cancel from, so a node of small ``a`` gets a looser match)."""
    kept = live.critical_betas
    for path, rtol in ((ibtree.beta_path(live.levels), 1e-12), (ibtree.beta_path(live.problem), 1e-6)):
        assert len(kept) == len(path.beta_star)
        for mine, theirs in zip(kept, path.beta_star, strict=True):
            assert mine.shape == theirs.shape
            assert (np.isinf(mine) == np.isinf(theirs)).all()
            finite = np.isfinite(theirs)
            np.testing.assert_allclose(mine[finite], theirs[finite], rtol=rtol, atol=0)


@pytest.mark.parametrize("ndim, classes", [(1, 2), (2, 2), (3, 2), (2, 3)])
def test_set_beta_after_updates_moves_by_the_kept_critical_betas(ndim, classes):
    rng = np.random.default_rng(7 * ndim + classes)
    for _ in range(3):
        shape, values, prior, known = random_case(rng, ndim, classes)
        if classes == 2:
            live = LiveAbstraction(Problem.from_occupancy(values, prior, known=known), beta=5.0)
        else:
            live = LiveAbstraction(Problem.from_conditional(values, prior, known=known), beta=5.0)
        for step in range(6):
            for _ in range(int(rng.integers(1, 4))):
                corner, patch, patch_known, patch_prior = random_patch(rng, shape, classes)
                try:
                    live.update(corner, patch, known=patch_known, prior=patch_prior)
                except InputError:
                    pass
            if step % 2 == 0:
                assert_critical_betas(live)
            before = live.leaves
            beta = float(np.exp(rng.uniform(-2, 7))) if step < 5 else math.inf
            changes = live.set_beta(beta)
            after = assert_fresh(live)
            assert rows(changes.removed) == rows(before) - rows(after.leaves)
            assert rows(changes.added) == rows(after.leaves) - rows(before)


def test_beta_and_max_leaves_are_exclusive():
    problem = Problem.from_occupancy(np.zeros((2, 2)))
    with pytest.raises(InputError, match="exactly one"):
        LiveAbstraction(problem)
    with pytest.raises(InputError, match="exactly one"):
        LiveAbstraction(problem, beta=1, max_leaves=3)


def test_the_api_exports_the_live_abstraction():
    assert ibtree.LiveAbstraction is LiveAbstraction
