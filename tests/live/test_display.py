"""Display values of a live tree (``ibtree/live/display.py``): a leaf's p(y|t) is the fresh
search's, bit for bit."""

from __future__ import annotations

import math

import numpy as np

from ibtree import InputError, q_tree_search
from ibtree.live import LiveAbstraction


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
