"""MovingAI octile grids in (``.map``): ``. G S`` free, ``@ O T W`` occupied; no metric frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from .limits import check_cells, resolve_max_cells
from .mapdata import MapData

__all__ = [
    "MOVINGAI_FREE",
    "MOVINGAI_OCCUPIED",
    "MOVINGAI_VARIABLES",
    "TERRAIN_CLASSES",
    "movingai_variables",
    "read_movingai",
]


# -- MovingAI -------------------------------------------------------------------------------
#: Passable terrain of the MovingAI octile format; everything else listed is an obstacle.
MOVINGAI_FREE = b".GS"


MOVINGAI_OCCUPIED = b"@OTW"

#: The four header lines are short; a header longer than this is not one.
_HEADER_LIMIT = 4096
# Whitespace allowed in the blank lines after the last row.
_BLANK = np.frombuffer(b" \t\n\r\x0b\x0c", dtype=np.uint8)


def read_movingai(path: Path, *, max_cells: int | None = None) -> MapData:
    r"""Read a MovingAI ``.map`` (octile) grid: ``. G S`` free, ``@ O T W`` occupied.

    The header is ``type octile``, ``height H``, ``width W``, ``map``, then H rows of W
    characters. Returns ``occupancy`` of shape (H, W), bool (a binary map, one byte a cell:
    solved by counting, see :mod:`ibtree.core.counting`), row 0 the first
    row of the file (MovingAI's y = 0, the top). There is no metric frame (``frame`` is None);
    MovingAI's ``(x, y)`` is ``(column, row)``. ``H * W`` is checked against the cell budget
    (``max_cells``) and against the file's size before the grid is built.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "tiny.map"
    >>> _ = path.write_text("type octile\nheight 2\nwidth 3\nmap\n.@.\nTGS\n")
    >>> read_movingai(path).occupancy
    array([[False,  True, False],
           [ True, False, False]])
    """
    budget = resolve_max_cells(max_cells)
    try:
        with open(path, "rb") as handle:
            head = handle.read(_HEADER_LIMIT)
            header_lines = head.replace(b"\r\n", b"\n").split(b"\n")[:4]
            header = [line.strip() for line in header_lines]
            if len(header) < 4 or header[0] != b"type octile" or header[3] != b"map":
                raise InputError(
                    f"{path}: not a MovingAI octile map (the header must be 'type octile', "
                    f"'height H', 'width W', 'map')"
                )
            sizes = {}
            for line, key in zip(header[1:3], (b"height", b"width")):
                parts = line.split()
                if (
                    len(parts) != 2
                    or parts[0] != key
                    or not parts[1].isdigit()
                    or len(parts[1]) > 12
                    or int(parts[1]) == 0
                ):
                    raise InputError(
                        f"{path}: header line {line.decode('ascii', 'replace')[:40]!r} should be "
                        f"'{key.decode()} N' with N >= 1"
                    )
                sizes[key] = int(parts[1])
            height, width = sizes[b"height"], sizes[b"width"]
            check_cells(path, (height, width), budget, what="the map")
            # The rows are checked against the header in the file's own bytes (no grid is
            # allocated before they are), so a header claiming more than the file holds costs
            # nothing.
            handle.seek(_header_length(head))
            body = handle.read()
    except OSError as error:
        raise InputError(f"{path}: cannot read ({error.strerror})") from None
    grid = _grid(body, height, width, path)
    table = np.full(256, -1, dtype=np.int8)
    table[np.frombuffer(MOVINGAI_FREE, dtype=np.uint8)] = 0
    table[np.frombuffer(MOVINGAI_OCCUPIED, dtype=np.uint8)] = 1
    codes = table[grid]
    if (codes < 0).any():
        row, column = (int(i) for i in np.argwhere(codes < 0)[0])
        character = chr(grid[row, column])
        raise InputError(
            f"{path}: unknown terrain {character!r} at row {row}, column {column} (expected one of . G S @ O T W)"
        )
    return MapData(
        occupancy=codes.astype(bool),
        source=str(path),
        meta={"format": "movingai", "height": height, "width": width, "terrain": grid},
    )


def _header_length(head: bytes) -> int:
    """Bytes of the four header lines (the ``map`` line's newline included)."""
    offset = 0
    for _ in range(4):
        end = head.find(b"\n", offset)
        if end < 0:
            return len(head)
        offset = end + 1
    return offset


def _grid(body: bytes, height: int, width: int, path: Path) -> np.ndarray:
    """The (height, width) uint8 grid of the rows after the header (LF or CRLF lines,
    trailing blank lines allowed), refusing rows of another length or count."""
    if b"\r" in body:
        body = body.replace(b"\r\n", b"\n")
    data = np.frombuffer(body, dtype=np.uint8)
    stride = width + 1
    need = height * stride
    if data.size >= need - 1:
        rows = data[: need - 1]
        ends = rows[width::stride]  # the newline after every row but the last
        rest = data[need - 1 :]
        tail_ok = rest.size == 0 or (rest[0] == 10 and np.isin(rest[1:], _BLANK).all())
        if tail_ok and (ends == 10).all() and np.count_nonzero(rows == 10) == height - 1:
            return np.append(rows, np.uint8(10)).reshape(height, stride)[:, :width]
    # Wrong layout: say which row is off, counting lines as a reader of the file would.
    newlines = np.flatnonzero(data == 10)
    starts = np.concatenate(([0], newlines + 1))
    lengths = np.append(newlines, data.size) - starts
    filled = ~np.isin(data, _BLANK)
    # Lines up to the last one with a non-blank character; blank lines after it do not count.
    if filled.any():
        last = data.size - 1 - int(np.argmax(filled[::-1]))
        count = int(np.searchsorted(newlines, last)) + 1
    else:
        count = 0
    if count != height:
        raise InputError(f"{path}: the header says height {height} but there are {count} rows")
    bad = int(np.flatnonzero(lengths[:count] != width)[0])
    raise InputError(f"{path}: row {bad} has {int(lengths[bad])} characters, the header says width {width}")


# -- several variables -------------------------------------------------------------------------
#: The terrain classes of :func:`movingai_variables`, in the order of the ``terrain`` array's
#: last axis, with the characters of each (MovingAI's map format).
TERRAIN_CLASSES = {"ground": b".G", "swamp": b"S", "water": b"W", "trees": b"T", "out of bounds": b"@O"}
#: The variables a MovingAI map gives on request.
MOVINGAI_VARIABLES = ("traversable", "terrain")


def movingai_variables(data) -> dict[str, np.ndarray]:
    """The two variables of a MovingAI map: whether a cell is traversable, and its terrain.

    Parameters
    ----------
    data : MapData
        A map read by :func:`read_movingai` (its ``meta["terrain"]`` holds the characters).

    Returns
    -------
    dict of str to ndarray of float64
        ``"traversable"``: shape (H, W, 2), one-hot (not traversable, traversable): the
        occupancy of :func:`read_movingai` read as a variable (``. G S`` traversable);
        ``"terrain"``: shape (H, W, 5), one-hot over :data:`TERRAIN_CLASSES` (the same
        five columns for every map, some of them all zero).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "tiny.map"
    >>> _ = path.write_text("type octile\\nheight 1\\nwidth 3\\nmap\\n.TW\\n")
    >>> variables = movingai_variables(read_movingai(path))
    >>> variables["traversable"][0].tolist(), variables["terrain"][0].argmax(axis=1).tolist()
    ([[0.0, 1.0], [1.0, 0.0], [1.0, 0.0]], [0, 3, 2])
    """
    grid = data.meta["terrain"]
    table = np.full(256, -1, dtype=np.int8)
    for number, characters in enumerate(TERRAIN_CLASSES.values()):
        table[np.frombuffer(characters, dtype=np.uint8)] = number
    terrain = np.eye(len(TERRAIN_CLASSES))[table[grid]]
    occupied = data.occupancy
    traversable = np.stack([occupied, 1.0 - occupied], axis=-1)
    return {"traversable": traversable, "terrain": terrain}
