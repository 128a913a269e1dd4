"""What several commands share on the way out: the summary lines of a solved abstraction
(``solve``, in memory or chunked) and the sweep report with its summary table (``demo`` and
``sweep``)."""

from __future__ import annotations

import time
from pathlib import Path

import click

from ..errors import InputError
from ..report.figures import STYLES, format_beta
from ..report.page import report_file_count, write_report
from ..report.runs import report_run, summary_records


def summary_lines(tree) -> list[str]:
    """Human-readable summary of an abstraction (one fact per line)."""
    chooser = (
        "best tree within a budget (no beta)"
        if tree.algorithm == "budget"
        else f"algorithm {tree.algorithm}, beta {format_beta(tree.beta)}"
    )
    share = f" ({tree.I_TY / tree.I_XY:.2%})" if tree.I_XY > 0 else ""
    information = (
        f"I(T;Y)  {tree.I_TY:.6f} bits of I(X;Y) = {tree.I_XY:.6f}{share}"
        if getattr(tree, "variables", None) is None  # several variables: the weighted sum, each below
        else f"weighted sum_i w_i I(T;Y_i) - sum_j v_j I(T;Z_j) = {tree.I_TY:.6f} bits "
        f"({tree.I_XY:.6f} at full resolution)"
    )
    return [
        f"grid {'x'.join(map(str, tree.shape))} (depth {tree.depth}), {chooser}",
        f"leaves  {tree.n_leaves} of {tree.n_cells} cells ({tree.n_leaves / tree.n_cells:.4%})",
        information,
        f"I(T;X)  {tree.I_TX:.6f} bits of H(X) = {tree.H_X:.6f}",
        f"L       {tree.lagrangian:.6f} bits",
    ]


def sweep_report(out_dir, specs, betas, *, map_rgb, title, intro, viewers=()) -> None:
    """Run :func:`~ibtree.report.figures.report_run` on every spec (its keyword arguments) with a
    progress bar on stderr, write the report, print the summary."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out: {out} exists and is not a folder")
    started = time.perf_counter()
    runs = []
    columns = (TextColumn("{task.description:<24}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=Console(stderr=True)) as progress:
        for spec in specs:
            task = progress.add_task(f"sweep {spec['slug']}", total=betas.size)
            runs.append(report_run(betas=betas, on_step=lambda _beta, t=task: progress.advance(t), **spec))
        task = progress.add_task("figures and report", total=report_file_count(runs) + len(viewers))
        created = not out.exists()
        out.mkdir(parents=True, exist_ok=True)
        try:
            written = write_report(
                out,
                runs,
                map_rgb=map_rgb,
                title=title,
                intro=intro,
                on_file=lambda _name: progress.advance(task),
                viewers=viewers,
            )
        except BaseException:
            if created and not any(out.iterdir()):
                out.rmdir()
            raise
    _print_summary([record for run in runs for record in summary_records(run)])
    elapsed = time.perf_counter() - started
    click.echo(f"wrote {len(written)} files to {out} in {elapsed:.1f} s; open {out / 'report.html'}")


def _print_summary(records) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title="Greedy and Q-tree search at the rendered betas (bits)")
    for header in ("prior", "algorithm", "beta", "leaves", "|T|/|X|", "I(T;Y)/I(X;Y)", "I(T;X)/H(X)", "L"):
        table.add_column(header, justify="left" if header in ("prior", "algorithm") else "right", overflow="fold")
    previous = None
    for record in sorted(records, key=lambda r: (r["prior"] != "uniform", r["prior"], r["beta"], r["algorithm"])):
        if previous is not None and record["prior"] != previous:
            table.add_section()
        previous = record["prior"]
        table.add_row(
            record["prior"],
            STYLES[record["algorithm"]]["label"],
            format_beta(record["beta"]),
            str(record["n_leaves"]),
            f"{record['leaf_ratio']:.4f}",
            f"{record['relevant_ratio']:.4f}",
            f"{record['compression_ratio']:.4f}",
            f"{record['lagrangian']:.5f}",
        )
    Console(width=max(100, Console().width)).print(table)
