"""Node quantities a(t), b(t) for every interior node of the complete tree T_W.

This is the only pass over the full-resolution data. With ``phi(v) = v log v`` (``phi(0) =
0``) and, for a node ``t`` with children ``C(t)``,

* ``F(t) = sum_y phi(p(t, y))`` and ``G(t) = phi(p(t))``, so that ``E(t) = F(t) - G(t) =
  -p(t) H(Y | T = t)``,
* ``a(t) = sum_c E(c) - E(t) = p(t) JS_Pi(p(y|c), c in C(t))`` (relevant information gained
  by splitting ``t``),
* ``b(t) = G(t) - sum_c G(c) = p(t) H(Pi)`` (bits of I(T;X) it costs),

the paper's merge cost is ``dL(t; beta) = a(t) - b(t) / beta`` (eq. delta_L_agglomerative_IB),
and every measure of a pruned tree is a sum of ``a`` and ``b`` over its interior nodes
(eq. lagrangianNodeDeltaL). See ``DESIGN.md`` section 2.

Each level is obtained from the one below by summing the 2**d children of every node, one
axis at a time (strided adds over whole arrays, no per-node Python objects). Every level is
processed in slabs of whole rows along axis 0, so that the temporaries stay small (in cache,
and reused by the allocator) however large the map; the cells' own ``F`` and ``G`` are never
stored.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .problem import Problem

__all__ = ["Levels", "compute_levels", "ZERO_TOLERANCE"]

#: ``a(t)`` and ``b(t)`` are differences of sums of ``phi`` terms that cancel exactly in a
#: homogeneous block (``a``) or a block whose mass sits in one child (``b``), but floating
#: point leaves residues of order ``1e-16`` times the terms' magnitude. A value is set to
#: exactly 0 when it is at most ``ZERO_TOLERANCE`` times the sum of the absolute values of
#: the terms it was computed from. Genuine information below this relative level (about
#: 1e-12 of the node's own entropy terms) is treated as none.
ZERO_TOLERANCE = 1e-12

_BITS_PER_NAT = 1.0 / np.log(2.0)
#: Cells per slab of the cell-level pass (about 1 MiB of float64 per class).
_SLAB_CELLS = 1 << 17


def _phi(values: np.ndarray) -> np.ndarray:
    """``v log v`` in nats with ``0 log 0 = 0`` exactly and no warnings (new array).

    Equal to ``scipy.special.xlogy(v, v)`` within a few units in the last place (the tests
    check it), but numpy's vectorised ``log`` runs several times faster. Adding 1 where
    ``v == 0`` leaves every positive value unchanged and turns ``0 log 0`` into ``0 log 1``.
    """
    result = values + (values == 0)
    np.log(result, out=result)
    result *= values
    return result


def _phi_sums(mass: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``F = sum_y phi(p(., y))`` and ``G = phi(p(.))`` of a class-major mass array."""
    f = _phi(mass[0])
    for y in range(1, mass.shape[0]):
        f += _phi(mass[y])
    return f, _phi(mass.sum(axis=0))


def _sum_children(array: np.ndarray, ndim: int) -> np.ndarray:
    """Sum each block of ``2**ndim`` children into its parent.

    ``array`` has shape ``(*lead, n, ..., n)`` with ``ndim`` trailing grid axes; the result
    has shape ``(*lead, n/2, ..., n/2)``. Summing one axis at a time with strided slices is
    several times faster than a reshape to ``(n/2, 2, ...)`` and a multi-axis ``sum``.
    """
    lead = array.ndim - ndim
    for axis in range(lead, array.ndim):
        even = [slice(None)] * array.ndim
        odd = [slice(None)] * array.ndim
        even[axis] = slice(0, None, 2)
        odd[axis] = slice(1, None, 2)
        array = array[tuple(even)] + array[tuple(odd)]
    return array


def _zero_small(values: np.ndarray, negative_scale: np.ndarray) -> None:
    """Clamp ``values`` at 0 in place, zeroing those within the rounding tolerance.

    ``negative_scale`` is minus the sum of the absolute values of the ``phi`` terms the
    values were computed from (every ``phi`` of a probability is <= 0).
    """
    np.copyto(values, 0.0, where=values <= -ZERO_TOLERANCE * negative_scale)


@dataclass(frozen=True, eq=False)
class Levels:
    """Per-level masses and node quantities of the complete tree T_W.

    Attributes
    ----------
    problem : Problem
        The problem these were computed from.
    mass : tuple of ndarray
        ``mass[k]`` has shape ``(K, 2**k, ..., 2**k)``: ``p(t, y)`` of every node at level
        ``k`` for ``k = 0 .. depth`` (``mass[depth]`` is the problem's own joint).
    a : tuple of ndarray
        ``a[k]`` has shape ``(2**k,) * d`` for ``k = 0 .. depth - 1``: relevant information
        ``a(t) >= 0`` gained by splitting node ``t``, in bits.
    b : tuple of ndarray
        Same shapes: ``b(t) >= 0``, the bits of ``I(T;X)`` that splitting ``t`` costs.

    Notes
    -----
    ``I(X;Y) = sum_k a[k].sum()`` and ``H(X) = sum_k b[k].sum()`` (all interior nodes of
    T_W); for a pruned tree the same sums over its interior nodes give ``I(T;Y)`` and
    ``I(T;X) = H(T)``.
    """

    problem: Problem
    mass: tuple[np.ndarray, ...]
    a: tuple[np.ndarray, ...]
    b: tuple[np.ndarray, ...]

    @property
    def depth(self) -> int:
        """Depth of T_W (level of the cells)."""
        return self.problem.depth

    @property
    def ndim(self) -> int:
        """Grid dimensions d."""
        return self.problem.ndim

    @property
    def mutual_information(self) -> float:
        """``I(X;Y)`` in bits: the relevant information of the full-resolution map."""
        return float(sum(level.sum() for level in self.a))

    @property
    def entropy(self) -> float:
        """``H(X)`` in bits: the entropy of the prior over the cells."""
        return float(sum(level.sum() for level in self.b))


def compute_levels(problem: Problem) -> Levels:
    """Compute ``p(t, y)``, ``a(t)`` and ``b(t)`` for every node of T_W in one bottom-up pass.

    Parameters
    ----------
    problem : Problem

    Returns
    -------
    Levels

    Examples
    --------
    Two cells, one free and one occupied, under a uniform prior: splitting the root gains
    ``I(X;Y) = 1`` bit and costs ``H(X) = 1`` bit.

    >>> levels = compute_levels(Problem.from_occupancy([0.0, 1.0]))
    >>> levels.a[0], levels.b[0]
    (array([1.]), array([1.]))
    """
    ndim = problem.ndim
    depth = problem.depth
    joint = problem.joint_by_class
    masses = [joint]
    a_levels: list[np.ndarray] = []
    b_levels: list[np.ndarray] = []
    # phi sums of the level below: None at the cells, whose F and G are computed per slab
    # (only their sums over each parent's children are ever needed).
    child_f = child_g = None
    for level in range(depth - 1, -1, -1):
        child_mass = masses[-1]
        parent_shape = (1 << level,) * ndim
        mass = np.empty((problem.n_classes,) + parent_shape)
        f, g, a, b = (np.empty(parent_shape) for _ in range(4))
        # Whole rows of children along axis 0, a slab at a time: every temporary stays
        # slab-sized (in cache, and reused by the allocator) however large the map.
        child_rows = 2 << level
        rows = max(2, (_SLAB_CELLS // child_rows ** (ndim - 1)) // 2 * 2)
        for start in range(0, child_rows, rows):
            below = slice(start, start + rows)
            here = slice(start // 2, (start + rows) // 2)
            slab = child_mass[:, below]
            if child_f is None:
                slab_f, slab_g = _phi_sums(slab)
            else:
                slab_f, slab_g = child_f[below], child_g[below]
            mass[:, here] = _sum_children(slab, ndim)
            f[here], g[here] = _phi_sums(mass[:, here])
            sum_f = _sum_children(slab_f, ndim)
            sum_g = _sum_children(slab_g, ndim)
            # a = sum_c E(c) - E(t) and b = G(t) - sum_c G(c). phi(v) <= 0 for v <= 1, so
            # -(sum_f + sum_g + g [+ f]) is the sum of the absolute values of the terms of
            # b [a]: the magnitude their rounding error is relative to.
            a_slab = sum_f - sum_g
            a_slab -= f[here]
            a_slab += g[here]
            b_slab = g[here] - sum_g
            scale = sum_f + sum_g
            scale += g[here]
            _zero_small(b_slab, scale)
            scale += f[here]
            _zero_small(a_slab, scale)
            np.multiply(a_slab, _BITS_PER_NAT, out=a[here])
            np.multiply(b_slab, _BITS_PER_NAT, out=b[here])
        masses.append(mass)
        a_levels.append(a)
        b_levels.append(b)
        child_f, child_g = f, g

    for array in masses + a_levels + b_levels:
        array.flags.writeable = False
    return Levels(
        problem=problem,
        mass=tuple(reversed(masses)),
        a=tuple(reversed(a_levels)),
        b=tuple(reversed(b_levels)),
    )
