"""Updates by whole-array numpy operations: the values of the update kernel, node for node."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from ibtree import InputError, Problem, q_tree_search
from ibtree.live import LiveAbstraction


def random_map(rng, ndim: int, classes: int):
    shape = tuple(int(n) for n in rng.integers(1, 13 if ndim < 3 else 6, ndim))
    if classes == 2:
        values = rng.choice([0.0, 1.0, 0.3, 0.5], size=shape)
    else:
        values = rng.dirichlet(np.ones(classes), size=shape)
        values[rng.random(shape) < 0.4] = np.eye(classes)[0]
    return shape, values


def patch_of(rng, shape, classes: int):
    corner = tuple(int(rng.integers(0, n)) for n in shape)
    size = tuple(int(rng.integers(1, n - c + 1)) for n, c in zip(shape, corner, strict=True))
    if classes == 2:
        return corner, rng.choice([0.0, 1.0, 0.25, 0.5], size=size)
    return corner, rng.dirichlet(np.ones(classes), size=size)


def same_levels(one: LiveAbstraction, other: LiveAbstraction) -> None:
    """Masses bit for bit (the same sums in the same order); a and b to rounding (logarithms
    of numpy and of the kernels' math library may differ in the last bit)."""
    first, second = one.levels, other.levels
    for level in range(one.depth):
        assert np.array_equal(first.mass[level], second.mass[level])
        np.testing.assert_allclose(first.a[level], second.a[level], rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(first.b[level], second.b[level], rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("ndim, classes, weighted", [(1, 2, False), (2, 2, True), (2, 3, False), (3, 2, True)])
def test_numpy_updates_equal_the_kernels_and_a_fresh_search(ndim, classes, weighted):
    """Against the update kernel (plain Python on these small maps) while both keep the same
    reference total, and against a fresh Q-tree search after every update."""
    rng = np.random.default_rng(10 * ndim + classes)
    for _ in range(6):
        shape, values = random_map(rng, ndim, classes)
        known = rng.random(shape) < 0.7
        known.flat[0] = True
        prior = known.astype(float) if weighted else None
        beta = float(rng.choice([0.5, 4.0, 60.0, np.inf]))
        make = LiveAbstraction.from_occupancy if classes == 2 else LiveAbstraction.from_conditional
        kernel = make(values, prior, known=known, beta=beta)
        arrays = make(values, prior, known=known, beta=beta, engine="numpy")
        assert np.array_equal(kernel.leaves, arrays.leaves)
        same_levels(kernel, arrays)
        for _ in range(6):
            corner, patch = patch_of(rng, shape, classes)
            size = patch.shape[:ndim]
            mask = rng.random(size) < 0.6
            weights = mask.astype(float) if weighted else None
            try:
                expected = kernel.update(corner, patch, known=mask, prior=weights)
            except InputError:  # no weight left anywhere: refused by both
                with pytest.raises(InputError):
                    arrays.update(corner, patch, known=mask, prior=weights)
                continue
            got = arrays.update(corner, patch, known=mask, prior=weights)
            fresh = q_tree_search(arrays.problem, beta)
            assert np.array_equal(np.asarray(fresh.leaves), arrays.leaves)
            if kernel.rebuilds or arrays.rebuilds:
                continue  # rebuilt at other reference totals: the fresh search is the reference
            for name in ("removed", "added", "refreshed"):
                assert np.array_equal(getattr(expected, name), getattr(got, name)), name
            same_levels(kernel, arrays)


def test_numpy_updates_keep_every_leaf_change_of_a_large_map():
    """Patches of every size on a map with a deep tree (regions handled node by node and by
    whole arrays), against a fresh search's leaves: the changes carry one tree to the next."""
    rng = np.random.default_rng(3)
    values = np.kron(rng.choice([0.0, 1.0, 0.5], size=(12, 10)), np.ones((8, 8)))[:90, :77]
    live = LiveAbstraction(Problem.from_occupancy(values), beta=20.0, engine="numpy")
    leaves = {tuple(row) for row in live.leaves.tolist()}
    for _ in range(12):
        side = int(rng.choice([1, 3, 17, 60]))
        corner = (int(rng.integers(0, 90 - min(side, 90) + 1)), int(rng.integers(0, 77 - min(side, 77) + 1)))
        patch = rng.choice([0.0, 1.0], size=(min(side, 90 - corner[0]), min(side, 77 - corner[1])))
        changes = live.update(corner, patch)
        leaves -= {tuple(row) for row in changes.removed.tolist()}
        leaves |= {tuple(row) for row in changes.added.tolist()}
        fresh = q_tree_search(live.problem, 20.0)
        assert leaves == {tuple(row) for row in np.asarray(fresh.leaves).tolist()}
        np.testing.assert_allclose(live.abstraction.I_TY, fresh.I_TY, rtol=1e-12)


def test_numpy_rescales_keep_the_fresh_tree_as_a_map_is_explored():
    """A known mask as the prior, revealed patch by patch: its total grows past the rescale
    band several times; after each update the leaves, I(T;Y), I(T;X) and the leaves'
    masses are a fresh search's (to rounding)."""
    rng = np.random.default_rng(4)
    truth = np.kron(rng.choice([0.0, 1.0, 0.5], size=(8, 8)), np.ones((6, 6)))[:45, :40]
    known = np.zeros(truth.shape, dtype=bool)
    known[:3, :3] = True
    live = LiveAbstraction.from_occupancy(truth, known.astype(float), known=known, beta=80.0, engine="numpy")
    for row in range(3, 45, 6):
        for col in (0, 20):
            known[row : row + 6, col : col + 20] = True
            box = (slice(row, row + 6), slice(col, col + 20))
            live.update((row, col), truth[box], known=known[box], prior=known[box].astype(float))
            fresh = q_tree_search(Problem.from_occupancy(truth, known.astype(float), known=known), 80.0)
            assert np.array_equal(np.asarray(fresh.leaves), live.leaves)
            tree = live.abstraction
            np.testing.assert_allclose([tree.I_TY, tree.I_TX], [fresh.I_TY, fresh.I_TX], rtol=1e-12)
            expected = np.nan_to_num(fresh.p_t[:, None] * fresh.p_y_given_t)  # NaN: leaves without mass
            np.testing.assert_allclose(live.node_mass(live.leaves), expected, rtol=1e-12, atol=1e-17)
    assert live.rebuilds >= 3


def test_an_unknown_engine_is_refused():
    with pytest.raises(InputError, match="engine"):
        LiveAbstraction(Problem.from_occupancy(np.zeros((2, 2))), beta=1.0, engine="fast")


def test_numpy_updates_of_a_large_map_never_load_numba():
    """A map past the size from which the kernels compile: built, updated and read without
    importing Numba (a fresh interpreter, as the stream command runs)."""
    code = (
        "import sys, numpy as np\n"
        "from ibtree.live import LiveAbstraction\n"
        "occupancy = np.zeros((300, 300)); occupancy[:40, :40] = 1.0\n"
        "live = LiveAbstraction.from_occupancy(occupancy, beta=1000.0, engine='numpy')\n"
        "live.update((100, 100), np.ones((5, 7)))\n"
        "assert len(live.leaves) > 1 and live.abstraction.I_TY > 0\n"
        "print('numba' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
