"""Fixtures shared by the scale tests."""

import numpy as np
import pytest

import ibtree
from handmade import sharp_synthetic_map


@pytest.fixture(scope="module")
def small_zarr_map(tmp_path_factory):
    """A 300 x 257 zarr map (uint8) with a prior, and its in-memory levels."""
    path = tmp_path_factory.mktemp("dask") / "map.zarr"
    shape = (300, 257)
    occupancy = sharp_synthetic_map(shape, seed=21)
    prior = np.random.default_rng(4).random(shape)
    values = np.rint(occupancy * 255).astype(np.uint8)
    zarr = pytest.importorskip("zarr")
    group = zarr.open_group(str(path), mode="w")
    group.create_array("occupancy", shape=shape, chunks=(64, 64), dtype="uint8")[...] = values
    group.create_array("prior", shape=shape, chunks=(100, 100), dtype="float32")[...] = prior
    levels = ibtree.compute_levels(ibtree.Problem.from_occupancy(values / 255.0, prior=prior.astype(np.float32)))
    return path, levels
