"""Reading a zarr map's bytes from its chunk files gives what zarr's own reader gives."""

from __future__ import annotations

import numpy as np
import pytest

from ibtree.errors import InputError
from ibtree.io.rasters import open_raster
from ibtree.scale.chunks import read_chunk
from ibtree.scale.stored import stored_bytes

zarr = pytest.importorskip("zarr")
from zarr.codecs import BloscCodec, GzipCodec, ZstdCodec  # noqa: E402


def _store(path, values, chunks, compressors, fill_value=0):
    group = zarr.open_group(str(path), mode="w")
    array = group.create_array(
        "occupancy", shape=values.shape, chunks=chunks, dtype="uint8", compressors=compressors, fill_value=fill_value
    )
    array[...] = values
    return array


@pytest.mark.parametrize(
    "compressors",
    [None, ZstdCodec(level=3), BloscCodec(cname="lz4", clevel=1, shuffle="shuffle"), GzipCodec(level=1)],
    ids=["raw", "zstd", "blosc", "gzip"],
)
def test_boxes_read_from_the_chunk_files_equal_zarrs_reads(tmp_path, compressors):
    rng = np.random.default_rng(5)
    values = rng.integers(0, 256, (37, 50), dtype=np.uint8)
    values[:16, 16:32] = 7  # one chunk of the fill value: zarr does not store it
    array = _store(tmp_path / "map.zarr", values, (16, 16), compressors, fill_value=7)
    assert not (tmp_path / "map.zarr" / "occupancy" / "c" / "0" / "1").exists()
    reader = stored_bytes(open_raster(str(tmp_path / "map.zarr")))
    assert reader is not None
    boxes = [((0, 0), (37, 50)), ((3, 5), (20, 41)), ((32, 48), (37, 50)), ((16, 16), (32, 32))]
    boxes += [
        tuple(map(tuple, np.sort(rng.integers(0, [37, 50], (2, 2)), axis=0) + [[0, 0], [1, 1]])) for _ in range(20)
    ]
    for lower, upper in boxes:
        expected = array[lower[0] : upper[0], lower[1] : upper[1]]
        got = reader.read(lower, upper)
        assert got.dtype == np.uint8 and got.flags.c_contiguous
        np.testing.assert_array_equal(got, expected)


def test_a_3d_map_and_a_bare_array_are_read_too(tmp_path):
    rng = np.random.default_rng(6)
    values = rng.integers(0, 2, (9, 10, 11), dtype=np.uint8) * 255
    array = zarr.create_array(str(tmp_path / "bare.zarr"), shape=values.shape, chunks=(4, 4, 4), dtype="uint8")
    array[...] = values
    reader = stored_bytes(open_raster(str(tmp_path / "bare.zarr")))
    np.testing.assert_array_equal(reader.read((1, 2, 3), (9, 10, 11)), values[1:, 2:, 3:])


def test_other_layouts_are_left_to_zarr(tmp_path):
    values = np.arange(64, dtype=np.float32).reshape(8, 8) / 64
    group = zarr.open_group(str(tmp_path / "float.zarr"), mode="w")
    group.create_array("occupancy", shape=(8, 8), chunks=(4, 4), dtype="float32")[...] = values
    assert stored_bytes(open_raster(str(tmp_path / "float.zarr"))) is None
    group = zarr.open_group(str(tmp_path / "sharded.zarr"), mode="w")
    group.create_array("occupancy", shape=(8, 8), chunks=(2, 2), shards=(4, 4), dtype="uint8")[...] = 1
    assert stored_bytes(open_raster(str(tmp_path / "sharded.zarr"))) is None
    group = zarr.open_group(str(tmp_path / "v2.zarr"), mode="w", zarr_format=2)
    group.create_array("occupancy", shape=(8, 8), chunks=(4, 4), dtype="uint8")[...] = 1
    assert stored_bytes(open_raster(str(tmp_path / "v2.zarr"))) is None


def test_a_damaged_chunk_file_is_read_through_zarr_which_names_it(tmp_path):
    values = np.full((8, 8), 255, dtype=np.uint8)
    _store(tmp_path / "map.zarr", values, (4, 4), ZstdCodec(level=1))
    (tmp_path / "map.zarr" / "occupancy" / "c" / "1" / "0").write_bytes(b"not zstd")
    source = open_raster(str(tmp_path / "map.zarr"))
    reader = stored_bytes(source)
    with pytest.raises(RuntimeError):  # numcodecs' own error
        reader.read((0, 0), (8, 8))
    with pytest.raises(InputError, match="cannot read cells"):
        read_chunk(source, (0, 0), (8, 8), np.dtype(np.uint8), reader)
    chunk = read_chunk(source, (0, 0), (4, 8), np.dtype(np.uint8), reader)  # the intact chunks
    assert chunk.weight == 32 and chunk.occupied == 32
