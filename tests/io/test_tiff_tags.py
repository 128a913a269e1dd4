"""The TIFF tags read without GDAL (``ibtree/io/tiff_tags.py``): samples per pixel in either byte
order and BigTIFF, against GDAL's band count; the blocks a sparse TIFF stores, against GDAL's own
block sizes (tiles and strips)."""

from __future__ import annotations

import struct
import warnings

import numpy as np
import pytest

from ibtree.io.tiff_tags import tiff_block_byte_counts, tiff_samples_per_pixel


def tiff_header(order: str, samples: int, *, big: bool = False) -> bytes:
    """A TIFF header and one directory: 2 x 2 pixels of 8 bits, ``samples`` per pixel (the
    pixel data itself absent: only the header is read here)."""
    mark = b"II" if order == "<" else b"MM"
    entries = [(256, 3, 1, 2), (257, 3, 1, 2), (258, 3, 1, 8), (277, 3, 1, samples)]
    if big:
        head = mark + struct.pack(order + "HHHQ", 43, 8, 0, 16)
        body = struct.pack(order + "Q", len(entries))
        for tag, kind, count, value in entries:
            body += struct.pack(order + "HHQ", tag, kind, count) + struct.pack(order + "H", value).ljust(8, b"\0")
        return head + body + struct.pack(order + "Q", 0)
    head = mark + struct.pack(order + "HI", 42, 8)
    body = struct.pack(order + "H", len(entries))
    for tag, kind, count, value in entries:
        body += struct.pack(order + "HHI", tag, kind, count) + struct.pack(order + "H", value).ljust(4, b"\0")
    return head + body + struct.pack(order + "I", 0)


@pytest.mark.parametrize("order", ["<", ">"])
@pytest.mark.parametrize("big", [False, True])
def test_samples_per_pixel_is_read_from_either_byte_order_and_bigtiff(tmp_path, order, big):
    path = tmp_path / "m.tif"
    path.write_bytes(tiff_header(order, 300, big=big))
    assert tiff_samples_per_pixel(path) == 300


def test_samples_per_pixel_matches_what_gdal_reads(tmp_path):
    rasterio = pytest.importorskip("rasterio")
    from PIL import Image

    path = tmp_path / "m.tif"
    Image.fromarray(np.zeros((4, 5, 3), np.uint8)).save(path)  # RGB: 3 samples per pixel
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rasterio.errors.NotGeoreferencedWarning)
        with rasterio.open(path) as dataset:
            count = dataset.count
    assert tiff_samples_per_pixel(path) == count == 3


@pytest.mark.parametrize("data", [b"", b"II", b"II*\0\xff\xff\xff\xff", b"GIF89a" + bytes(20)])
def test_files_the_walk_does_not_understand_are_left_to_gdal(tmp_path, data):
    path = tmp_path / "m.tif"
    path.write_bytes(data)
    assert tiff_samples_per_pixel(path) is None


@pytest.mark.parametrize("tiled", [True, False])
def test_the_stored_blocks_are_those_gdal_has(tmp_path, tiled):
    rasterio = pytest.importorskip("rasterio")
    path = tmp_path / "sparse.tif"
    profile = dict(driver="GTiff", width=70, height=45, count=1, dtype="uint8", sparse_ok=True, tiled=tiled)
    profile.update(dict(blockxsize=16, blockysize=16) if tiled else dict(blockysize=8))
    profile.update(transform=rasterio.Affine(1.0, 0.0, 0.0, 0.0, -1.0, 45.0))
    with rasterio.open(path, "w", **profile) as dataset:
        dataset.write(np.ones((5, 5), np.uint8), 1, window=rasterio.windows.Window(20, 17, 5, 5))
        dataset.write(np.ones((1, 1), np.uint8), 1, window=rasterio.windows.Window(69, 44, 1, 1))
    shape, counts = tiff_block_byte_counts(path)
    with rasterio.open(path) as dataset:
        assert shape == dataset.block_shapes[0]
        for (i, j), count in np.ndenumerate(counts):
            if count:
                assert dataset.block_size(1, i, j) == count
            else:
                with pytest.raises(rasterio.errors.RasterBlockError):
                    dataset.block_size(1, i, j)
    assert 2 <= np.count_nonzero(counts) <= 4
