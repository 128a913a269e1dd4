"""The compiled update kernels: a map large enough for a live tree to compile them, checked
update by update against fresh Q-tree searches (the small maps of the other live tests run
the same kernels as plain Python)."""

from __future__ import annotations

import numpy as np
import pytest

from ibtree import Problem, q_tree_search
from ibtree.core.jit import COMPILE_FROM, numba_available
from ibtree.core.levels import level_shape
from ibtree.io.bags import GridInfo
from ibtree.live import LiveAbstraction, LiveGrid, explore, grid_problem_arrays, solve_grid
from ibtree.live.kernels import KERNELS
from ibtree.live.nodes import leaf_rows, rows_of_ids

pytestmark = pytest.mark.skipif(not numba_available(), reason="the compiled kernels need Numba (the speed extra)")

SIDE = 256  # SIDE**2 cells reach COMPILE_FROM: the live tree compiles its kernels


def smooth_map(rng, shape):
    coarse = rng.random((shape[0] // 32 + 2, shape[1] // 32 + 2))
    rows = np.linspace(0, coarse.shape[0] - 1.001, shape[0])
    cols = np.linspace(0, coarse.shape[1] - 1.001, shape[1])
    values = coarse[rows.astype(int)][:, cols.astype(int)]
    return np.clip(values**3, 0, 1)


def test_the_compiled_update_keeps_the_fresh_tree_of_every_map_it_passes_through():
    assert SIDE * SIDE >= COMPILE_FROM
    rng = np.random.default_rng(11)
    occupancy = smooth_map(rng, (SIDE, SIDE + 3))
    known = np.zeros(occupancy.shape, dtype=bool)
    known[100:140, 50:90] = True
    live = LiveAbstraction.from_occupancy(occupancy, known.astype(float), known=known, beta=200)
    assert KERNELS.is_compiled
    for step in range(12):
        r, c = (int(x) for x in rng.integers(0, 200, size=2))
        h, w = (int(x) for x in rng.integers(1, 56, size=2))
        patch = np.round(rng.random((h, w)), 1)
        seen = rng.random((h, w)) < 0.8
        known[r : r + h, c : c + w] |= seen
        before = live.leaves
        changes = live.update((r, c), patch, known=known[r : r + h, c : c + w], prior=known[r : r + h, c : c + w] * 1.0)
        occupancy[r : r + h, c : c + w] = patch
        fresh = q_tree_search(Problem.from_occupancy(occupancy, known.astype(float), known=known), 200)
        assert (live.leaves == fresh.leaves).all(), step
        assert (live.abstraction.leaves == fresh.leaves).all()
        for name in ("I_TY", "I_TX", "I_XY", "H_X"):
            want, got = getattr(fresh, name), getattr(live.abstraction, name)
            assert abs(got - want) <= 1e-12 * abs(want), (step, name)
        # The changes are the difference of the two trees.
        old = {tuple(row) for row in before.tolist()}
        new = {tuple(row) for row in fresh.leaves.tolist()}
        assert {tuple(row) for row in changes.removed.tolist()} == old - new
        assert {tuple(row) for row in changes.added.tolist()} == new - old
        if step % 4 == 3:  # a move of beta by the compiled critical-beta kernels, and back
            beta = float(rng.choice([20.0, 2000.0]))
            live.set_beta(beta)
            moved = q_tree_search(Problem.from_occupancy(occupancy, known.astype(float), known=known), beta)
            assert (live.leaves == moved.leaves).all(), step
            live.set_beta(200)
    assert live.rebuilds > 0  # the known cells grew past twice their first count


def test_a_compiled_live_grid_writes_every_message_as_a_fresh_solve():
    rng = np.random.default_rng(5)
    world = (smooth_map(rng, (SIDE, SIDE)) > 0.4).astype(float)
    info = GridInfo(resolution=0.05, width=SIDE, height=SIDE, origin=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0))
    live = LiveGrid(60.0)
    cells = None
    for message in explore(world, messages=25, full_every=10, seed=2):
        if message.kind == "grid":
            cells = message.data.copy()
            live.grid(info, message.data)
        elif message.data.size:
            height, width = message.data.shape
            cells[message.y : message.y + height, message.x : message.x + width] = message.data
            live.update(message.x, message.y, message.data)
        assert (live.values == solve_grid(cells, 60.0)).all()
    assert KERNELS.is_compiled


@pytest.mark.parametrize("shape", [(1,), (5,), (6, 7), (9, 4), (3, 5, 6)])
def test_tree_leaves_are_the_leaves_of_the_interior_masks(shape):
    # The plain-Python kernel on random nested interior masks, against nodes.leaf_rows
    # (a whole-level numpy pass).
    rng = np.random.default_rng(len(shape) * 10 + shape[0])
    depth = max(int(np.ceil(np.log2(max(shape)))), 0)
    shapes = [level_shape(shape, depth, k) for k in range(depth + 1)]
    for _ in range(4):
        interior = []
        for level in range(depth):
            here = rng.random(shapes[level]) < 0.7
            if level:
                parent = interior[-1]
                for axis in range(len(shape)):
                    parent = np.repeat(parent, 2, axis=axis)
                here &= parent[tuple(slice(0, n) for n in shapes[level])]
            interior.append(here)
        shapes3 = np.array([tuple(s) + (1,) * (3 - len(shape)) for s in shapes], dtype=np.int64)
        sizes = [int(np.prod(s)) for s in shapes[:depth]]
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        flat = np.concatenate([x.reshape(-1) for x in interior]) if depth else np.zeros(0, dtype=bool)
        ids = KERNELS.python.tree_leaves(flat, shapes3, offsets)
        got = rows_of_ids(ids, offsets, shapes3, len(shape))
        assert got.tolist() == leaf_rows(interior, shape, depth).tolist()


def test_a_prior_total_that_turns_back_after_a_rebuild_does_not_rebuild_again():
    rng = np.random.default_rng(4)
    occupancy = smooth_map(rng, (SIDE, SIDE))
    known = np.zeros(occupancy.shape, dtype=bool)
    known[:40] = True
    live = LiveAbstraction.from_occupancy(occupancy, known.astype(float), known=known, beta=200)
    grown = np.ones((60, SIDE), dtype=bool)
    live.update((40, 0), occupancy[40:100], known=grown, prior=grown * 1.0)
    assert live.rebuilds == 1  # 40 rows to 100: past twice the total
    known[40:100] = True
    for step in range(4):  # a row unknown, then known again: the total moves back by 1 %
        row = known[99 - step : 100 - step].copy()
        row[:] = step % 2 == 1
        live.update((99 - step, 0), occupancy[99 - step : 100 - step], known=row, prior=row * 1.0)
        known[99 - step] = row[0]
    assert live.rebuilds == 1
    fresh = q_tree_search(Problem.from_occupancy(occupancy, known.astype(float), known=known), 200)
    assert (live.leaves == fresh.leaves).all()


def test_a_patch_that_changes_a_few_of_its_cells_recomputes_as_a_whole_box_does():
    """The compiled update recomputes the ancestors of the changed cells only: the masses bit
    for bit, and a and b, those of the numpy engine, which recomputes the patch's whole box."""
    rng = np.random.default_rng(3)
    occupancy = (smooth_map(rng, (SIDE, SIDE + 5)) > 0.3).astype(float)
    known = rng.random(occupancy.shape) < 0.5
    prior = known.astype(float)
    compiled = LiveAbstraction.from_occupancy(occupancy, prior, known=known, beta=60)
    whole = LiveAbstraction.from_occupancy(occupancy, prior, known=known, beta=60, engine="numpy")
    assert KERNELS.is_compiled
    for step in range(8):
        r, c = (int(x) for x in rng.integers(0, 180, size=2))
        h, w = (int(x) for x in rng.integers(20, 70, size=2))
        patch, seen = occupancy[r : r + h, c : c + w].copy(), known[r : r + h, c : c + w].copy()
        few = rng.random((h, w)) < 0.03  # a few cells of the box change
        patch[few] = rng.choice([0.0, 0.5, 1.0], size=int(few.sum()))
        seen[few] = True
        got = compiled.update((r, c), patch, known=seen, prior=seen * 1.0)
        want = whole.update((r, c), patch, known=seen, prior=seen * 1.0)
        occupancy[r : r + h, c : c + w], known[r : r + h, c : c + w] = patch, seen
        for name in ("removed", "added", "refreshed"):
            assert np.array_equal(getattr(got, name), getattr(want, name)), (step, name)
        first, second = compiled.levels, whole.levels
        for level in range(compiled.depth):
            assert np.array_equal(first.mass[level], second.mass[level]), (step, level)
            np.testing.assert_allclose(first.a[level], second.a[level], rtol=1e-12, atol=1e-14)
            np.testing.assert_allclose(first.b[level], second.b[level], rtol=1e-12, atol=1e-14)
        fresh = q_tree_search(Problem.from_occupancy(occupancy, known.astype(float), known=known), 60)
        assert np.array_equal(compiled.leaves, fresh.leaves), step


def test_draw_leaves_paints_the_rounded_values_and_finds_the_halves():
    # The plain-Python kernel on the leaves of fresh trees of small grids whose values make
    # leaves of exact halves (two cells of 0 and 25: 12.5), against integer arithmetic.
    rng = np.random.default_rng(9)
    halves = 0
    for _ in range(6):
        data = rng.choice(np.array([-1, 0, 25, 50, 100], dtype=np.int8), size=(7, 9))
        data[0, 0] = 25
        cells = data[::-1].copy()  # array order
        known = cells >= 0
        tree = q_tree_search(Problem.from_occupancy(np.where(known, cells / 100.0, 0.0), known * 1.0, known=known), 4)
        leaves = np.asarray(tree.leaves)
        mass = tree.p_t[:, None] * np.nan_to_num(tree.p_y_given_t)
        out = rng.choice(np.array([-1, 3], dtype=np.int8), size=cells.shape)
        before = out.copy()
        unknown = np.flatnonzero(~known)
        r0, c0, r1, c1, near, half = KERNELS.python.draw_leaves(
            leaves, mass, float(known.sum()), True, cells, out, tree.depth, unknown
        )
        side = 1 << (tree.depth - leaves[:, 0])
        expected = before.copy()
        for n, (_, i, j) in enumerate(leaves.tolist()):
            box = (slice(i * side[n], (i + 1) * side[n]), slice(j * side[n], (j + 1) * side[n]))
            count, total = int(known[box].sum()), int(cells[box][known[box]].astype(int).sum())
            # The exact value total / count is an integer and a half iff 2 total = (2 m + 1) count.
            assert bool(half[n]) == (count > 0 and (2 * total) % (2 * count) == count)
            assert (n in near.tolist()) == (count > 0 and (2 * total) % (2 * count) == count)
            if count and n not in near.tolist():
                expected[box] = np.where(known[box], round(total / count), -1)  # not a half: no tie
        expected[~known] = -1
        assert np.array_equal(out, expected)
        rows, cols = np.nonzero(expected != before)
        if rows.size:
            assert (r0, c0, r1, c1) == (rows.min(), cols.min(), rows.max() + 1, cols.max() + 1)
        else:
            assert r1 == 0
        halves += int(half.sum())
    assert halves > 0


@pytest.mark.parametrize("unknown", ["ignore", "uncertain"])
def test_a_compiled_live_grid_of_quarter_percent_cells_writes_every_update_as_a_fresh_solve(unknown):
    # Cells of 0, 25, 50 and 100 percent: leaves whose exact value is an integer and a half
    # (12.5, 37.5), redrawn as the known cells' count moves; a small grid, the kernels compiled.
    KERNELS.compiled()
    rng = np.random.default_rng(12)
    truth = rng.choice(np.array([0, 25, 50, 100], dtype=np.int8), size=(21, 30))
    grid = np.where(rng.random(truth.shape) < 0.3, truth, -1).astype(np.int8)
    grid[0, 0] = truth[0, 0]
    live = LiveGrid(20.0, unknown=unknown)
    live.grid(GridInfo(0.05, 30, 21, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)), grid)
    for _ in range(30):
        h, w = (int(v) for v in rng.integers(1, 8, size=2))
        y, x = int(rng.integers(0, 21 - h + 1)), int(rng.integers(0, 30 - w + 1))
        patch = np.where(rng.random((h, w)) < 0.5, truth[y : y + h, x : x + w], grid[y : y + h, x : x + w])
        live.update(x, y, patch)
        grid[y : y + h, x : x + w] = patch
        assert np.array_equal(live.values, solve_grid(grid, 20.0, unknown=unknown))


@pytest.mark.parametrize("unknown", ["ignore", "uncertain"])
def test_grid_changes_finds_and_writes_the_changed_cells_as_the_search_sees_them(unknown):
    # The plain-Python kernel against numpy: the cells that differ, and grid_problem_arrays.
    rng = np.random.default_rng(4)
    grid = rng.choice(np.array([-1, 0, 37, 100], dtype=np.int8), size=(9, 11))  # array order
    data = np.where(rng.random((4, 6)) < 0.4, rng.choice(np.array([-1, 0, 37, 99], dtype=np.int8), (4, 6)), 0)
    top, left = 3, 2
    data = np.where(data == 0, grid[top : top + 4, left : left + 6][::-1], data).astype(np.int8)  # ROS order
    expected = grid.copy()
    expected[top : top + 4, left : left + 6] = data[::-1]
    changed = np.flatnonzero(expected != grid)
    assert changed.size
    cells = grid.copy()
    ids, occupancy, known, weight = KERNELS.python.grid_changes(data, cells, top, left, unknown == "uncertain")
    assert np.array_equal(cells, expected) and np.array_equal(ids, changed)
    want_occupancy, want_known, want_prior = grid_problem_arrays(expected[::-1], unknown)  # ROS order in
    assert np.array_equal(occupancy, want_occupancy.reshape(-1)[changed])  # bit for bit
    assert np.array_equal(known, want_known.reshape(-1)[changed])
    if want_prior is not None:
        assert np.array_equal(weight, want_prior.reshape(-1)[changed])
