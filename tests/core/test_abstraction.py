"""The Abstraction result: fields, encoder, rendering."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

import ibtree
from ibtree.export.image import render_indexed


@pytest.fixture
def tree():
    occupancy = np.zeros((6, 5))
    occupancy[0, 0] = 1.0
    occupancy[4:, 3:] = 0.5
    return ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), float("inf"))


def test_leaves_are_sorted_rows_of_level_and_index(tree):
    rows = tree.leaves.tolist()
    assert rows == sorted(rows)
    assert tree.leaves.shape[1] == 3 and tree.leaves.dtype == np.int64
    assert tree.interior[0].tolist() == [0, 0, 0]


def test_leaf_distributions_are_hand_checkable(tree):
    # The 1x1 leaf at (0, 0) is the occupied cell; p(t) = 1/30.
    j = tree.leaves.tolist().index([3, 0, 0])
    assert tree.p_t[j] == pytest.approx(1 / 30)
    np.testing.assert_allclose(tree.p_y_given_t[j], [0.0, 1.0])
    np.testing.assert_allclose(tree.p_y_given_t.sum(axis=1), 1.0)
    assert tree.p_t.sum() == pytest.approx(1.0)


def test_zero_mass_leaves_have_nan_conditionals():
    prior = np.ones((4, 4))
    prior[:, 2:] = 0.0
    occupancy = np.zeros((4, 4))
    occupancy[0, 0] = 1
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy, prior=prior), 100)
    empty = tree.p_t == 0
    assert empty.any()
    assert np.isnan(tree.p_y_given_t[empty]).all()
    assert not np.isnan(tree.p_y_given_t[~empty]).any()


def test_abstraction_is_frozen_and_read_only(tree):
    with pytest.raises(dataclasses.FrozenInstanceError):
        tree.beta = 3.0
    with pytest.raises(ValueError):
        tree.leaves[0, 0] = 5
    with pytest.raises(ValueError):
        tree.encoder[0, 0] = 5


def test_encoder_is_consistent_with_cell_values(tree):
    values = tree.cell_values()
    assert values.shape == (6, 5, 2)
    assert values[0, 0, 1] == 1.0
    np.testing.assert_allclose(values[5, 4], [0.5, 0.5])
    # Independently of the encoder: each leaf (k, i, j) covers the cells
    # [i s, (i + 1) s) x [j s, (j + 1) s), s = 2**(depth - k), cropped to the 6 x 5 grid; its
    # p(y|t) is the mean over those cells of the occupancy (uniform prior).
    occupancy = np.zeros((6, 5))
    occupancy[0, 0] = 1.0
    occupancy[4:, 3:] = 0.5
    seen = np.zeros((6, 5), dtype=int)
    for number, (level, i, j) in enumerate(tree.leaves.tolist()):
        size = 1 << (tree.depth - level)
        box = (slice(i * size, min((i + 1) * size, 6)), slice(j * size, min((j + 1) * size, 5)))
        assert (tree.encoder[box] == number).all()
        mean = occupancy[box].mean()
        np.testing.assert_allclose(values[box].reshape(-1, 2), np.tile([1 - mean, mean], (seen[box].size, 1)))
        seen[box] += 1
    assert (seen == 1).all()


def test_metrics_dict_has_the_issue_keys(tree):
    assert set(tree.metrics) == {"I_TX", "I_TY", "I_XY", "H_X", "lagrangian", "n_leaves", "n_cells"}
    assert tree.metrics["n_cells"] == 30
    # Values by hand: a uniform prior over 30 cells, and at beta = inf the tree keeps all of
    # I(X;Y) (cells of equal p(y|x) merged), so L = I(T;Y) = I(X;Y).
    from scipy.stats import entropy

    occupancy = np.zeros((6, 5))
    occupancy[0, 0] = 1.0
    occupancy[4:, 3:] = 0.5
    occupancy = occupancy.reshape(-1)
    p_y = np.array([1 - occupancy.mean(), occupancy.mean()])
    i_xy = entropy(p_y, base=2) - np.mean([entropy([1 - v, v], base=2) for v in occupancy])
    assert tree.metrics["H_X"] == pytest.approx(np.log2(30), abs=1e-12)
    assert tree.metrics["I_XY"] == pytest.approx(i_xy, abs=1e-12)
    assert tree.metrics["I_TY"] == pytest.approx(i_xy, abs=1e-12)
    assert tree.metrics["lagrangian"] == tree.metrics["I_TY"]
    assert tree.metrics["n_leaves"] == tree.leaves.shape[0]
    assert {k: tree.metrics[k] for k in ("I_TX", "I_TY", "I_XY", "H_X")} == {
        "I_TX": tree.I_TX,
        "I_TY": tree.I_TY,
        "I_XY": tree.I_XY,
        "H_X": tree.H_X,
    }


def test_render_image_colours_and_borders():
    occupancy = np.zeros((4, 4))
    occupancy[:2, :2] = 1.0
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), float("inf"))
    plain = ibtree.render_image(tree, scale=3, borders=False)
    assert plain.shape == (12, 12, 3) and plain.dtype == np.uint8
    assert tuple(plain[0, 0]) == (200, 0, 0) and tuple(plain[11, 11]) == (255, 255, 255)
    framed = ibtree.render_image(tree, scale=3)
    # Borders run between leaves: the pixel row just above the middle is dark grey.
    assert tuple(framed[5, 0]) == (64, 64, 64) and tuple(framed[0, 0]) == (200, 0, 0)


def test_render_image_one_and_three_dimensions_and_classes():
    line = ibtree.q_tree_search(ibtree.Problem.from_occupancy([0.0, 1.0, 1.0]), 10)
    assert ibtree.render_image(line, borders=False).shape == (1, 3, 3)
    cube = np.zeros((4, 4, 4))
    cube[..., 3] = 1.0
    volume = ibtree.q_tree_search(ibtree.Problem.from_occupancy(cube), float("inf"))
    assert tuple(ibtree.render_image(volume, slice_index=3, borders=False)[0, 0]) == (200, 0, 0)
    assert tuple(ibtree.render_image(volume, slice_index=0, borders=False)[0, 0]) == (255, 255, 255)
    with pytest.raises(ValueError, match="slice_index"):
        ibtree.render_image(volume, slice_index=9)
    classes = ibtree.q_tree_search(ibtree.Problem.from_conditional(np.eye(3)[[0, 1, 2, 2]]), 10)
    assert len({tuple(c) for c in ibtree.render_image(classes, borders=False)[0]}) == 3


def test_child_offsets_order():
    from ibtree.core.abstraction import child_offsets

    assert child_offsets(1).tolist() == [[0], [1]]
    assert child_offsets(3).shape == (8, 3)
    # Row-major (C) order of the 2 x ... x 2 block: the order of itertools.product.
    for ndim in (1, 2, 3):
        assert child_offsets(ndim).tolist() == [list(o) for o in itertools.product((0, 1), repeat=ndim)]


def test_render_indexed_matches_the_rgb_colours_computed_by_hand():
    # p(y=1|t) = k / 8 on eight 1-cell leaves. The colour mixes white and (200, 0, 0):
    # (255 - 55 p, 255 (1 - p), 255 (1 - p)), with p rounded to the nearest step of 1/252.
    occupancy = np.arange(8) / 8
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), float("inf"))
    indices, palette = render_indexed(tree, borders=False)
    assert indices.dtype == np.uint8 and indices.shape == (1, 8)
    stepped = np.rint(occupancy * 252) / 252
    expected = np.rint(np.column_stack([255 - 55 * stepped, 255 * (1 - stepped), 255 * (1 - stepped)]))
    np.testing.assert_array_equal(palette[indices][0], expected.astype(np.uint8))
    np.testing.assert_array_equal(ibtree.render_image(tree, borders=False), palette[indices])


def test_binary_maps_always_fit_a_palette_and_many_classes_fall_back():
    rng = np.random.default_rng(0)
    binary = ibtree.q_tree_search(ibtree.Problem.from_occupancy(rng.random((64, 64))), float("inf"))
    indices, palette = render_indexed(binary)
    assert binary.n_leaves == 4096 and palette.shape[0] <= 256 and indices.dtype == np.uint8
    classes = ibtree.q_tree_search(
        ibtree.Problem.from_conditional(rng.dirichlet(np.ones(5), size=(32, 32))), float("inf")
    )
    indices, palette = render_indexed(classes)
    assert palette.shape[0] > 256 and indices.dtype == np.int32
    # Either way the border colour is the palette's last entry.
    assert tuple(palette[-1]) == (64, 64, 64)


def test_display_values_are_computed_on_first_read_and_survive_pickling():
    import pickle

    from ibtree.core.deferred import Deferred, stored

    # A known cell of weight 0 in a leaf without mass: its display value is the plain mean
    # of the known cells' p(y=1|x), computed here by hand.
    occupancy = np.array([[0.2, 0.6, 0.0, 1.0], [0.4, 0.8, 1.0, 0.0]])
    prior = np.array([[0.0, 0.0, 1.0, 1.0], [0.0, 0.0, 1.0, 1.0]])
    known = np.array([[True, True, True, True], [False, True, True, True]])
    problem = ibtree.Problem.from_occupancy(occupancy, prior=prior, known=known)
    tree = ibtree.q_tree_search(problem, math.inf)
    assert isinstance(stored(tree, "p_y_given_t_display"), Deferred)
    copy = pickle.loads(pickle.dumps(tree))
    massless = np.flatnonzero(tree.p_t == 0)
    assert massless.size == 1 and np.isnan(tree.p_y_given_t[massless[0]]).all()
    assert copy.p_y_given_t_display[massless[0], 1] == pytest.approx((0.2 + 0.6 + 0.8) / 3, rel=1e-15)
    np.testing.assert_array_equal(copy.p_y_given_t_display, tree.p_y_given_t_display)
    np.testing.assert_array_equal(copy.leaves, tree.leaves)


def test_reprs_summarise_instead_of_dumping_arrays():
    occupancy = np.random.default_rng(0).random((40, 30))
    problem = ibtree.Problem.from_occupancy(occupancy, known=occupancy > 0.1)
    levels = ibtree.compute_levels(problem)
    path = ibtree.beta_path(levels)
    tree = path.at(100.0)
    texts = [repr(x) for x in (problem, levels, path, path.breakpoints, tree)]
    for text in texts:
        assert "array(" not in text and "\n" not in text and len(text) < 300, text
    assert texts[0].startswith("Problem(shape=(40, 30), depth=6, K=2")
    assert f"known={int((occupancy > 0.1).sum())}" in texts[0]
    assert texts[1].startswith("Levels(shape=(40, 30), depth=6")
    assert texts[2].startswith("BetaPath(shape=(40, 30), depth=6, algorithm='qtree'")
    assert f"leaves={tree.n_leaves}" in texts[4] and f"unknown_cells={int((occupancy <= 0.1).sum())}" in texts[4]
