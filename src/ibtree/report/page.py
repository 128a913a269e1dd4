"""The HTML report of a beta sweep: every figure, rendering and viewer page, ``sweep.csv`` and
``report.html``, written all or nothing (:class:`~ibtree.export.staging.StagedOutputs`).

Its style sheet is package data (``report/data/report.css``); every text placed in the page
is escaped.
"""

from __future__ import annotations

import html
import urllib.parse
from collections.abc import Callable, Sequence
from importlib import resources
from pathlib import Path

import numpy as np

from ..core.path import beta_path
from ..export.image import render_indexed
from ..export.staging import StagedOutputs
from .figures import (
    STYLES,
    budget_figure,
    cardinality_figure,
    format_beta,
    information_plane_figure,
    map_figure,
    ratio,
    relevant_information_figure,
    save_figure,
    variable_plane_figure,
)
from .pictures import image_plane, mark_point, plane_point, png_scale
from .runs import ReportRun, summary_records
from .sweep import Sweep, write_sweep_csv

__all__ = ["REPORT_POLICY", "report_file_count", "write_report"]


def report_file_count(runs: Sequence[ReportRun]) -> int:
    """The number of files :func:`write_report` writes for ``runs`` (for a progress bar)."""
    per_run = (
        3
        + 2 * len(run.render_betas)
        + (run.prior is not None)
        + (run.budget_curve is not None)
        + (run.sweep.levels.problem.variables is not None)
        for run in runs
    )
    return 3 + sum(per_run)


def _variable_plane(sweep) -> tuple:
    """For a several-variable sweep, its information plane with one curve per variable (the
    lines from Q-tree search's exact beta-path); nothing for one variable."""
    if sweep.levels.problem.variables is None:
        return ()

    def builder(sweep, *, exact, title):
        return variable_plane_figure(sweep, exact=beta_path(sweep.levels), title=title)

    text = (
        "Information plane of every variable: I(T;V)/I(X;V) of Q-tree search's trees against "
        "I(T;X)/H(X), one curve per variable (relevant ones kept, private ones hidden)."
    )
    return (("variable_plane", builder, text),)


def write_report(
    out_dir,
    runs: Sequence[ReportRun],
    *,
    map_rgb: np.ndarray,
    title: str,
    intro: str,
    on_file: Callable[[str], None] | None = None,
    viewers: Sequence[tuple[str, str, str]] = (),
) -> list[Path]:
    """Write every figure, ``sweep.csv`` and ``report.html`` into ``out_dir``, all or nothing.

    Parameters
    ----------
    out_dir : path
        An existing folder.
    runs : sequence of ReportRun
        One per prior.
    map_rgb : ndarray of uint8, shape (rows, columns, 3)
        The map's cell colours (see :func:`map_figure`).
    title, intro : str
        The report's heading and first paragraph (plain text).
    on_file : callable, optional
        Called with each file name once it is staged (progress).
    viewers : sequence of (file name, caption, HTML document), optional
        Interactive viewer pages (:func:`ibtree.report.viewer.viewer_html`), written beside the
        report and embedded in it (an ``<iframe>`` each; the pages are self-contained).

    Returns
    -------
    list of Path
        The files written, ``report.html`` last.
    """
    out_dir = Path(out_dir)
    written: list[Path] = []
    sections: list[str] = []

    def stage(name: str) -> Path:
        written.append(out_dir / name)
        return staged.path_for(out_dir / name)

    def done(name: str) -> None:
        if on_file is not None:
            on_file(name)

    with StagedOutputs() as staged:
        figures_html = []
        save_figure(map_figure(map_rgb, title="The map: p(occupied | x) per cell"), stage("map.png"))
        done("map.png")
        figures_html.append(
            _figure_html(
                "map.png",
                "The environment: each cell shaded by its probability of being occupied "
                "(white free, red occupied). Blue-grey marks cells nobody observed (unknown), if any.",
            )
        )
        for run in runs:
            if run.prior is not None:
                name = f"map_prior_{run.slug}.png"
                mean = None if run.prior_mean is None else plane_point(run.prior_mean)
                save_figure(
                    map_figure(map_rgb, prior=image_plane(run.prior), mean=mean, title="The map with p(x) overlaid"),
                    stage(name),
                )
                done(name)
                figures_html.append(
                    _figure_html(
                        name,
                        f"The same map with the prior {run.sweep.label} overlaid: the darker a cell, the "
                        "more mass p(x) puts on it (black is the maximum)."
                        + (" The cross marks the mean." if mean is not None else ""),
                    )
                )
        sections.append(_section("The environment", "", figures_html))

        for run in runs:
            sweep = run.sweep
            parts = []
            for kind, builder, text in (
                (
                    "cardinality",
                    cardinality_figure,
                    "Relative number of leaves |Omega_T| / |Omega_X| of each algorithm's tree against beta/100. "
                    "Both grow with beta (more resources, finer trees); Q-tree search refines earlier than "
                    "Greedy, which stops where a single split does not pay for itself.",
                ),
                (
                    "relevant_information",
                    relevant_information_figure,
                    "Relevant information kept, I(T;Y) / I(X;Y), against beta/100. It never exceeds 1 (data "
                    "processing, Y -> X -> T). Greedy's tree is a subtree of Q-tree search's, so Q-tree "
                    "search's curve lies on or above Greedy's; it reaches 1 at beta = inf, while Greedy can "
                    "stop short (a split that gains nothing by itself hides the informative splits below it "
                    "from Greedy)." + _at_infinity(sweep),
                ),
                (
                    "information_plane",
                    information_plane_figure,
                    "Information plane: relevant information I(T;Y)/I(X;Y) against compression I(T;X)/H(X). "
                    "Q-tree search is optimal (Theorem Qsearch3), so no tree lies above its curve; Greedy's "
                    "points lie on or below it. Increasing beta moves right.",
                ),
            ) + _variable_plane(sweep):
                name = f"{kind}_{run.slug}.png"
                save_figure(builder(sweep, exact=run.exact, title=f"{run.title}"), stage(name))
                done(name)
                exact_note = (
                    (" Lines are the exact step curves (every critical beta); markers the sampled betas.")
                    if run.exact
                    else " Markers are the sampled betas."
                )
                parts.append(_figure_html(name, text + exact_note))
            if run.budget_curve is not None and run.exact:
                # Hard budgets: what the exact K-leaf tree buys between the path's jumps.
                name = f"budget_{run.slug}.png"
                save_figure(budget_figure(run.budget_curve, run.exact, sweep.I_XY, title=run.title), stage(name))
                done(name)
                parts.append(
                    _figure_html(
                        name,
                        "Relevant information I(T;Y)/I(X;Y) within a hard budget of K leaves (log axis). "
                        "Green: the best tree with at most K leaves (exact dynamic program, ibtree.best_tree). "
                        "Blue and orange: the tree of the largest beta with at most K leaves on the Q-tree "
                        "and Greedy beta-paths, which jump between their breakpoints; every K between two "
                        "jumps gets the smaller tree. The green curve is never below the others.",
                    )
                )
            renders = []
            scale = png_scale(sweep.levels.problem.shape)
            for beta in run.render_betas:
                for name_alg in ("qtree", "greedy"):
                    tree = sweep.solve(name_alg, beta)
                    name = f"render_{run.slug}_{name_alg}_beta{format_beta(beta)}.png"
                    rendering = render_indexed(tree, scale=scale)
                    if run.prior_mean is not None:
                        rendering = mark_point(*rendering, plane_point(run.prior_mean), scale)
                    staged.write_indexed_png(out_dir / name, *rendering)
                    written.append(out_dir / name)
                    done(name)
                    renders.append(
                        (
                            name,
                            f"{STYLES[name_alg]['label']}, beta = {format_beta(beta)}: "
                            f"{tree.n_leaves} leaves, I(T;Y)/I(X;Y) = "
                            f"{float(ratio(tree.I_TY, sweep.I_XY)):.4f}, "
                            f"I(T;X) = {tree.I_TX:.3f} bits",
                        )
                    )
            parts.append(_renders_html(renders))
            text = (
                f"{sweep.betas.size} betas from {format_beta(sweep.betas[0])} to "
                f"{format_beta(sweep.betas[-1])}; I(X;Y) = {sweep.I_XY:.6f} bits, H(X) = {sweep.H_X:.6f} bits, "
                f"|Omega_X| = {sweep.n_cells} cells. Greedy's tree is a subtree of Q-tree search's at "
                f"{int(sweep.greedy_is_subtree.sum())} of {sweep.betas.size} betas. Renderings: each leaf "
                "filled with its p(occupied | t), leaf borders dark grey, unknown cells blue-grey"
                + ("; the cyan cross marks the prior's mean." if run.prior_mean is not None else ".")
                + (f" {run.note}" if run.note else "")
            )
            sections.append(_section(run.title, text, parts, table=_summary_table_html(summary_records(run))))

        # -- the interactive viewer: its pages beside the report, embedded --
        if viewers:
            frames = []
            for name, caption, document in viewers:
                stage(name).write_text(document, encoding="utf-8")
                done(name)
                frames.append(_viewer_frame_html(name, caption))
            sections.append(
                _section(
                    "Every tree: the interactive viewer",
                    "The exact beta-path of each prior in one page: the slider (or the arrow keys) steps "
                    "through every breakpoint, hovering a leaf reads it, clicking the information plane or "
                    "the cardinality curve jumps to that tree; the buttons above the map toggle Q-tree "
                    "search and Greedy. Each viewer is also a standalone page (link below it).",
                    frames,
                )
            )

        write_sweep_csv(stage("sweep.csv"), [run.sweep for run in runs])
        done("sweep.csv")
        document = _page(title, intro, sections)
        stage("report.html").write_text(document, encoding="utf-8")
        done("report.html")
    return written


def _at_infinity(sweep: Sweep) -> str:
    """`` At beta = inf: ...`` with both algorithms' I(T;Y)/I(X;Y), when the sweep has inf."""
    if not (np.isinf(sweep.betas[-1]) and sweep.I_XY > 0):
        return ""
    qtree, greedy = (sweep.curves[name].I_TY[-1] / sweep.I_XY for name in ("qtree", "greedy"))
    return f" At beta = inf: Q-tree search {qtree:.6f}, Greedy {greedy:.6f}."


def _css() -> str:
    return resources.files("ibtree.report").joinpath("data", "report.css").read_text(encoding="utf-8")


def _figure_html(name: str, caption: str, css_class: str = "") -> str:
    attribute = f' class="{css_class}"' if css_class else ""
    link = _link(name)
    return (
        f'<figure{attribute}><a href="{link}"><img src="{link}" '
        f'alt="{html.escape(name)}"></a><figcaption>{html.escape(caption)}</figcaption></figure>'
    )


def _link(name: str) -> str:
    """A file beside the report as an attribute value: a relative URL (``%``-quoted, so no
    ``:``, ``#`` or ``?`` in a name makes it a scheme, fragment or query), then HTML-escaped."""
    return html.escape(urllib.parse.quote(name))


def _viewer_frame_html(name: str, caption: str) -> str:
    source = _link(name)
    return (
        f'<figure class="viewer"><iframe src="{source}" title="{html.escape(caption)}">'
        f'</iframe><figcaption>{html.escape(caption)} (<a href="{source}">open alone</a>)'
        "</figcaption></figure>"
    )


def _renders_html(renders: list[tuple[str, str]]) -> str:
    items = "".join(_figure_html(name, caption, "render") for name, caption in renders)
    return f"<h3>Renderings (Q-tree search and Greedy)</h3><div>{items}</div>"


def _section(heading: str, text: str, parts: list[str], table: str = "") -> str:
    paragraph = f"<p>{html.escape(text)}</p>" if text else ""
    return f"<section><h2>{html.escape(heading)}</h2>{paragraph}{table}{''.join(parts)}</section>"


def _summary_table_html(records: list[dict[str, object]]) -> str:
    header = (
        "<tr><th>algorithm</th><th>beta</th><th>leaves</th><th>|T|/|X|</th>"
        "<th>I(T;Y)/I(X;Y)</th><th>I(T;X)/H(X)</th><th>L (bits)</th></tr>"
    )
    rows = "".join(
        f'<tr><td class="name">{STYLES[r["algorithm"]]["label"]}</td><td>{format_beta(r["beta"])}</td>'
        f"<td>{r['n_leaves']}</td><td>{r['leaf_ratio']:.4f}</td><td>{r['relevant_ratio']:.4f}</td>"
        f"<td>{r['compression_ratio']:.4f}</td><td>{r['lagrangian']:.6f}</td></tr>"
        for r in records
    )
    return f"<table>{header}{rows}</table>"


#: The report's Content-Security-Policy: nothing runs and nothing loads from the network; only
#: its own styles, the figures beside it and the viewer pages it frames.
REPORT_POLICY = "default-src 'none'; style-src 'unsafe-inline'; img-src 'self' file: data:; frame-src 'self' file:"


def _page(title: str, intro: str, sections: list[str]) -> str:
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f'<meta http-equiv="Content-Security-Policy" content="{REPORT_POLICY}">'
        f"<title>{html.escape(title)}</title><style>\n{_css()}</style></head><body>"
        f"<h1>{html.escape(title)}</h1><p>{html.escape(intro)}</p>"
        + "".join(sections)
        + '<p>All measures in bits. The numbers behind every curve: <a href="sweep.csv">sweep.csv</a> '
        "(one row per prior, algorithm and beta).</p></body></html>\n"
    )
