"""LiveAbstraction: after every update, the tree of a fresh Q-tree search on the current map."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ibtree
from ibtree import InputError, Problem, beta_path, q_tree_search
from ibtree.live import LiveAbstraction

MEASURES = ("I_TY", "I_TX", "I_XY", "H_X", "lagrangian")


def assert_fresh(live: LiveAbstraction):
    """The live tree equals a fresh Q-tree search of ``live.problem``; returns the fresh tree."""
    fresh = q_tree_search(live.problem, live.beta)
    mine = live.abstraction
    assert mine.leaves.shape == fresh.leaves.shape
    assert (mine.leaves == fresh.leaves).all()
    assert (live.leaves == fresh.leaves).all()
    for name in MEASURES:
        want, got = getattr(fresh, name), getattr(mine, name)
        assert got == want or abs(got - want) <= 1e-12 * abs(want), name
    np.testing.assert_allclose(mine.p_t, fresh.p_t, rtol=1e-12, atol=0)
    np.testing.assert_allclose(mine.p_y_given_t, fresh.p_y_given_t, rtol=1e-12, atol=1e-300)
    assert (mine.known == fresh.known).all()
    return fresh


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


def test_leaf_display_is_the_fresh_search_bit_for_bit_under_integer_weights():
    rng = np.random.default_rng(8)
    for trial in range(25):
        shape = tuple(int(s) for s in rng.integers(1, 30, size=int(rng.integers(1, 4))))
        occupancy = np.round(rng.random(shape) * 100) / 100
        known = rng.random(shape) < 0.7
        known.reshape(-1)[0] = True
        prior = known.astype(float) * (rng.random(shape) < 0.8 if trial % 4 == 0 else 1.0)
        if prior.sum() == 0:
            continue
        live = LiveAbstraction.from_occupancy(occupancy, prior, known=known, beta=float(rng.choice([5, 50, math.inf])))
        for _ in range(5):
            size = tuple(int(rng.integers(1, s + 1)) for s in shape)
            corner = tuple(int(rng.integers(0, s - z + 1)) for s, z in zip(shape, size, strict=True))
            patch_known = rng.random(size) < 0.8
            try:
                live.update(
                    corner, np.round(rng.random(size) * 100) / 100, known=patch_known, prior=patch_known.astype(float)
                )
            except InputError:
                continue
            fresh = q_tree_search(live.problem, live.beta)
            mine = live.leaf_display(fresh.leaves)
            want = fresh.p_y_given_t_display
            assert ((mine == want) | (np.isnan(mine) & np.isnan(want))).all()


@pytest.mark.parametrize(
    "corner, patch, message",
    [
        ((3, 0), np.zeros((2, 2)), "outside the grid"),
        ((0, -1), np.zeros((2, 2)), "outside the grid"),
        ((0, 0), np.zeros(2), "2 dimensions"),
        ((0, 0), np.full((1, 1), 1.5), "not a probability"),
        ((0, 0), np.array([[0.5, np.nan]]), "not a probability"),
        ((0, 0), np.array([[-0.1]]), "not a probability"),
        ((0,), np.zeros((1, 1)), "2 integers"),
    ],
)
def test_a_bad_patch_is_refused_and_changes_nothing(corner, patch, message):
    occupancy = np.array([[0.0, 0.2, 0.9], [0.1, 0.0, 1.0], [0.7, 0.7, 0.0], [0.0, 0.5, 0.5]])
    live = LiveAbstraction(Problem.from_occupancy(occupancy), beta=30)
    before = live.abstraction
    with pytest.raises(InputError, match=message):
        live.update(corner, patch)
    assert (live.abstraction.leaves == before.leaves).all()
    assert (live.problem.occupancy == occupancy).all()
    assert_fresh(live)


def test_a_patch_taking_away_all_weight_is_refused():
    live = LiveAbstraction.from_occupancy(np.zeros((2, 2)), np.array([[1.0, 0.0], [0.0, 0.0]]), beta=5)
    with pytest.raises(InputError, match="weight"):
        live.update((0, 0), np.zeros((1, 1)), prior=np.zeros((1, 1)))
    assert live.prior_total == 1.0
    assert_fresh(live)


def test_a_bad_known_patch_or_prior_is_refused():
    live = LiveAbstraction(Problem.from_occupancy(np.zeros((4, 4))), beta=5)
    with pytest.raises(InputError, match="known"):
        live.update((0, 0), np.zeros((2, 2)), known=np.ones((2, 2)))
    with pytest.raises(InputError, match="prior"):
        live.update((0, 0), np.zeros((2, 2)), prior=-np.ones((2, 2)))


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


def test_max_leaves_picks_the_tree_of_the_beta_path():
    rng = np.random.default_rng(4)
    for budget in (1, 5, 40, 10_000):
        occupancy = rng.random((19, 26))
        live = LiveAbstraction(Problem.from_occupancy(occupancy), max_leaves=budget)
        want = beta_path(Problem.from_occupancy(occupancy)).with_max_leaves(budget)
        assert (live.leaves == want.leaves).all()
        assert live.abstraction.n_leaves <= budget
        live.update((0, 0), rng.random((4, 4)))
        live.set_max_leaves(budget)
        want = beta_path(live.problem).with_max_leaves(budget)
        assert (live.leaves == want.leaves).all()


def test_beta_and_max_leaves_are_exclusive():
    problem = Problem.from_occupancy(np.zeros((2, 2)))
    with pytest.raises(InputError, match="exactly one"):
        LiveAbstraction(problem)
    with pytest.raises(InputError, match="exactly one"):
        LiveAbstraction(problem, beta=1, max_leaves=3)


def test_the_api_exports_the_live_abstraction():
    assert ibtree.LiveAbstraction is LiveAbstraction
