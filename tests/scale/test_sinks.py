"""Where a chunked solve's leaves go (``ibtree/scale/sinks.py``): the preview's pixels are the in-
memory rendering at their sample cell; the zarr leaf table, written in whole chunks, holds every
row in order."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ibtree
from handmade import sharp_synthetic_map
from ibtree.io.rasters import ArraySource
from ibtree.scale.solve import solve_chunked

zarr = pytest.importorskip("zarr")


@pytest.mark.parametrize("shape, max_side", [((100, 140), 32), ((100, 140), 140), ((37, 50, 9), 16)])
def test_preview_pixels_are_the_in_memory_rendering_at_their_sample_cell(shape, max_side):
    from ibtree.export.image import UNKNOWN_RGB
    from ibtree.scale.sinks import LeafCollector, PreviewImage

    rng = np.random.default_rng(5)
    occupancy = sharp_synthetic_map(shape, seed=2)
    prior = np.ones(shape)
    prior[:32, :32] = 0.0  # a whole node without mass, but known: its cells' mean
    known = rng.random(shape) > 0.05
    known[40:60, 30:45] = False  # and unknown space
    preview = PreviewImage(max_side)
    solve_chunked(ArraySource(occupancy, prior, known), 500.0, chunk_side=16, sink=[preview, LeafCollector()])
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy, prior=prior * known, known=known), 500.0)
    middle = {} if len(shape) == 2 else {"slice_index": shape[2] // 2}
    full = ibtree.render_image(tree, borders=False, **middle)
    encoder = tree.encoder if len(shape) == 2 else tree.encoder[:, :, shape[2] // 2]
    known_plane = known if len(shape) == 2 else known[:, :, shape[2] // 2]
    factor = 1
    while max(math.ceil(s / factor) for s in shape[:2]) > max_side:
        factor *= 2
    indices, palette = preview.image()
    picture = palette[indices]
    assert picture.shape[:2] == tuple(math.ceil(s / factor) for s in shape[:2])
    rows = np.minimum(np.arange(picture.shape[0]) * factor + factor // 2, shape[0] - 1)
    columns = np.minimum(np.arange(picture.shape[1]) * factor + factor // 2, shape[1] - 1)
    expected = full[np.ix_(rows, columns)]
    # A colour step may differ by one where 252 p(y=1|t) lies within rounding of a half (the
    # two solves' display values agree to about 1e-16, not bit for bit).
    scaled = np.nan_to_num(tree.p_y_given_t_display[encoder[np.ix_(rows, columns)], 1]) * 252
    tie = np.abs(scaled - np.floor(scaled) - 0.5) < 1e-9
    same = (picture == expected).all(axis=-1)
    assert (same | tie).all()
    # Unknown sample cells are drawn in the unknown colour, known ones never are.
    sample_known = known_plane[np.ix_(rows, columns)]
    is_unknown = (picture == UNKNOWN_RGB[0]).all(axis=-1)
    np.testing.assert_array_equal(is_unknown, ~sample_known)
    assert is_unknown.any() and sample_known.any()
    # The massless known block shows colours (its cells' mean), not the unknown colour.
    block = (rows[:, None] < 32) & (columns[None, :] < 32) & sample_known
    assert block.any() and not is_unknown[block].any()
    assert len(np.unique(encoder)) > 20


def test_zarr_leaf_table_written_in_whole_chunks_holds_every_row_in_order(tmp_path, monkeypatch):
    # Writes of any size are buffered into whole zarr chunks (7 rows here), the rest at close.
    from ibtree.scale.sinks import ZarrLeafWriter

    monkeypatch.setattr(ZarrLeafWriter, "ROWS_PER_CHUNK", 7)
    rng = np.random.default_rng(8)
    sizes = [3, 0, 9, 7, 1, 15, 2]
    parts = []
    for k, n in enumerate(sizes):
        p_y = rng.random((n, 2))
        # Some blocks give their display values as p(y|t) itself (stored once compressed).
        display = p_y if k in (0, 1, 2, 5) else rng.random((n, 2))
        parts.append((rng.integers(0, 99, (n, 3)), rng.random(n), p_y, display, rng.integers(0, 5, n)))
    writer = ZarrLeafWriter(tmp_path / "leaves.zarr")
    writer.open(sum(sizes), 2, 2, {"format": "test"})
    for part in parts:
        writer.write(*part)
        assert writer._written % 7 == 0  # only whole chunks so far
    writer.close()
    group = zarr.open_group(str(tmp_path / "leaves.zarr"), mode="r")
    names = ("leaves", "p_t", "p_y_given_t", "p_y_given_t_display", "known_cells")
    for column, name in enumerate(names):
        expected = np.concatenate([part[column] for part in parts])
        np.testing.assert_array_equal(group[name][...], expected)
        assert group[name].chunks[0] == 7
    assert group.attrs["ibtree"] == {"format": "test"}
