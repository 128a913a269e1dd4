"""Hypothesis strategies for random maps: any shape in 1-3 D, homogeneous patches, zero priors."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st

import ibtree

MAX_SIDES = {1: 16, 2: 8, 3: 4}


def _uniform_integer(low, high):
    """An integer uniform in [low, high] from a drawn seed. Hypothesis's own integers favour
    the small end (with ``derandomize`` most sides came out 1 or 2, most maps a cell or two)."""
    return st.integers(0, 2**32 - 1).map(lambda seed: int(np.random.default_rng(seed).integers(low, high + 1)))


@st.composite
def grid_shapes(draw, ndims=(1, 2, 3)):
    ndim = draw(st.sampled_from(ndims))
    side = st.one_of(st.integers(1, MAX_SIDES[ndim]), _uniform_integer(2, MAX_SIDES[ndim]))
    return tuple(draw(side) for _ in range(ndim))


def _patches(rng, shape, values):
    """Values drawn on a coarse grid, each repeated over an aligned 2^s block (s = 1 or 2) and
    cropped to ``shape``: exactly homogeneous tree nodes above the cells, as in real maps."""
    block = 1 << int(rng.integers(1, 3))
    coarse = rng.choice(values, size=tuple(-(-n // block) for n in shape))
    for axis in range(len(shape)):
        coarse = np.repeat(coarse, block, axis=axis)
    return coarse[tuple(slice(0, n) for n in shape)]


@st.composite
def occupancy_maps(draw, ndims=(1, 2, 3)):
    """Occupancy arrays mixing exact 0 / 1 / 0.5 cells (homogeneous blocks) with random ones."""
    shape = draw(grid_shapes(ndims))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    style = draw(st.sampled_from(["random", "levels", "binary", "patches", "constant"]))
    if style == "random":
        return rng.random(shape)
    if style == "levels":
        return rng.choice([0.0, 0.25, 0.5, 1.0], size=shape)
    if style == "binary":
        return (rng.random(shape) < 0.3).astype(float)
    if style == "patches":
        return _patches(rng, shape, [0.0, 1 / 3, 0.5, 1.0])
    return np.full(shape, draw(st.sampled_from([0.0, 0.3, 1.0])))


@st.composite
def priors_for(draw, shape):
    """None (uniform), or a random prior with some exact zeros (at least one positive cell)."""
    kind = draw(st.sampled_from(["zeros", "uniform", "random"]))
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
    style = draw(st.sampled_from(["dirichlet", "one-hot", "patches"]))
    if style == "dirichlet":
        conditional = rng.dirichlet(np.ones(n_classes), size=shape)
    elif style == "one-hot":
        conditional = np.eye(n_classes)[rng.integers(0, n_classes, size=shape)]
    else:  # homogeneous one-hot blocks
        conditional = np.eye(n_classes)[_patches(rng, shape, np.arange(n_classes))]
    prior = draw(priors_for(shape))
    return ibtree.Problem.from_conditional(conditional, prior=prior)


#: Mostly log-uniform over [0.05, 1e6] from a drawn seed (the breakpoints of these small
#: maps lie mostly in 1 .. 1e3; plain ``st.floats`` crowds its examples at the bounds, where
#: every tree is the root or the full one), plus Hypothesis floats, fixed values and inf.
betas = st.one_of(
    st.integers(0, 2**32 - 1).map(lambda seed: 10.0 ** np.random.default_rng(seed).uniform(math.log10(0.05), 6.0)),
    st.integers(0, 2**32 - 1).map(lambda seed: 10.0 ** np.random.default_rng(seed).uniform(0.0, 3.0)),
    st.floats(min_value=0.05, max_value=1e6, allow_nan=False),
    st.sampled_from([0.05, 1.0, 10.0, 100.0, 1e6]),
    st.just(float("inf")),
)
