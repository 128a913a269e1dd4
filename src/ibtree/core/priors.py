"""Priors p(x) over a grid: uniform, and Gaussian in cell coordinates (optionally truncated),
normalised in log space."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .checks import as_float_array, check_finite, check_grid_shape

__all__ = ["gaussian_log_density", "gaussian_prior", "uniform_prior"]


#: A truncated Gaussian prior keeps the cells within this relative rounding of its cut-off.
_CUT_OFF_RTOL = 1e-12


def uniform_prior(shape) -> np.ndarray:
    """The uniform prior p(x) = 1 / (number of cells).

    Parameters
    ----------
    shape : tuple of int
        Grid shape, 1 to 3 dimensions.

    Returns
    -------
    prior : ndarray of float64, shape ``shape``
        Sums to 1.

    Examples
    --------
    >>> uniform_prior((2, 2))
    array([[0.25, 0.25],
           [0.25, 0.25]])
    """
    shape = tuple(int(s) for s in shape)
    check_grid_shape(shape, "prior")
    return np.full(shape, 1.0 / np.prod(shape, dtype=np.float64))


def gaussian_prior(shape, mean, cov, *, truncate: float | None = None) -> np.ndarray:
    """A Gaussian prior p(x) over the cells of a grid, normalised to sum to 1.

    The density of a normal distribution with the given mean and covariance is evaluated at
    every cell's index and normalised over the grid. Coordinates are cell indices in array
    axis order: for a 2-D map ``mean = [row, column]``, cell ``(i, j)`` sits at ``(i, j)``.
    The paper's example (section 5) is ``gaussian_prior((128, 128), [80, 63], 10 * np.eye(2))``.

    Parameters
    ----------
    shape : tuple of int
        Grid shape, 1 to 3 dimensions.
    mean : array_like, shape (d,)
        Mean in cell coordinates, one value per axis.
    cov : float or array_like, shape (d, d)
        Covariance in cells squared; a number means ``cov * I``.
    truncate : float, optional
        Zero beyond this many standard deviations: cells whose Mahalanobis distance from the
        mean exceeds ``truncate`` (by more than 1e-12 relative: rounding) get ``p(x) = 0``
        exactly, the rest are renormalised.
        Default: no truncation (every cell keeps its density).

    Returns
    -------
    prior : ndarray of float64, shape ``shape``
        Non-negative, sums to 1.

    Notes
    -----
    The normalisation is done in log space: ``p(x) = exp(log f(x) - logsumexp(log f))`` with
    ``log f(x) = -d2(x) / 2`` (``d2`` the squared Mahalanobis distance). So a cell's weight is
    0 only where the normalised density itself is below the smallest float64 (about
    ``1e-323``, some 38 standard deviations out), never because an intermediate value
    underflowed. Without ``truncate`` the prior is positive wherever that is representable;
    with it, zero beyond the cut-off, as the paper's figures look ("the algorithm refines only
    regions for which p(x) > 0"). A zero weight does not make a cell unknown: it only says the
    agent does not care about it (:attr:`Problem.known` is separate).

    Examples
    --------
    >>> p = gaussian_prior((5,), [2.0], 1.0)
    >>> round(float(p.sum()), 12), int(p.argmax())
    (1.0, 2)
    >>> (gaussian_prior((5,), [2.0], 1.0, truncate=1.5) > 0).tolist()
    [False, True, True, True, False]
    """
    shape = tuple(int(s) for s in shape)
    log_density = gaussian_log_density(shape, (0,) * len(shape), shape, mean, cov, truncate=truncate).reshape(-1)
    from scipy.special import logsumexp

    # One exp of log-probabilities: nothing underflows before the normalisation.
    return np.exp(log_density - logsumexp(log_density)).reshape(shape)


def gaussian_log_density(shape, lower, upper, mean, cov, *, truncate: float | None = None) -> np.ndarray:
    """``log f(x) = -d2(x) / 2`` of :func:`gaussian_prior` over a box of cells, unnormalised.

    The terms :func:`gaussian_prior` normalises (``-inf`` beyond a truncation), for the
    cells ``lower <= index < upper`` of a grid of ``shape``: a map read box by box gets
    its prior, and the log normaliser ``logsumexp`` over every box, in one pass.

    Parameters
    ----------
    shape : tuple of int
    lower, upper : sequence of int, length d
    mean, cov, truncate
        As for :func:`gaussian_prior` (checked the same way).

    Returns
    -------
    ndarray of float64, shape ``upper - lower``

    Raises
    ------
    InputError
        As :func:`gaussian_prior`; for the whole grid, also when no cell lies within the
        truncation.

    Examples
    --------
    >>> whole = gaussian_log_density((5,), (0,), (5,), [2.0], 1.0)
    >>> whole.tolist(), gaussian_log_density((5,), (3,), (5,), [2.0], 1.0).tolist()
    ([-2.0, -0.5, -0.0, -0.5, -2.0], [-0.5, -2.0])
    """
    shape = tuple(int(s) for s in shape)
    whole = tuple(int(v) for v in lower) == (0,) * len(shape) and tuple(int(v) for v in upper) == shape
    check_grid_shape(shape, "gaussian prior")
    d = len(shape)
    mean = as_float_array(mean, "gaussian prior mean").reshape(-1)
    if mean.shape != (d,):
        raise InputError(f"gaussian prior mean: expected {d} values (one per axis), got {mean.size}")
    check_finite(mean, "gaussian prior mean")
    cov = as_float_array(cov, "gaussian prior covariance")
    check_finite(cov, "gaussian prior covariance")
    if cov.ndim == 0:
        cov = float(cov) * np.eye(d)
    if cov.shape != (d, d):
        raise InputError(f"gaussian prior covariance: expected shape ({d}, {d}), got {cov.shape}")
    if not np.allclose(cov, cov.T):
        raise InputError("gaussian prior covariance: the matrix is not symmetric")
    if truncate is not None:
        truncate = float(truncate)
        if not (np.isfinite(truncate) and truncate > 0):
            raise InputError(
                f"gaussian prior truncate: expected a finite number > 0 of standard deviations, got {truncate!r}"
            )
    try:
        chol = np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        raise InputError("gaussian prior covariance: the matrix is not positive definite") from None
    lower = tuple(int(v) for v in lower)
    upper = tuple(int(v) for v in upper)
    grids = np.meshgrid(*[np.arange(a, b, dtype=np.float64) for a, b in zip(lower, upper)], indexing="ij")
    offsets = np.stack([g - m for g, m in zip(grids, mean)], axis=-1)
    # Mahalanobis distance through the Cholesky factor: solve L z = (x - mean).
    from scipy.linalg import solve_triangular

    z = solve_triangular(chol, offsets.reshape(-1, d).T, lower=True)
    squared = np.einsum("ij,ij->j", z, z)
    log_density = -0.5 * squared
    if truncate is not None:
        # Within rounding of the cut-off counts as on it (kept): the distance through the
        # Cholesky solve is a few units in the last place off, and a cell exactly
        # ``truncate`` deviations out (such as (+-9, +-3) cells from the mean at covariance
        # 10 I and 3 deviations) must not fall either side by chance.
        inside = squared <= truncate * truncate * (1.0 + _CUT_OFF_RTOL)
        if whole and not inside.any():
            raise InputError(
                f"gaussian prior: no cell lies within {truncate:g} standard deviations of the mean "
                f"{tuple(float(v) for v in mean)}"
            )
        log_density = np.where(inside, log_density, -np.inf)
    return log_density.reshape(tuple(b - a for a, b in zip(lower, upper)))
