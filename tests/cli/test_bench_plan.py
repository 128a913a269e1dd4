"""``ibtree bench-plan`` (``ibtree/cli/bench_plan.py``): its CSV, figures and report, the scenario
selection, and bad input that writes nothing."""

from __future__ import annotations

import csv
import re

import pytest

from cliutil import run
from gridpaths import reference_distances
from handmade import FREE, optimal_line, scenario_file, write_map


def test_bench_plan_writes_csv_figures_and_report(tmp_path, capsys):
    write_map(tmp_path)
    pairs = [((0, 0), (7, 0)), ((0, 7), (7, 5)), ((1, 1), (0, 6)), ((3, 3), (5, 5))]
    scen = scenario_file(tmp_path, [optimal_line(s, g) for s, g in pairs])
    out = tmp_path / "bench"
    code, stdout, _ = run(["bench-plan", str(scen), "--betas", "2,inf", "--max-leaves", "3", "--out", str(out)], capsys)
    assert code == 0, stdout
    assert sorted(p.name for p in out.iterdir()) == ["cost_ratio.png", "plan.csv", "report.html", "speedup.png"]
    with open(out / "plan.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 3 * 2 * len(pairs)  # budgets x modes x scenarios
    required = (
        "scenario,bucket,start_row,start_col,goal_row,goal_col,optimal,budget,mode,beta,n_leaves,found,length,ratio,"
        "time_plan_s,time_astar_s,time_ratio,preprocessing_s,preprocessing_mib"
    ).split(",")
    assert list(rows[0]) == required
    assert {row["mode"] for row in rows} == {"fast", "exact"}
    for row in rows:
        optimal = float(row["optimal"])
        assert float(row["ratio"]) == pytest.approx(float(row["length"]) / optimal)
        assert float(row["ratio"]) >= 1 - 1e-5
        if row["mode"] == "exact":
            assert float(row["length"]) == pytest.approx(optimal, rel=1e-5)
        assert float(row["time_ratio"]) == pytest.approx(float(row["time_plan_s"]) / float(row["time_astar_s"]))
        assert float(row["preprocessing_s"]) > 0 and float(row["preprocessing_mib"]) > 0
        if row["budget"] == "max_leaves=3":
            # A hard-budget tree has no beta; the best tree within 3 leaves of a quadtree is the root.
            assert row["beta"] == "" and int(row["n_leaves"]) == 1
    report = (out / "report.html").read_text()
    assert "<table>" in report and "speedup.png" in report and "nano-astar" in report


def test_bench_plan_longer_half_and_every(tmp_path, capsys):
    write_map(tmp_path)
    pairs = [((0, 0), (0, 1)), ((0, 0), (7, 0)), ((0, 7), (7, 5)), ((1, 1), (0, 6)), ((3, 3), (5, 5)), ((0, 0), (1, 7))]
    scen = scenario_file(tmp_path, [optimal_line(s, g) for s, g in pairs])
    out = tmp_path / "bench"
    code, _, _ = run(["bench-plan", str(scen), "--max-leaves", "4", "--longer-half", "--out", str(out)], capsys)
    assert code == 0
    with open(out / "plan.csv", newline="") as handle:
        rows = [row for row in csv.DictReader(handle) if row["mode"] == "exact"]
    lengths = sorted(reference_distances(FREE, s)[g] for s, g in pairs)
    assert sorted(float(row["optimal"]) for row in rows) == pytest.approx(lengths[3:], rel=1e-5)


@pytest.mark.parametrize(
    "lines, version, message",
    [
        (["9\t8\t0\t0\t7\t0\t7"], "version 1", "width 9 and height 8, but .*tiny.map is 8 wide and 8 high"),
        (["8\t8\t0\t0\t2\t2"], "version 1", "line 2 has 8 fields"),
        (["8\t8\t0\t0\t2\t2\t1"], "version 1", r"line 2: goal: cell \(2, 2\) is not traversable"),
        (["8\t8\t0\t0\t1\t0\t1"], "version 9", "line 1 should be 'version 1'"),
    ],
)
def test_bench_plan_bad_input_writes_nothing(tmp_path, capsys, lines, version, message):
    write_map(tmp_path)
    scen = scenario_file(tmp_path, lines, version)
    out = tmp_path / "bench"
    code, _, stderr = run(["bench-plan", str(scen), "--out", str(out)], capsys)
    assert code == 2 and stderr.count("\n") == 1
    assert re.search(message, stderr), stderr
    assert not out.exists()
