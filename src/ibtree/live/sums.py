"""The cells' ``phi`` sums of a live occupancy map, with the bits of the level pass and fewer
logarithms."""

from __future__ import annotations

import numpy as np

from ..core.levels import phi

__all__ = ["cell_phi_sums"]


def cell_phi_sums(joint: np.ndarray, occupied: np.ndarray, weight: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`ibtree.core.levels.phi_sums` of cells of an occupancy map, with the same bits and fewer
    logarithms: ``G = phi(p(x))`` once per distinct weight when the weights are one value
    and zeros (a known mask), and ``F = G`` where a cell is known free or occupied (one
    class holds all of ``p(x)``, the other exactly 0)."""
    top = weight.max() if weight.size else 0.0
    if top > 0 and ((weight == top) | (weight == 0)).all():
        g = np.where(weight > 0, phi(np.array([top]))[0], 0.0)
    else:
        g = phi(weight)
    fractional = (occupied > 0) & (occupied < 1)
    if fractional.all():
        f = phi(joint[0])
        f += phi(joint[1])
        return f, g
    f = g.copy()
    if fractional.any():
        f[fractional] = phi(joint[0][fractional]) + phi(joint[1][fractional])
    return f, g
