"""OctoMap binary trees in (``.bt``, 3-D, through the ``octomap`` extra), densified over the
bounding box at the finest resolution or a given depth; cells without a known voxel are unknown."""

from __future__ import annotations

import math
import os
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..errors import InputError
from .frame import Frame
from .mapdata import MapData, check_unknown

__all__ = ["OCTOMAP_HEADER", "read_octomap"]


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
        raise InputError(f"{path}: reading OctoMap .bt files needs pyoctomap: pip install 'ibtree[octomap]'") from None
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
        steps = np.stack(np.meshgrid(*[np.arange(per_axis)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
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
