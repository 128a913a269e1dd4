"""The report's runs: summary rows are the sweep's values at the rendered betas
(``ibtree/report/runs.py``)."""

from __future__ import annotations

import math

import pytest

import ibtree
from ibtree.report.runs import ReportRun, summary_records


def test_summary_records_are_the_sweep_values_at_the_render_betas(small_sweep):
    run = ReportRun(sweep=small_sweep, slug="u", title="U", render_betas=(10.0,))
    records = summary_records(run)
    assert [(r["algorithm"], r["beta"]) for r in records] == [
        ("greedy", 10.0),
        ("greedy", math.inf),
        ("qtree", 10.0),
        ("qtree", math.inf),
    ]
    tree = ibtree.q_tree_search(small_sweep.levels, 10.0)
    record = records[2]
    assert record["n_leaves"] == tree.n_leaves
    assert record["leaf_ratio"] == pytest.approx(tree.n_leaves / tree.n_cells)
    assert record["relevant_ratio"] == pytest.approx(tree.I_TY / tree.I_XY)
    assert record["compression_ratio"] == pytest.approx(tree.I_TX / tree.H_X)
    assert record["lagrangian"] == tree.lagrangian
