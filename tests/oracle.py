"""Independent reference computations for the tests.

Nothing here uses ``ibtree.levels`` or ``ibtree.search``: information measures are computed
from an encoder's contingency table with ``scipy.stats.entropy``, and the brute-force oracle
enumerates every pruned tree and scores each from its leaves' own distributions.
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy.stats import entropy


def padded_joint(problem) -> np.ndarray:
    """p(x, y) embedded by hand in the cube of side 2**depth, shape (*padded, K): zero mass
    outside the grid (what the tree T_W covers; built here from the problem's own unpadded
    conditional and weight, not from ibtree's joint)."""
    side = 1 << problem.depth
    out = np.zeros((side,) * problem.ndim + (problem.n_classes,))
    cells = np.moveaxis(np.asarray(problem.conditional), 0, -1) * np.asarray(problem.weight)[..., None]
    out[tuple(slice(0, s) for s in problem.shape)] = cells
    return out


def measures_from_encoder(joint: np.ndarray, encoder: np.ndarray) -> tuple[float, float]:
    """``(I(T;Y), H(T))`` in bits from an encoder over the grid of ``joint``.

    ``joint`` has shape (*grid, K) (unpadded grid of the encoder), ``encoder`` shape grid.
    """
    n_classes = joint.shape[-1]
    codes = encoder.reshape(-1)
    table = np.zeros((codes.max() + 1, n_classes))
    np.add.at(table, codes, joint.reshape(-1, n_classes))
    p_t = table.sum(axis=1)
    p_y = table.sum(axis=0)
    h_t = entropy(p_t, base=2)
    h_y = entropy(p_y, base=2)
    h_ty = entropy(table.reshape(-1), base=2)
    return float(h_t + h_y - h_ty), float(h_t)


def mutual_information_xy(joint: np.ndarray) -> float:
    """I(X;Y) in bits of a joint of shape (*grid, K)."""
    flat = joint.reshape(-1, joint.shape[-1])
    return float(
        entropy(flat.sum(axis=1), base=2) + entropy(flat.sum(axis=0), base=2) - entropy(flat.reshape(-1), base=2)
    )


def block_sums(joint: np.ndarray, depth: int, level: int) -> np.ndarray:
    """p(t, y) of every node of ``level`` by direct slicing of the padded joint."""
    ndim = joint.ndim - 1
    size = 1 << (depth - level)
    count = 1 << level
    out = np.zeros((count,) * ndim + (joint.shape[-1],))
    for index in itertools.product(range(count), repeat=ndim):
        block = tuple(slice(i * size, (i + 1) * size) for i in index)
        out[index] = joint[block].reshape(-1, joint.shape[-1]).sum(axis=0)
    return out


def _leaf_terms(p_ty: np.ndarray) -> tuple[float, float]:
    """Additive per-leaf terms: sum_y p log p(y|t) (-> I(T;Y) + H(Y)) and -p(t) log p(t)."""
    p_t = p_ty.sum()
    if p_t == 0:
        return 0.0, 0.0
    nz = p_ty[p_ty > 0]
    return float((nz * np.log2(nz / p_t)).sum()), float(-p_t * np.log2(p_t))


def enumerate_trees(joint: np.ndarray, depth: int):
    """Every pruned tree of T_W over the padded ``joint`` (depth <= 3 in 2-D).

    Returns
    -------
    scores : ndarray, shape (n_trees, 3)
        Per tree: ``I(T;Y)``, ``H(T)`` and the number of leaves (padding leaves included).
    rebuild : callable
        ``rebuild(j)`` gives tree ``j`` as a list of leaves ``(level, i_0, ...)``.

    Notes
    -----
    A tree's ``I(T;Y) = H(Y) + sum_t sum_y p(t,y) log p(y|t)`` and ``H(T) = -sum_t p(t) log p(t)``
    are sums over its leaves, so the scores of all trees below a node are the leaf itself
    plus every combination of its children's trees.
    """
    ndim = joint.ndim - 1
    n_children = 1 << ndim
    p_y = joint.reshape(-1, joint.shape[-1]).sum(axis=0)
    h_y = float(entropy(p_y, base=2))
    sums = [block_sums(joint, depth, level) for level in range(depth + 1)]
    offsets = list(itertools.product((0, 1), repeat=ndim))

    tables: dict[tuple, np.ndarray] = {}
    combos: dict[tuple, np.ndarray] = {}

    def build(level: int, index: tuple) -> np.ndarray:
        info, cost = _leaf_terms(sums[level][index])
        leaf = np.array([[info, cost, 1.0]])
        if level == depth:
            tables[(level, index)] = leaf
            return leaf
        children = [build(level + 1, tuple(2 * i + o for i, o in zip(index, off))) for off in offsets]
        grids = np.meshgrid(*[np.arange(len(c)) for c in children], indexing="ij")
        picks = np.stack([g.reshape(-1) for g in grids], axis=1)
        total = sum(children[c][picks[:, c]] for c in range(n_children))
        table = np.concatenate([leaf, total])
        tables[(level, index)] = table
        combos[(level, index)] = picks
        return table

    root = build(0, (0,) * ndim)
    scores = root.copy()
    scores[:, 0] += h_y

    def rebuild(j: int, level: int = 0, index: tuple = None) -> list[tuple]:
        index = (0,) * ndim if index is None else index
        if j == 0:
            return [(level,) + index]
        picks = combos[(level, index)][j - 1]
        leaves = []
        for off, pick in zip(offsets, picks):
            leaves += rebuild(int(pick), level + 1, tuple(2 * i + o for i, o in zip(index, off)))
        return leaves

    return scores, rebuild


def encoder_from_leaves(leaves, depth: int, shape: tuple[int, ...]) -> np.ndarray:
    """Cell -> leaf-number array of the padded grid, from a list of leaves."""
    ndim = len(shape)
    side = 1 << depth
    encoder = np.full((side,) * ndim, -1)
    for number, (level, *index) in enumerate(leaves):
        size = 1 << (depth - level)
        encoder[tuple(slice(i * size, (i + 1) * size) for i in index)] = number
    assert (encoder >= 0).all()
    return encoder
