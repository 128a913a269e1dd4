"""Priors p(x): Gaussian priors normalised in log space, and priors with zeros or on a ROS map
never change which cells are known (``ibtree/core/priors.py``)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import ibtree
import ibtree.cli
from cliutil import run
from datafiles import REPO_DATA
from decoders import read_pgm_by_hand
from handmade import unknown_by_hand
from ibtree.export.abstraction_format import abstraction_document
from ibtree.export.geojson import geojson_document
from ibtree.export.image import UNKNOWN_RGB
from ibtree.export.rosmap import ros_map_image
from ibtree.io import read_map


def known_everywhere(tree):
    """Every writer says that every cell is known (no 255, no unknown colour, no unknown leaf)."""
    assert (ros_map_image(tree) != 255).all()
    image = ibtree.render_image(tree, borders=False)
    assert not (image == UNKNOWN_RGB[0]).all(axis=-1).any()
    properties = [feature["properties"] for feature in geojson_document(tree)["features"]]
    assert all(p["unknown"] is False and p["known_fraction"] == 1.0 and p["p_occupied"] is not None for p in properties)
    document = abstraction_document(tree)
    assert document["known"] is None and None not in document["p_y_given_t_display"]


@pytest.mark.parametrize("kind", ["underflow", "exact zeros"])
def test_a_prior_with_zeros_keeps_every_known_cell_known(kind):
    # The issue's case: 256 x 256, mean (10, 10), covariance 10 I. The far cells' density is
    # below the smallest float64 even computed in log space (exp(-6000)), so their weight is 0.
    occupancy = np.random.default_rng(3).random((256, 256)) ** 2
    if kind == "underflow":
        prior = ibtree.gaussian_prior(occupancy.shape, [10, 10], 10.0)
    else:
        prior = ibtree.gaussian_prior(occupancy.shape, [10, 10], 10.0, truncate=3)
    assert (prior == 0).sum() > 50_000
    for beta in (50.0, math.inf):
        tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy, prior=prior), beta)
        assert (tree.p_t == 0).any()  # leaves without mass exist, and are known
        known_everywhere(tree)
        # A weightless leaf shows the plain mean of its cells' occupancy (checked by hand).
        lower, upper = tree.leaf_boxes()
        for j in np.flatnonzero(tree.p_t == 0)[:20]:
            block = occupancy[lower[j, 0] : upper[j, 0], lower[j, 1] : upper[j, 1]]
            assert tree.p_y_given_t_display[j, 1] == pytest.approx(block.mean(), rel=1e-12)
            assert np.isnan(tree.p_y_given_t[j]).all()  # the weighted p(y|t) stays undefined


@pytest.mark.parametrize("prior_text", ["gaussian:262,255:400:2", "gaussian:262,255:4"])
def test_a_prior_on_a_ros_map_changes_weights_never_the_unknown_cells(prior_text, tmp_path, capsys):
    path = REPO_DATA / "ros" / "aws_small_house.yaml"
    unknown = unknown_by_hand(path)
    out = tmp_path / "p.yaml"
    code, _out, err = run(
        [
            "solve",
            path,
            "--beta",
            "500",
            "--prior",
            prior_text,
            "--ros-map",
            out,
            "--geojson",
            tmp_path / "p.geojson",
            "--json",
            tmp_path / "p.json",
        ],
        capsys,
    )
    assert code == 0, err
    np.testing.assert_array_equal(read_pgm_by_hand(out.with_suffix(".pgm")) == 255, unknown)
    data = read_map(path)
    prior = ibtree.cli.parse_prior(prior_text, data.shape)
    assert ((prior == 0) & ~unknown).sum() > 10_000  # zeros (cut off, or underflow) on known cells
    document = json.loads((tmp_path / "p.json").read_text())
    runs = document["known"]["runs"]
    # The mask by hand from its run lengths: alternating values from "first", C order.
    flat = np.repeat([(k % 2 == 0) == document["known"]["first"] for k in range(len(runs))], runs)
    np.testing.assert_array_equal(flat.reshape(unknown.shape), ~unknown)
    for feature in json.loads((tmp_path / "p.geojson").read_text())["features"]:
        if feature["properties"]["known_fraction"] > 0:
            assert feature["properties"]["p_occupied"] is not None


@pytest.mark.parametrize(
    "shape, mean, cov",
    [((400,), [3.0], 1.0), ((90, 70), [10.0, 60.0], [[9.0, 2.0], [2.0, 4.0]]), ((12, 10, 9), [2, 3, 4], 0.5)],
)
def test_gaussian_prior_is_normalised_in_log_space_without_early_underflow(shape, mean, cov):
    from scipy.special import logsumexp
    from scipy.stats import multivariate_normal

    prior = ibtree.gaussian_prior(shape, mean, cov)
    points = np.indices(shape).reshape(len(shape), -1).T
    cov_matrix = cov * np.eye(len(shape)) if np.ndim(cov) == 0 else np.asarray(cov)
    log_exact = multivariate_normal(mean, cov_matrix).logpdf(points)
    log_exact = (log_exact - logsumexp(log_exact)).reshape(shape)
    normal = log_exact > math.log(1e-300)  # representable with full precision
    assert (prior[normal] > 0).all()
    np.testing.assert_allclose(prior[normal], np.exp(log_exact[normal]), rtol=1e-9)
    assert (prior[log_exact < math.log(5e-324) - 1] == 0).all()
    assert prior.sum() == pytest.approx(1.0, rel=1e-12)
    # Truncated at 2 standard deviations: zero exactly beyond, proportional to the exact
    # density inside (renormalised).
    truncated = ibtree.gaussian_prior(shape, mean, cov, truncate=2)
    centred = points - np.asarray(mean, dtype=float)
    squared = np.einsum("ij,jk,ik->i", centred, np.linalg.inv(cov_matrix), centred).reshape(shape)
    inside = squared <= 4
    assert (truncated[~inside] == 0).all() and (truncated[inside] > 0).all()
    ratio = truncated[inside] / prior[inside]
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-9)
    np.testing.assert_allclose(ratio[0], 1 / prior[inside].sum(), rtol=1e-9)
