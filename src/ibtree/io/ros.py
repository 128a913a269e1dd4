"""ROS map_server / nav2 maps in: a YAML file and its PGM or PNG image, with a map frame.

Modes ``trinary``, ``scale`` and ``raw``, ``negate`` and the thresholds as in nav2's
``map_io``; unknown pixels are unknown cells (see :mod:`ibtree.io.mapdata`).
"""

from __future__ import annotations

import math
import os
import reprlib
import stat
from pathlib import Path

import numpy as np

from ..errors import InputError
from .frame import Frame
from .images import IMAGE_ERRORS, open_image
from .limits import plain
from .mapdata import MapData, apply_unknown, check_unknown, first_line

__all__ = ["ROS_MODES", "ROS_REQUIRED_KEYS", "read_ros_map"]


# -- ROS map_server ---------------------------------------------------------------------------
#: Keys a map_server YAML must have (``mode`` is optional and defaults to ``trinary``).
ROS_REQUIRED_KEYS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")


ROS_MODES = ("trinary", "scale", "raw")

#: A map_server YAML is a few lines; a larger file is refused before YAML parses it.
YAML_LIMIT = 1 << 16
#: Deepest nesting of YAML nodes read (a map YAML has a mapping holding one list).
YAML_DEPTH = 16

_SHORT = reprlib.Repr()
_SHORT.maxstring = _SHORT.maxother = 60
_SHORT.maxlevel = 1
_SHORT.maxlist = _SHORT.maxdict = 4


def _short(value) -> str:
    """A bounded repr of a YAML value for messages (aliases can make huge nested values).

    >>> _short([1, 2]), len(_short("x" * 1000)) < 70
    ('[1, 2]', True)
    """
    return _SHORT.repr(value)


def read_ros_map(path: Path, *, unknown: str = "ignore", max_cells: int | None = None) -> MapData:
    """Read a ROS map_server / nav2 map: a YAML file and the image it names.

    Parameters
    ----------
    path : Path
        The YAML file. Its ``image`` is relative to the YAML's folder unless absolute.
    unknown : {"ignore", "uncertain"}, optional
        Unknown cells get ``p(x) = 0`` (``"ignore"``, the default) or
        ``p(y=1|x) = 0.5`` with their full weight (``"uncertain"``).
    max_cells : int, optional
        Cell budget for the image (default :data:`~ibtree.io.limits.DEFAULT_MAX_CELLS`).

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
        raise InputError(f"{path}: 'image' must be a file name, got {_short(image_name)}")
    resolution = _yaml_number(document, "resolution", path)
    if not resolution > 0:
        raise InputError(f"{path}: 'resolution' must be > 0, got {plain(resolution)}")
    origin = document["origin"]
    if not isinstance(origin, list) or len(origin) != 3:
        raise InputError(f"{path}: 'origin' must be a list [x, y, yaw], got {_short(origin)}")
    origin = [_as_yaml_float(value, "origin", path) for value in origin]
    negate = document["negate"]
    if isinstance(negate, bool):
        negate = int(negate)
    if negate not in (0, 1) or isinstance(negate, float):
        raise InputError(f"{path}: 'negate' must be 0 or 1, got {_short(negate)}")
    occupied_thresh = _yaml_number(document, "occupied_thresh", path)
    free_thresh = _yaml_number(document, "free_thresh", path)
    if not 0.0 <= free_thresh <= occupied_thresh <= 1.0:
        raise InputError(
            f"{path}: thresholds need 0 <= free_thresh <= occupied_thresh <= 1, got "
            f"free_thresh {free_thresh:g}, occupied_thresh {occupied_thresh:g}"
        )
    mode = document.get("mode", "trinary")
    if mode not in ROS_MODES:
        raise InputError(f"{path}: 'mode' must be one of {', '.join(ROS_MODES)}, got {_short(mode)}")
    check_unknown(unknown)

    if "\0" in image_name:
        raise InputError(f"{path}: 'image' must be a file name, got {_short(image_name)}")
    image_path = Path(image_name)
    if not image_path.is_absolute():
        image_path = path.parent / image_path
    try:
        regular = stat.S_ISREG(os.stat(image_path).st_mode)
    except FileNotFoundError:
        raise InputError(f"{path}: its image {_short(str(image_path))} does not exist") from None
    except (OSError, ValueError) as error:
        reason = getattr(error, "strerror", None) or type(error).__name__
        raise InputError(f"{path}: its image {_short(str(image_path))} cannot be read ({reason})") from None
    if not regular:
        raise InputError(f"{path}: its image {_short(str(image_path))} is not a regular file")
    shade, alpha = _read_ros_image(image_path, max_cells)
    settings = dict(
        mode=mode,
        negate=negate,
        occupied_thresh=occupied_thresh,
        free_thresh=free_thresh,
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
    if mode == "trinary" and unknown == "ignore":
        # Free or occupied, unknown cells weighing nothing: a binary map, kept as bool (one
        # byte a cell, solved by counting; see ibtree.core.counting).
        occupancy = occupancy > 0.5
    occupancy, p_x = apply_unknown(occupancy, known, unknown, path)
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

    if os.path.getsize(path) > YAML_LIMIT:
        raise InputError(
            f"{path}: {os.path.getsize(path)} bytes is not a map_server YAML (a few lines; at most {YAML_LIMIT})"
        )
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text (UTF-8) YAML file") from None
    loader = None
    try:
        loader = _shallow_loader(yaml)(text)
        document = loader.get_single_data()
    except _TooDeep:
        raise InputError(f"{path}: malformed YAML (nested deeper than {YAML_DEPTH} levels)") from None
    except ValueError as error:  # PyYAML's int() of a number of more than 4300 digits
        raise InputError(f"{path}: malformed YAML ({first_line(error)[:80]})") from None
    except yaml.YAMLError as error:
        where = getattr(error, "problem_mark", None)
        at = f" at line {where.line + 1}, column {where.column + 1}" if where is not None else ""
        problem = getattr(error, "problem", None) or first_line(error)
        raise InputError(f"{path}: malformed YAML{at} ({problem})") from None
    finally:
        if loader is not None:
            loader.dispose()
    if not isinstance(document, dict):
        raise InputError(f"{path}: a map YAML must be a mapping of keys, got {type(document).__name__}")
    return document


class _TooDeep(Exception):
    """A YAML node nested deeper than :data:`YAML_DEPTH`."""


def _shallow_loader(yaml):
    """PyYAML's SafeLoader, refusing nodes nested deeper than :data:`YAML_DEPTH` before its
    recursive composer can exhaust the stack (a map YAML nests one list)."""

    class ShallowLoader(yaml.SafeLoader):
        depth = 0

        def compose_node(self, parent, index):
            if self.depth >= YAML_DEPTH:
                raise _TooDeep()
            self.depth += 1
            try:
                return super().compose_node(parent, index)
            finally:
                self.depth -= 1

    return ShallowLoader


def _as_yaml_float(value, key: str, path: Path) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{path}: {key!r} must be finite numbers, got {_short(value)}")
    try:
        number = float(value)
    except OverflowError:
        number = math.inf
    if not math.isfinite(number):
        raise InputError(f"{path}: {key!r} must be finite numbers, got {_short(value)}")
    return number


def _yaml_number(document: dict, key: str, path: Path) -> float:
    return _as_yaml_float(document[key], key, path)


def _read_ros_image(path: Path, max_cells) -> tuple[np.ndarray, np.ndarray | None]:
    """The pixels as ``(shade, alpha)``: the mean of R, G, B and the alpha channel (or None).

    8-bit greyscale images (with or without alpha) come back as uint8 arrays of pixel values
    (shade ``v / 255``); everything else as float64 arrays in [0, 1].
    """
    with open_image(path, max_cells=max_cells) as image:
        mode = image.mode
        if mode in ("I;16", "I;16B", "I;16L", "I"):
            values = np.asarray(image, dtype=np.float64) / 65535.0
            return np.clip(values, 0.0, 1.0), None
        if mode == "L" and "transparency" not in image.info:
            return np.asarray(image, dtype=np.uint8), None
        if mode == "1":
            return np.asarray(image.convert("L"), dtype=np.uint8), None
        if mode == "LA" or (mode == "L" and "transparency" in image.info):
            try:
                array = np.asarray(image.convert("LA"), dtype=np.uint8)
            except IMAGE_ERRORS as error:
                raise InputError(f"{path}: corrupt image ({first_line(error)})") from None
            return array[..., 0].copy(), array[..., 1].copy()
        has_alpha = "A" in mode or "transparency" in image.info
        try:
            array = np.asarray(image.convert("RGBA" if has_alpha else "RGB"), dtype=np.float64) / 255.0
        except IMAGE_ERRORS as error:
            raise InputError(f"{path}: corrupt image ({first_line(error)})") from None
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
