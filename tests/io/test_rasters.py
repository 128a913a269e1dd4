"""Maps read window by window (``ibtree/io/rasters.py``): boxes of arrays and zarr stores equal the
same slices of the whole map (read by numpy and by zarr itself), with the policies for unknown
cells, bad values named at their global index, and the known mask as run lengths; GeoTIFFs claiming
thousands of samples per pixel refused before GDAL opens them."""

from __future__ import annotations

import numpy as np
import pytest

import ibtree
from ibtree import InputError
from ibtree.io.rasters import (
    MAX_TIFF_BANDS,
    ArraySource,
    GeoTiffSource,
    check_raster_shape,
    open_raster,
)

from .test_tiff_tags import tiff_header

zarr = pytest.importorskip("zarr")


@pytest.mark.parametrize("slab_cells", [1, 7, 75, 1000, 1 << 22])
def test_known_runs_read_slab_by_slab_equal_the_whole_mask_runs(slab_cells, tmp_path):
    from ibtree.export.encoding import mask_runs

    rng = np.random.default_rng(slab_cells)
    shape = (23, 5, 3)
    known = rng.random(shape) > 0.3
    known[5:12] = True  # runs that continue across many slabs
    known[15:18] = False
    group = zarr.open_group(str(tmp_path / "m.zarr"), mode="w")
    group.create_array("occupancy", shape=shape, dtype="uint8", fill_value=0)
    group.create_array("known", shape=shape, chunks=(4, 5, 3), dtype="uint8")[...] = known
    for source in (ArraySource(np.zeros(shape), known=known), ibtree.io.rasters.open_raster(tmp_path / "m.zarr")):
        assert source.known_runs(slab_cells) == mask_runs(known)
    for mask in (np.zeros(shape, bool), np.ones(shape, bool)):
        assert ArraySource(np.zeros(shape), known=mask).known_runs(slab_cells) == mask_runs(mask)


def zarr_map(path, occupancy, prior=None, known=None, chunks=(8, 8)):
    group = zarr.open_group(str(path), mode="w")
    group.create_array("occupancy", shape=occupancy.shape, chunks=chunks, dtype=occupancy.dtype)[...] = occupancy
    if prior is not None:
        group.create_array("prior", shape=prior.shape, chunks=chunks, dtype=prior.dtype)[...] = prior
    if known is not None:
        group.create_array("known", shape=known.shape, chunks=chunks, dtype="uint8")[...] = known
    return path


@pytest.mark.parametrize("unknown", ["ignore", "uncertain"])
def test_boxes_equal_the_slices_of_the_whole_map(unknown, tmp_path):
    rng = np.random.default_rng(4)
    levels = rng.integers(0, 256, size=(21, 19)).astype(np.uint8)
    prior = rng.random((21, 19))
    known = rng.random((21, 19)) > 0.2
    stored = zarr_map(tmp_path / "m.zarr", levels, prior, known)
    box = (slice(3, 17), slice(5, 19))
    expected_occupancy = np.where(known, levels / 255.0, 0.5)[box] if unknown == "uncertain" else (levels / 255.0)[box]
    expected_weight = np.where(known, prior, 0.0)[box] if unknown == "ignore" else prior[box]
    for source in (ArraySource(levels, prior, known, unknown=unknown), open_raster(stored, unknown=unknown)):
        assert source.shape == (21, 19) and source.has_weights and source.has_known
        occupancy, weight, mask = source.read((3, 5), (17, 19))
        np.testing.assert_array_equal(occupancy, expected_occupancy)
        np.testing.assert_array_equal(weight, expected_weight)
        np.testing.assert_array_equal(mask, known[box])
        np.testing.assert_array_equal(source.read_known((3, 5), (17, 19)), known[box])


def test_a_map_without_prior_or_mask_weighs_every_cell_one(tmp_path):
    occupancy = np.random.default_rng(5).random((9, 7))
    for source in (ArraySource(occupancy), open_raster(zarr_map(tmp_path / "m.zarr", occupancy))):
        assert not source.has_weights and not source.has_known
        values, weight, known = source.read((0, 0), (9, 7))
        np.testing.assert_array_equal(values, occupancy)
        assert weight is None and known is None and source.known_runs() is None


def test_bad_values_are_named_at_their_global_index(tmp_path):
    occupancy = np.zeros((20, 20))
    occupancy[13, 4] = np.nan
    source = open_raster(zarr_map(tmp_path / "m.zarr", occupancy))
    source.read((0, 0), (8, 8))  # a box without the bad cell reads
    with pytest.raises(ibtree.InputError, match=r"NaN or infinite at index \(13, 4\)"):
        source.read((8, 0), (16, 8))
    with pytest.raises(ibtree.InputError, match="dtype int32 is not an occupancy"):
        ArraySource(np.zeros((4, 4), dtype=np.int32))


@pytest.mark.parametrize(
    "shape, words", [((), "1 to 3 dimensions"), ((2,) * 4, "1 to 3 dimensions"), ((4, 0), "empty")]
)
def test_raster_shapes_need_one_to_three_non_empty_axes(shape, words):
    with pytest.raises(ibtree.InputError, match=words):
        check_raster_shape(shape, "m.zarr")


def test_a_tiff_of_thousands_of_bands_is_refused_before_gdal_opens_it(tmp_path):
    pytest.importorskip("rasterio")
    path = tmp_path / "m.tif"
    path.write_bytes(tiff_header("<", 12289))
    with pytest.raises(InputError, match=f"claims 12289 samples per pixel; a map has at most {MAX_TIFF_BANDS} bands"):
        GeoTiffSource(path)


def test_a_zarr_map_in_millions_of_tiny_chunks_is_refused(tmp_path):
    zarr = pytest.importorskip("zarr")
    from ibtree.io.rasters import MAX_ZARR_CHUNKS, ZarrSource

    # Only the metadata is written (every chunk is the fill value): 5000 x 4000 chunks of one cell.
    zarr.create_array(store=str(tmp_path / "m.zarr"), shape=(5000, 4000), chunks=(1, 1), dtype="uint8")
    assert 5000 * 4000 > MAX_ZARR_CHUNKS
    with pytest.raises(InputError, match=rf"stored in 20000000 chunks of \[1, 1\] cells; at most {MAX_ZARR_CHUNKS}"):
        ZarrSource(tmp_path / "m.zarr")
    zarr.create_array(store=str(tmp_path / "ok.zarr"), shape=(5000, 4000), chunks=(100, 100), dtype="uint8")
    assert ZarrSource(tmp_path / "ok.zarr").shape == (5000, 4000)
