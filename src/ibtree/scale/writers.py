"""Sinks that write files for other tools as a chunked solve emits its leaves: GeoJSON and a
ROS map, block by block, neither held whole.

Each is built under a temporary name beside its target and renamed by ``close`` (removed by
``abort``), so a failed solve leaves no partial file.
"""

from __future__ import annotations

import secrets
from pathlib import Path

import numpy as np

from ..core.graph import leaf_boxes
from ..errors import InputError
from ..export.geojson import geojson_member, leaf_features
from ..export.rosmap import ROS_RAW_UNKNOWN, ros_map_yaml, ros_percent
from ..io.frame import cell_frame

__all__ = ["GeoJsonWriter", "RosMapWriter"]

#: Leaves turned into Python objects at a time (memory: one block of features).
ROWS_PER_BLOCK = 1 << 16


def _beside(target: Path) -> Path:
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(f"{target}: cannot write: folder {str(folder)!r} does not exist")
    if target.is_dir():
        raise InputError(f"{target}: cannot write: it is a folder")
    return folder / f".{target.name}.{secrets.token_hex(4)}.part"


class GeoJsonWriter:
    """Sink writing the GeoJSON FeatureCollection of :func:`ibtree.export.geojson_document`.

    The same features (one Polygon per leaf, the same properties), in the order the chunks
    emit them rather than sorted. Memory: one block of :data:`ROWS_PER_BLOCK` features.

    Parameters
    ----------
    path : str or Path
    frame : Frame, optional
        Map frame (a GeoTIFF's); default cell coordinates (:func:`~ibtree.io.frame.cell_frame`).
    """

    def __init__(self, path, frame=None) -> None:
        self.path = Path(path)
        self.frame = frame
        _beside(self.path)  # checks the folder now
        self._file = None

    def open(self, n_leaves: int, ndim: int, n_classes: int, attrs: dict) -> None:
        if ndim != 2:
            raise InputError(f"GeoJSON needs a 2-D map; this one has {ndim} dimensions")
        self.shape, self.depth = tuple(attrs["shape"]), attrs["depth"]
        self.units = "m" if self.frame is not None else "cells"
        if self.frame is None:
            self.frame = cell_frame(self.shape)
        self._temporary = _beside(self.path)
        self._file = self._temporary.open("wb")
        self._file.write(b'{"type":"FeatureCollection","features":[')
        self._first = True

    def write(self, rows, p_t, p_y_given_t, p_y_given_t_display, known_cells) -> None:
        import orjson

        for start in range(0, rows.shape[0], ROWS_PER_BLOCK):
            block = slice(start, start + ROWS_PER_BLOCK)
            lower, upper = leaf_boxes(rows[block], self.depth, self.shape)
            minimum, maximum = self.frame.boxes(lower, upper)
            features = leaf_features(
                rows[block, 0],
                minimum,
                maximum,
                p_t[block],
                p_y_given_t_display[block],
                known_cells[block],
                np.prod(upper - lower, axis=1),
            )
            if features:
                self._file.write((b"" if self._first else b",") + orjson.dumps(features)[1:-1])
                self._first = False

    def close(self) -> None:
        import orjson

        self._file.write(b'],"ibtree":' + orjson.dumps(geojson_member(self.frame, self.units)) + b"}\n")
        self._file.close()
        self._temporary.replace(self.path)
        self._file = None

    def abort(self) -> None:
        if self._file is not None:
            self._file.close()
            self._temporary.unlink(missing_ok=True)
            self._file = None


class RosMapWriter:
    """Sink writing the map_server map of :func:`ibtree.export.write_ros_map` (``mode: raw``).

    The PGM is a file of one byte a cell, mapped into memory and painted leaf by leaf as the
    chunks arrive (the page cache holds what the kernel chooses, never the whole map on the
    heap); the unknown cells are then read from the source's mask slab by slab and set to
    255. Pixels are those of :func:`~ibtree.export.ros_map_image`.

    Parameters
    ----------
    path : str or Path
        The ``.yaml`` (or ``.yml``); the PGM goes beside it with the same stem.
    source : RasterSource
        The map (its known mask is read at the end).
    frame : Frame, optional
    """

    SLAB_CELLS = 1 << 22

    def __init__(self, path, source, frame=None) -> None:
        self.path = Path(path)
        if self.path.suffix.lower() not in (".yaml", ".yml"):
            raise InputError(f"{self.path}: a ROS map is written as a .yaml file (its image goes beside it)")
        self.image_path = self.path.with_suffix(".pgm")
        _beside(self.path)
        self.source = source
        self.frame = frame if frame is not None else source.frame
        self._pixels = None
        self._temporaries: list[Path] = []

    def open(self, n_leaves: int, ndim: int, n_classes: int, attrs: dict) -> None:
        if ndim != 2:
            raise InputError(f"a ROS map needs a 2-D map; this one has {ndim} dimensions")
        if n_classes != 2:
            raise InputError(f"a ROS map holds occupancy (K = 2); this map has K = {n_classes} classes")
        self.shape, self.depth = tuple(attrs["shape"]), attrs["depth"]
        frame = self.frame if self.frame is not None else cell_frame(self.shape)
        self._yaml = ros_map_yaml(self.image_path.name, frame)
        # Image rows from the top: the array itself, or its axes (x, y) turned as ros_map_image does.
        turned = self.frame is not None and not self.frame.image_rows
        height, width = (self.shape[1], self.shape[0]) if turned else self.shape
        header = b"P5\n%d %d\n255\n" % (width, height)
        image = _beside(self.image_path)
        self._temporaries.append(image)
        with image.open("wb") as file:
            file.write(header)
            file.truncate(len(header) + width * height)
        self._pixels = np.memmap(image, dtype=np.uint8, mode="r+", offset=len(header), shape=(height, width))
        self._cells = self._pixels[::-1].T if turned else self._pixels

    def write(self, rows, p_t, p_y_given_t, p_y_given_t_display, known_cells) -> None:
        value = ros_percent(p_y_given_t_display[:, 1])
        lower, upper = leaf_boxes(rows, self.depth, self.shape)
        size = upper - lower
        small = (size <= 4).all(axis=1)
        # Small leaves (most of them) by fancy indexing, a 4 x 4 block each, cropped.
        if small.any():
            offsets = np.arange(4)
            r = lower[small, 0, None, None] + offsets[None, :, None]
            c = lower[small, 1, None, None] + offsets[None, None, :]
            inside = (r < upper[small, 0, None, None]) & (c < upper[small, 1, None, None])
            r, c = np.broadcast_arrays(r, c)
            self._cells[r[inside], c[inside]] = np.broadcast_to(value[small, None, None], r.shape)[inside]
        for j in np.flatnonzero(~small):
            self._cells[lower[j, 0] : upper[j, 0], lower[j, 1] : upper[j, 1]] = value[j]

    def close(self) -> None:
        if self.source.has_known:
            rows = max(1, self.SLAB_CELLS // self.shape[1])
            for start in range(0, self.shape[0], rows):
                stop = min(start + rows, self.shape[0])
                known = self.source.read_known((start, 0), (stop, self.shape[1]))
                slab = self._cells[start:stop]
                slab[~known] = ROS_RAW_UNKNOWN
        self._pixels.flush()
        self._pixels = self._cells = None
        text = _beside(self.path)
        self._temporaries.append(text)
        text.write_text(self._yaml, encoding="utf-8")
        self._temporaries[0].replace(self.image_path)
        text.replace(self.path)
        self._temporaries = []

    def abort(self) -> None:
        self._pixels = self._cells = None
        for temporary in self._temporaries:
            temporary.unlink(missing_ok=True)
        self._temporaries = []
