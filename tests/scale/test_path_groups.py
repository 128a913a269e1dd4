"""One chunk's beta-path (``ibtree/scale/path_groups.py``): groups of equal critical values joined
(against a dictionary sum), the same groups whether kept in memory or spilled to disk, and an
unweighted chunk with none."""

from __future__ import annotations

import numpy as np
import pytest

from ibtree.io.rasters import ArraySource
from ibtree.scale.path_groups import join_equal_keys, path_chunk


def test_equal_keys_are_summed_into_one_group():
    rng = np.random.default_rng(0)
    keys = np.sort(rng.integers(0, 6, size=40).astype(float))
    gains, costs, leaves = rng.random(40), rng.random(40), rng.integers(1, 9, size=40)
    joined = join_equal_keys(keys, gains, costs, leaves)
    by_key: dict[float, list] = {}
    for k, g, c, n in zip(keys.tolist(), gains.tolist(), costs.tolist(), leaves.tolist()):
        entry = by_key.setdefault(k, [0.0, 0.0, 0])
        entry[0] += g
        entry[1] += c
        entry[2] += n
    assert joined[0].tolist() == sorted(by_key)
    np.testing.assert_allclose(joined[1], [by_key[k][0] for k in sorted(by_key)], rtol=1e-13)
    np.testing.assert_allclose(joined[2], [by_key[k][1] for k in sorted(by_key)], rtol=1e-13)
    assert joined[3].tolist() == [by_key[k][2] for k in sorted(by_key)]
    distinct = np.arange(5.0)
    assert join_equal_keys(distinct, distinct, distinct, distinct)[0] is distinct  # nothing to join


@pytest.mark.parametrize("algorithm", ["qtree", "greedy"])
def test_spilled_groups_read_back_as_the_kept_ones(algorithm, tmp_path):
    occupancy = np.random.default_rng(3).random((48, 40)) ** 3
    source = ArraySource(occupancy)
    kept = path_chunk(source, (1, 0), 32, algorithm, keep_nodes=True)
    spilled = path_chunk(source, (1, 0), 32, algorithm, spill_dir=tmp_path, keep_nodes=True)
    assert kept.n_groups == spilled.n_groups > 0 and isinstance(spilled.groups, str)
    assert kept.weight == spilled.weight == pytest.approx(16 * 32)  # the chunk's cells, weight 1 each
    assert kept.occupied == pytest.approx(occupancy[32:48, 0:32].sum())
    for mine, theirs in zip(spilled.load_groups(), kept.load_groups()):
        np.testing.assert_array_equal(mine, theirs)
    assert np.all(np.diff(kept.load_groups()[0]) > 0)  # sorted, equal keys joined
    for mine, theirs in zip(spilled.load_beta_star(), kept.load_beta_star()):
        np.testing.assert_array_equal(mine, theirs)


def test_a_chunk_without_weight_has_no_groups():
    occupancy = np.random.default_rng(4).random((16, 16))
    prior = np.ones((16, 16))
    prior[:8, :8] = 0.0
    empty = path_chunk(ArraySource(occupancy, prior), (0, 0), 8, "qtree")
    assert empty.n_groups == 0 and empty.weight == 0.0 and all(g.size == 0 for g in empty.load_groups())
