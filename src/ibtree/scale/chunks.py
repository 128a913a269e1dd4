"""One chunk of a chunked solve: its own problem solved, and what the top of the tree needs.

See :mod:`ibtree.scale.solve` for how the chunks add up to the in-memory solve.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.kernels import KERNELS
from ..core.levels import compute_levels
from ..core.problem import Problem, tree_depth
from ..core.search import greedy_search, q_tree_search
from ..io.rasters import RasterSource

__all__ = [
    "DEFAULT_CHUNK_CELLS",
    "LEAF_COLUMNS",
    "ChunkData",
    "ChunkSummary",
    "chunk_box",
    "default_chunk_side",
    "leaf_cells_of",
    "load_leaves",
    "raw_dtype",
    "read_chunk",
    "solve_chunk",
]


#: Default chunk: about 4 M cells (2-D: 2048 x 2048; one chunk's solve then needs ~0.3 GB).
DEFAULT_CHUNK_CELLS = 1 << 22


def default_chunk_side(ndim: int) -> int:
    """Chunk side ``2**m`` with ``(2**m)**ndim <= DEFAULT_CHUNK_CELLS`` (2-D: 2048, 3-D: 128).

    >>> default_chunk_side(2), default_chunk_side(3)
    (2048, 128)
    """
    return 1 << (int(math.log2(DEFAULT_CHUNK_CELLS)) // ndim)


@dataclass(frozen=True)
class ChunkSummary:
    """What the nodes above a chunk need from it (local quantities: scale by ``weight / W``).

    Attributes
    ----------
    index : tuple of int
        The chunk's root node index at level ``k0``.
    weight : float
        ``W_c``, the chunk's unnormalised prior weight (its cell count for a uniform prior).
    occupied : float
        ``sum_x p(y=1|x) w(x)`` over the chunk (same scale as ``weight``).
    root_value : float
        Q-tree search: ``Q(root) >= 0`` of the chunk's subtree, on the chunk's scale.
        Greedy: 1.0 if ``dL(root) > 0`` (Greedy expands the root), else 0.0.
    I_TY, I_TX : float
        Bits (chunk scale) over the interior nodes of the chunk's optimal subtree.
    I_XY, H_X : float
        Bits (chunk scale) over all interior nodes of the chunk's subtree of T_W.
    n_leaves : int
        Leaves of the chunk's subtree when its root is expanded.
    known_cells : int
        Known cells of the chunk (all of them when the map has no known mask).
    known_occupied : float
        ``sum p(y=1|x)`` over the chunk's known cells, unweighted (for the display value of
        a leaf above the chunks that has no mass: the mean ``p(y|x)`` of its known cells).
    unknown_samples : ndarray of int64, shape (n, 2), or None
        Pixels of a :class:`PreviewImage` whose sample cell lies in this chunk and is unknown.
    leaves : tuple or str or None
        ``(rows, p_t, p_y_given_t, p_y_given_t_display, known_cells)`` with global rows
        ``(level, i...)``, ``p_t`` on the chunk's scale, the display values of the chunk's
        own :class:`~ibtree.core.abstraction.Abstraction` (conditionals: scale-free) and the
        number of known cells of every leaf; or the ``.npy`` file holding them; None when the
        root is never expanded (``root_value == 0``).
    """

    index: tuple[int, ...]
    weight: float
    occupied: float
    root_value: float
    I_TY: float
    I_TX: float
    I_XY: float
    H_X: float
    n_leaves: int
    known_cells: int = 0
    known_occupied: float = 0.0
    unknown_samples: object = None
    leaves: object = None

    def without_leaves(self) -> ChunkSummary:
        """The same summary with ``leaves`` dropped (what crosses the network first)."""
        return ChunkSummary(**{**self.__dict__, "leaves": None})


def solve_chunk(
    source: RasterSource,
    index,
    side: int,
    beta: float,
    algorithm: str,
    spill_dir: str | None = None,
    samples=None,
    compiled: bool = False,
    stored_dtype=None,
    chunk=None,
) -> ChunkSummary:
    """Solve one chunk on its own and reduce it to its :class:`ChunkSummary`.

    Parameters
    ----------
    source : RasterSource
    index : tuple of int
        Chunk index: cells ``index * side <= x < (index + 1) * side`` (cropped to the grid).
    side : int
        Chunk side ``2**m``.
    beta : float
    algorithm : {"qtree", "greedy"}
    spill_dir : str, optional
        Write the chunk's leaves to a ``.npy`` file there instead of returning them.
    samples : tuple (factor, slice_index), optional
        The sample cells of a :class:`PreviewImage` (:meth:`PreviewImage.geometry`): the
        summary then lists those of them in this chunk that are unknown.
    compiled : bool, optional
        Load the compiled kernels (:func:`ibtree.core.kernels.compiled`) in this process first,
        so that a chunk of at least :data:`ibtree.core.levels.FUSED_FROM` cells takes the fused
        level pass: :func:`solve_chunked` asks for it when the whole map is large enough
        for an in-memory solve to load them (the cost of loading, about a second per
        process, is the map's, not the chunk's).
    stored_dtype : numpy dtype, optional
        The source's :func:`raw_dtype` (read once by the caller; else probed per chunk).
    chunk : ChunkData, optional
        The chunk as :func:`read_chunk` gives it, when the caller has read it already (the
        serial solve reads the next chunk while this one is solved).
    """
    if compiled:
        KERNELS.compiled()
    index = tuple(int(i) for i in index)
    lower, upper = chunk_box(source, index, side)
    if chunk is None:
        chunk = read_chunk(source, lower, upper, stored_dtype)
    known, known_cells, known_occupied = chunk.known, chunk.known_cells, chunk.known_occupied
    unknown_samples = _unknown_samples(known, lower, upper, source.shape, samples)
    if chunk.problem is None:
        return ChunkSummary(index, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, known_cells, known_occupied, unknown_samples)
    total, occupied = chunk.weight, chunk.occupied
    levels = compute_levels(chunk.problem)
    search = q_tree_search if algorithm == "qtree" else greedy_search
    tree = search(levels, beta)
    expanded = tree.interior.shape[0] > 0
    local_depth = tree_depth(chunk.shape)
    chain = side.bit_length() - 1 - local_depth
    if algorithm == "qtree":
        root_value = max(tree.lagrangian, 0.0) if expanded else 0.0
        if expanded and root_value == 0.0:
            root_value = math.ulp(0.0)
    else:
        # A chunk cut by the grid's edge into a smaller cube: the chunk root and the nodes
        # down to that cube hold their mass in one child, so dL = 0 and Greedy stops there.
        root_value = 1.0 if expanded and chain == 0 else 0.0
    leaves = None
    if root_value > 0:
        k0 = tree_depth(source.shape) - (side.bit_length() - 1)
        rows = _global_rows(np.asarray(tree.leaves), np.asarray(index, dtype=np.int64), k0 + chain, chain)
        if known is None:
            leaf_known = leaf_cells_of(np.asarray(tree.leaves), tree.depth, chunk.shape)
        else:
            leaf_known = np.asarray(tree.leaf_known_cells, dtype=np.int64)
        p_y = np.asarray(tree.p_y_given_t)
        # Without massless leaves the display values are p(y|t) itself: held (and spilled) once.
        display = tree.p_y_given_t_display
        display = p_y if display is tree.p_y_given_t else np.asarray(display)
        leaves = (rows, np.asarray(tree.p_t), p_y, display, leaf_known)
        if spill_dir is not None:
            # The columns one after the other as .npy arrays in one file: no zip archive
            # (its checksums cost as much as the chunk's search). An empty display column
            # stands for "the same as p(y|t)".
            path = Path(spill_dir) / ("chunk-" + "-".join(map(str, index)) + ".npy")
            with path.open("wb") as file:
                for column in leaves[:3] + (np.zeros(0) if display is p_y else display, leaf_known):
                    np.save(file, column, allow_pickle=False)
            leaves = str(path)
    return ChunkSummary(
        index=index,
        weight=total,
        occupied=occupied,
        root_value=float(root_value),
        I_TY=float(tree.I_TY),
        I_TX=float(tree.I_TX),
        I_XY=float(tree.I_XY),
        H_X=float(tree.H_X),
        n_leaves=int(tree.n_leaves),
        known_cells=known_cells,
        known_occupied=known_occupied,
        unknown_samples=unknown_samples,
        leaves=leaves,
    )


def _global_rows(leaves: np.ndarray, index: np.ndarray, level_offset: int, chain: int) -> np.ndarray:
    """A chunk's leaf rows ``(k, i)`` as global nodes ``(level_offset + k, index * 2**(chain +
    k) + i)`` (a new int64 array): one shift a level when the rows are sorted by level (as a
    tree's leaves are), the offsets of a run of one level added at once."""
    rows = np.array(leaves, dtype=np.int64)
    levels = rows[:, 0]
    if levels.size and np.all(levels[1:] >= levels[:-1]):
        bounds = np.searchsorted(levels, np.arange(int(levels[0]), int(levels[-1]) + 2))
        for level, (first, last) in enumerate(zip(bounds[:-1], bounds[1:]), start=int(levels[0])):
            if last > first:
                # Axis by axis, a scalar added down a column: a (rows, d) block plus a (d,) row
                # loops d cells at a time (measured: 5x slower).
                for axis, offset in enumerate(index.tolist(), start=1):
                    rows[first:last, axis] += offset << (chain + level)
    else:
        rows[:, 1:] += index[None, :] << (chain + levels)[:, None]
    rows[:, 0] += level_offset
    return rows


@dataclass(frozen=True)
class ChunkData:
    """One chunk read: its :class:`~ibtree.Problem` (None without weight) and its sums.

    Attributes
    ----------
    problem : Problem or None
    shape : tuple of int
    weight, occupied : float
        ``W_c = sum w(x)`` and ``sum p(y=1|x) w(x)`` (unnormalised).
    known : ndarray of bool or None
        The chunk's known mask (None: every cell known).
    known_cells : int
    known_occupied : float
        ``sum p(y=1|x)`` over the known cells, unweighted.
    """

    problem: object
    shape: tuple[int, ...]
    weight: float
    occupied: float
    known: object
    known_cells: int
    known_occupied: float


def chunk_box(source: RasterSource, index, side: int) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """``(lower, upper)`` cells of chunk ``index`` (cropped to the grid).

    >>> from ibtree.io.rasters import ArraySource
    >>> chunk_box(ArraySource(np.zeros((5, 9))), (1, 2), 4)
    ((4, 8), (5, 9))
    """
    lower = tuple(int(i) * side for i in index)
    return lower, tuple(min(a + side, s) for a, s in zip(lower, source.shape))


def leaf_cells_of(leaves: np.ndarray, depth: int, shape) -> np.ndarray:
    """Cells inside a grid of ``shape`` (tree depth ``depth``) of every leaf row ``(level,
    i_0, ...)``, int64: a power of two per level when the grid is the whole cube, else each
    box clipped to the grid.

    >>> leaf_cells_of(np.array([[1, 0, 0], [1, 1, 1], [2, 0, 2]]), 2, (3, 4)).tolist()
    [4, 2, 1]
    """
    levels = leaves[:, 0]
    if all(s == 1 << depth for s in shape):
        return np.left_shift(np.int64(1), len(shape) * (depth - levels))
    size = np.left_shift(np.int64(1), depth - levels)
    cells = np.ones(leaves.shape[0], dtype=np.int64)
    for axis, extent in enumerate(shape):
        lower = leaves[:, 1 + axis] * size
        cells *= np.minimum(lower + size, extent) - lower
    return cells


def raw_dtype(source: RasterSource) -> np.dtype:
    """The dtype of the source's stored occupancy values, from one cell (read once per solve:
    a read decodes a whole stored chunk, however few cells it asks for)."""
    origin = (0,) * len(source.shape)
    return np.asarray(source.read_raw(origin, (1,) * len(source.shape))[0]).dtype


def read_chunk(source: RasterSource, lower, upper, stored_dtype=None, stored=None) -> ChunkData:
    """Read the box ``lower <= index < upper`` into the chunk's problem.

    A map of bytes (``uint8``, ``p = v / 255``) with neither prior nor known mask stays
    bytes: the problem is :meth:`Problem.from_occupancy(values, levels=255)
    <ibtree.Problem.from_occupancy>`, whose levels are counted
    (:mod:`ibtree.core.counting`), not converted to float; a chunk of only 0 and 255 is the
    bool map ``values == 255`` (the binary counting pass). Otherwise the validated float
    values, the weights and the mask of :meth:`RasterSource.read`, the mask carried by the
    problem (unknown is not zero weight: the chunk's display values and known counts are
    then those of the in-memory solve). ``stored_dtype``: the source's :func:`raw_dtype`,
    when known (else read here). ``stored``: a :class:`~ibtree.scale.stored.StoredBytes` of
    the source, which reads its bytes without zarr (a chunk it cannot read, e.g. a damaged
    one, is read through zarr, which names the fault).
    """
    shape = tuple(b - a for a, b in zip(lower, upper))
    if not source.has_weights:
        if stored_dtype is None:
            stored_dtype = np.asarray(source.read_raw(lower, tuple(a + 1 for a in lower))[0]).dtype
        if stored_dtype == np.uint8:
            values = None
            if stored is not None:
                try:
                    values = stored.read(lower, upper)
                except Exception:  # noqa: BLE001 - zarr reads it again and says what is wrong
                    values = None
            if values is None:
                values = np.ascontiguousarray(source.read_raw(lower, upper)[0], dtype=np.uint8)
            full = values == 255
            n_full = int(np.count_nonzero(full))
            if int(np.count_nonzero(values)) == n_full:
                # Only 0 and 255 (free or occupied): the binary counting pass, a bool map,
                # which counts cells instead of summing levels (the same problem: p is 0 or 1).
                del values
                problem = Problem.from_occupancy(full)
                return ChunkData(problem, shape, float(full.size), float(n_full), None, int(full.size), float(n_full))
            del full
            occupied = int(values.sum(dtype=np.int64)) / 255.0
            problem = Problem.from_occupancy(values, levels=255)
            return ChunkData(problem, shape, float(values.size), occupied, None, int(values.size), occupied)
    occupancy, weight, known = source.read(lower, upper)
    if known is None:
        known_cells, known_occupied = int(occupancy.size), float(occupancy.sum())
    else:
        known_cells, known_occupied = int(np.count_nonzero(known)), float(occupancy[known].sum())
    if weight is None:
        total = float(occupancy.size)
        # Every cell weighs 1: with every cell known too, the sum above is this one.
        occupied = known_occupied if known is None else float(occupancy.sum())
    else:
        total = float(weight.sum())
        occupied = float((occupancy * weight).sum())
    problem = Problem.from_occupancy(occupancy, prior=weight, known=known) if total > 0 else None
    return ChunkData(problem, shape, total, occupied, known, known_cells, known_occupied)


def _unknown_samples(known, lower, upper, shape, samples):
    """Preview pixels ``(r, c)`` whose sample cell lies in the box and is unknown, (n, 2)."""
    if known is None or samples is None:
        return None
    factor, slice_index = samples
    if slice_index is not None:
        if not lower[2] <= slice_index < upper[2]:
            return None
        known = known[:, :, slice_index - lower[2]]
    picked = []
    for axis in (0, 1):
        cells = np.minimum(np.arange(math.ceil(shape[axis] / factor)) * factor + factor // 2, shape[axis] - 1)
        pixels = np.flatnonzero((lower[axis] <= cells) & (cells < upper[axis]))
        picked.append((pixels, cells[pixels] - lower[axis]))
    (rows, row_cells), (columns, column_cells) = picked
    unknown = np.argwhere(~known[np.ix_(row_cells, column_cells)])
    if not unknown.size:
        return None
    return np.column_stack([rows[unknown[:, 0]], columns[unknown[:, 1]]]).astype(np.int64)


#: The per-leaf columns every sink is given, in order.
LEAF_COLUMNS = ("rows", "p_t", "p_y_given_t", "p_y_given_t_display", "known_cells")


def load_leaves(leaves):
    """The leaf columns of a summary, read back (and the file removed) when spilled."""
    if isinstance(leaves, str):
        with open(leaves, "rb") as file:
            rows, p_t, p_y, display, known = (np.load(file, allow_pickle=False) for _name in LEAF_COLUMNS)
        Path(leaves).unlink()
        return rows, p_t, p_y, (p_y if display.ndim == 1 else display), known
    return leaves
