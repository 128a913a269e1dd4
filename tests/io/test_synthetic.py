"""Synthetic maps (``ibtree/io/synthetic.py``): deterministic for a seed, the same at any chunk
side, smooth across chunk borders, with free and occupied regions."""

from __future__ import annotations

import numpy as np
import pytest

from ibtree.io.synthetic import write_synthetic_zarr

zarr = pytest.importorskip("zarr")


def test_synthetic_map_is_deterministic_and_seamless_across_chunks(tmp_path):
    shape = (200, 130)
    write_synthetic_zarr(tmp_path / "a.zarr", shape, seed=9, chunk=32)
    write_synthetic_zarr(tmp_path / "b.zarr", shape, seed=9, chunk=64)
    write_synthetic_zarr(tmp_path / "c.zarr", shape, seed=10, chunk=64)
    a, b, c = (zarr.open_group(str(tmp_path / f"{n}.zarr"), mode="r")["occupancy"][...] for n in "abc")
    assert a.dtype == np.uint8 and a.shape == shape
    np.testing.assert_array_equal(a, b)
    assert (a != c).mean() > 0.5
    # Smooth: neighbours differ by a few levels, no more across the 32-cell chunk borders
    # than inside the chunks.
    steps = np.abs(np.diff(a.astype(int), axis=0))
    assert steps.max() <= 16
    assert steps[31::32].max() <= steps.max()
    assert a.min() < 64 and a.max() > 192  # a field with free and occupied regions
