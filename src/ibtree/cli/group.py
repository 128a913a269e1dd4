"""The ``ibtree`` click group, every command in it, and one run of a command line with its
errors turned into one line on standard error and an exit status.

:func:`ibtree.cli.main` imports this module after it has set the Ctrl-C handling, so that
an interrupt during these imports (click, numpy, the commands) ends like one during a
command.
"""

from __future__ import annotations

import sys

import click

from ..errors import InputError
from . import bench_plan, demo, path, plan, solve, stream, sweep, synth, view

__all__ = ["cli", "run"]


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="ibtree")
def cli() -> None:
    """ibtree: the best multi-resolution abstraction of a map an agent can afford."""


cli.add_command(solve.solve)
cli.add_command(path.path_command)
cli.add_command(view.view_command)
cli.add_command(demo.demo)
cli.add_command(sweep.sweep)
cli.add_command(plan.plan_command)
cli.add_command(bench_plan.bench_plan_command)
cli.add_command(synth.synth)
cli.add_command(stream.stream)


def run(argv: list[str] | None = None) -> None:
    """Run one command line (``argv``: the arguments after ``ibtree``; default
    ``sys.argv[1:]``); errors become one line on stderr and exit status 2 (1 for click's
    abort), success exit status 0. Always ends with :class:`SystemExit`."""
    try:
        cli.main(args=argv, prog_name="ibtree", standalone_mode=False)
    except InputError as error:
        _fail(str(error), 2)
    except click.exceptions.Abort:
        _fail("aborted", 1)
    except click.ClickException as error:
        _fail(error.format_message(), error.exit_code)
    except OSError as error:
        where = f"{error.filename}: " if error.filename else ""
        _fail(f"{where}{error.strerror or error}", 2)
    sys.exit(0)


def _fail(message: str, status: int) -> None:
    text = " ".join(str(message).split())
    click.echo(f"ibtree: error: {text}", err=True)
    sys.exit(status)
