"""What several commands print (``ibtree/cli/common.py``): the summary of a solved abstraction,
its numbers computed here from the encoder (brute force, scipy entropies), and the sweep report
refusing an output path that is a file."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from scipy.stats import entropy

import ibtree
from ibtree.cli.common import summary_lines, sweep_report
from oracle import measures_from_encoder


def numbers(line):
    return [float(x) for x in re.findall(r"-?\d+\.\d+", line)]


@pytest.mark.parametrize("beta", [3.0, 40.0, math.inf])
def test_summary_lines_state_the_trees_measures_in_bits(beta):
    occupancy = np.random.default_rng(2).random((12, 10)) ** 3
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), beta)
    joint = np.stack([1 - occupancy, occupancy], axis=-1) / occupancy.size
    i_ty, h_t = measures_from_encoder(joint, tree.encoder)
    i_xy, _ = measures_from_encoder(joint, np.arange(occupancy.size).reshape(occupancy.shape))
    h_x = entropy(np.full(occupancy.size, 1 / occupancy.size), base=2)
    lines = summary_lines(tree)
    assert lines[0].startswith("grid 12x10 (depth 4), algorithm qtree, beta ")
    assert lines[1].startswith(f"leaves  {len(np.unique(tree.encoder))} of 120 cells")
    assert numbers(lines[2])[:2] == pytest.approx([i_ty, i_xy], abs=5e-7)
    assert numbers(lines[3]) == pytest.approx([h_t, h_x], abs=5e-7)  # a hard encoder: I(T;X) = H(T)
    assert numbers(lines[4])[0] == pytest.approx(i_ty - (h_t / beta if beta < math.inf else 0.0), abs=5e-6)


def test_summary_of_a_budget_names_no_beta():
    levels = ibtree.compute_levels(ibtree.Problem.from_occupancy(np.random.default_rng(3).random((8, 8))))
    lines = summary_lines(ibtree.best_tree(levels, max_leaves=10).abstraction)
    assert lines[0].endswith("best tree within a budget (no beta)")
    assert int(lines[1].split()[1]) <= 10


def test_a_sweep_report_into_a_file_is_refused_and_leaves_it(tmp_path):
    target = tmp_path / "report"
    target.write_text("keep")
    with pytest.raises(ibtree.InputError, match="exists and is not a folder"):
        sweep_report(target, [], np.array([1.0]), map_rgb=None, title="t", intro="i")
    assert target.read_text() == "keep"
