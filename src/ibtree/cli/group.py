"""The ``ibtree`` click group (its commands imported on first use), and one run of a command
line with its errors turned into one line on standard error and an exit status.

:func:`ibtree.cli.main` imports this module after it has set the Ctrl-C handling, so that
an interrupt during these imports (click, numpy, the commands) ends like one during a
command.
"""

from __future__ import annotations

import sys

import click

from ..errors import InputError

__all__ = ["cli", "run"]

#: Every command's name. A command's module (with the library behind it) is imported only
#: when that command runs or help lists it (:func:`_command`): a command line pays for its own
#: command's imports only (``ibtree stream`` is timed with its process start).
COMMANDS = ("bench-plan", "demo", "path", "plan", "solve", "stream", "sweep", "synth", "view")


def _command(name: str) -> click.Command:
    """The command ``name`` (one of :data:`COMMANDS`), its module imported here."""
    if name == "solve":
        from .solve import solve as command
    elif name == "path":
        from .path import path_command as command
    elif name == "view":
        from .view import view_command as command
    elif name == "demo":
        from .demo import demo as command
    elif name == "sweep":
        from .sweep import sweep as command
    elif name == "plan":
        from .plan import plan_command as command
    elif name == "bench-plan":
        from .bench_plan import bench_plan_command as command
    elif name == "synth":
        from .synth import synth as command
    elif name == "stream":
        from .stream import stream as command
    else:
        raise KeyError(f"no command {name!r} in COMMANDS")
    return command


class _LazyGroup(click.Group):
    """A click group whose commands (:data:`COMMANDS`) are imported on first use."""

    def list_commands(self, ctx) -> list[str]:
        return list(COMMANDS)  # sorted, as click lists a group's commands

    def get_command(self, ctx, name: str):
        return _command(name) if name in COMMANDS else None


@click.group(cls=_LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="ibtree")
def cli() -> None:
    """ibtree: the best multi-resolution abstraction of a map an agent can afford."""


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
