"""The beta-path of a map read chunk by chunk: every breakpoint, exactly, in two passes.

The critical value of a node (:mod:`ibtree.core.path`) depends on its own subtree and on its
ancestors only through the largest critical value above it:

    beta*(t) = max(beta*_c(t), beta*(r_c))

where ``beta*_c`` is the critical value within the chunk's own subtree (the chunk solved
alone) and ``r_c`` the chunk's root. Q-tree search: a node is interior iff ``Q(s) > 0`` for
itself and every ancestor ``s``, and ``Q(s)`` of a node inside the chunk depends only on the
chunk. Greedy: ``beta*(t) = max(b/a, beta*(parent))`` top-down. So:

1. **Chunk pass.** Each chunk's path is computed on its own
   (:func:`~ibtree.core.path.critical_groups`): its nodes' critical values and its groups
   (critical value, summed ``a`` and ``b``, change in leaves), sorted by critical value and
   spilled to disk. ``a`` and ``b`` are homogeneous of degree 1 in the masses, so the global
   ones are the chunk's times ``s = W_c / W`` and the critical values (ratios) are the same.
2. **Top.** The nodes above the chunks run the same group merging as the in-memory pass
   (:func:`~ibtree.core.kernels.qtree_critical_values`), with each chunk's sorted groups in
   place of its heap: a top node absorbs a chunk's groups in increasing critical value, so
   only a prefix of each chunk's list is ever read (memory-mapped). What is left of every
   chunk's list, and the top's own groups, are merged into the breakpoint table by the
   in-memory accumulation (:data:`~ibtree.core.path.TIE_TOLERANCE` joins ties across
   chunks as within one).
3. **Node table** (optional). Each chunk's nodes get ``max(beta*_c, beta*(r_c))``, with ties
   joined to their run's first value as the table did, written to a zarr group level by
   level (one zarr chunk per map chunk and level, so writers never share one).

The breakpoints equal the in-memory :func:`~ibtree.beta_path`'s: the same leaf counts, and
measures within rounding (the sums are compensated; about 1e-15 relative), at any chunk side;
a critical value within rounding of another one's tie band may join differently.
Memory: one chunk's path per worker, plus the table (the output) and the mapped prefixes.
"""

from __future__ import annotations

import math
import shutil
import tempfile
from dataclasses import dataclass
from numbers import Integral, Real

import numpy as np

from ..core.jit import COMPILE_FROM
from ..core.kernels import KERNELS
from ..core.path import TIE_TOLERANCE, Breakpoints
from ..core.problem import tree_depth
from ..core.search import ALGORITHMS
from ..errors import InputError
from ..io.rasters import RasterSource
from .chunks import default_chunk_side
from .constant import check_chunk_grid, constant_chunk_groups, constant_chunks
from .path_groups import greedy_top, path_chunk, qtree_top, top_levels, top_masses
from .path_nodes import NodeTableWriter, write_chunk_nodes, write_top_nodes
from .schedule import is_client

__all__ = ["ChunkedPath", "path_chunked", "write_path_curve"]


# -- result ---------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ChunkedPath:
    """The beta-path of a chunked map: its breakpoints (the node table, if any, is on disk).

    Attributes
    ----------
    shape, depth, algorithm, chunk_side
        The map and the computation's parameters.
    breakpoints : Breakpoints
        As :attr:`BetaPath.breakpoints <ibtree.core.path.BetaPath.breakpoints>`: every
        distinct finite critical value with the leaves, ``I(T;X)`` and ``I(T;Y)`` (bits) of
        the tree just above it.
    n_chunks : int
    node_table : str or None
        The zarr group of every node's critical value (:class:`NodeTableWriter`), if written.
    """

    shape: tuple[int, ...]
    depth: int
    algorithm: str
    chunk_side: int
    breakpoints: Breakpoints
    n_chunks: int
    node_table: str | None = None

    def beta_for_leaves(self, max_leaves) -> float:
        """The largest beta whose tree has at most ``max_leaves`` leaves.

        As :meth:`BetaPath.with_max_leaves <ibtree.core.path.BetaPath.with_max_leaves>`: the
        next breakpoint above the last tree within the budget (the tree holds on
        ``(beta[j], beta[j+1]]``), or ``inf`` for the last tree. Solve at it with
        :func:`beta_inside` for a value safely inside that interval.

        Raises
        ------
        InputError
            ``max_leaves`` not an integer ``>= 1``, or no beta ``> 0`` gives so few leaves.
        """
        if isinstance(max_leaves, bool) or not isinstance(max_leaves, Integral) or max_leaves < 1:
            raise InputError(f"max leaves: expected an integer >= 1, got {max_leaves!r}")
        table = self.breakpoints
        index = int(np.searchsorted(table.n_leaves, int(max_leaves), side="right")) - 1
        if index < 0 and len(table) and table.beta[0] == 0:
            raise InputError(
                f"max leaves: no beta > 0 gives at most {int(max_leaves)} leaves; the smallest "
                f"tree has {int(table.n_leaves[0])}"
            )
        return self._beta_above(index)

    def beta_for_bits(self, max_bits) -> float:
        """The largest beta whose tree has ``I(T;X) <= max_bits`` (bits; ``inf`` allowed).

        As :meth:`BetaPath.with_max_bits <ibtree.core.path.BetaPath.with_max_bits>`.
        """
        if isinstance(max_bits, bool) or not isinstance(max_bits, (Real, np.floating, np.integer)):
            raise InputError(f"max bits: expected a number >= 0, got {max_bits!r}")
        value = float(max_bits)
        if math.isnan(value) or value < 0:
            raise InputError(f"max bits: expected a number >= 0 (inf allowed), got {value!r}")
        index = int(np.searchsorted(self.breakpoints.I_TX, value, side="right")) - 1
        return self._beta_above(index)

    def _beta_above(self, index: int) -> float:
        table = self.breakpoints
        return float(table.beta[index + 1]) if index + 1 < len(table) else math.inf

    def beta_inside(self, beta: float) -> float:
        """A beta strictly inside the interval ``(beta[j], beta]`` that ends at ``beta``.

        The tree is the same on the whole interval; a direct search at its end, a
        breakpoint, may break the tie either way. This is the geometric middle (or twice
        the last breakpoint for ``inf``, the same tree).
        """
        table = self.breakpoints
        if math.isinf(beta):
            return math.inf
        index = int(np.searchsorted(table.beta, beta, side="left"))
        lower = float(table.beta[index - 1]) if index > 0 else beta / 2
        return math.sqrt(lower * beta) if lower > 0 else beta / 2


def path_chunked(
    source: RasterSource,
    *,
    algorithm: str = "qtree",
    chunk_side: int | None = None,
    scheduler=None,
    node_table=None,
) -> ChunkedPath:
    """The exact beta-path of a map read chunk by chunk (see the module docstring).

    Parameters
    ----------
    source : RasterSource
    algorithm : {"qtree", "greedy"}, optional
    chunk_side : int, optional
        A power of two (default :func:`default_chunk_side`); clipped to the padded side.
    scheduler : None, "threads", "processes" or distributed.Client, optional
        As for :func:`~ibtree.scale.solve_chunked`.
    node_table : str or Path, optional
        Write every node's critical value there (a new ``.zarr`` group,
        :class:`NodeTableWriter`): the second pass.

    Returns
    -------
    ChunkedPath

    Examples
    --------
    >>> import numpy as np, ibtree
    >>> from ibtree.io.rasters import ArraySource
    >>> occupancy = np.zeros((8, 8)); occupancy[5:, 6:] = 1.0; occupancy[0, 0] = 0.7
    >>> chunked = path_chunked(ArraySource(occupancy), chunk_side=4).breakpoints
    >>> direct = ibtree.beta_path(ibtree.Problem.from_occupancy(occupancy)).breakpoints
    >>> chunked.n_leaves.tolist() == direct.n_leaves.tolist()
    True
    >>> bool(np.allclose(chunked.I_TY, direct.I_TY, rtol=1e-12, atol=0))
    True
    """
    if algorithm not in ALGORITHMS:
        raise InputError(f"algorithm: expected one of {', '.join(ALGORITHMS)}, got {algorithm!r}")
    shape = tuple(source.shape)
    ndim = len(shape)
    depth = tree_depth(shape)
    side = default_chunk_side(ndim) if chunk_side is None else int(chunk_side)
    if side < 1 or side & (side - 1):
        raise InputError(f"chunk side: expected a power of two >= 1, got {chunk_side!r}")
    side = min(side, 1 << depth)
    k0 = depth - (side.bit_length() - 1)
    grid = check_chunk_grid(shape, side)
    # Chunks of one value throughout have no group: summarised, not read (unless every node's
    # value is asked for).
    constant = constant_chunks(source, side) if node_table is None else None
    indices = list(np.ndindex(*grid)) if constant is None else [tuple(i) for i in np.argwhere(~constant.mask).tolist()]
    writer = NodeTableWriter(node_table) if node_table is not None else None
    spill = None if is_client(scheduler) else tempfile.mkdtemp(prefix="ibtree-path-")
    # The kernels the in-memory path of the whole map would compile (its node count is about a
    # third of its cells): every chunk then runs them compiled, however small.
    compiled = int(np.prod(shape, dtype=np.int64)) // 3 >= COMPILE_FROM
    try:
        summaries = _run(
            path_chunk,
            [(source, index, side, algorithm, spill, writer is not None, compiled) for index in indices],
            scheduler,
        )
        if constant is not None:
            summaries += constant_chunk_groups(constant, side, shape)
        table, root_values, moved = _merge(summaries, shape, depth, k0, grid, algorithm)
        if writer is not None:
            attrs = {"algorithm": algorithm, "shape": list(shape), "depth": depth, "chunk_side": side}
            store = writer.open(shape, depth, k0, attrs)
            write_top_nodes(store, table.top_values, k0, *moved)
            _run(
                write_chunk_nodes,
                [(store, s, v, k0, *moved) for s, v in zip(summaries, root_values)],
                scheduler,
            )
            writer.close()
    except BaseException:
        if writer is not None:
            writer.abort()
        raise
    finally:
        if spill is not None:
            shutil.rmtree(spill, ignore_errors=True)
    return ChunkedPath(
        shape=shape,
        depth=depth,
        algorithm=algorithm,
        chunk_side=side,
        breakpoints=table.breakpoints,
        n_chunks=math.prod(grid),
        node_table=None if writer is None else str(writer.path),
    )


def _run(function, arguments, scheduler):
    """``[function(*a) for a in arguments]``, here or on Dask."""
    if scheduler is None:
        return [function(*a) for a in arguments]
    if isinstance(scheduler, str):
        import dask

        return list(dask.compute(*[dask.delayed(function, pure=False)(*a) for a in arguments], scheduler=scheduler))
    futures = scheduler.map(function, *zip(*arguments), pure=False)
    return scheduler.gather(futures)


@dataclass(frozen=True)
class _Table:
    breakpoints: Breakpoints
    top_values: dict


def _merge(summaries, shape, depth, k0, grid, algorithm):
    """The top, then every remaining group sorted into the breakpoint table."""
    total = math.fsum(s.weight for s in summaries)
    if not total > 0:
        raise InputError("prior: all weights are zero; p(x) needs some positive mass")
    shares = [s.weight / total for s in summaries]
    a_top, b_top = top_levels(*top_masses(summaries, grid, total), k0)
    if algorithm == "qtree":
        columns = [s.load_groups() for s in summaries]
        top_values, final, popped, root_values = qtree_top(summaries, columns, shares, shape, depth, k0, a_top, b_top)
    else:
        top_values, final, popped, root_values = greedy_top(summaries, shape, depth, k0, a_top, b_top)
    sizes = [
        0 if (algorithm == "greedy" and math.isinf(v)) else s.n_groups - p
        for s, p, v in zip(summaries, popped, root_values)
    ]
    count = len(final) + sum(sizes)
    keys = np.empty(count)
    gains = np.empty(count)
    costs = np.empty(count)
    leaves = np.empty(count, dtype=np.int64)
    if final:
        keys[: len(final)], gains[: len(final)], costs[: len(final)], leaves[: len(final)] = zip(*final)
    start = len(final)
    for summary, share, skip, size, floor in zip(summaries, shares, popped, sizes, root_values):
        if not size:
            continue
        k, g, c, n = summary.load_groups()
        stop = start + size
        keys[start:stop] = k[skip:] if algorithm == "qtree" else np.maximum(k, floor)
        np.multiply(g[skip:], share, out=gains[start:stop])
        np.multiply(c[skip:], share, out=costs[start:stop])
        leaves[start:stop] = n[skip:]
        start = stop
    order = np.argsort(keys)
    *columns, moved_from, moved_to = KERNELS.for_size(count).accumulate_breakpoints(
        order, keys, gains, costs, leaves, TIE_TOLERANCE
    )
    del keys, gains, costs, leaves, order
    for array in columns:
        array.flags.writeable = False
    return _Table(Breakpoints(*columns), top_values), root_values, (moved_from, moved_to)


#: Breakpoint rows serialised at a time by :func:`write_path_curve`.
ROWS_PER_BLOCK = 1 << 18


def write_path_curve(path: ChunkedPath, file) -> None:
    """Write the ``ibtree.path/1`` document of a chunked path to a binary file, as a stream.

    The members of :func:`~ibtree.export.path_format.path_document` that a chunked path
    has: ``format``, ``algorithm``, ``shape``, ``depth`` and ``breakpoints`` (``[[beta,
    n_leaves, I_TX, I_TY], ...]``, bits), plus ``chunk_side`` and ``node_table`` (the zarr
    store of every node's critical value, or null). ``nodes`` and ``problem`` (the whole map)
    are not written, so :func:`~ibtree.load_path` cannot rebuild trees from it. The rows are
    serialised a block at a time: memory is one block, not the document.
    """
    import orjson

    head = {
        "format": "ibtree.path/1",
        "algorithm": path.algorithm,
        "shape": list(path.shape),
        "depth": path.depth,
        "chunk_side": path.chunk_side,
        "node_table": path.node_table,
    }
    file.write(orjson.dumps(head)[:-1] + b', "breakpoints": [')
    table = path.breakpoints
    for start in range(0, len(table), ROWS_PER_BLOCK):
        stop = min(start + ROWS_PER_BLOCK, len(table))
        rows = [
            [b, n, x, y]
            for b, n, x, y in zip(
                table.beta[start:stop].tolist(),
                table.n_leaves[start:stop].tolist(),
                table.I_TX[start:stop].tolist(),
                table.I_TY[start:stop].tolist(),
            )
        ]
        file.write((b"," if start else b"") + orjson.dumps(rows)[1:-1])
    file.write(b"]}\n")
