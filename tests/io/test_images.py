"""Images in, bounded by the file: maps past Pillow's own bomb limit read within the cell budget,
and only map image formats opened (``ibtree/io/images.py``)."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from handmade import YAML
from ibtree import InputError
from ibtree.io import read_map


def test_images_past_pillows_own_limit_are_read_within_the_budget(tmp_path, monkeypatch):
    # Pillow refuses images of more than 2 * MAX_IMAGE_PIXELS pixels; the cell budget replaces
    # that limit (lowered here so that a small image is over it).
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", 100)
    pixels = np.full((60, 70), 255, dtype=np.uint8)
    for ext in ("png", "pgm", "bmp", "tif"):
        Image.fromarray(pixels).save(tmp_path / f"m.{ext}")
        with pytest.raises(Image.DecompressionBombError):
            Image.open(tmp_path / f"m.{ext}")
        assert read_map(tmp_path / f"m.{ext}").shape == (60, 70)
        (tmp_path / "m.yaml").write_text(YAML.format(image=f"m.{ext}"))
        assert read_map(tmp_path / "m.yaml").shape == (60, 70)


def test_only_map_image_formats_are_opened(tmp_path):
    Image.new("L", (8, 8)).save(tmp_path / "x.gif")
    (tmp_path / "m.png").write_bytes((tmp_path / "x.gif").read_bytes())
    with pytest.raises(InputError, match="PNG, PPM, BMP, TIFF"):
        read_map(tmp_path / "m.png")


def test_a_png_chunk_longer_than_the_file_is_refused_before_reading_it(tmp_path):
    # A chunk length is read as a count of bytes to read: a 1.9 GB claim in a 60-byte file
    # would have Python allocate 1.9 GB for read() before finding the file short.
    import struct
    import zlib

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(body, zlib.crc32(kind)))

    header = chunk(b"IHDR", struct.pack(">IIBBBBB", 4, 4, 8, 0, 0, 0, 0))
    lying = struct.pack(">I", 1_900_000_000) + b"IDAT" + zlib.compress(bytes(20))[:5]
    path = tmp_path / "m.png"
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + header + lying)
    with pytest.raises(InputError, match=r"chunk 'IDAT' claims 1900000000 bytes, 5 remain"):
        read_map(path)


def test_a_pnm_header_of_comments_is_refused_before_pillow_reads_it(tmp_path):
    # Pillow parses a PNM header a byte at a time: a MiB of comment took it a second.
    path = tmp_path / "comments.pgm"
    path.write_bytes(b"P5\n#" + b"x" * (1 << 20) + b"\n4 4\n255\n" + bytes(16))
    with pytest.raises(InputError, match="PNM header does not end within its first 65536 bytes"):
        read_map(path)
    # Ordinary comments (as GIMP writes them), between any tokens, are read.
    path.write_bytes(b"P5\n# CREATOR: GIMP\n4 # width\n3\n#maxval next\n255\n" + bytes(range(12)))
    data = read_map(path)
    np.testing.assert_allclose(data.occupancy, 1 - np.arange(12).reshape(3, 4) / 255)
