"""``ibtree demo``: the paper's numerical example (section 5) on the shipped map, three priors,
with a viewer page per prior. The runs and the report's texts are :mod:`ibtree.report.demo`'s."""

from __future__ import annotations

import click

from ..report.demo import DEMO_TITLE, default_map, demo_intro, demo_map_image, demo_specs, demo_viewers, paper_beta_grid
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
    specs = demo_specs(occupancy)
    betas = paper_beta_grid()
    sweep_report(
        out_dir,
        specs,
        betas,
        map_rgb=demo_map_image(occupancy),
        title=DEMO_TITLE,
        intro=demo_intro(betas.size),
        viewers=demo_viewers(specs),
    )
