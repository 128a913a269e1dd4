"""Q-tree search and Greedy on maps larger than memory, chunk by chunk (optionally on Dask).

The grid is cut into aligned blocks of side ``2**m`` cells: each block is the set of cells
of one node ``(k0, j)`` of T_W at level ``k0 = depth - m``, so its cells form a subtree of
T_W. Every measure is a sum over nodes (DESIGN.md section 2), and the search needs, from each
subtree, only what its ancestors use:

1. **Chunk pass.** Each chunk is solved on its own as an ordinary :class:`~ibtree.problem.Problem`
   (its prior normalised within the chunk). ``a(t)``, ``b(t)``, ``dL(t)`` and ``Q(t)`` are
   homogeneous of degree 1 in the masses (``phi(s v) = s phi(v) + s v log s`` and the
   ``log s`` terms cancel in every difference), so the chunk's quantities on the global scale
   are its local ones times ``s = W_c / W``, the chunk's share of the total prior weight: no
   global normalisation pass is needed, and the rescaling is one multiplication (exact to
   rounding). A chunk reports its root's ``Q`` value (Q-tree search: the local optimum's
   Lagrangian) or whether Greedy expands its root, its mass ``p(t, y)``, ``I(X;Y)`` and
   ``H(X)`` of its subtree and, when its root could be expanded at all, its leaves.
2. **Top.** The nodes above level ``k0`` are solved from the chunks' masses (a small problem
   of one cell per chunk, through :func:`~ibtree.levels.compute_levels`), with the chunks'
   ``Q`` values in place of the zeros at its cells.
3. **Emission.** The leaves of the top, and those of every chunk whose root is interior,
   are written chunk by chunk to a sink (kept in memory, a zarr leaf table, a preview).

Unknown is not zero weight: each chunk's problem carries the map's known mask, so a leaf's
``p_y_given_t_display`` (a conditional: the chunk's own value is the global one) and its
count of known cells are those of the in-memory abstraction; the top's leaves get theirs
from the chunks' known-cell counts and unweighted ``sum p(y=1|x)`` over known cells. The
cells' mask itself is never gathered: :func:`chunked_document` reads it as run lengths from
the source, and a :class:`PreviewImage` gets the known bits of its sample cells from the
chunk pass.

Peak memory is that of one chunk's solve per worker, plus the leaves held until emitted
(never more than the output), whatever the map size. The result equals the in-memory
solve: same leaves, measures within rounding (about 1e-15 relative), except for betas
within rounding of a breakpoint, where the two computations may break the tie differently.
"""

from __future__ import annotations

import math
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError
from .graph import leaf_boxes
from . import kernels
from .levels import FUSED_LOADS_NUMBA_FROM, compute_levels, level_shape, sum_children, upsample
from .problem import Problem
from .rasters import RasterSource
from .search import greedy_search, q_tree_search, validate_beta

__all__ = [
    "ChunkSummary",
    "ChunkedSolution",
    "chunked_document",
    "LeafCollector",
    "ZarrLeafWriter",
    "PreviewImage",
    "solve_chunked",
    "default_chunk_side",
    "connect_scheduler",
    "SCHEDULERS",
]

#: Local Dask schedulers ``solve_chunked`` accepts by name (anything else: a distributed address).
SCHEDULERS = ("threads", "processes")
#: Default chunk: about 4 M cells (2-D: 2048 x 2048; one chunk's solve then needs ~0.3 GB).
DEFAULT_CHUNK_CELLS = 1 << 22


def default_chunk_side(ndim: int) -> int:
    """Chunk side ``2**m`` with ``(2**m)**ndim <= DEFAULT_CHUNK_CELLS`` (2-D: 2048, 3-D: 128).

    >>> default_chunk_side(2), default_chunk_side(3)
    (2048, 128)
    """
    return 1 << (int(math.log2(DEFAULT_CHUNK_CELLS)) // ndim)


def _depth_for(shape) -> int:
    return int(max(int(s) - 1 for s in shape)).bit_length()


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
        own :class:`~ibtree.abstraction.Abstraction` (conditionals: scale-free) and the
        number of known cells of every leaf; or the ``.npz`` file holding them; None when the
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

    def without_leaves(self) -> "ChunkSummary":
        """The same summary with ``leaves`` dropped (what crosses the network first)."""
        return ChunkSummary(**{**self.__dict__, "leaves": None})


def solve_chunk(source: RasterSource, index, side: int, beta: float, algorithm: str,
                spill_dir: str | None = None, samples=None, compiled: bool = False) -> ChunkSummary:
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
        Write the chunk's leaves to a ``.npz`` file there instead of returning them.
    samples : tuple (factor, slice_index), optional
        The sample cells of a :class:`PreviewImage` (:meth:`PreviewImage.geometry`): the
        summary then lists those of them in this chunk that are unknown.
    compiled : bool, optional
        Load the compiled kernels (:func:`ibtree.kernels.compiled`) in this process first,
        so that a chunk of at least :data:`ibtree.levels.FUSED_FROM` cells takes the fused
        level pass: :func:`solve_chunked` asks for it when the whole map is large enough
        for an in-memory solve to load them (the cost of loading, about a second per
        process, is the map's, not the chunk's).
    """
    if compiled:
        kernels.compiled()
    index = tuple(int(i) for i in index)
    lower = tuple(i * side for i in index)
    upper = tuple(min(a + side, s) for a, s in zip(lower, source.shape))
    occupancy, weight, known = source.read(lower, upper)
    if known is None:
        known_cells, known_occupied = int(occupancy.size), float(occupancy.sum())
    else:
        known_cells, known_occupied = int(np.count_nonzero(known)), float(occupancy[known].sum())
    unknown_samples = _unknown_samples(known, lower, upper, source.shape, samples)
    if weight is None:
        total = float(occupancy.size)
        # Every cell weighs 1: with every cell known too, the sum above is this one.
        occupied = known_occupied if known is None else float(occupancy.sum())
    else:
        total = float(weight.sum())
        occupied = float((occupancy * weight).sum())
    if not total > 0:
        return ChunkSummary(index, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, known_cells, known_occupied,
                            unknown_samples)
    # Unknown is not zero weight: the chunk's problem carries the mask, so that its
    # abstraction's display values (and known counts) are those of the in-memory solve.
    levels = compute_levels(Problem.from_occupancy(occupancy, prior=weight, known=known))
    search = q_tree_search if algorithm == "qtree" else greedy_search
    tree = search(levels, beta)
    expanded = tree.interior.shape[0] > 0
    local_depth = _depth_for(occupancy.shape)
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
        rows = np.array(tree.leaves, dtype=np.int64)
        # Local node (k, i) -> global node (k0 + chain + k, j * 2**(chain + k) + i).
        k0 = _depth_for(source.shape) - (side.bit_length() - 1)
        shift = chain + rows[:, 0]
        rows[:, 1:] += np.asarray(index, dtype=np.int64)[None, :] << shift[:, None]
        rows[:, 0] += k0 + chain
        leaf_known = np.array(tree.leaf_cells if known is None else tree.leaf_known_cells, dtype=np.int64)
        leaves = (rows, np.array(tree.p_t), np.array(tree.p_y_given_t), np.array(tree.p_y_given_t_display),
                  leaf_known)
        if spill_dir is not None:
            path = Path(spill_dir) / ("chunk-" + "-".join(map(str, index)) + ".npz")
            np.savez(path, **dict(zip(_LEAF_COLUMNS, leaves)))
            leaves = str(path)
    return ChunkSummary(
        index=index, weight=total, occupied=occupied, root_value=float(root_value),
        I_TY=float(tree.I_TY), I_TX=float(tree.I_TX), I_XY=float(tree.I_XY), H_X=float(tree.H_X),
        n_leaves=int(tree.n_leaves), known_cells=known_cells, known_occupied=known_occupied,
        unknown_samples=unknown_samples, leaves=leaves,
    )


#: The per-leaf columns every sink is given, in order.
_LEAF_COLUMNS = ("rows", "p_t", "p_y_given_t", "p_y_given_t_display", "known_cells")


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


def _load_leaves(leaves):
    if isinstance(leaves, str):
        with np.load(leaves) as archive:
            result = tuple(archive[name] for name in _LEAF_COLUMNS)
        Path(leaves).unlink()
        return result
    return leaves


# -- sinks ---------------------------------------------------------------------------------------
class LeafCollector:
    """Sink that keeps the leaves in memory; :meth:`arrays` sorts them as Abstraction does."""

    def __init__(self) -> None:
        self._parts: list[tuple[np.ndarray, ...]] = []

    def open(self, n_leaves: int, ndim: int, n_classes: int, attrs: dict) -> None:
        self.attrs = attrs

    def write(self, rows, p_t, p_y_given_t, p_y_given_t_display, known_cells) -> None:
        self._parts.append((rows, p_t, p_y_given_t, p_y_given_t_display, known_cells))

    def arrays(self, ndim: int) -> tuple[np.ndarray, ...]:
        """``(leaves, p_t, p_y_given_t, p_y_given_t_display, known_cells)`` sorted by level,
        then lexicographically."""
        if not self._parts:
            return (np.empty((0, 1 + ndim), np.int64), np.empty(0), np.empty((0, 2)), np.empty((0, 2)),
                    np.empty(0, np.int64))
        columns = [np.concatenate([part[i] for part in self._parts]) for i in range(len(_LEAF_COLUMNS))]
        order = np.lexsort(columns[0].T[::-1])
        return tuple(column[order] for column in columns)

    def close(self) -> None:
        pass


class ZarrLeafWriter:
    """Sink that writes the leaf table to a new zarr group, chunk by chunk.

    The group (built under a temporary name beside ``path``, renamed by :meth:`close`)
    holds ``leaves`` (int64, ``(n_leaves, 1 + d)`` rows ``(level, i_0, ...)``), ``p_t``
    (float64, ``(n_leaves,)``), ``p_y_given_t`` (float64, ``(n_leaves, K)``, NaN where
    ``p_t = 0``), ``p_y_given_t_display`` (float64, ``(n_leaves, K)``: what a writer shows for
    the leaf's known cells, as :attr:`Abstraction.p_y_given_t_display
    <ibtree.abstraction.Abstraction.p_y_given_t_display>`; NaN only for a leaf without any
    known cell) and ``known_cells`` (int64, ``(n_leaves,)``: how many of the leaf's cells
    were observed; the leaf's known fraction is that over its cell count inside the grid),
    in the order the chunks were emitted (the top's leaves first), and the attribute
    ``ibtree`` with the format, the solve's parameters and its measures in bits. Which cells
    of a leaf are unknown is the input's own ``known`` mask; the leaf table holds counts.
    """

    ROWS_PER_CHUNK = 1 << 18

    def __init__(self, path) -> None:
        self.path = Path(path)
        if self.path.suffix.lower() != ".zarr":
            raise InputError(f"{self.path}: the leaf table must be a .zarr store")
        if self.path.exists():
            raise InputError(f"{self.path}: exists already; remove it or choose another path")
        folder = self.path.parent if str(self.path.parent) else Path(".")
        if not folder.is_dir():
            raise InputError(f"{self.path}: cannot write: folder {str(folder)!r} does not exist")
        self._temporary = None

    def open(self, n_leaves: int, ndim: int, n_classes: int, attrs: dict) -> None:
        import secrets

        import zarr

        self._temporary = self.path.parent / f".{self.path.name}.{secrets.token_hex(4)}.part"
        group = zarr.open_group(str(self._temporary), mode="w-")
        self._attrs = attrs
        self._group = group
        rows = max(1, min(self.ROWS_PER_CHUNK, n_leaves))
        self._arrays = (
            group.create_array("leaves", shape=(n_leaves, 1 + ndim), chunks=(rows, 1 + ndim), dtype="int64"),
            group.create_array("p_t", shape=(n_leaves,), chunks=(rows,), dtype="float64"),
            group.create_array("p_y_given_t", shape=(n_leaves, n_classes), chunks=(rows, n_classes),
                               dtype="float64", fill_value=np.nan),
            group.create_array("p_y_given_t_display", shape=(n_leaves, n_classes), chunks=(rows, n_classes),
                               dtype="float64", fill_value=np.nan),
            group.create_array("known_cells", shape=(n_leaves,), chunks=(rows,), dtype="int64"),
        )
        self._rows = rows
        self._written = 0
        self._pending: list[tuple[np.ndarray, ...]] = []
        self._pending_rows = 0

    def write(self, *columns) -> None:
        # Whole zarr chunks only: a write into part of a chunk reads, decompresses and
        # rewrites all of it, so a chunk written piece by piece costs its size each time.
        self._pending.append(columns)
        self._pending_rows += columns[0].shape[0]
        if self._pending_rows >= self._rows:
            self._flush(whole_chunks=True)

    def _flush(self, *, whole_chunks: bool) -> None:
        if not self._pending:
            return
        columns = [np.concatenate(parts) for parts in zip(*self._pending)]
        count = self._pending_rows - self._pending_rows % self._rows if whole_chunks else self._pending_rows
        end = self._written + count
        for array, values in zip(self._arrays, columns):
            array[self._written:end] = values[:count]
        self._written = end
        rest = tuple(values[count:] for values in columns)
        self._pending = [rest] if rest[0].shape[0] else []
        self._pending_rows = rest[0].shape[0]

    def close(self) -> None:
        self._flush(whole_chunks=False)
        self._group.attrs["ibtree"] = self._attrs
        self._temporary.rename(self.path)
        self._temporary = None

    def abort(self) -> None:
        if self._temporary is not None:
            shutil.rmtree(self._temporary, ignore_errors=True)
            self._temporary = None


class PreviewImage:
    """Sink that paints a picture of the abstraction, at most ``max_side`` pixels a side.

    Each pixel shows one sample cell: with ``f`` the smallest power of two such that
    ``ceil(side / f) <= max_side`` on both axes, pixel ``(r, c)`` samples cell
    ``(min(r f + f // 2, rows - 1), min(c f + f // 2, columns - 1))``, and has the colour
    :meth:`~ibtree.abstraction.Abstraction.render_image` gives that cell (without borders):
    its leaf's :func:`~ibtree.abstraction.leaf_colours` of ``p_y_given_t_display``, or
    :data:`~ibtree.abstraction.UNKNOWN_RGB` when the sample cell itself is unknown (its own
    known bit, which the chunk pass reads and :meth:`mark_unknown` paints). So at ``f = 1``
    the preview is the in-memory rendering itself. 3-D maps show the middle slice along the
    last axis, as ``render_image`` does. Memory: the picture only.
    """

    def __init__(self, max_side: int = 2048) -> None:
        self.max_side = int(max_side)

    def geometry(self, shape) -> tuple[int, int | None]:
        """``(f, slice_index)`` for a map of ``shape``: the sampling factor and, for 3-D maps,
        the index of the slice drawn (None otherwise).

        >>> PreviewImage(100).geometry((300, 90, 7))
        (4, 3)
        """
        shape = tuple(shape)
        factor = 1
        while max(math.ceil(s / factor) for s in shape[:2]) > self.max_side:
            factor *= 2
        return factor, (shape[2] // 2 if len(shape) == 3 else None)

    def open(self, n_leaves: int, ndim: int, n_classes: int, attrs: dict) -> None:
        from .abstraction import UNKNOWN_RGB

        shape = tuple(attrs["shape"])
        if ndim not in (2, 3):
            raise InputError(f"--png: a preview needs a 2-D or 3-D map, got {ndim} dimensions")
        self.depth = attrs["depth"]
        self.grid = shape[:2]
        self.factor, self.slice_index = self.geometry(shape)
        # Palette slot 0: the unknown colour; the leaves' colours are added as they come.
        self._packed = _pack(UNKNOWN_RGB)
        self.indices = np.zeros(tuple(math.ceil(s / self.factor) for s in self.grid), dtype=np.uint8)

    def _colour_indices(self, p_y_given_t_display: np.ndarray) -> np.ndarray:
        """Palette slot of every leaf's colour, adding new colours to the palette."""
        from .abstraction import leaf_colours

        packed = _pack(leaf_colours(p_y_given_t_display))
        new = np.setdiff1d(packed, self._packed)
        if self._packed.size + new.size > 256:
            raise InputError("--png: the preview needs more than 256 colours (a binary map never does)")
        self._packed = np.concatenate([self._packed, new])
        order = np.argsort(self._packed)
        return order[np.searchsorted(self._packed, packed, sorter=order)].astype(np.uint8)

    def write(self, rows, p_t, p_y_given_t, p_y_given_t_display, known_cells) -> None:
        size = np.int64(1) << (self.depth - rows[:, 0])
        if self.slice_index is not None:
            inside = (rows[:, 3] * size <= self.slice_index) & (self.slice_index < (rows[:, 3] + 1) * size)
            rows, size, p_y_given_t_display = rows[inside], size[inside], p_y_given_t_display[inside]
        colour = self._colour_indices(p_y_given_t_display)
        f = self.factor
        big = size >= f
        # Leaves at least f cells wide cover whole aligned blocks of (size / f) pixels.
        for width in np.unique(size[big] // f):
            pick = np.flatnonzero(big & (size // f == width))
            offsets = np.arange(width)
            r = (rows[pick, 1, None] * width + offsets)[:, :, None]
            c = (rows[pick, 2, None] * width + offsets)[:, None, :]
            r, c = np.broadcast_arrays(r, c)
            keep = (r < self.indices.shape[0]) & (c < self.indices.shape[1])
            self.indices[r[keep], c[keep]] = np.broadcast_to(colour[pick, None, None], r.shape)[keep]
        # Smaller leaves hold at most one sample cell: the one of the f-block they lie in.
        small = np.flatnonzero(~big)
        if small.size:
            lower = rows[small, 1:3] * size[small, None]
            pixel = lower // f
            sample = np.minimum(pixel * f + f // 2, np.asarray(self.grid) - 1)
            hit = ((lower <= sample) & (sample < lower + size[small, None])).all(axis=1)
            self.indices[pixel[hit, 0], pixel[hit, 1]] = colour[small[hit]]

    def mark_unknown(self, pixels: np.ndarray) -> None:
        """Paint the pixels ``(r, c)`` (shape (n, 2)) whose sample cell is unknown."""
        self.indices[pixels[:, 0], pixels[:, 1]] = 0

    def close(self) -> None:
        pass

    def image(self) -> tuple[np.ndarray, np.ndarray]:
        """``(indices, palette)``: the picture is ``palette[indices]`` (uint8 RGB)."""
        packed = self._packed
        palette = np.stack([(packed >> 16) & 255, (packed >> 8) & 255, packed & 255], axis=1).astype(np.uint8)
        return self.indices, palette


def _pack(colours: np.ndarray) -> np.ndarray:
    """RGB rows (n, 3) uint8 as ints ``r << 16 | g << 8 | b``."""
    colours = colours.astype(np.int64)
    return (colours[:, 0] << 16) | (colours[:, 1] << 8) | colours[:, 2]


class _Sinks:
    """Several sinks fed the same leaves."""

    def __init__(self, sinks) -> None:
        self.sinks = list(sinks)

    def open(self, *args) -> None:
        for sink in self.sinks:
            sink.open(*args)

    def write(self, *args) -> None:
        for sink in self.sinks:
            sink.write(*args)

    def mark_unknown(self, pixels) -> None:
        for sink in self.sinks:
            if hasattr(sink, "mark_unknown"):
                sink.mark_unknown(pixels)

    def close(self) -> None:
        for sink in self.sinks:
            sink.close()

    def abort(self) -> None:
        for sink in self.sinks:
            if hasattr(sink, "abort"):
                sink.abort()


# -- result ----------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ChunkedSolution:
    """The result of :func:`solve_chunked`: measures in bits, and the leaves if collected.

    Attributes
    ----------
    shape, depth, beta, algorithm, chunk_side
        The map and the solve's parameters.
    I_TX, I_TY, I_XY, H_X, lagrangian : float
        As for :class:`~ibtree.abstraction.Abstraction`.
    n_leaves : int
    leaves : ndarray of int64, shape (n_leaves, 1 + d), or None
        Sorted as :attr:`Abstraction.leaves` (None when written to a sink instead).
    p_t : ndarray of float64, shape (n_leaves,), or None
    p_y_given_t : ndarray of float64, shape (n_leaves, K), or None
        NaN where ``p(t) = 0``.
    p_y_given_t_display : ndarray of float64, shape (n_leaves, K), or None
        As :attr:`Abstraction.p_y_given_t_display`: ``p(y|t)`` where ``p(t) > 0``, else the
        unweighted mean ``p(y|x)`` of the leaf's known cells, NaN for a leaf without any.
    known_cells : ndarray of int64, shape (n_leaves,), or None
        Known cells of every leaf (:attr:`Abstraction.leaf_known_cells`). The cells' own
        mask is not held (it is the map's size): :meth:`known_fraction` and :attr:`any_known`
        are per leaf, :func:`chunked_document` reads the mask from the source.
    n_chunks, n_expanded_chunks : int
        Chunks of the map, and those whose root is interior.
    """

    shape: tuple[int, ...]
    depth: int
    beta: float
    algorithm: str
    chunk_side: int
    I_TX: float
    I_TY: float
    I_XY: float
    H_X: float
    lagrangian: float
    n_leaves: int
    n_chunks: int
    n_expanded_chunks: int
    leaves: np.ndarray | None = None
    p_t: np.ndarray | None = None
    p_y_given_t: np.ndarray | None = None
    p_y_given_t_display: np.ndarray | None = None
    known_cells: np.ndarray | None = None

    @property
    def n_cells(self) -> int:
        """Cells of the grid."""
        return int(np.prod(self.shape))

    @property
    def metrics(self) -> dict:
        """The measures as :attr:`Abstraction.metrics` gives them."""
        return {"I_TX": self.I_TX, "I_TY": self.I_TY, "I_XY": self.I_XY, "H_X": self.H_X,
                "lagrangian": self.lagrangian, "n_leaves": self.n_leaves, "n_cells": self.n_cells}

    @property
    def leaf_cells(self) -> np.ndarray:
        """Cells of every leaf inside the grid, shape (n_leaves,) int64."""
        size = (np.int64(1) << (self.depth - self.leaves[:, 0]))[:, None]
        lower = self.leaves[:, 1:] * size
        return np.prod(np.minimum(lower + size, np.asarray(self.shape)) - lower, axis=1)

    @property
    def known_fraction(self) -> np.ndarray:
        """Share of every leaf's cells that are known, in [0, 1], shape (n_leaves,)."""
        return self.known_cells / self.leaf_cells

    @property
    def any_known(self) -> np.ndarray:
        """Whether any cell of the leaf is known (False: the leaf is unknown space), (n_leaves,)."""
        return self.known_cells > 0


def chunked_document(solution: ChunkedSolution, source: RasterSource, frame=None) -> dict:
    """The ``ibtree.abstraction/1`` JSON document of a chunked solution (its leaves collected).

    The fields of :func:`ibtree.export.abstraction_document`, so that :func:`ibtree.load`
    reads it into the in-memory solve's abstraction: ``leaves``, ``metrics``, ``p_t``,
    ``p_y_given_t`` and ``p_y_given_t_display`` (``null`` rows as there), and ``known``, the
    cells' mask as run lengths (:meth:`~ibtree.rasters.RasterSource.known_runs`, read from
    ``source`` slab by slab: memory is the runs, which are part of the output); plus
    ``known_cells``, the known cells of every leaf. With a frame (default the source's, e.g.
    a GeoTIFF's), ``frame`` and ``leaf_boxes``.

    Examples
    --------
    >>> import ibtree
    >>> from ibtree.rasters import ArraySource
    >>> known = np.ones((4, 4), dtype=bool); known[0, 0] = False
    >>> source = ArraySource(np.zeros((4, 4)), known=known)
    >>> document = chunked_document(solve_chunked(source, 10, chunk_side=2), source)
    >>> document["known"]["runs"], document["known_cells"]
    ([1, 15], [15])
    """
    from .export import as_json_lists, leaf_table_content

    if frame is None:
        frame = source.frame
    boxes = None if frame is None else frame.boxes(*leaf_boxes(solution.leaves, solution.depth, solution.shape))
    document = as_json_lists(leaf_table_content(
        algorithm=solution.algorithm, beta=solution.beta, shape=solution.shape, depth=solution.depth,
        leaves=solution.leaves, metrics=solution.metrics, p_t=solution.p_t,
        p_y_given_t=solution.p_y_given_t, p_y_given_t_display=solution.p_y_given_t_display,
        known=source.known_runs(), frame=frame, frame_boxes=boxes,
    ))
    document["known_cells"] = solution.known_cells.tolist()
    return document


# -- schedulers ------------------------------------------------------------------------------------
#: Seconds :func:`connect_scheduler` waits for a scheduler to answer.
CONNECT_TIMEOUT_S = 10.0


def connect_scheduler(address: str, *, timeout: float | None = None):
    """A ``distributed.Client`` of the scheduler at ``address`` (e.g. ``tcp://127.0.0.1:8786``).

    Raises
    ------
    InputError
        Not an address, or no scheduler answers there within ``timeout`` seconds (default
        :data:`CONNECT_TIMEOUT_S`).
    """
    if "://" not in address:
        raise InputError(
            f"--scheduler: expected threads, processes or a dask.distributed address such as "
            f"tcp://127.0.0.1:8786, got {address!r}"
        )
    try:
        from distributed import Client
    except ImportError:
        raise InputError("--scheduler: an address needs dask.distributed: pip install 'ibtree[outofcore]'") from None
    try:
        return Client(address, timeout=CONNECT_TIMEOUT_S if timeout is None else timeout, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as error:
        raise InputError(f"--scheduler: cannot reach a dask scheduler at {address} ({error})") from None


def _run_chunks(source, indices, side, beta, algorithm, scheduler, spill_dir, samples):
    """Summaries of every chunk and a function fetching the leaves of one (by position)."""
    # The same choice as an in-memory solve of the whole map (ibtree.levels.compute_levels).
    compiled = int(np.prod(source.shape, dtype=np.int64)) >= FUSED_LOADS_NUMBA_FROM
    if scheduler is None:
        summaries = [solve_chunk(source, index, side, beta, algorithm, spill_dir, samples, compiled)
                     for index in indices]
        return summaries, lambda position: _load_leaves(summaries[position].leaves), lambda: None
    if isinstance(scheduler, str) and scheduler in SCHEDULERS:
        import dask

        tasks = [dask.delayed(solve_chunk, pure=False)(source, index, side, beta, algorithm, spill_dir, samples,
                                                       compiled)
                 for index in indices]
        summaries = list(dask.compute(*tasks, scheduler=scheduler))
        return summaries, lambda position: _load_leaves(summaries[position].leaves), lambda: None
    client = scheduler
    futures = client.map(solve_chunk, [source] * len(indices), indices, [side] * len(indices),
                         [beta] * len(indices), [algorithm] * len(indices), [None] * len(indices),
                         [samples] * len(indices), [compiled] * len(indices), pure=False)
    summaries = client.gather(client.map(ChunkSummary.without_leaves, futures, pure=False))

    def fetch(position):
        leaves = client.gather(futures[position]).leaves
        futures[position].release()
        return leaves

    def release():
        for future in futures:
            future.release()

    return summaries, fetch, release


# -- the top of the tree ---------------------------------------------------------------------------
def solve_chunked(
    source: RasterSource, beta, *, algorithm: str = "qtree", chunk_side: int | None = None,
    scheduler=None, sink=None,
) -> ChunkedSolution:
    """Q-tree search or Greedy on a map read chunk by chunk.

    Parameters
    ----------
    source : RasterSource
        The map (:func:`ibtree.rasters.open_raster`, or :class:`~ibtree.rasters.ArraySource`).
    beta : float
        Trade-off ``> 0``; ``inf`` allowed.
    algorithm : {"qtree", "greedy"}, optional
    chunk_side : int, optional
        Side ``2**m`` of the chunks (a power of two; default :func:`default_chunk_side`).
        Clipped to the padded grid's side.
    scheduler : None, "threads", "processes" or distributed.Client, optional
        None runs the chunks one after the other in this process; the names use Dask's local
        schedulers; a ``distributed.Client`` (:func:`connect_scheduler`) runs them on its
        cluster (workers must be able to open the source's path).
    sink : LeafCollector, ZarrLeafWriter, PreviewImage, or a list of them, optional
        Where the leaves go; default: collected and returned in the solution (also when a
        list holds a :class:`LeafCollector`).

    Returns
    -------
    ChunkedSolution

    Examples
    --------
    >>> import numpy as np, ibtree
    >>> from ibtree.rasters import ArraySource
    >>> occupancy = np.zeros((8, 8)); occupancy[5:, 6:] = 1.0
    >>> chunked = solve_chunked(ArraySource(occupancy), 10, chunk_side=4)
    >>> direct = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), 10)
    >>> bool((chunked.leaves == direct.leaves).all()), round(chunked.I_TY - direct.I_TY, 12)
    (True, 0.0)
    """
    beta = validate_beta(beta)
    if algorithm not in ("qtree", "greedy"):
        raise InputError(f"algorithm: expected 'qtree' or 'greedy', got {algorithm!r}")
    shape = tuple(source.shape)
    ndim = len(shape)
    depth = _depth_for(shape)
    side = default_chunk_side(ndim) if chunk_side is None else int(chunk_side)
    if side < 1 or side & (side - 1):
        raise InputError(f"chunk side: expected a power of two >= 1, got {chunk_side!r}")
    side = min(side, 1 << depth)
    m = side.bit_length() - 1
    k0 = depth - m
    grid = tuple(math.ceil(s / side) for s in shape)
    indices = list(np.ndindex(*grid))
    spill = tempfile.mkdtemp(prefix="ibtree-chunks-") if not _is_client(scheduler) else None
    sink = LeafCollector() if sink is None else sink
    sinks = list(sink) if isinstance(sink, (list, tuple)) else [sink]
    collectors = [item for item in sinks if isinstance(item, LeafCollector)]
    previews = [item for item in sinks if isinstance(item, PreviewImage)]
    if len(previews) > 1:
        raise InputError("solve_chunked: at most one PreviewImage per solve")
    # The preview's sample cells: each chunk reports those of them that are unknown.
    samples = previews[0].geometry(shape) if previews and ndim in (2, 3) else None
    sink = _Sinks(sinks)
    release = lambda: None  # noqa: E731
    try:
        summaries, fetch, release = _run_chunks(source, indices, side, beta, algorithm, scheduler, spill, samples)
        solution = _solve_top(summaries, fetch, shape, depth, k0, side, grid, beta, algorithm, sink)
    except BaseException:
        sink.abort()
        raise
    finally:
        release()
        if spill is not None:
            shutil.rmtree(spill, ignore_errors=True)
    if collectors:
        columns = collectors[0].arrays(ndim)
        for array in columns:
            array.flags.writeable = False
        names = ("leaves", "p_t", "p_y_given_t", "p_y_given_t_display", "known_cells")
        solution = ChunkedSolution(**{**solution.__dict__, **dict(zip(names, columns))})
    return solution


def _is_client(scheduler) -> bool:
    return scheduler is not None and not isinstance(scheduler, str)


def _solve_top(summaries, fetch, shape, depth, k0, side, grid, beta, algorithm, sink) -> ChunkedSolution:
    ndim = len(shape)
    total = math.fsum(summary.weight for summary in summaries)
    if not total > 0:
        raise InputError("prior: all weights are zero; p(x) needs some positive mass")
    # The nodes above the chunks that meet the grid (level k0: one per chunk), as the
    # in-memory levels hold them (levels.level_shape): a long thin map has no cube of padding.
    grid = tuple(grid)
    shapes = [level_shape(grid, k0, level) for level in range(k0 + 1)]
    scale = np.zeros(grid)
    occupied = np.zeros(grid)
    root_value = np.zeros(grid)
    known_cells = np.zeros(grid, dtype=np.int64)
    known_occupied = np.zeros(grid)
    for summary in summaries:
        scale[summary.index] = summary.weight / total
        occupied[summary.index] = summary.occupied / total
        root_value[summary.index] = summary.root_value
        known_cells[summary.index] = summary.known_cells
        known_occupied[summary.index] = summary.known_occupied
    # Masses p(t, y) of every top node (class-major), its known cells and their summed
    # p(y=1|x), from the chunks' roots up.
    mass = [None] * (k0 + 1)
    counts = [None] * (k0 + 1)
    sums = [None] * (k0 + 1)
    mass[k0] = np.stack([np.maximum(scale - occupied, 0.0), occupied])
    counts[k0], sums[k0] = known_cells, known_occupied
    for level in range(k0 - 1, -1, -1):
        mass[level] = sum_children(mass[level + 1], ndim)
        counts[level] = sum_children(counts[level + 1], ndim)
        sums[level] = sum_children(sums[level + 1], ndim)
    a_top: list[np.ndarray] = []
    b_top: list[np.ndarray] = []
    i_xy = math.fsum(s.I_XY * s.weight / total for s in summaries)
    h_x = math.fsum(s.H_X * s.weight / total for s in summaries)
    if k0 > 0:
        with np.errstate(invalid="ignore", divide="ignore"):
            p_occupied = np.where(scale > 0, occupied / np.where(scale > 0, scale, 1.0), 0.5)
        p_occupied = np.clip(p_occupied, 0.0, 1.0)
        top_levels = compute_levels(Problem.from_conditional(np.stack([1 - p_occupied, p_occupied], axis=-1),
                                                             prior=scale))
        a_top = [top_levels.a[k] for k in range(k0)]
        b_top = [top_levels.b[k] for k in range(k0)]
        i_xy += top_levels.mutual_information
        h_x += top_levels.entropy
    # Decisions: Q-tree search's Q (chunk roots: their own Q on the global scale), Greedy's dL.
    if algorithm == "qtree":
        q = root_value * scale
        candidates = [None] * (k0 + 1)
        candidates[k0] = q > 0
        for level in range(k0 - 1, -1, -1):
            gain = a_top[level] if math.isinf(beta) else a_top[level] - b_top[level] / beta
            q = np.maximum(gain + sum_children(q, ndim), 0.0)
            candidates[level] = q > 0
    else:
        candidates = [(a_top[k] if math.isinf(beta) else a_top[k] - b_top[k] / beta) > 0 for k in range(k0)]
        candidates.append(root_value > 0)
    interior = []
    for level, mask in enumerate(candidates):
        interior.append(mask & upsample(interior[-1], shapes[level]) if interior else mask)
    # Top leaves: nodes at levels 0..k0 that are not interior but whose parent is (the root:
    # always a node of the tree).
    rows_parts, p_t_parts, p_y_parts, display_parts, known_parts = [], [], [], [], []
    i_ty = i_tx = 0.0
    for level in range(k0 + 1):
        present = np.ones(shapes[0], bool) if level == 0 else upsample(interior[level - 1], shapes[level])
        index = tuple(np.argwhere(present & ~interior[level]).T)
        if index[0].size:
            leaf_mass = mass[level][(slice(None),) + index].T
            rows_parts.append(np.column_stack([np.full(index[0].size, level), *index]).astype(np.int64))
            p_t = leaf_mass.sum(axis=1)
            p_y = np.full_like(leaf_mass, np.nan)
            np.divide(leaf_mass, p_t[:, None], out=p_y, where=p_t[:, None] > 0)
            # A leaf without mass shows the unweighted mean p(y|x) of its known cells, as
            # Abstraction.p_y_given_t_display; NaN when it has none.
            n_known = counts[level][index]
            display = p_y.copy()
            massless = (p_t == 0) & (n_known > 0)
            mean = sums[level][index][massless] / n_known[massless]
            display[massless] = np.column_stack([1.0 - mean, mean])
            p_t_parts.append(p_t)
            p_y_parts.append(p_y)
            display_parts.append(display)
            known_parts.append(n_known)
        if level < k0:
            i_ty += float(a_top[level][interior[level]].sum())
            i_tx += float(b_top[level][interior[level]].sum())
    expanded = [position for position, summary in enumerate(summaries) if interior[k0][summary.index]]
    i_ty += math.fsum(summaries[p].I_TY * summaries[p].weight / total for p in expanded)
    i_tx += math.fsum(summaries[p].I_TX * summaries[p].weight / total for p in expanded)
    n_top = sum(part.shape[0] for part in rows_parts)
    n_leaves = n_top + sum(summaries[p].n_leaves for p in expanded)
    lagrangian = i_ty if math.isinf(beta) else i_ty - i_tx / beta
    solution = ChunkedSolution(
        shape=tuple(shape), depth=depth, beta=float(beta), algorithm=algorithm, chunk_side=side,
        I_TX=i_tx, I_TY=i_ty, I_XY=i_xy, H_X=h_x, lagrangian=float(lagrangian), n_leaves=int(n_leaves),
        n_chunks=len(summaries), n_expanded_chunks=len(expanded),
    )
    attrs = {
        "format": "ibtree.leaves/1", "algorithm": algorithm, "beta": beta if math.isfinite(beta) else None,
        "shape": list(shape), "depth": depth, "chunk_side": side,
        "metrics": {key: (int(v) if key.startswith("n_") else float(v)) for key, v in solution.metrics.items()},
    }
    sink.open(n_leaves, ndim, 2, attrs)
    if rows_parts:
        sink.write(*(np.concatenate(parts) for parts in (rows_parts, p_t_parts, p_y_parts, display_parts,
                                                          known_parts)))
    for position in expanded:
        rows, p_t, p_y, display, known = fetch(position)
        sink.write(rows, p_t * (summaries[position].weight / total), p_y, display, known)
    unknown = [s.unknown_samples for s in summaries if s.unknown_samples is not None]
    if unknown:
        sink.mark_unknown(np.concatenate(unknown))
    sink.close()
    return solution
