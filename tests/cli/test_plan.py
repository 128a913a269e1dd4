"""`ibtree plan` and `ibtree bench-plan`: outputs, and one-line failures that write nothing."""

from __future__ import annotations

import csv
import json
import re

import numpy as np
import pytest
from PIL import Image

import ibtree
from cliutil import run
from gridpaths import assert_valid_path, reference_distances
from handmade import FREE, optimal_line, scenario_file, write_map
from oracle import enumerate_trees


@pytest.mark.parametrize("budget", [["--beta", "inf"], ["--beta", "5"], ["--max-leaves", "4"]])
def test_plan_writes_the_json_and_png(tmp_path, capsys, budget):
    map_path = write_map(tmp_path)
    out, png = tmp_path / "plan.json", tmp_path / "plan.png"
    code, stdout, _ = run(
        ["plan", str(map_path), "--start", "0,0", "--goal", "7,0", *budget, "--json", str(out), "--png", str(png)],
        capsys,
    )
    assert code == 0 and "path" in stdout
    document = json.loads(out.read_text())
    assert document["format"] == "ibtree.plan/1"
    assert document["start"] == [0, 0] and document["goal"] == [7, 0] and document["found"] is True
    optimal = reference_distances(FREE, (0, 0))[7, 0]
    length = assert_valid_path(FREE, np.array(document["cells"]), (0, 0), (7, 0))
    assert document["length"] == pytest.approx(length)
    assert document["length"] >= optimal - 1e-9
    if budget[1] == "inf":
        assert document["length"] == pytest.approx(optimal) and document["beta"] is None
    assert set(document["abstract"]) == {"leaves", "length"} and document["n_leaves"] >= 1
    assert set(document["timing"]) >= {"abstract_s", "refine_s"}
    with Image.open(png) as image:
        assert image.size[0] >= 8


@pytest.fixture(scope="module")
def tiny_tree_scores():
    """I(T;Y) and leaf count of every pruned tree of the tiny map, by brute force: p(x)
    uniform over the 64 cells (the MovingAI reader's), y = 1 on obstacles, built by hand."""
    joint = np.stack([FREE, ~FREE], axis=-1) / FREE.size
    scores, _rebuild = enumerate_trees(joint, 3)
    return scores


@pytest.mark.parametrize("max_leaves", [1, 4, 7, 13, 25])
def test_plan_max_leaves_plans_on_the_best_tree_within_k_leaves(tmp_path, capsys, tiny_tree_scores, max_leaves):
    map_path = write_map(tmp_path)
    out = tmp_path / "plan.json"
    code, stdout, _ = run(
        ["plan", str(map_path), "--start", "0,0", "--goal", "7,0", "--max-leaves", str(max_leaves), "--json", str(out)],
        capsys,
    )
    assert code == 0 and f"max-leaves {max_leaves}" in stdout
    document = json.loads(out.read_text())
    scores = tiny_tree_scores
    best = scores[scores[:, 2] <= max_leaves, 0].max()
    assert document["n_leaves"] <= max_leaves
    assert document["abstraction"]["algorithm"] == "budget" and document["beta"] is None
    assert document["abstraction"]["I_TY"] == pytest.approx(best, rel=1e-9, abs=1e-12)
    problem = ibtree.Problem.from_occupancy((~FREE).astype(float))
    expected = ibtree.best_tree(problem, max_leaves=max_leaves).abstraction
    assert document["n_leaves"] == expected.n_leaves
    assert document["abstraction"]["I_TY"] == pytest.approx(expected.I_TY, rel=1e-12, abs=1e-15)
    # The beta-path's tree within the same budget is never better (and here often the root).
    beta_tree = ibtree.beta_path(problem).with_max_leaves(max_leaves)
    assert beta_tree.I_TY <= document["abstraction"]["I_TY"] + 1e-12
    length = assert_valid_path(FREE, np.array(document["cells"]), (0, 0), (7, 0))
    assert document["found"] is True and document["length"] == pytest.approx(length)
    assert length >= reference_distances(FREE, (0, 0))[7, 0] - 1e-9


def test_unreachable_goal_is_found_false_with_status_zero(tmp_path, capsys):
    map_path = write_map(tmp_path)
    out = tmp_path / "plan.json"
    code, stdout, _ = run(
        ["plan", str(map_path), "--start", "0,0", "--goal", "4,3", "--beta", "inf", "--json", str(out)], capsys
    )
    assert code == 0 and "none" in stdout
    document = json.loads(out.read_text())
    assert document["found"] is False and document["cells"] == [] and document["length"] is None


@pytest.mark.parametrize(
    "options, message",
    [
        (["--start", "8,0", "--goal", "0,0", "--beta", "inf"], r"--start: cell \(8, 0\) is outside"),
        (["--start", "0,0", "--goal", "2,2", "--beta", "inf"], r"--goal: cell \(2, 2\) is not traversable"),
        (["--start", "0", "--goal", "2,2", "--beta", "inf"], "--start: expected a cell ROW,COLUMN"),
        (["--start", "0,0", "--goal", "0,1"], "give exactly one of --beta, --max-leaves"),
        (["--start", "0,0", "--goal", "0,1", "--beta", "1", "--threshold", "2"], "--threshold"),
    ],
)
def test_plan_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, options, message):
    map_path = write_map(tmp_path)
    out = tmp_path / "plan.json"
    code, _, stderr = run(["plan", str(map_path), *options, "--json", str(out)], capsys)
    assert code == 2 and stderr.count("\n") == 1 and stderr.startswith("ibtree: error: ")
    assert re.search(message, stderr)
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["tiny.map"]


def test_plan_queries_from_a_scen_and_a_csv(tmp_path, capsys):
    map_path = write_map(tmp_path)
    pairs = [((0, 0), (7, 0)), ((0, 7), (7, 5)), ((1, 1), (0, 6)), ((0, 0), (4, 3))]  # the last one unreachable
    scen = scenario_file(tmp_path, [optimal_line(s, g) for s, g in pairs[:3]])
    queries = tmp_path / "queries.csv"
    queries.write_text(
        "start_row,start_col,goal_row,goal_col\n" + "".join(f"{s[0]},{s[1]},{g[0]},{g[1]}\n" for s, g in pairs)
    )
    for source, exact in ((scen, ["--exact"]), (queries, [])):
        out = tmp_path / f"{source.stem}.out.csv"
        code, stdout, stderr = run(
            ["plan", str(map_path), "--queries", str(source), "--max-leaves", "4", *exact, "--csv", str(out)], capsys
        )
        assert code == 0, stderr
        assert "queries" in stdout and "plan queries" in stderr  # the summary; the progress bar
        with open(out, newline="") as handle:
            rows = list(csv.DictReader(handle))
        assert len(rows) == (3 if source == scen else 4)
        for row, (start, goal) in zip(rows, pairs, strict=False):
            assert (int(row["start_row"]), int(row["start_col"]), int(row["goal_row"]), int(row["goal_col"])) == (
                *start,
                *goal,
            )
            optimal = reference_distances(FREE, start)[goal]
            assert (row["found"] == "true") == np.isfinite(optimal)
            if np.isfinite(optimal):
                assert (
                    optimal - 1e-9
                    <= float(row["length"])
                    <= (1 if exact else ibtree.planning.engine.FAST_WEIGHT) * optimal + 1e-6
                )
            if source == scen:
                assert float(row["ratio"]) == pytest.approx(float(row["length"]) / float(row["optimal"]))
            else:
                assert row["optimal"] == "" and row["ratio"] == ""


@pytest.mark.parametrize(
    "text, options, message",
    [
        ("0,0,7\n", [], r"queries.csv: line 1: expected start_row,start_col,goal_row,goal_col"),
        ("start_row,start_col,goal_row,goal_col\n", [], "no query in the file"),
        ("0,0,2,2\n", [], r"queries.csv: line 1: goal: cell \(2, 2\) is not traversable"),
        ("0,0,7,0\n", ["--start", "0,0"], "--queries replaces --start and --goal"),
        ("0,0,7,0\n", ["--missing"], None),
    ],
)
def test_plan_queries_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, text, options, message):
    map_path = write_map(tmp_path)
    queries = tmp_path / "queries.csv"
    queries.write_text(text)
    out = tmp_path / "out.csv"
    options = (
        ["--queries", str(tmp_path / "absent.csv")]
        if options == ["--missing"]
        else ["--queries", str(queries), *options]
    )
    code, _, stderr = run(["plan", str(map_path), *options, "--max-leaves", "4", "--csv", str(out)], capsys)
    assert code == 2 and stderr.count("\n") == 1 and stderr.startswith("ibtree: error: ")
    assert re.search(message or "absent.csv: no such file", stderr), stderr
    assert not out.exists()


def test_plan_without_start_or_queries_is_an_error(tmp_path, capsys):
    map_path = write_map(tmp_path)
    code, _, stderr = run(["plan", str(map_path), "--beta", "inf"], capsys)
    assert code == 2 and "give --start and --goal, or --queries FILE" in stderr
