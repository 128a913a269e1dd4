"""Chunks without a stored zarr chunk are summarised in closed form, never read, and the solve
and the path still equal the in-memory ones; a map claiming 4e9 cells is solved in a blink.

The in-memory comparisons hold the whole map as zarr's own reader gives it (fill values
included); which chunks are constant is worked out here from the chunks the test wrote."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ibtree
from handmade import assert_same_solution, clear_beta, in_memory
from ibtree.io.rasters import open_raster
from ibtree.scale.constant import MAX_CHUNKS, constant_chunks
from ibtree.scale.path import path_chunked
from ibtree.scale.solve import chunked_document, solve_chunked

from .test_path import assert_same_curve

zarr = pytest.importorskip("zarr")

SEARCHES = {"qtree": ibtree.q_tree_search, "greedy": ibtree.greedy_search}
SHAPE, STORED = (90, 75), (16, 16)


def _sparse_group(path, known_fill: bool):
    """A group whose arrays store only a few chunks; returns the arrays read back whole and the
    set of stored chunk boxes (lower, upper) of every array."""
    rng = np.random.default_rng(5)
    group = zarr.open_group(str(path), mode="w")
    occupancy = group.create_array("occupancy", shape=SHAPE, chunks=STORED, dtype="float64", fill_value=0.3)
    prior = group.create_array("prior", shape=SHAPE, chunks=(32, 32), dtype="float32", fill_value=2.0)
    known = group.create_array("known", shape=SHAPE, chunks=(48, 40), dtype="bool", fill_value=known_fill)
    boxes = []
    for array, cells, values in (
        (occupancy, [(0, 0), (2, 3), (5, 4)], lambda s: rng.random(s) ** 2),
        (prior, [(1, 1)], lambda s: rng.random(s) * 5),
        (known, [(1, 0)], lambda s: rng.random(s) > 0.3),
    ):
        chunk = array.chunks
        for index in cells:
            box = tuple(slice(i * c, min((i + 1) * c, n)) for i, c, n in zip(index, chunk, SHAPE))
            array[box] = values(tuple(b.stop - b.start for b in box))
            boxes.append(([b.start for b in box], [b.stop for b in box]))
    return occupancy[...], prior[...].astype(np.float64), known[...], boxes


def _constant_truth(boxes, side):
    grid = tuple(math.ceil(n / side) for n in SHAPE)
    truth = np.ones(grid, dtype=bool)
    for index in np.ndindex(*grid):
        lower = [i * side for i in index]
        upper = [min((i + 1) * side, n) for i, n in zip(index, SHAPE)]
        for low, high in boxes:
            if all(a < hb and la < b for a, b, la, hb in zip(lower, upper, low, high)):
                truth[index] = False
    return truth


@pytest.mark.parametrize("known_fill", [True, False])
@pytest.mark.parametrize("unknown", ["ignore", "uncertain"])
def test_unstored_chunks_are_summarised_and_the_solve_equals_the_in_memory_one(known_fill, unknown, tmp_path):
    path = tmp_path / "map.zarr"
    occupancy, prior, known, boxes = _sparse_group(path, known_fill)
    if unknown == "ignore":
        memory_occupancy, weights = occupancy, np.where(known, prior, 0.0)
    else:
        memory_occupancy, weights = np.where(known, occupancy, 0.5), prior
    levels = ibtree.compute_levels(ibtree.Problem.from_occupancy(memory_occupancy, prior=weights, known=known))
    source = open_raster(path, unknown=unknown)
    for side in (16, 32) if known_fill and unknown == "ignore" else (16,):
        constant = constant_chunks(source, side)
        np.testing.assert_array_equal(constant.mask, _constant_truth(boxes, side))
        assert constant.mask.any() and not constant.mask.all()
        for algorithm, search in SEARCHES.items():
            for beta in (5.0, 3000.0):
                beta = clear_beta(levels, beta, search)
                chunked = solve_chunked(source, beta, algorithm=algorithm, chunk_side=side)
                assert_same_solution(chunked, search(levels, beta))
                assert chunked.n_chunks == constant.mask.size
    # The known mask read as runs, the unstored rows not read: the map's own mask.
    document = chunked_document(solve_chunked(source, 50.0, chunk_side=16), source)
    runs = document["known"]["runs"]
    flat = np.repeat([(i % 2 == 0) == document["known"]["first"] for i in range(len(runs))], runs)
    np.testing.assert_array_equal(flat.reshape(SHAPE), known)


@pytest.mark.parametrize("algorithm", ["qtree", "greedy"])
def test_unstored_chunks_give_the_in_memory_path(algorithm, tmp_path):
    path = tmp_path / "map.zarr"
    occupancy, prior, known, _ = _sparse_group(path, True)
    direct = in_memory(occupancy, prior, known, algorithm).breakpoints
    chunked = path_chunked(open_raster(path), algorithm=algorithm, chunk_side=16)
    assert_same_curve(chunked.breakpoints, direct)


def test_a_map_claiming_4e9_cells_with_one_chunk_stored_is_solved_from_that_chunk(tmp_path):
    n, stored = 2**16, 256
    path = tmp_path / "huge.zarr"
    array = zarr.create_array(store=str(path), shape=(n, n), chunks=(stored, stored), dtype="uint8", fill_value=0)
    pattern = (np.add.outer(np.arange(stored), np.arange(stored)) % 7 == 0).astype(np.uint8) * 255
    array[stored : 2 * stored, :stored] = pattern
    source = open_raster(path)
    solution = solve_chunked(source, 1e6, chunk_side=1024)
    # I(X;Y) and H(X) of the whole map by the definition: uniform p(x) over n^2 cells, p(y=1|x)
    # the pattern's 0/1 in its chunk and 0 elsewhere.
    cells = n * n
    p_y = pattern.sum() / 255 / cells
    ones = int(np.count_nonzero(pattern))
    i_xy = -(ones / cells) * math.log2(p_y) - (1 - ones / cells) * math.log2(1 - p_y)
    assert solution.H_X == pytest.approx(math.log2(cells), rel=1e-12)
    assert solution.I_XY == pytest.approx(i_xy, rel=1e-9)
    # The leaves tile the grid, and the pattern's chunk is refined down to its cells.
    assert int(solution.leaf_cells.sum()) == cells
    assert solution.n_expanded_chunks == 1 and solution.n_leaves > 2 * ones
    assert 0 < solution.I_TY <= solution.I_XY


def test_too_many_chunks_are_refused_before_any_work(tmp_path):
    path = tmp_path / "claim.zarr"
    zarr.create_array(store=str(path), shape=(2**23, 2**23), chunks=(2**12, 2**12), dtype="uint8")
    source = open_raster(path)
    for call in (lambda: solve_chunked(source, 10.0), lambda: path_chunked(source)):
        with pytest.raises(ibtree.InputError, match=f"at most {MAX_CHUNKS} .use a larger --chunk"):
            call()


def test_a_sparse_geotiff_is_solved_from_its_stored_blocks(tmp_path):
    rasterio = pytest.importorskip("rasterio")
    path, tile = tmp_path / "sparse.tif", 16
    rng = np.random.default_rng(1)
    written = (rng.random((tile, 2 * tile)) * 255).astype(np.uint8)
    profile = dict(driver="GTiff", width=100, height=87, count=1, dtype="uint8", nodata=7, tiled=True)
    profile.update(
        blockxsize=tile, blockysize=tile, sparse_ok=True, transform=rasterio.Affine(1.0, 0.0, 0.0, 0.0, -1.0, 87.0)
    )
    with rasterio.open(path, "w", **profile) as dataset:
        dataset.write(written, 1, window=rasterio.windows.Window(tile, 2 * tile, 2 * tile, tile))
    with rasterio.open(path) as dataset:  # the map as GDAL reads it whole: nodata where left out
        values, known = dataset.read(1), dataset.read_masks(1) > 0
    source = open_raster(path)
    constant = constant_chunks(source, 16)
    expected = np.ones(constant.mask.shape, dtype=bool)
    expected[2, 1:3] = False  # the one stored tile row, two tiles
    np.testing.assert_array_equal(constant.mask, expected)
    levels = ibtree.compute_levels(ibtree.Problem.from_occupancy(values / 255.0, prior=known * 1.0, known=known))
    for beta in (3.0, 100.0):
        beta = clear_beta(levels, beta, ibtree.q_tree_search)
        assert_same_solution(solve_chunked(source, beta, chunk_side=16), ibtree.q_tree_search(levels, beta))
    runs = chunked_document(solve_chunked(source, 3.0, chunk_side=16), source)["known"]
    flat = np.repeat([(i % 2 == 0) == runs["first"] for i in range(len(runs["runs"]))], runs["runs"])
    np.testing.assert_array_equal(flat.reshape(known.shape), known)


def test_the_known_runs_of_a_huge_claim_read_only_its_stored_chunk(tmp_path, monkeypatch):
    n, stored = 2**18, 256
    group = zarr.open_group(str(tmp_path / "claim.zarr"), mode="w")
    group.create_array("occupancy", shape=(n, n), chunks=(stored, stored), dtype="float32", fill_value=0.25)
    known = group.create_array("known", shape=(n, n), chunks=(stored, stored), dtype="bool", fill_value=False)
    known[300:302, 700:705] = True  # in the stored chunk of rows [256, 512), columns [512, 768)
    source = open_raster(tmp_path / "claim.zarr")
    read = []
    original = type(source).read_known
    monkeypatch.setattr(
        type(source), "read_known", lambda self, lo, up: read.append((lo, up)) or original(self, lo, up)
    )
    runs = source.known_runs()
    # Runs by hand: unknown up to (300, 700), 5 known, unknown to (301, 700), 5 known, the rest unknown.
    assert runs["first"] is False
    assert runs["runs"] == [300 * n + 700, 5, n - 5, 5, n * n - (301 * n + 705)]
    assert read == [((256, 512), (512, 768))]  # the stored chunk's box, once
