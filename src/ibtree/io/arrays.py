"""Numpy arrays and images in: ``.npy`` occupancy, ``.npz`` class distributions, greyscale images."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from ..errors import InputError
from .mapdata import MapData, check_numeric, first_line

__all__ = ["read_array", "read_image", "read_npy", "read_npz", "read_npz_variables"]


def read_array(path) -> np.ndarray:
    """Read one numeric ``.npy`` array (no pickled objects) as float64.

    Raises :class:`~ibtree.errors.InputError` for a missing, corrupt or non-numeric file.
    Used for occupancy maps and for ``--prior PRIOR.npy``.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    try:
        array = np.load(path, allow_pickle=False)
    except ValueError as error:
        if "pickle" in str(error):
            raise InputError(f"{path}: holds Python objects, not a numeric array") from None
        raise InputError(f"{path}: cannot read .npy file ({first_line(error)})") from None
    except (OSError, EOFError) as error:
        raise InputError(f"{path}: cannot read .npy file ({first_line(error)})") from None
    if not isinstance(array, np.ndarray):
        raise InputError(f"{path}: not a .npy array")
    check_numeric(array, path)
    return np.asarray(array, dtype=np.float64)


def read_npy(path: Path) -> MapData:
    """Read a ``.npy`` array of occupancy probabilities (1-3 D, values in [0, 1])."""
    return MapData(occupancy=read_array(path), source=str(path))


def read_npz(path: Path) -> MapData:
    """Read a ``.npz`` archive with ``p_y_given_x`` (*grid, K), optional ``p_x`` (grid) and
    optional ``known`` (grid, bool: False for unobserved cells)."""
    try:
        with np.load(path, allow_pickle=False) as archive:
            names = set(archive.files)
            if "p_y_given_x" not in names:
                raise InputError(
                    f"{path}: the .npz needs an array 'p_y_given_x' of shape (*grid, K); "
                    f"it has {sorted(names) or 'none'}"
                )
            conditional = archive["p_y_given_x"]
            p_x = archive["p_x"] if "p_x" in names else None
            known = archive["known"] if "known" in names else None
    except InputError:
        raise
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as error:
        raise InputError(f"{path}: cannot read .npz archive ({first_line(error)})") from None
    check_numeric(conditional, path, "p_y_given_x")
    if p_x is not None:
        check_numeric(p_x, path, "p_x")
        if conditional.ndim >= 1 and p_x.shape != conditional.shape[:-1]:
            raise InputError(f"{path}: p_x has shape {p_x.shape} but p_y_given_x's grid is {conditional.shape[:-1]}")
        p_x = np.asarray(p_x, dtype=np.float64)
    if known is not None:
        if known.dtype != bool or (conditional.ndim >= 1 and known.shape != conditional.shape[:-1]):
            raise InputError(
                f"{path}: 'known' must be a bool array of the grid's shape {conditional.shape[:-1]}, "
                f"got {known.dtype} of shape {known.shape}"
            )
        known = None if known.all() else known
    return MapData(p_y_given_x=np.asarray(conditional, dtype=np.float64), p_x=p_x, source=str(path), known=known)


def read_image(path: Path) -> MapData:
    """Read a greyscale image; ``p(y=1|x) = 1 - v / vmax`` (dark = occupied).

    8-bit images use ``vmax = 255`` and 16-bit ones ``65535``; colour images are converted to
    luminance first. Image row 0 is array row 0.
    """
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as image:
            image.load()
            if image.mode in ("I;16", "I;16B", "I;16L", "I"):
                values = np.asarray(image, dtype=np.float64)
                vmax = 65535.0
            else:
                if image.mode != "L":
                    image = image.convert("L")
                values = np.asarray(image, dtype=np.float64)
                vmax = 255.0
    except UnidentifiedImageError:
        raise InputError(f"{path}: not an image Pillow can read") from None
    except (OSError, ValueError, SyntaxError) as error:
        raise InputError(f"{path}: truncated or corrupt image ({first_line(error)})") from None
    if values.min() < 0 or values.max() > vmax:
        raise InputError(f"{path}: pixel values outside [0, {vmax:g}]")
    return MapData(occupancy=1.0 - values / vmax, source=str(path))


# -- several variables -------------------------------------------------------------------------
def read_npz_variables(path, names) -> tuple[dict, np.ndarray | None, np.ndarray | None]:
    """Read the named variables of a several-variable ``.npz``: one ``(*grid, K)`` array of
    ``p(v | x)`` per variable, optional ``p_x`` (grid) and ``known`` (grid, bool).

    Parameters
    ----------
    path : path-like
    names : sequence of str
        The arrays to read (the variables named on the command line).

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
    try:
        with np.load(path, allow_pickle=False) as archive:
            files = set(archive.files)
            missing = [name for name in names if name not in files]
            if missing:
                have = sorted(files - {"p_x", "known"})
                raise InputError(f"{path}: no array {missing[0]!r} for that variable; it has {have or 'none'}")
            arrays = {name: archive[name] for name in names}
            p_x = archive["p_x"] if "p_x" in files else None
            known = archive["known"] if "known" in files else None
    except InputError:
        raise
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as error:
        raise InputError(f"{path}: cannot read .npz archive ({first_line(error)})") from None
    for name, array in arrays.items():
        check_numeric(array, path, name)
        arrays[name] = np.asarray(array, dtype=np.float64)
    grid = next(iter(arrays.values())).shape[:-1] if arrays else None
    if p_x is not None:
        check_numeric(p_x, path, "p_x")
        if grid is not None and p_x.shape != grid:
            raise InputError(f"{path}: p_x has shape {p_x.shape} but {names[0]!r} has the grid {grid}")
        p_x = np.asarray(p_x, dtype=np.float64)
    if known is not None:
        if known.dtype != bool or (grid is not None and known.shape != grid):
            raise InputError(f"{path}: 'known' must be a bool array of the grid's shape {grid}, "
                             f"got {known.dtype} of shape {known.shape}")
        known = None if known.all() else known
    return arrays, p_x, known
