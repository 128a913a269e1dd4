"""The exact bit budget: the 0/1 program of a pruned tree, solved by HiGHS (``highspy``).

``max sum_t a(t) x_t`` subject to ``x_child <= x_parent`` (a pruned tree) and
``sum_t b(t) x_t <= R`` over the gain nodes of :mod:`ibtree.core.structure`; used by
:func:`ibtree.best_tree` with ``exact=True`` (the ``milp`` extra).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from .levels import Levels
from .structure import TreeStructure, masks_from_flat, tree_structure

__all__ = ["MAX_EXACT_NODES", "exact_within_bits", "precedence_pairs", "quiet_highs"]

#: ``exact=True`` refuses bit-budget problems with more candidate nodes than this (nodes of
#: ``T_W`` with some gain in their subtree): beyond it HiGHS takes minutes to hours.
MAX_EXACT_NODES = 20_000


def precedence_pairs(structure: TreeStructure) -> tuple[np.ndarray, np.ndarray]:
    """``(child, parent)`` column pairs of the candidate nodes (numbered level by level):
    the rows ``x_child <= x_parent`` of the 0/1 program of a pruned tree."""
    sizes = [n.size for n in structure.nodes]
    starts = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    child_cols, parent_cols = [], []
    for k in range(len(sizes) - 1):
        kids = structure.children[k]
        parent = np.repeat(np.arange(sizes[k]), kids.shape[1]).reshape(kids.shape)
        valid = kids >= 0
        child_cols.append(kids[valid] + starts[k + 1])
        parent_cols.append(parent[valid] + starts[k])
    if not child_cols:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(child_cols), np.concatenate(parent_cols)


def exact_within_bits(
    levels: Levels, max_bits: float, warm_start: list[np.ndarray], time_limit: float
) -> tuple[list[np.ndarray], float]:
    """The 0/1 program ``max sum a x`` s.t. ``x_child <= x_parent``, ``sum b x <= R``, by
    HiGHS. Returns the interior masks of the best solution found and HiGHS's dual bound
    (equal to its value when solved to optimality within ``time_limit`` seconds)."""
    try:
        import highspy
    except ImportError:
        raise InputError("max bits: exact solves need highspy (pip install 'ibtree[milp]')") from None

    structure = tree_structure(levels)
    sizes = [n.size for n in structure.nodes]
    count = int(sum(sizes))
    if count > MAX_EXACT_NODES:
        raise InputError(
            f"max bits: exact solve needs {count} candidate nodes (nodes with a gain below them), "
            f"more than the limit of {MAX_EXACT_NODES}; leave out exact to get a feasible tree and "
            "a certified bound"
        )
    if count == 0:  # no gain anywhere: the root alone is optimal
        return masks_from_flat(structure, [np.zeros(0, dtype=bool) for _ in sizes]), 0.0
    starts = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    gain = np.concatenate(structure.gain)
    cost = np.concatenate(structure.cost)
    # Precedence rows x_child - x_parent <= 0, then the budget row sum b x <= R.
    child_cols, parent_cols = precedence_pairs(structure)
    n_prec = child_cols.size
    row_start = np.concatenate([2 * np.arange(n_prec + 1), [2 * n_prec + count]]).astype(np.int32)
    index = np.concatenate([np.column_stack([child_cols, parent_cols]).reshape(-1), np.arange(count)])
    value = np.concatenate([np.tile([1.0, -1.0], n_prec), cost])

    lp = highspy.HighsLp()
    lp.num_col_ = count
    lp.num_row_ = n_prec + 1
    # Costs of order 1, so that HiGHS's absolute tolerances are relative to the largest gain.
    scale = 1.0 / gain.max() if gain.size and gain.max() > 0 else 1.0
    lp.col_cost_ = gain * scale
    lp.col_lower_ = np.zeros(count)
    lp.col_upper_ = np.ones(count)
    lp.row_lower_ = np.full(n_prec + 1, -highspy.kHighsInf)
    lp.row_upper_ = np.concatenate([np.zeros(n_prec), [max_bits if math.isfinite(max_bits) else highspy.kHighsInf]])
    lp.sense_ = highspy.ObjSense.kMaximize
    lp.a_matrix_.format_ = highspy.MatrixFormat.kRowwise
    lp.a_matrix_.start_ = row_start
    lp.a_matrix_.index_ = index.astype(np.int32)
    lp.a_matrix_.value_ = value
    lp.integrality_ = [highspy.HighsVarType.kInteger] * count
    solver = quiet_highs(highspy)
    solver.setOptionValue("output_flag", False)
    solver.setOptionValue("mip_rel_gap", 0.0)
    solver.setOptionValue("mip_abs_gap", 0.0)
    solver.setOptionValue("mip_feasibility_tolerance", 1e-10)
    solver.setOptionValue("primal_feasibility_tolerance", 1e-10)
    if math.isfinite(time_limit):
        solver.setOptionValue("time_limit", float(time_limit))
    solver.passModel(lp)
    start = np.concatenate([mask.reshape(-1)[nodes] for mask, nodes in zip(warm_start, structure.nodes)]).astype(
        np.float64
    )
    solution = highspy.HighsSolution()
    solution.col_value = start
    solver.setSolution(solution)
    solver.run()
    status = solver.getModelStatus()
    if status not in (highspy.HighsModelStatus.kOptimal, highspy.HighsModelStatus.kTimeLimit):
        raise RuntimeError(f"HiGHS did not solve the bit budget: {solver.modelStatusToString(status)}")
    x = np.asarray(solver.getSolution().col_value) > 0.5
    chosen = [x[starts[k] : starts[k + 1]] for k in range(levels.depth)]
    return masks_from_flat(structure, chosen), float(solver.getInfo().mip_dual_bound) / scale


def quiet_highs(highspy):
    """A ``highspy.Highs`` built with file descriptor 1 pointing at the null device: its C++
    constructor prints a banner on standard output, which would corrupt the CLI's output."""
    import os
    import sys

    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            solver = highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    return solver


# -- public API ------------------------------------------------------------------------------
