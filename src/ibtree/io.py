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
``.bt``                   OctoMap binary OcTree (3-D, needs the ``octomap``  ML only
                          extra), densified over its bounding box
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
import math
import os
import sys
import tempfile
import zipfile
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError
from .frame import Frame
from .problem import Problem

__all__ = [
    "MapData",
    "Frame",
    "read_map",
    "read_array",
    "read_npy",
    "read_npz",
    "read_image",
    "read_ros_map",
    "read_movingai",
    "read_octomap",
    "READERS",
    "UNKNOWN_POLICIES",
    "check_unknown",
]

#: What to do with unknown cells: ``"ignore"`` (p(x) = 0) or ``"uncertain"`` (p(y=1|x) = 0.5).
UNKNOWN_POLICIES = ("ignore", "uncertain")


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
    known : ndarray of bool, shape grid, or None
        False for cells nobody observed (ROS unknown pixels, OctoMap cells without a known
        voxel), under either unknown-space policy; None when every cell is known.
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
    known: np.ndarray | None = None

    @property
    def shape(self) -> tuple[int, ...]:
        """Grid shape."""
        if self.occupancy is not None:
            return tuple(self.occupancy.shape)
        return tuple(self.p_y_given_x.shape[:-1])

    @property
    def conditional(self) -> np.ndarray:
        """``p(y|x)`` of every cell, shape ``(*grid, K)`` (``[1 - p, p]`` for binary maps)."""
        if self.p_y_given_x is not None:
            return self.p_y_given_x
        return np.stack([1.0 - self.occupancy, self.occupancy], axis=-1)

    def to_problem(self, prior=None) -> Problem:
        """Build the :class:`~ibtree.problem.Problem`.

        Parameters
        ----------
        prior : array_like, shape grid, optional
            A user prior; it multiplies the map's own weights ``p_x`` when both exist. It
            changes weights only: a known cell stays known where the prior is 0 (or
            underflows), and an unknown cell stays unknown.

        Returns
        -------
        Problem
            With ``known`` the map's own mask.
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
            return Problem.from_occupancy(self.occupancy, prior=weights, known=self.known)
        return Problem.from_conditional(self.p_y_given_x, prior=weights, known=self.known)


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
        raise InputError(f"{path}: cannot read .npy file ({_first_line(error)})") from None
    except (OSError, EOFError) as error:
        raise InputError(f"{path}: cannot read .npy file ({_first_line(error)})") from None
    if not isinstance(array, np.ndarray):
        raise InputError(f"{path}: not a .npy array")
    _check_numeric(array, path)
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
        raise InputError(f"{path}: cannot read .npz archive ({_first_line(error)})") from None
    _check_numeric(conditional, path, "p_y_given_x")
    if p_x is not None:
        _check_numeric(p_x, path, "p_x")
        if conditional.ndim >= 1 and p_x.shape != conditional.shape[:-1]:
            raise InputError(
                f"{path}: p_x has shape {p_x.shape} but p_y_given_x's grid is {conditional.shape[:-1]}"
            )
        p_x = np.asarray(p_x, dtype=np.float64)
    if known is not None:
        if known.dtype != bool or (conditional.ndim >= 1 and known.shape != conditional.shape[:-1]):
            raise InputError(
                f"{path}: 'known' must be a bool array of the grid's shape {conditional.shape[:-1]}, "
                f"got {known.dtype} of shape {known.shape}"
            )
        known = None if known.all() else known
    return MapData(
        p_y_given_x=np.asarray(conditional, dtype=np.float64), p_x=p_x, source=str(path), known=known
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


# -- ROS map_server ---------------------------------------------------------------------------
#: Keys a map_server YAML must have (``mode`` is optional and defaults to ``trinary``).
ROS_REQUIRED_KEYS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")
ROS_MODES = ("trinary", "scale", "raw")


def read_ros_map(path: Path, *, unknown: str = "ignore") -> MapData:
    """Read a ROS map_server / nav2 map: a YAML file and the image it names.

    Parameters
    ----------
    path : Path
        The YAML file. Its ``image`` is relative to the YAML's folder unless absolute.
    unknown : {"ignore", "uncertain"}, optional
        Unknown cells get ``p(x) = 0`` (``"ignore"``, the default) or
        ``p(y=1|x) = 0.5`` with their full weight (``"uncertain"``).

    Returns
    -------
    MapData
        ``occupancy`` of shape (height, width) in image order (row 0 = top of the map),
        ``p_x`` (None when nothing is unknown), ``known`` (False on unknown pixels under
        either policy; None when nothing is unknown), ``frame`` with ``image_rows=True`` and the
        YAML's resolution, ``origin[:2]`` and yaw, ``meta`` with the YAML's fields and the
        counts of occupied, free and unknown cells.

    Notes
    -----
    The pixel semantics are nav2's ``map_io`` (which agrees with ROS 1 map_server for
    trinary). With ``shade`` the mean of the R, G, B channels over the maximum value (the
    grey value of a greyscale image) and ``occ = 1 - shade`` (``shade`` if ``negate``):

    * ``trinary`` (default): occupied (``p(y=1|x) = 1``) if ``occ > occupied_thresh``, free
      (0) if ``occ < free_thresh``, unknown otherwise. An alpha channel is averaged in as a
      fourth channel, as nav2 does.
    * ``scale``: transparent pixels (alpha below opaque) are unknown; occupied and free as
      in trinary; in between ``p(y=1|x) = (occ - free_thresh) / (occupied_thresh -
      free_thresh)``. nav2 rounds this to whole percent for its int8 message; it is kept
      unrounded here (at most 0.005 apart).
    * ``raw``: ``v = round(255 * shade)``; ``0 <= v <= 100`` means ``p(y=1|x) = v / 100``,
      anything above is unknown. ``negate`` and the thresholds do not apply (as in nav2).

    The yaw is not applied to coordinates (map_server does not rotate the grid either).
    """
    document = _load_yaml(path)
    missing = [key for key in ROS_REQUIRED_KEYS if key not in document]
    if missing:
        raise InputError(f"{path}: map YAML is missing {', '.join(repr(k) for k in missing)}")
    image_name = document["image"]
    if not isinstance(image_name, str) or not image_name.strip():
        raise InputError(f"{path}: 'image' must be a file name, got {image_name!r}")
    resolution = _yaml_number(document, "resolution", path)
    if not resolution > 0:
        raise InputError(f"{path}: 'resolution' must be > 0, got {resolution!r}")
    origin = document["origin"]
    if not isinstance(origin, list) or len(origin) != 3:
        raise InputError(f"{path}: 'origin' must be a list [x, y, yaw], got {origin!r}")
    origin = [_as_yaml_float(value, "origin", path) for value in origin]
    negate = document["negate"]
    if isinstance(negate, bool):
        negate = int(negate)
    if negate not in (0, 1) or isinstance(negate, float):
        raise InputError(f"{path}: 'negate' must be 0 or 1, got {negate!r}")
    occupied_thresh = _yaml_number(document, "occupied_thresh", path)
    free_thresh = _yaml_number(document, "free_thresh", path)
    if not 0.0 <= free_thresh <= occupied_thresh <= 1.0:
        raise InputError(
            f"{path}: thresholds need 0 <= free_thresh <= occupied_thresh <= 1, got "
            f"free_thresh {free_thresh:g}, occupied_thresh {occupied_thresh:g}"
        )
    mode = document.get("mode", "trinary")
    if mode not in ROS_MODES:
        raise InputError(f"{path}: 'mode' must be one of {', '.join(ROS_MODES)}, got {mode!r}")
    check_unknown(unknown)

    image_path = Path(image_name)
    if not image_path.is_absolute():
        image_path = path.parent / image_path
    if not image_path.is_file():
        raise InputError(f"{path}: its image {str(image_path)!r} does not exist")
    shade, alpha = _read_ros_image(image_path)
    settings = dict(
        mode=mode, negate=negate, occupied_thresh=occupied_thresh, free_thresh=free_thresh,
        unknown=unknown,
    )
    if shade.dtype == np.uint8 and (alpha is None or alpha.dtype == np.uint8):
        # 8-bit pixels: decode the 256 grey levels (x 256 alpha levels) once, then look up.
        levels = np.arange(256, dtype=np.float64) / 255.0
        if alpha is None:
            table, known_table = _ros_decode(levels, None, **settings)
            occupancy, known = table[shade], known_table[shade]
        else:
            table, known_table = _ros_decode(levels[:, None], levels[None, :], **settings)
            occupancy, known = table[shade, alpha], known_table[shade, alpha]
    else:
        occupancy, known = _ros_decode(shade, alpha, **settings)
    n_unknown = int(known.size - np.count_nonzero(known))
    occupancy, p_x = _apply_unknown(occupancy, known, unknown, path)
    meta = {
        "format": "ros",
        "image": str(image_path),
        "mode": mode,
        "negate": negate,
        "occupied_thresh": occupied_thresh,
        "free_thresh": free_thresh,
        "origin": origin,
        "unknown": unknown,
        "n_unknown": n_unknown,
    }
    frame = Frame(
        resolution=resolution,
        origin=(origin[0], origin[1]),
        yaw=origin[2],
        image_rows=True,
        shape=tuple(occupancy.shape),
    )
    known_mask = None if n_unknown == 0 else np.array(known, dtype=bool)
    return MapData(occupancy=occupancy, p_x=p_x, frame=frame, source=str(path), meta=meta, known=known_mask)


def _load_yaml(path: Path) -> dict:
    import yaml

    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text (UTF-8) YAML file") from None
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as error:
        where = getattr(error, "problem_mark", None)
        at = f" at line {where.line + 1}, column {where.column + 1}" if where is not None else ""
        problem = getattr(error, "problem", None) or _first_line(error)
        raise InputError(f"{path}: malformed YAML{at} ({problem})") from None
    if not isinstance(document, dict):
        raise InputError(f"{path}: a map YAML must be a mapping of keys, got {type(document).__name__}")
    return document


def _as_yaml_float(value, key: str, path: Path) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{path}: {key!r} must be finite numbers, got {value!r}")
    return float(value)


def _yaml_number(document: dict, key: str, path: Path) -> float:
    return _as_yaml_float(document[key], key, path)


def _read_ros_image(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """The pixels as ``(shade, alpha)``: the mean of R, G, B and the alpha channel (or None).

    8-bit greyscale images (with or without alpha) come back as uint8 arrays of pixel values
    (shade ``v / 255``); everything else as float64 arrays in [0, 1].
    """
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as image:
            image.load()
            mode = image.mode
            if mode in ("I;16", "I;16B", "I;16L", "I"):
                values = np.asarray(image, dtype=np.float64) / 65535.0
                return np.clip(values, 0.0, 1.0), None
            if mode == "L" and "transparency" not in image.info:
                return np.asarray(image, dtype=np.uint8), None
            if mode == "1":
                return np.asarray(image.convert("L"), dtype=np.uint8), None
            if mode == "LA" or (mode == "L" and "transparency" in image.info):
                array = np.asarray(image.convert("LA"), dtype=np.uint8)
                return array[..., 0].copy(), array[..., 1].copy()
            has_alpha = "A" in mode or "transparency" in image.info
            array = np.asarray(image.convert("RGBA" if has_alpha else "RGB"), dtype=np.float64) / 255.0
    except UnidentifiedImageError:
        raise InputError(f"{path}: not an image Pillow can read") from None
    except (OSError, ValueError, SyntaxError) as error:
        raise InputError(f"{path}: truncated or corrupt image ({_first_line(error)})") from None
    shade = array[..., :3].mean(axis=-1)
    return shade, (array[..., 3] if has_alpha else None)


def _ros_decode(shade, alpha, *, mode, negate, occupied_thresh, free_thresh, unknown):
    """nav2's pixel semantics (see :func:`read_ros_map`) on arrays that broadcast.

    Returns ``(occupancy, known)``; unknown entries already hold the policy's value (0 for
    ``"ignore"``, where ``p(x) = 0`` makes it irrelevant, 0.5 for ``"uncertain"``).
    """
    shade = np.asarray(shade, dtype=np.float64)
    shape = np.broadcast_shapes(shade.shape, () if alpha is None else np.shape(alpha))
    if mode == "raw":
        value = np.rint(shade * 255.0)
        known = value <= 100.0
        occupancy = value / 100.0
    else:
        if mode == "trinary" and alpha is not None:
            shade = (3.0 * shade + alpha) / 4.0  # nav2 averages alpha in as a fourth channel
        occ = shade if negate else 1.0 - shade
        occupied = occ > occupied_thresh
        free = occ < free_thresh
        if mode == "trinary":
            known = occupied | free
            occupancy = occupied.astype(np.float64)
        else:
            known = np.ones(shape, dtype=bool) if alpha is None else alpha >= 1.0
            span = occupied_thresh - free_thresh
            between = np.clip((occ - free_thresh) / span, 0.0, 1.0) if span > 0 else occ
            occupancy = np.where(occupied, 1.0, np.where(free, 0.0, between))
    known = np.broadcast_to(known, shape)
    occupancy = np.where(known, np.broadcast_to(occupancy, shape), 0.5 if unknown == "uncertain" else 0.0)
    return occupancy, known


def check_unknown(unknown: str) -> None:
    """Raise :class:`InputError` unless ``unknown`` is one of :data:`UNKNOWN_POLICIES`.

    >>> check_unknown("ignore")
    """
    if unknown not in UNKNOWN_POLICIES:
        raise InputError(f"unknown: expected one of {', '.join(UNKNOWN_POLICIES)}, got {unknown!r}")


def _apply_unknown(occupancy, known, unknown: str, path: Path):
    """``(occupancy, p_x)`` under the unknown-space policy (``p_x`` None when all count).

    ``occupancy`` must already hold the policy's value on unknown cells.
    """
    if unknown == "uncertain" or known.all():
        return occupancy, None
    if not known.any():
        raise InputError(
            f"{path}: every cell is unknown; nothing to abstract (try --unknown uncertain)"
        )
    return occupancy, known.astype(np.float64)


# -- MovingAI -------------------------------------------------------------------------------
#: Passable terrain of the MovingAI octile format; everything else listed is an obstacle.
MOVINGAI_FREE = b".GS"
MOVINGAI_OCCUPIED = b"@OTW"


def read_movingai(path: Path) -> MapData:
    r"""Read a MovingAI ``.map`` (octile) grid: ``. G S`` free, ``@ O T W`` occupied.

    The header is ``type octile``, ``height H``, ``width W``, ``map``, then H rows of W
    characters. Returns ``occupancy`` of shape (H, W) with values 0 and 1, row 0 the first
    row of the file (MovingAI's y = 0, the top). There is no metric frame (``frame`` is None);
    MovingAI's ``(x, y)`` is ``(column, row)``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "tiny.map"
    >>> _ = path.write_text("type octile\nheight 2\nwidth 3\nmap\n.@.\nTGS\n")
    >>> read_movingai(path).occupancy
    array([[0., 1., 0.],
           [1., 0., 0.]])
    """
    try:
        lines = path.read_bytes().replace(b"\r\n", b"\n").split(b"\n")
    except OSError as error:
        raise InputError(f"{path}: cannot read ({error.strerror})") from None
    header = [line.strip() for line in lines[:4]]
    if len(header) < 4 or header[0] != b"type octile" or header[3] != b"map":
        raise InputError(
            f"{path}: not a MovingAI octile map (the header must be 'type octile', "
            f"'height H', 'width W', 'map')"
        )
    sizes = {}
    for line, key in zip(header[1:3], (b"height", b"width")):
        parts = line.split()
        if len(parts) != 2 or parts[0] != key or not parts[1].isdigit() or int(parts[1]) == 0:
            raise InputError(
                f"{path}: header line {line.decode('ascii', 'replace')!r} should be "
                f"'{key.decode()} N' with N >= 1"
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
            raise InputError(
                f"{path}: row {number} has {len(row)} characters, the header says width {width}"
            )
    grid = np.frombuffer(b"".join(rows), dtype=np.uint8).reshape(height, width)
    table = np.full(256, -1, dtype=np.int8)
    table[np.frombuffer(MOVINGAI_FREE, dtype=np.uint8)] = 0
    table[np.frombuffer(MOVINGAI_OCCUPIED, dtype=np.uint8)] = 1
    codes = table[grid]
    if (codes < 0).any():
        row, column = (int(i) for i in np.argwhere(codes < 0)[0])
        character = chr(grid[row, column])
        raise InputError(
            f"{path}: unknown terrain {character!r} at row {row}, column {column} "
            f"(expected one of . G S @ O T W)"
        )
    return MapData(
        occupancy=codes.astype(np.float64),
        source=str(path),
        meta={"format": "movingai", "height": height, "width": width},
    )


# -- OctoMap --------------------------------------------------------------------------------
OCTOMAP_HEADER = b"# Octomap OcTree binary file"


def read_octomap(path: Path, *, unknown: str = "ignore", depth: int | None = None) -> MapData:
    """Read an OctoMap binary OcTree (``.bt``) as a dense 3-D grid (needs ``pyoctomap``).

    Parameters
    ----------
    path : Path
    unknown : {"ignore", "uncertain"}, optional
        Voxels the tree does not know get ``p(x) = 0`` (default) or ``p(y=1|x) = 0.5``.
    depth : int, optional
        OctoMap tree level to densify at, 1 to the tree depth (16): cells have edge
        ``2**(16 - depth) * resolution``. Default: the finest (the file's resolution).

    Returns
    -------
    MapData
        ``occupancy`` of shape (nx, ny, nz), array axes (x, y, z), over the bounding box of
        the known voxels (aligned to the cell size); ``frame`` with ``origin`` the box's
        minimum corner and no flip; ``p_x`` the known fraction of every cell; ``known``
        False for the cells without any known voxel (under either policy).

    Notes
    -----
    ``.bt`` files store maximum-likelihood occupancy only (each leaf is free or occupied;
    the probabilities are not kept). At the finest depth every cell is one voxel: 1 if
    occupied, 0 if free, unknown otherwise. A coarser cell aggregates the voxels it holds
    exactly as the tree's own levels do: ``p(y=1|x)`` is the occupied fraction of its known
    volume and ``p(x)`` is proportional to the known volume (``unknown="ignore"``), or unknown
    volume counts as ``p(y=1|x) = 0.5`` with full weight (``"uncertain"``).
    """
    check_unknown(unknown)
    expected_size, _resolution = _check_octomap_header(path)
    try:
        import pyoctomap
    except ImportError:
        raise InputError(
            f"{path}: reading OctoMap .bt files needs pyoctomap: pip install 'ibtree[octomap]'"
        ) from None
    tree = pyoctomap.OcTree(0.1)
    with _captured_native_output() as captured:
        ok = tree.readBinary(str(path))
    if not ok or tree.size() != expected_size:
        message = " ".join(captured.text().replace("ERROR:", " ").split()) or "the binding refused it"
        raise InputError(f"{path}: corrupt OctoMap file ({message})")
    resolution = float(tree.getResolution())
    tree_depth = int(tree.getTreeDepth())
    if depth is None:
        depth = tree_depth
    if isinstance(depth, bool) or not isinstance(depth, (int, np.integer)) or not 1 <= depth <= tree_depth:
        raise InputError(f"depth: expected an integer from 1 to {tree_depth}, got {depth!r}")
    depth = int(depth)

    centres, sizes, occupied = [], [], []
    for leaf in tree.begin_leafs():
        centres.append(leaf.getCoordinate())
        sizes.append(leaf.getDepth())
        occupied.append(tree.isNodeOccupied(leaf.current_node))
    if not centres:
        raise InputError(f"{path}: the OctoMap has no known voxels")
    centres = np.asarray(centres, dtype=np.float64)
    leaf_depth = np.asarray(sizes, dtype=np.int64)
    occupied = np.asarray(occupied, dtype=bool)
    # Leaf edges in keys (finest voxels) and lower-corner keys relative to the tree centre.
    edge = np.left_shift(1, tree_depth - leaf_depth)
    lower_key = np.rint(centres / resolution - edge[:, None] / 2.0).astype(np.int64)

    cell = 1 << (tree_depth - depth)
    low = np.floor_divide(lower_key.min(axis=0), cell)
    high = -np.floor_divide(-(lower_key + edge[:, None]).max(axis=0), cell)
    shape = tuple(int(v) for v in high - low)
    known_volume = np.zeros(int(np.prod(shape)), dtype=np.float64)
    occupied_volume = np.zeros_like(known_volume)
    for size in np.unique(edge):
        chosen = edge == size
        per_axis = max(int(size) // cell, 1)
        fraction = (min(int(size), cell) / cell) ** 3
        start = np.floor_divide(lower_key[chosen], cell) - low
        steps = np.stack(
            np.meshgrid(*[np.arange(per_axis)] * 3, indexing="ij"), axis=-1
        ).reshape(-1, 3)
        index = (start[:, None, :] + steps[None, :, :]).reshape(-1, 3)
        flat = np.ravel_multi_index(tuple(index.T), shape)
        weights = np.full(flat.shape, fraction)
        known_volume += np.bincount(flat, weights=weights, minlength=known_volume.size)
        occupied_weights = np.repeat(occupied[chosen], steps.shape[0]) * fraction
        occupied_volume += np.bincount(flat, weights=occupied_weights, minlength=known_volume.size)
    known_volume = np.minimum(known_volume, 1.0).reshape(shape)
    occupied_volume = np.minimum(occupied_volume.reshape(shape), known_volume)
    if unknown == "uncertain":
        occupancy = occupied_volume + 0.5 * (1.0 - known_volume)
        p_x = None
    else:
        occupancy = np.zeros(shape)
        np.divide(occupied_volume, known_volume, out=occupancy, where=known_volume > 0)
        p_x = None if (known_volume == 1.0).all() else known_volume
    occupancy = np.clip(occupancy, 0.0, 1.0)
    frame = Frame(
        resolution=resolution * cell,
        origin=tuple(float(v) for v in low * cell * resolution),
        shape=shape,
    )
    meta = {
        "format": "octomap",
        "tree_depth": tree_depth,
        "depth": depth,
        "voxel_resolution": resolution,
        "n_leaves": int(occupied.size),
        "n_occupied_leaves": int(occupied.sum()),
        "unknown": unknown,
    }
    seen = known_volume > 0
    known = None if seen.all() else seen
    return MapData(occupancy=occupancy, p_x=p_x, frame=frame, source=str(path), meta=meta, known=known)


def _check_octomap_header(path: Path) -> tuple[int, float]:
    """Validate the ``.bt`` header ourselves (clear messages); returns ``(size, res)``."""
    with open(path, "rb") as handle:
        head = handle.read(4096)
    if not head.startswith(OCTOMAP_HEADER):
        raise InputError(f"{path}: not an OctoMap binary file (first line is not {OCTOMAP_HEADER.decode()!r})")
    fields = {}
    for line in head.split(b"\n")[1:]:
        line = line.strip()
        if line == b"data":
            break
        if not line or line.startswith(b"#"):
            continue
        key, _, value = line.partition(b" ")
        fields[key] = value.strip()
    else:
        raise InputError(f"{path}: truncated OctoMap header (no 'data' line)")
    if fields.get(b"id") != b"OcTree":
        found = fields.get(b"id", b"none").decode("ascii", "replace")
        raise InputError(f"{path}: the .bt holds tree type {found!r}; only OcTree is supported")
    try:
        size = int(fields[b"size"])
        resolution = float(fields[b"res"])
    except (KeyError, ValueError):
        raise InputError(f"{path}: OctoMap header needs 'size N' and 'res R' lines") from None
    if size < 0 or not (math.isfinite(resolution) and resolution > 0):
        raise InputError(f"{path}: OctoMap header has size {size} and res {resolution!r}")
    return size, resolution


class _Captured:
    """What native code printed; :meth:`text` is filled in when the capture ends."""

    def __init__(self) -> None:
        self._text = ""

    def text(self) -> str:
        return self._text


@contextmanager
def _captured_native_output():
    """Collect what native code prints on file descriptors 1 and 2 (OctoMap's errors)."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, ValueError, OSError):
            pass
    captured = _Captured()
    with tempfile.TemporaryFile() as sink:
        saved = [os.dup(1), os.dup(2)]
        try:
            os.dup2(sink.fileno(), 1)
            os.dup2(sink.fileno(), 2)
            yield captured
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for descriptor in saved:
                os.close(descriptor)
            sink.seek(0)
            captured._text = sink.read(4096).decode("utf-8", "replace")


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
}


def read_map(path, *, unknown: str = "ignore", depth: int | None = None) -> MapData:
    """Read a map, choosing the reader by file extension.

    Parameters
    ----------
    path : str or Path
    unknown : {"ignore", "uncertain"}, optional
        Unknown space in formats that have it (ROS, OctoMap): ``p(x) = 0`` or
        ``p(y=1|x) = 0.5``. Formats without unknown space ignore it.
    depth : int, optional
        OctoMap only: the tree depth to densify at (see :func:`read_octomap`).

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
    accepted = inspect.signature(reader).parameters
    options = {}
    if "unknown" in accepted:
        options["unknown"] = unknown
    if depth is not None:
        if "depth" not in accepted:
            raise InputError(f"{path}: --depth applies to OctoMap .bt files only")
        options["depth"] = depth
    return reader(path, **options)


def _check_numeric(array: np.ndarray, path: Path, name: str = "array") -> None:
    if array.dtype == object or not (np.issubdtype(array.dtype, np.number) or array.dtype == bool):
        raise InputError(f"{path}: {name} is not numeric (dtype {array.dtype})")


def _first_line(error: BaseException) -> str:
    text = str(error).strip().splitlines()
    return text[0] if text else type(error).__name__
