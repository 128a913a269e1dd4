"""Images in, bounded by the file: PNG, PGM/PPM, BMP and TIFF through Pillow, with the size
claimed by the header checked against the cell budget and against the file before any pixel
is decoded (Pillow's own decompression-bomb limit does not apply: the cell budget does).

A PNG's compressed pixel stream is inflated once without keeping it (checksums, length and
row filters checked) before Pillow allocates the image, so a truncated or corrupt PNG is
refused at the cost of a buffer. Uncompressed pixel data (PGM, PPM, BMP, TIFF strips) must be
in the file. Only these four formats are opened, whatever the bytes claim to be.
"""

from __future__ import annotations

import math
import os
import struct
import warnings
import zlib
from contextlib import contextmanager
from pathlib import Path

from ..errors import InputError
from .limits import check_cells, check_claim, resolve_max_cells
from .mapdata import first_line

__all__ = ["IMAGE_FORMATS", "IMAGE_ERRORS", "open_image"]

#: The Pillow formats a map image may be in.
IMAGE_FORMATS = ("PNG", "PPM", "BMP", "TIFF")

#: What Pillow's decoders raise on malformed bytes (turned into one InputError line).
IMAGE_ERRORS = (
    OSError,
    ValueError,
    SyntaxError,
    EOFError,
    struct.error,
    IndexError,
    TypeError,
    KeyError,
    ZeroDivisionError,
    OverflowError,
    zlib.error,
)

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_CHANNELS = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}
# Adam7 passes: (first column, first row, column step, row step).
_ADAM7 = ((0, 0, 8, 8), (4, 0, 8, 8), (0, 4, 4, 8), (2, 0, 4, 4), (0, 2, 2, 4), (1, 0, 2, 2), (0, 1, 1, 2))
# Bits per pixel of the modes Pillow gives these formats (a lower bound for raw data).
_MODE_BITS = {
    "1": 1,
    "L": 8,
    "P": 8,
    "LA": 16,
    "PA": 16,
    "La": 16,
    "RGB": 24,
    "RGBA": 32,
    "RGBX": 32,
    "CMYK": 32,
    "YCbCr": 24,
    "I;16": 16,
    "I;16B": 16,
    "I;16L": 16,
    "I;16N": 16,
    "I": 16,
    "F": 32,
}
# The largest expansion of run-length or dictionary compression in these formats: deflate's
# 1032:1 (BMP RLE and PackBits expand less); a claim beyond it cannot be in the file.
_MAX_RATIO = 1032


@contextmanager
def open_image(path: Path, *, max_cells: int | None = None):
    """Open a map image and load its pixels, refusing what the file cannot hold.

    Parameters
    ----------
    path : Path
    max_cells : int, optional
        Cell (pixel) budget, default :data:`~ibtree.io.limits.DEFAULT_MAX_CELLS`.

    Yields
    ------
    PIL.Image.Image
        Loaded (its pixels decoded), closed when the block ends.

    Raises
    ------
    InputError
        Not one of :data:`IMAGE_FORMATS`, more pixels than the budget, a header claiming
        more data than the file holds, or bytes Pillow cannot decode.
    """
    from PIL import Image, UnidentifiedImageError

    budget = resolve_max_cells(max_cells)
    path = Path(path)
    size = os.path.getsize(path)
    with open(path, "rb") as handle, warnings.catch_warnings():
        # Pillow warns about damaged metadata (EXIF, TIFF tags) it then skips; the pixels
        # decide. (Not thread-safe, as any change of the warning filters.)
        warnings.simplefilter("ignore")
        _check_pnm_header(handle, path)
        try:
            image = _open_without_bomb_check(Image, handle, path)
        except UnidentifiedImageError:
            raise InputError(f"{path}: not an image in one of {', '.join(IMAGE_FORMATS)}") from None
        except IMAGE_ERRORS as error:
            raise InputError(f"{path}: truncated or corrupt image ({first_line(error)})") from None
        try:
            width, height = image.size
            if width < 1 or height < 1:
                raise InputError(f"{path}: the image is {width} x {height} pixels")
            check_cells(path, (height, width), budget, what="the image")
            _check_pixel_data(image, handle, path, size)
            try:
                image.load()
            except IMAGE_ERRORS as error:
                raise InputError(f"{path}: truncated or corrupt image ({first_line(error)})") from None
            yield image
        finally:
            image.close()


def _open_without_bomb_check(Image, handle, path: Path):
    """``Image.open`` restricted to :data:`IMAGE_FORMATS`, minus Pillow's global pixel limit
    (the cell budget replaces it; changing ``Image.MAX_IMAGE_PIXELS`` would be global state)."""
    from PIL import BmpImagePlugin, PngImagePlugin, PpmImagePlugin, TiffImagePlugin, UnidentifiedImageError  # noqa: F401 - registers them

    prefix = handle.read(16)
    for name in IMAGE_FORMATS:
        factory, accept = Image.OPEN[name]
        accepted = True if accept is None else accept(prefix)
        if isinstance(accepted, str) or not accepted:
            continue
        handle.seek(0)
        return factory(handle, str(path))
    raise UnidentifiedImageError(str(path))


#: Bytes a PNM header (magic, sizes, maxval and any comments) may take: Pillow reads it a byte
#: at a time (about a second per MiB), so a file of comments would keep it reading.
PNM_HEADER_LIMIT = 1 << 16


def _check_pnm_header(handle, path: Path) -> None:
    """Refuse a PNM (P1-P6) whose header does not end within :data:`PNM_HEADER_LIMIT` bytes."""
    head = handle.read(PNM_HEADER_LIMIT)
    handle.seek(0)
    if len(head) < 2 or head[:1] != b"P" or head[1:2] not in b"123456":
        return
    needed = 3 if head[1:2] in b"14" else 4  # the magic, width, height (and maxval)
    tokens, position = 0, 0
    while tokens < needed:
        while position < len(head) and head[position : position + 1].isspace():
            position += 1
        if position < len(head) and head[position : position + 1] == b"#":
            end = head.find(b"\n", position)
            position = len(head) if end < 0 else end + 1
            continue
        if position >= len(head):
            if len(head) == PNM_HEADER_LIMIT:
                raise InputError(f"{path}: the PNM header does not end within its first {PNM_HEADER_LIMIT} bytes")
            return  # a short file: Pillow says what is missing
        while position < len(head) and not head[position : position + 1].isspace() and head[position] != ord("#"):
            position += 1
        tokens += 1


def _check_pixel_data(image, handle, path: Path, size: int) -> None:
    """Refuse, before decoding, pixel data that the file cannot hold."""
    width, height = image.size
    bits = _MODE_BITS.get(image.mode, 8)
    need = -(-width * bits // 8) * height
    if image.format == "PNG":
        _check_png_stream(handle, path)
        return
    for tile in image.tile:
        codec, offset = tile[0], tile[2]
        if codec == "raw":
            x0, y0, x1, y1 = tile[1]
            tile_bytes = -(-(x1 - x0) * bits // 8) * (y1 - y0)
            _check_in_file(path, offset + tile_bytes, size, "header and pixel data")
        elif codec == "ppm_plain":
            # Every sample of a plain PNM is at least one character.
            _check_in_file(path, offset + width * height, size, "header and pixel text")
        elif offset > size:
            _check_in_file(path, offset, size, "header")
    if need > _MAX_RATIO * size:
        _check_in_file(path, math.ceil(need / _MAX_RATIO), size, f"compressed pixel data ({need} bytes inflated)")


def _check_in_file(path: Path, claimed: int, size: int, what: str) -> None:
    """:func:`~ibtree.io.limits.check_claim`, worded as every damaged image is."""
    try:
        check_claim(path, claimed, size, what)
    except InputError:
        raise InputError(
            f"{path}: truncated or corrupt image (the header claims {claimed} bytes of {what}, the file holds {size})"
        ) from None


def _check_png_stream(handle, path: Path) -> None:
    """Walk a PNG's chunks (checksums) and inflate its IDAT stream without keeping it: the
    stream must decompress to the rows the header claims, each with a valid filter byte."""
    handle.seek(0)
    if handle.read(8) != _PNG_SIGNATURE:
        raise InputError(f"{path}: not a PNG file (bad signature)")
    header = None
    inflater = zlib.decompressobj()
    rows = None  # (pass start, stride, rows) of every Adam7 pass or the one plain pass
    expected = produced = 0
    while True:
        head = handle.read(8)
        if len(head) < 8:
            raise InputError(f"{path}: truncated PNG (no IEND chunk)")
        length, kind = struct.unpack(">I4s", head)
        if length > 2**31 - 1:
            raise InputError(f"{path}: corrupt PNG (chunk {kind!r} of {length} bytes)")
        if kind != b"IDAT" and length > 2**24:
            raise InputError(f"{path}: corrupt PNG (ancillary chunk {kind!r} of {length} bytes)")
        body = _read_exact(handle, length, path, kind)
        crc = handle.read(4)
        if len(crc) < 4 or struct.unpack(">I", crc)[0] != zlib.crc32(body, zlib.crc32(kind)):
            raise InputError(f"{path}: corrupt PNG (bad checksum in chunk {kind.decode('latin-1')!r})")
        if kind == b"IHDR":
            if length != 13:
                raise InputError(f"{path}: corrupt PNG (IHDR of {length} bytes)")
            header = struct.unpack(">IIBBBBB", body)
            rows = _png_rows(header, path)
            expected = sum(stride * count for _, stride, count in rows)
        elif kind == b"IDAT":
            if header is None:
                raise InputError(f"{path}: corrupt PNG (IDAT before IHDR)")
            produced = _inflate_rows(inflater, body, produced, expected, rows, path)
        elif kind == b"IEND":
            break
    if header is None:
        raise InputError(f"{path}: corrupt PNG (no IHDR chunk)")
    if produced < expected:
        produced = _inflate_rows(inflater, b"", produced, expected, rows, path, flush=True)
    if produced < expected:
        raise InputError(f"{path}: truncated PNG (its pixel data inflates to {produced} of {expected} bytes)")


def _read_exact(handle, length: int, path: Path, kind: bytes) -> bytes:
    # Checked before reading: ``read(n)`` allocates n bytes up front, whatever the file holds.
    remaining = os.fstat(handle.fileno()).st_size - handle.tell()
    if length > remaining:
        raise InputError(
            f"{path}: truncated PNG (chunk {kind.decode('latin-1')!r} claims {length} bytes, "
            f"{max(remaining, 0)} remain)"
        )
    body = handle.read(length)
    if len(body) < length:
        raise InputError(
            f"{path}: truncated PNG (chunk {kind.decode('latin-1')!r} claims {length} bytes, {len(body)} remain)"
        )
    return body


def _png_rows(header, path: Path):
    """``(offset, stride, rows)`` of each pass of the inflated stream (stride includes the
    filter byte)."""
    width, height, depth, colour, _compression, _filter, interlace = header
    if colour not in _PNG_CHANNELS or depth not in (1, 2, 4, 8, 16) or interlace not in (0, 1):
        raise InputError(f"{path}: corrupt PNG (colour type {colour}, bit depth {depth}, interlace {interlace})")
    bits = depth * _PNG_CHANNELS[colour]
    passes = [(0, 0, 1, 1)] if interlace == 0 else _ADAM7
    layout, offset = [], 0
    for x0, y0, dx, dy in passes:
        columns = max(0, -(-(width - x0) // dx))
        count = max(0, -(-(height - y0) // dy))
        if columns == 0 or count == 0:
            continue
        stride = 1 + -(-columns * bits // 8)
        layout.append((offset, stride, count))
        offset += stride * count
    return layout


def _inflate_rows(inflater, data: bytes, produced: int, expected: int, rows, path: Path, *, flush: bool = False) -> int:
    """Inflate ``data`` in pieces of at most 1 MiB, checking every row's filter byte (0-4)."""
    piece = 1 << 20
    pending = data
    while produced < expected:
        try:
            out = inflater.flush() if flush and not pending else inflater.decompress(pending, piece)
        except zlib.error as error:
            raise InputError(f"{path}: corrupt PNG pixel data ({first_line(error)})") from None
        pending = inflater.unconsumed_tail
        if not out:
            break
        out = out[: expected - produced]
        for start, stride, count in rows:
            low = max(produced, start)
            high = min(produced + len(out), start + stride * count)
            if low >= high:
                continue
            first_row = start + -(-(low - start) // stride) * stride
            filters = out[first_row - produced : high - produced : stride]
            if filters and max(filters) > 4:
                raise InputError(f"{path}: corrupt PNG pixel data (a row with filter type {max(filters)})")
        produced += len(out)
        if flush and not pending:
            break
    return produced
