"""The compiled level pass of several variables, and the cells' parents it leaves unstored.

One pass over the cells computes every variable's node quantities at once
(:func:`fused_variable_levels`, the kernels of :mod:`ibtree.core.variable_kernels`). The level
just above the cells has a quarter as many nodes as there are cells: storing its masses
(``C = sum_V K_V`` arrays) and each variable's gain ``a_V`` (``V`` arrays) would write more
fresh memory than the rest of the pass (on these VMs about a second per GiB), yet a search
reads there only the combined gain ``A`` and the cost ``b``, and a tree's masses and
``a_V`` at a few of its nodes. So that level keeps ``A`` and ``b``; its masses and ``a_V`` are
:class:`CellParents`: the sums of every ``a_V`` (for ``I(X;V)``), computed in the pass, the
values of the nodes a tree reads, computed for those nodes alone (bit for bit what the pass
would have stored: same children order, same logarithm), and the whole level, computed by
running the pass again on first read of it.
"""

from __future__ import annotations

import numpy as np

from .variable_kernels import KERNELS, MAX_INPUTS
from .variables import VariableSet

__all__ = ["fused_variable_levels", "CellParents", "ParentMasses", "ParentGains"]

#: Levels with fewer nodes run serially (a parallel region costs a thread wake-up).
_PARALLEL_FROM = 1 << 18


def _threads() -> int:
    import numba

    return numba.get_num_threads()


class _Pass:
    """The inputs of the pass over the cells and the two levels it makes."""

    def __init__(self, spec: VariableSet, inputs, weight: np.ndarray, level_shapes, tolerance: float):
        self.spec, self.weight, self.tolerance = spec, weight, tolerance
        grid = tuple(level_shapes[-1])
        padded = grid + (1,) * (3 - len(grid))
        # The kernels' tuple of MAX_INPUTS arrays (grid as 3 axes, K last; reshaped, not
        # copied), all read-only: one type, so one compiled specialisation.
        arrays = [np.ascontiguousarray(array).reshape(padded + array.shape[-1:]) for array in inputs]
        arrays += [np.zeros((1, 1, 1, 2))] * (MAX_INPUTS - len(arrays))
        self.inputs = tuple(array.view() for array in arrays)
        _read_only(*self.inputs)
        self.layout = np.zeros((len(spec), 3), dtype=np.int64)
        for index, variable in enumerate(spec):
            self.layout[index] = (index, variable.n_classes, variable.start)
        self.signed = np.array([variable.signed_weight for variable in spec])
        self.uniform = float(weight.reshape(-1)[0]) if not any(weight.strides) else 0.0
        if self.uniform > 0.0:
            # Not read then: a contiguous read-only stand-in for the broadcast view, so that the
            # kernels compile one specialisation, that of a prior given cell by cell.
            self.weight = np.ones((1,) * weight.ndim)
            _read_only(self.weight)
        self.pad = (Ellipsis,) + (None,) * (3 - len(level_shapes[0]))  # the kernels' 3 grid axes
        self.parent_shape = tuple(level_shapes[-2])
        self.upper_shape = tuple(level_shapes[-3])

    def level(self, shape):
        """Fresh arrays of a level: masses, ``F`` per variable, ``G``, ``a`` per variable,
        ``A``, ``b``."""
        spec = self.spec
        return (
            np.empty((spec.n_columns,) + shape),
            np.empty((len(spec),) + shape),
            np.empty(shape),
            np.empty((len(spec),) + shape),
            np.empty(shape),
            np.empty(shape),
        )

    def cells(self, store: bool):
        """Run the pass over the cells: the parents' ``(mass, a)`` (None without ``store``),
        ``A``, ``b`` and each parent row's sums of the ``a_V``, and the upper level."""
        compiled = KERNELS.compiled()
        pad, shape = self.pad, self.parent_shape
        combined, b = np.empty(shape), np.empty(shape)
        if store:
            mass, gains = np.empty((self.spec.n_columns,) + shape), np.empty((len(self.spec),) + shape)
        else:  # not read by the kernel
            mass, gains = np.empty((1, 1, 1, 1)), np.empty((1, 1, 1, 1))
        sums = np.zeros((shape[0], len(self.spec)))
        upper = self.level(self.upper_shape)
        args = (self.inputs, self.layout, self.signed, self.weight[pad], self.uniform)
        args += (mass[pad] if store else mass, gains[pad] if store else gains, combined[pad], b[pad], sums, store)
        args += (*(array[pad] for array in upper), self.tolerance)
        threads = _threads()
        if threads > 1 and combined.size >= _PARALLEL_FROM:
            compiled.several_cells_parallel(*args, min(self.upper_shape[0], 4 * threads))
        else:
            compiled.several_cells(*args, 0, self.upper_shape[0])
        return ((mass, gains) if store else None), combined, b, sums, upper


def _read_only(*arrays):
    for array in arrays:
        array.flags.writeable = False


class CellParents:
    """The masses and each variable's gain ``a_V`` of the cells' parents, not stored by the
    pass: for the nodes asked for (:meth:`at`), or the whole level (:meth:`whole`, the pass
    run again, kept).

    Attributes
    ----------
    shape : tuple of int
        The level's shape.
    sums : ndarray, shape (V,)
        ``sum_t a_V(t)`` over the level, in bits (from the pass).
    """

    def __init__(self, cells_pass: _Pass, sums: np.ndarray):
        self._pass = cells_pass
        self.shape = cells_pass.parent_shape
        self.sums = sums
        self._whole = None
        self._last = None

    @property
    def built(self) -> bool:
        """Whether the whole level has been built (by a read of all of it)."""
        return self._whole is not None

    def whole(self) -> tuple[np.ndarray, np.ndarray]:
        """``(mass, a)``: shapes ``(C, *shape)`` and ``(V, *shape)``, read-only."""
        if self._whole is None:
            stored, *_ = self._pass.cells(store=True)
            _read_only(*stored)
            self._whole = stored
        return self._whole

    def at(self, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(mass, a)`` of the nodes at C-order indices ``flat``: shapes ``(C, n)``, ``(V, n)``
        (the last call's answer is kept: every variable asks for the same nodes in turn)."""
        flat = np.asarray(flat, dtype=np.int64).reshape(-1)
        if self._whole is not None:
            mass, gains = self._whole
            return mass.reshape(mass.shape[0], -1)[:, flat], gains.reshape(gains.shape[0], -1)[:, flat]
        last = self._last
        if last is not None and last[0].shape == flat.shape and np.array_equal(last[0], flat):
            return last[1]
        cells_pass = self._pass
        padded = self.shape + (1,) * (3 - len(self.shape))
        nodes = np.stack(np.unravel_index(flat, padded), axis=1).astype(np.int64)
        n = flat.shape[0]
        mass = np.empty((cells_pass.spec.n_columns, 1, n, 1))
        gains = np.empty((len(cells_pass.spec), 1, n, 1))
        combined, b = np.empty((1, n, 1)), np.empty((1, n, 1))
        KERNELS.compiled().parent_nodes(
            cells_pass.inputs,
            cells_pass.layout,
            cells_pass.signed,
            cells_pass.weight[cells_pass.pad],
            cells_pass.uniform,
            nodes,
            cells_pass.tolerance,
            mass,
            gains,
            combined,
            b,
        )
        answer = (mass.reshape(mass.shape[0], n), gains.reshape(gains.shape[0], n))
        self._last = (flat.copy(), answer)
        return answer


class ParentMasses:
    """``p(t, v)`` of the cells' parents for the classes ``columns`` (a slice of the stacked
    classes), an entry of :class:`~ibtree.core.levels.LevelMasses`: ``whole()`` and
    ``at(flat)``."""

    def __init__(self, parents: CellParents, columns: slice = slice(None)):
        self._parents, self._columns = parents, columns

    def whole(self) -> np.ndarray:
        return self._parents.whole()[0][self._columns]

    def at(self, flat: np.ndarray) -> np.ndarray:
        return self._parents.at(flat)[0][self._columns]

    def columns(self, columns: slice) -> ParentMasses:
        """The masses of the classes ``columns`` (of the stacked classes)."""
        return ParentMasses(self._parents, columns)


class ParentGains:
    """``a_V`` of variable ``index`` at the cells' parents (:attr:`parents`), read as a
    level's array is read:
    ``gains.reshape(-1)[flat]`` computes the entries at C-order indices ``flat`` only,
    ``gains.sum()`` is the pass's sum, ``np.asarray(gains)`` builds the whole level."""

    def __init__(self, parents: CellParents, index: int):
        self.parents, self._index = parents, index
        self.shape = parents.shape
        self.size = int(np.prod(self.shape, dtype=np.int64))
        self.ndim = len(self.shape)
        self.dtype = np.dtype(np.float64)

    def reshape(self, *shape):
        """Itself for ``reshape(-1)`` (indexing takes C-order indices), else the whole level."""
        if shape in ((-1,), ((-1,),), (self.size,)):
            return self
        return np.asarray(self).reshape(*shape)

    def __getitem__(self, flat):
        return self.parents.at(flat)[1][self._index]

    def sum(self) -> float:
        """``sum_t a_V(t)`` over the level (bits)."""
        return float(self.parents.sums[self._index])

    def __array__(self, dtype=None, copy=None):
        whole = self.parents.whole()[1][self._index]
        return whole if dtype is None else whole.astype(dtype)


def fused_variable_levels(spec: VariableSet, inputs, weight: np.ndarray, level_shapes, tolerance: float):
    """Every variable's node quantities in one pass over the cells, then a level at a time
    (the kernels of :mod:`ibtree.core.variable_kernels`, compiled, parallel over rows).

    Parameters
    ----------
    spec : VariableSet
    inputs : sequence of ndarray, shapes (*grid, K_V)
        Every variable's ``p(v|x)`` as validated (:attr:`~ibtree.core.problem.Problem.variable_inputs`;
        at most :data:`~ibtree.core.variable_kernels.MAX_INPUTS` of them), renormalised where read.
    weight : ndarray, shape grid
        ``p(x)`` (a broadcast view of one value for a uniform prior is read as one value).
    level_shapes : sequence of tuple of int
        Shapes of levels ``0 .. depth`` (the last is the grid; depth >= 2).
    tolerance : float
        The relative zero tolerance of ``a`` and ``b`` (``ibtree.core.levels.ZERO_TOLERANCE``).

    Returns
    -------
    list of (mass, gains, combined, b)
        Levels ``depth - 1 .. 0``, bottom first: ``mass`` ``(C, *shape)`` (every variable's
        ``p(t, v)``, stacked as :attr:`Variable.columns`), ``gains`` a sequence of each
        ``a_V`` (bits), ``combined`` (``A = sum_V s_V a_V``), ``b`` (bits); all read-only.
        At the cells' parents (the first entry) ``mass`` is a :class:`ParentMasses` and
        ``gains`` holds :class:`ParentGains`.

    Notes
    -----
    The same sums as one one-variable pass per variable, within rounding (about 1e-16 of
    each node's terms), except that ``p(t)`` and ``G(t) = phi(p(t))`` are computed once per
    node (from the first variable's classes) and ``phi(p(x))`` once per cell.
    """
    compiled = KERNELS.compiled()
    if not compiled.with_numba:
        raise ValueError("the fused level pass needs Numba (the speed extra)")
    threads = _threads()
    if len(spec) > MAX_INPUTS:
        raise ValueError(f"the fused level pass takes at most {MAX_INPUTS} variables, got {len(spec)}")
    cells_pass = _Pass(spec, inputs, weight, level_shapes, tolerance)
    pad = cells_pass.pad
    # The cells' parents and grandparents in one pass over the cells: the parents' F and G
    # are never stored (they are summed into the grandparents as they are made), nor their
    # masses and a_V (CellParents).
    _, combined, b, sums, upper = cells_pass.cells(store=False)
    _read_only(combined, b)
    parents = CellParents(cells_pass, sums.sum(axis=0))
    levels = [(ParentMasses(parents), tuple(ParentGains(parents, v) for v in range(len(spec))), combined, b)]

    def finished(mass, _f, _g, gains, combined, b):
        _read_only(mass, gains, combined, b)
        return mass, tuple(gains), combined, b

    levels.append(finished(*upper))
    below = upper
    for level in range(len(level_shapes) - 4, -1, -1):
        shape = tuple(level_shapes[level])
        here = cells_pass.level(shape)
        args = (*(array[pad] for array in below[:3]), cells_pass.layout, cells_pass.signed)
        args += (*(array[pad] for array in here), tolerance)
        if threads > 1 and here[2].size >= _PARALLEL_FROM:
            compiled.several_level_parallel(*args, min(shape[0], 4 * threads))
        else:
            compiled.several_level(*args, 0, shape[0])
        levels.append(finished(*here))
        below = here
    return levels
