"""The problem: a validated joint distribution p(x, y) on a padded grid.

The grid world of the paper (section 2) has cells ``x`` on a 1-, 2- or 3-D grid of any
shape. The tree ``T_W`` needs every side to be the same power of two ``n = 2**depth``; the
grid is therefore padded with cells of prior mass ``p(x) = 0``, which contribute exactly
nothing to any information measure (Proposition limitDeltaL of the paper). The original
shape is kept so that results can be cropped back to it.
"""

from __future__ import annotations

from dataclasses import dataclass
import numpy as np

from .errors import InputError

__all__ = ["Problem", "gaussian_prior", "uniform_prior"]

#: Largest number of grid dimensions (an octree).
MAX_DIMENSIONS = 3
#: Rows of p(y|x) must sum to 1 within this absolute tolerance.
ROW_SUM_ATOL = 1e-6


def _as_float_array(values, name: str) -> np.ndarray:
    """Convert to a float64 array or raise :class:`InputError` naming ``name``."""
    array = np.asarray(values)
    if array.dtype == object or not (
        np.issubdtype(array.dtype, np.number) or array.dtype == bool
    ):
        raise InputError(f"{name}: expected a numeric array, got dtype {array.dtype}")
    if np.issubdtype(array.dtype, np.complexfloating):
        raise InputError(f"{name}: complex values are not probabilities")
    return np.asarray(array, dtype=np.float64)


def _check_grid_shape(shape: tuple[int, ...], name: str) -> None:
    if len(shape) == 0:
        raise InputError(f"{name}: a grid needs 1 to 3 dimensions, got a scalar (0 dimensions)")
    if len(shape) > MAX_DIMENSIONS:
        raise InputError(f"{name}: a grid needs 1 to 3 dimensions, got {len(shape)}")
    if min(shape) == 0:
        raise InputError(f"{name}: the grid is empty (shape {shape})")


def _check_finite(array: np.ndarray, name: str) -> None:
    if not np.isfinite(array).all():
        bad = np.argwhere(~np.isfinite(array))[0]
        raise InputError(f"{name}: NaN or infinite value at index {tuple(int(i) for i in bad)}")


def _check_probabilities(array: np.ndarray, name: str) -> None:
    """Raise :class:`InputError` naming the first entry outside [0, 1] (the array is finite)."""
    if array.min() < 0 or array.max() > 1:
        bad = np.argwhere((array < 0) | (array > 1))[0]
        raise InputError(
            f"{name}: probability {array[tuple(bad)]!r} outside [0, 1] at index "
            f"{tuple(int(i) for i in bad)}"
        )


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
    _check_grid_shape(shape, "prior")
    return np.full(shape, 1.0 / np.prod(shape, dtype=np.float64))


def gaussian_prior(shape, mean, cov) -> np.ndarray:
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

    Returns
    -------
    prior : ndarray of float64, shape ``shape``
        Non-negative, sums to 1. Cells far from the mean may underflow to exactly 0.

    Examples
    --------
    >>> p = gaussian_prior((5,), [2.0], 1.0)
    >>> round(float(p.sum()), 12), int(p.argmax())
    (1.0, 2)
    """
    shape = tuple(int(s) for s in shape)
    _check_grid_shape(shape, "gaussian prior")
    d = len(shape)
    mean = _as_float_array(mean, "gaussian prior mean").reshape(-1)
    if mean.shape != (d,):
        raise InputError(f"gaussian prior mean: expected {d} values (one per axis), got {mean.size}")
    _check_finite(mean, "gaussian prior mean")
    cov = _as_float_array(cov, "gaussian prior covariance")
    _check_finite(cov, "gaussian prior covariance")
    if cov.ndim == 0:
        cov = float(cov) * np.eye(d)
    if cov.shape != (d, d):
        raise InputError(f"gaussian prior covariance: expected shape ({d}, {d}), got {cov.shape}")
    if not np.allclose(cov, cov.T):
        raise InputError("gaussian prior covariance: the matrix is not symmetric")
    try:
        chol = np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        raise InputError("gaussian prior covariance: the matrix is not positive definite") from None
    grids = np.meshgrid(*[np.arange(s, dtype=np.float64) for s in shape], indexing="ij")
    offsets = np.stack([g - m for g, m in zip(grids, mean)], axis=-1)
    # Mahalanobis distance through the Cholesky factor: solve L z = (x - mean).
    from scipy.linalg import solve_triangular

    z = solve_triangular(chol, offsets.reshape(-1, d).T, lower=True)
    log_density = -0.5 * np.einsum("ij,ij->j", z, z)
    # Normalising by the largest value first keeps the peak at exp(0) = 1 (no underflow of
    # the whole grid for a mean far outside it); the constant factor cancels anyway.
    density = np.exp(log_density - log_density.max()).reshape(shape)
    return density / density.sum()


@dataclass(frozen=True, eq=False)
class Problem:
    """A validated joint distribution p(x, y) on a grid padded to a power of two.

    Build it with :meth:`from_occupancy` or :meth:`from_conditional`; the constructor is not
    meant to be called directly.

    Attributes
    ----------
    shape : tuple of int
        The original grid shape (1 to 3 dimensions), before padding.
    depth : int
        Depth of the complete tree ``T_W``: the padded grid has side ``2**depth`` on every
        axis, level 0 is the root and level ``depth`` the cells.
    joint_by_class : ndarray of float64, shape (K, n, ..., n)
        ``p(x, y)`` stored class-major (each class's plane contiguous, which the level pass
        reads fastest). Read-only. Padding cells have mass 0.
    """

    shape: tuple[int, ...]
    depth: int
    joint_by_class: np.ndarray

    # -- construction -------------------------------------------------------------------
    @classmethod
    def from_occupancy(cls, occupancy, prior=None) -> "Problem":
        """Build a problem from occupancy probabilities p(y=1 | x) (K = 2).

        Parameters
        ----------
        occupancy : array_like, shape (M,), (M, N) or (M, N, P)
            Probability that each cell is occupied, in [0, 1].
        prior : array_like, same shape as ``occupancy``, optional
            Non-negative weights p(x) (normalised here); uniform when omitted. Zeros are
            allowed anywhere (cells the agent does not care about, or unknown space).

        Returns
        -------
        Problem

        Examples
        --------
        >>> problem = Problem.from_occupancy([[0.0, 1.0], [0.5, 0.5]])
        >>> problem.shape, problem.depth, problem.n_classes
        ((2, 2), 1, 2)
        >>> problem.joint[0, 1]
        array([0.  , 0.25])
        """
        occupancy = _as_float_array(occupancy, "occupancy")
        _check_grid_shape(occupancy.shape, "occupancy")
        _check_finite(occupancy, "occupancy")
        _check_probabilities(occupancy, "occupancy")
        weight = cls._weights(prior, occupancy.shape)
        joint = cls._padded_empty(occupancy.shape, 2)
        view = tuple(slice(0, s) for s in occupancy.shape)
        np.multiply(occupancy, weight, out=joint[1][view])
        np.subtract(weight, joint[1][view], out=joint[0][view])
        return cls._finish(occupancy.shape, joint)

    @classmethod
    def from_conditional(cls, p_y_given_x, prior=None) -> "Problem":
        """Build a problem from class distributions p(y | x), K >= 2 classes.

        Parameters
        ----------
        p_y_given_x : array_like, shape (*grid, K)
            For each cell a distribution over K >= 2 outcomes (non-negative, rows sum to 1
            within 1e-6; they are renormalised exactly). ``grid`` has 1 to 3 dimensions.
        prior : array_like, shape ``grid``, optional
            Non-negative weights p(x); uniform when omitted.

        Returns
        -------
        Problem

        Examples
        --------
        >>> problem = Problem.from_conditional([[1.0, 0.0, 0.0], [0.0, 0.5, 0.5]])
        >>> problem.shape, problem.depth, problem.n_classes
        ((2,), 1, 3)
        """
        conditional = _as_float_array(p_y_given_x, "p(y|x)")
        if conditional.ndim < 2:
            raise InputError(
                f"p(y|x): expected shape (*grid, K) with 1 to 3 grid dimensions, got shape "
                f"{conditional.shape}"
            )
        grid_shape = conditional.shape[:-1]
        n_classes = conditional.shape[-1]
        _check_grid_shape(grid_shape, "p(y|x)")
        if n_classes < 2:
            raise InputError(f"p(y|x): need K >= 2 outcomes on the last axis, got K = {n_classes}")
        _check_finite(conditional, "p(y|x)")
        _check_probabilities(conditional, "p(y|x)")
        row_sums = conditional.sum(axis=-1)
        off = np.abs(row_sums - 1.0) > ROW_SUM_ATOL
        if off.any():
            bad = tuple(int(i) for i in np.argwhere(off)[0])
            raise InputError(
                f"p(y|x): the distribution at cell {bad} sums to {row_sums[bad]:.9g}, not 1"
            )
        weight = cls._weights(prior, grid_shape)
        joint = cls._padded_empty(grid_shape, n_classes)
        view = tuple(slice(0, s) for s in grid_shape)
        scale = weight / row_sums
        for y in range(n_classes):
            np.multiply(conditional[..., y], scale, out=joint[y][view])
        return cls._finish(grid_shape, joint)

    @staticmethod
    def _weights(prior, shape: tuple[int, ...]) -> float | np.ndarray:
        """p(x): the normalised prior, or the uniform ``1 / cells`` as a scalar when omitted.

        Raises :class:`InputError` for an invalid prior.
        """
        if prior is None:
            return 1.0 / np.prod(shape, dtype=np.float64)
        prior = _as_float_array(prior, "prior")
        if prior.shape != tuple(shape):
            raise InputError(f"prior: shape {prior.shape} does not match the grid shape {tuple(shape)}")
        _check_finite(prior, "prior")
        if prior.min() < 0:
            bad = tuple(int(i) for i in np.argwhere(prior < 0)[0])
            raise InputError(f"prior: negative weight {prior[bad]!r} at index {bad}")
        total = prior.sum()
        if not total > 0:
            raise InputError("prior: all weights are zero; p(x) needs some positive mass")
        return prior / total

    @staticmethod
    def _padded_empty(shape: tuple[int, ...], n_classes: int) -> np.ndarray:
        depth = _depth_for(shape)
        side = 1 << depth
        return np.zeros((n_classes,) + (side,) * len(shape), dtype=np.float64)

    @classmethod
    def _finish(cls, shape: tuple[int, ...], joint: np.ndarray) -> "Problem":
        joint.flags.writeable = False
        return cls(shape=tuple(int(s) for s in shape), depth=_depth_for(shape), joint_by_class=joint)

    # -- views ----------------------------------------------------------------------------
    @property
    def ndim(self) -> int:
        """Number of grid dimensions d (1, 2 or 3); each node has 2**d children."""
        return len(self.shape)

    @property
    def n_classes(self) -> int:
        """Number K of outcomes of the relevant variable Y."""
        return self.joint_by_class.shape[0]

    @property
    def side(self) -> int:
        """Side ``2**depth`` of the padded grid."""
        return 1 << self.depth

    @property
    def padded_shape(self) -> tuple[int, ...]:
        """Shape of the padded grid, ``(side,) * ndim``."""
        return (self.side,) * self.ndim

    @property
    def joint(self) -> np.ndarray:
        """p(x, y) on the padded grid, shape ``(*padded_shape, K)`` (a read-only view)."""
        return np.moveaxis(self.joint_by_class, 0, -1)

    @property
    def p_x(self) -> np.ndarray:
        """The prior p(x) on the padded grid, shape ``padded_shape``."""
        return self.joint_by_class.sum(axis=0)

    @property
    def n_cells(self) -> int:
        """Number of cells of the original (unpadded) grid."""
        return int(np.prod(self.shape))


def _depth_for(shape: tuple[int, ...]) -> int:
    """Smallest depth l with 2**l >= every side."""
    return int(max(int(s) - 1 for s in shape)).bit_length()
