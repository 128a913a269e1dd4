"""One chunk read and solved: byte maps are counted, not converted to float."""

from __future__ import annotations

import numpy as np
import pytest

import ibtree
from ibtree.io.rasters import ArraySource, open_raster
from ibtree.scale.chunks import leaf_cells_of, read_chunk
from ibtree.scale.solve import solve_chunked

zarr = pytest.importorskip("zarr")


@pytest.fixture
def byte_map(tmp_path):
    rng = np.random.default_rng(4)
    values = (rng.random((40, 72)) ** 4 * 255).astype(np.uint8)
    values[10:30, 20:50] = 0
    path = tmp_path / "bytes.zarr"
    zarr.open_group(str(path), mode="w").create_array("occupancy", shape=values.shape, chunks=(16, 16), dtype="uint8")[
        ...
    ] = values
    return path, values


def test_a_byte_chunk_is_counted_and_a_float_or_weighted_one_is_not(byte_map):
    path, values = byte_map
    chunk = read_chunk(open_raster(path), (16, 32), (32, 48))
    assert chunk.problem.discrete is not None and chunk.known is None
    # Countable: the level pass counts it whenever the kernels are compiled (large maps).
    assert chunk.problem.discrete.uniform and ibtree.compute_levels(chunk.problem, counting=True).counts is not None
    assert chunk.weight == 256 and chunk.occupied == pytest.approx(values[16:32, 32:48].sum() / 255.0, rel=1e-15)
    floats = read_chunk(ArraySource(values / 255.0), (0, 0), (16, 16))
    assert floats.problem.discrete is None
    known = np.ones(values.shape, bool)
    known[0, 0] = False
    masked = read_chunk(ArraySource(values, known=known), (0, 0), (16, 16))
    assert masked.problem.discrete is None and masked.known_cells == 255


def test_counted_chunks_solve_as_the_in_memory_float_map(byte_map):
    path, values = byte_map
    problem = ibtree.Problem.from_occupancy(values / 255.0)
    for beta in (30.0, 400.0):
        direct = ibtree.q_tree_search(problem, beta)
        chunked = solve_chunked(open_raster(path), beta, chunk_side=16)
        np.testing.assert_array_equal(chunked.leaves, direct.leaves)
        for name in ("I_TY", "I_TX", "I_XY", "H_X"):
            assert getattr(chunked, name) == pytest.approx(getattr(direct, name), rel=1e-12), name
        np.testing.assert_allclose(chunked.p_y_given_t, direct.p_y_given_t, rtol=1e-12, atol=1e-15)


def test_a_chunk_of_only_0_and_255_is_the_binary_map_and_solves_as_the_float_map(tmp_path):
    values = np.where(np.random.default_rng(7).random((40, 72)) < 0.3, 255, 0).astype(np.uint8)
    values[10:30, 20:50] = 0
    values[0, 0] = 255
    path = tmp_path / "binary.zarr"
    zarr.open_group(str(path), mode="w").create_array("occupancy", shape=values.shape, chunks=(16, 16), dtype="uint8")[
        ...
    ] = values
    chunk = read_chunk(open_raster(path), (0, 0), (16, 16))
    assert chunk.problem.discrete.levels == 1 and chunk.problem.discrete.values.dtype == np.bool_
    assert chunk.occupied == np.count_nonzero(values[:16, :16]) and chunk.weight == 256
    grey = values.copy()
    grey[0, 0] = 254  # one grey cell: the chunk stays grey levels
    assert read_chunk(ArraySource(grey), (0, 0), (16, 16)).problem.discrete.levels == 255
    problem = ibtree.Problem.from_occupancy(values / 255.0)
    for beta in (30.0, 400.0):
        direct = ibtree.q_tree_search(problem, beta)
        chunked = solve_chunked(open_raster(path), beta, chunk_side=16)
        np.testing.assert_array_equal(chunked.leaves, direct.leaves)
        for name in ("I_TY", "I_TX", "I_XY", "H_X"):
            assert getattr(chunked, name) == pytest.approx(getattr(direct, name), rel=1e-12), name


@pytest.mark.parametrize("shape", [(16, 16), (5, 13), (7,), (3, 6, 4)])
def test_leaf_cells_of_equals_the_abstractions_count_of_cells(shape):
    occupancy = np.random.default_rng(len(shape)).random(shape) ** 3
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), 60.0)
    assert tree.n_leaves > 3
    # Independently: every cell's leaf from the encoder, counted.
    expected = np.bincount(tree.encoder.reshape(-1), minlength=tree.n_leaves)
    np.testing.assert_array_equal(leaf_cells_of(np.asarray(tree.leaves), tree.depth, shape), expected)
