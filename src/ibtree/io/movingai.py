"""MovingAI octile grids in (``.map``): ``. G S`` free, ``@ O T W`` occupied; no metric frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from .mapdata import MapData

__all__ = ["MOVINGAI_FREE", "MOVINGAI_OCCUPIED", "MOVINGAI_VARIABLES", "TERRAIN_CLASSES", "movingai_variables",
           "read_movingai"]


# -- MovingAI -------------------------------------------------------------------------------
#: Passable terrain of the MovingAI octile format; everything else listed is an obstacle.
MOVINGAI_FREE = b".GS"


MOVINGAI_OCCUPIED = b"@OTW"


def read_movingai(path: Path) -> MapData:
    r"""Read a MovingAI ``.map`` (octile) grid: ``. G S`` free, ``@ O T W`` occupied.

    The header is ``type octile``, ``height H``, ``width W``, ``map``, then H rows of W
    characters. Returns ``occupancy`` of shape (H, W), bool (a binary map, one byte a cell:
    solved by counting, see :mod:`ibtree.core.counting`), row 0 the first
    row of the file (MovingAI's y = 0, the top). There is no metric frame (``frame`` is None);
    MovingAI's ``(x, y)`` is ``(column, row)``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "tiny.map"
    >>> _ = path.write_text("type octile\nheight 2\nwidth 3\nmap\n.@.\nTGS\n")
    >>> read_movingai(path).occupancy
    array([[False,  True, False],
           [ True, False, False]])
    """
    try:
        lines = path.read_bytes().replace(b"\r\n", b"\n").split(b"\n")
    except OSError as error:
        raise InputError(f"{path}: cannot read ({error.strerror})") from None
    header = [line.strip() for line in lines[:4]]
    if len(header) < 4 or header[0] != b"type octile" or header[3] != b"map":
        raise InputError(
            f"{path}: not a MovingAI octile map (the header must be 'type octile', 'height H', 'width W', 'map')"
        )
    sizes = {}
    for line, key in zip(header[1:3], (b"height", b"width")):
        parts = line.split()
        if len(parts) != 2 or parts[0] != key or not parts[1].isdigit() or int(parts[1]) == 0:
            raise InputError(
                f"{path}: header line {line.decode('ascii', 'replace')!r} should be '{key.decode()} N' with N >= 1"
            )
        sizes[key] = int(parts[1])
    height, width = sizes[b"height"], sizes[b"width"]
    rows = lines[4:]
    while rows and not rows[-1].strip():
        rows.pop()
    if len(rows) != height:
        raise InputError(f"{path}: the header says height {height} but there are {len(rows)} rows")
    for number, row in enumerate(rows):
        if len(row) != width:
            raise InputError(f"{path}: row {number} has {len(row)} characters, the header says width {width}")
    grid = np.frombuffer(b"".join(rows), dtype=np.uint8).reshape(height, width)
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
