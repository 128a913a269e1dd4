"""Pictures of an abstraction: the unknown colour is no occupancy shade and no class mix
(``ibtree/export/image.py``)."""

from __future__ import annotations

import numpy as np

from ibtree.export.image import UNKNOWN_RGB


def test_the_unknown_colour_is_no_occupancy_shade_and_no_class_mix():
    from ibtree.export.image import leaf_colours

    shades = leaf_colours(np.column_stack([1 - np.linspace(0, 1, 1001), np.linspace(0, 1, 1001)]))
    assert not (shades == UNKNOWN_RGB[0]).all(axis=1).any()
    rng = np.random.default_rng(0)
    for k in (3, 5, 11):
        mixes = leaf_colours(rng.dirichlet(np.ones(k), size=20_000))
        assert not (mixes == UNKNOWN_RGB[0]).all(axis=1).any()
    assert (leaf_colours(np.full((1, 2), np.nan)) == UNKNOWN_RGB[0]).all()
