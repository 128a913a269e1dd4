"""The chunked (out-of-core) solve equals the in-memory one: same leaves, same measures.

Every comparison is against ``q_tree_search`` / ``greedy_search`` on the whole map held in
memory (itself checked against the brute-force oracle in test_search.py), with the map's
values read back independently (zarr's own reader, rasterio's), and on an 8 x 8 grid against
the brute-force optimum itself."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import ibtree
from handmade import assert_same_solution, clear_beta, sharp_synthetic_map
from ibtree.export.abstraction_format import write_abstraction
from ibtree.export.staging import StagedOutputs
from ibtree.io.rasters import ArraySource
from ibtree.io.synthetic import synthetic_block, write_synthetic_zarr
from ibtree.scale.solve import chunked_document, solve_chunked, write_chunked_document
from oracle import encoder_from_leaves, enumerate_trees, measures_from_encoder

zarr = pytest.importorskip("zarr")


SEARCHES = {"qtree": ibtree.q_tree_search, "greedy": ibtree.greedy_search}


@pytest.mark.parametrize("algorithm", ["qtree", "greedy"])
@pytest.mark.parametrize(
    "shape, side",
    [
        ((37, 50), 8),
        ((64, 64), 16),
        ((130, 70), 32),
        ((13, 9), 1),
        ((20, 33, 17), 8),
        ((300,), 16),
        ((5, 3), 64),
        ((2, 3, 3000), 8),
    ],  # a thin map: the top holds the nodes meeting the grid, no 512^3 cube
)
def test_chunked_solve_equals_the_in_memory_solve(shape, side, algorithm):
    occupancy = sharp_synthetic_map(shape, seed=sum(shape))
    levels = ibtree.compute_levels(ibtree.Problem.from_occupancy(occupancy))
    for beta in (2.0, 40.0, 2000.0, math.inf):
        beta = beta if math.isinf(beta) else clear_beta(levels, beta, SEARCHES[algorithm])
        direct = SEARCHES[algorithm](levels, beta)
        chunked = solve_chunked(ArraySource(occupancy), beta, algorithm=algorithm, chunk_side=side)
        assert_same_solution(chunked, direct)
        assert chunked.n_chunks == math.prod(math.ceil(s / min(side, 1 << levels.depth)) for s in shape)


@pytest.mark.parametrize("unknown", ["ignore", "uncertain"])
def test_prior_and_known_mask_are_applied_per_chunk_as_in_memory(unknown, tmp_path):
    shape = (90, 75)
    rng = np.random.default_rng(7)
    occupancy = sharp_synthetic_map(shape, seed=3)
    prior = rng.random(shape) * 1e3  # any scale: normalised over the whole map
    prior[:, :20] = 0.0  # whole chunks without mass (known: they show a mean), too
    known = rng.random(shape) > 0.2
    known[60:, 40:] = False
    # The in-memory map the policy describes, built here by hand.
    if unknown == "ignore":
        memory_occupancy, weights = occupancy, prior * known
    else:
        memory_occupancy, weights = np.where(known, occupancy, 0.5), prior
    levels = ibtree.compute_levels(ibtree.Problem.from_occupancy(memory_occupancy, prior=weights, known=known))
    source = ArraySource(occupancy, prior, known, unknown=unknown)
    for algorithm, search in SEARCHES.items():
        beta = clear_beta(levels, 3000.0, search)
        chunked = solve_chunked(source, beta, algorithm=algorithm, chunk_side=16)
        direct = search(levels, beta)
        assert_same_solution(chunked, direct)
        # Known cells of every leaf, counted box by box on the mask itself.
        size = 1 << (chunked.depth - chunked.leaves[:, 0])
        boxes = [known[tuple(slice(i * s, (i + 1) * s) for i in row[1:])] for row, s in zip(chunked.leaves, size)]
        np.testing.assert_array_equal(chunked.known_cells, [box.sum() for box in boxes])
        np.testing.assert_array_equal(chunked.known_fraction, [box.mean() for box in boxes])
        np.testing.assert_array_equal(chunked.any_known, [box.any() for box in boxes])
        assert not chunked.any_known.all() and chunked.any_known.any()
        # Leaves without mass but with known cells show their known cells' mean, not NaN.
        massless = chunked.p_t == 0
        shown = massless & chunked.any_known
        assert shown.any() and not np.isnan(chunked.p_y_given_t_display[shown]).any()
        assert np.isnan(chunked.p_y_given_t[massless]).all()
        # The JSON document loads back into the in-memory abstraction, known mask included.
        path = tmp_path / f"{algorithm}.json"
        path.write_text(json.dumps(chunked_document(chunked, source)))
        loaded = ibtree.load(path)
        np.testing.assert_array_equal(loaded.known, known)
        np.testing.assert_array_equal(loaded.leaves, direct.leaves)
        np.testing.assert_allclose(loaded.p_t, direct.p_t, rtol=1e-12, atol=0)
        np.testing.assert_allclose(loaded.p_y_given_t_display, direct.p_y_given_t_display, rtol=1e-10, atol=1e-15)
        np.testing.assert_array_equal(loaded.leaf_known_cells, chunked.known_cells)
        np.testing.assert_array_equal(ibtree.render_image(loaded), ibtree.render_image(direct))
        # Written as a stream, it is the in-memory writer's document (plus known_cells).
        streamed, memory = tmp_path / f"{algorithm}-streamed.json", tmp_path / f"{algorithm}-memory.json"
        with StagedOutputs() as staged:
            write_chunked_document(staged, streamed, chunked, source)
            write_abstraction(staged, memory, direct)
        mine, theirs = json.loads(streamed.read_text()), json.loads(memory.read_text())
        assert set(mine) == set(theirs) | {"known_cells"} and mine["known_cells"] == chunked.known_cells.tolist()
        for key in ("format", "algorithm", "shape", "depth", "leaves", "known"):
            assert mine[key] == theirs[key], key
        for key in ("p_t", "p_y_given_t", "p_y_given_t_display"):
            np.testing.assert_allclose(np.array(mine[key], float), np.array(theirs[key], float), rtol=1e-10, atol=1e-15)
        for key, value in theirs["metrics"].items():
            assert mine["metrics"][key] == pytest.approx(value, rel=1e-12, abs=1e-15), key


def test_chunked_qtree_reaches_the_brute_force_optimum_on_8x8():
    rng = np.random.default_rng(11)
    for _ in range(4):
        occupancy = (rng.random((8, 8)) < 0.3) * rng.random((8, 8))
        joint = np.stack([1.0 - occupancy, occupancy], axis=-1) / 64.0
        scores, _rebuild = enumerate_trees(joint, 3)
        for beta in (1.5, 6.0, 40.0):
            best = (scores[:, 0] - scores[:, 1] / beta).max()
            for side in (1, 2, 4):
                chunked = solve_chunked(ArraySource(occupancy), beta, chunk_side=side)
                # Scored from the encoder of its leaves, not from its own node sums.
                info, cost = measures_from_encoder(joint, encoder_from_leaves(chunked.leaves.tolist(), 3, (8, 8)))
                assert info - cost / beta == pytest.approx(best, abs=1e-12)
                assert chunked.lagrangian == pytest.approx(best, abs=1e-12)


def test_uint8_convention_is_v_over_255():
    values = np.array([[0, 51], [255, 102]], dtype=np.uint8)
    chunked = solve_chunked(ArraySource(values), math.inf, chunk_side=1)
    direct = ibtree.q_tree_search(ibtree.Problem.from_occupancy([[0.0, 0.2], [1.0, 0.4]]), math.inf)
    assert_same_solution(chunked, direct)


def test_bad_values_name_the_global_index():
    occupancy = np.zeros((40, 40))
    occupancy[33, 17] = 1.5
    with pytest.raises(ibtree.InputError, match=r"outside \[0, 1\] at index \(33, 17\)"):
        solve_chunked(ArraySource(occupancy), 10.0, chunk_side=8)
    prior = np.ones((40, 40))
    prior[2, 39] = -1.0
    with pytest.raises(ibtree.InputError, match=r"negative at index \(2, 39\)"):
        solve_chunked(ArraySource(np.zeros((40, 40)), prior), 10.0, chunk_side=8)
    with pytest.raises(ibtree.InputError, match="all weights are zero"):
        solve_chunked(ArraySource(np.zeros((40, 40)), np.zeros((40, 40))), 10.0, chunk_side=8)
    with pytest.raises(ibtree.InputError, match="dtype int32 is not an occupancy"):
        ArraySource(np.zeros((4, 4), dtype=np.int32))
    with pytest.raises(ibtree.InputError, match="power of two"):
        solve_chunked(ArraySource(np.zeros((40, 40))), 10.0, chunk_side=12)


def test_4096_squared_zarr_map_equals_the_in_memory_solve(tmp_path):
    """2**24 cells: every chunk loads the compiled kernels, serially and on Dask's threads
    scheduler (several threads asking for them at once)."""
    path = tmp_path / "big.zarr"
    shape = (4096, 4096)
    write_synthetic_zarr(path, shape, seed=5)
    occupancy = zarr.open_group(str(path), mode="r")["occupancy"][...] / 255.0  # zarr's own reader
    levels = ibtree.compute_levels(ibtree.Problem.from_occupancy(occupancy))
    del occupancy
    beta = clear_beta(levels, 100.0, ibtree.q_tree_search)
    chunked = solve_chunked(ibtree.io.rasters.open_raster(path), beta, chunk_side=1024)
    assert chunked.n_chunks == 16 and chunked.n_leaves > 10_000
    direct = ibtree.q_tree_search(levels, beta)
    assert_same_solution(chunked, direct)
    threaded = solve_chunked(ibtree.io.rasters.open_raster(path), beta, chunk_side=1024, scheduler="threads")
    assert_same_solution(threaded, direct)


def test_geotiff_is_read_window_by_window_with_nodata_unknown(tmp_path):
    rasterio = pytest.importorskip("rasterio")
    from rasterio.transform import Affine

    shape = (70, 90)
    values = synthetic_block(shape, (0, 0), shape, seed=2)
    values[values == 255] = 254
    values[10:20, 50:80] = 255  # nodata: unknown
    path = tmp_path / "map.tif"
    with rasterio.open(
        path,
        "w",
        driver="GTiff",
        height=shape[0],
        width=shape[1],
        count=1,
        dtype="uint8",
        nodata=255,
        transform=Affine(2.0, 0.0, 500.0, 0.0, -2.0, 2000.0),
        tiled=True,
        blockxsize=32,
        blockysize=32,
    ) as dataset:
        dataset.write(values, 1)
    source = ibtree.io.rasters.open_raster(path)
    assert source.shape == shape
    known = values != 255
    levels = ibtree.compute_levels(
        ibtree.Problem.from_occupancy(np.where(known, values / 255.0, 0.0), prior=known.astype(float), known=known)
    )
    beta = clear_beta(levels, 5000.0, ibtree.q_tree_search)
    chunked = solve_chunked(source, beta, chunk_side=16)
    assert_same_solution(chunked, ibtree.q_tree_search(levels, beta))
    size = 1 << (chunked.depth - chunked.leaves[:, 0])
    expected = [known[r * s : (r + 1) * s, c * s : (c + 1) * s].sum() for (_, r, c), s in zip(chunked.leaves, size)]
    np.testing.assert_array_equal(chunked.known_cells, expected)
    assert not chunked.any_known.all()
    # The nodata cells are the document's known mask (read window by window through rasterio).
    assert chunked_document(chunked, source)["known"] == ibtree.export.encoding.mask_runs(known)
    # North-up, 2 m pixels: the frame puts array row 0 at the top edge y = 2000.
    assert source.frame.resolution == 2.0 and source.frame.origin == (500.0, 2000.0 - 2.0 * 70)


# -- Dask ------------------------------------------------------------------------------------------


def test_a_dask_array_is_a_source_too(small_zarr_map):
    da = pytest.importorskip("dask.array")
    path, levels = small_zarr_map
    occupancy = da.from_zarr(str(path), component="occupancy")
    prior = da.from_zarr(str(path), component="prior").rechunk(64)
    beta = clear_beta(levels, 60.0, ibtree.q_tree_search)
    chunked = solve_chunked(ArraySource(occupancy, prior), beta, chunk_side=128)
    assert_same_solution(chunked, ibtree.q_tree_search(levels, beta))


def test_chunks_of_a_map_large_enough_to_load_numba_take_the_compiled_kernels(monkeypatch):
    # The choice is the whole map's (as in memory), not the chunk's: a map of at least
    # FUSED_LOADS_NUMBA_FROM cells loads the kernels in every chunk's process, a smaller one not.
    import ibtree.scale.chunks
    import ibtree.scale.schedule

    calls = []
    monkeypatch.setattr(ibtree.scale.chunks.KERNELS, "compiled", lambda: calls.append(1))
    occupancy = sharp_synthetic_map((64, 48), seed=3)
    direct = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), 40.0)
    monkeypatch.setattr(ibtree.scale.schedule, "FUSED_LOADS_NUMBA_FROM", 64 * 48 + 1)
    assert_same_solution(solve_chunked(ArraySource(occupancy), 40.0, chunk_side=16), direct)
    assert calls == []
    monkeypatch.setattr(ibtree.scale.schedule, "FUSED_LOADS_NUMBA_FROM", 64 * 48)
    assert_same_solution(solve_chunked(ArraySource(occupancy), 40.0, chunk_side=16), direct)
    assert len(calls) == 12  # one per chunk: 4 x 3 chunks of 16 x 16


def test_a_leaf_table_written_during_the_chunk_pass_drops_the_chunks_the_top_does_not_expand(tmp_path, monkeypatch):
    # 16 x 16, chunks of 4: quadrant (0, 0) all occupied (its chunks constant, never
    # expanded), the chunks of quadrants (0, 1) and (1, 0) alike (each 2 x 2 occupied in a
    # corner: informative inside, so written while the chunks are solved, but their quadrant's
    # split is worth nothing, so Greedy stops there and they are dropped), quadrant (1, 1)
    # with one free chunk among three such chunks (kept). Dropped and kept chunks alternate in
    # the chunks' order, and zarr chunks of 5 rows put the cuts inside them.
    from ibtree.scale.sinks import ZarrLeafWriter

    monkeypatch.setattr(ZarrLeafWriter, "ROWS_PER_CHUNK", 5)
    occupancy = np.zeros((16, 16))
    occupancy[:8, :8] = 1.0
    for r in range(0, 16, 4):
        for c in range(0, 16, 4):
            if (r >= 8 or c >= 8) and (r, c) != (8, 8):
                occupancy[r : r + 2, c : c + 2] = 1.0
    beta = 1e6
    direct = ibtree.greedy_search(ibtree.Problem.from_occupancy(occupancy), beta)
    assert direct.n_leaves == 3 + 1 + 3 * 4  # the quadrants, chunk (8, 8), three chunks' 4 children
    table_path = tmp_path / "leaves.zarr"
    written = []
    original = ZarrLeafWriter.drop
    monkeypatch.setattr(
        ZarrLeafWriter, "drop", lambda self, start, count: written.append(count) or original(self, start, count)
    )
    chunked = solve_chunked(
        ArraySource(occupancy), beta, algorithm="greedy", chunk_side=4, sink=ZarrLeafWriter(table_path)
    )
    assert len(written) == 8 and chunked.n_leaves == direct.n_leaves
    table = zarr.open_group(str(table_path), mode="r")
    rows = table["leaves"][...]
    order = np.lexsort(rows.T[::-1])
    np.testing.assert_array_equal(rows[order], direct.leaves)
    np.testing.assert_allclose(table["p_t"][...][order], direct.p_t, rtol=1e-14)
    np.testing.assert_array_equal(table["p_y_given_t"][...][order], direct.p_y_given_t)
    np.testing.assert_array_equal(table["p_y_given_t_display"][...][order], direct.p_y_given_t_display)
    np.testing.assert_array_equal(table["known_cells"][...][order], direct.leaf_cells)
    assert table.attrs["ibtree"]["metrics"]["n_leaves"] == direct.n_leaves
    assert not list(tmp_path.glob(".*part"))  # the table before compaction is gone
