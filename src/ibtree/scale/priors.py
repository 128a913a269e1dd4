"""Priors for maps read chunk by chunk: a Gaussian over the cells, normalised exactly.

:class:`GaussianPriorSource` wraps a raster source and gives every box the weights of
:func:`~ibtree.gaussian_prior` on the whole grid: ``p(x) = exp(log f(x) - log Z)`` with
``log Z = logsumexp(log f)`` over every cell, computed once, slab by slab (one pass over
the cells' coordinates, nothing read), so that nothing underflows that the whole-grid prior
keeps. The chunked solve and path then normalise by the total weight as for any prior.
"""

from __future__ import annotations

import math

import numpy as np

from ..core.priors import gaussian_log_density
from ..errors import InputError
from ..io.rasters import RasterSource

__all__ = ["GaussianPriorSource"]


class GaussianPriorSource(RasterSource):
    """``source`` with the Gaussian prior of :func:`~ibtree.gaussian_prior` as its weights.

    Parameters
    ----------
    source : RasterSource
        A map without its own prior (its known mask, if any, is kept: unknown cells follow
        its policy as with any prior).
    mean, cov, truncate
        As for :func:`~ibtree.gaussian_prior`.
    slab_cells : int, optional
        Cells per slab of the normalising pass.

    Examples
    --------
    >>> import ibtree
    >>> from ibtree.io.rasters import ArraySource
    >>> source = GaussianPriorSource(ArraySource(np.zeros((6, 5))), [2.0, 1.0], 2.0, truncate=2.0)
    >>> weights = source.read((0, 0), (6, 5))[1]
    >>> bool(np.allclose(weights, ibtree.gaussian_prior((6, 5), [2.0, 1.0], 2.0, truncate=2.0), rtol=1e-13, atol=0))
    True
    """

    def __init__(self, source: RasterSource, mean, cov, *, truncate: float | None = None, slab_cells: int = 1 << 22):
        self.base = source
        self.shape = tuple(source.shape)
        self.source = source.source
        self.unknown = source.unknown
        self.frame = source.frame
        corner = tuple(0 for _ in self.shape)
        if source.read_raw(corner, tuple(1 for _ in self.shape))[1] is not None:
            raise InputError(f"--prior: {source.source} has its own prior array; give one or the other")
        self.parameters = (tuple(float(v) for v in np.ravel(mean)), np.asarray(cov, dtype=np.float64), truncate)
        # Checks the parameters (the whole grid's messages) on one cell first.
        gaussian_log_density(self.shape, corner, tuple(1 for _ in self.shape), *self.parameters[:2], truncate=truncate)
        rows = max(1, slab_cells // max(1, math.prod(self.shape[1:])))
        log_total = -np.inf
        for start in range(0, self.shape[0], rows):
            lower = (start,) + corner[1:]
            upper = (min(start + rows, self.shape[0]),) + self.shape[1:]
            slab = self.log_density(lower, upper)
            if np.isfinite(slab).any():
                peak = float(slab.max())
                log_total = np.logaddexp(log_total, peak + math.log(float(np.exp(slab - peak).sum())))
        if not np.isfinite(log_total):
            raise InputError(
                f"gaussian prior: no cell lies within {truncate:g} standard deviations of the mean {self.parameters[0]}"
            )
        #: ``log Z``: the log of the sum of ``f`` over every cell of the grid.
        self.log_normaliser = float(log_total)

    def log_density(self, lower, upper) -> np.ndarray:
        """``log f`` of the box (unnormalised; ``-inf`` beyond a truncation)."""
        mean, cov, truncate = self.parameters
        return gaussian_log_density(self.shape, lower, upper, mean, cov, truncate=truncate)

    @property
    def has_weights(self) -> bool:
        return True

    @property
    def has_known(self) -> bool:
        return self.base.has_known

    def read_known(self, lower, upper) -> np.ndarray:
        return self.base.read_known(lower, upper)

    def read_raw(self, lower, upper):
        occupancy, _prior, known = self.base.read_raw(lower, upper)
        return occupancy, np.exp(self.log_density(lower, upper) - self.log_normaliser), known
