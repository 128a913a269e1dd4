"""The ``ibtree`` command line: parses, calls the public API, prints.

Bad input of any kind (files, values, options) ends with one line on standard error,
``ibtree: error: ...``, and exit status 2; nothing is written.

This module holds the click group ``cli`` and the entry point :func:`main`; each command
lives in a module of its own: ``solve`` (with ``solve_chunked`` for maps solved out of
core), ``path``, ``view``, ``demo``, ``sweep``, ``plan``, ``bench_plan``, ``synth`` and ``stream``.
What several commands share is in ``options`` (parsing option values, reading a map) and
``common`` (summaries and the sweep report). Data flows one way: the command modules use
``options``, ``common`` and the library, never each other (``solve`` uses ``solve_chunked``,
its own branch for chunked maps). ``parse_prior`` is re-exported here, where callers
have imported it from.
"""

from __future__ import annotations

import os
import signal
import sys

import click

from ..errors import InputError
from ..export.staging import discard_open_outputs
from . import bench_plan, demo, path, plan, solve, stream, sweep, synth, view
from .options import parse_prior

__all__ = ["cli", "main", "parse_prior"]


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


# -- entry point ---------------------------------------------------------------------------
def _interrupt(signum, frame) -> None:
    """SIGINT (Ctrl-C): delete what is staged, print one line and leave at once (exit 130).

    Python runs this handler in the main thread between two bytecodes, never inside native
    code. It ends the process there rather than raising: an exception raised at that point
    would unwind through whatever called back into Python (Numba's dispatcher and its
    compiled-kernel cache loads among them), and that has ended in a segmentation fault;
    ``os._exit`` also skips the interpreter's teardown of Numba's worker threads. While
    staged outputs are being renamed onto their targets (microseconds) the interrupt is
    ignored, so that the outputs are either all written or none.
    """
    if not discard_open_outputs():
        return
    for output in (sys.stdout, sys.stderr):
        try:
            output.flush()
        except (OSError, ValueError):
            pass
    try:
        os.write(2, b"ibtree: error: interrupted; nothing was written\n")
    finally:
        os._exit(130)


def main(argv: list[str] | None = None) -> None:
    """Run the CLI; errors become one line on stderr and exit status 2 (130 for Ctrl-C,
    after every staged output is removed)."""
    previous = signal.signal(signal.SIGINT, _interrupt)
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
    finally:
        signal.signal(signal.SIGINT, previous)
    sys.exit(0)


def _fail(message: str, status: int) -> None:
    text = " ".join(str(message).split())
    click.echo(f"ibtree: error: {text}", err=True)
    sys.exit(status)
