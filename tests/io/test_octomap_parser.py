"""ibtree's own OctoMap ``.bt`` parser against pyoctomap (OctoMap's C++ reader), the
independent reference: the same leaves, hence the same densified grid and known mask."""

from __future__ import annotations

import numpy as np
import pytest

import ibtree
from datafiles import REPO_DATA, SHARED_DATA
from ibtree import InputError
from ibtree.io.octomap import TREE_DEPTH, parse_octree, read_octomap, read_octomap_header

pyoctomap = pytest.importorskip("pyoctomap")

TEST_FILE = REPO_DATA / "octomap" / "geb079.bt"
SEED_FILE = REPO_DATA / "fuzz" / "seeds" / "octomap_bt" / "small.bt"


def _shared_files():
    folder = SHARED_DATA / "octomap"
    return sorted(folder.glob("*.bt")) if folder.is_dir() else []


def _reference_leaves(path):
    """Leaves as pyoctomap reads them: rows (x, y, z) of lower keys, depth, occupied."""
    tree = pyoctomap.OcTree(0.1)
    assert tree.readBinary(str(path))
    resolution = tree.getResolution()
    rows = []
    for leaf in tree.begin_leafs():
        depth = leaf.getDepth()
        edge = 1 << (TREE_DEPTH - depth)
        centre = np.asarray(leaf.getCoordinate(), dtype=np.float64)
        lower = np.rint(centre / resolution - edge / 2.0).astype(np.int64) + (1 << (TREE_DEPTH - 1))
        rows.append((*lower, depth, int(tree.isNodeOccupied(leaf.current_node))))
    table = np.array(rows, dtype=np.int64).reshape(-1, 5)
    return table[np.lexsort(table.T[::-1])], resolution, int(tree.size())


def _our_leaves(path):
    size, resolution, offset = read_octomap_header(path)
    leaves = parse_octree(path.read_bytes()[offset:], size)
    table = np.column_stack([leaves.lower, leaves.depth, leaves.occupied]).astype(np.int64)
    return table[np.lexsort(table.T[::-1])], resolution, size


def _dense_reference(path, depth, unknown):
    """The grid built from pyoctomap's leaves by a plain loop over cells (no shared code)."""
    table, resolution, _ = _reference_leaves(path)
    cell = 1 << (TREE_DEPTH - depth)
    lower = table[:, :3] - (1 << (TREE_DEPTH - 1))
    edge = 1 << (TREE_DEPTH - table[:, 3])
    low = np.floor_divide(lower.min(axis=0), cell)
    high = -np.floor_divide(-(lower + edge[:, None]).max(axis=0), cell)
    shape = tuple(int(v) for v in high - low)
    known = np.zeros(shape)
    occupied = np.zeros(shape)
    for (x, y, z), size, occ in zip(lower, edge, table[:, 4]):
        start = np.floor_divide([x, y, z], cell) - low
        stop = np.floor_divide(np.array([x, y, z]) + size - 1, cell) - low + 1
        fraction = min(size, cell) ** 3 / cell**3
        box = tuple(slice(a, b) for a, b in zip(start, stop))
        known[box] += fraction
        occupied[box] += fraction * occ
    if unknown == "uncertain":
        occupancy = occupied + 0.5 * (1 - known)
    else:
        occupancy = np.divide(occupied, known, out=np.zeros(shape), where=known > 0)
    return occupancy, known, low * cell * resolution


FILES = [TEST_FILE, SEED_FILE]


@pytest.mark.parametrize("path", FILES + _shared_files(), ids=lambda p: f"{p.parent.name}/{p.name}")
def test_leaves_equal_pyoctomap(path):
    ours, resolution, size = _our_leaves(path)
    reference, reference_resolution, reference_size = _reference_leaves(path)
    assert size == reference_size and resolution == reference_resolution
    np.testing.assert_array_equal(ours, reference)


@pytest.mark.parametrize("depth", [16, 15, 13, 9, 1])
@pytest.mark.parametrize("unknown", ["ignore", "uncertain"])
def test_dense_grid_equals_pyoctomap_leaves_densified_by_a_loop(depth, unknown):
    path = SEED_FILE
    data = read_octomap(path, depth=depth, unknown=unknown)
    occupancy, known, origin = _dense_reference(path, depth, unknown)
    assert data.shape == occupancy.shape
    np.testing.assert_allclose(data.occupancy, occupancy, atol=1e-12)
    np.testing.assert_array_equal(data.known if data.known is not None else np.ones(data.shape, bool), known > 0)
    if unknown == "ignore":
        weights = data.p_x if data.p_x is not None else np.ones(data.shape)
        np.testing.assert_allclose(weights, known, atol=1e-12)
    np.testing.assert_allclose(data.frame.origin, origin, atol=1e-9)


def test_geb079_dense_grid_and_mask_equal_pyoctomap():
    data = read_octomap(TEST_FILE)
    occupancy, known, origin = _dense_reference(TEST_FILE, 16, "ignore")
    np.testing.assert_array_equal(data.occupancy, occupancy)
    np.testing.assert_array_equal(data.known, known > 0)
    np.testing.assert_allclose(data.frame.origin, origin, atol=1e-9)


def _bt(records: bytes, size: int, res: float = 0.1) -> bytes:
    header = f"# Octomap OcTree binary file\n# comment\nid OcTree\nsize {size}\nres {res}\ndata\n"
    return header.encode() + records


def test_a_hand_made_tree():
    # Root: child 0 an occupied leaf (bits 10), child 7 inner (11); that node: child 1 free (01).
    records = bytes([0b10, 0b11000000, 0b0100, 0])
    leaves = parse_octree(records, 4)
    assert leaves.lower.tolist() == [[0, 0, 0], [3 * 2**14, 2**15, 2**15]]
    assert leaves.depth.tolist() == [1, 2] and leaves.occupied.tolist() == [True, False]


@pytest.mark.parametrize(
    "records, size, words",
    [
        (bytes([0b11, 0]), 2, "truncated"),  # an inner child whose record is missing
        (bytes([0b10, 0, 0]), 2, "after the tree"),  # a trailing byte
        (bytes([0b10, 0]), 3, "says 3 nodes"),
        (bytes([0b11, 0, 0, 0]), 2, "no children"),
        (bytes([0b11, 0]) * 16 + bytes([0b10, 0]), 18, "deeper"),  # a chain of 17 levels
    ],
)
def test_corrupt_node_streams_are_refused(records, size, words):
    with pytest.raises(ValueError, match=words):
        parse_octree(records, size)


def test_the_same_files_are_refused_through_read_map(tmp_path):
    path = tmp_path / "chain.bt"
    path.write_bytes(_bt(bytes([0b11, 0]) * 16 + bytes([0b10, 0]), 18))
    with pytest.raises(InputError, match="corrupt OctoMap file.*deeper"):
        ibtree.io.read_map(path)


def test_the_cell_budget_applies_to_the_densified_grid(tmp_path):
    # Two occupied leaves at opposite corners of the root: a 2**16 cube at the finest depth.
    path = tmp_path / "corners.bt"
    path.write_bytes(_bt(bytes([0b10, 0b10000000]), 3))
    with pytest.raises(InputError, match="cell budget"):
        ibtree.io.read_map(path)
    data = ibtree.io.read_map(path, depth=2)
    assert data.shape == (4, 4, 4)
    assert ibtree.io.read_map(path, depth=6, max_cells=64**3).shape == (64, 64, 64)
    with pytest.raises(InputError, match="cell budget of 1000"):
        ibtree.io.read_map(path, depth=6, max_cells=1000)
