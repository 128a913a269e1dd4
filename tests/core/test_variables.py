"""Several variables in one objective: relevant ones kept, private ones hidden.

Every expected value is computed independently of ibtree's level pass: the joints are built
here from the raw input arrays, trees are scored from their encoders with
``scipy.stats.entropy`` (``oracle.measures_from_encoder``) and the brute-force oracle
enumerates every pruned tree (``oracle.enumerate_trees``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ibtree
from handmade import blocky, raw_joint
from oracle import enumerate_trees, measures_from_encoder
from strategies import betas

BETAS = [0.3, 1.0, 2.5, 7.0, 20.0, 90.0, 1e4, math.inf]


def padded(joint: np.ndarray) -> np.ndarray:
    """``joint`` embedded in the cube of side 2**depth with zero mass outside (by hand)."""
    grid = joint.shape[:-1]
    side = 1 << int(max(grid) - 1).bit_length()
    out = np.zeros((side,) * len(grid) + joint.shape[-1:])
    out[tuple(slice(0, s) for s in grid)] = joint
    return out


class Case:
    """A several-variable map with its brute-force table: every pruned tree's I(T;V) per
    variable, H(T) and number of leaves."""

    def __init__(self, relevant, private=None, weights=None, prior=None):
        self.relevant, self.private = dict(relevant), dict(private or {})
        self.weights, self.prior = dict(weights or {}), prior
        self.problem = ibtree.Problem.from_variables(self.relevant, self.private, self.weights, prior=prior)
        self.names = list(self.relevant) + list(self.private)
        self.signed = np.array([self.weights.get(n, 1.0) * (1 if n in self.relevant else -1) for n in self.names])
        arrays = {**self.relevant, **self.private}
        self.joints = {n: raw_joint(arrays[n], prior) for n in self.names}
        depth = self.problem.depth
        tables = [enumerate_trees(padded(self.joints[n]), depth) for n in self.names]
        self.info = np.stack([scores[:, 0] for scores, _ in tables], axis=1)  # (trees, variables)
        self.cost = tables[0][0][:, 1]
        self.n_leaves = tables[0][0][:, 2]
        self.weighted = self.info @ self.signed

    def best(self, beta: float) -> float:
        return float((self.weighted - (0.0 if math.isinf(beta) else self.cost / beta)).max())

    def encoder_information(self, tree) -> dict[str, float]:
        encoder = np.asarray(tree.encoder)
        return {n: measures_from_encoder(self.joints[n], encoder)[0] for n in self.names}

    def encoder_cost(self, tree) -> float:
        return measures_from_encoder(self.joints[self.names[0]], np.asarray(tree.encoder))[1]


def interior_set(tree) -> set:
    return set(map(tuple, tree.interior.tolist()))


def random_case(seed: int, shape=(8, 8)) -> Case:
    """2 to 4 variables, K = 2 or 3, at least one private, random weights and prior."""
    rng = np.random.default_rng(seed)
    count = int(rng.integers(2, 5))
    n_private = int(rng.integers(1, count))
    arrays = [blocky(rng, shape, int(rng.integers(2, 4)), int(rng.choice([1, 2, 4]))) for _ in range(count)]
    relevant = {f"y{i}": arrays[i] for i in range(count - n_private)}
    private = {f"z{i}": arrays[i] for i in range(count - n_private, count)}
    weights = {name: float(rng.uniform(0.2, 2.5)) for name in list(relevant) + list(private)}
    prior = rng.random(shape) ** 2 if rng.random() < 0.5 else None
    return Case(relevant, private, weights, prior)


ORACLE_SEEDS = list(range(8))


@pytest.fixture(scope="module", params=ORACLE_SEEDS)
def oracle_case(request):
    return random_case(request.param)


@pytest.fixture(scope="module")
def padded_case():
    """A 7 x 5 map (padding, a zero-prior strip) with three variables, one of them private."""
    return random_case(100, shape=(7, 5))


def look_through_case() -> Case:
    """The root's combined gain is negative (it reveals the private half-split) while the
    top-left quadrant holds a relevant checkerboard worth more than that loss."""
    occupancy = np.zeros((4, 4))
    occupancy[:2, :2] = [[1.0, 0.0], [0.0, 1.0]]
    people = np.zeros((4, 4))
    people[:, :2] = 1.0
    as_classes = lambda p: np.stack([1 - p, p], axis=-1)  # noqa: E731
    return Case({"occupancy": as_classes(occupancy)}, {"people": as_classes(people)}, {"people": 0.4})


# -- one relevant variable of weight 1 is the paper's problem ---------------------------------
ONE_VARIABLE_MAPS = {
    "random 37x23 K=2": lambda rng: (rng.dirichlet(np.ones(2), size=(37, 23)), None),
    "blocks 16x16 K=3 prior": lambda rng: (blocky(rng, (16, 16), 3, 4), rng.random((16, 16))),
    "3-D 9x8x5 K=4": lambda rng: (rng.dirichlet(np.ones(4), size=(9, 8, 5)), None),
    "1-D 300 K=2 zero prior": lambda rng: (
        blocky(rng, (300,), 2, 2),
        np.where(rng.random(300) < 0.3, 0.0, 1.0),
    ),
    "fused-size 520x520 K=2": lambda rng: (blocky(rng, (520, 520), 2, 1), rng.random((520, 520))),
}


def todays_problems(conditional, prior):
    """The map as today's one-variable problems: from the K-class array and, for K = 2,
    from its occupancy p(y=1|x) (normalised here)."""
    problems = {"from_conditional": ibtree.Problem.from_conditional(conditional, prior=prior)}
    if conditional.shape[-1] == 2:
        occupancy = conditional[..., 1] / (conditional[..., 0] + conditional[..., 1])
        problems["from_occupancy"] = ibtree.Problem.from_occupancy(occupancy, prior=prior)
    return problems


@pytest.mark.parametrize("name", sorted(ONE_VARIABLE_MAPS))
def test_one_relevant_variable_of_weight_one_gives_todays_trees(name):
    conditional, prior = ONE_VARIABLE_MAPS[name](np.random.default_rng(sorted(ONE_VARIABLE_MAPS).index(name)))
    several = ibtree.compute_levels(ibtree.Problem.from_variables({"map": conditional}, prior=prior))
    path = ibtree.beta_path(several)
    for how, problem in todays_problems(conditional, prior).items():
        today = ibtree.compute_levels(problem)
        for beta in (0.5, 40.0, math.inf) if problem.n_cells > 10_000 else (0.5, 3.0, 40.0, 1e3, math.inf):
            for search in (ibtree.q_tree_search, ibtree.greedy_search):
                expected, got = search(today, beta), search(several, beta)
                assert got.leaves.tolist() == expected.leaves.tolist(), how
                for measure in ("I_TY", "I_TX", "I_XY", "H_X", "lagrangian"):
                    assert getattr(got, measure) == pytest.approx(getattr(expected, measure), rel=1e-12, abs=1e-12)
                assert got.information["map"] == pytest.approx(expected.I_TY, rel=1e-12, abs=1e-12)
                np.testing.assert_allclose(got.p_v_given_t("map"), expected.p_y_given_t, rtol=1e-12, atol=1e-15)
        expected = ibtree.beta_path(today).breakpoints.beta
        # A critical beta is a ratio B / A of node sums, which loses a few digits to cancellation
        # where the two passes (fused compiled or numpy, p(y=0|x) as given or as 1 - p) round apart.
        np.testing.assert_allclose(path.breakpoints.beta, expected, rtol=1e-9)


# -- the brute-force oracle, several variables ------------------------------------------------
def test_the_oracle_cases_have_private_variables(oracle_case):
    # Not vacuous: every case hides something (the negative gains are checked below).
    assert oracle_case.problem.variables is not None
    assert any(v.role == "private" for v in oracle_case.problem.variables)


def test_some_oracle_cases_have_negative_combined_gains():
    negative = [
        seed for seed in ORACLE_SEEDS if any((a < 0).any() for a in ibtree.compute_levels(random_case(seed).problem).a)
    ]
    assert len(negative) >= len(ORACLE_SEEDS) // 2


@pytest.mark.parametrize("beta", BETAS)
def test_q_tree_search_reaches_the_brute_force_maximum(oracle_case, beta):
    tree = ibtree.q_tree_search(oracle_case.problem, beta)
    assert tree.lagrangian == pytest.approx(oracle_case.best(beta), abs=1e-9)
    information = oracle_case.encoder_information(tree)
    for name in oracle_case.names:
        assert tree.information[name] == pytest.approx(information[name], abs=1e-11)
    assert tree.I_TX == pytest.approx(oracle_case.encoder_cost(tree), abs=1e-11)
    weighted = sum(s * information[n] for s, n in zip(oracle_case.signed, oracle_case.names))
    assert tree.I_TY == pytest.approx(weighted, abs=1e-10)


@pytest.mark.parametrize("beta", BETAS)
def test_greedy_is_a_subtree_of_q_tree_search_and_no_better(oracle_case, beta):
    greedy = ibtree.greedy_search(oracle_case.problem, beta)
    qtree = ibtree.q_tree_search(oracle_case.problem, beta)
    assert interior_set(greedy) <= interior_set(qtree)
    assert greedy.lagrangian <= oracle_case.best(beta) + 1e-9


@pytest.mark.parametrize("beta", [1.0, 10.0, math.inf])
def test_padded_map_with_zero_prior_reaches_the_maximum(padded_case, beta):
    tree = ibtree.q_tree_search(padded_case.problem, beta)
    assert tree.lagrangian == pytest.approx(padded_case.best(beta), abs=1e-9)
    information = padded_case.encoder_information(tree)
    assert tree.information == pytest.approx(information, abs=1e-11)


def test_q_tree_search_looks_through_a_node_of_negative_gain():
    case = look_through_case()
    levels = ibtree.compute_levels(case.problem)
    assert levels.a[0][0, 0] < 0 < levels.a[0][0, 0] + levels.a[1][0, 0]  # the case itself
    qtree = ibtree.q_tree_search(case.problem, math.inf)
    greedy = ibtree.greedy_search(case.problem, math.inf)
    assert qtree.lagrangian == pytest.approx(case.best(math.inf), abs=1e-12)
    assert qtree.n_leaves == 7 and greedy.n_leaves == 1  # the root, then the quadrant
    path = ibtree.beta_path(case.problem)
    assert math.isfinite(path.beta_star[0][0, 0])
    assert ibtree.beta_path(case.problem, algorithm="greedy").beta_star[0][0, 0] == math.inf
    for beta in list(path.breakpoints.beta * (1 + 1e-9)) + [math.inf]:
        assert path.at(beta).lagrangian == pytest.approx(case.best(beta), abs=1e-12)


def leaf_tables(case, tree):
    """p(t) and p(v|t) of every leaf from the encoder and the raw joints (np.add.at)."""
    codes = np.asarray(tree.encoder).reshape(-1)
    tables = {}
    for name in case.names:
        joint = case.joints[name].reshape(-1, case.joints[name].shape[-1])
        table = np.zeros((tree.n_leaves, joint.shape[1]))
        np.add.at(table, codes, joint)
        tables[name] = table
    return tables


@pytest.mark.parametrize("beta", [2.5, 90.0])
def test_leaf_distributions_of_every_variable_match_the_encoder(oracle_case, beta):
    tree = ibtree.q_tree_search(oracle_case.problem, beta)
    tables = leaf_tables(oracle_case, tree)
    for name, table in tables.items():
        p_t = table.sum(axis=1)
        np.testing.assert_allclose(tree.p_t, p_t, atol=1e-15)
        with np.errstate(invalid="ignore"):
            np.testing.assert_allclose(tree.p_v_given_t(name), table / p_t[:, None], atol=1e-12)
        view = tree.for_variable(name)
        assert view.leaves.tolist() == tree.leaves.tolist()
        np.testing.assert_array_equal(view.p_y_given_t, tree.p_v_given_t(name))
        assert view.I_TY == tree.information[name]
        info, cost = measures_from_encoder(oracle_case.joints[name], np.asarray(tree.encoder))
        assert view.lagrangian == pytest.approx(info - cost / beta, abs=1e-11)


# -- the beta-path and the budgets ------------------------------------------------------------
@pytest.mark.parametrize("algorithm", ["qtree", "greedy"])
def test_beta_path_equals_the_direct_search_around_every_breakpoint(oracle_case, algorithm):
    search = ibtree.q_tree_search if algorithm == "qtree" else ibtree.greedy_search
    levels = ibtree.compute_levels(oracle_case.problem)
    path = ibtree.beta_path(levels, algorithm=algorithm)
    plane = path.information_plane()
    probes = [(float(b) * (1 + 1e-9), j) for j, b in enumerate(path.breakpoints.beta)]
    probes += [(float(b) * (1 - 1e-9), j - 1) for j, b in enumerate(path.breakpoints.beta) if b > 0]
    for beta, j in probes:
        direct, from_path = search(levels, beta), path.at(beta)
        assert from_path.leaves.tolist() == direct.leaves.tolist()
        if j >= 0:
            for name in oracle_case.names:
                assert plane[name][j] == pytest.approx(direct.information[name], abs=1e-12)
            assert path.breakpoints.I_TY[j] == pytest.approx(direct.I_TY, abs=1e-12)
        if algorithm == "qtree":
            assert from_path.lagrangian == pytest.approx(oracle_case.best(beta), abs=1e-9)


@pytest.mark.parametrize("max_leaves", [1, 2, 4, 7, 10, 13, 22, 40, 64])
def test_best_tree_within_leaves_equals_the_brute_force(oracle_case, max_leaves):
    result = ibtree.best_tree(oracle_case.problem, max_leaves=max_leaves)
    tree = result.abstraction
    feasible = oracle_case.n_leaves <= max_leaves  # an 8 x 8 map: every leaf is inside
    best = float(oracle_case.weighted[feasible].max())
    assert tree.n_leaves <= max_leaves
    assert tree.I_TY == pytest.approx(best, abs=1e-9)
    fewest = oracle_case.n_leaves[feasible & (oracle_case.weighted >= best - 1e-9)].min()
    assert tree.n_leaves == fewest
    information = oracle_case.encoder_information(tree)
    assert tree.information == pytest.approx(information, abs=1e-11)


# -- Hypothesis: the theorems on random several-variable maps ---------------------------------
@st.composite
def several_variables(draw):
    ndim = draw(st.sampled_from([1, 2, 3]))
    side = {1: 16, 2: 8, 3: 4}[ndim]
    shape = tuple(draw(st.integers(1, side)) for _ in range(ndim))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    count = draw(st.integers(2, 4))
    n_private = draw(st.integers(0, count - 1))
    arrays = [blocky(rng, shape, draw(st.integers(2, 3)), draw(st.sampled_from([1, 2, 4]))) for _ in range(count)]
    weights = [draw(st.sampled_from([0.0, 0.3, 1.0, 2.0, 5.0])) for _ in range(count)]
    relevant = {f"y{i}": arrays[i] for i in range(count - n_private)}
    private = {f"z{i}": arrays[i] for i in range(count - n_private, count)}
    names = list(relevant) + list(private)
    weight_map = {n: (w if n in private else max(w, 0.1)) for n, w in zip(names, weights)}
    prior = None if draw(st.booleans()) else np.where(rng.random(shape) < 0.3, 0.0, rng.random(shape))
    if prior is not None and prior.sum() == 0:
        prior.reshape(-1)[0] = 1.0
    return ibtree.Problem.from_variables(relevant, private, weight_map, prior=prior)


@settings(max_examples=60)
@given(problem=several_variables(), low=betas, high=betas, algorithm=st.sampled_from(["qtree", "greedy"]))
def test_several_variable_trees_are_nested_in_beta(problem, low, high, algorithm):
    low, high = sorted([low, high])
    search = ibtree.q_tree_search if algorithm == "qtree" else ibtree.greedy_search
    levels = ibtree.compute_levels(problem)
    small, large = search(levels, low), search(levels, high)
    assert interior_set(small) <= interior_set(large)
    for name in problem.variables.names:  # every a_V >= 0: information grows with the tree
        assert small.information[name] <= large.information[name] + 1e-12


@settings(max_examples=60)
@given(problem=several_variables(), beta=betas)
def test_several_variable_greedy_is_a_subtree_of_q_tree_search(problem, beta):
    levels = ibtree.compute_levels(problem)
    greedy, qtree = ibtree.greedy_search(levels, beta), ibtree.q_tree_search(levels, beta)
    assert interior_set(greedy) <= interior_set(qtree)
    assert qtree.lagrangian >= greedy.lagrangian - 1e-12


@settings(max_examples=60)
@given(problem=several_variables(), beta=betas)
def test_several_variable_node_sums_equal_the_encoders_measures(problem, beta):
    tree = ibtree.q_tree_search(problem, beta)
    encoder = np.asarray(tree.encoder)
    weight = np.asarray(problem.weight)
    conditional = np.asarray(problem.conditional)
    for variable in problem.variables:
        joint = np.moveaxis(conditional[variable.columns], 0, -1) * weight[..., None]
        info, cost = measures_from_encoder(joint, encoder)
        assert tree.information[variable.name] == pytest.approx(info, abs=1e-11)
        assert tree.I_TX == pytest.approx(cost, abs=1e-11)
        assert tree.information[variable.name] <= tree.information_xv[variable.name] + 1e-12


@settings(max_examples=60)
@given(problem=several_variables())
def test_several_variable_path_agrees_with_q_tree_search_at_its_breakpoints(problem):
    levels = ibtree.compute_levels(problem)
    path = ibtree.beta_path(levels)
    for beta in path.breakpoints.beta[:20]:
        beta = float(beta) * (1 + 1e-9)
        assert path.at(beta).leaves.tolist() == ibtree.q_tree_search(levels, beta).leaves.tolist()


# -- bad input ----------------------------------------------------------------------------------
GOOD = np.full((4, 4, 2), 0.5)


BAD_INPUT = {
    "different grids": (dict(relevant={"a": GOOD}, private={"b": np.full((4, 5, 2), 0.5)}), "differs from the grid"),
    "rows not summing to 1": (dict(relevant={"a": np.full((4, 4, 2), 0.6)}), "sums to 1.2"),
    "negative weight": (dict(relevant={"a": GOOD}, private={"b": GOOD}, weights={"b": -1.0}), "expected a number >= 0"),
    "NaN weight": (dict(relevant={"a": GOOD}, weights={"a": float("nan")}), "finite number"),
    "zero relevant weight": (dict(relevant={"a": GOOD}, weights={"a": 0.0}), "expected a number > 0"),
    "unknown name": (dict(relevant={"a": GOOD}, weights={"c": 1.0}), "'c' is not a variable"),
    "repeated name": (dict(relevant={"a": GOOD}, private={"a": GOOD}), "given twice"),
    "no relevant variable": (dict(relevant={}, private={"b": GOOD}), "at least one relevant"),
    "one class": (dict(relevant={"a": np.ones((4, 4, 1))}), "K >= 2"),
    "NaN probability": (dict(relevant={"a": np.where(np.eye(4)[..., None] > 0, np.nan, GOOD)}), "NaN"),
}


@pytest.mark.parametrize("case", sorted(BAD_INPUT))
def test_bad_several_variable_input_is_one_line_naming_it(case):
    arguments, message = BAD_INPUT[case]
    with pytest.raises(ibtree.InputError) as raised:
        ibtree.Problem.from_variables(**arguments)
    assert message in str(raised.value)
    assert "\n" not in str(raised.value)


def test_read_only_float64_inputs_are_kept_as_views_and_others_copied():
    occupancy = np.random.default_rng(4).dirichlet(np.ones(2), size=(6, 5))
    occupancy.setflags(write=False)
    terrain = np.asfortranarray(np.random.default_rng(5).dirichlet(np.ones(3), size=(6, 5)))
    people = np.random.default_rng(6).dirichlet(np.ones(2), size=(6, 5))
    problem = ibtree.Problem.from_variables({"occupancy": occupancy}, {"terrain": terrain, "people": people})
    kept, copied, writable = problem.variable_inputs
    assert np.shares_memory(kept, occupancy) and not kept.flags.writeable
    assert not np.shares_memory(copied, terrain) and copied.flags.c_contiguous
    # The caller's writable array is copied: changing it afterwards leaves the problem as it was.
    assert not np.shares_memory(writable, people) and not writable.flags.writeable
    before = writable.copy()
    people[...] = 0.5
    np.testing.assert_array_equal(writable, before)
    np.testing.assert_array_equal(copied, terrain)
    # Each variable's one-variable form: its rows divided by their sums, computed here.
    sums = terrain[..., 0] + terrain[..., 1] + terrain[..., 2]
    np.testing.assert_array_equal(
        problem.variable_problems[1].conditional, np.moveaxis(terrain / sums[..., None], -1, 0)
    )
    expected = occupancy[..., 1] / (occupancy[..., 0] + occupancy[..., 1])
    np.testing.assert_array_equal(problem.variable_problems[0].occupancy, expected)


def test_more_variables_than_the_compiled_pass_takes_use_the_numpy_pass():
    from ibtree.core.levels import compute_levels
    from ibtree.core.variable_kernels import MAX_INPUTS

    rng = np.random.default_rng(8)
    arrays = {f"v{i}": blocky(rng, (4, 4), 2, 1) for i in range(MAX_INPUTS + 1)}
    problem = ibtree.Problem.from_variables(dict(list(arrays.items())[:3]), dict(list(arrays.items())[3:]))
    asked, numpy_levels = compute_levels(problem, fused=True), compute_levels(problem, fused=False)
    for level in range(problem.depth):
        np.testing.assert_array_equal(asked.a[level], numpy_levels.a[level])
    case = Case(dict(list(arrays.items())[:3]), dict(list(arrays.items())[3:]))
    assert ibtree.q_tree_search(asked, 5.0).lagrangian == pytest.approx(case.best(5.0), abs=1e-12)
