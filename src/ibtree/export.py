"""Writers: abstractions out as JSON, GeoJSON and ROS maps, all-or-nothing.

Every writer goes through :class:`StagedOutputs`, which writes each file beside its target
under a temporary name and renames them all only when every one was written: a failure
leaves no partial output.

=========================  ==============================================  ============
writer                     content                                         lossless
=========================  ==============================================  ============
:func:`abstraction_document`  leaves, metrics, map frame and leaf boxes      yes
:func:`geojson_document`   one Polygon per leaf (2-D), map-frame metres     the boxes
:func:`write_ros_map`      full-resolution map_server map (YAML + PGM)      p to 1 %
=========================  ==============================================  ============

Maps without a metric frame (MovingAI, ``.npy``, plain images) are placed with
:func:`cell_frame`: 1 unit per cell, origin at the lower-left corner of the grid, row 0 at
the top (image order), so GeoJSON and ROS exports are upright.
"""

from __future__ import annotations

import math
import os
import secrets
from pathlib import Path

import numpy as np

from .abstraction import Abstraction
from .errors import InputError
from .io import Frame
from .path import BetaPath

__all__ = [
    "StagedOutputs",
    "abstraction_document",
    "write_abstraction",
    "geojson_document",
    "path_document",
    "ros_map_image",
    "write_ros_map",
    "cell_frame",
    "json_number",
    "ABSTRACTION_FORMAT",
    "PATH_FORMAT",
    "ROS_RAW_UNKNOWN",
]

ABSTRACTION_FORMAT = "ibtree.abstraction/1"
PATH_FORMAT = "ibtree.path/1"


def json_number(value: float) -> float | None:
    """A float for JSON: ``None`` for inf or NaN (JSON has no such numbers).

    >>> json_number(1.5), json_number(float("inf"))
    (1.5, None)
    """
    value = float(value)
    return value if math.isfinite(value) else None


def abstraction_document(abstraction: Abstraction, frame: Frame | None = None) -> dict:
    """The ``ibtree.abstraction/1`` JSON document of an abstraction.

    Parameters
    ----------
    abstraction : Abstraction
    frame : Frame, optional
        The map frame of the input (e.g. ``MapData.frame``). When given, the document also
        holds ``"frame"`` (:meth:`~ibtree.io.Frame.to_document`) and ``"leaf_boxes"``.

    Returns
    -------
    dict
        ``{"format", "algorithm", "beta" (None for inf), "shape", "depth", "leaves"
        (sorted rows [level, i0, ...]), "metrics": {I_TX, I_TY, I_XY, H_X, lagrangian,
        n_leaves, n_cells}}``, measures in bits. With a frame, ``"leaf_boxes"`` has one row
        per leaf (same order): ``[xmin, ymin, xmax, ymax]`` in metres for 2-D maps,
        ``[xmin, ymin, zmin, xmax, ymax, zmax]`` for 3-D, cropped to the grid.

    Examples
    --------
    >>> import ibtree
    >>> from ibtree.io import Frame
    >>> tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy([[0.0, 1.0]]), 10)
    >>> frame = Frame(0.5, (2.0, 3.0), image_rows=True, shape=(1, 2))
    >>> abstraction_document(tree, frame)["leaf_boxes"]
    [[2.0, 3.0, 2.5, 3.5], [2.5, 3.0, 3.0, 3.5]]
    """
    document = _abstraction_content(abstraction, frame)
    for key in ("leaves", "leaf_boxes"):
        if key in document:
            document[key] = document[key].tolist()
    return document


def write_abstraction(staged: "StagedOutputs", target, abstraction: Abstraction, frame: Frame | None = None) -> None:
    """Stage the :func:`abstraction_document` of ``abstraction`` as a JSON file.

    The same JSON as ``staged.write_json(target, abstraction_document(...))``, but the leaf
    arrays go to the serialiser as arrays, without a detour through Python lists (several
    times faster for maps with tens of thousands of leaves).
    """
    staged.write_json(target, _abstraction_content(abstraction, frame))


def _abstraction_content(abstraction: Abstraction, frame: Frame | None) -> dict:
    """:func:`abstraction_document` with ``leaves`` and ``leaf_boxes`` as C-ordered arrays."""
    document = {
        "format": ABSTRACTION_FORMAT,
        "algorithm": abstraction.algorithm,
        "beta": json_number(abstraction.beta),
        "shape": list(abstraction.shape),
        "depth": abstraction.depth,
        "leaves": np.ascontiguousarray(abstraction.leaves, dtype=np.int64),
        "metrics": {
            key: (int(value) if key.startswith("n_") else float(value))
            for key, value in abstraction.metrics.items()
        },
    }
    if frame is not None:
        minimum, maximum = _leaf_boxes_in_frame(abstraction, frame)
        document["frame"] = frame.to_document()
        document["leaf_boxes"] = np.ascontiguousarray(np.hstack([minimum, maximum]))
    return document


def path_document(path: BetaPath) -> dict:
    """The ``ibtree.path/1`` JSON document of a :class:`~ibtree.path.BetaPath`.

    Parameters
    ----------
    path : BetaPath

    Returns
    -------
    dict
        ``{"format", "algorithm", "shape", "depth", "nodes": [[level, i0, ..., beta_star],
        ...] (every interior node of T_W, level by level; beta_star None: never expanded),
        "breakpoints": [[beta, n_leaves, I_TX, I_TY], ...]}``, measures in bits.

    Examples
    --------
    >>> import ibtree
    >>> document = path_document(ibtree.beta_path(ibtree.Problem.from_occupancy([0.0, 1.0])))
    >>> document["nodes"], document["breakpoints"]
    ([[0, 0, 1.0]], [[1.0, 2, 1.0, 1.0]])
    """
    nodes, beta_star = path.node_table()
    values = [None if math.isinf(value) else value for value in beta_star.tolist()]
    return {
        "format": PATH_FORMAT,
        "algorithm": path.algorithm,
        "shape": list(path.shape),
        "depth": path.depth,
        "nodes": [row + [value] for row, value in zip(nodes.tolist(), values)],
        "breakpoints": path.breakpoints.rows(),
    }


def cell_frame(shape) -> Frame:
    """The frame of a map without one: unit cells, image order, origin at the lower left.

    >>> cell_frame((3, 4)).boxes([[0, 0]], [[1, 1]])[0].tolist()   # the top-left cell
    [[0.0, 2.0]]
    """
    shape = tuple(int(s) for s in shape)
    return Frame(1.0, (0.0, 0.0), image_rows=True, shape=shape)


def _leaf_boxes_in_frame(abstraction: Abstraction, frame: Frame) -> tuple[np.ndarray, np.ndarray]:
    if len(frame.origin) != abstraction.ndim:
        raise InputError(
            f"frame: {len(frame.origin)}-D frame for a {abstraction.ndim}-D abstraction"
        )
    if frame.image_rows and tuple(frame.shape or ()) != tuple(abstraction.shape):
        raise InputError(f"frame: made for shape {frame.shape}, the abstraction has {abstraction.shape}")
    lower, upper = abstraction.leaf_boxes()
    return frame.boxes(lower, upper)


def _require_2d(abstraction: Abstraction, what: str) -> None:
    if abstraction.ndim != 2:
        raise InputError(f"{what} needs a 2-D map; this one has {abstraction.ndim} dimensions")


def geojson_document(abstraction: Abstraction, frame: Frame | None = None) -> dict:
    """A GeoJSON FeatureCollection with one Polygon per leaf of a 2-D abstraction.

    Parameters
    ----------
    abstraction : Abstraction
        A 2-D abstraction.
    frame : Frame, optional
        Map frame; default :func:`cell_frame` (coordinates in cells, y up, row 0 at top).

    Returns
    -------
    dict
        ``{"type": "FeatureCollection", "features": [...], "ibtree": {...}}``. Feature ``j``
        is leaf ``j``: its box as a closed counter-clockwise ring
        ``[[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax], [xmin, ymin]]`` and
        properties ``level``, ``p_occupied`` (``p(y=1|t)``; None where ``p(t) = 0``) and
        ``p_t``; K > 2 maps give ``p_y`` (the list ``p(y|t)``) instead of ``p_occupied``.
        The foreign member ``"ibtree"`` records the frame and units.

    Notes
    -----
    Coordinates are planar map-frame metres (cells without a frame), not the WGS 84
    longitude and latitude RFC 7946 assumes; GIS viewers (QGIS) draw them as given in an
    unspecified planar CRS. The map's yaw is not applied.

    Examples
    --------
    >>> import ibtree
    >>> tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy([[0.0, 1.0]]), 10)
    >>> feature = geojson_document(tree)["features"][1]
    >>> feature["geometry"]["coordinates"]
    [[[1.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0], [1.0, 0.0]]]
    >>> feature["properties"]
    {'level': 1, 'p_occupied': 1.0, 'p_t': 0.5}
    """
    _require_2d(abstraction, "GeoJSON")
    units = "m"
    if frame is None:
        frame = cell_frame(abstraction.shape)
        units = "cells"
    minimum, maximum = _leaf_boxes_in_frame(abstraction, frame)
    x0, y0 = minimum[:, 0].tolist(), minimum[:, 1].tolist()
    x1, y1 = maximum[:, 0].tolist(), maximum[:, 1].tolist()
    levels = abstraction.leaves[:, 0].tolist()
    p_t = abstraction.p_t.tolist()
    binary = abstraction.p_y_given_t.shape[1] == 2
    conditional = abstraction.p_y_given_t
    if binary:
        occupied = [None if math.isnan(v) else v for v in conditional[:, 1].tolist()]
    else:
        rows = conditional.tolist()
        classes = [None if math.isnan(row[0]) else row for row in rows]
    features = []
    for j in range(abstraction.n_leaves):
        properties = {"level": levels[j]}
        if binary:
            properties["p_occupied"] = occupied[j]
        else:
            properties["p_y"] = classes[j]
        properties["p_t"] = p_t[j]
        ring = [[x0[j], y0[j]], [x1[j], y0[j]], [x1[j], y1[j]], [x0[j], y1[j]], [x0[j], y0[j]]]
        features.append(
            {
                "type": "Feature",
                "geometry": {"type": "Polygon", "coordinates": [ring]},
                "properties": properties,
            }
        )
    return {
        "type": "FeatureCollection",
        "features": features,
        "ibtree": {"format": ABSTRACTION_FORMAT, "units": units, "frame": frame.to_document()},
    }


#: Pixel value of an unknown cell in a ``mode: raw`` map (int8 -1 in the OccupancyGrid).
ROS_RAW_UNKNOWN = 255


def ros_map_image(abstraction: Abstraction, frame: Frame | None = None) -> np.ndarray:
    """Full-resolution ``mode: raw`` map_server pixels of a 2-D binary abstraction.

    Parameters
    ----------
    abstraction : Abstraction
        2-D, K = 2.
    frame : Frame, optional
        Where the grid lies; only its axis convention matters here.

    Returns
    -------
    pixels : ndarray of uint8, shape (height, width)
        Image order (row 0 = top). Each cell holds its leaf's occupancy in percent,
        ``round(100 * p(y=1|t))`` (0 to 100), the value an OccupancyGrid message carries;
        cells of leaves with ``p(t) = 0`` hold 255 (unknown, -1 in the message).

    Examples
    --------
    >>> import ibtree
    >>> tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy([[0.0, 0.5, 1.0]]), 10)
    >>> ros_map_image(tree).tolist()
    [[0, 50, 100]]
    """
    _require_2d(abstraction, "a ROS map")
    if abstraction.p_y_given_t.shape[1] != 2:
        raise InputError(
            f"a ROS map holds occupancy (K = 2); this map has K = {abstraction.p_y_given_t.shape[1]} classes"
        )
    occupied = abstraction.p_y_given_t[:, 1]
    unknown = np.isnan(occupied)
    percent = np.rint(100.0 * np.where(unknown, 0.0, occupied))
    leaf_pixels = np.where(unknown, ROS_RAW_UNKNOWN, np.clip(percent, 0, 100)).astype(np.uint8)
    codes = abstraction.encoder
    if frame is not None and not frame.image_rows:
        codes = codes.T[::-1]  # array axes (x, y) -> image rows from the top, columns along x
    return leaf_pixels[codes]


def write_ros_map(staged: "StagedOutputs", target, abstraction: Abstraction, frame: Frame | None = None) -> Path:
    """Stage a map_server map: ``target`` (YAML) and a PGM of the same stem beside it.

    The map is written in ``mode: raw`` (ROS 1 map_server and nav2 alike): every pixel is
    the cell's occupancy in percent (:func:`ros_map_image`), 255 for unknown, which is
    exactly what map_server puts in its OccupancyGrid message. So nothing is lost that the
    message could hold: ``p(y=1|t)`` to whole percent (the message's own precision) and the
    unknown leaves (``p(t) = 0``), which trinary mode would merge with free or occupied
    space and scale mode can only mark with an alpha channel that PGM does not have.
    ``negate`` and the thresholds are written because map_server requires them; raw mode
    ignores them. Viewed as a picture the PGM is dark (0 to 100 of 255). Without a frame the
    map gets resolution 1 and origin ``[0, 0, 0]``.

    Parameters
    ----------
    staged : StagedOutputs
        The output set the YAML and PGM join.
    target : str or Path
        The ``.yaml`` (or ``.yml``) file; the PGM goes beside it with the same stem.
    abstraction : Abstraction
        A 2-D binary (K = 2) abstraction.
    frame : Frame, optional
        The map frame (resolution, origin, yaw) of the input map.

    Returns
    -------
    Path
        The image's target path.
    """
    target = Path(target)
    if target.suffix.lower() not in (".yaml", ".yml"):
        raise InputError(f"{target}: a ROS map is written as a .yaml file (its image goes beside it)")
    pixels = ros_map_image(abstraction, frame)
    if frame is None:
        frame = cell_frame(abstraction.shape)
    if len(frame.origin) != 2:
        raise InputError(f"frame: a ROS map needs a 2-D frame, got {len(frame.origin)}-D")
    image_target = target.with_suffix(".pgm")
    origin = [float(frame.origin[0]), float(frame.origin[1]), float(frame.yaw)]
    text = (
        f"image: {image_target.name}\n"
        "mode: raw\n"
        f"resolution: {float(frame.resolution)!r}\n"
        f"origin: [{origin[0]!r}, {origin[1]!r}, {origin[2]!r}]\n"
        "negate: 0\n"
        "occupied_thresh: 0.65\n"
        "free_thresh: 0.196\n"
    )
    from PIL import Image

    Image.fromarray(pixels).save(staged.path_for(image_target), format="PPM")
    staged.path_for(target).write_text(text, encoding="utf-8")
    return image_target


class StagedOutputs:
    """Write several files all-or-nothing.

    Use as a context manager; :meth:`path_for` gives a temporary path beside each target.
    On a clean exit every temporary file is renamed onto its target; on an exception all of
    them are deleted and no target is touched.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> with StagedOutputs() as staged:
    ...     _ = staged.path_for(folder / "a.txt").write_text("hello")
    >>> (folder / "a.txt").read_text()
    'hello'
    """

    def __init__(self) -> None:
        self._pending: list[tuple[Path, Path]] = []

    def path_for(self, target) -> Path:
        """A fresh temporary path in ``target``'s folder, renamed onto it on success."""
        target = Path(target)
        folder = target.parent if str(target.parent) else Path(".")
        if not folder.is_dir():
            raise InputError(f"{target}: cannot write: folder {str(folder)!r} does not exist")
        if target.is_dir():
            raise InputError(f"{target}: cannot write: it is a folder")
        resolved = target.resolve()
        if any(other.resolve() == resolved for _temporary, other in self._pending):
            raise InputError(f"{target}: two outputs would be written to the same file")
        temporary = _new_file_beside(folder, target.name)
        self._pending.append((temporary, target))
        return temporary

    def write_json(self, target, document: dict) -> None:
        """Stage a JSON document.

        Serialised with orjson, some 30 times faster than the standard library on documents
        with tens of thousands of leaves; its output is the same JSON (shortest round-trip
        floats). C-contiguous numpy arrays may stand in for lists. The documents of this
        module hold no NaN or inf (see :func:`json_number`).
        """
        import orjson

        options = orjson.OPT_APPEND_NEWLINE | orjson.OPT_SERIALIZE_NUMPY
        self.path_for(target).write_bytes(orjson.dumps(document, option=options))

    def write_indexed_png(self, target, indices: np.ndarray, palette: np.ndarray) -> None:
        """Stage the image ``palette[indices]`` as PNG: a palette PNG when ``indices`` is uint8.

        Parameters
        ----------
        indices : ndarray of uint8 or int, shape (rows, columns)
        palette : ndarray of uint8, shape (n_colours, 3)
            At most 256 colours for a palette PNG; otherwise an RGB PNG is written.
        """
        from PIL import Image

        if indices.dtype != np.uint8 or palette.shape[0] > 256:
            self.write_png(target, palette[indices])
            return
        rows, columns = indices.shape
        image = Image.frombytes("P", (columns, rows), np.ascontiguousarray(indices).tobytes())
        image.putpalette(np.ascontiguousarray(palette, dtype=np.uint8).tobytes())
        image.save(self.path_for(target), format="PNG", compress_level=_PNG_COMPRESSION)

    def write_png(self, target, image: np.ndarray) -> None:
        """Stage an RGB or greyscale uint8 image as PNG."""
        from PIL import Image

        Image.fromarray(image).save(self.path_for(target), format="PNG", compress_level=_PNG_COMPRESSION)

    def __enter__(self) -> "StagedOutputs":
        return self

    def __exit__(self, exc_type, exc, traceback) -> None:
        if exc_type is None:
            for temporary, target in self._pending:
                os.replace(temporary, target)
        else:
            for temporary, _target in self._pending:
                temporary.unlink(missing_ok=True)
        self._pending.clear()


#: zlib level for PNG outputs: 1 is several times faster than Pillow's 6 on big maps, and
#: abstractions (large flat leaves) compress well at any level.
_PNG_COMPRESSION = 1


def _new_file_beside(folder: Path, name: str) -> Path:
    """Create a new empty file ``folder/.NAME.XXXXXXXX.part`` and return its path.

    Like :func:`tempfile.mkstemp` (``O_EXCL``: never an existing file) but with mode
    ``0o666``, which the kernel reduces by the umask exactly as for any file a program
    creates, so outputs get the usual mode with no need to read (or change) the umask.
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
    while True:
        temporary = folder / f".{name}.{secrets.token_hex(4)}.part"
        try:
            os.close(os.open(temporary, flags, 0o666))
        except FileExistsError:
            continue
        return temporary
