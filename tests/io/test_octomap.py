"""OctoMap ``.bt`` and ``.ot`` in: our parsers against pyoctomap and a hand decoder on every
shared and test file, depths, unknown voxels, corrupt streams, the cell budget
(``ibtree/io/octomap.py``)."""

from __future__ import annotations

import functools
import struct
from pathlib import Path

import numpy as np
import pytest

import ibtree
import ibtree.cli
from datafiles import REPO_DATA, SHARED_DATA
from handmade import one_line_error
from ibtree import InputError
from ibtree.io import read_map
from ibtree.io.octomap import (
    OCTOMAP_FULL_HEADER,
    TREE_DEPTH,
    parse_full_octree,
    parse_octree,
    read_octomap,
    read_octomap_header,
)

# The permissively licensed maps are in the repository (tests/data); the GPL ones only in the
# shared data folder, and their tests skip (naming that folder) when it is absent.
OCTOMAP = REPO_DATA / "octomap" / "geb079.bt"


# -- OctoMap -------------------------------------------------------------------------------
def decode_bt_by_hand(path: Path):
    """Decode a .bt following shared/data/README.md; returns (res, leaves) with leaves rows
    (key_x, key_y, key_z, edge_in_keys, occupied), keys from 0 at the tree's minimum corner."""
    data = path.read_bytes()
    end = data.index(b"\ndata\n") + len(b"\ndata\n")
    header = dict(line.split(" ", 1) for line in data[:end].decode().splitlines()[1:-1] if not line.startswith("#"))
    resolution, size = float(header["res"]), int(header["size"])
    body = memoryview(data)[end:]
    leaves, position, count = [], 0, 1
    stack = [(0, 0, 0, 1 << 16)]  # pre-order; children with children are read in index order
    while stack:
        x, y, z, edge = stack.pop()
        bits = body[position] | (body[position + 1] << 8)
        position += 2
        half = edge // 2
        inner = []
        for child in range(8):
            code = (bits >> (2 * child)) & 3
            corner = (x + (child & 1) * half, y + ((child >> 1) & 1) * half, z + ((child >> 2) & 1) * half)
            if code:
                count += 1
            if code == 1 or code == 2:
                leaves.append((*corner, half, code == 2))
            elif code == 3:
                inner.append((*corner, half))
        stack.extend(reversed(inner))
    assert count == size and position == len(body)
    return resolution, np.array(leaves, dtype=np.int64)


@pytest.fixture(scope="module")
def geb079_by_hand():
    resolution, leaves = decode_bt_by_hand(OCTOMAP)
    low = leaves[:, :3].min(axis=0)
    high = (leaves[:, :3] + leaves[:, 3:4]).max(axis=0)
    known = np.zeros(tuple(high - low), dtype=bool)
    occupied = np.zeros_like(known)
    for x, y, z, edge, occ in leaves:
        box = (
            slice(x - low[0], x - low[0] + edge),
            slice(y - low[1], y - low[1] + edge),
            slice(z - low[2], z - low[2] + edge),
        )
        known[box] = True
        occupied[box] = bool(occ)
    return resolution, leaves, low, known, occupied


def test_real_octomap_finest_grid_equals_the_file_decoded_by_hand(geb079_by_hand):
    resolution, leaves, low, known, occupied = geb079_by_hand
    assert (leaves[:, 4] == 1).sum() == 143_729 and (leaves[:, 4] == 0).sum() == 284_415  # README
    data = read_octomap(OCTOMAP)
    assert data.shape == known.shape
    np.testing.assert_array_equal(data.p_x, known.astype(float))
    np.testing.assert_array_equal(data.occupancy[known], occupied[known].astype(float))
    assert data.frame.resolution == resolution and not data.frame.image_rows
    # Keys count from the tree's minimum corner, -2**15 voxels from the origin.
    np.testing.assert_allclose(data.frame.origin, (low - 2**15) * resolution, atol=1e-9)
    np.testing.assert_allclose(data.frame.origin, (-8.0, -7.52, -0.32), atol=1e-9)  # README extent


def test_real_octomap_solves_at_its_finest_resolution(geb079_by_hand):
    # 487 x 187 x 39 voxels padded to 512**3: about 13 s and 3 GB here, the largest solve of
    # the suite. The measures come out as computed from the hand-decoded voxels: occupancy is
    # 0 or 1 on every known voxel, so I(X;Y) = H(Y) = h(occupied / known) and H(X) = log2(known).
    _resolution, _leaves, _low, known, occupied = geb079_by_hand
    tree = ibtree.q_tree_search(ibtree.Problem.from_map(read_octomap(OCTOMAP)), 100.0)
    fraction = occupied[known].mean()
    entropy_y = -(fraction * np.log2(fraction) + (1 - fraction) * np.log2(1 - fraction))
    assert tree.I_XY == pytest.approx(entropy_y, rel=1e-9)
    assert tree.H_X == pytest.approx(np.log2(known.sum()), rel=1e-12)
    assert 1 < tree.n_leaves < known.size and 0 < tree.I_TY <= tree.I_XY + 1e-12
    assert tree.p_t.sum() == pytest.approx(1.0, abs=1e-9)


def test_real_octomap_coarser_depth_aggregates_voxels(geb079_by_hand):
    resolution, _leaves, low, known, occupied = geb079_by_hand
    data = read_octomap(OCTOMAP, depth=15)
    # Cells of 2 x 2 x 2 voxels aligned to even keys: pad the fine grid to even key bounds.
    start = low % 2
    shape = tuple((start + np.array(known.shape) + 1) // 2 * 2)

    def blocks(array):
        padded = np.zeros(shape)
        padded[
            start[0] : start[0] + known.shape[0],
            start[1] : start[1] + known.shape[1],
            start[2] : start[2] + known.shape[2],
        ] = array
        return padded.reshape(shape[0] // 2, 2, shape[1] // 2, 2, shape[2] // 2, 2).sum(axis=(1, 3, 5)) / 8

    known_fraction, occupied_fraction = blocks(known), blocks(occupied)
    assert data.shape == known_fraction.shape
    np.testing.assert_allclose(data.p_x, known_fraction)
    seen = known_fraction > 0
    np.testing.assert_allclose(data.occupancy[seen], occupied_fraction[seen] / known_fraction[seen])
    assert data.frame.resolution == 2 * resolution
    np.testing.assert_allclose(data.frame.origin, ((low - start) - 2**15) * resolution, atol=1e-9)


def test_real_octomap_unknown_uncertain_fills_the_box(geb079_by_hand):
    _resolution, _leaves, _low, known, occupied = geb079_by_hand
    data = read_octomap(OCTOMAP, unknown="uncertain", depth=16)
    assert data.p_x is None
    np.testing.assert_array_equal(data.occupancy, np.where(known, occupied, 0.5))


def test_octomap_depth_is_checked():
    for depth in (0, 17):
        assert "depth" in one_line_error(OCTOMAP, depth=depth)


@pytest.mark.parametrize("cut", ["half", "header", "body_garbage", "empty", "wrong_id", "bad_res"])
def test_corrupt_octomap_is_a_one_line_error(tmp_path, cut, capfd):
    data = OCTOMAP.read_bytes()
    body = data.index(b"\ndata\n") + len(b"\ndata\n")
    content = {
        "half": data[: len(data) // 2],
        "header": data[:60],
        "body_garbage": data[:body] + bytes(range(256)) * 8,
        "empty": b"",
        "wrong_id": data.replace(b"id OcTree", b"id ColorOcTree", 1),
        "bad_res": data.replace(b"res 0.08", b"res zero", 1),
    }[cut]
    path = tmp_path / "corrupt.bt"
    path.write_bytes(content)
    one_line_error(path)
    out, err = capfd.readouterr()
    assert out == "" and err == ""  # the binding's own complaints do not leak


pyoctomap = pytest.importorskip("pyoctomap")


TEST_FILE = REPO_DATA / "octomap" / "geb079.bt"


SEED_FILE = REPO_DATA / "fuzz" / "seeds" / "octomap_bt" / "small.bt"


def _shared_files():
    """The shared .bt files that are not byte copies of the repository's (those are tested)."""
    folder = SHARED_DATA / "octomap"
    if not folder.is_dir():
        return []
    copies = {path.read_bytes() for path in (REPO_DATA / "octomap").glob("*.bt")}
    return [path for path in sorted(folder.glob("*.bt")) if path.read_bytes() not in copies]


@functools.lru_cache(maxsize=4)
def _reference_leaves(path):
    """Leaves as pyoctomap reads them: rows (x, y, z) of lower keys, depth, occupied."""
    tree = pyoctomap.OcTree(0.1)
    assert tree.readBinary(str(path))
    resolution = tree.getResolution()
    # The walk collects pyoctomap's own values only; the keys are worked out afterwards, at once.
    centres, depths, occupied = [], [], []
    for leaf in tree.begin_leafs():
        centres.append(leaf.getCoordinate())
        depths.append(leaf.getDepth())
        occupied.append(tree.isNodeOccupied(leaf.current_node))
    depth = np.array(depths, dtype=np.int64)
    edge = np.left_shift(1, TREE_DEPTH - depth)
    centre = np.array(centres, dtype=np.float64).reshape(-1, 3)
    lower = np.rint(centre / resolution - edge[:, None] / 2.0).astype(np.int64) + (1 << (TREE_DEPTH - 1))
    table = np.column_stack([lower, depth, np.array(occupied, dtype=np.int64)])
    return table[np.lexsort(table.T[::-1])], resolution, int(tree.size())


def _our_leaves(path):
    size, resolution, offset = read_octomap_header(path)
    leaves = parse_octree(path.read_bytes()[offset:], size)
    table = np.column_stack([leaves.lower, leaves.depth, leaves.occupied]).astype(np.int64)
    return table[np.lexsort(table.T[::-1])], resolution, size


def _dense_reference(path, depth, unknown):
    """The grid built from pyoctomap's leaves by adding each leaf to the cells of its box (no
    code shared with the reader)."""
    table, resolution, _ = _reference_leaves(path)
    cell = 1 << (TREE_DEPTH - depth)
    lower = table[:, :3] - (1 << (TREE_DEPTH - 1))
    edge = 1 << (TREE_DEPTH - table[:, 3])
    low = np.floor_divide(lower.min(axis=0), cell)
    high = -np.floor_divide(-(lower + edge[:, None]).max(axis=0), cell)
    shape = tuple(int(v) for v in high - low)
    known = np.zeros(shape)
    occupied = np.zeros(shape)
    # Each leaf adds its share of a cell to every cell its box covers: leaves of one edge length
    # at a time, every cell of their boxes listed (np.add.at sums repeated cells).
    for size in np.unique(edge).tolist():
        these = edge == size
        start = np.floor_divide(lower[these], cell) - low
        span = max(1, size // cell)
        offsets = np.stack(np.meshgrid(*[np.arange(span)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
        cells = (start[:, None, :] + offsets[None, :, :]).reshape(-1, 3)
        fraction = min(size, cell) ** 3 / cell**3
        occ = np.repeat(table[these, 4].astype(np.float64), len(offsets))
        np.add.at(known, tuple(cells.T), fraction)
        np.add.at(occupied, tuple(cells.T), fraction * occ)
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


def test_octomap_unknown_voxels_are_unknown_under_both_policies():
    path = REPO_DATA / "octomap" / "geb079.bt"
    ignore = read_map(path, depth=13)
    uncertain = read_map(path, depth=13, unknown="uncertain")
    np.testing.assert_array_equal(ignore.known, ignore.p_x > 0)  # known iff some voxel is known
    np.testing.assert_array_equal(uncertain.known, ignore.known)
    assert (~ignore.known).any() and ignore.known.any()
    tree = ibtree.q_tree_search(ibtree.Problem.from_map(uncertain), 100.0)
    np.testing.assert_array_equal(tree.known, ignore.known)
    cells = tree.cell_display_values()
    np.testing.assert_array_equal(np.isnan(cells[..., 0]), ~ignore.known)


@pytest.mark.parametrize("res", ["1e308", "inf", "nan", "0", "-0.1"])
def test_a_resolution_whose_tree_extent_is_not_a_finite_length_is_refused(tmp_path, res):
    # The tree spans 2**16 voxels a side; res 1e308 made the origin overflow to inf.
    path = tmp_path / "m.bt"
    tree = bytes([0b10, 0])  # the root's child 0 is an occupied leaf: one cell at depth 1
    path.write_bytes(b"# Octomap OcTree binary file\nid OcTree\nsize 2\nres " + res.encode() + b"\ndata\n" + tree)
    with pytest.raises(InputError, match="OctoMap header has size 2 and res"):
        read_map(path, depth=1)
    path.write_bytes(path.read_bytes().replace(b"res " + res.encode(), b"res 1e290"))
    assert read_map(path, depth=1).frame.resolution == 1e290 * 2**15


# -- full OcTrees (.ot) ------------------------------------------------------------------------
OT_FILE = REPO_DATA / "octomap" / "small.ot"  # SEED_FILE's tree written by pyoctomap as .ot


@functools.lru_cache(maxsize=2)
def _reference_full_leaves(path):
    """Leaves as pyoctomap reads an .ot: rows (x, y, z, depth) of lower keys, and occupancy."""
    tree = pyoctomap.OcTree(0.1).read(str(path))
    assert tree is not None
    resolution = tree.getResolution()
    rows, values = [], []
    for leaf in tree.begin_leafs():
        edge = 1 << (TREE_DEPTH - leaf.getDepth())
        centre = np.asarray(leaf.getCoordinate(), dtype=np.float64)
        rows.append((*(np.rint(centre / resolution - edge / 2.0).astype(np.int64) + (1 << 15)), leaf.getDepth()))
        values.append(leaf.current_node.getOccupancy())
    table, values = np.array(rows, dtype=np.int64), np.array(values)
    order = np.lexsort(table.T[::-1])
    return table[order], values[order], resolution, int(tree.size())


def _our_full_leaves(path):
    size, resolution, offset = read_octomap_header(path, OCTOMAP_FULL_HEADER)
    leaves = parse_full_octree(path.read_bytes()[offset:], size)
    table = np.column_stack([leaves.lower, leaves.depth]).astype(np.int64)
    order = np.lexsort(table.T[::-1])
    return table[order], leaves.probability[order], resolution, size


def test_ot_leaves_and_probabilities_equal_pyoctomap():
    ours, values, resolution, size = _our_full_leaves(OT_FILE)
    reference, reference_values, reference_resolution, reference_size = _reference_full_leaves(OT_FILE)
    assert (size, resolution) == (reference_size, reference_resolution)
    np.testing.assert_array_equal(ours, reference)
    np.testing.assert_allclose(values, reference_values, rtol=1e-6)  # OctoMap computes in float32
    assert np.unique(np.round(values, 4)).size > 50  # many values, not just the clamping bounds


@pytest.mark.parametrize("depth", [16, 14])
def test_ot_is_the_bt_tree_with_its_probabilities(depth):
    full, binary = read_map(OT_FILE, depth=depth), read_map(SEED_FILE, depth=depth)
    assert full.shape == binary.shape and full.frame.origin == binary.frame.origin
    np.testing.assert_array_equal(full.known, binary.known)
    np.testing.assert_array_equal(full.p_x, binary.p_x)
    assert full.meta["values"] == "probability" and binary.meta["values"] == "maximum likelihood"
    # Each leaf keeps its side of 0.5, so every voxel's occupancy does (OctoMap: l >= 0 occupied).
    if depth == 16:
        np.testing.assert_array_equal((full.occupancy >= 0.5)[full.known], (binary.occupancy == 1)[binary.known])
    # The dense grid is pyoctomap's leaves, each adding its known volume times its occupancy.
    table, values, _, _ = _reference_full_leaves(OT_FILE)
    cell = 1 << (TREE_DEPTH - depth)
    low = np.floor_divide(table[:, :3].min(axis=0) - (1 << 15), cell)
    known, occupied = np.zeros(full.shape), np.zeros(full.shape)
    for (x, y, z, level), value in zip(table.tolist(), values.tolist()):
        edge = 1 << (TREE_DEPTH - level)
        start = [(k - (1 << 15)) // cell - o for k, o in zip((x, y, z), low.tolist())]
        span = max(1, edge // cell)
        box = tuple(slice(s, s + span) for s in start)
        share = min(edge, cell) ** 3 / cell**3
        known[box] += share
        occupied[box] += share * value
    expected = np.divide(occupied, known, out=np.zeros(full.shape), where=known > 0)
    np.testing.assert_allclose(full.occupancy, expected, rtol=1e-6, atol=1e-12)


def test_geb079_written_as_ot_by_pyoctomap_reads_as_the_bt(tmp_path):
    tree = pyoctomap.OcTree(0.1)
    assert tree.readBinary(str(TEST_FILE))
    path = tmp_path / "geb079.ot"
    assert tree.write(str(path))
    full, binary = read_map(path), read_map(TEST_FILE)
    np.testing.assert_array_equal(full.known, binary.known)
    np.testing.assert_array_equal(full.occupancy >= 0.5, binary.occupancy == 1)


def _ot(nodes: bytes, size: int, tree_id: str = "OcTree") -> bytes:
    return f"# Octomap OcTree file\nid {tree_id}\nsize {size}\nres 0.1\ndata\n".encode() + nodes


def _node(logodds: float, children: int) -> bytes:
    return struct.pack("<fB", logodds, children)


@pytest.mark.parametrize(
    "content, words",
    [
        (_ot(_node(0.0, 1), 1), "the 1 nodes end inside the tree"),  # a child announced, not written
        (_ot(_node(0.0, 1) + _node(1.0, 0) + b"\0", 2), "bytes of data for 2 nodes"),
        (_ot(_node(0.0, 0) + _node(1.0, 0), 2), "ends after 1 of the header's 2 nodes"),
        (_ot(_node(0.0, 3) + _node(1.0, 0), 2), "truncated"),
        (_ot(_node(0.0, 1) + _node(float("nan"), 0), 2), "log-odds NaN"),
        (_ot(b"".join(_node(0.0, 1) for _ in range(17)) + _node(1.0, 0), 18), "deeper"),
        (_ot(_node(0.0, 0), 1, "ColorOcTree"), "tree type 'ColorOcTree'"),
        (b"# Octomap OcTree binary file\nid OcTree\nsize 1\nres 0.1\ndata\n" + _node(0.0, 0), "not an OctoMap file"),
    ],
)
def test_corrupt_ot_files_are_refused_in_one_line(tmp_path, content, words):
    path = tmp_path / "bad.ot"
    path.write_bytes(content)
    with pytest.raises(InputError, match=words):
        read_map(path, depth=4)
