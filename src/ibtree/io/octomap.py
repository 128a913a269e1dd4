"""OctoMap trees in (``.bt`` binary trees and ``.ot`` full OcTrees, 3-D), parsed by ibtree
itself (numpy, no native code), densified over the bounding box at the finest resolution or a
given depth; cells without a known voxel are unknown.

The ``.bt`` format: a text header (first line :data:`OCTOMAP_HEADER`, then ``id OcTree``,
``size N`` (the number of nodes), ``res R`` (metres per voxel) and a ``data`` line), then
the tree depth-first from the root: for every inner node two bytes, two bits per child
``i = 0 ... 7`` (bits ``2i``, ``2i + 1`` of the little-endian 16-bit word): ``00`` unknown
(no child), ``01`` free leaf, ``10`` occupied leaf, ``11`` inner node, whose own two bytes
follow (after those of the earlier inner children's subtrees). Child ``i`` covers the half
of its parent with bit 0 of ``i`` along x, bit 1 along y, bit 2 along z; the root at depth 0
covers keys ``[0, 2**16)`` per axis, the key ``2**15`` holding the origin's voxel.

The ``.ot`` format (:data:`OCTOMAP_FULL_HEADER`, the same header lines) keeps every node's
occupancy: for every node, depth-first from the root, 5 bytes: its log-odds ``l`` (float32,
little-endian) and one byte whose bit ``i`` says child ``i`` exists (its own 5 bytes follow, in
the same order); a node without children is a leaf of occupancy ``1 - 1 / (1 + exp(l))``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import InputError
from .frame import Frame
from .limits import check_cells, resolve_max_cells
from .mapdata import MapData, check_unknown

__all__ = [
    "OCTOMAP_FULL_HEADER",
    "OCTOMAP_HEADER",
    "TREE_DEPTH",
    "OctreeLeaves",
    "parse_full_octree",
    "parse_octree",
    "read_octomap",
]

OCTOMAP_HEADER = b"# Octomap OcTree binary file"
#: First line of a full OcTree file (``.ot``).
OCTOMAP_FULL_HEADER = b"# Octomap OcTree file"
#: Depth of every OcTree (OctoMap's fixed 16 levels of 16-bit keys).
TREE_DEPTH = 16
#: The header is a few short lines; more than this without a ``data`` line is not a header.
_HEADER_LIMIT = 4096
# Child i's offset along (x, y, z): the bits of i.
_CHILD_BITS = np.array([[(i >> axis) & 1 for axis in range(3)] for i in range(8)], dtype=np.int32)
# The same offsets packed as x + y << 16 + z << 32 (see parse_octree).
_CHILD_PACKED = (_CHILD_BITS.astype(np.int64) << np.array([0, 16, 32], dtype=np.int64)).sum(axis=1)
# Per byte: its four children's two-bit codes, and how many of them are inner nodes.
_BYTE_CODES = ((np.arange(256)[:, None] >> (2 * np.arange(4))[None, :]) & 3).astype(np.uint8)
_BYTE_INNER = np.count_nonzero(_BYTE_CODES == 3, axis=1).astype(np.int64)
_CODE_FREE, _CODE_OCCUPIED, _CODE_INNER = 1, 2, 3
# Per byte: how many of its bits are set (an .ot node's children).
_BYTE_POPCOUNT = np.unpackbits(np.arange(256, dtype=np.uint8)[:, None], axis=1).sum(axis=1).astype(np.int64)


class OctreeLeaves:
    """The leaves of a parsed OcTree.

    Attributes
    ----------
    lower : (L, 3) ndarray of int32
        Each leaf's lowest voxel key per axis (x, y, z), in ``[0, 2**16)``.
    depth : (L,) ndarray of int8
        Each leaf's depth, 1 to 16 (0: the root alone, in an ``.ot``; its edge is
        ``2**(16 - depth)`` voxels).
    occupied : (L,) ndarray of bool
        Occupied (True) or free (an ``.ot`` leaf: occupied when its log-odds are >= 0, as
        OctoMap's ``isNodeOccupied``).
    probability : (L,) ndarray of float64 or None
        An ``.ot`` leaf's occupancy probability; None for a ``.bt`` (maximum likelihood only).
    """

    __slots__ = ("lower", "depth", "occupied", "probability")

    def __init__(self, lower: np.ndarray, depth: np.ndarray, occupied: np.ndarray, probability=None) -> None:
        self.lower = lower
        self.depth = depth
        self.occupied = occupied
        self.probability = probability

    def __len__(self) -> int:
        return int(self.depth.size)


def parse_octree(data, size: int) -> OctreeLeaves:
    """Parse the depth-first node stream of a ``.bt`` file (after its ``data`` line).

    Parameters
    ----------
    data : bytes-like
        Everything after the header; it must hold the tree exactly (no bytes after it).
    size : int
        The header's node count (root included).

    Returns
    -------
    OctreeLeaves

    Raises
    ------
    ValueError
        With a one-line reason: truncated data, trailing bytes, a node count other than
        ``size``, an inner node without children, or a tree deeper than 16 levels.

    Notes
    -----
    Vectorised over the records (one per inner node, in depth-first order). With ``n_j`` the
    number of inner children of record ``j``, the Lukasiewicz path ``L[0] = 0``,
    ``L[j + 1] = L[j] + n_j - 1`` stays ``>= 0`` inside the tree and first reaches ``-1``
    after its last record. Since ``L`` falls by at most one per record, the ``m``-th inner
    child of record ``k`` (``m = 0 ... n_k - 1``) is the first record after ``k`` where ``L``
    equals ``L[k] + n_k - 1 - m``: one sorted search finds every parent.

    Examples
    --------
    A root with an occupied leaf as child 0 and an inner child 7 holding one free leaf
    (child 1): three nodes below the root.

    >>> tree = parse_octree(bytes([0b10, 0b11000000, 0b100, 0]), 4)
    >>> tree.lower.tolist(), tree.depth.tolist(), tree.occupied.tolist()
    ([[0, 0, 0], [49152, 32768, 32768]], [1, 2], [True, False])
    """
    if size == 0:
        if len(data):
            raise ValueError(f"an empty tree (size 0) followed by {len(data)} bytes")
        return OctreeLeaves(np.zeros((0, 3), np.int32), np.zeros(0, np.int8), np.zeros(0, bool))
    raw = np.frombuffer(data, dtype=np.uint8)
    # Every record is 2 bytes and a tree of `size` nodes has fewer than `size` records.
    n_bytes = 2 * min(raw.size // 2, size)
    codes = _BYTE_CODES[raw[:n_bytes]].reshape(-1, 8)  # (R, 8): child i's two bits
    inner = codes == _CODE_INNER
    n_inner = _BYTE_INNER[raw[:n_bytes]].reshape(-1, 2).sum(axis=1, dtype=np.int64)
    path = np.cumsum(n_inner - 1)
    done = np.flatnonzero(path < 0)
    if done.size == 0:
        raise ValueError(f"truncated: {raw.size} bytes of data end inside the tree")
    n = int(done[0]) + 1
    if raw.size != 2 * n:
        raise ValueError(f"{raw.size - 2 * n} bytes after the tree's {2 * n} bytes of data")
    codes, inner, n_inner = codes[:n], inner[:n], n_inner[:n]
    nodes = int(np.count_nonzero(codes)) + 1
    if nodes != size:
        raise ValueError(f"the header says {size} nodes, the data holds {nodes}")
    childless = np.flatnonzero(~codes.any(axis=1))
    if childless.size:
        raise ValueError(f"inner node {int(childless[0])} (depth-first) has no children")
    # Records are inner nodes: at most 15 deep, their leaves at most 16.
    depth, key = _record_keys(inner, n_inner, path, TREE_DEPTH - 1)
    flat_codes = codes.ravel()
    leaf = np.flatnonzero(flat_codes - np.uint8(1) < np.uint8(2))  # codes 1 (free) and 2 (occupied)
    record = leaf >> 3
    leaf_depth = depth[record] + np.int8(1)
    packed = key[record]
    packed += _CHILD_PACKED[leaf & 7] << (TREE_DEPTH - leaf_depth).astype(np.int64)
    lower = np.empty((leaf.size, 3), np.int32)
    lower[:, 0] = packed & 0xFFFF
    lower[:, 1] = (packed >> 16) & 0xFFFF
    lower[:, 2] = packed >> 32
    occupied = flat_codes[leaf] == _CODE_OCCUPIED
    return OctreeLeaves(lower, leaf_depth, occupied)


def parse_full_octree(data, size: int) -> OctreeLeaves:
    """Parse the depth-first node stream of an ``.ot`` file (after its ``data`` line).

    Parameters
    ----------
    data : bytes-like
        Everything after the header: exactly ``5 * size`` bytes.
    size : int
        The header's node count (root included).

    Returns
    -------
    OctreeLeaves
        With ``probability`` set.

    Raises
    ------
    ValueError
        With a one-line reason: a length other than ``5 * size``, a tree ending before its
        last node or running past it, a tree deeper than 16 levels, or a leaf whose log-odds
        are NaN or infinite.

    Examples
    --------
    A root with two leaves: child 0 at log-odds 0 (p = 0.5), child 6 at log-odds -2.

    >>> import struct
    >>> node = lambda logodds, children: struct.pack("<fB", logodds, children)
    >>> tree = parse_full_octree(node(0.0, 0b1000001) + node(0.0, 0) + node(-2.0, 0), 3)
    >>> tree.lower.tolist(), tree.depth.tolist(), tree.occupied.tolist()
    ([[0, 0, 0], [0, 32768, 32768]], [1, 1], [True, False])
    >>> tree.probability.round(4).tolist()
    [0.5, 0.1192]
    """
    from scipy.special import expit

    raw = np.frombuffer(data, dtype=np.uint8)
    if size < 1 or raw.size != 5 * size:
        raise ValueError(f"{raw.size} bytes of data for {size} nodes of 5 bytes each")
    records = raw.reshape(size, 5)
    children = records[:, 4]
    inner = ((children[:, None] >> np.arange(8, dtype=np.uint8)[None, :]) & 1).astype(bool)  # (R, 8)
    n_inner = _BYTE_POPCOUNT[children]
    path = np.cumsum(n_inner - 1)
    done = np.flatnonzero(path < 0)
    if done.size == 0:
        raise ValueError(f"truncated: the {size} nodes end inside the tree")
    if int(done[0]) + 1 != size:
        raise ValueError(f"the tree ends after {int(done[0]) + 1} of the header's {size} nodes")
    depth, key = _record_keys(inner, n_inner, path, TREE_DEPTH)
    leaf = np.flatnonzero(children == 0)
    raw_logodds = np.ascontiguousarray(records[leaf, :4])
    # NaN and infinity by their bits (all exponent bits set): a signalling NaN would make the
    # cast to float64 raise numpy's "invalid value" warning.
    bad = np.flatnonzero((raw_logodds.view("<u4").reshape(-1) & 0x7F800000) == 0x7F800000)
    if bad.size:
        what = "infinite" if raw_logodds.view("<u4").reshape(-1)[bad[0]] & 0x007FFFFF == 0 else "NaN"
        raise ValueError(f"node {int(leaf[bad[0]])} (depth-first) has log-odds {what}")
    logodds = raw_logodds.view("<f4").reshape(-1).astype(np.float64)
    packed = key[leaf]
    lower = np.empty((leaf.size, 3), np.int32)
    lower[:, 0] = packed & 0xFFFF
    lower[:, 1] = (packed >> 16) & 0xFFFF
    lower[:, 2] = packed >> 32
    return OctreeLeaves(lower, depth[leaf], logodds >= 0.0, expit(logodds))


def _record_keys(inner, n_inner, path, max_depth: int) -> tuple[np.ndarray, np.ndarray]:
    """Depth and packed lower key (x + y << 16 + z << 32) of every record of a depth-first
    stream: ``inner`` (R, 8) marks the children that are records of their own, ``n_inner``
    counts them and ``path`` is the Lukasiewicz path (see :func:`parse_octree`); records lie
    at most ``max_depth`` deep (ValueError otherwise)."""
    n = int(n_inner.size)
    walk = np.empty(n, np.int64)
    walk[0] = 0
    walk[1:] = path[: n - 1]
    del path
    # Every parent at once (see Notes): search the records sorted by (L, index).
    stride = np.int64(n + 1)
    ordered = np.sort(walk * stride + np.arange(n, dtype=np.int64))
    parent_of, slot = np.nonzero(inner)  # row-major: each record's inner children in order
    first = np.cumsum(n_inner, dtype=np.int64) - n_inner
    m = np.arange(parent_of.size, dtype=np.int64) - first[parent_of]
    target = walk[parent_of] + n_inner[parent_of] - 1 - m
    found = np.searchsorted(ordered, target * stride + parent_of + 1)
    child = ordered[np.minimum(found, n - 1)] - target * stride
    del ordered, first, m, target, found, walk
    parent = np.zeros(n, np.int64)
    which = np.zeros(n, np.int64)
    parent[child] = parent_of
    which[child] = slot
    del parent_of, slot, child
    # Depth: at most max_depth + 1 rounds of depth = depth[parent] + 1 (parents come first).
    depth = np.zeros(n, np.int8)
    for _ in range(max_depth + 1):
        deeper = depth[parent] + np.int8(1)
        deeper[0] = 0
        if np.array_equal(deeper, depth):
            break
        depth = deeper
    else:
        raise ValueError(f"deeper than the {TREE_DEPTH} levels of an OcTree")
    # Lower keys, depth by depth (a node's parent is one level up), the three 16-bit keys
    # packed in one int64 (x + y << 16 + z << 32): a node's offsets below its parent's key
    # never carry out of their 16 bits, and one column costs a third of three.
    key = _CHILD_PACKED[which] << (TREE_DEPTH - depth).astype(np.int64)
    key[0] = 0
    del which
    order = np.argsort(depth, kind="stable")
    counts = np.bincount(depth, minlength=max_depth + 1)
    start = int(counts[0])
    for level in range(1, max_depth + 1):
        chosen = order[start : start + int(counts[level])]
        start += int(counts[level])
        key[chosen] += key[parent[chosen]]
    del order, parent
    return depth, key


def read_octomap_header(path: Path, first_line: bytes = OCTOMAP_HEADER) -> tuple[int, float, int]:
    """Validate the header of a ``.bt`` (or, with ``first_line`` :data:`OCTOMAP_FULL_HEADER`,
    an ``.ot``): ``(size, resolution, data_offset)``."""
    with open(path, "rb") as handle:
        head = handle.read(_HEADER_LIMIT)
    if not head.startswith(first_line):
        what = "binary file" if first_line == OCTOMAP_HEADER else "file"
        raise InputError(f"{path}: not an OctoMap {what} (first line is not {first_line.decode()!r})")
    fields = {}
    offset = head.index(b"\n") + 1 if b"\n" in head else len(head)
    while True:
        end = head.find(b"\n", offset)
        if end < 0:
            raise InputError(f"{path}: truncated OctoMap header (no 'data' line in its first {_HEADER_LIMIT} bytes)")
        line = head[offset:end].strip()
        offset = end + 1
        if line == b"data":
            break
        if not line or line.startswith(b"#"):
            continue
        key, _, value = line.partition(b" ")
        fields[key] = value.strip()
    if fields.get(b"id") != b"OcTree":
        found = fields.get(b"id", b"none").decode("ascii", "replace")
        raise InputError(f"{path}: the file holds tree type {found!r}; only OcTree is supported")
    try:
        size = int(fields[b"size"])
        resolution = float(fields[b"res"])
    except (KeyError, ValueError):
        raise InputError(f"{path}: OctoMap header needs 'size N' and 'res R' lines") from None
    # The tree spans 2**16 voxels a side: that extent must be a finite length too.
    if size < 0 or not (math.isfinite(resolution * 2**TREE_DEPTH) and resolution > 0):
        raise InputError(f"{path}: OctoMap header has size {size} and res {resolution!r}")
    return size, resolution, offset


def read_octomap(
    path: Path, *, unknown: str = "ignore", depth: int | None = None, max_cells: int | None = None
) -> MapData:
    """Read an OctoMap OcTree (binary ``.bt`` or full ``.ot``) as a dense 3-D grid.

    Parameters
    ----------
    path : Path
    unknown : {"ignore", "uncertain"}, optional
        Voxels the tree does not know get ``p(x) = 0`` (default) or ``p(y=1|x) = 0.5``.
    depth : int, optional
        OctoMap tree level to densify at, 1 to the tree depth (16): cells have edge
        ``2**(16 - depth) * resolution``. Default: the finest (the file's resolution).
    max_cells : int, optional
        Cell budget of the dense grid (default :data:`~ibtree.io.limits.DEFAULT_MAX_CELLS`),
        checked before allocating it.

    Returns
    -------
    MapData
        ``occupancy`` of shape (nx, ny, nz), array axes (x, y, z), over the bounding box of
        the known voxels (aligned to the cell size); ``frame`` with ``origin`` the box's
        minimum corner and no flip; ``p_x`` the known fraction of every cell; ``known``
        False for the cells without any known voxel (under either policy).

    Raises
    ------
    InputError
        A header or node stream that is not a valid OcTree (see :func:`parse_octree`,
        :func:`parse_full_octree`), a tree without known voxels, or a grid over the cell
        budget.

    Notes
    -----
    ``.bt`` files store maximum-likelihood occupancy only (each leaf is free or occupied;
    the probabilities are not kept). At the finest depth every cell is one voxel: 1 if
    occupied, 0 if free, unknown otherwise. A coarser cell aggregates the voxels it holds
    exactly as the tree's own levels do: ``p(y=1|x)`` is the occupied fraction of its known
    volume and ``p(x)`` is proportional to the known volume (``unknown="ignore"``), or unknown
    volume counts as ``p(y=1|x) = 0.5`` with full weight (``"uncertain"``).
    ``.ot`` files keep each leaf's occupancy probability: a voxel's ``p(y=1|x)`` is its leaf's,
    and a coarser cell's is the volume-weighted mean over its known volume (the same rule,
    with occupied volume counted at the leaves' probabilities). The kind is told by the first
    line, whatever the extension. The file is parsed by :func:`parse_octree` or
    :func:`parse_full_octree` (numpy only): its bytes never reach native code.
    """
    check_unknown(unknown)
    budget = resolve_max_cells(max_cells)
    if depth is None:
        depth = TREE_DEPTH
    if isinstance(depth, bool) or not isinstance(depth, (int, np.integer)) or not 1 <= depth <= TREE_DEPTH:
        raise InputError(f"depth: expected an integer from 1 to {TREE_DEPTH}, got {depth!r}")
    depth = int(depth)
    with open(path, "rb") as handle:
        full = handle.read(len(OCTOMAP_FULL_HEADER)) == OCTOMAP_FULL_HEADER
    if not full and Path(path).suffix.lower() == ".ot":
        read_octomap_header(path, OCTOMAP_FULL_HEADER)  # refused, naming the .ot's first line
    size, resolution, offset = read_octomap_header(path, OCTOMAP_FULL_HEADER if full else OCTOMAP_HEADER)
    with open(path, "rb") as handle:
        handle.seek(offset)
        data = handle.read()
    try:
        leaves = parse_full_octree(data, size) if full else parse_octree(data, size)
    except ValueError as error:
        raise InputError(f"{path}: corrupt OctoMap file ({error})") from None
    del data
    if not len(leaves):
        raise InputError(f"{path}: the OctoMap has no known voxels")
    cell = 1 << (TREE_DEPTH - depth)
    edge = np.left_shift(np.int64(1), TREE_DEPTH - leaves.depth.astype(np.int64))
    # Keys relative to the tree centre (key 2**15 holds the voxel at the origin).
    lower_key = leaves.lower.astype(np.int64) - (1 << (TREE_DEPTH - 1))
    low = np.floor_divide(lower_key.min(axis=0), cell)
    high = -np.floor_divide(-(lower_key + edge[:, None]).max(axis=0), cell)
    shape = tuple(int(v) for v in high - low)
    check_cells(path, shape, budget, what=f"the OctoMap densified at depth {depth}")
    del edge
    known_volume, occupied_volume = _densify(
        lower_key, leaves.depth, leaves.occupied, cell, low, shape, leaves.probability
    )
    del lower_key
    seen = known_volume > 0 if known_volume.dtype != bool else known_volume
    if unknown == "uncertain":
        occupancy = occupied_volume + 0.5 * (1.0 - known_volume)
        p_x = None
    elif known_volume.dtype == bool:
        occupancy = occupied_volume.astype(np.float64)  # occupied cells are known; 0 or 1
        p_x = None if seen.all() else known_volume.astype(np.float64)
    else:
        occupancy = np.zeros(shape)
        np.divide(occupied_volume, known_volume, out=occupancy, where=seen)
        p_x = None if (known_volume == 1.0).all() else known_volume
    if known_volume.dtype != bool:  # volume fractions: rounding may step out of [0, 1]
        np.clip(occupancy, 0.0, 1.0, out=occupancy)
    frame = Frame(
        resolution=resolution * cell,
        origin=tuple(float(v) for v in low * cell * resolution),
        shape=shape,
    )
    meta = {
        "format": "octomap",
        "tree_depth": TREE_DEPTH,
        "depth": depth,
        "voxel_resolution": resolution,
        "n_leaves": len(leaves),
        "n_occupied_leaves": int(np.count_nonzero(leaves.occupied)),
        "values": "maximum likelihood" if leaves.probability is None else "probability",
        "unknown": unknown,
    }
    known = None if seen.all() else seen
    return MapData(occupancy=occupancy, p_x=p_x, frame=frame, source=str(path), meta=meta, known=known)


def _densify(lower_key, leaf_depth, occupied, cell: int, low, shape, probability=None):
    """Known and occupied volume of every cell: two ``shape``-shaped arrays (bool when every
    leaf fills whole cells, else float64 fractions; the occupied volume float64 when the
    leaves have a ``probability``, each leaf's volume counting that much occupied).

    Leaves as large as a cell or larger fill whole cells (flat indices, no weights); smaller
    leaves add their volume fraction to the cell that holds them. Leaves never overlap.
    """
    cells = shape[0] * shape[1] * shape[2]
    strides = np.array([shape[1] * shape[2], shape[2], 1], dtype=np.int64)
    whole_known = np.zeros(cells, dtype=bool)
    whole_occupied = np.zeros(cells, dtype=bool if probability is None else np.float64)
    part_known = part_occupied = None
    counts = np.bincount(leaf_depth, minlength=TREE_DEPTH + 1)
    for level in np.flatnonzero(counts):
        size = 1 << (TREE_DEPTH - int(level))
        chosen = leaf_depth == level
        start = (np.floor_divide(lower_key[chosen], cell) - low) @ strides
        if size >= cell:
            span = np.arange(size // cell, dtype=np.int64)
            offsets = (
                span[:, None, None] * strides[0] + span[None, :, None] * strides[1] + span[None, None, :]
            ).ravel()
            flat = (start[:, None] + offsets[None, :]).ravel()
            whole_known[flat] = True
            if probability is None:
                whole_occupied[flat[np.repeat(occupied[chosen], offsets.size)]] = True
            else:
                whole_occupied[flat] = np.repeat(probability[chosen], offsets.size)
        else:
            fraction = (size / cell) ** 3
            if part_known is None:
                part_known, part_occupied = np.zeros(cells), np.zeros(cells)
            part_known += np.bincount(start, minlength=cells) * fraction
            if probability is None:
                part_occupied += np.bincount(start[occupied[chosen]], minlength=cells) * fraction
            else:
                part_occupied += np.bincount(start, weights=probability[chosen], minlength=cells) * fraction
    if part_known is None:
        return whole_known.reshape(shape), whole_occupied.reshape(shape)
    known_volume = np.minimum(part_known + whole_known, 1.0)
    occupied_volume = np.minimum(part_occupied + whole_occupied, known_volume)
    return known_volume.reshape(shape), occupied_volume.reshape(shape)
