"""Hypothesis strategies for random maps: any shape in 1-3 D, homogeneous patches, zero priors."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

import ibtree

MAX_SIDES = {1: 16, 2: 8, 3: 4}


@st.composite
def grid_shapes(draw, ndims=(1, 2, 3)):
    ndim = draw(st.sampled_from(ndims))
    return tuple(draw(st.integers(1, MAX_SIDES[ndim])) for _ in range(ndim))


@st.composite
def occupancy_maps(draw, ndims=(1, 2, 3)):
    """Occupancy arrays mixing exact 0 / 1 / 0.5 cells (homogeneous blocks) with random ones."""
    shape = draw(grid_shapes(ndims))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    style = draw(st.sampled_from(["random", "levels", "binary", "constant"]))
    if style == "random":
        return rng.random(shape)
    if style == "levels":
        return rng.choice([0.0, 0.25, 0.5, 1.0], size=shape)
    if style == "binary":
        return (rng.random(shape) < 0.3).astype(float)
    return np.full(shape, draw(st.sampled_from([0.0, 0.3, 1.0])))


@st.composite
def priors_for(draw, shape):
    """None (uniform), or a random prior with some exact zeros (at least one positive cell)."""
    kind = draw(st.sampled_from(["uniform", "random", "zeros"]))
    if kind == "uniform":
        return None
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    prior = rng.random(shape)
    if kind == "zeros":
        prior[rng.random(shape) < 0.5] = 0.0
        prior.reshape(-1)[0] = 1.0
    return prior


@st.composite
def problems(draw, ndims=(1, 2, 3), classes=(2, 3)):
    """A Problem, from occupancy (K = 2) or from K-class conditionals."""
    n_classes = draw(st.sampled_from(classes))
    if n_classes == 2:
        occupancy = draw(occupancy_maps(ndims))
        prior = draw(priors_for(occupancy.shape))
        return ibtree.Problem.from_occupancy(occupancy, prior=prior)
    shape = draw(grid_shapes(ndims))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    if draw(st.booleans()):
        conditional = rng.dirichlet(np.ones(n_classes), size=shape)
    else:
        conditional = np.eye(n_classes)[rng.integers(0, n_classes, size=shape)]
    prior = draw(priors_for(shape))
    return ibtree.Problem.from_conditional(conditional, prior=prior)


betas = st.one_of(
    st.floats(min_value=0.05, max_value=1e6, allow_nan=False),
    st.just(float("inf")),
)
