"""Fixtures shared by the report tests."""

import math

import numpy as np
import pytest

import ibtree
from ibtree.report.sweep import sweep_betas


@pytest.fixture(scope="module")
def small_sweep():
    """Both algorithms swept over 20 betas (and inf) on a 24 x 20 random map."""
    rng = np.random.default_rng(3)
    occupancy = np.clip(rng.random((24, 20)) ** 3 * 1.2, 0, 1)
    return sweep_betas(ibtree.Problem.from_occupancy(occupancy), ibtree.log_beta_grid(1, 1e4, 20, include=[math.inf]))
