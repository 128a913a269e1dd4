"""The click group (``ibtree/cli/group.py``): each command is found by its name and imported
only when it is asked for."""

from __future__ import annotations

import subprocess
import sys

import click
import pytest

from ibtree.cli.group import COMMANDS, cli


@pytest.mark.parametrize("name", COMMANDS)
def test_every_command_is_found_by_its_name(name):
    command = cli.get_command(click.Context(cli), name)
    assert isinstance(command, click.Command)
    assert command.name == name  # the click name matches the table's, so help and dispatch agree


def test_an_unknown_name_is_no_command_and_help_lists_every_command():
    context = click.Context(cli)
    assert cli.get_command(context, "nosuch") is None
    assert cli.list_commands(context) == sorted(COMMANDS)


def test_a_command_line_imports_only_its_own_command():
    # A fresh process, because this one has imported the commands for the tests above.
    probe = (
        "import sys\n"
        "from ibtree.cli.group import cli\n"
        "import click\n"
        "cli.get_command(click.Context(cli), 'synth')\n"
        "print(sorted(m for m in sys.modules if m.startswith('ibtree.cli.')))\n"
    )
    loaded = subprocess.run([sys.executable, "-c", probe], check=True, capture_output=True, text=True).stdout
    assert "'ibtree.cli.synth'" in loaded
    for other in ("solve", "stream", "plan", "bench_plan", "view", "demo", "sweep", "path"):
        assert f"'ibtree.cli.{other}'" not in loaded
