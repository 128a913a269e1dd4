"""Map readers: files in, validated arrays out.

Every reader returns a :class:`MapData` (arrays plus, where the format has one, a map
frame) or raises :class:`~ibtree.errors.InputError` with a one-line message. Readers are
chosen by file extension in :func:`read_map`.

Formats and what they keep:

========================  ================================================  ==========
extension                 content                                           lossless
========================  ================================================  ==========
``.npy``                  occupancy probabilities p(y=1|x), 1-3 D            yes
``.npz``                  ``p_y_given_x`` (*grid, K) and optional ``p_x``    yes
``.png`` ``.pgm`` ...     greyscale image, ``p(y=1|x) = 1 - v / 255``        8-bit
``.yaml`` ``.yml``        ROS map_server / nav2 map (YAML + PGM/PNG image),  as nav2
                          modes trinary, scale, raw; with a map frame
``.map``                  MovingAI octile grid (``.G S`` free, ``@OTW``      yes
                          occupied); no metric frame
``.bt``                   OctoMap binary OcTree (3-D), densified over its    ML only
                          bounding box (parsed by ibtree: no extra needed)
``.ot``                   OctoMap full OcTree (3-D, occupancy probabilities  yes
                          of its leaves), densified as ``.bt``
========================  ================================================  ==========

Map frames. Every array keeps its file's natural order: ROS and MovingAI grids are in image
order (array row 0 is the top row of the map, the largest y), OctoMap grids have axes
(x, y, z). :class:`Frame` records how array indices map to map-frame metres; use
:meth:`Frame.boxes` rather than redoing the arithmetic.

Unknown space (ROS unknown pixels, OctoMap unknown voxels) is marked in ``MapData.known``
(False) whatever the policy, and stays unknown in every output. The policy only says what
the search sees there: by default those cells get ``p(x) = 0`` (``unknown="ignore"``); with
``unknown="uncertain"`` they keep their weight and get ``p(y=1|x) = 0.5``.
"""

from __future__ import annotations

import inspect
from pathlib import Path

from ..errors import InputError
from .arrays import read_image, read_npy, read_npz
from .limits import resolve_max_cells
from .mapdata import MapData, check_unknown
from .movingai import read_movingai
from .octomap import read_octomap
from .ros import read_ros_map

__all__ = ["READERS", "read_map"]


#: Reader per lower-case file extension.
READERS = {
    ".npy": read_npy,
    ".npz": read_npz,
    ".png": read_image,
    ".pgm": read_image,
    ".pnm": read_image,
    ".bmp": read_image,
    ".tif": read_image,
    ".tiff": read_image,
    ".yaml": read_ros_map,
    ".yml": read_ros_map,
    ".map": read_movingai,
    ".bt": read_octomap,
    ".ot": read_octomap,
}


def read_map(path, *, unknown: str = "ignore", depth: int | None = None, max_cells: int | None = None) -> MapData:
    """Read a map, choosing the reader by file extension.

    Parameters
    ----------
    path : str or Path
    unknown : {"ignore", "uncertain"}, optional
        Unknown space in formats that have it (ROS, OctoMap): ``p(x) = 0`` or
        ``p(y=1|x) = 0.5``. Formats without unknown space ignore it.
    depth : int, optional
        OctoMap only: the tree depth to densify at (see :func:`read_octomap`).
    max_cells : int, optional
        The cell budget: the most cells (for a K-class ``.npz``, cells times ``K - 1``) a
        reader may inflate into memory, checked against the file's header before allocating
        (default :data:`~ibtree.io.limits.DEFAULT_MAX_CELLS`, ``2**29``: a 20000 x 20000 map
        fits). Headers claiming more data than their file holds are refused whatever the
        budget.

    Returns
    -------
    MapData

    Raises
    ------
    InputError
        Missing or unreadable file, unknown extension, corrupt content.

    Examples
    --------
    >>> import numpy as np, tempfile, pathlib
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> np.save(folder / "map.npy", np.array([[0.0, 1.0]]))
    >>> read_map(folder / "map.npy").shape
    (1, 2)
    """
    path = Path(path)
    suffix = path.suffix.lower()
    reader = READERS.get(suffix)
    if reader is None:
        known = ", ".join(sorted(READERS))
        raise InputError(f"{path}: unknown map format {suffix or '(no extension)'!r}; known: {known}")
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if not path.is_file():
        raise InputError(f"{path}: not a regular file")
    try:
        with open(path, "rb"):
            pass
    except OSError as error:
        raise InputError(f"{path}: cannot open ({error.strerror})") from None
    check_unknown(unknown)
    options = {"max_cells": resolve_max_cells(max_cells)}
    accepted = inspect.signature(reader).parameters
    if "unknown" in accepted:
        options["unknown"] = unknown
    if depth is not None:
        if "depth" not in accepted:
            raise InputError(f"{path}: --depth applies to OctoMap .bt and .ot files only")
        options["depth"] = depth
    return reader(path, **options)
