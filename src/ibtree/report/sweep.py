"""Beta sweeps: both algorithms along a grid of betas, as in the paper's numerical example.

:func:`sweep_betas` computes the level pass once and then runs Greedy and Q-tree search at
every beta of a grid, recording the measures of section 5 (leaf count, ``I(T;X)``,
``I(T;Y)``, ``L``; bits) and checking, at every beta, that Greedy's tree is a subtree of
Q-tree search's (Theorem Q_search_and_greedy_soln). :func:`write_sweep_csv` writes the
result as one CSV row per (prior, algorithm, beta).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from ..core.abstraction import Abstraction
from ..core.levels import Levels, as_levels
from ..core.path import beta_path
from ..core.problem import Problem
from ..core.search import ALGORITHMS, validate_beta
from ..errors import InputError

__all__ = [
    "CSV_COLUMNS",
    "Curve",
    "StepCurve",
    "Sweep",
    "exact_curves",
    "is_subtree",
    "log_beta_grid",
    "sweep_betas",
    "write_sweep_csv",
]

#: Columns of :func:`write_sweep_csv` (measures in bits).
CSV_COLUMNS = (
    "prior",
    "algorithm",
    "beta",
    "n_leaves",
    "n_cells",
    "I_TX",
    "I_TY",
    "I_XY",
    "H_X",
    "lagrangian",
)

#: The paper's region-specific prior: mean (row, column) in cell coordinates, covariance.
PAPER_GAUSSIAN_MEAN = (80.0, 63.0)
PAPER_GAUSSIAN_COV = 10.0


def log_beta_grid(low: float, high: float, count: int, *, include: Iterable[float] = ()) -> np.ndarray:
    """``count`` log-spaced betas from ``low`` to ``high``, merged with extra values.

    Parameters
    ----------
    low, high : float
        Finite, ``0 < low <= high`` (``low == high`` needs ``count == 1``).
    count : int
        Number of grid points, ``>= 1``.
    include : iterable of float, optional
        Extra betas (``inf`` allowed). A grid point within a relative ``1e-9`` of an extra
        value is replaced by it, so the paper's values appear exactly once.

    Returns
    -------
    betas : ndarray of float64
        Sorted, distinct.

    Examples
    --------
    >>> log_beta_grid(1, 100, 3, include=[50, float("inf")]).tolist()
    [1.0, 10.0, 50.0, 100.0, inf]
    """
    low, high = validate_beta(low), validate_beta(high)
    if not (math.isfinite(low) and math.isfinite(high)):
        raise InputError(f"beta grid: the ends must be finite, got {low!r}:{high!r}")
    if isinstance(count, bool) or int(count) != count or count < 1:
        raise InputError(f"beta grid: the number of betas must be an integer >= 1, got {count!r}")
    count = int(count)
    if high < low or (high == low and count != 1) or (count == 1 and high != low):
        raise InputError(f"beta grid: need low < high for {count} betas, got {low!r}:{high!r}")
    grid = np.geomspace(low, high, count) if count > 1 else np.array([low])
    extra = np.array(sorted({validate_beta(value) for value in include}), dtype=np.float64)
    if extra.size:
        finite = extra[np.isfinite(extra)]
        near = np.isclose(grid[:, None], finite[None, :], rtol=1e-9, atol=0.0).any(axis=1)
        grid = np.concatenate([grid[~near], extra])
    return np.unique(grid)


def is_subtree(inner: Abstraction, outer: Abstraction) -> bool:
    """Whether every interior node of ``inner`` is an interior node of ``outer``.

    Both must be trees over the same grid (same depth). Since interior nodes always form a
    tree containing the root, this is exactly "``inner`` is a subtree of ``outer``".

    Examples
    --------
    >>> import ibtree
    >>> problem = ibtree.Problem.from_occupancy([[1, 0, 0, 0], [0, 0, 0, 0],
    ...                                          [0, 0, 0, 0], [0, 0, 0, 1]])
    >>> greedy, qtree = ibtree.greedy_search(problem, 10), ibtree.q_tree_search(problem, 10)
    >>> is_subtree(greedy, qtree), is_subtree(qtree, greedy)
    (True, False)
    """
    if inner.depth != outer.depth or inner.shape != outer.shape:
        raise ValueError("is_subtree: the trees are over different grids")
    return bool(np.isin(_node_keys(inner.interior, inner.depth), _node_keys(outer.interior, outer.depth)).all())


def _node_keys(rows: np.ndarray, depth: int) -> np.ndarray:
    """One integer per node row ``(level, i_0, ...)``: level-major, then the indices."""
    keys = rows[:, 0].astype(np.int64)
    for axis in range(1, rows.shape[1]):
        keys = (keys << depth) + rows[:, axis]
    return keys


@dataclass(frozen=True, eq=False)
class Curve:
    """One algorithm's measures along the betas of a :class:`Sweep` (bits).

    Attributes
    ----------
    algorithm : str
        ``"greedy"`` or ``"qtree"``.
    n_leaves : ndarray of int64, shape (n_betas,)
        ``|Omega_T|`` at every beta.
    I_TX, I_TY, lagrangian : ndarray of float64, shape (n_betas,)
        ``I(T;X) = H(T)``, ``I(T;Y)`` and ``L = I(T;Y) - I(T;X)/beta`` at every beta.
    information : dict of str to ndarray of float64, shape (n_betas,)
        ``I(T;V)`` of every variable at every beta (:attr:`Abstraction.information`): one
        curve per variable of a several-variable problem, ``{"Y": I_TY}`` for one.
    """

    algorithm: str
    n_leaves: np.ndarray
    I_TX: np.ndarray
    I_TY: np.ndarray
    lagrangian: np.ndarray
    information: dict[str, np.ndarray] | None = None


@dataclass(frozen=True, eq=False)
class Sweep:
    """Greedy and Q-tree search on one problem along a grid of betas.

    Attributes
    ----------
    label : str
        Name of the prior (the CSV's ``prior`` column), e.g. ``"uniform"``.
    levels : Levels
        The level pass, to re-solve any beta cheaply (e.g. for renderings).
    betas : ndarray of float64, shape (n_betas,)
        Sorted, distinct, ``inf`` allowed.
    curves : dict of str to Curve
        ``curves["greedy"]`` and ``curves["qtree"]``.
    greedy_is_subtree : ndarray of bool, shape (n_betas,)
        At every beta, whether Greedy's tree is a subtree of Q-tree search's.
    n_cells, I_XY, H_X
        ``|Omega_X|``, ``I(X;Y)`` and ``H(X)`` (bits) of the problem.
    """

    label: str
    levels: Levels
    betas: np.ndarray
    curves: dict[str, Curve]
    greedy_is_subtree: np.ndarray
    n_cells: int
    I_XY: float
    H_X: float

    def solve(self, algorithm: str, beta) -> Abstraction:
        """The tree of ``algorithm`` (``"greedy"`` or ``"qtree"``) at any ``beta``."""
        return ALGORITHMS[algorithm](self.levels, beta)

    def index_of(self, beta) -> int:
        """Position of ``beta`` in :attr:`betas` (exact match); ``KeyError`` if absent."""
        hits = np.flatnonzero(self.betas == float(beta))
        if hits.size == 0:
            raise KeyError(f"beta {beta!r} is not in the sweep")
        return int(hits[0])


@dataclass(frozen=True, eq=False)
class StepCurve:
    """An exact piecewise-constant curve of one algorithm over beta.

    Attributes
    ----------
    breakpoints : ndarray of float64, shape (m,)
        Sorted distinct finite critical betas.
    n_leaves : ndarray of int64, shape (m,)
        Leaf count of the tree on ``(breakpoints[k], breakpoints[k + 1]]`` (just above
        ``breakpoints[k]``). Below the first breakpoint the tree is the root alone.
    I_TX, I_TY : ndarray of float64, shape (m,)
        ``I(T;X)`` and ``I(T;Y)`` in bits of the same trees.
    """

    breakpoints: np.ndarray
    n_leaves: np.ndarray
    I_TX: np.ndarray
    I_TY: np.ndarray

    def values(self, name: str) -> np.ndarray:
        """``(m + 1,)`` values of a measure: the root's (1 leaf, 0 bits), then each piece."""
        root = 1.0 if name == "n_leaves" else 0.0
        return np.concatenate([[root], np.asarray(getattr(self, name), dtype=np.float64)])

    def at(self, name: str, betas) -> np.ndarray:
        """A measure (``"n_leaves"``, ``"I_TX"``, ``"I_TY"``) of the tree at each beta.

        The tree at ``beta`` is the piece of the last breakpoint strictly below it (the
        root's below the first).
        """
        pieces = np.searchsorted(self.breakpoints, np.asarray(betas, dtype=np.float64), side="left")
        return self.values(name)[pieces]

    @classmethod
    def from_breakpoints(cls, breakpoints) -> StepCurve:
        """From :attr:`ibtree.core.path.BetaPath.breakpoints` (``beta, n_leaves, I_TX, I_TY``)."""
        return cls(
            breakpoints=np.asarray(breakpoints.beta, dtype=np.float64),
            n_leaves=np.asarray(breakpoints.n_leaves, dtype=np.int64),
            I_TX=np.asarray(breakpoints.I_TX, dtype=np.float64),
            I_TY=np.asarray(breakpoints.I_TY, dtype=np.float64),
        )


def exact_curves(problem: Problem | Levels) -> dict[str, StepCurve]:
    """The exact step curves of Greedy and Q-tree search: every critical beta.

    Computed with :func:`ibtree.core.path.beta_path` (one pass per algorithm; the first call in a
    process compiles the Q-tree pass with Numba when it is installed, a few seconds).

    Returns
    -------
    dict of str to StepCurve
        ``{"greedy": ..., "qtree": ...}``.
    """
    return {
        name: StepCurve.from_breakpoints(beta_path(problem, algorithm=name).breakpoints) for name in sorted(ALGORITHMS)
    }


def sweep_betas(
    problem: Problem | Levels,
    betas: Sequence[float] | np.ndarray,
    *,
    label: str = "uniform",
    on_step: Callable[[float], None] | None = None,
) -> Sweep:
    """Run Greedy and Q-tree search at every beta of a grid.

    Parameters
    ----------
    problem : Problem or Levels
        The map with its prior; the level pass is computed once.
    betas : sequence of float
        Betas ``> 0`` (``inf`` allowed); they are sorted and made distinct.
    label : str, optional
        Name of the prior, kept as :attr:`Sweep.label`.
    on_step : callable, optional
        Called with each beta once both algorithms are done (e.g. to advance a progress
        bar).

    Returns
    -------
    Sweep

    Examples
    --------
    >>> import ibtree
    >>> problem = ibtree.Problem.from_occupancy([[1, 0, 0, 0], [0, 0, 0, 0],
    ...                                          [0, 0, 0, 0], [0, 0, 0, 1]])
    >>> sweep = sweep_betas(problem, [1, 10, float("inf")])
    >>> sweep.curves["greedy"].n_leaves.tolist(), sweep.curves["qtree"].n_leaves.tolist()
    ([1, 1, 10], [1, 10, 10])
    >>> bool(sweep.greedy_is_subtree.all())
    True
    """
    levels = as_levels(problem)
    values = np.unique(np.array([validate_beta(beta) for beta in betas], dtype=np.float64))
    if values.size == 0:
        raise InputError("beta sweep: no betas given")
    columns = {name: {key: [] for key in ("n_leaves", "I_TX", "I_TY", "lagrangian")} for name in sorted(ALGORITHMS)}
    subtree = np.zeros(values.size, dtype=bool)
    for position, beta in enumerate(values):
        trees = {name: ALGORITHMS[name](levels, beta) for name in sorted(ALGORITHMS)}
        for name, tree in trees.items():
            column = columns[name]
            column["n_leaves"].append(tree.n_leaves)
            column["I_TX"].append(tree.I_TX)
            column["I_TY"].append(tree.I_TY)
            column["lagrangian"].append(tree.lagrangian)
            for variable, bits in tree.information.items():
                column.setdefault(f"variable {variable}", []).append(bits)
        subtree[position] = is_subtree(trees["greedy"], trees["qtree"])
        if on_step is not None:
            on_step(float(beta))
    curves = {
        name: Curve(
            algorithm=name,
            n_leaves=_frozen(np.array(column["n_leaves"], dtype=np.int64)),
            I_TX=_frozen(np.array(column["I_TX"], dtype=np.float64)),
            I_TY=_frozen(np.array(column["I_TY"], dtype=np.float64)),
            lagrangian=_frozen(np.array(column["lagrangian"], dtype=np.float64)),
            information={
                key.removeprefix("variable "): _frozen(np.array(values, dtype=np.float64))
                for key, values in column.items()
                if key.startswith("variable ")
            },
        )
        for name, column in columns.items()
    }
    return Sweep(
        label=str(label),
        levels=levels,
        betas=_frozen(values),
        curves=curves,
        greedy_is_subtree=_frozen(subtree),
        n_cells=levels.problem.n_cells,
        I_XY=levels.mutual_information,
        H_X=levels.entropy,
    )


def _frozen(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


def sweep_rows(sweeps: Iterable[Sweep]) -> list[dict[str, object]]:
    """The CSV rows of some sweeps: prior, then algorithm, then increasing beta."""
    rows: list[dict[str, object]] = []
    for sweep in sweeps:
        for name, curve in sweep.curves.items():
            for position, beta in enumerate(sweep.betas):
                rows.append(
                    {
                        "prior": sweep.label,
                        "algorithm": name,
                        "beta": float(beta),
                        "n_leaves": int(curve.n_leaves[position]),
                        "n_cells": sweep.n_cells,
                        "I_TX": float(curve.I_TX[position]),
                        "I_TY": float(curve.I_TY[position]),
                        "I_XY": sweep.I_XY,
                        "H_X": sweep.H_X,
                        "lagrangian": float(curve.lagrangian[position]),
                        **_variable_columns(sweep, curve, position),
                    }
                )
    return rows


def _variable_columns(sweep: Sweep, curve: Curve, position: int) -> dict[str, float]:
    """Several variables: ``I_TV:<name>`` and ``I_XV:<name>`` of every variable (bits)."""
    if sweep.levels.problem.variables is None:
        return {}
    totals = dict(zip(sweep.levels.problem.variables.names, sweep.levels.information_by_variable))
    out = {}
    for name, values in curve.information.items():
        out[f"I_TV:{name}"] = float(values[position])
        out[f"I_XV:{name}"] = totals[name]
    return out


def write_sweep_csv(path, sweeps: Iterable[Sweep]) -> None:
    """Write sweeps as CSV with :data:`CSV_COLUMNS`, one row per (prior, algorithm, beta).

    Floats are written with ``repr`` precision (round-trip exact); ``beta = inf`` as ``inf``.
    Measures are in bits. Sweeps of several variables add ``I_TV:<name>`` and
    ``I_XV:<name>`` per variable after them (empty for a sweep without that variable).
    """
    sweeps = list(sweeps)
    rows = sweep_rows(sweeps)
    extra = list(dict.fromkeys(key for row in rows for key in row if key not in CSV_COLUMNS))
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(CSV_COLUMNS + tuple(extra))
        for row in rows:
            writer.writerow([_csv_value(row.get(column, "")) for column in CSV_COLUMNS + tuple(extra)])


def _csv_value(value: object) -> str:
    if isinstance(value, float):
        return repr(value)
    return str(value)
