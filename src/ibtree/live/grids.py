"""ROS occupancy grids under updates: what a stream of grid messages means to a search, and
the abstraction of each message kept up to date by :class:`~ibtree.live.LiveAbstraction`.

OccupancyGrid semantics, as in ROS: a cell holds ``-1`` (unknown) or ``0 .. 100``, the
probability in percent that it is occupied; row 0 of the message is the bottom row of the
map (``y = 0``). A map saved by map_saver (mode ``raw``) and read by :func:`ibtree.read_map`
holds the same values with row 0 at the top; :func:`grid_problem_arrays` turns a message into
those arrays, so that a message is solved exactly as ``ibtree solve`` solves its saved map:
unknown cells get ``p(x) = 0`` (``unknown="ignore"``) or ``p(y=1|x) = 0.5`` with their full
weight (``"uncertain"``), and are unknown in every output.

The abstraction of a message is written back as a grid of the same geometry: every known
cell holds ``100 * p(y=1|t)`` of its leaf (the display value, rounded half to even by
:func:`numpy.rint`), every unknown cell ``-1`` (:func:`abstraction_values`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..core.abstraction import Abstraction
from ..core.problem import Problem
from ..core.search import q_tree_search, validate_beta
from ..errors import InputError
from ..io import check_unknown
from ..io.bags import GridInfo
from .abstraction import LiveAbstraction
from .kernels import KERNELS

#: The low 21 bits (of a leaf key, :func:`_keys`).
_LOW = (1 << 21) - 1
#: Up to this many cells a level's leaves are painted by flat index, past it leaf by leaf.
_FLAT_CELLS = 1 << 16

__all__ = [
    "GridOutput",
    "LiveGrid",
    "abstraction_values",
    "grid_problem_arrays",
    "leaf_outlines",
    "paint_leaves",
    "solve_grid",
]


def grid_problem_arrays(data, unknown: str = "ignore"):
    """The arrays a search sees for grid cells ``data`` in ROS order.

    Parameters
    ----------
    data : array_like of int8, shape (height, width)
        ``-1`` unknown, ``0 .. 100`` occupancy in percent; row 0 the bottom row.
    unknown : {"ignore", "uncertain"}

    Returns
    -------
    occupancy : ndarray of float64, shape (height, width)
        ``p(y=1|x) = v / 100``, row 0 the top row (as a map_saver image); 0 (``"ignore"``)
        or 0.5 (``"uncertain"``) on unknown cells.
    known : ndarray of bool, same shape
    prior : ndarray of float64 or None
        The known mask as weights (``"ignore"``), or None (uniform, ``"uncertain"``).

    Examples
    --------
    >>> occupancy, known, prior = grid_problem_arrays([[-1, 100], [0, 50]])
    >>> occupancy.tolist(), known.tolist(), prior.tolist()
    ([[0.0, 0.5], [0.0, 1.0]], [[True, True], [False, True]], [[1.0, 1.0], [0.0, 1.0]])
    """
    check_unknown(unknown)
    cells = np.asarray(data)[::-1]
    known = cells >= 0
    # v / 100 with v a float, as the map reader computes it from the image.
    occupancy = np.where(known, cells.astype(np.float64) / 100.0, 0.5 if unknown == "uncertain" else 0.0)
    prior = known.astype(np.float64) if unknown == "ignore" else None
    return occupancy, known, prior


def abstraction_values(tree: Abstraction) -> np.ndarray:
    """A tree's grid in ROS order: ``rint(100 * p(y=1|t))`` on known cells, -1 on unknown.

    >>> tree = q_tree_search(Problem.from_occupancy([[0.0, 1.0], [0.25, 0.25]]), 10)
    >>> abstraction_values(tree).tolist()
    [[25, 25], [0, 100]]
    """
    values = tree.cell_display_values()[..., 1]
    out = np.where(np.isnan(values), -1.0, np.rint(100.0 * np.nan_to_num(values)))
    return out.astype(np.int8)[::-1]


def solve_grid(data, beta, *, unknown: str = "ignore") -> np.ndarray:
    """Solve grid cells ``data`` (ROS order) afresh: :func:`abstraction_values` of the
    Q-tree search of :func:`grid_problem_arrays` (the reference every stream output equals).

    >>> solve_grid([[100, 100], [0, -1]], 10).tolist()
    [[100, 100], [0, -1]]
    """
    occupancy, known, prior = grid_problem_arrays(data, unknown)
    if prior is not None and not known.any():
        raise InputError("every cell of the grid is unknown; nothing to abstract (try --unknown uncertain)")
    return abstraction_values(q_tree_search(Problem.from_occupancy(occupancy, prior, known=known), beta))


def leaf_outlines(leaves: np.ndarray, depth: int, shape, info: GridInfo) -> np.ndarray:
    """The leaves' borders as line segments in the map frame, collinear edges joined.

    Parameters
    ----------
    leaves : ndarray of int64, shape (n, 3)
        Leaf rows of a tree over the grid in array order (row 0 the top row).
    depth : int
    shape : (height, width)
    info : GridInfo
        Resolution and origin (position and yaw) of the grid.

    Returns
    -------
    ndarray of float64, shape (m, 4)
        Rows ``x0, y0, x1, y1`` in metres.

    Examples
    --------
    Two leaves side by side on a 1 x 2 grid of 1 m cells: the border and the middle line.

    >>> info = GridInfo(resolution=1.0, width=2, height=1, origin=(0, 0, 0, 0, 0, 0, 1))
    >>> leaf_outlines(np.array([[1, 0, 0], [1, 0, 1]]), 1, (1, 2), info).tolist()
    [[0.0, 1.0, 2.0, 1.0], [0.0, 0.0, 2.0, 0.0], [0.0, 0.0, 0.0, 1.0], [1.0, 0.0, 1.0, 1.0], [2.0, 0.0, 2.0, 1.0]]
    """
    height, width = (int(n) for n in shape)
    leaves = np.asarray(leaves, dtype=np.int64).reshape(-1, 3)
    side = np.left_shift(1, depth - leaves[:, 0])
    top, left = leaves[:, 1] * side, leaves[:, 2] * side
    # A line's unit edges between two leaves are the top (left) edges of the leaves whose
    # top row (left column) is on it; the bottom (right) border closes the grid.
    horizontal = _joined(np.append(top, height), np.append(left, 0), np.append(np.minimum(left + side, width), width))
    vertical = _joined(np.append(left, width), np.append(top, 0), np.append(np.minimum(top + side, height), height))
    # Segments in cells (x right, y up from the grid's bottom), then in metres in the map frame.
    (hline, hstart, hstop), (vline, vstart, vstop) = horizontal, vertical
    n = hline.size
    u = np.empty((n + vline.size, 2))
    v = np.empty_like(u)
    u[:n, 0], u[:n, 1] = hstart, hstop
    v[:n, 0] = v[:n, 1] = height - hline
    u[n:, 0] = u[n:, 1] = vline
    v[n:, 0], v[n:, 1] = height - vstop, height - vstart
    x0, y0, z0, qx, qy, qz, qw = info.origin
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    cos, sin = math.cos(yaw), math.sin(yaw)
    u *= info.resolution
    v *= info.resolution
    out = np.empty((u.shape[0], 4))
    out[:, 0::2] = x0 + cos * u - sin * v
    out[:, 1::2] = y0 + sin * u + cos * v
    return out


@dataclass(frozen=True, eq=False)
class GridOutput:
    """The abstraction's answer to one message.

    Attributes
    ----------
    kind : str
        ``"grid"`` or ``"update"``, as the message.
    x, y : int
        Lower-left cell of ``data`` (0, 0 for a grid).
    data : ndarray of int8, shape (height, width)
        ROS order. For an update: the bounding box of the cells whose value changed (width
        and height 0 when none did).
    fresh : bool
        Whether the message was solved afresh (a first grid, or a new size, resolution or
        origin).
    seconds : float
        Time spent on the message (solving and the values, not reading or writing).
    """

    kind: str
    x: int
    y: int
    data: np.ndarray
    fresh: bool
    seconds: float


class LiveGrid:
    """The abstraction of a stream of grids and grid updates, kept up to date.

    Parameters
    ----------
    beta : float
    unknown : {"ignore", "uncertain"}
        What the search sees on unknown cells (see :func:`grid_problem_arrays`).
    engine : {"auto", "numpy"}
        The live trees' engine (:class:`LiveAbstraction`): ``"numpy"`` never loads Numba,
        which pays for streams of a few thousand messages (a second a process less).

    Attributes
    ----------
    full_solves : int
        Messages solved afresh.
    values : ndarray of int8, shape (height, width)
        The current abstraction's grid, ROS order (after the first grid).
    """

    def __init__(self, beta, *, unknown: str = "ignore", engine: str = "auto"):
        self.beta = validate_beta(beta)
        self.engine = engine
        check_unknown(unknown)
        self.unknown = unknown
        self.full_solves = 0
        self.geometry = None
        self.live: LiveAbstraction | None = None
        self._cells = None  # the input grid, array order (row 0 the top)
        self._values = None  # the output grid, array order
        # Leaves whose exact value 100 p(y=1|t) is an integer and a half: their rounding
        # follows the last bit of p(y=1|t), which moves with the prior's total (the number
        # of known cells under "ignore"), so they are drawn again whenever it changes.
        self._halves: set[int] = set()  # keys of leaf rows (_keys)

    @property
    def values(self) -> np.ndarray:
        return self._values[::-1]

    @property
    def info_shape(self) -> tuple[int, int]:
        return self._cells.shape

    def grid(self, info: GridInfo, data) -> GridOutput:
        """A whole grid: solved afresh for a new geometry, else an update of what changed."""
        start = time.perf_counter()
        cells = np.asarray(data, dtype=np.int8)[::-1]
        fresh = self.live is None or info.geometry != self.geometry
        if fresh:
            occupancy, known, prior = grid_problem_arrays(cells[::-1], self.unknown)
            if prior is not None and not known.any():
                raise InputError("every cell of the grid is unknown; nothing to abstract (try --unknown uncertain)")
            self.live = LiveAbstraction.from_occupancy(
                occupancy, prior, known=known, beta=self.beta, engine=self.engine
            )
            self.geometry = info.geometry
            self._cells = np.array(cells, order="C")
            self._values = np.full(cells.shape, -1, dtype=np.int8)
            self._halves = set()
            leaves = self.live.leaves
            mass = self.live.node_mass(leaves)
            none = np.empty((0, 3), dtype=np.int64)
            if KERNELS.is_compiled:
                self._draw(leaves, mass, np.empty(0, dtype=np.int64), none)
            else:
                self._track_halves(none, leaves, mass)
                self._render(leaves, mass)
            self.full_solves += 1
        else:
            changed = np.nonzero(cells != self._cells)
            if changed[0].size:
                r0, r1 = int(changed[0].min()), int(changed[0].max()) + 1
                c0, c1 = int(changed[1].min()), int(changed[1].max()) + 1
                self._apply((r0, c0), cells[r0:r1, c0:c1])
        return GridOutput("grid", 0, 0, self._values[::-1].copy(), fresh, time.perf_counter() - start)

    def update(self, x: int, y: int, data) -> GridOutput:
        """An update of the cells ``data`` (height, width; ROS order) at ``(x, y)``."""
        start = time.perf_counter()
        if self.live is None:
            raise InputError("an update before any grid")
        data = np.asarray(data, dtype=np.int8)
        height, width = data.shape
        rows, cols = self._cells.shape
        if x < 0 or y < 0 or x + width > cols or y + height > rows:
            raise InputError(
                f"an update of {width} x {height} cells at ({x}, {y}) reaches outside the {cols} x {rows} grid"
            )
        if not data.size:
            return GridOutput("update", 0, 0, np.zeros((0, 0), dtype=np.int8), False, time.perf_counter() - start)
        top = rows - y - height  # the patch's first array row
        box = self._apply((top, x), data[::-1])
        x = y = 0
        values = np.zeros((0, 0), dtype=np.int8)
        if box is not None:
            (r0, c0), (r1, c1) = box
            x, y, values = c0, rows - r1, self._values[r0:r1, c0:c1][::-1].copy()
        return GridOutput("update", x, y, values, False, time.perf_counter() - start)

    def outlines(self, info: GridInfo) -> np.ndarray:
        """The current leaves' outlines in the map frame (see :func:`leaf_outlines`)."""
        return leaf_outlines(self.live.leaves, self.live.depth, self._cells.shape, info)

    # -- internals -----------------------------------------------------------------------------
    def _apply(self, corner, cells):
        """Change the input cells at ``corner`` (array order); return the box of changed values.

        Only the cells that differ from the input grid are passed on
        (:meth:`LiveAbstraction.update_changed`): an exploration's patch (the sensor's box,
        some thousands of cells) changes some tens of them. Once the kernels are compiled,
        finding them and drawing the leaves are a kernel call each.
        """
        r0, c0 = corner
        width = self._cells.shape[1]
        compiled = KERNELS.is_compiled
        if compiled:
            data = np.ascontiguousarray(cells[::-1])  # ROS order: the message's own array
            uncertain = self.unknown == "uncertain"
            ids, occupancy, known, prior = KERNELS.compiled().grid_changes(data, self._cells, r0, c0, uncertain)
            prior = None if uncertain else prior
        else:
            before = self._cells[r0 : r0 + cells.shape[0], c0 : c0 + cells.shape[1]]
            rows, cols = np.nonzero(cells != before)
            new = cells[rows, cols]
            before[rows, cols] = new
            ids = (rows + r0) * width + cols + c0
            occupancy, known, prior = (
                None if a is None else a[0] for a in grid_problem_arrays(new[None], self.unknown)
            )
        if not ids.size:
            return None
        total = self.live.prior_total
        removed, leaves, mass = self.live.update_changed(ids, occupancy, known, prior)
        if not compiled:
            self._track_halves(removed, leaves, mass)
            if self.live.prior_total != total and self._halves:
                halves = self._half_rows()
                leaves = np.unique(np.concatenate([leaves, halves]), axis=0)
                mass = self.live.node_mass(leaves)
            return self._render(leaves, mass, np.divmod(ids, width))
        box = self._draw(leaves, mass, ids, removed)
        if self.live.prior_total != total and self._halves:
            halves = self._half_rows()
            more = self._draw(halves, self.live.node_mass(halves), ids[:0], removed[:0])
            if box is None or more is None:
                box = more if box is None else box
            else:
                (a0, b0), (a1, b1) = box
                (e0, f0), (e1, f1) = more
                box = (min(a0, e0), min(b0, f0)), (max(a1, e1), max(b1, f1))
        return box

    def _half_rows(self) -> np.ndarray:
        """The rows of the leaves held in :attr:`_halves`, sorted."""
        halves = np.array(sorted(self._halves), dtype=np.int64)
        return np.column_stack([halves >> 42, (halves >> 21) & _LOW, halves & _LOW])

    def _draw(self, leaves, mass, changed, removed):
        """:meth:`_track_halves` and :meth:`_render` by the compiled kernel
        (:func:`ibtree.live.kernels.draw_leaves`), the ``changed`` cells (C-order indices)."""
        kernels = KERNELS.compiled()
        leaves = np.ascontiguousarray(leaves)  # one layout, one specialisation of the kernel
        count_halves = self.unknown == "ignore"
        total = float(self.live.prior_total)
        args = (leaves, mass, total, count_halves, self._cells, self._values, self.live.depth, changed)
        r0, c0, r1, c1, near, half = kernels.draw_leaves(*args)
        box = [(r0, c0, r1, c1)] if r1 > 0 else []
        if near.size:
            value = np.rint(100.0 * self.live.leaf_display(leaves[near])[:, 1]).astype(np.int8)
            levels, rows_, cols_ = (np.ascontiguousarray(leaves[near, k]) for k in range(3))
            painted = kernels.paint_leaves(levels, rows_, cols_, value, self._cells, self._values, self.live.depth)
            if painted[2] > 0:
                box.append(painted)
        self._keep_halves(removed, leaves, half)
        if not box:
            return None
        r0, c0, r1, c1 = (int(v) for v in box[0])
        for e0, f0, e1, f1 in box[1:]:
            r0, c0, r1, c1 = min(r0, int(e0)), min(c0, int(f0)), max(r1, int(e1)), max(c1, int(f1))
        return (r0, c0), (r1, c1)

    def _track_halves(self, removed: np.ndarray, leaves: np.ndarray, mass: np.ndarray) -> None:
        """:meth:`_keep_halves` with the halves test by numpy (the compiled kernel's in :meth:`_draw`)."""
        half = np.zeros(leaves.shape[0], dtype=bool)
        if leaves.size and self.unknown == "ignore":
            # Under "ignore" every known cell weighs 1 / (known cells): a leaf's known cells and
            # their summed percentages are whole numbers recovered from its masses.
            counts = mass * self.live.prior_total
            count = np.rint(counts.sum(axis=1)).astype(np.int64)
            percent = np.rint(100.0 * counts[:, 1]).astype(np.int64)
            half = (count > 0) & ((2 * percent) % np.maximum(2 * count, 1) == count)
        self._keep_halves(removed, leaves, half)

    def _keep_halves(self, removed: np.ndarray, leaves: np.ndarray, half: np.ndarray) -> None:
        """The leaves held as halves: less those ``removed`` and those drawn (``leaves``) that
        are no longer one, plus those drawn that are (``half``, a flag per drawn leaf)."""
        if self._halves:
            if removed.size:
                self._halves.difference_update(_keys(removed).tolist())
            gone = _keys(leaves[~half])
            if len(self._halves) < gone.size:  # only the keys held (a set of Python ints is slow to feed)
                held = np.fromiter(self._halves, dtype=np.int64, count=len(self._halves))
                gone = gone[np.isin(gone, held)]
            self._halves.difference_update(gone.tolist())
        if half.any():
            self._halves.update(_keys(leaves[half]).tolist())

    def _render(self, leaves: np.ndarray, mass: np.ndarray, changed=None):
        """Write the values of ``leaves`` (their ``p(t, y)``: ``mass``) into the output grid,
        and -1 on the unknown ones of the ``changed`` cells (row and column indices); return
        the box of changed values or None.

        A leaf without mass holds no known cell (every known cell weighs something, under
        either policy), so all its cells show -1; a cell of it showed something else before
        only if it was known, that is if it changed. Those leaves are not drawn.
        A leaf's value comes from its stored masses, except where ``100 p(y=1|t)`` lies
        within 1e-7 of a rounding boundary (an integer and a half): there the masses are
        summed afresh as the search sums them (:meth:`LiveAbstraction.leaf_display`), so that
        the rounding is the search's, bit for bit.
        """
        live = self.live
        boxes = []
        if leaves.size:
            p_t = mass[:, 0] + mass[:, 1]
            weighed = p_t > 0
            if not weighed.all():
                leaves, mass, p_t = leaves[weighed], mass[weighed], p_t[weighed]
            percent = 100.0 * (mass[:, 1] / p_t)
            near = np.abs(percent - np.floor(percent) - 0.5) < 1e-7
            if near.any():
                percent[near] = 100.0 * live.leaf_display(leaves[near])[:, 1]
            value = np.rint(percent).astype(np.int8)
            # The compiled kernel once Numba has compiled it, else numpy (whose work is the
            # leaves' cells; the plain-Python kernel would take a microsecond a cell).
            paint = KERNELS.compiled().paint_leaves if KERNELS.is_compiled else paint_leaves
            # Contiguous columns: a one-leaf tree's column is contiguous, any other's strided,
            # and the compiled kernel would compile for each layout.
            levels, rows, cols = (np.ascontiguousarray(leaves[:, k]) for k in range(3))
            r0, c0, r1, c1 = paint(levels, rows, cols, value, self._cells, self._values, live.depth)
            if r1 > 0:
                boxes.append((r0, c0, r1, c1))
        if changed is not None:
            differs = (self._cells[changed] < 0) & (self._values[changed] != -1)
            if differs.any():
                r, c = changed[0][differs], changed[1][differs]
                boxes.append((r.min(), c.min(), r.max() + 1, c.max() + 1))
                self._values[r, c] = -1
        if not boxes:
            return None
        boxes = np.array(boxes)
        return (int(boxes[:, 0].min()), int(boxes[:, 1].min())), (int(boxes[:, 2].max()), int(boxes[:, 3].max()))


def paint_leaves(levels, rows, cols, values, cells, out, depth) -> tuple[int, int, int, int]:
    """:func:`ibtree.live.kernels.paint_leaves` by whole-array operations, a level at a time:
    every known cell (``cells >= 0``) of leaf ``n`` gets ``values[n]``, every unknown one -1,
    in ``out`` (int8, array order); returns ``(r0, c0, r1, c1)``, the box of the cells whose
    value changed (``r1 = 0`` if none).

    >>> out = np.zeros((2, 4), dtype=np.int8)
    >>> cells = np.array([[0, 0, 5, -1], [0, 0, 5, 5]], dtype=np.int8)
    >>> paint_leaves(np.array([1, 1]), np.array([0, 0]), np.array([0, 1]), np.array([0, 7]), cells, out, 2)
    (0, 2, 2, 4)
    >>> out.tolist()
    [[0, 0, 7, -1], [0, 0, 7, 7]]
    """
    height, width = out.shape
    r0, c0, r1, c1 = height, width, 0, 0
    for level in np.unique(levels):
        chosen = np.flatnonzero(levels == level)
        side = 1 << (depth - int(level))
        if chosen.size * side * side > _FLAT_CELLS:
            # Large leaves: one slice each (index arrays of their cells would cost more).
            pieces = [(int(rows[n]) * side, int(cols[n]) * side, values[n]) for n in chosen]
            for top, left, value in pieces:
                box = (slice(top, min(top + side, height)), slice(left, min(left + side, width)))
                new = np.where(cells[box] >= 0, value, -1).astype(np.int8)
                changed = np.nonzero(out[box] != new)
                if changed[0].size:
                    out[box] = new
                    r0, r1 = min(r0, top + int(changed[0].min())), max(r1, top + int(changed[0].max()) + 1)
                    c0, c1 = min(c0, left + int(changed[1].min())), max(c1, left + int(changed[1].max()) + 1)
            continue
        # Else every cell of the level's leaves by flat index (clipped at the grid's edge).
        step = np.arange(side)
        r = (rows[chosen] * side)[:, None] + step[None, :]  # (leaves, side) rows of each leaf
        c = (cols[chosen] * side)[:, None] + step[None, :]
        flat = (r * width)[:, :, None] + c[:, None, :]
        value = np.broadcast_to(values[chosen, None, None], flat.shape)
        if r.max() >= height or c.max() >= width:
            inside = (r < height)[:, :, None] & (c < width)[:, None, :]
            flat, value = flat[inside], value[inside]
        flat, value = flat.reshape(-1), value.reshape(-1)
        new = np.where(cells.take(flat) >= 0, value, -1).astype(np.int8)
        changed = np.flatnonzero(out.take(flat) != new)
        if changed.size:
            where = flat[changed]
            np.put(out, where, new[changed])
            rr, cc = np.divmod(where, width)
            r0, r1 = min(r0, int(rr.min())), max(r1, int(rr.max()) + 1)
            c0, c1 = min(c0, int(cc.min())), max(c1, int(cc.max()) + 1)
    return r0, c0, r1, c1


def _joined(line: np.ndarray, start: np.ndarray, stop: np.ndarray):
    """Intervals ``[start, stop)`` on lines, disjoint on each line, joined where one ends
    where the next starts: ``(line, start, stop)`` of the joined runs, by line and start."""
    # Sorted stably (which exploits runs already in order): by one line-major int64 key when
    # the intervals mostly come in line order (the leaves' top edges), else by start and then
    # by line as uint16 (a radix sort; the leaves' left edges), some three times faster.
    n = line.size
    if n > 1 and 16 * np.count_nonzero(line[1:] < line[:-1]) > n and int(line.max()) < 1 << 16:
        order = np.argsort(start, kind="stable")
        order = order[np.argsort(line[order].astype(np.uint16), kind="stable")]
    else:
        span = int(start.max()) + 1 if n else 1
        order = np.argsort(line * span + start, kind="stable")
    line, start, stop = line[order], start[order], stop[order]
    first = np.ones(line.size, dtype=bool)
    first[1:] = (line[1:] != line[:-1]) | (start[1:] != stop[:-1])
    heads = np.flatnonzero(first)
    tails = np.append(heads[1:] - 1, line.size - 1)
    return line[heads], start[heads], stop[tails]


def _keys(rows: np.ndarray) -> np.ndarray:
    """One integer per leaf row ``(level, row, column)`` (sides below 2**21)."""
    return (rows[:, 0] << 42) | (rows[:, 1] << 21) | rows[:, 2]
