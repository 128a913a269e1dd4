"""The beta a live tree of at most K leaves is kept at (``ibtree/live/budget.py``): the tree of the
beta-path at that size."""

from __future__ import annotations

import numpy as np

from ibtree import Problem, beta_path
from ibtree.live import LiveAbstraction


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
