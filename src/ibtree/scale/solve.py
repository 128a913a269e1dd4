"""Q-tree search and Greedy on maps larger than memory, chunk by chunk (optionally on Dask).

The grid is cut into aligned blocks of side ``2**m`` cells: each block is the set of cells
of one node ``(k0, j)`` of T_W at level ``k0 = depth - m``, so its cells form a subtree of
T_W. Every measure is a sum over nodes (DESIGN.md section 2), and the search needs, from each
subtree, only what its ancestors use:

1. **Chunk pass.** Each chunk is solved on its own as an ordinary :class:`~ibtree.Problem`
   (its prior normalised within the chunk). ``a(t)``, ``b(t)``, ``dL(t)`` and ``Q(t)`` are
   homogeneous of degree 1 in the masses (``phi(s v) = s phi(v) + s v log s`` and the
   ``log s`` terms cancel in every difference), so the chunk's quantities on the global scale
   are its local ones times ``s = W_c / W``, the chunk's share of the total prior weight: no
   global normalisation pass is needed, and the rescaling is one multiplication (exact to
   rounding). A chunk reports its root's ``Q`` value (Q-tree search: the local optimum's
   Lagrangian) or whether Greedy expands its root, its mass ``p(t, y)``, ``I(X;Y)`` and
   ``H(X)`` of its subtree and, when its root could be expanded at all, its leaves.
2. **Top.** The nodes above level ``k0`` are solved from the chunks' masses (a small problem
   of one cell per chunk, through :func:`~ibtree.compute_levels`), with the chunks'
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
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from ..core.graph import leaf_boxes
from ..core.levels import compute_levels, level_shape, sum_children, upsample
from ..core.problem import Problem, tree_depth
from ..core.search import validate_beta
from ..errors import InputError
from ..export.abstraction_format import as_json_lists, leaf_table_content, write_json_streamed
from ..io.rasters import RasterSource
from .chunks import default_chunk_side
from .constant import constant_chunks
from .schedule import is_client, run_chunks
from .sinks import LeafCollector, PreviewImage, Sinks

__all__ = ["ChunkedSolution", "chunked_document", "solve_chunked", "write_chunked_document"]


# -- result ----------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ChunkedSolution:
    """The result of :func:`solve_chunked`: measures in bits, and the leaves if collected.

    Attributes
    ----------
    shape, depth, beta, algorithm, chunk_side
        The map and the solve's parameters.
    I_TX, I_TY, I_XY, H_X, lagrangian : float
        As for :class:`~ibtree.core.abstraction.Abstraction`.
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
        return {
            "I_TX": self.I_TX,
            "I_TY": self.I_TY,
            "I_XY": self.I_XY,
            "H_X": self.H_X,
            "lagrangian": self.lagrangian,
            "n_leaves": self.n_leaves,
            "n_cells": self.n_cells,
        }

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
    cells' mask as run lengths (:meth:`~ibtree.io.rasters.RasterSource.known_runs`, read from
    ``source`` slab by slab: memory is the runs, which are part of the output); plus
    ``known_cells``, the known cells of every leaf. With a frame (default the source's, e.g.
    a GeoTIFF's), ``frame`` and ``leaf_boxes``.

    Examples
    --------
    >>> import ibtree
    >>> from ibtree.io.rasters import ArraySource
    >>> known = np.ones((4, 4), dtype=bool); known[0, 0] = False
    >>> source = ArraySource(np.zeros((4, 4)), known=known)
    >>> document = chunked_document(solve_chunked(source, 10, chunk_side=2), source)
    >>> document["known"]["runs"], document["known_cells"]
    ([1, 15], [15])
    """
    document = as_json_lists(_document_arrays(solution, source, frame))
    document["known_cells"] = solution.known_cells.tolist()
    return document


def write_chunked_document(staged, target, solution: ChunkedSolution, source: RasterSource, frame=None) -> None:
    """Stage :func:`chunked_document` as a JSON file, written as a stream.

    The arrays go to the serialiser block by block
    (:func:`~ibtree.export.abstraction_format.write_json_streamed`), as the in-memory
    writer's do (a row of ``p(y|t)`` without mass as ``[null, null]``): memory is the
    solution's leaf arrays and one block, not a document of Python lists.

    Parameters
    ----------
    staged : StagedOutputs
    target : str or Path
    solution : ChunkedSolution
        With its leaves collected.
    source : RasterSource
    frame : Frame, optional
    """
    document = _document_arrays(solution, source, frame)
    document["known_cells"] = np.ascontiguousarray(solution.known_cells, dtype=np.int64)
    with staged.path_for(target).open("wb") as file:
        write_json_streamed(file, document)


def _document_arrays(solution: ChunkedSolution, source: RasterSource, frame) -> dict:
    if frame is None:
        frame = source.frame
    boxes = None if frame is None else frame.boxes(*leaf_boxes(solution.leaves, solution.depth, solution.shape))
    return leaf_table_content(
        algorithm=solution.algorithm,
        beta=solution.beta,
        shape=solution.shape,
        depth=solution.depth,
        leaves=solution.leaves,
        metrics=solution.metrics,
        p_t=solution.p_t,
        p_y_given_t=solution.p_y_given_t,
        p_y_given_t_display=solution.p_y_given_t_display,
        known=source.known_runs(),
        frame=frame,
        frame_boxes=boxes,
    )


# -- the top of the tree ---------------------------------------------------------------------------
def solve_chunked(
    source: RasterSource,
    beta,
    *,
    algorithm: str = "qtree",
    chunk_side: int | None = None,
    scheduler=None,
    sink=None,
) -> ChunkedSolution:
    """Q-tree search or Greedy on a map read chunk by chunk.

    Parameters
    ----------
    source : RasterSource
        The map (:func:`ibtree.io.rasters.open_raster`, or :class:`~ibtree.io.rasters.ArraySource`).
    beta : float
        Trade-off ``> 0``; ``inf`` allowed.
    algorithm : {"qtree", "greedy"}, optional
    chunk_side : int, optional
        Side ``2**m`` of the chunks (a power of two; default :func:`default_chunk_side`).
        Clipped to the padded grid's side.
    scheduler : None, "threads", "processes" or distributed.Client, optional
        None runs the chunks in this process, two at a time in threads; the names use Dask's local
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
    >>> from ibtree.io.rasters import ArraySource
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
    depth = tree_depth(shape)
    side = default_chunk_side(ndim) if chunk_side is None else int(chunk_side)
    if side < 1 or side & (side - 1):
        raise InputError(f"chunk side: expected a power of two >= 1, got {chunk_side!r}")
    side = min(side, 1 << depth)
    m = side.bit_length() - 1
    k0 = depth - m
    grid = tuple(math.ceil(s / side) for s in shape)
    constant = constant_chunks(source, side)  # unstored zarr chunks: summarised, not read
    indices = list(np.ndindex(*grid)) if constant is None else [tuple(i) for i in np.argwhere(~constant.mask).tolist()]
    sink = LeafCollector() if sink is None else sink
    sinks = list(sink) if isinstance(sink, (list, tuple)) else [sink]
    collectors = [item for item in sinks if isinstance(item, LeafCollector)]
    previews = [item for item in sinks if isinstance(item, PreviewImage)]
    if len(previews) > 1:
        raise InputError("solve_chunked: at most one PreviewImage per solve")
    # The preview's sample cells: each chunk reports those of them that are unknown.
    samples = previews[0].geometry(shape) if previews and ndim in (2, 3) else None
    if constant is not None and samples is not None:
        constant = constant_chunks(source, side, samples)
    sink = Sinks(sinks)
    # Sinks that take the chunks' leaves as the chunks are solved (a zarr leaf table), on a
    # map whose total weight is its cell count (no prior: a chunk's scale W_c / W is known
    # before the pass ends): no spill, no second pass over the leaves.
    early = scheduler is None and not source.has_weights and all(getattr(s, "streams_chunks", False) for s in sinks)
    written: dict | None = {} if early else None
    spill = tempfile.mkdtemp(prefix="ibtree-chunks-") if not (is_client(scheduler) or early) else None
    release = lambda: None  # noqa: E731
    try:
        emit = _early_emitter(sink, sinks, ndim, float(math.prod(shape)), written) if early else None
        summaries, fetch, release = run_chunks(source, indices, side, beta, algorithm, scheduler, spill, samples, emit)
        solution = _solve_top(summaries, fetch, shape, depth, k0, side, grid, beta, algorithm, sink, constant, written)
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


def _early_emitter(sink: Sinks, sinks: list, ndim: int, total: float, written: dict):
    """The ``emit`` of :func:`~ibtree.scale.schedule.run_chunks` for sinks that stream the
    chunks' leaves: each chunk's leaves written as it comes (``p(t)`` on the global scale,
    ``total`` the map's weight), its rows' place noted in ``written`` (chunk index ->
    ``(first row, rows)``), the summary kept without them."""
    for item in sinks:
        item.start(ndim, 2)
    taken = [0]

    def emit(summary):
        if summary.leaves is None:
            return summary
        rows, p_t, p_y, display, known = summary.leaves
        sink.write(rows, p_t * (summary.weight / total), p_y, display, known)
        written[summary.index] = (taken[0], rows.shape[0])
        taken[0] += rows.shape[0]
        return summary.without_leaves()

    return emit


def _solve_top(
    summaries, fetch, shape, depth, k0, side, grid, beta, algorithm, sink, constant=None, written=None
) -> ChunkedSolution:
    ndim = len(shape)
    total = math.fsum([summary.weight for summary in summaries] + ([constant.total_weight] if constant else []))
    if not total > 0:
        raise InputError("prior: all weights are zero; p(x) needs some positive mass")
    if written is not None and total != float(math.prod(shape)):  # the chunks' scale was taken as W_c / cells
        raise RuntimeError(f"chunked solve: total weight {total!r} is not the cell count of a map without prior")
    # The nodes above the chunks that meet the grid (level k0: one per chunk), as the
    # in-memory levels hold them (levels.level_shape): a long thin map has no cube of padding.
    grid = tuple(grid)
    shapes = [level_shape(grid, k0, level) for level in range(k0 + 1)]
    scale = np.zeros(grid)
    occupied = np.zeros(grid)
    root_value = np.zeros(grid)
    known_cells = np.zeros(grid, dtype=np.int64)
    known_occupied = np.zeros(grid)
    if constant is not None:  # the constant chunks' summaries (root_value 0: never expanded)
        scale[...], occupied[...] = constant.weight / total, constant.occupied / total
        known_cells[...], known_occupied[...] = constant.known_cells, constant.known_occupied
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
    h_x += constant.entropy_weight / total if constant is not None else 0.0
    if k0 > 0:
        with np.errstate(invalid="ignore", divide="ignore"):
            p_occupied = np.where(scale > 0, occupied / np.where(scale > 0, scale, 1.0), 0.5)
        p_occupied = np.clip(p_occupied, 0.0, 1.0)
        top_levels = compute_levels(
            Problem.from_conditional(np.stack([1 - p_occupied, p_occupied], axis=-1), prior=scale)
        )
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
        shape=tuple(shape),
        depth=depth,
        beta=float(beta),
        algorithm=algorithm,
        chunk_side=side,
        I_TX=i_tx,
        I_TY=i_ty,
        I_XY=i_xy,
        H_X=h_x,
        lagrangian=float(lagrangian),
        n_leaves=int(n_leaves),
        n_chunks=len(summaries) + (constant.count if constant is not None else 0),
        n_expanded_chunks=len(expanded),
    )
    attrs = {
        "format": "ibtree.leaves/1",
        "algorithm": algorithm,
        "beta": beta if math.isfinite(beta) else None,
        "shape": list(shape),
        "depth": depth,
        "chunk_side": side,
        "metrics": {key: (int(v) if key.startswith("n_") else float(v)) for key, v in solution.metrics.items()},
    }
    sink.open(n_leaves, ndim, 2, attrs)
    if written is not None:
        # The chunks' leaves are written already (during the chunk pass): those of a chunk
        # whose root is not interior after all are dropped, and the top's leaves follow.
        chosen = {summaries[p].index for p in expanded}
        for index, (first, count) in written.items():
            if index not in chosen:
                sink.drop(first, count)
        expanded = []
    if rows_parts:
        sink.write(*(np.concatenate(parts) for parts in (rows_parts, p_t_parts, p_y_parts, display_parts, known_parts)))
    # Each chunk's leaves are fetched (read back) in a thread while the one before is written.
    with ThreadPoolExecutor(max_workers=1) as fetcher:
        pending = fetcher.submit(fetch, expanded[0]) if expanded else None
        for i, position in enumerate(expanded):
            rows, p_t, p_y, display, known = pending.result()
            pending = fetcher.submit(fetch, expanded[i + 1]) if i + 1 < len(expanded) else None
            sink.write(rows, p_t * (summaries[position].weight / total), p_y, display, known)
    unknown = [s.unknown_samples for s in summaries if s.unknown_samples is not None]
    if constant is not None and constant.unknown_samples is not None:
        unknown.append(constant.unknown_samples)
    if unknown:
        sink.mark_unknown(np.concatenate(unknown))
    sink.close()
    return solution
