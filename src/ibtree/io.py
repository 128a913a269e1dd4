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
========================  ================================================  ==========
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError
from .problem import Problem

__all__ = ["MapData", "Frame", "read_map", "read_npy", "read_npz", "read_image", "READERS"]


@dataclass(frozen=True)
class Frame:
    """Placement of the grid in a metric map frame.

    Attributes
    ----------
    resolution : float
        Cell edge length in metres.
    origin : tuple of float
        Map-frame coordinates (metres) of the lower corner of the grid on every axis, in
        (x, y[, z]) order.
    """

    resolution: float
    origin: tuple[float, ...]


@dataclass(frozen=True, eq=False)
class MapData:
    """A map read from a file.

    Exactly one of ``occupancy`` and ``p_y_given_x`` is set.

    Attributes
    ----------
    occupancy : ndarray of float64, shape grid, or None
        p(y=1|x) for binary maps.
    p_y_given_x : ndarray of float64, shape (*grid, K), or None
        Class distributions for K-class maps.
    p_x : ndarray of float64, shape grid, or None
        Weights the map itself puts on cells (e.g. 0 on unknown space); None for uniform.
    frame : Frame or None
        Map frame, for formats that carry one.
    source : str
        Where the map came from (for messages).
    meta : dict
        Format-specific extras (kept for writers that round-trip the format).
    """

    occupancy: np.ndarray | None = None
    p_y_given_x: np.ndarray | None = None
    p_x: np.ndarray | None = None
    frame: Frame | None = None
    source: str = ""
    meta: dict = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, ...]:
        """Grid shape."""
        if self.occupancy is not None:
            return tuple(self.occupancy.shape)
        return tuple(self.p_y_given_x.shape[:-1])

    def to_problem(self, prior=None) -> Problem:
        """Build the :class:`~ibtree.problem.Problem`.

        Parameters
        ----------
        prior : array_like, shape grid, optional
            A user prior; it multiplies the map's own weights ``p_x`` when both exist.

        Returns
        -------
        Problem
        """
        weights = self.p_x
        if prior is not None:
            prior = np.asarray(prior, dtype=np.float64)
            if prior.shape != self.shape:
                raise InputError(
                    f"prior: shape {prior.shape} does not match the map {self.source!r} of shape {self.shape}"
                )
            weights = prior if weights is None else weights * prior
            if weights.sum() <= 0 and prior.sum() > 0 and prior.min() >= 0:
                raise InputError(
                    f"prior: puts no mass on the cells that {self.source!r} weights (product is all zero)"
                )
        if self.occupancy is not None:
            return Problem.from_occupancy(self.occupancy, prior=weights)
        return Problem.from_conditional(self.p_y_given_x, prior=weights)


def read_npy(path: Path) -> MapData:
    """Read a ``.npy`` array of occupancy probabilities (1-3 D, values in [0, 1])."""
    try:
        array = np.load(path, allow_pickle=False)
    except ValueError as error:
        raise InputError(f"{path}: not a numeric .npy array ({_first_line(error)})") from None
    except (OSError, EOFError) as error:
        raise InputError(f"{path}: cannot read .npy file ({_first_line(error)})") from None
    if not isinstance(array, np.ndarray):
        raise InputError(f"{path}: not a .npy array")
    _check_numeric(array, path)
    return MapData(occupancy=np.asarray(array, dtype=np.float64), source=str(path))


def read_npz(path: Path) -> MapData:
    """Read a ``.npz`` archive with ``p_y_given_x`` (*grid, K) and optional ``p_x`` (grid)."""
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
    except InputError:
        raise
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as error:
        raise InputError(f"{path}: cannot read .npz archive ({_first_line(error)})") from None
    _check_numeric(conditional, path, "p_y_given_x")
    if p_x is not None:
        _check_numeric(p_x, path, "p_x")
        if conditional.ndim >= 1 and p_x.shape != conditional.shape[:-1]:
            raise InputError(
                f"{path}: p_x has shape {p_x.shape} but p_y_given_x's grid is {conditional.shape[:-1]}"
            )
        p_x = np.asarray(p_x, dtype=np.float64)
    return MapData(
        p_y_given_x=np.asarray(conditional, dtype=np.float64), p_x=p_x, source=str(path)
    )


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
        raise InputError(f"{path}: truncated or corrupt image ({_first_line(error)})") from None
    if values.min() < 0 or values.max() > vmax:
        raise InputError(f"{path}: pixel values outside [0, {vmax:g}]")
    return MapData(occupancy=1.0 - values / vmax, source=str(path))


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
}


def read_map(path) -> MapData:
    """Read a map, choosing the reader by file extension.

    Parameters
    ----------
    path : str or Path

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
    return reader(path)


def _check_numeric(array: np.ndarray, path: Path, name: str = "array") -> None:
    if array.dtype == object or not (np.issubdtype(array.dtype, np.number) or array.dtype == bool):
        raise InputError(f"{path}: {name} is not numeric (dtype {array.dtype})")


def _first_line(error: BaseException) -> str:
    text = str(error).strip().splitlines()
    return text[0] if text else type(error).__name__
