"""Numpy arrays and images in: ``.npy`` occupancy, ``.npz`` class distributions, greyscale images.

Every reader checks the header's claim (dtype, shape, cells) against the cell budget and the
file before allocating, and the values (probabilities in [0, 1], finite weights) before
converting them to float64; complex, object, date and string arrays are refused by dtype.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import InputError
from .images import open_image
from .limits import check_cells, resolve_max_cells
from .mapdata import MapData
from .npyfile import NpzArchive, read_npy_array
from .values import check_probabilities, check_weights

__all__ = ["read_array", "read_image", "read_npy", "read_npz", "read_npz_variables"]

#: Rows of p(y|x) in an ``.npz`` must sum to 1 within this absolute tolerance (as the Problem).
_ROW_SUM_ATOL = 1e-6


def read_array(path, *, max_cells: int | None = None) -> np.ndarray:
    """Read one numeric ``.npy`` array (no pickled objects) as float64.

    Parameters
    ----------
    path : str or Path
    max_cells : int, optional
        Cell budget (default :data:`~ibtree.io.limits.DEFAULT_MAX_CELLS`), checked against
        the header before reading.

    Returns
    -------
    ndarray of float64
        The array, any shape.

    Raises
    ------
    InputError
        A missing, corrupt or non-numeric file (complex, object, date, string dtypes), a
        header claiming more cells than the budget or more bytes than the file, NaN or
        infinite values. Used for ``--prior PRIOR.npy`` (weights) and by :func:`read_npy`.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "prior.npy"
    >>> np.save(path, np.array([1, 3], dtype=np.uint8))
    >>> read_array(path)
    array([1., 3.])
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    array = read_npy_array(path, max_cells=resolve_max_cells(max_cells), validate=_finite(path))
    return np.asarray(array, dtype=np.float64)


def _finite(path):
    def validate(values, offset):
        if values.dtype.kind == "f":
            with np.errstate(invalid="ignore", over="ignore"):
                if np.isfinite(values.sum(dtype=np.float64)) or np.isfinite(values).all():
                    return
            bad = tuple(int(i) for i in np.argwhere(~np.isfinite(values))[0])
            raise InputError(f"{path}: NaN or infinite value at index {bad}")

    return validate


def read_npy(path: Path, *, max_cells: int | None = None) -> MapData:
    """Read a ``.npy`` array of occupancy probabilities (1-3 D, values in [0, 1]).

    The values are checked in the file's own dtype (before the float64 copy), so a refused
    file never costs more than its own size twice over.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    array = read_npy_array(
        path,
        max_cells=resolve_max_cells(max_cells),
        validate=lambda values, offset: check_probabilities(values, path, "p(y=1|x)"),
    )
    if not 1 <= array.ndim <= 3:
        raise InputError(f"{path}: an occupancy map needs 1 to 3 dimensions, got shape {array.shape}")
    if array.size == 0:
        raise InputError(f"{path}: the grid is empty (shape {array.shape})")
    return MapData(occupancy=np.asarray(array, dtype=np.float64), source=str(path))


def read_npz(path: Path, *, max_cells: int | None = None) -> MapData:
    """Read a ``.npz`` archive with ``p_y_given_x`` (*grid, K), optional ``p_x`` (grid) and
    optional ``known`` (grid, bool: False for unobserved cells).

    The budget counts ``cells * (K - 1)`` values for ``p_y_given_x`` (a binary map counts its
    cells). Headers are checked before any member is inflated, and compressed members are
    checked piece by piece (checksum, length, values) before the arrays are built.
    """
    path = Path(path)
    budget = resolve_max_cells(max_cells)
    with NpzArchive(path) as archive:
        if "p_y_given_x" not in archive:
            raise InputError(
                f"{path}: the .npz needs an array 'p_y_given_x' of shape (*grid, K); it has {archive.names or 'none'}"
            )
        header = archive.header("p_y_given_x")
        shape = header.shape
        if not 2 <= len(shape) <= 4 or shape[-1] < 2 or 0 in shape:
            raise InputError(
                f"{path}: p_y_given_x must have shape (*grid, K) with 1 to 3 grid dimensions and K >= 2, got {shape}"
            )
        grid, n_classes = shape[:-1], shape[-1]
        cells = math.prod(grid)
        check_cells(path, (*grid, n_classes - 1), budget, what="p_y_given_x (its cells x (K - 1))")
        conditional = archive.read(
            "p_y_given_x",
            max_values=cells * n_classes,
            validate=_distributions(path, shape),
            row=n_classes,
        )
        p_x, known = _prior_and_known(archive, path, grid, "p_y_given_x's grid")
    return MapData(p_y_given_x=np.asarray(conditional, dtype=np.float64), p_x=p_x, source=str(path), known=known)


def _distributions(path: Path, shape):
    """Validator of flat pieces of p(y|x) (whole rows): values in [0, 1], rows summing to 1."""
    n_classes = shape[-1]

    def validate(values, offset):
        values = values.reshape(-1)
        check_probabilities(values, path, "p_y_given_x", offset=offset, shape=shape)
        sums = values.reshape(-1, n_classes).sum(axis=1, dtype=np.float64) if values.size % n_classes == 0 else None
        if sums is None:
            return
        off = np.abs(sums - 1.0) > _ROW_SUM_ATOL
        if off.any():
            row = int(np.argmax(off))
            cell = tuple(int(i) for i in np.unravel_index(offset // n_classes + row, shape[:-1]))
            raise InputError(f"{path}: p_y_given_x at cell {cell} sums to {float(sums[row]):.9g}, not 1")

    return validate


def read_image(path: Path, *, max_cells: int | None = None) -> MapData:
    """Read a greyscale image; ``p(y=1|x) = 1 - v / vmax`` (dark = occupied).

    8-bit images use ``vmax = 255`` and 16-bit ones ``65535``; colour images are converted to
    luminance first. Image row 0 is array row 0. PNG, PGM/PPM, BMP and TIFF are read (see
    :func:`~ibtree.io.images.open_image`), within the cell budget whatever Pillow's own limit.
    """
    path = Path(path)
    with open_image(path, max_cells=max_cells) as image:
        if image.mode in ("I;16", "I;16B", "I;16L", "I"):
            values = np.asarray(image)
            vmax = 65535.0
        else:
            if image.mode != "L":
                image = image.convert("L")
            values = np.asarray(image)
            vmax = 255.0
    if values.min() < 0 or values.max() > vmax:
        raise InputError(f"{path}: pixel values outside [0, {vmax:g}]")
    occupancy = values.astype(np.float64)
    occupancy /= vmax
    np.subtract(1.0, occupancy, out=occupancy)  # 1 - v / vmax, without a second grid
    return MapData(occupancy=occupancy, source=str(path))


# -- several variables -------------------------------------------------------------------------
def read_npz_variables(
    path, names, *, max_cells: int | None = None
) -> tuple[dict, np.ndarray | None, np.ndarray | None]:
    """Read the named variables of a several-variable ``.npz``: one ``(*grid, K)`` array of
    ``p(v | x)`` per variable, optional ``p_x`` (grid) and ``known`` (grid, bool).

    Parameters
    ----------
    path : path-like
    names : sequence of str
        The arrays to read (the variables named on the command line).
    max_cells : int, optional
        The cell budget (:data:`ibtree.io.limits.DEFAULT_MAX_CELLS` by default), counting
        every value of every variable; checked before a member is inflated.

    Returns
    -------
    arrays : dict of str to ndarray of float64
        By name, in the order of ``names``. Their values are checked by
        :meth:`ibtree.Problem.from_variables`, not here (this layer knows nothing of problems).
    p_x : ndarray of float64 or None
    known : ndarray of bool or None
        None when absent or all True.

    Raises
    ------
    InputError
        The file is not a readable ``.npz``, a name is not an array of it, or ``p_x`` /
        ``known`` do not match the first variable's grid.
    """
    path = Path(path)
    budget = resolve_max_cells(max_cells)
    arrays = {}
    with NpzArchive(path) as archive:
        missing = [name for name in names if name not in archive]
        if missing:
            have = sorted(set(archive.names) - {"p_x", "known"})
            raise InputError(f"{path}: no array {missing[0]!r} for that variable; it has {have or 'none'}")
        grid = None
        for name in names:
            shape = archive.header(name).shape
            if not 2 <= len(shape) <= 4 or shape[-1] < 1 or 0 in shape:
                raise InputError(f"{path}: {name} must have shape (*grid, K) with 1 to 3 grid dimensions, got {shape}")
            grid = shape[:-1] if grid is None else grid
            check_cells(path, shape, budget, what=f"{name} (its cells x K)")
            values = archive.read(
                name,
                max_values=math.prod(shape),
                validate=lambda v, offset, name=name, shape=shape: check_probabilities(
                    v.reshape(-1), path, name, offset=offset, shape=shape
                ),
            )
            arrays[name] = np.asarray(values, dtype=np.float64)
        p_x, known = _prior_and_known(archive, path, grid, f"{names[0]!r}'s grid")
    return arrays, p_x, known


def _prior_and_known(archive, path: Path, grid, what: str):
    """The optional ``p_x`` (float64, checked weights) and ``known`` (bool; None when all
    True) members of an ``.npz``, each of shape ``grid`` (``what`` names where it came from)."""
    p_x = known = None
    for name in ("p_x", "known"):
        if name not in archive:
            continue
        member = archive.header(name)
        if member.shape != grid:
            raise InputError(f"{path}: {name} has shape {member.shape} but {what} is {grid}")
        if name == "known" and member.dtype != bool:
            raise InputError(f"{path}: 'known' must be a bool array, got dtype {member.dtype}")
        if name == "p_x":
            p_x = archive.read(
                "p_x",
                max_values=math.prod(grid),
                validate=lambda values, offset: check_weights(values, path, "p_x", offset=offset, shape=grid),
            )
        else:
            known = archive.read("known", max_values=math.prod(grid))
    if p_x is not None:
        p_x = np.asarray(p_x, dtype=np.float64)
    if known is not None:
        known = None if known.all() else np.ascontiguousarray(known)
    return p_x, known
