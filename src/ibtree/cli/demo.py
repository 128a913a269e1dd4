"""``ibtree demo``: the paper's numerical example (section 5) on the shipped map, three priors,
with a viewer page per prior."""

from __future__ import annotations

import math

import click
import numpy as np

from ..problem import Problem, gaussian_prior
from ..render import map_image
from ..sweep import (
    DEMO_TRUNCATION,
    PAPER_BETAS,
    PAPER_GAUSSIAN_COV,
    PAPER_GAUSSIAN_MEAN,
    default_map,
    paper_beta_grid,
)
from .common import sweep_report


@click.command()
@click.option("--out", "out_dir", default="ibtree-demo", show_default=True, help="Output folder.")
def demo(out_dir) -> None:
    """Reproduce the paper's numerical example (section 5) on the shipped map.

    Sweeps beta log-spaced from 1 to 1e5 (61 values, plus the paper's 25, 50, 55, 100, 200,
    400, 15000 and inf) with Greedy and Q-tree search, for a uniform p(x), for the paper's
    Gaussian p(x) (mean row 80, column 63; covariance 10 I; cell coordinates) and for the same
    Gaussian truncated to zero beyond 3 standard deviations. Writes the figures, sweep.csv and
    report.html into OUT and prints a summary table.
    """
    occupancy = default_map()
    prior = gaussian_prior(occupancy.shape, PAPER_GAUSSIAN_MEAN, PAPER_GAUSSIAN_COV)
    truncated = gaussian_prior(occupancy.shape, PAPER_GAUSSIAN_MEAN, PAPER_GAUSSIAN_COV, truncate=DEMO_TRUNCATION)
    betas = paper_beta_grid()
    mean_text = ", ".join(f"{v:g}" for v in PAPER_GAUSSIAN_MEAN)
    uniform_problem = Problem.from_occupancy(occupancy)
    radius = DEMO_TRUNCATION * math.sqrt(PAPER_GAUSSIAN_COV)
    specs = [
        dict(problem=uniform_problem, label="uniform", slug="uniform",
             title="Region-agnostic abstraction: uniform p(x)", render_betas=PAPER_BETAS["uniform"]),
        dict(problem=Problem.from_occupancy(occupancy, prior=prior), label="gaussian", slug="gaussian",
             title=f"Region-specific abstraction: Gaussian p(x), mean [{mean_text}], covariance "
             f"{PAPER_GAUSSIAN_COV:g} I",
             render_betas=PAPER_BETAS["gaussian"], prior=prior, prior_mean=PAPER_GAUSSIAN_MEAN,
             note="This is the exact Gaussian, computed in log space: p(x) is positive at every cell (about "
             f"1e-35 of its peak forty cells from the mean, {prior.min() / prior.max():.0e} at the farthest "
             "corner). The sign of dL(t) = "
             "p(t) [JS - H(Pi) / beta] does not depend on the scale of p(t), only on how t's mass is shared "
             "among its children and on what they hold. So where p(x) is tiny but not zero splits can still "
             "pay for themselves: they appear in the renderings far from the mean while carrying a "
             "negligible share of I(T;Y). Almost all of the relevant information is resolved near the mean. "
             "The truncated prior below is the one that looks like the paper's figures."),
        dict(problem=Problem.from_occupancy(occupancy, prior=truncated), label="gaussian_truncated",
             slug="gaussian_truncated",
             title=f"Region-specific abstraction: the same Gaussian, zero beyond {DEMO_TRUNCATION:g} standard "
             f"deviations ({radius:.1f} cells)",
             render_betas=PAPER_BETAS["gaussian"], prior=truncated, prior_mean=PAPER_GAUSSIAN_MEAN,
             note=f"Here p(x) = 0 exactly beyond {DEMO_TRUNCATION:g} standard deviations of the mean "
             f"(gaussian:{','.join(f'{v:g}' for v in PAPER_GAUSSIAN_MEAN)}:{PAPER_GAUSSIAN_COV:g}:"
             f"{DEMO_TRUNCATION:g} on the command line). A node without mass has a(t) = b(t) = 0, so it is "
             "never split: the tree refines only where p(x) > 0 and stays coarse everywhere else, which is "
             "the paper's look ('the algorithm refines only regions for which p(x) > 0'). The two priors "
             f"differ only in the cells beyond the cut-off, which hold {prior[truncated == 0].sum():.1%} of "
             "the exact prior's mass, each below exp(-4.5) = 1.1% of its peak; compare the leaf counts in the "
             "two tables: the exact prior's trees keep growing with beta through splits far from the mean, "
             "the truncated prior's stop once the disc around the mean is resolved. Cells outside the "
             "cut-off are still known (the map observed them): they are drawn with their leaf's mean "
             "occupancy, not as unknown."),
    ]
    intro = (
        "Section 5 of Larsson, Maity and Tsiotras, 'Q-Search Trees', reproduced on the 128 x 128 "
        "occupancy grid shipped with ibtree (the AWS RoboMaker Small House map, 3 x 3 block "
        "averages of its known pixels, unknown blocks p = 0.5; see ibtree/data/README.md). "
        f"Greedy and Q-tree search are run at {betas.size} betas for each prior. Coordinates are "
        "cell indices in array axis order: (row, column), row 0 at the top."
    )
    sweep_report(out_dir, specs, betas, map_rgb=map_image(np.stack([1.0 - occupancy, occupancy], axis=-1)),
                  title="ibtree demo: the numerical example of Q-Search Trees", intro=intro,
                  viewers=_demo_viewers(specs))


def _demo_viewers(specs) -> list[tuple[str, str, str]]:
    """The viewer page of each demo prior, both algorithms: ``(file name, caption, HTML)``."""
    from ..viewer import viewer_html

    pages = []
    for spec in specs:
        problem = spec["problem"]
        # The shipped grid has no unknown cells (its unknown blocks hold p = 0.5), and a cell
        # the Gaussian prior weighs nearly nothing is still known.
        page = viewer_html(problem, known=problem.known, title=f"ibtree demo: {spec['title']}",
                           source=f"demo map, p(x) {spec['label']}")
        pages.append((f"viewer_{spec['slug']}.html", spec["title"], page))
    return pages
