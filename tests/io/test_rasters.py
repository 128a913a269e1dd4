"""GeoTIFF sources refused before GDAL opens them (``ibtree/io/rasters.py``): a TIFF claiming
thousands of samples per pixel, which GDAL would build a band object for each of."""

from __future__ import annotations

import struct
import warnings

import numpy as np
import pytest

from ibtree import InputError
from ibtree.io.rasters import MAX_TIFF_BANDS, GeoTiffSource, tiff_samples_per_pixel


def _tiff(order: str, samples: int, *, big: bool = False) -> bytes:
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
    path.write_bytes(_tiff(order, 300, big=big))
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


def test_a_tiff_of_thousands_of_bands_is_refused_before_gdal_opens_it(tmp_path):
    pytest.importorskip("rasterio")
    path = tmp_path / "m.tif"
    path.write_bytes(_tiff("<", 12289))
    with pytest.raises(InputError, match=f"claims 12289 samples per pixel; a map has at most {MAX_TIFF_BANDS} bands"):
        GeoTiffSource(path)


@pytest.mark.parametrize("data", [b"", b"II", b"II*\0\xff\xff\xff\xff", b"GIF89a" + bytes(20)])
def test_files_the_walk_does_not_understand_are_left_to_gdal(tmp_path, data):
    path = tmp_path / "m.tif"
    path.write_bytes(data)
    assert tiff_samples_per_pixel(path) is None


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
