"""Every reader and loader under fuzzing: the seeds, the hostile corpus and a few thousand
fixed-seed mutations per target end as a result or as one InputError line, never another
exception, a hang or a refused input that grows the process past its allowance.

``make fuzz`` runs the same targets for 100,000 inputs each (``tests/fuzz/run.py``).
"""

from __future__ import annotations

import os
import tempfile
import zlib
from pathlib import Path

import pytest

from .harness import Tally, run_input
from .mutate import Mutator
from .targets import TARGETS, prepare

#: Mutations per target in ``make test`` (fixed seeds, so every run tries the same inputs).
INPUTS = {
    "ros_yaml": 1000,
    "ros_pgm": 1000,
    "ros_png": 1000,
    "abstraction_json": 600,
    "abstraction_npz": 600,
    "path_json": 400,
    "geotiff": 800,
    "zarr_metadata": 500,
    "ros1_bag": 600,
    "octomap_ot": 1000,
    "ros2_mcap": 100,  # rosbags parses the bag's metadata.yaml with pure-Python ruamel
}
DEFAULT_INPUTS = 2000


@pytest.fixture
def folder(tmp_path):
    """Where inputs are written: a memory file system when there is one (writing a file to
    disk can cost more than reading it)."""
    if not os.path.isdir("/dev/shm"):
        yield tmp_path
        return
    with tempfile.TemporaryDirectory(prefix="ibtree-fuzz-", dir="/dev/shm") as name:
        yield Path(name)


def _run(target, inputs, folder) -> Tally:
    path = str(prepare(target, folder))
    tally = Tally(target.name)
    for data in inputs:
        tally.add(run_input(target.call, data, path), data, path)
    return tally


def _report(tally: Tally) -> str:
    lines = [f"{tally.crashes} failures in {tally.inputs} inputs of {tally.name}:"]
    for key, count in tally.failures.most_common(8):
        lines.append(f"  {count} x {key}")
    return "\n".join(lines)


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_seeds_are_read(name, folder):
    target = TARGETS[name]
    seeds = target.seeds()
    assert seeds, f"no seeds for {name}"
    tally = _run(target, seeds, folder)
    assert tally.crashes == 0, _report(tally)
    assert tally.results == len(seeds), f"{name}: a seed is refused: {list(tally.errors)}"


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_hostile_corpus_is_refused_in_one_line(name, folder):
    target = TARGETS[name]
    files = target.corpus()
    if not files:
        pytest.skip(f"no corpus inputs for {name}")
    tally = _run(target, [p.read_bytes() for p in files], folder)
    assert tally.crashes == 0, _report(tally)


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_fixed_seed_mutations(name, folder):
    target = TARGETS[name]
    count = INPUTS.get(name, DEFAULT_INPUTS)
    mutator = Mutator(target.seeds(), seed=zlib.crc32(name.encode()))
    tally = _run(target, (next(mutator) for _ in range(count)), folder)
    assert tally.crashes == 0, _report(tally)
    # The mutations reach past the first check: several distinct refusals, some results.
    assert len(tally.errors) >= 3 and tally.results > 0, (name, tally.results, list(tally.errors)[:5])
