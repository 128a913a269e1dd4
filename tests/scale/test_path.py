"""The chunked beta-path equals the in-memory one: the same curve at any chunk side.

Every comparison is against :func:`ibtree.beta_path` on the whole map held in memory (itself
checked against the direct searches and the brute-force oracle in tests/core/test_path.py).
Rounding differs between a chunk solved at its own scale and the whole map (about 1e-16
relative in ``a`` and ``b``, more in the critical value of a node whose gain is a cancellation),
so exact ties that the in-memory path joins may land a few 1e-12 apart: the curves are
compared between breakpoints, away from such bands, and every breakpoint of one must lie
next to a breakpoint of the other."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import ibtree
from handmade import BAND, chunk_probe_betas, in_memory, quantised
from ibtree.io.rasters import ArraySource
from ibtree.scale.path import NodeTableWriter, path_chunked, write_path_curve

#: Relative distance within which two breakpoints are the same one split by rounding.


#: Measures between breakpoints: the goal's tolerance.
NEAR = 1e-9


def steps(table, betas):
    """``(n_leaves, I_TX, I_TY)`` of the tree for each beta, read off a breakpoint table."""
    j = np.searchsorted(table.beta, betas, side="left") - 1
    inside = j >= 0
    k = np.maximum(j, 0)
    pick = lambda column, empty: np.where(inside, column[k] if len(table) else empty, empty)  # noqa: E731
    return pick(table.n_leaves, 1), pick(table.I_TX, 0.0), pick(table.I_TY, 0.0)


def assert_same_curve(chunked, direct):
    """Every breakpoint next to one of the other curve; equal trees' measures between them."""
    for one, other in ((chunked.beta, direct.beta), (direct.beta, chunked.beta)):
        if len(one):
            assert len(other)
            j = np.clip(np.searchsorted(other, one), 1, max(1, len(other) - 1))
            gap = np.minimum(np.abs(other[j] - one), np.abs(other[np.minimum(j - 1, len(other) - 1)] - one))
            assert (gap <= BAND * np.maximum(one, 1e-300)).all(), one[gap > BAND * one][:5]
    betas = chunk_probe_betas(direct)
    leaves_c, tx_c, ty_c = steps(chunked, betas)
    leaves_d, tx_d, ty_d = steps(direct, betas)
    np.testing.assert_array_equal(leaves_c, leaves_d)
    np.testing.assert_allclose(tx_c, tx_d, rtol=NEAR, atol=1e-13)
    np.testing.assert_allclose(ty_c, ty_d, rtol=NEAR, atol=1e-13)


@pytest.mark.parametrize("algorithm", ["qtree", "greedy"])
@pytest.mark.parametrize(
    "shape, sides",
    [((37, 45), (8, 16)), ((64, 64), (16, 32)), ((29,), (4, 8)), ((9, 13, 6), (4, 8)), ((5, 40), (4, 16))],
)
def test_chunked_curve_equals_the_in_memory_path_at_two_chunk_sides(shape, sides, algorithm):
    rng = np.random.default_rng(len(shape) * 100 + shape[0])
    occupancy = rng.random(shape) ** 3
    occupancy[rng.random(shape) < 0.1] = 1.0
    direct = in_memory(occupancy, algorithm=algorithm).breakpoints
    assert len(direct) >= 2
    for side in sides:
        chunked = path_chunked(ArraySource(occupancy), algorithm=algorithm, chunk_side=side)
        assert chunked.n_chunks == math.prod(math.ceil(s / side) for s in shape)
        assert_same_curve(chunked.breakpoints, direct)


@pytest.mark.parametrize("algorithm", ["qtree", "greedy"])
def test_chunked_curve_with_prior_known_mask_and_ties(algorithm):
    shape = (48, 40)
    rng = np.random.default_rng(7)
    occupancy = quantised(shape, 3)
    prior = rng.random(shape)
    prior[:10, :10] = 0.0  # a chunk without weight
    known = rng.random(shape) > 0.1
    direct = in_memory(occupancy, prior, known, algorithm).breakpoints
    for side in (8, 16):
        chunked = path_chunked(ArraySource(occupancy, prior=prior, known=known), algorithm=algorithm, chunk_side=side)
        assert_same_curve(chunked.breakpoints, direct)


def test_dask_threads_give_the_same_path_as_one_process(tmp_path):
    pytest.importorskip("dask")
    occupancy = quantised((50, 34), 2)
    here = path_chunked(ArraySource(occupancy), chunk_side=16)
    threaded = path_chunked(ArraySource(occupancy), chunk_side=16, scheduler="threads")
    for name in ("beta", "n_leaves", "I_TX", "I_TY"):
        np.testing.assert_array_equal(getattr(here.breakpoints, name), getattr(threaded.breakpoints, name))


def test_budgets_from_the_chunked_curve_are_the_in_memory_path_budgets():
    occupancy = quantised((40, 48), 5)
    occupancy[20:23, 7] = 1.0
    direct = in_memory(occupancy)
    chunked = path_chunked(ArraySource(occupancy), chunk_side=16)
    table = direct.breakpoints
    for max_leaves in (1, 2, int(table.n_leaves[len(table) // 2]), int(table.n_leaves[-1]), 10**6):
        expected = direct.with_max_leaves(max_leaves).beta
        beta = chunked.beta_for_leaves(max_leaves)
        assert beta == pytest.approx(expected, rel=BAND) if math.isfinite(expected) else math.isinf(beta)
        inside = chunked.beta_inside(beta)
        assert (
            inside <= beta and direct.at(inside).leaves.tolist() == direct.with_max_leaves(max_leaves).leaves.tolist()
        )
    for max_bits in (0.0, float(table.I_TX[len(table) // 3]) + 1e-6, 5.0, math.inf):
        expected = direct.with_max_bits(max_bits).beta
        beta = chunked.beta_for_bits(max_bits)
        assert beta == pytest.approx(expected, rel=BAND) if math.isfinite(expected) else math.isinf(beta)


def test_bad_input_is_one_line(tmp_path):
    source = ArraySource(np.zeros((8, 8)))
    with pytest.raises(ibtree.InputError, match="power of two"):
        path_chunked(source, chunk_side=3)
    with pytest.raises(ibtree.InputError, match="algorithm"):
        path_chunked(source, algorithm="best")
    with pytest.raises(ibtree.InputError, match="all weights are zero"):
        path_chunked(ArraySource(np.zeros((8, 8)), prior=np.zeros((8, 8))), chunk_side=4)
    (tmp_path / "taken.zarr").mkdir()
    with pytest.raises(ibtree.InputError, match="exists already"):
        NodeTableWriter(tmp_path / "taken.zarr")
    with pytest.raises(ibtree.InputError, match="must be a .zarr"):
        NodeTableWriter(tmp_path / "nodes.npy")
    with pytest.raises(ibtree.InputError, match="max leaves"):
        path_chunked(source, chunk_side=4).beta_for_leaves(0)


def test_a_constant_map_has_no_breakpoint():
    chunked = path_chunked(ArraySource(np.full((20, 12), 0.3)), chunk_side=4)
    assert len(chunked.breakpoints) == 0 and chunked.beta_for_leaves(5) == math.inf


def test_the_chunked_curve_document_is_refused_by_load_path_saying_what_it_lacks(tmp_path):
    occupancy = quantised((24, 20), 3)
    chunked = path_chunked(ArraySource(occupancy), chunk_side=8)
    target = tmp_path / "path.json"
    with target.open("wb") as file:
        write_path_curve(chunked, file)
    document = json.loads(target.read_text())
    assert document["format"] == "ibtree.path/1" and len(document["breakpoints"]) == len(chunked.breakpoints)
    with pytest.raises(ibtree.InputError, match="chunked map .*breakpoints only.*'nodes' and 'problem'") as error:
        ibtree.load_path(target)
    assert "\n" not in str(error.value) and str(target) in str(error.value)
