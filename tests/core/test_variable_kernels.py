"""The fused several-variable pass (``ibtree/core/variable_kernels.py``): equal to the numpy pass
within 1e-12, its vectorisable logarithm within two ulp of numpy's, its compiled checks with the
numpy checks' messages."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ibtree
from handmade import blocky, raw_joint
from oracle import measures_from_encoder

BETAS = [0.3, 1.0, 2.5, 7.0, 20.0, 90.0, 1e4, math.inf]


def interior_set(tree) -> set:
    return set(map(tuple, tree.interior.tolist()))


# -- the fused pass of every variable at once (compiled kernels) ------------------------------
FUSED_MAPS = {
    "2-D 37x23": ((37, 23), None),
    "2-D 16x16 prior with zeros": ((16, 16), "zeros"),
    "3-D 9x8x5": ((9, 8, 5), None),
    "1-D 300 prior": ((300,), "random"),
    "2-D 2x1 (numpy pass: depth 1)": ((2, 1), None),
    "2-D 4x3": ((4, 3), None),
    "2-D 1030x1024 prior (parallel rows)": ((1030, 1024), "random"),
}


def fused_arrays(shape, prior_kind, seed=3):
    """Occupancy and people (K = 2) and terrain (K = 3) with exact 0/1 cells, and a prior."""
    rng = np.random.default_rng(seed)
    occupancy = rng.random(shape)
    occupancy[rng.random(shape) < 0.3] = 0.0
    occupancy[rng.random(shape) < 0.2] = 1.0
    terrain = blocky(rng, shape, 3, 2)
    terrain[rng.random(shape) < 0.3] = [0.0, 1.0, 0.0]
    people = rng.random(shape)
    prior = None
    if prior_kind is not None:
        prior = rng.random(shape)
        if prior_kind == "zeros":
            prior[rng.random(shape) < 0.3] = 0.0
    as_classes = lambda p: np.stack([1 - p, p], axis=-1)  # noqa: E731
    arrays = {"occupancy": as_classes(occupancy), "terrain": terrain, "people": as_classes(people)}
    return arrays, prior


@pytest.mark.parametrize("name", sorted(FUSED_MAPS))
def test_fused_several_variable_pass_equals_the_numpy_pass(name):
    from ibtree.core.levels import compute_levels

    arrays, prior = fused_arrays(*FUSED_MAPS[name])
    problem = ibtree.Problem.from_variables(
        {"occupancy": arrays["occupancy"], "terrain": arrays["terrain"]},
        {"people": arrays["people"]},
        {"terrain": 0.5, "people": 0.7},
        prior=prior,
    )
    numpy_levels = compute_levels(problem, fused=False)
    fused = compute_levels(problem, fused=True)
    for level in range(problem.depth):
        np.testing.assert_allclose(fused.a[level], numpy_levels.a[level], rtol=0, atol=1e-12)
        np.testing.assert_allclose(fused.b[level], numpy_levels.b[level], rtol=0, atol=1e-12)
        np.testing.assert_allclose(fused.mass[level], numpy_levels.mass[level], rtol=0, atol=1e-12)
        for own, reference in zip(fused.by_variable, numpy_levels.by_variable):
            np.testing.assert_allclose(own[level], reference[level], rtol=0, atol=1e-12)
        # The zeros (homogeneous blocks, nodes with one child of mass) are the same zeros.
        np.testing.assert_array_equal(fused.b[level] == 0, numpy_levels.b[level] == 0)
    joints = {n: raw_joint(arrays[n], prior) for n in arrays}
    for beta in BETAS if problem.n_cells < 1 << 16 else [30.0]:  # the large map: one beta
        expected, got = ibtree.q_tree_search(numpy_levels, beta), ibtree.q_tree_search(fused, beta)
        assert interior_set(got) == interior_set(expected)
        encoder = np.asarray(got.encoder)
        for variable in arrays:  # and against the encoder, scored by scipy
            independent = measures_from_encoder(joints[variable], encoder)[0]
            assert got.information[variable] == pytest.approx(expected.information[variable], abs=1e-12)
            assert got.information[variable] == pytest.approx(independent, abs=1e-10)
        assert got.I_TX == pytest.approx(expected.I_TX, abs=1e-12)


def test_vector_phi_is_within_two_ulp_of_numpy():
    from ibtree.core.variable_kernels import KERNELS

    rng = np.random.default_rng(5)
    values = rng.random(1 << 16) * 10.0 ** rng.integers(-307, 1, 1 << 16)
    special = [1.0, 0.5, 2.0, np.sqrt(2.0), np.nextafter(np.sqrt(2.0), 2), 1e-5, 1 - 1e-16, 0.0, 5e-324, 2.3e-308]
    values[: len(special)] = special
    for kernels in (KERNELS.python, KERNELS.compiled()):
        out = np.empty_like(values)
        kernels.phi_many(values, np.empty(2 * values.size, dtype=np.int64), out, values.size)
        normal = values >= np.finfo(np.float64).tiny
        logarithm = np.log(values[normal])
        error = np.abs(out[normal] / values[normal] - logarithm)
        assert (error <= 2 * np.spacing(np.abs(logarithm)) + 1e-300).all()
        assert (out[~normal] == 0.0).all()


@pytest.mark.parametrize("case", sorted(["rows not summing to 1", "NaN probability", "negative", "above 1"]))
def test_compiled_checks_give_the_numpy_checks_message(case, monkeypatch):
    from ibtree.core import variables

    good = np.full((6, 5, 3), 1 / 3)
    bad = good.copy()
    bad[4, 2, 1] = {"rows not summing to 1": 0.5, "NaN probability": np.nan, "negative": -0.25, "above 1": 1.5}[case]
    messages = []
    for compiled in (False, True):
        monkeypatch.setattr(variables, "use_kernels", lambda n_cells, compiled=compiled: compiled)
        with pytest.raises(ibtree.InputError) as raised:
            ibtree.Problem.from_variables({"a": good, "b": bad})
        messages.append(str(raised.value))
    assert messages[0] == messages[1]
    assert "(4, 2" in messages[0] and messages[0].startswith("p(b|x)")
