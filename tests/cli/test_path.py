"""`ibtree solve --max-leaves / --max-bits / --beta-for-leaves / --beta-for-bits` and `ibtree path` end to
end, and their errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import ibtree
from cliutil import run

NEAR = 1e-9


def strict_json(path):
    """Load JSON, refusing the non-standard NaN / Infinity constants."""

    def refuse(name):
        raise AssertionError(f"non-standard JSON constant {name}")

    return json.loads(path.read_text(), parse_constant=refuse)


@pytest.fixture
def map_file(tmp_path):
    rng = np.random.default_rng(2)
    occupancy = np.clip((np.arange(20) / 19.0) ** 2 + 0.15 * rng.random((14, 20)), 0, 1)
    path = tmp_path / "map.npy"
    np.save(path, occupancy)
    return path, ibtree.Problem.from_occupancy(occupancy)


def interior_at(document, beta):
    """Interior nodes ``{(level, i0, ...)}`` for ``beta`` read off an ibtree.path/1 document."""
    return {tuple(row[:-1]) for row in document["nodes"] if row[-1] is not None and beta > row[-1]}


@pytest.mark.parametrize("algorithm", ["qtree", "greedy"])
@pytest.mark.parametrize("max_leaves", [1, 7, 40, 150, 10_000])
def test_solve_beta_for_leaves_gives_the_largest_beta_within_the_budget(
    map_file, tmp_path, capsys, algorithm, max_leaves
):
    path, problem = map_file
    out_json = tmp_path / "t.json"
    code, out, err = run(
        ["solve", path, "--beta-for-leaves", max_leaves, "--algorithm", algorithm, "--json", out_json], capsys
    )
    assert code == 0 and err == ""
    document = strict_json(out_json)
    assert document["format"] == "ibtree.abstraction/1" and document["algorithm"] == algorithm
    n_leaves = document["metrics"]["n_leaves"]
    assert n_leaves == len(document["leaves"]) <= max_leaves
    search = ibtree.q_tree_search if algorithm == "qtree" else ibtree.greedy_search
    beta = math.inf if document["beta"] is None else document["beta"]
    # The direct search gives this tree just below the reported beta, more leaves just above.
    assert search(problem, beta * (1 - NEAR) if math.isfinite(beta) else math.inf).leaves.tolist() == document["leaves"]
    if math.isfinite(beta):
        assert search(problem, beta * (1 + NEAR)).n_leaves > max_leaves
    assert f"leaves  {n_leaves} of 280 cells" in out


@pytest.mark.parametrize("max_bits", ["0", "1.5", "4", "inf"])
def test_solve_beta_for_bits_gives_the_largest_beta_within_the_budget(map_file, tmp_path, capsys, max_bits):
    path, problem = map_file
    out_json = tmp_path / "t.json"
    code, _out, err = run(["solve", path, "--beta-for-bits", max_bits, "--json", out_json], capsys)
    assert code == 0 and err == ""
    document = strict_json(out_json)
    assert document["metrics"]["I_TX"] <= float(max_bits) + 1e-12
    if document["beta"] is not None:
        above = ibtree.q_tree_search(problem, document["beta"] * (1 + NEAR))
        assert above.I_TX > float(max_bits)
    else:
        assert document["leaves"] == ibtree.q_tree_search(problem, math.inf).leaves.tolist()


@pytest.mark.parametrize(
    "options, message",
    [
        (
            ["--beta", "10", "--max-leaves", "5"],
            "exactly one of --beta, --max-leaves, --max-bits, --beta-for-leaves, --beta-for-bits",
        ),
        (["--max-leaves", "5", "--beta-for-leaves", "5"], "exactly one of"),
        (["--max-leaves", "5", "--max-bits", "2"], "exactly one of"),
        ([], "exactly one of"),
        (["--max-leaves", "0"], "--max-leaves: expected an integer >= 1"),
        (["--max-leaves", "2.5"], "--max-leaves: expected an integer >= 1"),
        (["--max-leaves", "many"], "--max-leaves: expected an integer >= 1"),
        (["--max-bits", "-1"], "--max-bits: expected a number of bits >= 0"),
        (["--max-bits", "nan"], "--max-bits: expected a number of bits >= 0"),
        (["--max-bits", "lots"], "--max-bits: expected a number of bits >= 0"),
        (["--beta-for-leaves", "0"], "--beta-for-leaves: expected an integer >= 1"),
        (["--beta-for-bits", "-2"], "--beta-for-bits: expected a number of bits >= 0"),
        (["--max-leaves", "5", "--exact"], "--exact: only with --max-bits"),
        (["--beta", "5", "--exact"], "--exact: only with --max-bits"),
        (["--max-leaves", "5", "--algorithm", "greedy"], "--algorithm: not with --max-leaves"),
    ],
)
def test_solve_budget_errors_are_one_line_with_status_2_and_no_file(map_file, tmp_path, capsys, options, message):
    path, _problem = map_file
    out_json = tmp_path / "t.json"
    code, out, err = run(["solve", path, *options, "--json", out_json], capsys)
    assert code == 2 and out == ""
    assert err.startswith("ibtree: error: ") and message in err and err.count("\n") == 1
    assert not out_json.exists()


@pytest.mark.parametrize("max_leaves", [1, 5, 40, 10_000])
def test_solve_max_leaves_gives_the_best_tree_within_the_budget(map_file, tmp_path, capsys, max_leaves):
    path, problem = map_file
    out_json = tmp_path / "t.json"
    code, out, err = run(["solve", path, "--max-leaves", max_leaves, "--json", out_json], capsys)
    assert code == 0 and err == ""
    document = strict_json(out_json)
    assert document["algorithm"] == "budget" and document["beta"] is None
    assert "upper_bound" not in document["metrics"] and "gap" not in document["metrics"]
    assert document["metrics"]["n_leaves"] == len(document["leaves"]) <= max_leaves
    # Never worse than the beta-path's tree within the same budget.
    on_path = ibtree.beta_path(problem).with_max_leaves(max_leaves)
    assert document["metrics"]["I_TY"] >= on_path.I_TY - 1e-12
    assert "best tree within a budget (no beta)" in out and f"at most {max_leaves} leaves: optimal" in out


@pytest.mark.parametrize("exact", [False, True])
@pytest.mark.parametrize("max_bits", ["0", "2.5", "6", "inf"])
def test_solve_max_bits_writes_the_bound_and_the_gap(map_file, tmp_path, capsys, max_bits, exact):
    path, problem = map_file
    out_json = tmp_path / "t.json"
    code, out, err = run(["solve", path, "--max-bits", max_bits, "--json", out_json] + ["--exact"] * exact, capsys)
    assert code == 0 and err == ""
    document = strict_json(out_json)
    metrics = document["metrics"]
    assert document["beta"] is None and metrics["I_TX"] <= float(max_bits) + 1e-9
    assert metrics["upper_bound"] >= metrics["I_TY"] and metrics["gap"] == pytest.approx(
        metrics["upper_bound"] - metrics["I_TY"], abs=1e-15
    )
    if exact:
        assert metrics["gap"] == 0 and "HiGHS MILP), optimal" in out
    on_path = ibtree.beta_path(problem).with_max_bits(float(max_bits))
    assert metrics["I_TY"] >= on_path.I_TY - 1e-12 and f"I(T;X) <= {float(max_bits):g} bits" in out


@pytest.mark.parametrize("algorithm", ["qtree", "greedy"])
def test_path_writes_every_node_and_breakpoint(map_file, tmp_path, capsys, algorithm):
    path, problem = map_file
    out_json = tmp_path / "p.json"
    code, out, err = run(["path", path, "--algorithm", algorithm, "--json", out_json], capsys)
    assert code == 0 and err == ""
    document = strict_json(out_json)
    assert document["format"] == "ibtree.path/1" and document["algorithm"] == algorithm
    assert document["shape"] == [14, 20] and document["depth"] == 5
    # Every interior node of T_W meeting the 14 x 20 grid, once: ceil(14 / 2**(5-k)) *
    # ceil(20 / 2**(5-k)) at level k = 0 .. 4, i.e. 1 + 2 + 6 + 20 + 70.
    assert len(document["nodes"]) == len({tuple(row[:-1]) for row in document["nodes"]}) == 99
    breakpoints = document["breakpoints"]
    assert breakpoints and [row[0] for row in breakpoints] == sorted(row[0] for row in breakpoints)
    # The JSON alone reproduces the direct search between and around the breakpoints.
    search = ibtree.q_tree_search if algorithm == "qtree" else ibtree.greedy_search
    betas = [row[0] for row in breakpoints]
    for beta, n_leaves, i_tx, i_ty in breakpoints:
        tree = search(problem, beta * (1 + NEAR))
        assert interior_at(document, beta * (1 + NEAR)) == set(map(tuple, tree.interior.tolist()))
        assert tree.n_leaves == n_leaves
        assert tree.I_TX == pytest.approx(i_tx, rel=1e-12) and tree.I_TY == pytest.approx(i_ty, rel=1e-12)
    assert interior_at(document, betas[0] * (1 - NEAR)) == set()
    assert f"breakpoints {len(breakpoints)}" in out


def test_path_of_a_constant_map_has_null_critical_values(tmp_path, capsys):
    path = tmp_path / "flat.npy"
    np.save(path, np.full((3, 3), 0.2))
    code, out, _err = run(["path", path, "--json", tmp_path / "p.json"], capsys)
    document = strict_json(tmp_path / "p.json")
    assert code == 0 and document["breakpoints"] == []
    assert all(row[-1] is None for row in document["nodes"]) and len(document["nodes"]) == 1 + 4
    assert "breakpoints 0" in out


def test_path_needs_json_and_a_known_algorithm(map_file, tmp_path, capsys):
    path, _problem = map_file
    code, _out, err = run(["path", path], capsys)
    assert code == 2 and err.startswith("ibtree: error: ") and "--json" in err
    code, _out, err = run(["path", path, "--algorithm", "exhaustive", "--json", tmp_path / "p.json"], capsys)
    assert code == 2 and err.count("\n") == 1 and not (tmp_path / "p.json").exists()


def test_path_of_several_variables_matches_the_api_and_the_direct_search(tmp_path, capsys):
    rng = np.random.default_rng(6)
    as_classes = lambda p: np.stack([1.0 - p, p], axis=-1)  # noqa: E731
    occupancy = as_classes(np.kron(rng.random((6, 5)), np.ones((2, 2))) * 0.8 + 0.2 * rng.random((12, 10)))
    terrain = np.kron(rng.dirichlet(np.ones(3), size=(3, 5)), np.ones((4, 2, 1)))
    zone = np.zeros((12, 10))
    zone[2:9, 3:8] = 1.0
    path = tmp_path / "three.npz"
    np.savez(path, occupancy=occupancy, terrain=terrain, people=as_classes(zone))
    out_json = tmp_path / "p.json"
    options = ["--relevant", "occupancy", "--relevant", "terrain=0.5", "--private", "people=0.4"]
    code, out, err = run(["path", path, *options, "--json", out_json], capsys)
    assert code == 0 and err == ""
    problem = ibtree.Problem.from_variables(
        {"occupancy": occupancy, "terrain": terrain}, {"people": as_classes(zone)}, {"terrain": 0.5, "people": 0.4}
    )
    document = strict_json(out_json)
    assert [v["name"] for v in document["problem"]["variables"]] == ["occupancy", "terrain", "people"]
    expected = ibtree.beta_path(problem)
    nodes, beta_star = expected.node_table()
    assert [row[:-1] for row in document["nodes"]] == nodes.tolist()
    np.testing.assert_allclose([np.inf if row[-1] is None else row[-1] for row in document["nodes"]], beta_star)
    breakpoints = document["breakpoints"]
    assert len(breakpoints) > 1
    for beta, n_leaves, _i_tx, _i_ty in breakpoints:  # and the direct search around each breakpoint
        tree = ibtree.q_tree_search(problem, beta * (1 + NEAR))
        assert interior_at(document, beta * (1 + NEAR)) == set(map(tuple, tree.interior.tolist()))
        assert tree.n_leaves == n_leaves
    plane = expected.information_plane()
    for name in ("occupancy", "terrain", "people"):
        assert f"{name} (weight" in out and f"up to {plane[name][-1]:.6f} bits" in out
    code, _out, err = run(["path", path, *options, "--chunk", "4", "--json", tmp_path / "c.json"], capsys)
    assert code == 2 and err.count("\n") == 1 and "--relevant/--private" in err
    assert not (tmp_path / "c.json").exists()


# -- chunked maps ------------------------------------------------------------------------------
@pytest.fixture
def zarr_map(tmp_path):
    """A 40 x 56 uint8 zarr map and the in-memory problem of its occupancy v / 255."""
    zarr = pytest.importorskip("zarr")
    from ibtree.io.synthetic import synthetic_block

    shape = (40, 56)
    values = (synthetic_block(shape, (0, 0), shape, seed=4) // 16 * 16).astype(np.uint8)
    values[np.random.default_rng(1).random(shape) < 0.03] = 255
    path = tmp_path / "map.zarr"
    zarr.open_group(str(path), mode="w").create_array("occupancy", shape=shape, chunks=(16, 16), dtype="uint8")[...] = (
        values
    )
    return path, ibtree.Problem.from_occupancy(values / 255.0)


def test_path_of_a_zarr_map_writes_the_in_memory_curve_and_the_node_table(zarr_map, tmp_path, capsys):
    zarr = pytest.importorskip("zarr")
    path, problem = zarr_map
    direct = ibtree.beta_path(problem)
    out_json, nodes = tmp_path / "p.json", tmp_path / "nodes.zarr"
    code, out, err = run(["path", path, "--chunk", "16", "--json", out_json, "--nodes", nodes], capsys)
    assert code == 0 and err == ""
    document = strict_json(out_json)
    assert document["format"] == "ibtree.path/1" and document["shape"] == [40, 56] and document["depth"] == 6
    assert document["node_table"] == str(nodes) and document["chunk_side"] == 16
    rows = np.array(document["breakpoints"], dtype=float)
    table = direct.breakpoints
    # This map's ties are exact at both scales: the same breakpoints, one for one.
    assert rows.shape == (len(table), 4)
    np.testing.assert_allclose(rows[:, 0], table.beta, rtol=1e-9)
    np.testing.assert_array_equal(rows[:, 1], table.n_leaves)
    np.testing.assert_allclose(rows[:, 2:], np.column_stack([table.I_TX, table.I_TY]), rtol=1e-9, atol=1e-13)
    group = zarr.open_group(str(nodes), mode="r")
    for level, expected in enumerate(direct.beta_star):
        np.testing.assert_allclose(group[f"level_{level}"][...], expected, rtol=1e-9)
    assert f"breakpoints {len(table)}," in out and "chunks  12 of side 16" in out


@pytest.mark.parametrize("option, budgets", [("--beta-for-leaves", [1, 30, 400, 10**6]), ("--beta-for-bits", [0, 2.5])])
def test_solve_zarr_beta_for_a_budget_is_the_in_memory_path_tree(zarr_map, tmp_path, capsys, option, budgets):
    path, problem = zarr_map
    direct = ibtree.beta_path(problem)
    for budget in budgets:
        out_json = tmp_path / f"t{budget}.json"
        code, out, err = run(["solve", path, option, budget, "--chunk", "16", "--json", out_json], capsys)
        assert code == 0 and err == ""
        document = strict_json(out_json)
        tree = direct.with_max_leaves(budget) if option == "--beta-for-leaves" else direct.with_max_bits(budget)
        assert document["leaves"] == tree.leaves.tolist()
        assert (document["beta"] is None) == math.isinf(tree.beta)
        if document["beta"] is not None:
            assert document["beta"] == pytest.approx(tree.beta, rel=1e-9)
        assert document["metrics"]["I_TY"] == pytest.approx(tree.I_TY, rel=1e-12, abs=1e-15)


def test_chunked_path_errors_are_one_line_and_write_nothing(zarr_map, tmp_path, capsys):
    path, _problem = zarr_map
    out_json = tmp_path / "p.json"
    (tmp_path / "taken.zarr").mkdir()
    before = sorted(p.name for p in tmp_path.iterdir())
    cases = [
        (["path", path, "--json", out_json, "--nodes", tmp_path / "taken.zarr"], "exists already"),
        (["path", path, "--json", out_json, "--chunk", "12"], "--chunk: expected a power of two"),
        (["path", path, "--json", out_json, "--prior", "w.npy"], "'prior' array"),
        (["path", path, "--json", out_json, "--scheduler", "fast"], "--scheduler: expected threads"),
        (["solve", path, "--beta-for-leaves", "0", "--json", out_json], "--beta-for-leaves: expected an integer"),
    ]
    for argv, message in cases:
        code, out, err = run(argv, capsys)
        assert code == 2 and out == "", argv
        assert err.startswith("ibtree: error: ") and err.count("\n") == 1 and message in err, (argv, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == before
