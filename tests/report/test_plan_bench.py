"""The planning benchmark's library part (``ibtree/report/plan_bench.py``): scenario selection by
optimal length, and the per-budget summary against medians and percentiles computed here."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ibtree.io.scenarios import ScenarioSet
from ibtree.report.plan_bench import bench_summary, select_scenarios


def scenario_set(optimal):
    n = np.arange(len(optimal))
    return ScenarioSet(
        Path("x.scen"), "x.map", (9, 9), n, np.c_[n, n], np.c_[n, n], np.asarray(optimal), n * 0.0, n + 2
    )


@pytest.mark.parametrize("longer_half, every", [(False, 1), (True, 1), (False, 3), (True, 2)])
def test_selection_keeps_the_file_order_of_the_chosen_lengths(longer_half, every):
    optimal = np.random.default_rng(every).permutation(11).astype(float)
    chosen = select_scenarios(scenario_set(optimal), longer_half=longer_half, every=every)
    # By hand: rank by length, keep the upper half if asked, every k-th of those, file order.
    ranked = sorted(range(11), key=lambda i: (optimal[i], i))
    kept = sorted((ranked[11 // 2 :] if longer_half else ranked)[::every])
    assert chosen.optimal.tolist() == optimal[kept].tolist()
    assert chosen.line.tolist() == [i + 2 for i in kept] and chosen.start[:, 0].tolist() == kept


def test_the_summary_is_per_budget_and_mode_with_median_time_ratios():
    rng = np.random.default_rng(0)
    rows = []
    for budget, mode in [("K=10", "fast"), ("K=10", "exact"), ("K=20", "fast")]:
        for _ in range(9):
            rows.append(
                {
                    "budget": budget,
                    "mode": mode,
                    "beta": 5.0,
                    "n_leaves": 10,
                    "found": True,
                    "ratio": 1 + rng.random() / 100,
                    "time_plan_s": rng.random(),
                    "time_astar_s": 1 + rng.random(),
                    "preprocessing_s": 0.5,
                    "preprocessing_mib": 3.0,
                }
            )
    summary = bench_summary(rows)
    assert [(s["budget"], s["mode"]) for s in summary] == [("K=10", "fast"), ("K=10", "exact"), ("K=20", "fast")]
    for entry in summary:
        chosen = [r for r in rows if (r["budget"], r["mode"]) == (entry["budget"], entry["mode"])]
        plan = sorted(r["time_plan_s"] for r in chosen)[4]  # the median of nine
        astar = sorted(r["time_astar_s"] for r in chosen)[4]
        assert entry["time_ratio"] == pytest.approx(plan / astar) and entry["speedup"] == pytest.approx(astar / plan)
        assert entry["cost_median"] == sorted(r["ratio"] for r in chosen)[4]
        assert entry["scenarios"] == 9 and entry["found"] == 9
