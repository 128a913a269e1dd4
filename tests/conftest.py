import fcntl
import json
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

# Make the helper modules (oracle, strategies, datafiles) importable from the tests.
sys.path.insert(0, str(Path(__file__).resolve().parent))

from datafiles import data_path  # noqa: E402

# Deterministic, bounded property runs: CI must be reproducible and quick.
settings.register_profile(
    "ibtree",
    max_examples=150,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile("ibtree")


@pytest.fixture
def data_file():
    """``data_file("ros/willow-2010-02-18-0.10.yaml")``: the path of a test map, from
    ``tests/data`` or ``../shared/data``; the test is skipped, naming the shared data folder,
    when neither has it (see ``tests/datafiles.py``)."""
    return data_path


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory):
    """``ibtree demo --out DIR`` run once for the whole session, whichever xdist worker asks
    first (the other waits for it, then reads what it printed): ``(DIR, exit status, stdout,
    stderr)``. ``tests/cli/test_demo.py`` and the viewer's browser test read the same output;
    the demo costs some seconds of CPU a run."""
    from cliutil import run_cli

    base = tmp_path_factory.getbasetemp()
    shared = base.parent if base.name.startswith("popen-gw") else base  # the workers' common folder
    out, printed = shared / "demo" / "ibtree-demo", shared / "demo" / "printed.json"
    printed.parent.mkdir(exist_ok=True)
    with open(shared / "demo.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not printed.exists():
            code, stdout, stderr = run_cli(["demo", "--out", out])
            printed.write_text(json.dumps([code, stdout, stderr]))
        code, stdout, stderr = json.loads(printed.read_text())
    return out, code, stdout, stderr


def pytest_collection_modifyitems(config, items):
    """The slow tests first, and the files that hold them first: ``make test`` runs the files
    on three workers in this order (pytest-xdist, ``--dist loadfile --no-loadscope-reorder``),
    and the longest file started last would leave the workers idle while one finishes it."""
    slow_files = {item.path for item in items if item.get_closest_marker("slow")}
    items.sort(key=lambda item: (item.path not in slow_files, item.get_closest_marker("slow") is None))
